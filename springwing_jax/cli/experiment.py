"""`springwing analyze` and `springwing compare`: measured trials through the simulation's
pipeline (`springwing_jax.experiment`)."""

import math
from pathlib import Path
from typing import Annotated

import typer

from ._app import app
from ._common import (
    StepsOpt,
    UserError,
    declared,
    enable_compilation_cache,
    flag,
    solver_config,
    with_model_flags,
)

OverwriteOpt = Annotated[bool, typer.Option(help="Replace an existing output.")]


def _pair(text, option):
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise UserError(f"{option} needs START,END seconds, got {text!r}") from None
    if len(values) != 2:
        raise UserError(f"{option} needs START,END seconds, got {text!r}")
    return values


RIG = ("inertia", "stiffness", "drag", "loss")
"""The fields of `experiment.Rig`: the flags of `analyze`, as the series model declares them."""
_RIG_FLAGS = with_model_flags(
    (("series", "dimensional"),),
    exclude=tuple(n for n in declared((("series", "dimensional"),)) if n not in RIG))


def _rig(values):
    from ..experiment import Rig
    from ..models import ParameterError

    for key, value in values.items():
        if value is None:
            raise UserError(f"{flag(key)} is required (the rig's {key.replace('_', ' ')})")
    try:
        return Rig(**values)
    except ParameterError as err:
        raise UserError(f"{flag(err.name)} {err.problem}") from None


@app.command()
@_RIG_FLAGS
def analyze(
    path: Annotated[Path, typer.Argument(help="A trial file, or a folder of trials.")],
    values: dict = None,
    out: Annotated[Path, typer.Option("--out", help="Output .zarr or .nc path.")] = Path(
        "experiment.nc"),
    columns: Annotated[str, typer.Option(
        help="Header names of the time, motor and wing columns.")] = "time,motor,wing",
    time_unit: Annotated[str, typer.Option(help="s | ms")] = "s",
    angle_unit: Annotated[str, typer.Option(help="deg | rad | counts")] = "deg",
    counts_per_rev: Annotated[float, typer.Option(
        help="Encoder counts per revolution (--angle-unit counts).")] = 4096.0,
    cutoff: Annotated[float, typer.Option(
        help="Butterworth low-pass cutoff (Hz), applied forward and backward.")] = 10.0,
    discard: Annotated[float | None, typer.Option(
        help="Seconds of start-up transient to drop (default: the first third).")] = None,
    window: Annotated[str | None, typer.Option(
        help="Steady window START,END in seconds from the trial's start.")] = None,
    simulate: Annotated[bool, typer.Option(
        "--simulate/--no-simulate",
        help="Add the engine's values at each fitted drive (simulated_*).")] = True,
    steps: StepsOpt = 16,
    overwrite: OverwriteOpt = False,
):
    """Analyse measured trials (time, motor angle, wing angle) into a sweep-shaped Dataset:
    gain, phase, works, efficiency, N and K_hat per trial, fit quality, and the engine's values
    at each fitted drive."""
    from ..experiment import (
        FolderError,
        OutputError,
        ProcessingOptions,
        TrialError,
        TrialFormat,
        analyse,
    )
    from ..experiment._output import DATASET_SUFFIXES, check_output, write_dataset

    rig = _rig(values)
    for name, value in (("--cutoff", cutoff), ("--counts-per-rev", counts_per_rev)) + (
            (("--discard", discard),) if discard is not None else ()):
        if not math.isfinite(value):
            raise UserError(f"{name} must be finite, got {value}")
    try:
        fmt = TrialFormat(tuple(c.strip() for c in columns.split(",")), time_unit, angle_unit,
                          counts_per_rev)
        options = ProcessingOptions(cutoff=cutoff, discard=discard,
                                    window=None if window is None else _pair(window, "--window"))
        check_output(out, overwrite=overwrite, suffixes=DATASET_SUFFIXES)
    except (ValueError, OutputError) as err:
        raise UserError(str(err)) from None
    config = solver_config(steps)
    if simulate:
        enable_compilation_cache()
    try:
        result = analyse(path, rig, options, fmt, config=config, simulate=simulate)
    except (TrialError, FolderError) as err:
        raise UserError(str(err)) from None
    write_dataset(result.dataset, out)
    n = len(result.analyses)
    for s in result.skipped:
        typer.echo(f"skipped {s.source}: {s.reason}", err=True)
    flagged = sum(not a.single_frequency for a in result.analyses)
    note = f"; {flagged} not single-frequency" if flagged else ""
    typer.echo(f"wrote {out}: {n} trial{'s' * (n != 1)} analysed, {len(result.skipped)} "
               f"skipped{note}", err=True)


@app.command()
def compare(
    measured: Annotated[Path, typer.Argument(help="Analysed experiment (.zarr or .nc).")],
    simulated: Annotated[Path, typer.Argument(help="Simulated series sweep (.zarr or .nc).")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("comparison"),
    steps: StepsOpt = 16,
    overwrite: OverwriteOpt = False,
):
    """Measured against simulated resonant frequency and peak gain per motor amplitude: writes
    compare.json, COMPARE.md and the two comparison figures into the --out folder."""
    from ..experiment import CompareError, OutputError, compare, comparison_record, write_comparison
    from ..experiment._output import check_output
    from ..sweep import open_results

    try:
        check_output(out, overwrite=overwrite)
    except OutputError as err:
        raise UserError(str(err)) from None
    datasets = []
    for name, path in (("MEASURED", measured), ("SIMULATED", simulated)):
        if not path.exists():
            raise UserError(f"{name} {path}: no such results")
        try:
            datasets.append(open_results(path))
        except Exception as err:  # noqa: BLE001 - any unreadable store
            raise UserError(f"{name} {path}: cannot open as results ({type(err).__name__})"
                            ) from None
    config = solver_config(steps)
    enable_compilation_cache()
    try:
        comparison = compare(*datasets, config)
    except CompareError as err:
        raise UserError(str(err)) from None
    record = comparison_record(comparison, measured, simulated)
    write_comparison(record, out)
    typer.echo(f"wrote {out}/: compare.json, COMPARE.md, resonant_frequency.png, peak_gain.png "
               f"({len(comparison.rows)} motor amplitudes)", err=True)
