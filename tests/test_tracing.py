"""Loop carries traced like the state they depend on (`springwing_jax._tracing`).

`carried_like` must leave every value bitwise as it is, and the engine's loops (the Runge-Kutta
scan, Broyden's while loop, the bracketing search's fori loop) must be batched ONCE under
`jax.vmap`: a body that batches a constant start a second time costs a second trace of the
whole solver. The count comes from a `custom_vmap` function inside the body, whose batching
rule runs each time the body is batched.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax  # noqa: F401  (float64)
from springwing_jax._flow import tableau
from springwing_jax._integrate import integrate
from springwing_jax._maximise import search
from springwing_jax._steady import SolverConfig, _broyden
from springwing_jax._tracing import anchor, carried_like

VALUES = [0.0, 1.5, -2.25, 1e-300, math.inf, -math.inf, math.nan]
REFS = [2.0, -3.0, 0.0, -0.0, math.inf, -math.inf, math.nan]


def _bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("ref", REFS)
def test_values_are_bitwise_unchanged(ref):
    """Zero, infinities and NaN come back bitwise as they went in, jitted or not, whatever
    `ref` is (a non-finite `ref` must not leak into the value); `-0.0` comes back as a zero."""
    def starts(r):
        return jnp.stack([carried_like(v, r) for v in VALUES + [-0.0]])

    for fn in (starts, jax.jit(starts)):
        got = np.asarray(fn(jnp.asarray(ref)))
        np.testing.assert_array_equal(_bits(got[:-1]), _bits(np.array(VALUES)))
        assert got[-1] == 0.0
    assert carried_like(3, jnp.asarray(ref)).dtype == jnp.asarray(3).dtype
    assert bool(carried_like(True, jnp.asarray(ref))) is True


def test_derivative_through_the_start_is_zero():
    """The start depends on `ref` only formally: its derivative is exactly 0 (finite, even
    where `ref` is not)."""
    for ref in (2.0, 0.0, math.inf, math.nan):
        d = jax.grad(lambda r: carried_like(1.25, anchor(r)))(jnp.asarray(ref))
        assert float(d) == 0.0


def _counted():
    """A `custom_vmap` cube and the number of times its batching rule ran."""
    calls = []

    @jax.custom_batching.custom_vmap
    def cube(x):
        return x * x * x

    @cube.def_vmap
    def _rule(axis_size, in_batched, x):
        calls.append(None)
        return x * x * x, in_batched[0]

    return cube, calls


def test_integrate_batches_its_body_once():
    """Under `vmap`, the scan of `integrate` with constant states (the Fourier integrals of
    the shooting, which start at 0: a carried pair of their own) is batched once, not once more
    for the constants."""
    cube, calls = _counted()

    def rates(sc, y):
        p, v = y[0], y[1]
        return v, -cube(p) + sc[0], p * sc[0], p * sc[1]

    def end(p0):
        return integrate(rates, 0.0, (p0, 0.0, 0.0, 0.0), 1.0, 4, tableau())[2]

    jax.make_jaxpr(jax.vmap(end))(jnp.ones(3))
    assert len(calls) == len(tableau()[0])  # one batching of the body: cube once per stage


def test_broyden_batches_its_loop_once():
    """Broyden's while loop (counter and flag start as constants) is batched once."""
    cube, calls = _counted()

    def root(c):
        return _broyden(lambda x: cube(x) - c, jnp.ones(1) * c, SolverConfig())[0]

    got = jax.vmap(root)(jnp.array([2.0, 3.0]))
    np.testing.assert_allclose(np.asarray(got)[:, 0], np.cbrt([2.0, 3.0]), rtol=1e-10)
    calls.clear()
    jax.make_jaxpr(jax.vmap(root))(jnp.array([2.0, 3.0]))
    # The start Jacobian's mapped residual batches cube once, the loop body once.
    assert len(calls) == 2


def test_search_values_also_at_further_points_change_nothing_else():
    """`also_at`'s values come from the same loop after the search: they equal the function
    there, and the maximiser and both half-maximum crossings are those of the plain search."""
    def fn(x):
        return jnp.exp(-((x - 3.0) ** 2)), x

    grid = jnp.linspace(0.0, 10.0, 16)
    at = jnp.array([0.5, 2.9, 3.0, 7.25])
    plain = jax.jit(lambda: search(fn, grid, half_width=True))()
    more = jax.jit(lambda: search(fn, grid, half_width=True, also_at=at))()
    np.testing.assert_allclose(np.asarray(more.also), np.exp(-(np.asarray(at) - 3.0) ** 2),
                               rtol=1e-14, atol=0)
    for name in ("x", "value", "lower", "upper", "ok", "has_lower", "has_upper"):
        assert np.asarray(getattr(more, name)) == np.asarray(getattr(plain, name)), name
    assert float(more.x) == pytest.approx(3.0, abs=1e-12)
    assert float(more.upper) - 3.0 == pytest.approx(np.sqrt(np.log(2.0)), rel=1e-12)
    assert plain.also.shape == (0,)


def test_search_batches_its_loop_once():
    """The bracketing search's fori loop (its state starts as constants) is batched once per
    system, and still finds each system's maximum."""
    cube, calls = _counted()

    def peak(c):
        def fn(x):
            return -(x - cube(c)) ** 2, x
        return search(fn, jnp.linspace(0.0, 10.0, 16)).x

    got = jax.vmap(peak)(jnp.array([1.5, 2.0]))
    np.testing.assert_allclose(np.asarray(got), [1.5**3, 8.0], rtol=1e-12)
    calls.clear()
    jax.make_jaxpr(jax.vmap(peak))(jnp.array([1.5, 2.0]))
    assert len(calls) == 1
