"""Compile a generated package's C into a shared library (or an executable), cached by
content and flags (``contract.native``), so an edited or regenerated package is always
rebuilt."""

from __future__ import annotations

from pathlib import Path

from contract.native import BuildError, build

from ..package import BuildFailure, Package, RunnerError


def build_library(pkg: Package, sources: list[str], tag: str,
                  build_dir: Path | None = None, executable: bool = False,
                  extra_cflags: list[str] | None = None,
                  extra_sources: list[Path] | None = None) -> Path:
    """Compile ``sources`` (package-relative) into one .so (or an executable), cached by
    their content and flags (contract.native), so an edited or regenerated package is
    always rebuilt. ``extra_cflags`` go after the standard flags (the benchmarks' -O3
    -mavx2 build)."""
    # each C source's header beside it where codegen wrote one (a HAL has none): a
    # missing one was no error while a cached build of the same sources stood in for it
    wrote = pkg.manifest.get("files", {})
    headers = [h for h in (str(Path(s).with_suffix(".h")) for s in sources) if h in wrote]
    missing = [s for s in [*sources, *headers] if not (pkg.path / s).is_file()]
    if missing:
        raise RunnerError(f"{pkg.path} lacks {', '.join(missing)}: regenerate it with "
                          f"`codegen --precision both`")
    try:
        extra = [Path(s) for s in extra_sources or ()]
        return build([pkg.path / s for s in sources] + extra, Path(build_dir or "build"),
                     f"{pkg.name}_{tag}", flags=extra_cflags or (),
                     include=[pkg.path, *{s.parent for s in extra}], executable=executable,
                     depends=sorted(pkg.path.glob("*.h")))
    except BuildError as exc:
        raise BuildFailure(str(exc)) from None
