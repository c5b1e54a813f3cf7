"""The shooting solve with `diffrax.diffeqsolve` in place of the engine's `lax.scan`.

Same problem, same method, same start and same quasi-Newton iterations as the engine: the
half-period flow is `diffeqsolve(ODETerm(osc.vector_field), Dopri8(), tau0, tau0 + pi,
dt0 = pi / steps, stepsize_controller=ConstantStepSize())`, with `ForwardMode` for the Broyden
start Jacobian and the exact Jacobian at the root, and the implicit-function derivative
(`x_bar -> -J^-T x_bar`, then one reverse pass of the residual in the parameters, with
diffrax's `RecursiveCheckpointAdjoint`) as a `custom_vjp`: diffeqsolve's `ForwardMode` loop
cannot be transposed, so the engine's single `custom_jvp` rule (forward and reverse mode from
one linearisation through the scan) is not available to it.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from springwing_jax import _steady
from springwing_jax._canonical import ANGLE, FOURIER_COS, FOURIER_SIN, VELOCITY


def _half_period(osc, tau0, p0, steps, adjoint):
    import diffrax as dfx

    zero = jnp.zeros_like(p0)
    y0 = jnp.stack([p0, zero, zero, zero])
    sol = dfx.diffeqsolve(
        dfx.ODETerm(lambda t, y, args: osc.vector_field(t, y)), dfx.Dopri8(), tau0,
        tau0 + np.pi, np.pi / steps, y0, stepsize_controller=dfx.ConstantStepSize(),
        saveat=dfx.SaveAt(t1=True), adjoint=adjoint, max_steps=steps,
    )
    return sol.ys[-1]


def _residual(osc, x, steps, solve_drive, adjoint):
    o = osc.with_drive(x[2]) if solve_drive else osc
    y1 = _half_period(o, x[0], x[1], steps, adjoint)
    r = [y1[ANGLE] + x[1], y1[VELOCITY]]
    if solve_drive:
        alpha, beta = 2 / jnp.pi * y1[FOURIER_SIN], 2 / jnp.pi * y1[FOURIER_COS]
        r.append(jnp.sqrt(alpha**2 + beta**2) - 1)
    return jnp.stack(r)


def _forward():
    import diffrax as dfx

    return dfx.ForwardMode()


@functools.partial(jax.custom_vjp, nondiff_argnums=(1, 2))
def shoot(osc, config, solve_drive):
    """Shooting unknowns `x` of the orbit (diffeqsolve flow), same start and Broyden loop."""
    tau0, p0, drive = _steady._harmonic_balance(osc, solve_drive)
    x0 = jnp.stack([tau0, p0, drive] if solve_drive else [tau0, p0])
    x, _ = _steady._broyden(
        lambda x: _residual(osc, x, config.steps, solve_drive, _forward()), x0, config)
    return x


def _shoot_fwd(osc, config, solve_drive):
    x = shoot(osc, config, solve_drive)
    jac = jax.jacfwd(lambda z: _residual(osc, z, config.steps, solve_drive, _forward()))(x)
    return x, (osc, x, jac)


def _shoot_bwd(config, solve_drive, res, x_bar):
    import diffrax as dfx

    osc, x, jac = res
    lam = -jnp.linalg.solve(jac.T, x_bar)
    _, pullback = jax.vjp(
        lambda o: _residual(o, x, config.steps, solve_drive, dfx.RecursiveCheckpointAdjoint()),
        osc)
    return pullback(lam)


shoot.defvjp(_shoot_fwd, _shoot_bwd)


def scan_shoot(osc, config, solve_drive):
    """The engine's own shooting unknowns (the `lax.scan` flow)."""
    x, _ = _steady._shoot(osc, config, solve_drive)
    return x


def objective(shoot_fn, config, model):
    """A scalar of the orbit for gradients: the sum of the shooting unknowns."""
    osc = model.canonical()
    return jnp.sum(shoot_fn(osc, config, model.solve_drive))
