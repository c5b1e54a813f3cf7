"""The periodic steady state of a wing in an external flow, by full-period shooting.

With a flow the drag acts on the relative velocity `w = th' - (U / r_f) cos th` (`_plant.py`),
which is not odd in the state: the orbit loses its half-wave symmetry, and the engine's
half-period shooting (`_steady.py`) does not apply. Here the unknown is the state `y` at drive
phase 0 and the residual the full-period map `Phi(y) - y`, integrated by diffrax's adaptive
Dopri8 at rtol 1e-12, solved by Newton's method with the Jacobian by forward mode through the
solve (`ForwardMode`), from the exact orbit without flow. The observables come from extra
states of one more period: first harmonic, mean angle (`stroke_offset`), works, and the
rectified motor work (its kinks cost the adaptive controller steps, not accuracy).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._steady import SolverConfig
from ._plant import Flow, plant_of
from ._simulate import steady_start

_RTOL = _ATOL = 1e-12


class FlowSteadyState(eqx.Module):
    """A wing's periodic orbit in a steady external flow (dimensional units: rad, J).

    **Fields:** `wing_amplitude` (first harmonic), `phase` (of `th ~ th0 sin(w t + psi)`
    relative to the drive), `stroke_offset` (mean wing angle over a period), `efficiency`
    (`W_aero / W_motor+`), `work_aero`, `work_motor_net`, `work_motor_positive`, `gain`
    (series; NaN for parallel), `flow_ratio` `U / (r_f w th0)`, `state` (angle, velocity at
    drive phase 0), `residual` (periodicity, canonical max-norm), `converged`.
    """

    wing_amplitude: jnp.ndarray
    phase: jnp.ndarray
    stroke_offset: jnp.ndarray
    efficiency: jnp.ndarray
    work_aero: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_motor_positive: jnp.ndarray
    gain: jnp.ndarray
    flow_ratio: jnp.ndarray
    state: jnp.ndarray
    residual: jnp.ndarray
    converged: jnp.ndarray


def _period(plant, y, adjoint):
    import diffrax as dfx

    from ._drives import Constant

    drive = Constant()

    def rates(tau, z, args):
        base = plant.vector_field(tau, z[:7], drive)
        motor, _, _, _, mdot, _, _ = plant.torques(drive, tau, z[0], z[1])
        return jnp.concatenate([base, jnp.stack([z[0], jnp.maximum(motor * mdot, 0.0)])])

    z0 = jnp.concatenate([y, jnp.zeros(7, dtype=y.dtype)])
    sol = dfx.diffeqsolve(
        dfx.ODETerm(rates), dfx.Dopri8(), 0.0, 2 * np.pi, None, z0,
        stepsize_controller=dfx.PIDController(rtol=_RTOL, atol=_ATOL, pcoeff=0.3, icoeff=0.3),
        adjoint=adjoint, max_steps=100_000, throw=False,
    )
    return sol.ys[-1], sol.result == dfx.RESULTS.successful


def flow_steady_state(model, flow, *, iterations=8, config=SolverConfig()):
    """Periodic steady state of a dimensional model in the external `flow` (a `Flow`).

    **Arguments:** `model` (dimensional, scalars; `jax.vmap` for batches), `flow`,
    `iterations` (Newton steps, static), `config` (`SolverConfig` of the no-flow start).

    **Returns:** a `FlowSteadyState`; `converged` is False (and the observables NaN) when the
    periodicity residual stays above 1e-10.
    """
    import diffrax as dfx

    if not isinstance(flow, Flow):
        raise ValueError(f"flow must be a Flow(speed, radius), got {flow!r}")
    if not model.dimensional:
        raise ValueError("flow: an external flow needs a dimensional model")
    plant = plant_of(model, 1.0, flow)
    _, y_start, ss = steady_start(model, config)

    def residual(y):
        end, _ = _period(plant, y, dfx.ForwardMode())
        return end[:2] - y

    def newton(_, y):
        r, jac = residual(y), jax.jacfwd(residual)(y)
        return y - jnp.linalg.solve(jac, r)

    y = jax.lax.fori_loop(0, iterations, newton, y_start)
    end, ok = _period(plant, y, dfx.ForwardMode())
    res = jnp.max(jnp.abs(end[:2] - y))
    ok = ok & ss.converged & (res < 1e-10)
    s, wk = plant.angle_scale, plant.work_unit
    a, b = end[5] / np.pi, end[6] / np.pi
    amp = s * jnp.sqrt(a**2 + b**2)
    w_pos = end[8] * wk
    values = dict(
        wing_amplitude=amp,
        phase=jnp.arctan2(b, a),
        stroke_offset=s * end[7] / (2 * np.pi),
        efficiency=end[3] / end[8],
        work_aero=end[3] * wk,
        work_motor_net=end[2] * wk,
        work_motor_positive=w_pos,
        gain=amp / model.motor_amplitude if model.series else jnp.full_like(amp, jnp.nan),
        flow_ratio=flow.speed / (flow.radius * model.omega * amp),
        state=jnp.stack([y[0] * s, y[1] * s * plant.omega]),
    )
    values = jax.tree.map(lambda v: jnp.where(ok, v, jnp.nan), values)
    return FlowSteadyState(**values, residual=res, converged=ok)


@eqx.filter_jit
def flow_steady_state_jit(model, flow, *, iterations=8, config=SolverConfig()):
    """`flow_steady_state` under `equinox.filter_jit`."""
    return flow_steady_state(model, flow, iterations=iterations, config=config)
