"""Coulomb bearing friction (docs/model.md §2.5, §5.11): against the independent scipy reference
(`tests/reference/friction.json`, made by `tests/reference/friction.py`: the hybrid sliding /
stuck system integrated by events, Newton on the full-period map), the energy balance with the
friction's work, sticking flagged, derivatives by friction, bad input, the sweep keys and the CLI
flag, and the absent term: a model without friction is the program it was before the term.
"""

import json
import os
import tomllib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, batched, cli, solve_batch

import springwing_jax as sw
from springwing_jax._observable import as_array
from springwing_jax.sweep import SweepError, parse_sweep

HERE = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(HERE, "reference", "friction.json")) as _f:
    REFERENCE = json.load(_f)["points"]

# docs/model.md §7's accuracy: 1e-8 relative in gain, amplitude and works, 1e-8 rad in phase,
# 5e-8 in efficiency. Measured: 1.5e-12 (amplitude), 6e-13 rad (phase), 6e-10 (efficiency,
# worst where the reference leaves a kink of max(P, 0) to its step control), 2e-10 (friction
# work), and the Floquet modulus within 1.8e-7 relative of the reference's central-difference
# monodromy (whose own error is about rtol / step = 1e-6 of its entries). Without the
# saltation at the reversals the modulus is wrong by far more (the velocity perturbation is
# scaled by (|R| - f) / (|R| + f) at every reversal).
RTOL = 1e-8
PHASE_ATOL = 1e-8
EFFICIENCY_RTOL = 5e-8
FLOQUET_TOL = 1e-5


def _model(p, friction=True):
    kw = dict(friction=p["friction"]) if friction else {}
    if p["model"] == "series":
        return sw.SeriesSpringWing(p["inertia"], p["stiffness"], p["drag"], p["loss"],
                                   p["motor_amplitude"], p["frequency"], **kw)
    return sw.ParallelSpringWing(p["inertia"], p["stiffness"], p["drag"], p["loss"],
                                 p["torque_amplitude"], p["frequency"], **kw)


def _batch(kind):
    """The reference points of one model kind, as one batched model and the reference rows."""
    rows = [p for p in REFERENCE if p["inputs"]["model"] == kind]
    fields = ["inertia", "stiffness", "drag", "loss",
              "motor_amplitude" if kind == "series" else "torque_amplitude", "frequency",
              "friction"]
    cls = sw.SeriesSpringWing if kind == "series" else sw.ParallelSpringWing
    return batched(cls, **{k: [p["inputs"][k] for p in rows] for k in fields}), rows


@pytest.fixture(scope="module", params=["series", "parallel"])
def solved(request):
    model, rows = _batch(request.param)
    return solve_batch(model), rows


def _check_reference(r, rows, moving):
    for i in np.flatnonzero(moving):
        ref = rows[i]["reference"]
        assert bool(r.converged[i]), rows[i]["inputs"]
        np.testing.assert_allclose(r.wing_amplitude[i], ref["amplitude"], rtol=RTOL)
        np.testing.assert_allclose(r.phase[i], ref["phase"], rtol=0, atol=PHASE_ATOL)
        np.testing.assert_allclose(r.efficiency[i], ref["efficiency"], rtol=EFFICIENCY_RTOL)
        for name in ("work_aero", "work_motor_net", "work_friction"):
            np.testing.assert_allclose(getattr(r, name)[i], ref[name], rtol=RTOL, err_msg=name)
        np.testing.assert_allclose(r.work_structural[i], ref["work_structural"], rtol=RTOL,
                                   atol=1e-14)
        np.testing.assert_allclose(r.work_motor_positive[i], ref["work_motor_positive"],
                                   rtol=EFFICIENCY_RTOL)
        if "gain" in ref:
            np.testing.assert_allclose(r.gain[i], ref["gain"], rtol=RTOL)
        np.testing.assert_allclose(r.floquet_modulus[i], ref["floquet_modulus"],
                                   rtol=FLOQUET_TOL, atol=FLOQUET_TOL)


def test_reference_agreement(solved):
    """At the floor resolution (16 steps, no refinement), every sliding point whose error
    estimate is within the accuracy agrees with the reference. Near the sticking threshold
    (2% below it) the wing dwells at its reversals (the net torque there barely exceeds the
    friction): 16 steps leave the series point 1.9e-7 wrong in efficiency, which its error
    estimate (2.4e-7) reports, so the default configuration refines it
    (`test_reference_agreement_at_the_default_configuration`); the parallel one is 1.9e-8
    wrong, estimate 2.0e-8, within the accuracy."""
    r, rows = solved
    moving = np.array([p["reference"]["stuck_fraction"] == 0 for p in rows])
    fine = moving & (r.error_estimate <= sw.SolverConfig().accuracy)
    assert fine.sum() >= 4 and np.all(r.converged[moving])
    _check_reference(r, rows, fine)
    coarse = moving & ~fine
    assert np.all([rows[i]["inputs"]["frequency"] < 0.35 for i in np.flatnonzero(coarse)])


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["series", "parallel"])
def test_reference_agreement_at_the_default_configuration(kind):
    """With the default configuration (the resolution chosen per point, docs/model.md §5.10)
    every sliding reference point agrees, the ones near the sticking threshold included."""
    model, rows = _batch(kind)
    r = solve_batch(model, sw.SolverConfig())
    moving = np.array([p["reference"]["stuck_fraction"] == 0 for p in rows])
    assert np.all(r.converged[moving])
    _check_reference(r, rows, moving)


def test_sticking_is_flagged_where_the_reference_sticks(solved):
    """Every point at which the reference's wing spends time stuck is flagged `sticking` with
    NaN observables, and every one at which it does not converges: including the pairs 2%
    either side of the friction at which the wing starts to stick."""
    r, rows = solved
    stuck = np.array([p["reference"]["stuck_fraction"] > 0 for p in rows])
    assert stuck.sum() >= 2
    status = np.asarray(r.status._value)
    np.testing.assert_array_equal(status[stuck], int(sw.Status.sticking._value))
    assert np.all(np.isnan(r.gain[stuck])) and np.all(np.isnan(r.efficiency[stuck]))
    assert not np.any(r.converged[stuck])
    assert np.all(r.converged[~stuck])


def test_energy_balance_with_friction(solved):
    """`W_motor_net = W_aero + W_struct + W_friction` (M10 with the friction's work), each a
    separate quadrature; and the friction's work is `4 f th_r`, `th_r` the angle at the
    reversal (the wing travels `2 th_r` each half period against the constant torque `f`)."""
    r, rows = solved
    ok = np.asarray(r.converged)
    assert np.all(np.abs(r.energy_residual[ok]) < 1e-8)
    model, _ = _batch(rows[0]["inputs"]["model"])
    reversal = np.abs(np.asarray(_reversal_angle(model)))
    np.testing.assert_allclose(r.work_friction[ok], 4 * np.asarray(model.friction)[ok]
                               * reversal[ok], rtol=1e-10)


@jax.jit
def _reversal_angle(model):
    """The wing angle (rad) at the velocity reversal that starts the steady half period."""
    return jax.vmap(lambda m: sw.steady_state(m, FLOOR).angle_start * m.angle_scale())(model)


def test_zero_friction_is_the_absent_term_to_the_last_bit():
    """`friction=0.0` given explicitly puts the term in (a traced zero: the friction's states,
    its Jacobian column and its operations are all in the program, each adding an exact zero).
    Its results are bitwise those of the model without the term, at a few points of both
    dimensional kinds, except the rectified motor work (and so the efficiency), which XLA sums
    differently in the larger fused program: within 2 ulp (measured: 1 ulp at one point of
    eight), and the error estimate. The estimate's check sums, interval by interval, the
    differences of two net works that agree to about 1e-9 of the rectified work `W+`, so the
    programs' roundings of those works reach it whole: within 1e-15 of `W+` (absolute, the
    estimate being relative to `W+`). The program WITHOUT the term is the
    old one, operation for operation (`test_absent_term_traces_no_friction`)."""
    f = np.array([0.6, 0.93, 1.5, 3.0])
    common = dict(inertia=np.full(4, 11.5e-3), stiffness=np.full(4, 0.416),
                  drag=np.full(4, 1.07e-3), loss=np.array([0.1, 0.1, 0.0, 0.3]), frequency=f)
    summed = ("efficiency", "work_motor_positive")
    for cls, drive in ((sw.SeriesSpringWing, dict(motor_amplitude=np.full(4, 0.5))),
                       (sw.ParallelSpringWing, dict(torque_amplitude=np.full(4, 0.05)))):
        absent = solve_batch(batched(cls, **common, **drive))
        zero = solve_batch(batched(cls, **common, **drive, friction=np.zeros(4)))
        assert np.all(absent.converged)
        for name in sw.observables(sw.PointResult):
            a, z = (np.asarray(as_array(getattr(r, name))) for r in (absent, zero))
            if name in summed:
                np.testing.assert_array_less(np.abs(a - z), 2.5 * np.spacing(np.abs(a)))
            elif name == "error_estimate":
                np.testing.assert_array_less(np.abs(a - z), 1e-15)
            else:
                np.testing.assert_array_equal(a, z, err_msg=f"{cls.__name__}.{name}")
        np.testing.assert_array_equal(absent.work_friction, 0.0)


@pytest.mark.parametrize("cls", [sw.SeriesSpringWing, sw.NondimensionalParallel])
def test_absent_term_traces_no_friction(cls):
    """Without friction nothing of the term is traced: the program has no `sign` (the friction's
    direction), which the model with friction has. (`python -m benchmarks.studies.absent_term
    OLD NEW` compares the whole programs and their results with an older checkout.)"""
    if cls is sw.SeriesSpringWing:
        base, extra = (11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9), dict(friction=0.004)
    else:
        base, extra = (3.0, 1.1, 0.1), dict(reduced_friction=0.05)
    without = str(jax.make_jaxpr(lambda m: sw.solve_point(m, FLOOR).efficiency)(cls(*base)))
    with_ = str(jax.make_jaxpr(lambda m: sw.solve_point(m, FLOOR).efficiency)(
        cls(*base, **extra)))
    assert " sign " not in without and "sign" not in without.replace("signed", "")
    assert "sign" in with_


@pytest.mark.slow
def test_gradient_by_friction_against_central_differences():
    """`jax.grad` of gain and efficiency by the friction (implicit function theorem, the friction
    a column of the residual's exact Jacobian) against central differences of the solve."""
    def model(f):
        return sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9, friction=f)

    def outputs(f):
        r = sw.solve_point(model(f), FLOOR)
        return jnp.stack([r.gain, r.efficiency])

    f0, h = 0.004, 1e-5
    jac = jax.jit(jax.jacrev(outputs))(f0)
    fwd = jax.jit(outputs)
    fd = (fwd(f0 + h) - fwd(f0 - h)) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6)
    assert np.all(np.asarray(jac) < 0)  # friction lowers the gain and the efficiency here


@pytest.mark.parametrize("cls, name", [(sw.SeriesSpringWing, "friction"),
                                       (sw.ParallelSpringWing, "friction"),
                                       (sw.NondimensionalSeries, "reduced_friction")])
@pytest.mark.parametrize("value, problem", [(-0.01, "must be non-negative, got -0.01"),
                                            (float("nan"), "must be finite, got nan")])
def test_bad_friction_names_the_field(cls, name, value, problem):
    base = (3.0, 1.1, 0.1) if cls is sw.NondimensionalSeries else (
        11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9)
    with pytest.raises(sw.models.ParameterError) as err:
        cls(*base, **{name: value})
    assert str(err.value) == f"{name} {problem}"
    assert err.value.name == name


def test_friction_is_keyword_only_and_optional():
    m = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9)
    assert m.friction is None and not jax.tree.leaves(m.friction)
    with pytest.raises(TypeError):
        sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9, 0.004)
    declared = sw.models.parameters(sw.SeriesSpringWing)["friction"]
    assert declared["unit"] == "N m" and declared["nonnegative"] and declared["optional"]
    from springwing_jax._parameters import parameter_names

    assert "friction" not in parameter_names("series", "dimensional")


SWEEP = """
model = "series"
form = "dimensional"
[grid]
inertia = 11.5e-3
stiffness = 0.416
drag = 1.07e-3
loss = 0.1
motor_amplitude = 30.0
frequency = {linspace = [0.6, 1.4, 3]}
"""


def test_sweep_file_friction_key():
    spec = parse_sweep(tomllib.loads(SWEEP + "friction = [0.0, 0.004]\n"))
    assert list(spec.axes["friction"]) == [0.0, 0.004]
    assert "friction" not in parse_sweep(tomllib.loads(SWEEP)).axes


@pytest.mark.parametrize("extra, fragment", [
    ("frition = 0.004\n", "grid.frition: unknown parameter"),
    ("friction = -0.004\n", "grid.friction: values must be non-negative"),
    ("reduced_friction = 0.1\n", "grid.reduced_friction: unknown parameter"),
])
def test_sweep_file_bad_friction_key(extra, fragment):
    with pytest.raises(SweepError) as err:
        parse_sweep(tomllib.loads(SWEEP + extra))
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_sweep_file_friction_refused_by_the_step_analysis():
    text = SWEEP.replace('form = "dimensional"', 'form = "dimensional"\nanalysis = '
                         '"step_response"') + "friction = 0.004\n"
    with pytest.raises(SweepError, match="grid.friction: the step_response analysis has no "
                                         "friction term"):
        parse_sweep(tomllib.loads(text))


@pytest.mark.parametrize("flags, message", [
    (["--friction", "-1"], "--friction must be non-negative, got -1.0"),
    (["--friction", "nan"], "--friction must be finite, got nan"),
    (["--reduced-friction", "0.1"], "--reduced-friction does not apply to a dimensional"),
])
def test_cli_bad_friction_is_one_line(capsys, flags, message):
    code, out, err = cli(["point", "--inertia", "0.0115", "--stiffness", "0.416", "--drag",
                          "0.00107", "--loss", "0.1", "--motor-amplitude", "30",
                          "--frequency", "0.93", *flags], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and message in err


@pytest.mark.slow
def test_cli_friction_flag_equals_the_python_api(capsys):
    """`springwing point --friction` is the Python model with `friction=` (default config)."""
    code, out, err = cli(["point", "--inertia", "0.0115", "--stiffness", "0.416", "--drag",
                          "0.00107", "--loss", "0.1", "--motor-amplitude", "30",
                          "--frequency", "0.93", "--friction", "0.004", "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)
    r = sw.solve_point(sw.SeriesSpringWing(0.0115, 0.416, 0.00107, 0.1, np.deg2rad(30.0),
                                           0.93, friction=0.004))
    assert got["friction"] == 0.004 and got["converged"]
    for name in ("gain", "phase", "efficiency", "work_friction", "energy_residual"):
        np.testing.assert_allclose(got[name], float(getattr(r, name)), rtol=1e-12, atol=0)


# ------------------------------------------------------------------- transients (dynamics)

def _reference_point(model, frequency, friction):
    (p,) = [p for p in REFERENCE if p["inputs"]["model"] == model
            and p["inputs"]["frequency"] == frequency and p["inputs"]["friction"] == friction]
    return p


def test_transient_sticks_exactly_where_the_net_torque_is_below_the_friction():
    """The hybrid transient from rest of a wing that sticks (the reference's 0.2 Hz series
    point): while stuck the velocity and acceleration are exactly zero and the net torque of
    everything else is within the friction; its steady stuck fraction of the last period is
    the reference's; and the work balance holds with the friction's work."""
    p = _reference_point("series", 0.2, 0.02)
    m = _model(p["inputs"])
    periods, samples = 8, 400
    ts = jnp.linspace(0.0, periods / m.frequency, periods * samples + 1)
    run = sw.transient_jit(m, ts)
    assert bool(run.success)
    stuck = np.asarray(run.stuck) == 1
    th, om, ph = (np.asarray(x) for x in (run.wing_angle, run.wing_velocity, run.motor_angle))
    assert np.all(om[stuck] == 0) and np.all(np.asarray(run.wing_acceleration)[stuck] == 0)
    np.testing.assert_array_less(np.abs(np.asarray(run.torque_friction)[stuck]),
                                 m.friction * (1 + 1e-9))
    last = stuck[-samples:].mean()
    assert abs(last - p["reference"]["stuck_fraction"]) < 2.0 / samples
    stored = 0.5 * m.inertia * om**2 + 0.5 * m.stiffness * (ph - th) ** 2
    lhs = np.asarray(run.work_motor_net)
    rhs = (np.asarray(run.work_aero) + np.asarray(run.work_structural)
           + np.asarray(run.work_friction) + stored - stored[0])
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-8 * np.max(np.abs(lhs)))


@pytest.mark.slow
def test_transient_settles_on_the_friction_orbit():
    """A sliding wing's transient from the exact steady state (`initial="steady"`, carried from
    the reversal by the hybrid solve) stays on it: one period later the first harmonic of the
    wing angle is the steady state's, and it never sticks."""
    p = _reference_point("series", 0.93, 0.004)
    m = _model(p["inputs"])
    T = 1 / m.frequency
    run = sw.transient_jit(m, jnp.linspace(0.0, T, 257), initial="steady")
    assert bool(run.success) and not np.any(np.asarray(run.stuck) == 1)
    a, b = (2 / (2 * np.pi) * float(x[-1]) for x in (run.fourier_sin, run.fourier_cos))
    amplitude = np.hypot(a, b) * float(m.angle_scale())
    np.testing.assert_allclose(amplitude, p["reference"]["amplitude"], rtol=1e-7)
    np.testing.assert_allclose(np.arctan2(b, a), p["reference"]["phase"], atol=1e-7)


def test_step_response_refuses_friction():
    m = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.9, friction=0.004)
    with pytest.raises(ValueError, match="friction: the step response has no friction term"):
        sw.step_response(m, amplitude_ratio=1.1)


def test_residual_jacobian_by_friction_is_forward_mode():
    """The friction's column of the residual's exact Jacobian (`residual_jacobians`, the
    variational equation of the discrete map) is forward mode through the integration, and so
    is the column by the start angle (the direction `-sign(p0)` fixed where it is taken)."""
    from springwing_jax._residual import residual, residual_jacobians

    m = sw.ParallelSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.05, 0.95, friction=0.004)
    osc = m.canonical()
    x = jnp.stack(list(sw.steady_state(m, FLOOR).__getattribute__(n)
                       for n in ("phase_start", "angle_start")))

    @jax.jit
    def both(o, z):
        jac, cols = residual_jacobians(o, z, FLOOR.steps, False)
        by_x = jax.jacfwd(lambda y: residual(o, y, FLOOR.steps, False))(z)
        by_f = jax.jacfwd(lambda f: residual(eqx.tree_at(lambda q: q.friction, o, f), z,
                                             FLOOR.steps, False))(o.friction)
        return jac, cols["friction"], by_x, by_f

    jac, col, by_x, by_f = both(osc, x)
    np.testing.assert_allclose(jac, by_x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(col, by_f, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_sweep_with_a_friction_axis_equals_solve_point(tmp_path):
    """A sweep file with a `friction` axis runs (the exported chunk function keyed by it) and
    stores what `solve_point` gives, `work_friction` among the variables."""
    from springwing_jax.sweep import run_sweep

    text = SWEEP.replace("frequency = {linspace = [0.6, 1.4, 3]}", "frequency = [0.2, 0.93]")
    spec = parse_sweep(tomllib.loads(text + "friction = [0.004, 0.02]\n[solver]\n"
                                             "refinements = 0\n"))
    ds = run_sweep(spec, progress=False)
    assert ds["friction"].attrs["units"] == "N m"
    for i, f in enumerate([0.2, 0.93]):
        for j, fr in enumerate([0.004, 0.02]):
            r = sw.solve_point(sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1,
                                                   np.deg2rad(30.0), f, friction=fr), FLOOR)
            for name in ("gain", "efficiency", "work_friction", "converged"):
                # A batch of a chunk and a single point are different programs: equal to
                # rounding, as `test_sweep.py` compares them.
                np.testing.assert_allclose(float(ds[name].values[i, j]),
                                           float(getattr(r, name)), rtol=1e-12, atol=0,
                                           err_msg=f"{name} {f} {fr}")
    assert not bool(ds["converged"].values[0, 1])  # 0.2 Hz, 0.02 N m: the wing sticks


@pytest.mark.slow
def test_timeseries_with_friction_balances_the_torques():
    """`point_timeseries` reports the friction torque, `f sign(th')` with each half period's
    direction of travel, and the inertial torque is the motor's less the aero and friction
    torques (series) at every node."""
    m = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 0.93, friction=0.004)
    ts = jax.jit(lambda m: sw.point_timeseries(m, FLOOR))(m)
    fr, v = np.asarray(ts["friction"]), np.asarray(ts["velocity"])
    np.testing.assert_allclose(np.abs(fr), 0.004, rtol=1e-14)
    moving = np.abs(v) > 1e-6 * np.max(np.abs(v))
    np.testing.assert_array_equal(np.sign(fr[moving]), np.sign(v[moving]))
    inertia = m.inertia * np.asarray(ts["acceleration"])
    np.testing.assert_allclose(inertia, np.asarray(ts["motor"]) - np.asarray(ts["aero"]) - fr,
                               rtol=0, atol=1e-12)


def test_reduced_friction_is_the_dimensional_friction_in_units_of_the_inertial_torque():
    """A non-dimensional point `(N, K_hat, gamma, F_hat)` is the dimensional system of the
    same groups (docs/model.md §3.1): `Gamma = I / (N th0)`, `k = K_hat I w^2`, the solved drive,
    and `f = F_hat I w^2 th0`; its wing amplitude is then `th0` and its phase, efficiency and
    gain (`1 / A`) the non-dimensional point's."""
    from helpers import dimensional_equivalent

    n, k_hat, gamma, f_hat = (np.array(v) for v in ([3.0, 8.0, 1.5], [1.1, 0.8, 1.6],
                                                    [0.1, 0.0, 0.3], [0.05, 0.2, 0.1]))
    nd = solve_batch(batched(sw.NondimensionalSeries, weis_fogh=n, reduced_stiffness=k_hat,
                             loss=gamma, reduced_friction=f_hat))
    assert np.all(nd.converged)
    th0, inertia, freq = 0.7, 0.01, 1.3
    fields = dimensional_equivalent(True, n, k_hat, gamma, nd.forcing_amplitude,
                                    inertia=inertia, frequency=freq, wing_amplitude=th0)
    fields["friction"] = f_hat * inertia * (2 * np.pi * freq) ** 2 * th0
    dim = solve_batch(batched(sw.SeriesSpringWing, **fields))
    np.testing.assert_allclose(dim.wing_amplitude, th0, rtol=1e-10)
    np.testing.assert_allclose(dim.phase, nd.phase, rtol=0, atol=1e-10)
    np.testing.assert_allclose(dim.efficiency, nd.efficiency, rtol=1e-9)
    np.testing.assert_allclose(dim.gain, nd.gain, rtol=1e-10)
    work_unit = inertia * (2 * np.pi * freq) ** 2 * th0**2
    np.testing.assert_allclose(dim.work_friction / work_unit, nd.work_friction, rtol=1e-9)


def test_resonance_with_friction_where_the_scan_sticks_at_its_low_end():
    """The paper's rig at 30 deg with f = 0.004 N m sticks at the resonance search's lowest scan
    frequencies; the peak is bracketed by solved samples, so the search converges there. Its
    peak is a maximum of the engine's own gains (checked either side), and the samples that
    stuck are flagged, not used."""
    rig = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1,
               motor_amplitude=np.deg2rad(30.0))
    res = sw.resonance_jit(sw.SeriesSpringWing(**rig, frequency=1.0, friction=0.004), FLOOR)
    assert bool(res.converged), res
    f_r, peak = float(res.resonant_frequency), float(res.peak_gain)
    f_n = np.sqrt(rig["stiffness"] / rig["inertia"]) / (2 * np.pi)
    freqs = jnp.asarray([0.1 * f_n, f_r * (1 - 1e-3), f_r, f_r * (1 + 1e-3)])
    model = batched(sw.SeriesSpringWing, **{k: np.full(4, v) for k, v in rig.items()},
                    frequency=freqs, friction=np.full(4, 0.004))
    r = solve_batch(model)
    assert np.asarray(r.status._value)[0] == int(sw.Status.sticking._value)
    assert abs(r.gain[2] / peak - 1) < 1e-10
    assert r.gain[1] < peak and r.gain[3] < peak
