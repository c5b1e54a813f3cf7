"""Self-excited flight (docs/model.md §2.7, §4.7, §5.13): the delayed stretch activation against
the independent scipy reference (`tests/reference/self_excited.json`, made by
`tests/reference/self_excited.py`: long DOP853 transients of the dimensional 4-state system,
settled, the frequency from the interpolated reversals and the amplitude from the first
harmonic over a whole settled period; the onset from `numpy.roots` of the characteristic
polynomial), the onset, the blend's limit `K_r = 1` (the parallel model), the Floquet
multipliers, the regime of blended points against long transients, gradients against finite
differences, bad input and the command line.
"""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import cli, cli_json

import springwing_jax as sw
from springwing_jax._autonomous import solve_autonomous
from springwing_jax._filtered_observables import (
    filtered_observables,
    liouville_determinant,
    multipliers,
)
from springwing_jax._observable import as_array
from springwing_jax._onset import onset, onset_closed_form
from springwing_jax._parameters import make_self_excited

HERE = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(HERE, "reference", "self_excited.json")) as _f:
    FIXTURE = json.load(_f)
TN = FIXTURE["natural_period"]
HAWKMOTH = dict(inertia=5.69e-8, stiffness=2582 / 2230**2, drag=3.69e-8)
GAIN = 1e-5
T0 = 1.2202e-3
FS = 25.0

# The target: the emergent frequency and amplitude to 1e-6 of the settled transient.
# Measured (docs/model.md §7): 4e-12 (frequency), 9e-12 (amplitude), 1.3e-11 (mean power),
# 1.6e-9 (efficiency); the reference's own error (a second run at rtol 1e-13) below 3e-11.
RTOL = 1e-6
# The muscle's mean power and efficiency (the rectified work) to the same accuracy.
WORK_RTOL = 1e-6


def _model(loss=0.0, time_to_peak=0.3 * TN, sync_fraction=0.0, gain=GAIN, rate_ratio=0.62,
           **kw):
    mech = dict(HAWKMOTH, **kw)
    return sw.ParallelSpringWing(mech["inertia"], mech["stiffness"], mech["drag"], loss, T0, FS,
                                 stretch_activation=sw.StretchActivation(gain, time_to_peak,
                                                                         rate_ratio),
                                 sync_fraction=sync_fraction)


def _batch(rows):
    """One batched model of parameter dicts (user names)."""
    keys = rows[0].keys()
    return make_self_excited({k: np.array([r[k] for r in rows], float) for k in keys})


# One compiled program for the default tier's points: the autonomous branch over a batch of
# fixed size (the reference points, then the onset's), so that it compiles once.
_BATCH = 16
_solve = jax.jit(jax.vmap(lambda m: sw.solve_self_excited(m, branch="autonomous")))
ONSET_EPS = (-1e-3, 1e-4, 4e-4, 1.6e-3)


def _row(loss, time_to_peak, gain=GAIN, rate_ratio=0.62):
    return dict(HAWKMOTH, loss=loss, torque_amplitude=T0, frequency=FS, feedback_gain=gain,
                time_to_peak=time_to_peak, rate_ratio=rate_ratio, sync_fraction=0.0)


@pytest.fixture(scope="module")
def solved():
    refs = FIXTURE["points"]
    t_on = float(sw.onset_time_to_peak(_model()))
    rows = [_row(p["inputs"]["loss"], p["inputs"]["time_to_peak"], p["inputs"]["gain"],
                 p["inputs"]["rate_ratio"]) for p in refs]
    rows += [_row(0.0, t_on * (1 + e)) for e in ONSET_EPS]
    assert len(rows) <= _BATCH
    rows += [rows[-1]] * (_BATCH - len(rows))
    return jax.device_get(_solve(_batch(rows))), refs


@pytest.fixture(scope="module")
def reference_points(solved):
    result, refs = solved
    return jax.tree.map(lambda x: x[:len(refs)], result), refs


@pytest.fixture(scope="module")
def onset_points(solved):
    result, refs = solved
    n = len(refs)
    return jax.tree.map(lambda x: x[n:n + len(ONSET_EPS)], result)


def test_emergent_frequency_and_amplitude_match_the_settled_transients(reference_points):
    result, refs = reference_points
    for i, point in enumerate(refs):
        ref, where = point["reference"], point["inputs"]
        assert int(as_array(result.regime)[i]) == 1, where  # self_excited
        assert bool(result.converged[i]), where
        assert max(point["error"]["frequency"], point["error"]["amplitude"]) < 1e-8
        f = float(result.wingbeat_frequency[i])
        a = float(result.wing_amplitude[i])
        assert abs(f - ref["frequency"]) <= RTOL * ref["frequency"], (where, f, ref)
        assert abs(a - ref["amplitude"]) <= RTOL * ref["amplitude"], (where, a, ref)


def test_muscle_power_and_efficiency_match_the_transients(reference_points):
    result, refs = reference_points
    for i, point in enumerate(refs):
        ref = point["reference"]
        assert np.isclose(float(result.mean_power[i]), ref["mean_power"], rtol=WORK_RTOL, atol=0)
        assert np.isclose(float(result.efficiency[i]), ref["efficiency"], rtol=WORK_RTOL, atol=0)
        assert np.isclose(float(result.work_motor_positive[i]), ref["work_motor_positive"],
                          rtol=WORK_RTOL, atol=0)


def test_the_orbit_reports_its_state(reference_points):
    """N and K_hat at the emergent state, the trivial Floquet multiplier, stability, the
    resolution's error estimate within the accuracy, and the onset for the gain."""
    result, refs = reference_points
    for i, point in enumerate(refs):
        p = point["inputs"]
        w = 2 * np.pi * float(result.wingbeat_frequency[i])
        a = float(result.wing_amplitude[i])
        assert np.isclose(float(result.weis_fogh[i]), p["inertia"] / (p["drag"] * a))
        assert np.isclose(float(result.reduced_stiffness[i]),
                          p["stiffness"] / (p["inertia"] * w**2))
        assert float(result.trivial_multiplier[i]) < 1e-7
        assert 0 < float(result.floquet_modulus[i]) < 1
        assert float(result.error_estimate[i]) <= sw.SolverConfig().accuracy
        assert abs(float(result.energy_residual[i])) < 1e-7
        assert np.isnan(float(result.phase[i]))
        on = [o for o in FIXTURE["onsets"] if o["inputs"]["loss"] == p["loss"]][0]
        assert np.isclose(float(result.onset_time_to_peak[i]), on["time_to_peak"], rtol=1e-9)


@pytest.mark.slow
def test_floquet_multipliers_obey_liouville():
    """The product of the four multipliers (the trivial one included) is Liouville's
    `exp(-integral trace)`."""
    model = _model(loss=0.1)
    osc = model.canonical_autonomous()
    orbit = solve_autonomous(osc)
    obs = filtered_observables(orbit, 16)
    rho, trivial = multipliers(obs.half_jacobian, True)
    product = np.prod(np.asarray(rho)[:3]) * complex(trivial)
    expected = float(liouville_determinant(orbit, 64))
    assert abs(product.real - expected) <= 1e-6 * expected
    assert abs(complex(trivial) - 1) < 1e-8


def test_onset_is_the_root_of_the_characteristic_polynomial():
    for on in FIXTURE["onsets"]:
        p = on["inputs"]
        model = _model(loss=p["loss"])
        t0, f0 = onset(model)
        assert np.isclose(float(t0), on["time_to_peak"], rtol=1e-9, atol=0)
        assert np.isclose(float(f0), on["frequency"], rtol=1e-9, atol=0)
        # the transients 3% below and above it decay and grow
        assert on["growth_below"] < 0 < on["growth_above"]
        if p["loss"] == 0:
            assert np.isclose(float(onset_closed_form(model)), float(t0), rtol=1e-12)


def test_amplitude_grows_from_zero_at_the_onset(onset_points):
    """Just below the onset the wing is quiescent; just above it the amplitude grows from zero
    in proportion to the distance (a supercritical Hopf bifurcation whose nonlinearity, the
    drag, is homogeneous of degree 2: its damping grows with the amplitude itself)."""
    result = onset_points
    regime = np.asarray(as_array(result.regime))
    assert regime[0] == 0 and np.all(regime[1:] == 1)  # quiescent, then self_excited
    assert float(result.wing_amplitude[0]) == 0.0 and float(result.mean_power[0]) == 0.0
    assert np.isnan(float(result.wingbeat_frequency[0])) and bool(result.converged[0])
    a = np.asarray(result.wing_amplitude)[1:]
    assert np.all(a > 0) and a[0] < 0.01
    # quadrupling the distance quadruples the amplitude, to first order
    assert np.allclose(a[1:] / a[:-1], 4.0, rtol=0.01)
    # and the emergent frequency tends to the onset's
    _, f_on = onset(_model())
    assert abs(float(result.wingbeat_frequency[1]) - float(f_on)) < 1e-3 * float(f_on)


@pytest.mark.slow
def test_sync_fraction_one_is_the_parallel_model():
    """`K_r = 1` is today's parallel model: the feedback's gain is zero, its filter decoupled.
    The wing's observables agree to round-off (the shooting has two more unknowns, so the
    iterations differ in the last bits); the model without a stretch activation is untouched
    (its own tests: it is the program it was)."""
    plain = sw.ParallelSpringWing(HAWKMOTH["inertia"], HAWKMOTH["stiffness"], HAWKMOTH["drag"],
                                  0.1, T0, FS)
    ref = sw.solve_point(plain)
    got = sw.solve_self_excited(_model(loss=0.1, sync_fraction=1.0))
    assert int(as_array(got.regime)) == 2  # entrained
    for name in ("wing_amplitude", "phase", "efficiency", "work_aero", "work_structural",
                 "work_motor_net", "work_motor_positive"):
        assert np.isclose(float(getattr(got, name)), float(getattr(ref, name)), rtol=1e-12,
                          atol=1e-15), name
    assert float(got.wingbeat_frequency) == FS
    # the wing's multiplier pair is among the four (the filter adds exp(-2 pi a3), exp(-2 pi a4))
    rho = np.abs(np.asarray(got.floquet_multipliers))
    assert np.min(np.abs(rho - float(ref.floquet_modulus))) < 1e-9


@pytest.fixture(scope="module")
def blended():
    from springwing_jax.dynamics import self_excited_regime

    rows = [b["inputs"] for b in FIXTURE["blended"]]
    model = _batch([dict(HAWKMOTH, loss=r["loss"], torque_amplitude=r["torque_amplitude"],
                         frequency=r["frequency"], feedback_gain=r["gain"],
                         time_to_peak=r["time_to_peak"], rate_ratio=r["rate_ratio"],
                         sync_fraction=r["sync_fraction"]) for r in rows])
    run = jax.jit(jax.vmap(lambda m: self_excited_regime(m, branch="forced")))
    return run(model), FIXTURE["blended"]


@pytest.mark.slow
def test_blended_points_are_classified_as_a_long_transient_shows_them(blended):
    result, refs = blended
    regime = np.asarray(as_array(result.regime))
    for i, b in enumerate(refs):
        ref = b["reference"]
        locked = ref["strobe_spread"] < 1e-6
        assert regime[i] == (2 if locked else 3), (b["inputs"]["sync_fraction"], ref)
        if locked:
            # the entrained orbit's first harmonic against the settled transient's
            assert np.isclose(float(result.wing_amplitude[i]), ref["amplitude"], rtol=1e-7)
            assert abs(float(result.phase[i]) - ref["phase"]) < 1e-7
            assert float(result.frequency_ratio[i]) == 1.0
        else:
            assert ref["strobe_spread"] > 0.1
            # mean wingbeat frequency over a window of 100 drive periods: both transients
            # sample a quasi-periodic motion over different windows
            assert np.isclose(float(result.frequency_ratio[i]), ref["frequency_ratio"],
                              rtol=3e-3)
            assert np.isclose(float(result.amplitude_spread[i]), ref["stroke_spread"],
                              rtol=0.1)
            assert float(result.amplitude_spread[i]) > 0.05


@pytest.mark.slow
def test_gradients_match_finite_differences():
    """`jax.grad` of the emergent frequency and muscle power (implicit-function theorem at the
    autonomous orbit) against central differences, by gain, time to peak, inertia, stiffness,
    drag and loss."""
    base = dict(HAWKMOTH, loss=0.05, torque_amplitude=T0, frequency=FS, feedback_gain=GAIN,
                time_to_peak=0.3 * TN, sync_fraction=0.0)
    names = ("feedback_gain", "time_to_peak", "inertia", "stiffness", "drag", "loss")

    def outputs(x):
        values = dict(base, **dict(zip(names, x)))
        r = sw.solve_self_excited(make_self_excited(values), branch="autonomous")
        return jnp.stack([r.wingbeat_frequency, r.mean_power])

    x0 = jnp.array([base[n] for n in names])
    jac = jax.jit(jax.jacrev(outputs))(x0)
    f = jax.jit(outputs)
    y0 = np.asarray(f(x0))
    for j in range(len(names)):
        h = 1e-5 * x0[j]
        e = jnp.zeros_like(x0).at[j].set(h)
        fd = (f(x0 + e) - f(x0 - e)) / (2 * h)
        # relative to the outputs' own scale over the parameter's (the frequency does not
        # depend on the drag at all: the drag only scales the orbit)
        scale = np.abs(y0) / float(x0[j])
        error = np.abs(np.asarray(jac[:, j] - fd))
        assert np.all(error <= 2e-6 * np.abs(np.asarray(fd)) + 1e-9 * scale), (names[j], jac, fd)


def test_parameters_are_validated_naming_the_field():
    with pytest.raises(sw.models.ParameterError, match="rate_ratio must be below 1"):
        sw.StretchActivation(GAIN, 0.01, 1.0)
    with pytest.raises(sw.models.ParameterError, match="time_to_peak must be positive"):
        sw.StretchActivation(GAIN, 0.0)
    with pytest.raises(sw.models.ParameterError, match="gain must be non-negative"):
        sw.StretchActivation(-GAIN, 0.01)
    with pytest.raises(sw.models.ParameterError, match="sync_fraction must be in"):
        _model(sync_fraction=1.5)
    with pytest.raises(sw.models.ParameterError, match="sync_fraction needs a"):
        sw.ParallelSpringWing(1.0, 1.0, 1.0, 0.0, 1.0, 1.0, sync_fraction=0.5)
    with pytest.raises(sw.models.ParameterError, match="friction is not supported"):
        sw.ParallelSpringWing(1.0, 1.0, 1.0, 0.0, 1.0, 1.0, friction=0.1,
                              stretch_activation=sw.StretchActivation(GAIN, 0.01))
    with pytest.raises(sw.models.ParameterError, match="stretch_activation is solved by"):
        sw.solve_point(_model())
    with pytest.raises(sw.models.ParameterError, match="stretch_activation is required"):
        sw.solve_self_excited(sw.ParallelSpringWing(1.0, 1.0, 1.0, 0.0, 1.0, 1.0))
    with pytest.raises(sw.models.ParameterError, match="feedback_gain must be non-negative"):
        make_self_excited(dict(HAWKMOTH, loss=0.0, torque_amplitude=T0, frequency=FS,
                               feedback_gain=-1.0, time_to_peak=0.01))


@pytest.mark.slow
def test_cli_self_excited(capsys):
    argv = ["self-excited", "--inertia", HAWKMOTH["inertia"], "--stiffness",
            HAWKMOTH["stiffness"], "--drag", HAWKMOTH["drag"], "--feedback-gain", GAIN,
            "--time-to-peak", 0.3 * TN, "--json"]
    out = cli_json(argv, capsys)
    for key in ("regime", "frequency", "wing_amplitude", "mean_power", "onset_time_to_peak",
                "stability", "efficiency", "weis_fogh", "reduced_stiffness", "muscle_phase",
                "floquet_multipliers", "status"):
        assert key in out, key
    assert out["regime"] == "self_excited" and out["stability"] == "stable"
    ref = [p for p in FIXTURE["points"]
           if p["inputs"]["loss"] == 0 and p["inputs"]["time_to_peak_ratio"] == 0.3][0]
    assert np.isclose(out["frequency"], ref["reference"]["frequency"], rtol=RTOL)
    assert np.isclose(out["wing_amplitude"], ref["reference"]["amplitude"], rtol=RTOL)
    assert len(out["floquet_multipliers"]) == 3
    # the synchronous flags are required only above K_r = 0
    code, _, err = cli(argv[:-1] + ["--sync-fraction", "0.5"], capsys)
    assert code == 2 and "--torque-amplitude is required" in err
    code, _, err = cli(argv[:-1] + ["--rate-ratio", "1.5"], capsys)
    assert code == 2 and err.count("\n") == 1 and "--rate-ratio must be below 1" in err


def test_sweep_file_and_figure_share_the_grid_and_keys_are_validated():
    """The shipped map's grid is the figure's; the analysis takes the stretch activation's keys
    and refuses out-of-range values and a friction, naming the key."""
    import tomllib

    from springwing_jax.figures.selfexcited import HAWKMOTH as FIG
    from springwing_jax.figures.selfexcited import grid
    from springwing_jax.sweep import SweepError, load_sweep, parse_sweep

    path = os.path.join(HERE, "..", "sweeps", "self_excited.toml")
    spec = load_sweep(path)
    kr, t0 = grid(False)
    assert spec.analysis == "self_excited" and spec.size == 10_000
    assert np.allclose(spec.axes["sync_fraction"], kr, rtol=1e-12)
    assert np.allclose(spec.axes["time_to_peak"], t0, rtol=1e-12)
    for key, value in FIG.items():
        assert np.isclose(spec.scalars[key], value, rtol=1e-12), key
    with open(path, "rb") as f:
        data = tomllib.load(f)
    for key, value, message in (("sync_fraction", 1.5, "at most 1"),
                                ("rate_ratio", 1.0, "below 1"),
                                ("time_to_peak", -1.0, "positive"),
                                ("friction", 0.1, "unknown parameter")):
        bad = dict(data, grid=dict(data["grid"], **{key: value}))
        with pytest.raises(SweepError, match=f"grid.{key}: .*{message}"):
            parse_sweep(bad)


@pytest.mark.slow
def test_the_map_sweep_and_its_figure(tmp_path):
    """A small map through the sweep machinery, and the figure drawn from it (quick grid)."""
    import xarray as xr

    from springwing_jax.figures import make_all

    written = make_all(tmp_path, quick=True, only=["self_excited"], stream=False)
    assert {p.suffix for p in written["self_excited"]} == {".png", ".pdf", ".nc"}
    with xr.open_dataset(tmp_path / "self_excited.nc") as ds:
        regime = ds.regime.values
        assert set(np.unique(regime)) >= {0, 1, 2}
        assert np.all(ds.frequency_ratio.values[regime == 2] == 1.0)
        assert np.all(ds.mean_power.values[regime == 0] == 0.0)
        assert bool(np.all(ds.converged.values[regime != 3]))
