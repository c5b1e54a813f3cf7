"""`springwing sweep`: a TOML grid of operating points to a labelled Dataset."""

from pathlib import Path
from typing import Annotated

import typer

from . import app
from ._common import (
    UserError,
    enable_compilation_cache,
)


@app.command()
def sweep(
    file: Annotated[Path | None, typer.Argument(
        help="TOML sweep file (see sweeps/); default: the packaged quickstart sweep.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output .zarr or .nc path.")] = Path(
        "quickstart.zarr"),
    resume: Annotated[bool, typer.Option(help="Finish an interrupted sweep at --out.")] = False,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out.")] = False,
    scheduler: Annotated[str | None, typer.Option(
        help="dask.distributed scheduler address to farm chunks to.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Run on a local dask cluster of N worker processes.")] = None,
    progress: Annotated[bool | None, typer.Option(
        "--progress/--no-progress", help="Progress line (default: on a terminal).")] = None,
):
    """Run a grid of operating points and write a labelled xarray Dataset (Zarr or netCDF)."""
    from ..sweep import StoreError, SweepError, load_sweep, run_sweep
    from ..sweep._store import check_output

    if file is None:
        file = Path(__file__).parent.parent / "data" / "quickstart.toml"
    try:
        spec = load_sweep(file)
        check_output(out, resume=resume, overwrite=overwrite)
    except (SweepError, StoreError) as err:
        raise UserError(str(err)) from None
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    enable_compilation_cache()
    typer.echo(f"springwing sweep: {spec.size} points {dict(zip(spec.axes, spec.shape))} "
               f"-> {out}", err=True)
    try:
        ds = run_sweep(spec, out, resume=resume, overwrite=overwrite, progress=progress,
                       scheduler=scheduler, workers=workers)
    except StoreError as err:
        raise UserError(str(err)) from None
    except KeyboardInterrupt:
        raise UserError(f"interrupted; finish with: springwing sweep {file} --out {out} "
                        "--resume") from None
    n_ok = int(ds.converged.sum())
    typer.echo(f"wrote {out}: {n_ok}/{spec.size} points converged", err=True)
