"""Print a generated package's summary as Markdown tables (base parameters, kernels).

Usage: ``python -m generator.emit.report generated/<name>``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from contract.manifest import ManifestError, read_manifest


def summary(package: Path) -> str:
    man = read_manifest(package)
    lines = [f"# {man['robot']}: {man['n']} joints, task [{', '.join(man['task'])}]", "",
             "| a_d | kind | value | formula (standard parameters about link origins) |",
             "|---|---|---:|---|"]
    for p in man["a_d"]:
        lines.append(f"| {p['name']} | {p['kind']} | {p['value']:.6g} | `{p['formula']}` |")
    lines += ["", "| a_k | true value |", "|---|---:|"]
    lines += [f"| {p['name']} | {p['value']:.6g} |" for p in man["a_k"]]
    lines += ["", "| kernel | outputs | mul | add | div | sqrt | trig | w[] |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    for k in man["kernels"]:
        outs = ", ".join(f"{o['name']} {o['shape'][0]}x{o['shape'][1]}" for o in k["outputs"])
        o = k["ops"]
        lines.append(f"| {k['name']} | {outs} | {o['mul']} | {o['add']} | {o['div']} | "
                     f"{o['sqrt']} | {o['trig']} | {k['work']['w']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m generator.emit.report generated/<name>  (a folder made by "
              "codegen)", file=sys.stderr)
        return 2
    try:
        print(summary(Path(args[0])), end="")
    except ManifestError as exc:
        print(f"generator.emit.report: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())


if __name__ == "__main__":
    sys.exit(main())
