"""FLOPs per steady-state point from XLA's cost analysis, corrected for loop trip counts.

`compiled.cost_analysis()["flops"]` counts the body of every `while` loop (and so of every
`lax.scan`) ONCE, whatever its trip count (`loop_counting_check` shows it). The estimate
therefore compiles the engine's own code with its Runge-Kutta `scan`s unrolled by 1 and by 2
(`jax.lax.scan` is wrapped with `unroll=u` while tracing; no engine code is changed); the
difference is the flops of one Runge-Kutta step of every scan, which is then multiplied by the
real step count:

- the whole point solve (harmonic balance, the initial forward-mode Jacobian, ONE Broyden
  iteration, i.e. the while body counted once, and the observables pass):
  `whole = W1 + (steps - 1) (W2 - W1)`;
- one Broyden iteration alone: one residual evaluation (a half-period integration of the
  shooting states), through the private `springwing_jax._residual.residual`:
  `iter = I1 + (steps - 1) (I2 - I1)`. The rank-one update (about 40 flops) is left out.

Broyden's start Jacobian evaluates its `n + 1` residuals (`n` unknowns) in a `lax.map`, a loop
that no unroll reaches and that XLA counts once, so `n` more residuals are added to `whole`.
FLOPs/point = whole + n x iter + (iterations - 1) x iter. "Useful" uses the mean iteration
count of the workload's points; "executed" the batch maximum, since `vmap` of a `while_loop`
runs every point of a batch for as many iterations as its slowest point. Transcendentals (sin,
cos) are counted separately by XLA and are not in the flops. A full unroll (`unroll=True`)
would avoid the differencing but takes minutes to compile; the pre-optimisation count of the
fully unrolled module (`lowered.cost_analysis()`, seconds) is reported as a cross-check
(`--quick` reports only that one).
"""

import contextlib
import functools

import jax
import jax.numpy as jnp

import springwing_jax as sw
from springwing_jax import _residual


@contextlib.contextmanager
def unrolled_scans(unroll):
    original = jax.lax.scan
    jax.lax.scan = functools.partial(original, unroll=unroll)
    try:
        yield
    finally:
        jax.lax.scan = original


def _first(ca):
    return ca[0] if isinstance(ca, list) else ca  # older jax returns a list


def _cost(fn, *args, compiled=True):
    """(flops, transcendentals) of `jit(fn)(*args)`, compiled or pre-optimisation."""
    lowered = jax.jit(fn).lower(*args)
    ca = _first(lowered.compile().cost_analysis() if compiled else lowered.cost_analysis())
    return float(ca.get("flops", 0.0)), float(ca.get("transcendentals", 0.0))


def loop_counting_check():
    """XLA flops of a 1-step and a 64-step scan of the same body (equal if counted once)."""
    def f(x, n):
        return jax.lax.scan(lambda c, _: (c * c + 1.0, None), x, None, length=n)[0]

    x = jnp.ones(1000)
    return dict(scan_1=_cost(lambda y: f(y, 1), x)[0], scan_64=_cost(lambda y: f(y, 64), x)[0])


def _iteration(model, x, config):
    return _residual.residual(model.canonical(), x, config.steps, model.solve_drive)


def _pieces(small, x, config, unroll, compiled):
    # Fresh lambdas each time: jax caches traces by function identity.
    with unrolled_scans(unroll):
        whole = _cost(jax.vmap(lambda m: sw.solve_point(m, config)), small, compiled=compiled)
        it = _cost(jax.vmap(lambda m, z: _iteration(m, z, config)), small, x, compiled=compiled)
    return whole, it


def flops_per_point(model, newton_mean, newton_max, config, *, batch=8, compiled=True):
    """Estimated FLOPs of one steady-state point of `model` (a batched model; its first `batch`
    points are used), given the Newton iteration counts measured on the workload.

    With `compiled=False` only the fast pre-optimisation count of the fully unrolled module.
    """
    small = jax.tree.map(lambda v: v[:batch], model)
    x = jnp.zeros((batch, 2 + int(small.solve_drive)))
    steps = config.steps
    starts = x.shape[1]  # the start Jacobian's residuals that its counted-once map leaves out
    (lw, lwt), (li, lit) = _pieces(small, x, config, True, compiled=False)
    lw, lwt = lw + starts * li, lwt + starts * lit
    pw_extra = starts * li
    # The same differencing on the pre-optimisation counts checks the method against the
    # full unroll (they agree when the difference is exactly one step of every scan).
    (pw1, _), (pi1, _) = _pieces(small, x, config, 1, compiled=False)
    (pw2, _), (pi2, _) = _pieces(small, x, config, 2, compiled=False)
    out = dict(preoptimisation_unrolled=dict(
        whole_one_iteration=lw / batch, per_newton_iteration=li / batch,
        useful=(lw + (newton_mean - 1) * li) / batch,
        differenced_whole=(pw1 + (steps - 1) * (pw2 - pw1) + pw_extra) / batch,
        differenced_iteration=(pi1 + (steps - 1) * (pi2 - pi1)) / batch))
    if compiled:
        (w1, w1t), (i1, i1t) = _pieces(small, x, config, 1, compiled=True)
        (w2, w2t), (i2, i2t) = _pieces(small, x, config, 2, compiled=True)
        it = (i1 + (steps - 1) * (i2 - i1)) / batch
        whole = (w1 + (steps - 1) * (w2 - w1)) / batch + starts * it
        it_t = (i1t + (steps - 1) * (i2t - i1t)) / batch
        whole_t = (w1t + (steps - 1) * (w2t - w1t)) / batch + starts * it_t
        source = "compiled, trip-count corrected"
    else:
        whole, it = lw / batch, li / batch
        whole_t, it_t = lwt / batch, lit / batch
        source = "pre-optimisation, fully unrolled"
    out.update(
        source=source,
        whole_one_iteration=whole,
        per_newton_iteration=it,
        useful=whole + (newton_mean - 1) * it,
        executed=whole + (newton_max - 1) * it,
        transcendentals_useful=whole_t + (newton_mean - 1) * it_t,
        newton_mean=float(newton_mean),
        newton_max=int(newton_max),
        batch_used=batch,
    )
    return out


def summarise(flops, points_per_s, peaks):
    """Achieved float64 rate and fractions of the theoretical and the measured (DGEMM) peak."""
    out = dict(flops)
    for kind in ("useful", "executed"):
        rate = flops[kind] * points_per_s
        out[f"achieved_{kind}_flops"] = rate
        theoretical = peaks["theoretical_flops"]
        out[f"fraction_of_theoretical_{kind}"] = rate / theoretical if theoretical else None
        out[f"fraction_of_dgemm_{kind}"] = rate / peaks["measured_dgemm_flops"]
    return out


__all__ = ["flops_per_point", "loop_counting_check", "summarise"]
