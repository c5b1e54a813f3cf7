"""JAX transformations of the point solve: vmap, jit; failure flagging; validation.

(`jax.grad` and `jax.jvp` of the point solve are tested in `test_gradients_reference.py`,
against differences of the scipy reference and of the engine, with one compiled gradient per
model kind.)
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, batched, random_dimensional, solve_batch, tree_allclose

import springwing_jax as sw

# ------------------------------------------------------------------------------- vmap and jit

SERIES_FIELDS = ("inertia", "stiffness", "drag", "loss", "motor_amplitude", "frequency")


def _series(values):
    return sw.SeriesSpringWing(**{k: jnp.asarray(v, dtype=float)
                                  for k, v in zip(SERIES_FIELDS, values)})


# Every `jit` trace this process makes (JAX's monitoring events), for the recompilation tests.
_TRACES = []
jax.monitoring.register_event_duration_secs_listener(
    lambda name, seconds, **_: _TRACES.append(name)
    if name == "/jax/core/compile/jaxpr_trace_duration" else None)


def _random_series(n, seed):
    return random_dimensional(np.random.default_rng(seed), n, series=True)


def _python_floats(fields, i):
    return sw.SeriesSpringWing(**{k: float(fields[k][i]) for k in SERIES_FIELDS})


@pytest.mark.slow
def test_vmap_equals_loop():
    """`vmap(solve_point)` over 100 points equals a Python loop of `solve_point_jit` on models
    of Python floats (one compilation for the loop: `test_jit_does_not_recompile_for_new_values`),
    both at the floor resolution (`FLOOR`; a few of these random points are re-solved finer by
    the default configuration, which the loop and the batch would both do).

    To round-off: batched and unbatched code are fused differently by XLA, so they agree to
    ~1e-15, not bitwise. (`energy_residual` is a difference of works and so carries their
    round-off relative to the net work: ~1e-14 absolute here, inside `tree_allclose`'s atol.)
    """
    fields = _random_series(100, seed=1)
    batch = solve_batch(batched(sw.SeriesSpringWing, **fields))
    assert np.all(batch.converged)
    for i in range(100):
        single = sw.solve_point_jit(_python_floats(fields, i), FLOOR)
        expected = jax.tree.map(lambda x: x[i], batch)
        assert tree_allclose(single, expected, rtol=1e-12), f"point {i}"


def test_jit_does_not_recompile_for_new_values():
    """A new model of Python floats (or of Python ints) reuses `solve_point_jit`'s compiled
    program: `filter_jit` alone would hold its numbers static and compile once per value."""
    fields = _random_series(5, seed=2)
    sw.solve_point_jit(_python_floats(fields, 0), FLOOR)
    traces = len(_TRACES)
    gains = []
    for i in range(1, 5):
        r = sw.solve_point_jit(_python_floats(fields, i), FLOOR)
        assert bool(r.converged)
        gains.append(float(r.gain))
    whole = sw.SeriesSpringWing(inertia=1, stiffness=40, drag=1, loss=0, motor_amplitude=1,
                                frequency=1)
    assert bool(sw.solve_point_jit(whole, FLOOR).converged)
    assert len(_TRACES) == traces
    assert len(set(gains)) == 4  # each call solved its own point


@pytest.mark.slow
def test_compiler_options_change_no_bit():
    """`jax.jit(jax.vmap(solve_point), compiler_options=sw.compiler_options())` (on a CPU
    512-bit vectors, about 1.6x faster) gives bitwise the results of JAX's default compilation,
    on 256 random dimensional series points (the README promises exactly this)."""
    from helpers import BATCH

    fields = _random_series(BATCH, seed=7)
    model = batched(sw.SeriesSpringWing, **fields)
    plain = solve_batch(model)  # the session's default-compiled batch solve
    tuned = jax.jit(jax.vmap(lambda m: sw.solve_point(m, FLOOR)),
                    compiler_options=sw.compiler_options())(model)
    assert np.all(plain.converged)
    leaves, tuned_leaves = jax.tree.leaves(plain), jax.tree.leaves(tuned)
    assert len(leaves) == len(tuned_leaves) > 10
    for a, b in zip(leaves, tuned_leaves):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")


def test_jit_twin_traces_module_numbers_only():
    """`jit_twin` traces the Python numbers inside `equinox.Module` arguments; it leaves their
    static fields, their booleans and bare Python numbers static (checked when traced)."""
    import equinox as eqx

    from springwing_jax._twins import jit_twin

    class Box(eqx.Module):
        x: object
        flag: object
        scale: float = eqx.field(static=True, default=2.0)

    seen = []

    @jit_twin
    def f(box, offset):
        seen.append((type(box.x), type(box.flag), type(box.scale), type(offset)))
        return box.x * box.scale + offset + (1.0 if box.flag else 0.0)

    assert float(f(Box(1.5, True), 0.25)) == 4.25
    assert float(f(Box(2, True), 0.25)) == 5.25  # an int is traced too, as float64
    assert len(seen) == 1
    assert seen[0][0] is not float and seen[0][1:] == (bool, float, float)
    assert float(f(Box(1.5, False), 0.25)) == 3.25  # a bool is static: traced again
    assert float(f(Box(1.5, False), 0.5)) == 3.5  # so is a bare number
    assert len(seen) == 3
    assert f.__doc__ is None and f.__name__ == "f"


# ------------------------------------------------------------------------------ failed points


def test_failed_points_are_flagged_not_raised():
    """Under vmap a point that cannot be solved is flagged (converged False, a non-`converged`
    status, NaN observables) and does not spoil its neighbours. N = 1e-4 (extreme drag) and
    K_hat = 1e6 (a spring far too stiff for the fixed step count) overflow the integration."""
    weis_fogh = np.array([3.6, 1e-4, 3.6, 3.6])
    reduced_stiffness = np.array([1.2, 1.0, 1e6, 0.8])
    loss = np.array([0.1, 0.0, 0.1, 0.2])
    r = solve_batch(batched(sw.NondimensionalSeries, weis_fogh=weis_fogh,
                            reduced_stiffness=reduced_stiffness, loss=loss))
    bad = np.array([False, True, True, False])
    np.testing.assert_array_equal(r.converged, ~bad)
    ok = np.asarray(r.status == sw.Status.converged)
    assert np.all(~ok[bad]) and np.all(ok[~bad])
    for name in ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh",
                 "reduced_stiffness", "forcing_amplitude", "work_aero", "work_structural",
                 "work_motor_net", "work_motor_positive", "energy_residual"):
        value = getattr(r, name)
        assert np.all(np.isnan(value[bad])), name
        assert np.all(np.isfinite(value[~bad])), name
    # The good neighbours are exactly what they are on their own.
    alone = solve_batch(batched(sw.NondimensionalSeries, weis_fogh=weis_fogh[~bad],
                                reduced_stiffness=reduced_stiffness[~bad], loss=loss[~bad]))
    assert tree_allclose(jax.tree.map(lambda x: x[~bad], r), alone, rtol=1e-12)


@pytest.mark.slow
def test_newton_cap_is_flagged():
    """One Newton iteration cannot reach the periodicity tolerance: flagged, not raised.

    (A single point: the vmapped case is `test_failed_points_are_flagged_not_raised`, and this
    configuration costs a compilation of its own.)
    """
    fields = _random_series(1, seed=3)
    solve = jax.jit(sw.solve_point, static_argnums=1)
    r = solve(_series([fields[k][0] for k in SERIES_FIELDS]), sw.SolverConfig(max_iterations=1))
    assert not bool(r.converged)
    assert bool(r.status == sw.Status.not_converged)
    assert np.isfinite(r.residual) and r.residual > sw.SolverConfig().residual_tol
    assert np.isnan(r.efficiency) and np.isnan(r.wing_amplitude) and np.isnan(r.gain)


# --------------------------------------------------------------------------------- validation

GOOD_SERIES = dict(inertia=0.0115, stiffness=0.416, drag=1.07e-3, loss=0.1, motor_amplitude=0.5,
                   frequency=1.0)
GOOD_PARALLEL = dict(inertia=0.0115, stiffness=0.416, drag=1.07e-3, loss=0.1,
                     torque_amplitude=0.05, frequency=1.0)


@pytest.mark.parametrize(
    "cls, good, field, value",
    [
        (sw.SeriesSpringWing, GOOD_SERIES, "inertia", -1e-3),
        (sw.SeriesSpringWing, GOOD_SERIES, "stiffness", 0.0),
        (sw.SeriesSpringWing, GOOD_SERIES, "frequency", float("nan")),
        (sw.SeriesSpringWing, GOOD_SERIES, "drag", -1e-3),
        (sw.SeriesSpringWing, GOOD_SERIES, "motor_amplitude", 0.0),
        (sw.SeriesSpringWing, GOOD_SERIES, "loss", -0.1),
        (sw.ParallelSpringWing, GOOD_PARALLEL, "inertia", -1e-3),
        (sw.ParallelSpringWing, GOOD_PARALLEL, "stiffness", 0.0),
        (sw.ParallelSpringWing, GOOD_PARALLEL, "frequency", float("nan")),
        (sw.ParallelSpringWing, GOOD_PARALLEL, "drag", -1e-3),
        (sw.ParallelSpringWing, GOOD_PARALLEL, "torque_amplitude", float("inf")),
        (sw.NondimensionalSeries, dict(weis_fogh=3.0, reduced_stiffness=1.0, loss=0.1),
         "weis_fogh", -3.0),
        (sw.NondimensionalParallel, dict(weis_fogh=3.0, reduced_stiffness=1.0, loss=0.1),
         "reduced_stiffness", 0.0),
        (sw.NondimensionalParallel, dict(weis_fogh=3.0, reduced_stiffness=1.0, loss=0.1),
         "loss", float("nan")),
    ],
)
def test_invalid_parameters_raise(cls, good, field, value):
    cls(**good)  # the good point itself is accepted
    with pytest.raises(ValueError, match=field):
        cls(**{**good, field: value})
    # One bad element in a batch is enough.
    batch = {k: np.full(3, v) for k, v in good.items()}
    batch[field][1] = value
    with pytest.raises(ValueError, match=field):
        cls(**{k: jnp.asarray(v) for k, v in batch.items()})


_ARRAY_SERIES = sw.SeriesSpringWing(**{k: jnp.full(2, v) for k, v in GOOD_SERIES.items()})
_ARRAY_NONDIMENSIONAL = sw.NondimensionalSeries(jnp.full(2, 3.0), jnp.full(2, 1.0),
                                                jnp.full(2, 0.1))


@pytest.mark.parametrize("name, call", [
    ("solve_point", lambda: sw.solve_point(_ARRAY_NONDIMENSIONAL)),
    ("solve_point_jit", lambda: sw.solve_point_jit(_ARRAY_SERIES)),
    ("point_timeseries", lambda: sw.point_timeseries(_ARRAY_SERIES)),
    ("floquet_multipliers", lambda: sw.dynamics.floquet_multipliers(_ARRAY_NONDIMENSIONAL)),
    ("resonance", lambda: sw.resonance(_ARRAY_SERIES)),
    ("optimal_stiffness", lambda: sw.optimal_stiffness(_ARRAY_NONDIMENSIONAL)),
    ("minimum_gradient_stiffness", lambda: sw.minimum_gradient_stiffness(_ARRAY_NONDIMENSIONAL)),
    ("efficiency_gradient", lambda: sw.efficiency_gradient(_ARRAY_NONDIMENSIONAL)),
    ("transient", lambda: sw.dynamics.transient(_ARRAY_SERIES, jnp.linspace(0.0, 1.0, 3))),
    ("step_response", lambda: sw.dynamics.step_response(_ARRAY_SERIES, amplitude_ratio=1.2)),
    ("resonant_step_response",
     lambda: sw.dynamics.resonant_step_response(_ARRAY_SERIES, amplitude_ratio=1.2)),
    ("flow_steady_state", lambda: sw.dynamics.flow_steady_state(
        _ARRAY_SERIES, sw.dynamics.Flow(speed=0.1, radius=0.1))),
])
def test_a_model_of_arrays_is_refused_with_its_field_named(name, call):
    """An analysis takes one operating point: a model of arrays gets a `ParameterError`
    naming its first field and pointing to `jax.vmap`, before any solve (it used to fail deep
    in the solver with a broadcasting error)."""
    # (Raised while tracing, JAX appends a note on its traceback filtering to the message.)
    pattern = r"^(inertia|weis_fogh) has shape \(2,\): .*with jax\.vmap"
    with pytest.raises(ValueError, match=pattern):
        call()


def test_valid_edge_values_accepted():
    """Zero drag and zero loss are allowed (they are the linear and undamped limits)."""
    sw.SeriesSpringWing(**{**GOOD_SERIES, "drag": 0.0, "loss": 0.0})
    sw.ParallelSpringWing(**{**GOOD_PARALLEL, "drag": 0.0, "loss": 0.0})


@pytest.mark.parametrize("field, value", [("steps", 2), ("max_iterations", 0), ("rtol", -1.0),
                                          ("residual_tol", float("inf")), ("accuracy", 0.0),
                                          ("max_substeps", 0), ("refinements", -1)])
def test_invalid_solver_config_raises(field, value):
    with pytest.raises(ValueError, match=field):
        sw.SolverConfig(**{field: value})
