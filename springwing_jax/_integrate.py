"""Fixed-step explicit Runge-Kutta integration as a `jax.lax.scan`.

Why not `diffrax.diffeqsolve` on the hot path: the shooting solve differentiates the one-period
flow in forward mode (its Jacobian) and the gradients of observables need reverse mode through
the same flow. `diffeqsolve`'s checkpointed while-loop supports only reverse mode, its
`ForwardMode` only forward mode, while a fixed-length `scan` supports both; for a system this
small it also avoids `diffeqsolve`'s per-step overhead (the two are compared on the shooting
problem by `benchmarks/w5_hot_path.py`; results in benchmarks/README.md). Diffrax's adaptive
solvers remain the tool for the naive baseline in `benchmarks/`, and its Dopri8 tableau is the
method used here.

The step count is a fixed Python integer, so a jitted solve never recompiles for new parameter
values. Steps are aligned with the wing's velocity reversals by the shooting section (see
`_steady.py`), which keeps the non-smooth drag `|v| v` from costing the method its order.

XLA:CPU computes every carried array of the scan in its own loop fusion, and each fusion repeats
the stage chain it depends on; the loop is bound by the instructions of those fusions (about 540
per point per step with 256-bit vectors, most of them register spills and constant broadcasts),
not by memory traffic or the loop's own overhead (`benchmarks/README.md`, W2R). Two things cut
them, results unchanged: the carry is packed in complex pairs (two fusions instead of four for
the shooting states; the arithmetic stays real), and `compiler_options()` asks XLA:CPU for
512-bit vectors, whose 32 registers spill less. Together 2x on the W2 solve; the option applies
only to a `jax.jit` that is given it.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_batching import custom_vmap

from ._tracing import anchor, carried_like

# XLA:CPU's vector width for the package's jitted solves: AVX-512 (where the CPU has it; on an
# older CPU LLVM falls back to narrower vectors). The default, 256 bits, leaves the Runge-Kutta
# fusions spilling registers; results are bitwise the same (benchmarks/README.md, W2R).
_CPU_OPTIONS = {"xla_cpu_prefer_vector_width": 512}


def compiler_options(backend=None):
    """Compile options for a `jax.jit` of the engine on `backend` (default: JAX's default
    backend): `jax.jit(jax.vmap(sw.solve_point), compiler_options=sw.compiler_options())`.
    Empty except on a CPU, where they ask XLA for 512-bit vectors: bitwise the same results
    (`tests/test_transforms.py`), and about 1.6x faster solves of a batch on a CPU with AVX-512.
    On one with AVX2 only they change nothing (`python -m benchmarks.studies.chunk_options`).

    A compile option is per executable: it applies to the `jax.jit` that is given it, and a
    solve traced inside a caller's own `jax.jit` runs with the caller's options.
    """
    backend = jax.default_backend() if backend is None else backend
    return dict(_CPU_OPTIONS) if backend == "cpu" else {}


def tableau_from_diffrax(solver_cls):
    """The explicit Butcher tableau of a diffrax Runge-Kutta solver class as `(a, b, c)`:
    nested tuples of Python floats (static, hashable).

    Trailing stages that only serve diffrax's error estimate or FSAL (zero weight in the
    solution) are dropped, since the fixed-step solution never needs them.
    """
    tab = solver_cls.tableau
    b = [float(x) for x in tab.b_sol]
    c = [0.0] + [float(x) for x in tab.c]
    a = [()] + [tuple(float(x) for x in row) for row in tab.a_lower]
    while b and b[-1] == 0.0:
        b.pop()
    n = len(b)
    return tuple(a[:n]), tuple(b), tuple(c[:n])


def rk_step(rates, phase, stage_rotations, y, h, tableau):
    """One explicit Runge-Kutta step of `y' = rates(sc, y)` for a state tuple `y`.

    `phase = (sin t, cos t)` at the step start; `stage_rotations[i] = (sin, cos)` of the stage
    offsets `c_i h`, so each stage's phase is a rotation, not a new sine evaluation.
    """
    a, b, _ = tableau
    s0, c0 = phase
    add, mul = jax.lax.add, jax.lax.mul
    ks = []
    for i, ai in enumerate(a):
        yi = y
        for aij, kj in zip(ai, ks):
            if aij != 0.0:
                yi = tuple(add(u, mul(h * aij, k)) for u, k in zip(yi, kj))
        sd, cd = stage_rotations[i]
        ks.append(rates((add(mul(s0, cd), mul(c0, sd)), jax.lax.sub(mul(c0, cd), mul(s0, sd))), yi))
    out = y
    for bi, ki in zip(b, ks):
        if bi != 0.0:
            out = tuple(add(u, mul(h * bi, k)) for u, k in zip(out, ki))
    return out


def _pack(y):
    """Pairs of real states as complex arrays `y[0] + i y[1], y[2] + i y[3], ...` (an odd last
    state stays real): the scan's carry."""
    out = tuple(jax.lax.complex(y[k], y[k + 1]) for k in range(0, len(y) - 1, 2))
    return out + ((y[-1],) if len(y) % 2 else ())


def _unpack(z, n):
    """The `n` real states of a `_pack`ed carry."""
    out = []
    for u in z:
        out += [jnp.real(u), jnp.imag(u)] if jnp.iscomplexobj(u) else [u]
    return tuple(out[:n])


class Refined(eqx.Module):
    """A finer resolution of a point (docs/model.md §5.10): each of the `steps` Runge-Kutta steps
    split into `substeps` equal substeps.

    `steps` and `max_substeps` are static; `substeps` is a traced integer (one per point under
    `vmap`, `1 <= substeps <= max_substeps`), so one compiled program integrates every
    resolution up to `steps * max_substeps`. Given as the `steps` of `integrate`.
    """

    substeps: jnp.ndarray
    steps: int = eqx.field(static=True)
    max_substeps: int = eqx.field(static=True)


# Substeps are run in blocks of this many; a block that no point of the batch needs is skipped
# by one `lax.cond` (`_refined_scan`).
_SUBSTEP_BLOCK = 16


def steps_of(steps):
    """The outer (node-to-node) step count of a resolution: `steps`, or `Refined.steps`."""
    return steps.steps if isinstance(steps, Refined) else steps


def integrate(rates, t0, y0, t1_minus_t0, steps, tableau, save_nodes=False, accumulate=None):
    """Integrate `y' = rates((sin t, cos t), y)` over `[t0, t0 + length]` in `steps` equal steps.

    `length` (`t1_minus_t0`) is a Python number on the engine's paths, so that every step's
    phase offset and stage rotation is a constant. It may instead be an array (traced, of the
    states' shape: one span per point under `vmap`), for a span only known at run time (the
    step response's piece up to the drive's change); the step, its stage rotations and the
    steps' phase offsets are then computed from it, at the cost of `steps + len(c)` sines and
    cosines per point. The state is a tuple of arrays.

    `save_nodes`: `True` for every state at the nodes, or an integer `k` for the first `k`
    states only (stacking the nodes is memory traffic: the observables pass needs 2 of its 11).

    `steps` may also be a `Refined` resolution (with a Python-number length): every step is then
    `substeps` Runge-Kutta substeps (`_refined_scan`), and the nodes saved are the `steps + 1`
    outer ones, so the outputs have the same shapes at every resolution. `accumulate`, only with
    a `Refined` resolution, is a function `(phase, y_start, y_end, h) -> tuple of scalars` of each
    substep whose sums over the span are returned after the final state.

    **Returns:** the final state, and if `save_nodes` the saved states at all `steps + 1`
    nodes (a tuple of arrays of shape `(steps + 1,)`), then the sums of `accumulate`.
    """
    if isinstance(steps, Refined):
        return _refined_scan(rates, t0, y0, t1_minus_t0, steps, tableau, save_nodes, accumulate)
    if accumulate is not None:
        raise ValueError("integrate: `accumulate` needs a Refined resolution")
    c = np.asarray(tableau[2])
    if isinstance(t1_minus_t0, (int, float)):
        h = t1_minus_t0 / steps
        stage_rot = tuple((float(np.sin(ci * h)), float(np.cos(ci * h))) for ci in c)
        offsets = h * np.arange(steps)
        xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))
    else:
        h = jnp.asarray(t1_minus_t0, float) / steps
        stage_rot = tuple((jnp.sin(ci * h), jnp.cos(ci * h)) for ci in c)
        offsets = jnp.arange(steps, dtype=h.dtype).reshape((steps,) + (1,) * h.ndim) * h
        xs = (jnp.sin(offsets), jnp.cos(offsets))
    s0, c0 = jnp.sin(t0), jnp.cos(t0)
    # Every state starts traced like all of them and the start time (`_tracing.py`): one
    # trace of the body under vmap and jvp, not one more per constant start.
    ref = anchor(y0, t0)
    y0 = tuple(carried_like(u, ref) for u in y0)
    n = len(y0)
    # The carry is packed in complex pairs (the arithmetic stays real): XLA:CPU computes each
    # carried array in its own loop fusion, every one repeating the Runge-Kutta stage chain, so
    # pairs halve that repetition (see the module docstring for what it buys).

    saved = n if save_nodes is True else int(save_nodes)
    packed_saved = (saved + 1) // 2  # the packed arrays that hold the first `saved` states

    def body(z, x):
        sd, cd = x
        phase = (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
        z_next = _pack(rk_step(rates, phase, stage_rot, _unpack(z, n), h, tableau))
        return z_next, (z_next[:packed_saved] if saved else None)

    # Reverse mode recomputes each step from its start state instead of storing every stage:
    # on a CPU the stored stages' memory traffic costs more than the flops (a W4 gradient went
    # from 46 to 27 us per point). Forward mode (the shooting Jacobian) is unaffected.
    z1, zs = jax.lax.scan(jax.checkpoint(body), _pack(tuple(y0)), xs)
    y1 = _unpack(z1, n)
    if saved:
        ys = _unpack(zs, saved)
        return y1, tuple(jnp.concatenate([u[None], us]) for u, us in zip(y0[:saved], ys))
    return y1


def _batch_max_impl(m):
    return m


_batch_max = custom_vmap(_batch_max_impl)


@_batch_max.def_vmap
def _batch_max_rule(axis_size, in_batched, m):
    (batched,) = in_batched
    return (jnp.max(m, axis=0) if batched else m), False


def batch_max(m):
    """The largest value of the integer `m` over every `vmap` batch it is in (unbatched: `m`).

    A `lax.cond` on it stays a branch under `vmap` (a batched predicate would turn it into a
    `select` that runs both branches for every point): what lets a batch skip a refinement no
    point of it needs. `m` carries no derivative (an integer).
    """
    return _batch_max(jax.lax.stop_gradient(m))


def _refined_scan(rates, t0, y0, length, res, tableau, save_nodes, accumulate):
    """`integrate` at a `Refined` resolution: `res.steps` outer steps of `res.substeps`
    substeps each.

    Substeps run in blocks of `_SUBSTEP_BLOCK` inside each outer step, `max_substeps` in all;
    a block whose index no point of the batch reaches is skipped by a `lax.cond` on the
    batch's largest substep count (`batch_max`), and a point takes only its own substeps (a
    `where` on its count), so each point's result does not depend on the batch it is in. The
    drive phase is set exactly at every outer node and rotated by the substep inside it.
    Reverse-mode differentiable (scans and conds, each substep rematerialised).
    """
    if not isinstance(length, (int, float)):
        raise ValueError("integrate: a Refined resolution needs a Python-number span")
    steps, m_max = res.steps, res.max_substeps
    blocks = -(-m_max // _SUBSTEP_BLOCK)
    a, b, c = tableau
    ref = anchor(y0, t0)
    y0 = tuple(carried_like(u, ref) for u in y0)
    n = len(y0)
    sub = jnp.clip(jnp.asarray(res.substeps).astype(jnp.int32), 1, m_max)
    sub_all = batch_max(sub)
    h = (length / steps) / sub.astype(jnp.result_type(float))
    stage_rot = tuple((jnp.sin(ci * h), jnp.cos(ci * h)) for ci in c)
    rot = (jnp.sin(h), jnp.cos(h))
    offsets = (length / steps) * np.arange(steps)
    xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))
    s0, c0 = jnp.sin(t0), jnp.cos(t0)
    n_acc = 0 if accumulate is None else len(accumulate(
        (s0, c0), y0, y0, h))
    acc0 = tuple(carried_like(jnp.zeros_like(h), ref) for _ in range(n_acc))

    def substep(k, carry):
        y, phase, acc = carry
        y1 = rk_step(rates, phase, stage_rot, y, h, tableau)
        active = k < sub
        if accumulate is not None:
            acc = tuple(s + jnp.where(active, d, 0.0)
                        for s, d in zip(acc, accumulate(phase, y, y1, h)))
        phase1 = (phase[0] * rot[1] + phase[1] * rot[0], phase[1] * rot[1] - phase[0] * rot[0])
        keep = lambda new, old: jnp.where(active, new, old)  # noqa: E731
        return (tuple(map(keep, y1, y)), tuple(map(keep, phase1, phase)), acc)

    def block(carry, j):
        def run(carry):
            def body(carry, i):
                return substep(j * _SUBSTEP_BLOCK + i, carry), None
            ks = jnp.arange(_SUBSTEP_BLOCK, dtype=jnp.int32)
            return jax.lax.scan(jax.checkpoint(body), carry, ks)[0]
        return jax.lax.cond(j * _SUBSTEP_BLOCK < sub_all, run, lambda carry: carry, carry), None

    # Rematerialised at every level (outer step, block, substep): reverse mode then stores a
    # carry per outer step, per block of one step and per substep of one block, not one per
    # substep of the whole span (`max_substeps` of them per step, whether run or skipped).
    block = jax.checkpoint(block)

    @jax.checkpoint
    def outer(carry, x):
        z, acc = carry
        sd, cd = x
        phase = (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
        js = jnp.arange(blocks, dtype=jnp.int32)
        y, _, acc = jax.lax.scan(block, (_unpack(z, n), phase, acc), js)[0]
        z_next = _pack(y)
        return (z_next, acc), (z_next if save_nodes else None)

    (z1, acc), zs = jax.lax.scan(outer, (_pack(tuple(y0)), acc0), xs)
    y1 = _unpack(z1, n)
    out = (y1,)
    if save_nodes:
        saved = n if save_nodes is True else int(save_nodes)
        ys = _unpack(zs, saved)
        out += (tuple(jnp.concatenate([u[None], us]) for u, us in zip(y0[:saved], ys)),)
    if accumulate is not None:
        out += (acc,)
    return out[0] if len(out) == 1 else out
