"""`springwing sweep`: a TOML grid of operating points to a labelled Dataset.

Exit status: 0 done (or `--resume` of a finished output); 2 bad input (a malformed sweep file, a
bad path, an output being written by another sweep); 1 a filesystem fault met while running
(disk full, read-only, permission denied: finished chunks are kept for `--resume`); 128 + N
stopped by signal N (SIGINT 130, SIGTERM 143: finished chunks are kept).
"""

import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from ._app import app
from ._common import UserError, enable_compilation_cache

QUICKSTART = Path(__file__).resolve().parent.parent / "data" / "quickstart.toml"


def _fail(message, code):
    print(f"springwing: error: {message}", file=sys.stderr, flush=True)
    sys.exit(code)


@app.command()
def sweep(
    file: Annotated[Path | None, typer.Argument(
        help="TOML sweep file (see sweeps/); default: the packaged quickstart sweep.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output .zarr or .nc path.")] = Path(
        "quickstart.zarr"),
    resume: Annotated[bool, typer.Option(
        help="Finish an interrupted sweep at --out (recomputing damaged chunks).")] = False,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out.")] = False,
    scheduler: Annotated[str | None, typer.Option(
        help="dask.distributed scheduler address to farm chunks to.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Run on a local dask cluster of N worker processes.")] = None,
    progress: Annotated[bool | None, typer.Option(
        "--progress/--no-progress",
        help="Progress reports (default: a line redrawn on a terminal; in a log, a line every "
             "10% or 60 s).")] = None,
):
    """Run a grid of operating points and write a labelled xarray Dataset (Zarr or netCDF).

    Results are stored durably chunk by chunk; an interrupted, killed or failed sweep keeps its
    finished chunks and continues with --resume. One sweep at a time may write an output."""
    t0 = time.perf_counter()
    # Imported here, not at the top: zarr would slow every other command.
    from ..sweep import (
        SchedulerError,
        StoreError,
        StoreFault,
        SweepError,
        SweepInterrupted,
        load_sweep,
        run_sweep,
    )
    from ..sweep._store import check_output, work_path

    try:
        spec = load_sweep(QUICKSTART if file is None else file)
        check_output(out, resume=resume, overwrite=overwrite)
    except (SweepError, StoreError) as err:
        raise UserError(str(err)) from None
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    if resume and out.exists() and not work_path(out).exists():
        typer.echo(f"{out} is already complete; nothing to do", err=True)
        return
    enable_compilation_cache()
    typer.echo(f"springwing sweep: {spec.size} points {dict(zip(spec.axes, spec.shape))} "
               f"-> {out}", err=True)
    timings = {"start": time.perf_counter() - t0}
    try:
        run_sweep(spec, out, resume=resume, overwrite=overwrite, progress=progress,
                  scheduler=scheduler, workers=workers, open_result=False,
                  log=lambda line: typer.echo(line, err=True), timings=timings)
    except (StoreError, SchedulerError) as err:
        raise UserError(str(err)) from None
    except StoreFault as err:
        _fail(str(err), 1)
    except SweepInterrupted as err:
        print(err, file=sys.stderr, flush=True)
        sys.exit(128 + err.signum)
    from ..sweep._store import count_true

    n_ok = count_true(out, "converged")  # straight from the store: no dask graph, no threads
    wall = time.perf_counter() - t0
    first = timings.get("first_chunk")
    detail = "" if first is None else (
        f" (first chunk stored after {first + timings['start']:.2f} s, all after "
        f"{timings['chunks'] + timings['start']:.2f} s)")
    typer.echo(f"wrote {out}: {n_ok}/{spec.size} points converged; wall time {wall:.1f} s"
               f"{detail}", err=True)
