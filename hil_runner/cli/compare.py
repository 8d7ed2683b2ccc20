"""``hil-run compare``: side-by-side tables, figures and the paper's claims of runs."""

from __future__ import annotations

from pathlib import Path

import click

from ..package import RunnerError
from .common import guard


@click.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="Folder for the comparison (tables.md, figures; claims.md when the "
                   "paper's scenarios are among the runs).")
@click.option("--force", is_flag=True, help="Replace an earlier comparison in --out.")
@guard
def compare(runs, out, force):
    """Side-by-side tables and figures of RUNS (run folders), and the paper's claims.

    \b
    Example:
      hil-run compare runs/paper-rv-sil runs/paper-rvs-sil --out runs/compare
    """
    from ..report import claims, figures, tables
    from ..report.output import check_target, drawn, load_run, save_json, write_run

    check_target(out, force, kind="comparison", inputs=runs)
    loaded = [load_run(r) for r in runs]
    tasks = {tuple(s["task"]) for s, _ in loaded}
    if len(tasks) > 1:
        raise RunnerError("compare puts runs side by side coordinate by coordinate: these "
                          f"track different tasks ({'; '.join(', '.join(t) for t in tasks)}); "
                          "compare runs of one arm and task")
    checked = claims.check(loaded)

    def fill(tmp: Path) -> None:
        record: dict = {}
        names = drawn(tmp, lambda: figures.figures(loaded, tmp), record)
        (tmp / "tables.md").write_text(tables.tables([s for s, _ in loaded]))
        if checked:  # the paper's claims are about its scenarios: only where they are run
            text = claims.as_text(checked)
            (tmp / "claims.md").write_text("# The paper's claims against our runs\n\n" + text
                                           + "\n")
        save_json(tmp / "compare.json", {"generator": "hil-run", "runs": [str(r) for r in runs],
                                         "claims": checked, "figures": names, **record})

    write_run(out, force, fill, kind="comparison", inputs=runs)
    for s, _ in loaded:
        click.echo(tables.one_line(s))
    if checked:
        click.echo("The paper's claims:")
        click.echo(claims.as_text(checked))
    wrote = "tables.md, claims.md" if checked else "tables.md (no paper scenario: no claims.md)"
    click.echo(f"hil-run: wrote {out}/ ({wrote}, compare.json, figures)", err=True)
