"""`springwing plot`: heatmaps and line plots of sweep results."""

from pathlib import Path
from typing import Annotated

import typer

from ._app import app
from ._common import (
    UserError,
)


@app.command()
def plot(
    results: Annotated[Path, typer.Argument(help=(
        "Sweep results (.zarr or .nc), or a branch from `springwing continue` (.nc).")
    )],
    var: Annotated[str | None, typer.Option(help=(
        "Variable to draw (default: efficiency; for a branch from `springwing continue`, the "
        "gain, or the wing amplitude of a parallel system)."))] = None,
    x: Annotated[str, typer.Option("--x", help=(
        "Dimension on the x axis (of a line plot: a dimension or a variable)."))] = "frequency",
    y: Annotated[str | None, typer.Option("--y", help=(
        "Dimension on the y axis of a heatmap; omit it for a line plot of --var against --x, "
        "one line per value of the remaining dimension."))] = None,
    sel: Annotated[list[str] | None, typer.Option(
        help="Fix another dimension, KEY=VALUE (nearest); repeatable.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Figure path (.png or .pdf).")] = Path(
        "figure.png"),
    overwrite: Annotated[bool, typer.Option(help="Replace an existing figure.")] = False,
):
    """Heatmap of a 2-D slice of sweep results (with --y), or lines of --var against --x; the
    response curve of a branch (stable solid, unstable dashed, folds marked, the linear
    spring's curve for comparison)."""
    from ..plot import PlotError, branch_plot, heatmap, is_branch, line_plot
    from ..sweep import open_results

    if out.suffix.lower() not in (".png", ".pdf"):
        raise UserError(f"--out: {out} must end in .png or .pdf")
    if out.exists() and not overwrite:
        raise UserError(f"--out: {out} exists (use --overwrite)")
    if not out.parent.exists():
        raise UserError(f"--out: folder {out.parent} does not exist")
    if not results.exists():
        raise UserError(f"{results}: no such results")
    try:
        ds = open_results(results)
    except Exception as err:  # noqa: BLE001 - any unreadable store
        raise UserError(f"{results}: cannot open as sweep results ({type(err).__name__})") from None
    try:
        if is_branch(ds):
            branch_plot(ds, out, var)
        elif y is None:
            line_plot(ds, var or "efficiency", x, out, sel=sel)
        else:
            heatmap(ds, var or "efficiency", x, y, out, sel=sel)
    except PlotError as err:
        raise UserError(str(err)) from None
    typer.echo(f"wrote {out}", err=True)
