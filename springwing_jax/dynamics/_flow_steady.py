"""The periodic steady state of a wing in an external flow, by full-period shooting.

With a flow the drag acts on the relative velocity `w = th' - (U / r_f) cos th` (`_plant.py`;
`docs/model.md` §5.9, eq. (M28)), which is not odd in the state: the orbit loses its half-wave
symmetry (§5.2), and the engine's half-period shooting (`_steady.py`) does not apply. Here the
unknown is the canonical state `y = (p, p')` at drive phase 0 and the residual the full-period
map `Phi(y) - y` of the two-state equation, integrated by diffrax's adaptive Dopri8 at rtol
1e-12, solved by Newton's method from the exact orbit without flow. Each Newton step takes the
residual and its Jacobian from ONE forward-mode solve (the primal plus two tangents,
`diffrax.ForwardMode`), and the iteration stops once a step is below 1e-9.

The observables come from one more period of both orbits, with and without the flow, in one
vmapped solve with extra states (first harmonic, mean angle, works, rectified motor work), so
the changes the flow makes are differences of two integrations by the same method (Lynch et
al. 2021 define the observables of the orbit without flow; the flow is not in the paper).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._observable import observable
from .._steady import SolverConfig
from .._tracing import anchor, carried_like
from .._twins import jit_twin
from ._plant import Flow, plant_of
from ._simulate import steady_start

_RTOL = _ATOL = 1e-12
_STEP_TOL = 1e-9  # Newton stops after a step this small (canonical max-norm)
_RESIDUAL_TOL = 1e-10  # periodicity residual for `converged`
# Adaptive steps per period: the paper's wing takes a few hundred, a point at the stiff corner of
# the domain (`gamma K_hat = 1e4`) about 13,000 stability-limited ones.
_MAX_STEPS = 65_536


class FlowSteadyState(eqx.Module):
    """A wing's periodic orbit in a steady external flow, and what the flow changed.

    Dimensional units (rad, J). The reference of every `*_change` is the same system's orbit
    without flow, integrated over one period by the same method; `weis_fogh` and `flow_ratio`
    are taken on that reference orbit (they describe the system and the flow, not the result).
    Each field is declared with `observable(...)`; sweeps (`flow_speed`, `flow_radius` grid
    keys) write every field but `state`. Non-converged points: NaN and `converged = False`.
    """

    wing_amplitude: jnp.ndarray = observable(
        "rad", "first-harmonic wing amplitude th0 in the flow")
    phase: jnp.ndarray = observable(
        "rad", "phase psi of th ~ th0 sin(w t + psi) relative to the drive, in the flow")
    stroke_offset: jnp.ndarray = observable(
        "rad", "mean wing angle over a period in the flow (0 without flow)")
    gain: jnp.ndarray = observable(
        "1", "kinematic gain G_K = th0 / ph0 in the flow", series_only=True)
    efficiency: jnp.ndarray = observable(
        "1", "dynamic efficiency W_aero / W_motor+ in the flow")
    work_aero: jnp.ndarray = observable("J", "aerodynamic work per period in the flow")
    work_motor_net: jnp.ndarray = observable("J", "net motor work per period in the flow")
    work_motor_positive: jnp.ndarray = observable(
        "J", "rectified positive motor work per period in the flow")
    amplitude_change: jnp.ndarray = observable(
        "1", "relative change of the wing amplitude by the flow, th0 / th0(U = 0) - 1")
    gain_change: jnp.ndarray = observable(
        "1", "change of the kinematic gain by the flow, G_K - G_K(U = 0)", series_only=True)
    phase_change: jnp.ndarray = observable(
        "rad", "change of the phase by the flow, psi - psi(U = 0), in (-pi, pi]")
    efficiency_change: jnp.ndarray = observable(
        "1", "change of the dynamic efficiency by the flow, eta - eta(U = 0)")
    weis_fogh: jnp.ndarray = observable(
        "1", "Weis-Fogh number N = I / (Gamma th0) of the system without flow")
    flow_ratio: jnp.ndarray = observable(
        "1", "flow ratio U / (r_f w th0), th0 the wing amplitude without flow")
    state: jnp.ndarray = observable(
        "rad", "wing angle (rad) and velocity (rad/s) at drive phase 0 in the flow",
        sweep=False)
    error_estimate: jnp.ndarray = observable(
        "1", "estimated relative error: the energy balance in the flow, |W_motor_net - W_aero "
        "- W_struct| / W_motor+ (NaN where not computed)")
    residual: jnp.ndarray = observable(
        "1", "periodicity residual of the full-period shooting (canonical max-norm)")
    iterations: jnp.ndarray = observable(
        "1", "Newton iterations of the full-period shooting", dtype=np.int32)
    converged: jnp.ndarray = observable(
        "1", "the orbits with and without flow converged (residual below 1e-10, error "
        "estimate within the solver's accuracy)",
        dtype=np.bool_)


def _controller():
    import diffrax as dfx

    return dfx.PIDController(rtol=_RTOL, atol=_ATOL, pcoeff=0.3, icoeff=0.3)


def _map(plant, y):
    """The full-period map of the two-state equation (no observables: no kinks but the
    velocity reversals'), differentiable in forward mode; `(Phi(y), ok)`."""
    import diffrax as dfx

    from ._drives import Constant

    drive = Constant()

    def rates(tau, z, args):
        return jnp.stack([z[1], plant.acceleration(drive, tau, z[0], z[1])])

    sol = dfx.diffeqsolve(
        dfx.ODETerm(rates), dfx.Dopri8(), 0.0, 2 * np.pi, None, y,
        stepsize_controller=_controller(), adjoint=dfx.ForwardMode(), max_steps=_MAX_STEPS,
        throw=False,
    )
    return sol.ys[-1], sol.result == dfx.RESULTS.successful


def _observed_period(plant, y):
    """One period from `y` with the observables' integrals appended to the transient state
    (`_plant.py` layout, then the angle and the rectified motor power); `(end, ok)`.

    The rectified power `max(P, 0)` has a kink at every sign change of `P`. Those of the drive
    factor (the motor velocity's at `pi / 2`, `3 pi / 2`, series; the applied torque's at `pi`,
    parallel) are step ends (`step_ts`): stepped across, an embedded error estimate can miss
    them (measured: efficiency off by up to 4e-7 at 1 of 50 points of the paper's wing at
    `U = 0`, against 8e-10 with them as step ends, and 25% fewer steps)."""
    import diffrax as dfx

    from ._drives import Constant

    drive = Constant()

    def rates(tau, z, args):
        base = plant.vector_field(tau, z[:7], drive)
        motor, _, _, _, mdot, _, _ = plant.torques(drive, tau, z[0], z[1])
        return jnp.concatenate([base, jnp.stack([z[0], jnp.maximum(motor * mdot, 0.0)])])

    z0 = jnp.concatenate([y, jnp.zeros(7, dtype=y.dtype)])
    kinks = np.pi * np.array([0.5, 1.5] if plant.series else [1.0])
    controller = dfx.ClipStepSizeController(_controller(), step_ts=jnp.asarray(kinks))
    sol = dfx.diffeqsolve(
        dfx.ODETerm(rates), dfx.Dopri8(), 0.0, 2 * np.pi, None, z0,
        stepsize_controller=controller, max_steps=_MAX_STEPS, throw=False,
    )
    return sol.ys[-1], sol.result == dfx.RESULTS.successful


def _newton(plant, y0, iterations):
    """Newton on `Phi(y) - y` from `y0`: at most `iterations` steps, stopping after a step
    below `_STEP_TOL`; each step's residual and Jacobian from one forward-mode solve."""

    def residual(y):
        end, ok = _map(plant, y)
        r = end - y
        return r, (r, ok)

    def cond(carry):
        k, _, step, ok = carry
        return (k < iterations) & (step > _STEP_TOL) & ok

    def body(carry):
        k, y, _, _ = carry
        jac, (r, ok) = jax.jacfwd(residual, has_aux=True)(y)
        dy = jnp.linalg.solve(jac, r)
        return k + 1, y - dy, jnp.max(jnp.abs(dy)), ok

    ref = anchor(y0, plant)  # the whole carry starts batched like y (`_tracing.py`)
    start = (carried_like(jnp.array(0, np.int32), ref), y0,
             carried_like(jnp.array(np.inf, y0.dtype), ref), jnp.isfinite(y0).all())
    k, y, step, ok = jax.lax.while_loop(cond, body, start)
    return y, k, ok & (step <= _STEP_TOL)


def flow_steady_state(model, flow, *, iterations=8, config=SolverConfig()):
    """Periodic steady state of a dimensional model in the external `flow` (a `Flow`), and the
    changes the flow makes to it (Lynch et al. 2021's observables; `docs/model.md` §5.9).

    **Arguments:** `model` (dimensional, scalars; `jax.vmap` for batches), `flow`,
    `iterations` (most Newton steps, static), `config` (`SolverConfig` of the no-flow start).

    **Returns:** a `FlowSteadyState`; `converged` is False (and the observables NaN) when the
    Newton steps do not fall below 1e-9 within `iterations`, an integration fails, the
    periodicity residual is above 1e-10, the no-flow start is flagged by the engine, or the
    `error_estimate` (the energy balance in the flow) is above `config.accuracy`.
    """
    if not isinstance(flow, Flow):
        raise ValueError(f"flow must be a Flow(speed, radius), got {flow!r}")
    if not model.dimensional:
        raise ValueError("flow: an external flow needs a dimensional model")
    if not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    plant = plant_of(model, 1.0, flow)
    still, y_start, ss = steady_start(model, config)
    y, k, newton_ok = _newton(plant, y_start, iterations)
    # Both orbits' observables in one vmapped solve: in the flow from `y`, without from the
    # exact no-flow start (same plant but `u = 0`).
    pair = jax.tree.map(lambda a, b: jnp.stack([a, b]), plant, still)
    ends, ok = jax.vmap(_observed_period)(pair, jnp.stack([y, y_start]))
    res = jnp.max(jnp.abs(ends[:, :2] - jnp.stack([y, y_start])), axis=1)
    # The works of a periodic orbit balance exactly (the wing's energy returns to its start):
    # what the integrated works miss is their error, relative to the power integrated.
    balance = jnp.abs(ends[0, 2] - ends[0, 3] - ends[0, 4]) / ends[0, 8]
    ok = ok[0] & ok[1] & newton_ok & ss.converged & (res[0] < _RESIDUAL_TOL)
    estimate = jnp.where(ok, balance, jnp.nan)
    ok = ok & (balance <= config.accuracy)
    s, wk = plant.angle_scale, plant.work_unit
    a, b = ends[:, 5] / np.pi, ends[:, 6] / np.pi
    amp = s * jnp.sqrt(a**2 + b**2)
    phase = jnp.arctan2(b, a)
    eff = ends[:, 3] / ends[:, 8]
    if model.series:
        gain = amp / model.motor_amplitude
    else:
        gain = jnp.full_like(amp, jnp.nan)
    dphase = phase[0] - phase[1]
    values = dict(
        wing_amplitude=amp[0],
        phase=phase[0],
        stroke_offset=s * ends[0, 7] / (2 * np.pi),
        gain=gain[0],
        efficiency=eff[0],
        work_aero=ends[0, 3] * wk,
        work_motor_net=ends[0, 2] * wk,
        work_motor_positive=ends[0, 8] * wk,
        amplitude_change=amp[0] / amp[1] - 1,
        gain_change=gain[0] - gain[1],
        phase_change=jnp.arctan2(jnp.sin(dphase), jnp.cos(dphase)),
        efficiency_change=eff[0] - eff[1],
        weis_fogh=model.inertia / (model.drag * amp[1]),
        flow_ratio=flow.speed / (flow.radius * model.omega * amp[1]),
        state=jnp.stack([y[0] * s, y[1] * s * plant.omega]),
    )
    values = jax.tree.map(lambda v: jnp.where(ok, v, jnp.nan), values)
    return FlowSteadyState(**values, error_estimate=estimate, residual=res[0], iterations=k,
                           converged=ok)


@jit_twin
def flow_steady_state_jit(model, flow, *, iterations=8, config=SolverConfig()):
    """`flow_steady_state`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return flow_steady_state(model, flow, iterations=iterations, config=config)
