"""Exact derivatives (`jax.grad`, `jax.jvp`) against central differences of the scipy reference.

The derivatives of gain and efficiency with respect to EVERY parameter of every model (inertia,
stiffness, drag, loss, drive amplitude, frequency; N, K_hat, gamma) at three damped points per
model kind are central differences of the independent scipy reference (not of the engine), stored
in `tests/reference/points.json` with their own error estimate (Richardson extrapolation of the
`h = 1e-3, 2e-3` relative steps; error = its difference from the `2e-3, 4e-3` extrapolation plus
the reference's noise amplified by `1/h`, typically 1e-8 relative). The engine differentiates the
periodic orbit by the implicit function theorem (Lynch et al., J. R. Soc. Interface 2021, model in
`docs/model.md`); it must agree to `3 x` that error plus `ENGINE_RTOL` relative, the engine's own
discretisation error carried to the derivative (its primal efficiency is good to 5e-8).

All derivatives of one model kind come from one compiled `vmap` call: one linearisation of the
solve, applied to one-hot parameter directions (forward mode, `jax.jvp`'s rules) and transposed
(reverse mode, `jax.grad`'s pass), so both modes are checked on every parameter.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, batched, solve_batch
from reference import GROUPS, load, model_class

import springwing_jax as sw

ENGINE_RTOL = 1e-7


def _entries(form, kind):
    return [e for e in load()["derivatives"] if e["form"] == form and e["kind"] == kind]


def _outputs(kind):
    return ("gain", "efficiency") if kind == "series" else ("efficiency",)


def _models(form, kind):
    """The distinct derivative points of one kind, as one batched model; their fixture indices."""
    entries = _entries(form, kind)
    index = sorted({e["index"] for e in entries})
    by_index = {p["index"]: p for p in load()["points"]}
    names = list(by_index[index[0]]["params"])
    fields = {k: jnp.asarray([by_index[i]["params"][k] for i in index], dtype=jnp.float64)
              for k in names}
    return model_class(form, kind)(**fields), index, names


@functools.cache
def _derivatives_fn(kind):
    """`jit(vmap(...))` of every first derivative of `kind`'s outputs from ONE linearisation of
    `solve_point` (`jax.linearize`, which runs
    the engine's JVP rules): the forward derivatives along each parameter are the linear map
    applied to one-hot directions (what `jax.jvp` computes), the gradient of each output is its
    transpose (`jax.linear_transpose`: the reverse pass of `jax.grad`). One compiled program
    per kind serves both modes' reference tests and, for a batch of the same model class and
    size, `test_grad_against_engine_differences`.

    **Returns:** `{"grad": {output: model of gradients}, "tangent": {output: {field: value}}}`.
    """
    outs = _outputs(kind)

    def values(model):
        r = sw.solve_point(model, FLOOR)
        return jnp.stack([getattr(r, o) for o in outs])

    def derivatives(model):
        _, linear = jax.linearize(values, model)
        paths, treedef = jax.tree_util.tree_flatten_with_path(model)
        names = [path[-1].name for path, _ in paths]

        def along(j):  # the tangent of every output along the j-th parameter
            return linear(jax.tree.unflatten(treedef, [jnp.where(j == i, 1.0, 0.0)
                                                       for i in range(len(names))]))

        tangents = jax.vmap(along)(jnp.arange(len(names)))  # (parameters, outputs)
        transpose = jax.linear_transpose(linear, model)
        rows = jax.vmap(lambda ct: transpose(ct)[0])(jnp.eye(len(outs)))
        return dict(grad={o: jax.tree.map(lambda g, i=i: g[i], rows) for i, o in enumerate(outs)},
                    tangent={o: {n: tangents[j, i] for j, n in enumerate(names)}
                             for i, o in enumerate(outs)})

    return jax.jit(jax.vmap(derivatives))


# `jax.grad` of the Floquet modulus, a program of its own: in `_derivatives_fn` it was about half
# of that program's compile, so it is checked in the slow tier.
_floquet_gradient = jax.jit(jax.vmap(jax.grad(
    lambda m: sw.solve_point(m, FLOOR).floquet_modulus)))


# The non-dimensional series kind runs in the default (fast) tier; every other kind compiles a
# derivative program of its own and is in the slow tier (`tests/conftest.py`).
FAST_GROUP = ("nondimensional", "series")


@pytest.fixture(scope="module", params=[
    pytest.param(g, id="-".join(g), marks=() if g == FAST_GROUP else pytest.mark.slow)
    for g in GROUPS])
def group(request):
    form, kind = request.param
    model, index, names = _models(form, kind)
    return form, kind, index, names, model


@pytest.fixture(scope="module")
def derivatives(group):
    form, kind, index, names, model = group
    return jax.device_get(_derivatives_fn(kind)(model))


def _check(engine, entry, obs):
    ref = entry[obs]
    tol = 3 * ref["error"] + ENGINE_RTOL * abs(ref["value"])
    assert abs(engine - ref["value"]) <= tol, (entry["index"], entry["parameter"], obs,
                                               engine, ref["value"], tol)


def test_every_parameter_has_a_reference(group):
    form, kind, index, names, _ = group
    entries = _entries(form, kind)
    assert len(index) >= 3
    assert {(e["index"], e["parameter"]) for e in entries} == {(i, n) for i in index
                                                               for n in names}


@pytest.mark.slow
def test_grad_against_reference_differences(group, derivatives):
    form, kind, index, names, _ = group
    for entry in _entries(form, kind):
        row = index.index(entry["index"])
        for obs in _outputs(kind):
            _check(float(getattr(derivatives["grad"][obs], entry["parameter"])[row]), entry, obs)


def test_jvp_against_reference_differences(group, derivatives):
    form, kind, index, names, _ = group
    for entry in _entries(form, kind):
        row = index.index(entry["index"])
        for obs in _outputs(kind):
            _check(float(derivatives["tangent"][obs][entry["parameter"]][row]), entry, obs)


# ------------------------------------------------- against central differences of the engine

# The same compiled gradients (`_derivatives_fn`, batches of 3 like the reference's) at points the
# reference does not have: an undamped one among them. SeriesSpringWing points (inertia,
# stiffness, drag, loss, motor amplitude rad, frequency Hz): the paper's middle
# inertia/stiffness, an undamped one, and a stiff, lossy, high-N one.
SERIES_POINTS = [
    dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1, motor_amplitude=0.5,
         frequency=1.0),
    dict(inertia=7.0e-3, stiffness=0.163, drag=1.07e-3, loss=0.0, motor_amplitude=0.35,
         frequency=0.9),
    dict(inertia=23.0e-3, stiffness=0.632, drag=1.07e-3, loss=0.3, motor_amplitude=0.8,
         frequency=1.1),
]
SERIES_FD_FIELDS = ("stiffness", "inertia", "motor_amplitude", "frequency")
# NondimensionalSeries points: the drive is the solved unknown, so the gradient goes through
# the three-unknown root solve (the orbit at unit amplitude changes with the solved drive).
NONDIM_POINTS = [dict(weis_fogh=3.6, reduced_stiffness=1.2, loss=0.1),
                 dict(weis_fogh=1.0, reduced_stiffness=0.6, loss=0.0),
                 dict(weis_fogh=10.0, reduced_stiffness=2.5, loss=0.4)]
FD_STEP = 1e-5  # relative
# Central differences at this step carry ~h^2 truncation and ~1e-14 / h solver noise; measured
# agreement of jax.grad with them is at most 3.1e-9 relative (all points, fields and both
# observables). The tolerance keeps a wide margin over that without hiding an O(h) error.
FD_RTOL = 1e-6


def _engine_differences(points, fields, cls):
    """Central differences of efficiency and gain for each point and field, from one batched
    forward solve (`helpers.solve_batch`, compiled by the other test files anyway)."""
    rows = []
    for p in points:
        for name in fields:
            for sign in (+1, -1):
                rows.append({**p, name: p[name] * (1 + sign * FD_STEP)})
    r = solve_batch(batched(cls, **{k: [q[k] for q in rows] for k in rows[0]}))
    assert np.all(r.converged)
    out = {}
    for obs in ("efficiency", "gain", "floquet_modulus"):
        v = np.asarray(getattr(r, obs)).reshape(len(points), len(fields), 2)
        h = np.array([[2 * p[name] * FD_STEP for name in fields] for p in points])
        out[obs] = (v[..., 0] - v[..., 1]) / h
    return out


@pytest.mark.parametrize("cls, points, fields, outputs", [
    pytest.param(sw.SeriesSpringWing, SERIES_POINTS, SERIES_FD_FIELDS,
                 ("efficiency", "gain", "floquet_modulus"), marks=pytest.mark.slow,
                 id="dimensional-series"),
    pytest.param(sw.NondimensionalSeries, NONDIM_POINTS, ("reduced_stiffness",),
                 ("efficiency",), id="nondimensional-series"),
    pytest.param(sw.NondimensionalSeries, NONDIM_POINTS, ("reduced_stiffness",),
                 ("floquet_modulus",), marks=pytest.mark.slow,
                 id="nondimensional-series-floquet"),
])
def test_grad_against_engine_differences(cls, points, fields, outputs):
    """`jax.grad` of efficiency, gain and the Floquet modulus (the orbit's stability is
    differentiable like the other observables) through the periodic orbit (implicit function
    theorem) against central differences of the engine's own forward solve."""
    model = batched(cls, **{k: [p[k] for p in points] for k in points[0]})
    grads = {}
    if set(outputs) - {"floquet_modulus"}:
        grads = jax.device_get(_derivatives_fn("series")(model)["grad"])
    if "floquet_modulus" in outputs:
        grads["floquet_modulus"] = jax.device_get(_floquet_gradient(model))
    fd = _engine_differences(points, fields, cls)
    for obs in outputs:
        for j, name in enumerate(fields):
            np.testing.assert_allclose(np.asarray(getattr(grads[obs], name)), fd[obs][:, j],
                                       rtol=FD_RTOL, err_msg=f"d {obs} / d {name}")
