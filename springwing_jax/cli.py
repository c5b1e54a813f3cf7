"""`springwing`: the command-line face of the package. Thin: parse, call the public API, format.

Every bad argument ends in one line `springwing: error: ...` on stderr and exit status 2.
"""

import json
import math
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

try:  # typer >= 0.25 vendors click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover
    from click.exceptions import ClickException, NoArgsIsHelpError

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
    from ._cache import use_compilation_cache, user_cache_dir

    return use_compilation_cache(os.environ.get("SPRINGWING_CACHE_DIR") or user_cache_dir())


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
InertiaOpt = Annotated[F, typer.Option(help="Total inertia I (kg m^2).")]
StiffnessOpt = Annotated[F, typer.Option(help="Spring stiffness k (N m/rad).")]
DragOpt = Annotated[F, typer.Option(help="Drag torque coefficient Gamma (N m s^2).")]
LossOpt = Annotated[F, typer.Option(help="Structural loss factor gamma (-).")]
FrequencyOpt = Annotated[F, typer.Option(help="Drive frequency (Hz).")]
WeisFoghOpt = Annotated[F, typer.Option(help="Weis-Fogh number N (non-dimensional).")]
StepsOpt = Annotated[int, typer.Option(help="Dopri8 steps per half period.")]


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
    inertia: InertiaOpt = None,
    stiffness: StiffnessOpt = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees), series.")] = None,
    torque_amplitude: Annotated[F, typer.Option(help="Torque amplitude (N m), parallel.")] = None,
    frequency: FrequencyOpt = None,
    weis_fogh: WeisFoghOpt = None,
    reduced_stiffness: Annotated[F, typer.Option(help="Reduced stiffness K_hat.")] = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Solve one operating point on its exact periodic steady state and print the observables."""
    form, values = _system_values(inertia, stiffness, drag, loss, motor_amplitude,
                                  torque_amplitude, frequency, weis_fogh, reduced_stiffness, model)
    _check_finite_flags(values)
    import springwing_jax as sw

    from ._parameters import UNITS, make_model

    try:
        system = make_model(model, form, values)
        config = sw.SolverConfig(steps=steps)
    except ValueError as err:
        raise UserError(str(err)) from None
    del system  # validated; the exported function rebuilds it from the same values
    from ._exported import exported_point

    result = exported_point(model, form, config, _enable_compilation_cache())(values)
    out = {"model": model, "form": form}
    out.update(values)
    keys = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh", "reduced_stiffness",
            "forcing_amplitude", "work_aero", "work_structural", "work_motor_net",
            "work_motor_positive", "energy_residual", "residual")
    res = {k: result[k] for k in keys}
    if model == "parallel":
        res.pop("gain")
    res["converged"] = bool(result["converged"])
    res["status"] = sw.STATUS_MESSAGES[int(result["status"])]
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
    if not res["converged"]:
        typer.echo("warning: the steady state did not converge; observables are NaN", err=True)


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
    from .sweep import StoreError, SweepError, load_sweep, run_sweep
    from .sweep._store import check_output

    if file is None:
        file = Path(__file__).parent / "data" / "quickstart.toml"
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
    if not out.parent.exists():
        raise UserError(f"--out: folder {out.parent} does not exist")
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


def _series_system(inertia, stiffness, drag, loss, motor_amplitude, frequency, need):
    """A dimensional series system from CLI flags; `need` lists the flags that must be given."""
    from ._parameters import make_model

    flags = dict(inertia=inertia, stiffness=stiffness, drag=drag, loss=loss,
                 motor_amplitude=motor_amplitude, frequency=frequency)
    for key in need:
        if flags[key] is None:
            raise UserError(f"--{key.replace('_', '-')} is required")
    given = {k: v for k, v in flags.items() if v is not None}
    _check_finite_flags(given)
    values = {k: given.get(k, 1.0) for k in flags}
    try:
        return make_model("series", "dimensional", values)
    except ValueError as err:
        raise UserError(str(err)) from None


def _emit(out, as_json, title, units):
    if as_json:
        typer.echo(_to_json(out))
    else:
        _print_table([(k, v, units.get(k, "")) for k, v in out.items()], title)


@app.command()
def resonance(
    model: ModelOpt = "series",
    inertia: InertiaOpt = None,
    stiffness: StiffnessOpt = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees).")] = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Exact resonant frequency, peak gain and quality factor of a dimensional series system."""
    if model != "series":
        raise UserError("--model: resonance is defined for the series system (spec section 3)")
    system = _series_system(inertia, stiffness, drag, loss, motor_amplitude, None,
                            ("inertia", "stiffness", "drag", "loss", "motor_amplitude"))
    _enable_compilation_cache()
    import equinox as eqx

    import springwing_jax as sw

    from .resonance import PAPER_FREQUENCIES, polyfit_resonance, sampled_gains, solve_resonance

    config = sw.SolverConfig(steps=steps)
    res = solve_resonance(system, config)
    gains = eqx.filter_jit(sampled_gains)(system, PAPER_FREQUENCIES, config)
    f_poly, g_poly = polyfit_resonance(PAPER_FREQUENCIES, gains)
    keys = ("resonant_frequency", "peak_gain", "quality_factor", "lower_frequency",
            "upper_frequency", "natural_frequency", "weis_fogh", "reduced_stiffness",
            "bennett_frequency", "efficiency")
    out = {"model": "series", "motor_amplitude": motor_amplitude}
    out.update({k: float(getattr(res, k)) for k in keys})
    out["polyfit_resonant_frequency"] = f_poly
    out["polyfit_peak_gain"] = g_poly
    out["quality_factor_paper_fit"] = float(sw.closed_forms.quality_factor_fit(res.weis_fogh))
    out["converged"] = bool(res.converged)
    units = {k: "Hz" for k in keys if k.endswith("frequency")}
    units.update(polyfit_resonant_frequency="Hz", motor_amplitude="deg")
    _emit(out, as_json, "springwing resonance: dimensional series system", units)


@app.command()
def optimise(
    model: ModelOpt = "series",
    weis_fogh: WeisFoghOpt = None,
    inertia: Annotated[F, typer.Option(help="Total inertia I (kg m^2), dimensional.")] = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees).")] = None,
    frequency: FrequencyOpt = None,
    objective: Annotated[str, typer.Option(help="gain | efficiency")] = "efficiency",
    k_min: Annotated[float, typer.Option(help="Lower bound of K_hat.")] = 0.2,
    k_max: Annotated[float, typer.Option(help="Upper bound of K_hat.")] = 5.0,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """The spring that maximises gain or efficiency: non-dimensional (--weis-fogh) or for a
    dimensional series wing (--inertia --drag --motor-amplitude --frequency)."""
    if model != "series":
        raise UserError("--model: stiffness optimisation is implemented for the series system")
    if objective not in ("gain", "efficiency"):
        raise UserError(f"--objective must be gain or efficiency, got {objective!r}")
    if loss is None:
        raise UserError("--loss is required")
    if not (0 < k_min < k_max < math.inf):
        raise UserError(f"--k-min/--k-max must satisfy 0 < k_min < k_max, got {k_min}, {k_max}")
    nondim = weis_fogh is not None
    if nondim:
        for flag, val in (("inertia", inertia), ("drag", drag),
                          ("motor-amplitude", motor_amplitude), ("frequency", frequency)):
            if val is not None:
                raise UserError(f"--{flag} does not apply with --weis-fogh")
        _check_finite_flags({"weis_fogh": weis_fogh, "loss": loss})
        if weis_fogh <= 0:
            raise UserError(f"--weis-fogh must be positive, got {weis_fogh}")
        if loss < 0:
            raise UserError(f"--loss must be non-negative, got {loss}")
    else:
        system = _series_system(inertia, None, drag, loss, motor_amplitude, frequency,
                                ("inertia", "drag", "motor_amplitude", "frequency"))
    _enable_compilation_cache()
    import jax.numpy as jnp

    import springwing_jax as sw

    from .optimise import solve_optimal_reduced_stiffness, solve_optimal_stiffness

    config = sw.SolverConfig(steps=steps)
    bounds = (k_min, k_max)
    if nondim:
        res = solve_optimal_reduced_stiffness(jnp.asarray(weis_fogh), jnp.asarray(loss),
                                              objective, config, bounds)
        out = {"model": "series", "form": "nondimensional", "weis_fogh": weis_fogh,
               "loss": loss, "objective": objective}
        keys = ("reduced_stiffness", "gain", "efficiency", "bennett_reduced_stiffness")
    else:
        res = solve_optimal_stiffness(system.inertia, system.drag, system.loss,
                                      system.motor_amplitude, system.frequency, objective,
                                      config, bounds)
        out = {"model": "series", "form": "dimensional", "inertia": inertia, "drag": drag,
               "loss": loss, "motor_amplitude": motor_amplitude, "frequency": frequency,
               "objective": objective}
        keys = ("stiffness", "reduced_stiffness", "gain", "efficiency", "weis_fogh",
                "bennett_reduced_stiffness")
    out.update({k: float(getattr(res, k)) for k in keys})
    out["converged"] = bool(res.converged)
    _emit(out, as_json, f"springwing optimise: maximise {objective}",
          {"stiffness": "N m/rad", "motor_amplitude": "deg", "frequency": "Hz"})
    if not res.converged:
        typer.echo("warning: the optimum lies at a bound of the search or a solve failed",
                   err=True)


def main(argv=None):
    """Console-script entry point: one-line errors and exit status 2 for bad input."""
    try:
        app(args=argv, standalone_mode=False, prog_name="springwing")
    except UserError as err:
        print(f"springwing: error: {err}", file=sys.stderr)
        sys.exit(2)
    except NoArgsIsHelpError as err:
        print(err.ctx.get_help() if err.ctx else "usage: springwing COMMAND [OPTIONS]")
        sys.exit(2)
    except ClickException as err:
        print(f"springwing: error: {err.format_message()}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("springwing: interrupted", file=sys.stderr)
        sys.exit(130)


def run():
    """The `springwing` console script: `main`, then exit WITHOUT interpreter teardown.

    Tearing down JAX's runtime (thread pools, compiled executables) costs about 0.3 s at every
    exit, a tenth of a cold `springwing point`. Every command has finished its work and closed
    its files (and any dask cluster) when `main` returns, so the process flushes its streams
    and ends with `os._exit`. In-process callers (tests, notebooks) use `main`, which returns.
    """
    code = 0
    try:
        main()
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
        if isinstance(exit_.code, str):
            print(exit_.code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
