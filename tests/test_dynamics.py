"""Transients (diffrax) and the step response against the exact steady states and an
independent scipy DOP853 integration of the dimensional series equation (paper, series model;
docs/model.md)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import slow_except
from scipy.integrate import solve_ivp

import springwing_jax as sw
from springwing_jax import dynamics as dy

WING = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1, frequency=1.0)
AMP0, AMP1 = np.deg2rad(30.0), np.deg2rad(40.0)
PERIODS = 40


def _wing(amplitude=AMP0, **kw):
    """Array fields throughout, so that every test (and the CLI) shares one compilation."""
    fields = {k: jnp.asarray(v, dtype=float) for k, v in {**WING, **kw}.items()}
    return sw.SeriesSpringWing(motor_amplitude=jnp.asarray(amplitude, dtype=float), **fields)


@functools.cache
def _from_rest():
    """One long transient from rest, sampled at every period boundary."""
    ts = jnp.arange(PERIODS + 1.0) / WING["frequency"]
    return dy.transient_jit(_wing(), ts)


def _period_harmonics(run):
    a = np.diff(np.asarray(run.fourier_sin)) / np.pi
    b = np.diff(np.asarray(run.fourier_cos)) / np.pi
    return a, b


@pytest.mark.slow
def test_transient_from_rest_converges_onto_the_steady_state():
    """Each period's first-harmonic amplitude, phase and net motor work tend to the shooting
    solution's; the last periods agree to 1e-8."""
    run = _from_rest()
    assert bool(run.success)
    exact = sw.solve_point_jit(_wing())
    a, b = _period_harmonics(run)
    amplitude = AMP0 * np.hypot(a, b)
    phase = np.arctan2(b, a)
    work = np.diff(np.asarray(run.work_motor_net))
    err_amp = np.abs(amplitude / float(exact.wing_amplitude) - 1)
    assert err_amp[0] > 1e-2  # it really starts far from the orbit
    assert err_amp[-1] < 1e-8
    assert abs(phase[-1] - float(exact.phase)) < 1e-8
    assert abs(work[-1] / float(exact.work_motor_net) - 1) < 1e-8
    # ... at the rate the Floquet multipliers give: the distance of the state at each period
    # boundary to the exact orbit's state at drive phase 0, fitted while it is in the linear
    # regime and above the integration noise (1e-8 < d < 1e-3). The multipliers here are a
    # complex pair, whose rotation modulates the decay within a few periods: 5%.
    _, y_star, _ = dy.steady_start(_wing())
    w = 2 * np.pi * WING["frequency"]
    state = np.stack([np.asarray(run.wing_angle), np.asarray(run.wing_velocity) / w], 1) / AMP0
    d = np.linalg.norm(state - np.asarray(y_star), axis=1)
    k = np.arange(PERIODS + 1)
    window = (d > 1e-8) & (d < 1e-3)
    assert window.sum() >= 8
    rate = np.exp(np.polyfit(k[window], np.log(d[window]), 1)[0])
    assert abs(rate / float(exact.floquet_modulus) - 1) < 0.05


def test_energy_balance_of_the_transient():
    """Net motor work = aero + structural work + change of stored (kinetic + spring) energy:
    the work integrals are extra states, the stored energy comes from the samples."""
    run = _from_rest()
    th, om, ph = (np.asarray(x) for x in (run.wing_angle, run.wing_velocity, run.motor_angle))
    stored = 0.5 * WING["inertia"] * om**2 + 0.5 * WING["stiffness"] * (ph - th) ** 2
    lhs = np.asarray(run.work_motor_net)
    rhs = np.asarray(run.work_aero) + np.asarray(run.work_structural) + stored - stored[0]
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-8 * np.max(np.abs(lhs)))


def _scipy_series(amplitude, y0, t_end, *, dense=False):
    """The dimensional series equation, written out here (no package code), by DOP853."""
    inertia, k, drag, loss, f = (WING[n] for n in ("inertia", "stiffness", "drag", "loss",
                                                   "frequency"))
    w = 2 * np.pi * f

    def rhs(t, y):
        ph, phd = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
        torque = k * (ph - y[0]) + loss * k / w * (phd - y[1])
        return [y[1], (torque - drag * abs(y[1]) * y[1]) / inertia]

    return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-13,
                     dense_output=dense)


@pytest.mark.slow
def test_step_response_against_a_brute_force_count():
    """Rise periods and per-period amplitudes against a dense scipy transient: the old steady
    state is reached by a long scipy run from rest, then the amplitude is stepped, and each
    period's first harmonic is a Simpson quadrature of 4001 dense samples."""
    from scipy.integrate import simpson

    settle = _scipy_series(AMP0, [0.0, 0.0], 80.0)
    y_old = settle.y[:, -1]
    run = _scipy_series(AMP1, y_old, float(PERIODS), dense=True)
    amps = []
    for k in range(PERIODS):
        t = np.linspace(k, k + 1, 4001)
        th = run.sol(t)[0]
        a = 2 * simpson(th * np.sin(2 * np.pi * t), x=t)
        b = 2 * simpson(th * np.cos(2 * np.pi * t), x=t)
        amps.append(np.hypot(a, b))
    amps = np.array(amps)
    before = _scipy_last_amplitude(settle_amp=AMP0)
    after = amps[-1]
    fraction = (amps - before) / (after - before)

    r = dy.step_response_jit(_wing(), jnp.asarray(AMP1, dtype=float), periods=PERIODS)
    assert bool(r.converged) and bool(r.settled)
    np.testing.assert_allclose(np.asarray(r.amplitudes), amps, rtol=1e-8)
    for level, got in ((0.63, r.rise_periods_63), (0.9, r.rise_periods_90)):
        expected = 1 + int(np.argmax(fraction >= level))
        assert float(got) == expected
    assert abs(float(r.overshoot) - max(fraction.max() - 1, 0.0)) < 1e-6
    assert abs(float(r.amplitude_before) - before) < 1e-8


@functools.cache
def _scipy_last_amplitude(settle_amp):
    run = _scipy_series(settle_amp, [0.0, 0.0], 80.0, dense=True)
    t = np.linspace(79.0, 80.0, 4001)
    from scipy.integrate import simpson

    th = run.sol(t)[0]
    return float(np.hypot(2 * simpson(th * np.sin(2 * np.pi * t), x=t),
                          2 * simpson(th * np.cos(2 * np.pi * t), x=t)))


def test_frequency_step_and_ramp_reach_the_new_steady_states():
    """After a frequency step (or an amplitude ramp), the wing settles on the exact orbit of
    the new drive: the drive phase is continuous and the new frequency is the one used."""
    f1 = 1.2
    duration = 40.0
    ds = dy.simulate(_wing(), duration, drive=dy.FrequencyStep(time=5.0, frequency=f1),
                     samples_per_period=64)
    t = ds.time.values
    last = t >= duration - 1 / f1
    th = ds.wing_angle.values[last]
    # The phase of the drive after the step is w0 t_s + w1 (t - t_s).
    phase = 2 * np.pi * (1.0 * 5.0 + f1 * (t[last] - 5.0))
    a, b = np.linalg.lstsq(np.stack([np.sin(phase), np.cos(phase)], 1), th, rcond=None)[0]
    exact = sw.solve_point_jit(_wing(frequency=f1))
    # Least squares on 64 samples per period, not the exact first harmonic: 1e-4.
    assert abs(np.hypot(a, b) / float(exact.wing_amplitude) - 1) < 1e-4
    assert abs(np.arctan2(b, a) - float(exact.phase)) < 1e-4


def test_vmap_equals_loop_and_steps_do_not_stall():
    """A vmapped batch of transients equals the single runs (to well within the solver's
    tolerance: batching may change rounding, hence the accepted steps, not the accuracy)."""
    amps = jnp.asarray([AMP0, np.deg2rad(50.0)])
    models = jax.vmap(lambda a: _wing(a))(amps)
    ts = jnp.arange(PERIODS + 1.0) / WING["frequency"]
    batch = jax.jit(jax.vmap(lambda m: dy.transient(m, ts)))(models)
    one = _from_rest()
    np.testing.assert_allclose(np.asarray(batch.wing_angle[0]), np.asarray(one.wing_angle),
                               rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(batch.work_motor_net[0]),
                               np.asarray(one.work_motor_net), rtol=1e-8)
    # About 75 accepted steps per period (17 without drag): reversals cost steps, never stall.
    assert np.all(np.asarray(batch.num_steps) < 150 * PERIODS)
    assert np.all(np.asarray(batch.num_rejected) < 0.5 * np.asarray(batch.num_steps))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(duration=-1.0), "duration"),
        (dict(duration=2.0, drive=dy.AmplitudeStep(time=3.0, amplitude=0.6)), "drive.time"),
        (dict(duration=2.0, drive="sawtooth"), "drive must be"),
        (dict(duration=2.0, drive=dy.LinearRamp(start=1.0, end=4.0, amplitude=0.6)),
         "drive.end"),
    ],
)
def test_bad_input_is_one_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dy.simulate(_wing(), **kwargs)


def test_drive_schedules_are_consistent():
    """Each schedule's phase derivative is its angular frequency and its amplitude rate the
    derivative of its amplitude (checked by forward mode), away from the change times."""
    to_w = lambda f: 2 * np.pi * f  # noqa: E731
    drives = [dy.Constant(), dy.AmplitudeStep(1.0, 0.7), dy.FrequencyStep(1.0, 1.5),
              dy.LinearRamp(1.0, 3.0, amplitude=0.7, frequency=1.5)]
    for d in drives:
        for t in (0.5, 1.7, 3.5):
            (a, da, ph, w), (ta, _, tph, _) = jax.jvp(
                lambda s: d.evaluate(s, 0.5, 2 * np.pi, to_w), (jnp.asarray(t),),
                (jnp.asarray(1.0),))
            assert abs(float(tph) - float(w)) < 1e-12
            assert abs(float(ta) - float(da)) < 1e-12


STEP_FLAGS = ["step", "--inertia", 11.5e-3, "--stiffness", 0.416, "--drag", 1.07e-3,
              "--loss", 0.1, "--motor-amplitude", 30, "--frequency", 1]


@pytest.mark.parametrize(
    "extra, fragment",
    [
        ([], "exactly one of"),
        (["--to-motor-amplitude", -5], "--to-motor-amplitude"),
        (["--to-torque-amplitude", 0.1], "--to-torque-amplitude"),
        (["--amplitude-ratio", 1.2, "--periods", 0], "--periods"),
    ],
)
def test_cli_step_bad_input_exits_2(extra, fragment, capsys):
    from helpers import assert_one_line_error, cli

    assert_one_line_error(*cli(STEP_FLAGS + extra, capsys), fragment)


@pytest.mark.slow
def test_cli_step_json_matches_the_api(capsys):
    import json

    from helpers import cli

    code, out, _ = cli(STEP_FLAGS + ["--to-motor-amplitude", 40, "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    r = dy.step_response_jit(_wing(), jnp.asarray(AMP1, dtype=float), periods=PERIODS)
    assert data["rise_periods_63"] == float(r.rise_periods_63)
    assert data["rise_periods_90"] == float(r.rise_periods_90)
    np.testing.assert_allclose(data["amplitudes"], np.asarray(r.amplitudes), rtol=1e-9)


def test_external_flow_transient():
    """With a flow the drag acts on the relative velocity `th' - (U / r_f) cos th`: at `U = 0`
    the transient is the one without flow; with flow the energy balance still closes (the aero
    work is `integral Gamma |w| w th' dt`) and the stroke is offset from zero."""
    ts = jnp.arange(PERIODS + 1.0) / WING["frequency"]
    still = dy.transient_jit(_wing(), ts, flow=dy.Flow(jnp.asarray(0.0), jnp.asarray(0.07)))
    np.testing.assert_allclose(np.asarray(still.wing_angle), np.asarray(_from_rest().wing_angle),
                               rtol=0, atol=1e-12)
    run = dy.transient_jit(_wing(), ts, flow=dy.Flow(jnp.asarray(0.3), jnp.asarray(0.07)))
    th, om, ph = (np.asarray(x) for x in (run.wing_angle, run.wing_velocity, run.motor_angle))
    stored = 0.5 * WING["inertia"] * om**2 + 0.5 * WING["stiffness"] * (ph - th) ** 2
    lhs = np.asarray(run.work_motor_net)
    rhs = np.asarray(run.work_aero) + np.asarray(run.work_structural) + stored - stored[0]
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-8 * np.max(np.abs(lhs)))
    assert abs(float(run.wing_angle[-1]) - float(_from_rest().wing_angle[-1])) > 1e-3


def test_flow_radius_must_be_positive():
    with pytest.raises(ValueError, match="flow.radius"):
        dy.Flow(jnp.asarray(0.3), jnp.asarray(0.0))
    with pytest.raises(ValueError, match="dimensional"):
        dy.simulate(sw.NondimensionalSeries(3.0, 1.2, 0.1), 10.0,
                    flow=dy.Flow(jnp.asarray(0.3), jnp.asarray(0.07)))



# The fixed-step step response (the engine's `lax.scan` Dopri8, `fixed_step_transient`).
FAST_PERIODS = 12
STEP_KINDS = ("nondimensional series", "dimensional series", "dimensional parallel")


def _step_models(kind):
    """Two points of one kind: non-dimensional series, dimensional series, parallel."""
    two = lambda *v: jnp.asarray(v, dtype=float)  # noqa: E731
    wing = {k: two(v, v) for k, v in WING.items() if k != "frequency"}
    if kind == "nondimensional series":
        return sw.NondimensionalSeries(two(1.5, 6.0), two(0.9, 1.8), two(0.0, 0.25))
    if kind == "dimensional series":
        return sw.SeriesSpringWing(**wing, motor_amplitude=two(AMP0, AMP1),
                                   frequency=two(0.8, 1.2))
    return sw.ParallelSpringWing(**wing, torque_amplitude=two(0.02, 0.05),
                                 frequency=two(0.9, 1.1))


@functools.partial(jax.jit, static_argnums=1)
def _step_transients(models, same_method):
    return jax.vmap(lambda m: _transients_of(m, same_method))(models)


def _transients_of(model, same_method):
    """One point's step response (20% step) by the fixed-step path (`SWEEP_TRANSIENT`: the
    engine's Dopri8 scan) and by the adaptive diffrax transient, from one pair of steady
    states; if `same_method`, also the same fixed-step method by diffrax: Dopri8 on the same
    nodes (`StepTo` from the old orbit's velocity reversal to the step, then the fixed-step
    `transient`, the path the step response took before the engine's scan), as per-period
    amplitudes and net work (points that need no substeps, as these)."""
    import diffrax as dfx

    from springwing_jax.dynamics._drives import AmplitudeStep
    from springwing_jax.dynamics._step import SWEEP_TRANSIENT, _response, _steady_pair

    config = sw.SolverConfig()
    pair = _steady_pair(model, None, 1.2, config)
    fast = _response(pair, FAST_PERIODS, SWEEP_TRANSIENT, config)
    adaptive = _response(pair, FAST_PERIODS, dy.TransientConfig(), config)
    if not same_method:
        return fast, adaptive
    system, _, new, (phase0, p0), _, _, work_after = pair
    tau0 = jnp.mod(phase0, 2 * jnp.pi) - 2 * jnp.pi
    y0 = jnp.stack([p0] + [jnp.zeros_like(p0)] * 6)
    nodes = jnp.linspace(tau0, 0.0, SWEEP_TRANSIENT.steps_per_period + 1)
    pre = dfx.diffeqsolve(dfx.ODETerm(system.canonical().vector_field), dfx.Dopri8(), tau0,
                          0.0, None, y0, stepsize_controller=dfx.StepTo(nodes))
    s, w = system.angle_scale(), system.omega
    ts = jnp.arange(FAST_PERIODS + 1.0) * 2 * jnp.pi / w
    run = dy.transient(system, ts, drive=AmplitudeStep(jnp.zeros_like(new), new),
                       initial=s * jnp.stack([pre.ys[-1, 0], w * pre.ys[-1, 1]]),
                       config=SWEEP_TRANSIENT)
    same_amps = s * jnp.hypot(jnp.diff(run.fourier_sin), jnp.diff(run.fourier_cos)) / jnp.pi
    fast_work = fast.transient_energy + FAST_PERIODS * work_after
    return fast, adaptive, (same_amps, fast_work,
                            run.work_motor_net[-1] - run.work_motor_net[0])


@pytest.mark.parametrize("kind", slow_except(STEP_KINDS, STEP_KINDS[:1]))
def test_fixed_step_response_against_the_adaptive_transient_and_diffrax(kind):
    """`step_response`'s fixed-step path (the engine's Dopri8 scan, `SWEEP_TRANSIENT`'s 64
    steps per period) against its adaptive rtol-1e-10 diffrax transient (`TransientConfig()`),
    a different integrator, at the accuracy the docstring states for 64 steps: per-period
    amplitudes within 1e-6 (relative), the same rise periods, `transient_energy` within 3e-3.
    On the sweeps' kind (non-dimensional series) also against the same method by diffrax
    (`_transients_of`) to 1e-10: what differs there is only the integrator's implementation
    (the other kinds share that code past their steady states and units, which the adaptive
    comparison checks)."""
    same_method = kind == "nondimensional series"
    fast, ref, *same = _step_transients(_step_models(kind), same_method)
    assert np.all(np.asarray(fast.converged)) and np.all(np.asarray(ref.converged))
    amps, ref_amps = np.asarray(fast.amplitudes), np.asarray(ref.amplitudes)
    # The step really moves the amplitude (else the comparisons below would be vacuous).
    assert np.all(np.abs(ref_amps[:, -1] / np.asarray(ref.amplitude_before) - 1) > 0.05)
    np.testing.assert_allclose(amps, ref_amps, rtol=1e-6, atol=0)
    for name in ("rise_periods_63", "rise_periods_90"):
        np.testing.assert_array_equal(np.asarray(getattr(fast, name)),
                                      np.asarray(getattr(ref, name)))
    np.testing.assert_allclose(np.asarray(fast.transient_energy),
                               np.asarray(ref.transient_energy), rtol=3e-3, atol=0)
    if same_method:
        same_amps, fast_work, same_work = same[0]
        np.testing.assert_allclose(amps, np.asarray(same_amps), rtol=1e-10, atol=0)
        np.testing.assert_allclose(np.asarray(fast_work), np.asarray(same_work), rtol=1e-10,
                                   atol=0)


def test_integrate_with_a_traced_span_equals_the_static_span():
    """`integrate` given its span as an array (the step response's piece up to the step)
    takes the same steps as with a Python float: the same states to rounding."""
    from springwing_jax._flow import tableau
    from springwing_jax._integrate import integrate

    osc = sw.NondimensionalSeries(3.0, 1.2, 0.1).canonical()
    y0 = (jnp.asarray(0.8),) + (jnp.asarray(0.0),) * 3
    static = integrate(osc.rates, 0.3, y0, float(np.pi), 16, tableau())
    traced = jax.jit(lambda span: integrate(osc.rates, 0.3, y0, span, 16, tableau()))(
        jnp.asarray(np.pi))
    np.testing.assert_allclose(np.stack(traced), np.stack(static), rtol=1e-13, atol=1e-15)
