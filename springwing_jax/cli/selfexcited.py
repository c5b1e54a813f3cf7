"""`springwing self-excited`: a wing driven by a delayed stretch activation, alone or blended
with a synchronous sine (docs/model.md §2.7, §4.7)."""

import math
from typing import Annotated

import typer

from ._app import app
from ._common import (
    JsonOpt,
    StepsOpt,
    UserError,
    enable_compilation_cache,
    parameter_option,
    print_table,
    solver_config,
    to_json,
    with_model_flags,
)

PARALLEL = (("parallel", "dimensional"),)


def _activation_option(user, help=None):
    """The flag of a stretch-activation parameter, from `StretchActivation`'s declaration (its
    `gain` is the flag `--feedback-gain`)."""
    from .._parameters import ACTIVATION
    from ..models._base import parameters
    from ..models.stretch import StretchActivation

    meta = dict(parameters(StretchActivation)[ACTIVATION[user]], kinds=list(PARALLEL))
    return parameter_option(user, meta, help, PARALLEL)


def _values(values, feedback_gain, time_to_peak, rate_ratio, sync_fraction):
    """The parameters of the system from the flags (user units), naming what is missing. At
    `K_r = 0` the synchronous flags may be given and have no effect; left out, they are
    placeholders (1 N m at the natural frequency) and `frequency_ratio` is not reported."""
    flags = dict(inertia=values["inertia"], stiffness=values["stiffness"], drag=values["drag"],
                 feedback_gain=feedback_gain, time_to_peak=time_to_peak)
    for key, value in flags.items():
        if value is None:
            raise UserError(f"--{key.replace('_', '-')} is required")
    kr = 0.0 if sync_fraction is None else sync_fraction
    torque_amplitude, frequency = values["torque_amplitude"], values["frequency"]
    if kr != 0:
        for key, value in (("torque_amplitude", torque_amplitude), ("frequency", frequency)):
            if value is None:
                raise UserError(f"--{key.replace('_', '-')} is required with --sync-fraction "
                                f"above 0 (the synchronous drive)")
    out = dict(flags, loss=0.0 if values["loss"] is None else values["loss"])
    placeholder = frequency is None
    if placeholder and flags["inertia"] > 0 and flags["stiffness"] > 0:
        frequency = math.sqrt(flags["stiffness"] / flags["inertia"]) / (2 * math.pi)
    out.update(torque_amplitude=1.0 if torque_amplitude is None else torque_amplitude,
               frequency=1.0 if frequency is None else frequency, sync_fraction=kr)
    if rate_ratio is not None:
        out["rate_ratio"] = rate_ratio
    return out, placeholder


@app.command("self-excited")
@with_model_flags(PARALLEL, exclude=("friction",),
                  help={"loss": "Structural loss factor gamma; default 0",
                        "torque_amplitude": "Synchronous torque amplitude T0; no effect at "
                                            "K_r = 0",
                        "frequency": "Synchronous drive frequency f_s; no effect at K_r = 0"})
def self_excited(
    values: dict = None,
    feedback_gain: _activation_option("feedback_gain") = None,
    time_to_peak: _activation_option("time_to_peak") = None,
    rate_ratio: _activation_option(
        "rate_ratio", "Decay-to-rise rate ratio rho of the kernel, in (0, 1); default 0.62")
    = None,
    sync_fraction: Annotated[float | None, typer.Option(
        help="Synchronous share K_r of the drive, in [0, 1] (-); default 0 (asynchronous).")]
    = None,
    steps: StepsOpt = 16,
    adaptive: Annotated[bool, typer.Option(
        "--adaptive", help="Classify an unlocked point from an adaptive diffrax transient "
        "(default: 64 fixed Dopri8 steps per drive period).")] = False,
    as_json: JsonOpt = False,
):
    """The wing's motion under a delayed stretch activation: at K_r = 0 the self-excited
    limit cycle (emergent frequency, amplitude, muscle power, stability) or a quiescent wing;
    at K_r > 0 the orbit locked to the synchronous drive, or, where none is stable, the
    unlocked motion's dominant frequency and amplitude spread from a transient."""
    values, placeholder = _values(values, feedback_gain, time_to_peak, rate_ratio,
                                  sync_fraction)
    from .._parameters import make_self_excited
    from ..models import ParameterError

    enable_compilation_cache()
    try:
        system = make_self_excited(values)
    except ParameterError as err:
        raise UserError(f"--{err.name.replace('_', '-')} {err.problem}") from None
    except ValueError as err:
        raise UserError(str(err)) from None
    config = solver_config(steps)
    import numpy as np

    from .._observable import as_array, observables
    from .._selfexcited import SelfExcitedResult, regime_name, solve_self_excited_jit
    from .._steady import status_message
    from ..dynamics import REGIME_TRANSIENT, TransientConfig
    from ..dynamics._regime import classify_unlocked_jit, needs_transient

    branch = "autonomous" if values["sync_fraction"] == 0 else "forced"
    result = solve_self_excited_jit(system, config, branch=branch)
    if bool(needs_transient(system, result)):
        transient = TransientConfig() if adaptive else REGIME_TRANSIENT
        result = classify_unlocked_jit(system, result, transient)
    reported = {k: o for k, o in observables(SelfExcitedResult).items() if o.sweep}
    # The inputs under their flags' names, the synchronous drive's frequency as
    # `drive_frequency`: `frequency` is the wingbeat's (the result's `wingbeat_frequency`).
    inputs = {("drive_frequency" if k == "frequency" else k): v for k, v in values.items()
              if not (placeholder and k in ("torque_amplitude", "frequency"))}
    res = {}
    for key, obs in reported.items():
        value = np.asarray(as_array(getattr(result, key)))
        res["frequency" if key == "wingbeat_frequency" else key] = obs.dtype(value).item()
    res["regime"] = regime_name(res["regime"])
    if placeholder:
        res["frequency_ratio"] = float("nan")
    modulus = res["floquet_modulus"]
    res["stability"] = ("rest" if res["regime"] == "quiescent" else
                        None if math.isnan(modulus) else
                        "stable" if modulus < 1 else "unstable")
    res["status"] = status_message(int(as_array(result.status)))
    rho = np.asarray(result.floquet_multipliers)
    multipliers = [[float(z.real), float(z.imag)] for z in rho if np.isfinite(z)]
    if as_json:
        typer.echo(to_json({"model": "parallel", **inputs, **res,
                            "floquet_multipliers": multipliers}))
        return
    from .._parameters import UNITS

    units = {("frequency" if k == "wingbeat_frequency" else k): ("" if o.unit == "1" else o.unit)
             for k, o in reported.items()}
    units["drive_frequency"] = "Hz"
    rows = [(k, v, units.get(k, "") if k == "drive_frequency" else
             ("" if UNITS.get(k, "1") == "1" else UNITS[k])) for k, v in inputs.items()]
    rows += [(k, v, units.get(k, "")) for k, v in res.items()]
    rows.append(("floquet_multipliers", ", ".join(f"{complex(*z):.6g}" for z in multipliers),
                 ""))
    print_table(rows, "springwing self-excited: parallel system with stretch activation")
    if not res["converged"]:
        typer.echo("warning: the motion was not resolved to the accuracy; see status",
                   err=True)
