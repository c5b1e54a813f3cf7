"""Shared test helpers: an independent scipy reference and tolerance helpers."""

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import springwing_jax as sw


def tree_allclose(x, y, *, rtol=1e-10, atol=1e-12):
    leaves_x, tree_x = jax.tree.flatten(x)
    leaves_y, tree_y = jax.tree.flatten(y)
    if tree_x != tree_y:
        return False
    return all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol, equal_nan=True)
        for a, b in zip(leaves_x, leaves_y)
    )


def scipy_reference(series, inertia, stiffness, drag, loss, drive, frequency, *,
                    settle_tol=1e-11, max_periods=20000, samples=20000):
    """Independent reference: `solve_ivp(DOP853, rtol=1e-10, atol=1e-12)` of the DIMENSIONAL
    equations of docs/model.md §2, integrated period by period from rest until the state at the
    period boundary repeats to `settle_tol` (relative), then measured on the last period with
    dense output. Written from the spec, sharing no code with the package.

    Returns a dict: amplitude, phase, gain (series), efficiency, work_aero, work_struct,
    work_net, work_pos, periods.
    """
    w = 2 * np.pi * frequency
    period = 1 / frequency
    c_struct = loss * stiffness / w

    def motor(t):
        return drive * np.sin(w * t), drive * w * np.cos(w * t)

    def rhs(t, y):
        th, om = y
        if series:
            ph, phd = motor(t)
            torque = stiffness * (ph - th) + c_struct * (phd - om)
            acc = (torque - drag * abs(om) * om) / inertia
        else:
            acc = (drive * np.sin(w * t) - stiffness * th - c_struct * om
                   - drag * abs(om) * om) / inertia
        return [om, acc]

    y = np.zeros(2)
    t0 = 0.0
    scale = None
    for n in range(max_periods):
        sol = solve_ivp(rhs, (t0, t0 + period), y, method="DOP853", rtol=1e-10, atol=1e-12)
        y_new = sol.y[:, -1]
        scale = np.max(np.abs(sol.y), axis=1)
        change = np.max(np.abs(y_new - y) / scale)
        y, t0 = y_new, t0 + period
        if change < settle_tol and n > 3:
            break
    else:
        raise RuntimeError("reference did not settle")
    sol = solve_ivp(rhs, (t0, t0 + period), y, method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True)
    # Fine uniform sampling of the last period, periodic trapezoid (spectrally accurate for the
    # smooth Fourier integrals; kinks resolved by the sheer sample count).
    t = t0 + np.arange(samples) * period / samples
    th, om = sol.sol(t)
    dt = period / samples
    s, c = np.sin(w * t), np.cos(w * t)
    a = 2 / samples * np.sum(th * s)
    b = 2 / samples * np.sum(th * c)
    amp, phase = np.hypot(a, b), np.arctan2(b, a)
    if series:
        ph, phd = motor(t)
        torque = stiffness * (ph - th) + c_struct * (phd - om)
        power = torque * phd
        struct = c_struct * (phd - om) ** 2
    else:
        power = drive * np.sin(w * t) * om
        struct = c_struct * om**2
    aero = drag * np.abs(om) ** 3
    out = dict(
        amplitude=amp,
        phase=phase,
        work_aero=np.sum(aero) * dt,
        work_struct=np.sum(struct) * dt,
        work_net=np.sum(power) * dt,
        work_pos=_rectified(t, power, dt),
        periods=n + 1,
    )
    out["efficiency"] = out["work_aero"] / out["work_pos"]
    if series:
        out["gain"] = amp / drive
    return out


def _rectified(t, power, dt):
    """Integral of max(P, 0) with the zero crossings located by linear interpolation."""
    p = np.append(power, power[0])
    total = 0.0
    for p0, p1 in zip(p[:-1], p[1:]):
        if p0 >= 0 and p1 >= 0:
            total += 0.5 * (p0 + p1) * dt
        elif p0 > 0 > p1 or p1 > 0 > p0:
            frac = p0 / (p0 - p1) if p0 > 0 else p1 / (p1 - p0)
            total += 0.5 * max(p0, p1) * frac * dt
    return total


# ---------------------------------------------------------------------------------------------
# Batched solves that share ONE compilation per model class across all test files.
#
# Compiling `jit(vmap(solve_point))` costs several seconds per (model class, batch size, config)
# on the 2-core test machine, far more than running it. Every batch is therefore padded to the
# same length `BATCH` (with copies of its first point) and cut back after the solve, so each
# model class compiles once for the whole session whatever the size of the batch a test needs.
# ---------------------------------------------------------------------------------------------

BATCH = 256

FLOOR = sw.SolverConfig(refinements=0)
"""The engine at its floor resolution alone (no re-solve at a finer one), for the tests of the
physics at comfortable points: there the default configuration gives bitwise the same values and
gradients (`test_accuracy.py::test_default_equals_the_floor_where_no_point_is_refined`), and this
one does not compile the refined solve (a program two to four times the size of the rest)."""

_solve_batched = jax.jit(jax.vmap(sw.solve_point, in_axes=(0, None)))


def solve_batch(model, config=None):
    """`vmap(solve_point)` over a model whose fields are 1-D arrays of one length `n <= BATCH`, with
    `config` (default `FLOOR`: the tests that use it are of comfortable points).

    **Returns:** the `PointResult` with leaves of length `n`, as numpy arrays.
    """
    config = FLOOR if config is None else config
    leaves = [np.asarray(x, dtype=np.float64) for x in jax.tree.leaves(model)]
    n = leaves[0].shape[0]
    if not all(x.shape == (n,) for x in leaves) or n > BATCH:
        raise ValueError(f"solve_batch needs 1-D fields of one length <= {BATCH}")

    def pad(x):
        x = np.asarray(x, dtype=np.float64)
        return jnp.asarray(np.concatenate([x, np.full(BATCH - n, x[0])]))

    padded = jax.tree.map(pad, model)
    result = _solve_batched(padded, config)
    return jax.tree.map(lambda x: np.asarray(x)[:n], result)


def batched(cls, **fields):
    """A model of class `cls` whose fields are float64 arrays (of one shape) built from `fields`."""
    return cls(**{k: jnp.asarray(np.asarray(v, dtype=np.float64)) for k, v in fields.items()})


def dimensional_equivalent(series, weis_fogh, reduced_stiffness, loss, forcing_amplitude, *,
                           inertia, frequency, wing_amplitude):
    """Dimensional parameters whose steady state is the non-dimensional point `(N, K_hat, gamma)`
    at wing amplitude `wing_amplitude`, given that point's forcing amplitude `A`.

    docs/model.md §3: `Gamma = I / (N th0)`, `k = K_hat I w^2`; the drive is the motor amplitude
    `A th0` (series) or the torque `A I th0 w^2` (parallel). Arguments broadcast.

    **Returns:** a dict of the dimensional model's fields, as float64 numpy arrays.
    """
    n, k_hat, gamma, a, inertia, f, th0 = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in
          (weis_fogh, reduced_stiffness, loss, forcing_amplitude, inertia, frequency,
           wing_amplitude))
    )
    w = 2 * np.pi * f
    out = dict(inertia=inertia, stiffness=k_hat * inertia * w**2, drag=inertia / (n * th0),
               loss=gamma, frequency=f)
    if series:
        out["motor_amplitude"] = a * th0
    else:
        out["torque_amplitude"] = a * inertia * th0 * w**2
    return out


def random_dimensional(rng, n, series):
    """Fields of `n` random dimensional points (series or parallel) with random units, inside the
    validated box: K_hat log-uniform in [0.2, 5], the canonical drag `c = Gamma s / I` (s the
    drive's angle scale) log-uniform in [0.03, 3], which puts the emergent N over roughly
    [0.3, 30], and gamma uniform in [0, 0.5] with a quarter of the points exactly undamped."""
    inertia = np.exp(rng.uniform(np.log(1e-4), np.log(1.0), n))
    frequency = np.exp(rng.uniform(np.log(0.3), np.log(20.0), n))
    w = 2 * np.pi * frequency
    k_hat = np.exp(rng.uniform(np.log(0.2), np.log(5), n))
    c = np.exp(rng.uniform(np.log(0.03), np.log(3.0), n))
    loss = np.where(rng.uniform(size=n) < 0.25, 0.0, rng.uniform(0, 0.5, n))
    fields = dict(inertia=inertia, stiffness=k_hat * inertia * w**2, loss=loss,
                  frequency=frequency)
    if series:
        drive = rng.uniform(0.1, 1.2, n)  # rad
        fields.update(motor_amplitude=drive, drag=c * inertia / drive)
    else:
        drive = inertia * w**2 * rng.uniform(0.05, 2.0, n)  # N m
        fields.update(torque_amplitude=drive, drag=c * inertia**2 * w**2 / drive)
    return fields


def wrapped(angle):
    """Angle difference wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


def cli(argv, capsys):
    """Run `springwing ARGV` in-process: (exit status, stdout, stderr)."""
    try:
        _cli_main()([str(a) for a in argv])
        code = 0
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def cli_flags(params):
    """The CLI flags `--name value` of a parameter dict (the motor amplitude in degrees, as the
    CLI takes it)."""
    out = []
    for key, value in params.items():
        if key == "motor_amplitude":
            value = np.degrees(value)
        out += [f"--{key.replace('_', '-')}", repr(float(value))]
    return out


def cli_json(argv, capsys):
    """`springwing ARGV` in-process, which must succeed: its JSON output."""
    import json

    code, out, err = cli(argv, capsys)
    assert code == 0, err
    return json.loads(out)


def assert_served_by_its_export(argv, capsys, monkeypatch, prefix):
    """Run the interactive command `argv` twice with the session's cache: the first run stores
    (or finds) its exported, pre-traced function `prefix-*.jaxexport`, the second is served by
    it (`jax.export.export` never called) with the same JSON. **Returns** that JSON.

    The source hash is pinned for the two runs: a package file edited meanwhile (a shared
    development checkout) must not look like a changed engine. Invalidation by a source change
    is tested in test_cli_analyses.py."""
    from springwing_jax import _exported

    source_hash = _exported._source_hash()
    monkeypatch.setattr(_exported, "_source_hash", lambda: source_hash)
    first = cli_json(argv, capsys)
    cache = Path(os.environ["SPRINGWING_CACHE_DIR"])
    assert any(p.name.startswith(f"{prefix}-") and source_hash in p.name
               for p in cache.glob("*.jaxexport")), sorted(p.name for p in cache.iterdir())
    calls = []
    original = _exported.jax.export.export

    def counting(*a, **k):
        calls.append(a)
        return original(*a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_exported.jax.export, "export", counting)
        second = cli_json(argv, capsys)
    assert calls == [], "the stored export was traced again"
    assert second == first
    return first


def assert_one_line_error(code, out, err, *fragments):
    assert code == 2, (code, err)
    assert out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("springwing: error: "), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def _cli_main():
    from springwing_jax.cli import main

    return main


def compile_cache_in_tmp(tmp_path_factory):
    """Fixture body: the test session's compilation cache folder (made empty at the start of the
    session by conftest.py, shared by both xdist workers, the CLI in-process and in
    subprocesses, and dask workers), with `SPRINGWING_CACHE_DIR` pointing at it for the module.
    A compilation one process made is reused by the next (speed only)."""
    cache = Path(os.environ["SPRINGWING_TEST_SESSION_CACHE"])
    mp = pytest.MonkeyPatch()
    mp.setenv("SPRINGWING_CACHE_DIR", str(cache))
    yield cache
    mp.undo()


def file_tree(root):
    """Every file under `root`, as `{path relative to root: its bytes}`: two trees compare equal
    when they hold the same files, byte for byte."""
    root = Path(root)
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def slow_except(names, keep):
    """`names` as `parametrize` values, each not in `keep` marked `slow`: a per-kind check that
    keeps some kinds in the default tier and runs the others in the slow one (`.ci/run`)."""
    return [n if n in keep else pytest.param(n, marks=pytest.mark.slow) for n in names]
