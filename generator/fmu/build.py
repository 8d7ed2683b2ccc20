"""A generated package's plant or controller as an FMI 2.0 co-simulation FMU: the
package's own C and a wrapper (templates/fmu/plant.c.j2 or controller.c.j2, over
fmu_common.c.j2) behind FMI's functions, a modelDescription.xml from the manifest, the
sources and a binary for this platform, zipped as FMI 2.0 lays them out.

The FMI headers are the standard's own, as FMPy (PyPI ``fmpy``) ships them; nothing of
the standard is copied here.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import os
import platform
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

from contract.manifest import DEFAULT_TS, ManifestError, read_manifest
from contract.native import BuildError, build

from ..emit.environment import template_env
from .variables import controller_variables, default_config, plant_variables, used_units

PARTS = ("plant", "controller")
# the date FMU members carry, so one build of one package is one set of bytes
_ZIP_DATE = (2020, 1, 1, 0, 0, 0)


class FmuError(Exception):
    """The FMU cannot be made as asked; the message says why and what to do."""


def fmi_headers() -> Path:
    """The folder of fmi2Functions.h, fmi2FunctionTypes.h and fmi2TypesPlatform.h."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise FmuError("codegen fmu compiles against the FMI 2.0 headers that FMPy ships: "
                       "pip install fmpy (or manipgen[fmu])")
    folder = Path(list(spec.submodule_search_locations)[0]) / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise FmuError(f"FMPy at {folder.parent} has no c-code/fmi2Functions.h: upgrade it "
                       "(pip install -U fmpy)")
    return folder


def _platform() -> str:
    if sys.platform.startswith("linux") and sys.maxsize > 2 ** 32:
        return "linux64"
    raise FmuError(f"codegen fmu builds Linux 64-bit binaries; this is {sys.platform} "
                   f"{platform.machine()}: build the FMU's sources/ with your own compiler")


def _fmi_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def read_config(path: Path, man: dict) -> dict:
    """--config: a JSON object of config fields (a number, or a list: a vector, or a
    matrix as a flat column-major list or a list of rows)."""
    from contract.located import read_bounded

    try:
        data = json.loads(read_bounded(path, 16 << 20, "config").decode("utf-8"))
    except Exception as exc:  # InputError, OSError, UnicodeError, JSONDecodeError
        raise FmuError(f"{path}: not a readable JSON config ({exc})") from None
    if not isinstance(data, dict):
        raise FmuError(f"{path}: a config is a JSON object of fields, not {type(data).__name__}")
    if isinstance(data.get("config"), dict):  # hil-run export-config --format json
        if data.get("robot") not in (None, man["robot"]):
            raise FmuError(f"{path} is a config of {data['robot']!r}, the package is "
                           f"{man['robot']!r}")
        data = data["config"]
    fields = {f["name"]: f for f in man["controller"]["config_fields"]}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise FmuError(f"{path}: unknown config fields {', '.join(unknown)} (the fields are "
                       f"{', '.join(fields)})")
    out = {}
    for name, value in data.items():
        f = fields[name]
        if isinstance(value, list) and value and all(isinstance(r, list) for r in value):
            value = [row[j] for j in range(len(value[0])) for row in value
                     if j < len(row)]  # rows -> column-major
        values = value if isinstance(value, list) else [value]
        want = f["count"] if f["array"] else 1
        if len(values) != want or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                          and abs(float(v)) < float("inf") for v in values):
            raise FmuError(f"{path}: {name} takes {want} finite numbers, got {value!r}"[:300])
        out[name] = values if f["array"] else values[0]
    for name in ("K", "W"):  # the FMU checks these again at initialisation, in C
        if name in out and not _positive_definite(out[name]):
            raise FmuError(f"{path}: {name} is not symmetric positive definite (a gain the "
                           "controller divides by: docs/scenario.md)")
    return out


def _positive_definite(flat: list[float]) -> bool:
    import numpy as np

    k = int(round(len(flat) ** 0.5))
    A = np.asarray(flat, dtype=float).reshape(k, k, order="F")
    if not np.allclose(A, A.T, rtol=0, atol=1e-9 * max(1.0, float(np.abs(A).max()))):
        return False
    with np.errstate(all="ignore"):
        try:
            np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            return False
    return True


def _blocks(table) -> dict[str, int]:
    return {name: first for name, (_, first, _) in table.blocks.items()}


def _kinds(table, type_: str) -> list[int]:
    code = {"input": 0, "output": 1}
    return [code.get(v.causality, 3 if v.variability == "tunable" else 2)
            for v in table.vars if v.type == type_]


def _starts(table, type_: str, default) -> list[str]:
    return [_fmi_value(default if v.start is None else v.start)
            for v in table.vars if v.type == type_]


def fmu_contents(package: Path, part: str, precision: str = "double",
                 config: dict | None = None) -> tuple[dict[str, bytes], list[str], str]:
    """(the FMU's text files by archive path, the C sources to compile (archive paths),
    its model identifier)."""
    if part not in PARTS:
        raise FmuError(f"--part {part!r}: choose plant or controller")
    if precision not in ("double", "float"):
        raise FmuError(f"--precision {precision!r}: choose double or float")
    try:
        man = read_manifest(package)
    except ManifestError as exc:
        raise FmuError(str(exc)) from None
    robot, n = man["robot"], man["n"]
    m, p, nk = len(man["task"]), len(man["a_d"]), len(man["a_k"])
    env = template_env()
    env.filters["fmi"] = _fmi_value
    sfx = "" if precision == "double" else "_float"
    if part == "plant":
        parts = man["plant_step"]["parts"]
        if not (package / "plant_step.c").is_file():
            raise FmuError(f"{package} has no plant step (plant_step.c with its sensors "
                           "kernel): regenerate it with codegen")
        if precision != "double":
            raise FmuError("the plant runs on the host: its FMU is double only")
        table = plant_variables(man)
        identifier = f"{robot}_plant"
        # the package's own plant_advance steps it, as in SIL
        sources = ["plant_step.c", "plant_step.h"]
        extra = dict(max_period=f"{parts['advance']['max_period']:g}", m=m)
        step, stop = DEFAULT_TS, 10.0
    else:
        if not (package / f"controller{sfx}.c").is_file():
            raise FmuError(f"{package} has no controller{sfx}.c: regenerate it with "
                           f"codegen --precision {'both' if sfx else 'double'}")
        cfg = default_config(man, man["controller"]["kinds"]["rv"])
        cfg.update(config or {})
        table = controller_variables(man, cfg)
        identifier = f"{robot}_controller{sfx}"
        config_rows = []
        for f in man["controller"]["config_fields"]:
            if f["name"] in table.blocks:
                type_, first, size = table.blocks[f["name"]]
                config_rows.append({"name": f["name"], "type": type_, "first": first,
                                    "size": size, "array": f["array"]})
        sources = [f"controller{sfx}.c", f"controller{sfx}.h", f"kernels{sfx}.c",
                   f"kernels{sfx}.h"]
        extra = dict(config=config_rows, controller_header=f"controller{sfx}.h", p=p, nk=nk,
                     m=m, io_max=max(n, m))
        step, stop = float(cfg["ts"]), 10.0
    off = _blocks(table)
    for name in ("x", "x_dot", "x_d", "x_dot_d", "x_ddot_d"):
        if f"{name}0" in off:
            off[name] = off[f"{name}0"]
    digest = hashlib.sha256(json.dumps([man["spec_sha256"], part, precision,
                                        [(v.name, v.start) for v in table.vars]],
                                       sort_keys=True).encode())
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    ctx = dict(identifier=identifier, prefix=robot, part=part,
               cp=man["controller"]["prefix"][precision],
               precision=precision, n=n,
               nr=table.count["Real"], ni=table.count["Integer"], guid=guid, off=off,
               r_kind=_kinds(table, "Real"), i_kind=_kinds(table, "Integer"),
               r_start=_starts(table, "Real", 0.0), i_start=_starts(table, "Integer", 0),
               **extra)
    c_text = env.get_template(f"fmu/{part}.c.j2").render(**ctx)
    outputs = [v for v in table.vars if v.causality == "output"]
    xml = env.get_template("fmu/modelDescription.xml.j2").render(
        model_name=identifier, guid=guid, identifier=identifier,
        description=f"{robot}: the {part} of the generated package"
                    + (f" ({precision})" if part == "controller" else ""),
        tool="manipgen codegen fmu", variable_step=part == "plant",
        sources=[s for s in sources if s.endswith(".c")] + [f"{identifier}.c"],
        units=used_units(table), stop_time=_fmi_value(stop), step_size=_fmi_value(step),
        variables=table.vars, outputs=outputs,
        initial_unknowns=[v for v in outputs if v.initial != "exact"])
    files = {"modelDescription.xml": xml.encode()}
    for s in sources:
        files[f"sources/{s}"] = (package / s).read_bytes()
    files[f"sources/{identifier}.c"] = c_text.encode()
    return files, [f"sources/{s}" for s in sources if s.endswith(".c")] + \
        [f"sources/{identifier}.c"], identifier


def build_fmu(package: Path, part: str, out: Path, precision: str = "double",
              config: dict | None = None, force: bool = False) -> Path:
    """Write ``out`` (NAME.fmu): never over a file unless ``force``; atomically."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise FmuError(f"--out {out}: an FMU's file name ends in .fmu")
    if (out.exists() or out.is_symlink()) and not force:
        raise FmuError(f"{out} exists; choose another --out or pass --force to replace it")
    if out.is_dir():
        raise FmuError(f"{out} is a folder; --out names the .fmu file to write")
    files, c_sources, identifier = fmu_contents(Path(package), part, precision, config)
    headers, where = fmi_headers(), _platform()
    with tempfile.TemporaryDirectory(prefix="fmu-") as tmp:
        tmp_path = Path(tmp)
        for rel, data in files.items():
            (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / rel).write_bytes(data)
        try:
            lib = build([tmp_path / s for s in c_sources], tmp_path / "build", identifier,
                        include=[tmp_path / "sources", headers], strict=False)
        except BuildError as exc:
            raise FmuError(f"the FMU's C did not compile: {exc}") from None
        files[f"binaries/{where}/{identifier}.so"] = lib.read_bytes()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for rel in sorted(files):
            info = zipfile.ZipInfo(rel, _ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if rel.endswith(".so") else 0o644) << 16
            z.writestr(info, files[rel])
    tmp_out = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp_out.write_bytes(buf.getvalue())
        tmp_out.replace(out)
    except OSError as exc:
        tmp_out.unlink(missing_ok=True)
        raise FmuError(f"cannot write {out}: {exc.strerror}") from None
    return out
