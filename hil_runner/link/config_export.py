"""A scenario's controller config as C: ``<robot>_config.c/.h`` with one ``const``
``<robot>_ctrl_config_t <robot>_boot_config``, every field commented with its meaning
and unit, so the firmware boots configured (no CONFIG frame; one still overrides it).

The values are the float32 numbers a CONFIG frame would carry (printed as the shortest
decimal that reads back as the same float32), so a board booted from this file
runs exactly as one configured over the wire.
"""

from __future__ import annotations

import numpy as np

from contract.manifest import CONFIG_UNITS

from ..package import Package


def _f32(x: float) -> str:
    """The shortest decimal that reads back as the same float32, with an f suffix."""
    v = np.float32(x)
    if not np.isfinite(v):
        raise ValueError(f"non-finite value {x!r} in the config")
    if v != 0 and not 1e-4 <= abs(v) < 1e7:
        text = np.format_float_scientific(v, unique=True, trim="0", exp_digits=1)
    else:
        text = np.format_float_positional(v, unique=True, trim="0")
    return (text + "0" if text.endswith(".") else text) + "f"


# in each file's first comment: export-config never replaces a file without it
MARK = "written by hil-run export-config"


def config_sources(pkg: Package, config, scenario: str, controller: str) -> dict[str, str]:
    """{``<robot>_config.h``: text, ``<robot>_config.c``: text}."""
    from ..bind.controller import controller_prefix

    r, upper = pkg.name, pkg.name.upper()
    cp = controller_prefix(pkg, "float")  # the firmware's build
    head = (f"/* Controller config of `{r}` from scenario `{scenario}`, controller "
            f"{controller}, {MARK}. */\n")
    header = (head + f"#ifndef {upper}_CONFIG_H\n#define {upper}_CONFIG_H\n\n"
              f'#include "controller_float.h"\n\n'
              f"extern const {cp}_ctrl_config_t {r}_boot_config;\n\n"
              f"#endif /* {upper}_CONFIG_H */\n")
    lines = [head, f'#include "{r}_config.h"\n', f"const {cp}_ctrl_config_t {r}_boot_config = {{"]
    for f in pkg.manifest["controller"]["config_fields"]:
        value = getattr(config, f["name"])
        unit = CONFIG_UNITS.get(f["name"], "-")
        doc = f["doc"] if "[" in f["doc"] else f"{f['doc']} [{unit}]"
        if f["ctype"] == "int32_t":
            lines.append(f"  /* {f['name']}: {doc} */ {int(value)},")
            continue
        if not f["array"]:
            lines.append(f"  /* {f['name']}: {doc} */ {_f32(value)},")
            continue
        flat = np.asarray(value, dtype=float).ravel(order="F")
        if len(flat) != f["count"]:
            raise ValueError(f"config field {f['name']}: {len(flat)} values, want {f['count']}")
        items = [_f32(v) for v in flat] or ["0.0f"]  # C has no empty arrays
        body = ",\n    ".join(", ".join(items[i:i + 6]) for i in range(0, len(items), 6))
        order = ", column-major" if f["count"] > 1 and "x" in f["doc"].split()[1:2] else ""
        lines.append(f"  /* {f['name']}: {doc}{order} */\n  {{\n    {body}\n  }},")
    lines.append("};\n")
    return {f"{r}_config.h": header, f"{r}_config.c": "\n".join(lines)}


def config_json(pkg: Package, config, scenario: str, controller: str) -> dict[str, str]:
    """{``<robot>_<controller>_config.json``: text}: the same config as JSON, in double
    (the host's numbers), each matrix flat in the controller's column-major order; what
    ``codegen fmu --config`` reads for the controller FMU's start values."""
    import json

    fields = {}
    for f in pkg.manifest["controller"]["config_fields"]:
        value = getattr(config, f["name"])
        if f["ctype"] == "int32_t":
            fields[f["name"]] = int(value)
        elif f["array"]:
            fields[f["name"]] = [float(v) for v in np.asarray(value, dtype=float)
                                 .ravel(order="F")]
        else:
            fields[f["name"]] = float(value)
    doc = {"written_by": MARK, "robot": pkg.name, "scenario": scenario,
           "controller": controller, "units": {k: CONFIG_UNITS.get(k, "-") for k in fields},
           "config": fields}
    return {f"{pkg.name}_{controller}_config.json": json.dumps(doc, indent=1) + "\n"}
