"""`springwing figures`: regenerate the paper's simulated figures and the validation report."""

from pathlib import Path
from typing import Annotated

import typer

from ._app import app
from ._common import UserError, enable_compilation_cache


@app.command()
def figures(
    out: Annotated[Path, typer.Option("--out", help="Output folder (created).")] = Path(
        "figures"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="Small grids: a first look (then mostly compilation).")] = False,
    only: Annotated[str | None, typer.Option(
        "--only", help="Comma-separated figure names (default: all).")] = None,
):
    """Every simulated figure of the paper (PNG, PDF, and its data as netCDF) and
    OUT/REPORT.md + OUT/report.json: the paper's numbers beside the engine's, with verdicts."""
    from ..figures import FIGURES, make_all

    names = None
    if only is not None:
        names = [n.strip() for n in only.split(",") if n.strip()]
        if not names:
            raise UserError("--only: give one or more figure names separated by commas")
        for name in names:
            if name not in FIGURES:
                raise UserError(f"--only: unknown figure {name!r} (figures: "
                                f"{', '.join(FIGURES)})")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {out} exists and is not a folder")
    if not out.parent.exists():
        raise UserError(f"--out: folder {out.parent} does not exist")
    enable_compilation_cache()
    written = make_all(out, quick=quick, only=names)
    for name, paths in written.items():
        typer.echo(f"{name}: " + ", ".join(str(p) for p in paths))
