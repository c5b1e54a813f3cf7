"""`springwing`: the command-line face of the package. Thin: parse, call the public API, format.

Every bad argument ends in one line `springwing: error: ...` on stderr and exit status 2.
"""

import json
import math
import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

try:  # typer >= 0.25 vendors click
    from typer._click.exceptions import ClickException
except ImportError:  # pragma: no cover
    from click.exceptions import ClickException

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Fast, exact, differentiable spring-wing flapping-flight physics.",
)


@app.callback()
def _root():
    """Fast, exact, differentiable spring-wing flapping-flight physics."""


class UserError(Exception):
    """A problem with the user's input: reported in one line, exit status 2."""


def _enable_compilation_cache():
    """Persist XLA compilations across runs so a second cold start skips compiling."""
    import jax

    cache = os.environ.get("SPRINGWING_CACHE_DIR") or str(
        Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "springwing-jax"
    )
    try:
        Path(cache).mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def _to_json(obj):
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x

    return json.dumps({k: clean(v) for k, v in obj.items()}, indent=2)


def _print_table(rows, title):
    width = max(len(k) for k, _, _ in rows)
    typer.echo(title)
    for key, value, unit in rows:
        if isinstance(value, float):
            text = "n/a" if math.isnan(value) else f"{value:.10g}"
        else:
            text = str(value)
        typer.echo(f"  {key:<{width}}  {text} {unit}".rstrip())


ModelOpt = Annotated[str, typer.Option("--model", help="series | parallel")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
F = float | None


def _system_values(inertia, stiffness, drag, loss, motor_amplitude, torque_amplitude,
                   frequency, weis_fogh, reduced_stiffness, model):
    """Decide the form from the flags given and collect the parameters, naming what is wrong."""
    from ._parameters import parameter_names

    flags = {
        "inertia": inertia, "stiffness": stiffness, "drag": drag, "loss": loss,
        "motor_amplitude": motor_amplitude, "torque_amplitude": torque_amplitude,
        "frequency": frequency, "weis_fogh": weis_fogh, "reduced_stiffness": reduced_stiffness,
    }
    given = {k: v for k, v in flags.items() if v is not None}
    nondim = weis_fogh is not None or reduced_stiffness is not None
    form = "nondimensional" if nondim else "dimensional"
    if model not in ("series", "parallel"):
        raise UserError(f"--model must be series or parallel, got {model!r}")
    names = parameter_names(model, form)
    for key in given:
        if key not in names:
            raise UserError(f"--{key.replace('_', '-')} does not apply to a {form} {model} system")
    for key in names:
        if key not in given:
            raise UserError(f"--{key.replace('_', '-')} is required for a {form} {model} system")
    return form, given


def _check_finite_flags(values):
    for key, value in values.items():
        if not math.isfinite(value):
            raise UserError(f"--{key.replace('_', '-')} must be finite, got {value}")


@app.command()
def point(
    model: ModelOpt = "series",
    inertia: Annotated[F, typer.Option(help="Total inertia I (kg m^2).")] = None,
    stiffness: Annotated[F, typer.Option(help="Spring stiffness k (N m/rad).")] = None,
    drag: Annotated[F, typer.Option(help="Drag torque coefficient Gamma (N m s^2).")] = None,
    loss: Annotated[F, typer.Option(help="Structural loss factor gamma (-).")] = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees), series.")] = None,
    torque_amplitude: Annotated[F, typer.Option(help="Torque amplitude (N m), parallel.")] = None,
    frequency: Annotated[F, typer.Option(help="Drive frequency (Hz).")] = None,
    weis_fogh: Annotated[F, typer.Option(help="Weis-Fogh number N (non-dimensional).")] = None,
    reduced_stiffness: Annotated[F, typer.Option(help="Reduced stiffness K_hat.")] = None,
    steps: Annotated[int, typer.Option(help="Dopri8 steps per half period.")] = 16,
    as_json: JsonOpt = False,
):
    """Solve one operating point on its exact periodic steady state and print the observables."""
    form, values = _system_values(inertia, stiffness, drag, loss, motor_amplitude,
                                  torque_amplitude, frequency, weis_fogh, reduced_stiffness, model)
    _check_finite_flags(values)
    _enable_compilation_cache()
    import springwing_jax as sw

    from ._parameters import UNITS, make_model

    try:
        system = make_model(model, form, values)
        config = sw.SolverConfig(steps=steps)
    except ValueError as err:
        raise UserError(str(err)) from None
    result = sw.solve_point_jit(system, config)
    out = {"model": model, "form": form}
    out.update(values)
    keys = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh", "reduced_stiffness",
            "forcing_amplitude", "work_aero", "work_structural", "work_motor_net",
            "work_motor_positive", "energy_residual", "residual")
    res = {k: float(getattr(result, k)) for k in keys}
    if model == "parallel":
        res.pop("gain")
    res["converged"] = bool(result.converged)
    res["status"] = sw.STATUS_MESSAGES[int(result.status)]
    out.update(res)
    if as_json:
        typer.echo(_to_json(out))
        return
    work_unit = "J" if form == "dimensional" else "(I w^2 th0^2)"
    units = {"wing_amplitude": "rad", "phase": "rad", **{k: work_unit for k in keys
             if k.startswith("work_")}}
    rows = [(k, v, UNITS.get(k, "")) for k, v in values.items()]
    rows += [(k, v, units.get(k, "")) for k, v in res.items()]
    _print_table(rows, f"springwing point: {form} {model} system")
    if not result.converged:
        typer.echo("warning: the steady state did not converge; observables are NaN", err=True)


@app.command()
def sweep(
    file: Annotated[Path, typer.Argument(help="TOML sweep file (see sweeps/).")],
    out: Annotated[Path, typer.Option("--out", help="Output .zarr or .nc path.")],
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
    from .sweep import StoreError, SweepError, load_sweep, run_sweep
    from .sweep._store import check_output

    try:
        spec = load_sweep(file)
        check_output(out, resume=resume, overwrite=overwrite)
    except (SweepError, StoreError) as err:
        raise UserError(str(err)) from None
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    _enable_compilation_cache()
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


@app.command()
def plot(
    results: Annotated[Path, typer.Argument(help="Sweep results (.zarr or .nc).")],
    var: Annotated[str, typer.Option(help="Variable to draw.")] = "efficiency",
    x: Annotated[str, typer.Option("--x", help="Dimension on the x axis.")] = "frequency",
    y: Annotated[str, typer.Option("--y", help="Dimension on the y axis.")] = "motor_amplitude",
    sel: Annotated[list[str] | None, typer.Option(
        help="Fix another dimension, KEY=VALUE (nearest); repeatable.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Figure path (.png or .pdf).")] = Path(
        "figure.png"),
    overwrite: Annotated[bool, typer.Option(help="Replace an existing figure.")] = False,
):
    """Heatmap of a 2-D slice of sweep results, with contours and a colour bar."""
    from .plot import PlotError, heatmap
    from .sweep import open_results

    if out.suffix.lower() not in (".png", ".pdf"):
        raise UserError(f"--out: {out} must end in .png or .pdf")
    if out.exists() and not overwrite:
        raise UserError(f"--out: {out} exists (use --overwrite)")
    if not results.exists():
        raise UserError(f"{results}: no such results")
    try:
        ds = open_results(results)
    except Exception as err:  # noqa: BLE001 - any unreadable store
        raise UserError(f"{results}: cannot open as sweep results ({type(err).__name__})") from None
    try:
        heatmap(ds, var, x, y, out, sel=sel)
    except PlotError as err:
        raise UserError(str(err)) from None
    typer.echo(f"wrote {out}", err=True)


def main(argv=None):
    """Console-script entry point: one-line errors and exit status 2 for bad input."""
    try:
        app(args=argv, standalone_mode=False, prog_name="springwing")
    except UserError as err:
        print(f"springwing: error: {err}", file=sys.stderr)
        sys.exit(2)
    except ClickException as err:
        print(f"springwing: error: {err.format_message()}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("springwing: interrupted", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    main()
