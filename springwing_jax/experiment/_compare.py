"""Measured against simulated resonance, amplitude by amplitude (the paper's `fig:comparison`).

Lynch et al. (2021, "Quasi-steady simulation predicts experimental resonant frequency") compare,
at each motor amplitude, the resonant frequency and the peak kinematic gain of the experiment
with those of a quasi-steady simulation of the same system. The measured resonance is estimated
here two ways, both reported:

- the exact maximiser of a smooth fit through the measured `G_K(f)` points: a cubic smoothing
  spline (`scipy.interpolate.make_smoothing_spline`, its smoothing chosen by generalised
  cross-validation), maximised exactly over the sampled span from the roots of its derivative;
  a maximum at either end of the span is not a resonance (NaN, `peak_interior = False`);
- the paper's estimator (Lynch et al. 2021, "Data Analysis"): a 5th-order polynomial through the
  12 points nearest the sampled peak (`polyfit_resonance`).

The simulated resonance is the engine's exact one (`resonance`, docs/model.md §4.4) for the
simulated Dataset's system at that amplitude. Relative errors are
`(simulated - measured) / measured`.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy import interpolate

from .._parameters import optional_parameter_names
from .._resonance import polyfit_resonance, resonance
from .._steady import SolverConfig
from .._twins import jit_twin
from ..models import SeriesSpringWing
from ._dataset import RIG_FIELDS

MIN_POINTS = 5
"""Fewest measured frequencies at an amplitude for the smoothing spline."""


class CompareError(ValueError):
    """Datasets that cannot be compared; the message names which and why."""


class AmplitudeComparison(eqx.Module):
    """Measured and simulated resonance at one motor amplitude (deg).

    Frequencies in Hz. `measured_*` from the smoothing spline, `polyfit_*` from the paper's
    polynomial, `simulated_*` from the engine; `points` measured frequencies were used.
    """

    motor_amplitude: float
    measured_frequency: float
    measured_gain: float
    polyfit_frequency: float
    polyfit_gain: float
    simulated_frequency: float
    simulated_gain: float
    points: int
    peak_interior: bool
    simulated_converged: bool


class Comparison(eqx.Module):
    """All amplitudes common to both Datasets, and the two systems compared."""

    rows: tuple
    measured_system: dict
    simulated_system: dict


def smooth_peak(frequencies, gains):
    """Exact maximum of a smoothing spline through `(frequency, gain)` points.

    **Returns:** `(frequency, gain, interior)`; NaN (and `interior` False) with fewer than
    `MIN_POINTS` finite points or when the maximum lies at an end of the sampled span.
    """
    f = np.asarray(frequencies, dtype=float)
    g = np.asarray(gains, dtype=float)
    ok = np.isfinite(f) & np.isfinite(g)
    f, g = f[ok], g[ok]
    order = np.argsort(f)
    f, g = f[order], g[order]
    if len(f) < MIN_POINTS:
        return math.nan, math.nan, False
    spline = interpolate.make_smoothing_spline(f, g)
    slope = interpolate.PPoly.from_spline(spline.derivative())
    crit = slope.roots(extrapolate=False)
    crit = crit[np.isfinite(crit) & (crit > f[0]) & (crit < f[-1])]
    cand = np.concatenate([crit, [f[0], f[-1]]])
    values = spline(cand)
    best = int(np.argmax(values))
    if best >= len(crit):
        return math.nan, math.nan, False
    return float(cand[best]), float(values[best]), True


def _system(ds, which):
    """The rig parameters of a Dataset (its scalar coordinates)."""
    out = {}
    for name in RIG_FIELDS:
        if name not in ds.coords:
            raise CompareError(f"{which}: no {name!r} coordinate (needs a dimensional series "
                               "sweep or an analysed experiment)")
        value = np.asarray(ds[name].values)
        if value.size != 1:
            raise CompareError(f"{which}: {name} takes {value.size} values; compare needs one "
                               "system (select one first)")
        out[name] = float(value.reshape(()))
    # An optional term of the rig (a Coulomb friction: `springwing fit`'s fitted.toml, a sweep
    # with a `friction` key) enters the simulated system; absent, it stays absent.
    for name in optional_parameter_names("series", "dimensional"):
        if name in ds.coords and np.asarray(ds[name].values).size == 1:
            out[name] = float(np.asarray(ds[name].values).reshape(()))
    return out


def _check(ds, which):
    if ds.attrs.get("model") != "series" or ds.attrs.get("form") != "dimensional":
        raise CompareError(f"{which}: not a dimensional series Dataset (model="
                           f"{ds.attrs.get('model')!r}, form={ds.attrs.get('form')!r})")
    for dim in ("motor_amplitude", "frequency"):
        if dim not in ds.dims:
            raise CompareError(f"{which}: no {dim!r} dimension")
    if "gain" not in ds:
        raise CompareError(f"{which}: no 'gain' variable")
    extra = [d for d in ds["gain"].dims if d not in ("motor_amplitude", "frequency")]
    if extra:
        raise CompareError(f"{which}: gain has other dimensions ({', '.join(extra)}); select "
                           "one value of each first")


@jit_twin
def _resonances(system, config):
    return jax.vmap(lambda s: resonance(s, config))(system)


def compare(measured, simulated, config=SolverConfig()):
    """Resonance of a measured and a simulated Dataset on their common motor amplitudes.

    **Arguments:**

    - `measured`: an analysed experiment (`analyse`), or any dimensional series sweep.
    - `simulated`: a dimensional series sweep (`springwing sweep`) over `motor_amplitude` and
      `frequency`; its scalar `inertia`, `stiffness`, `drag`, `loss` (and `friction`, where it
      has one) define the simulated system.
    - `config`: the engine's settings for the exact simulated resonance.

    **Returns:** a `Comparison`. Raises `CompareError` for Datasets of another kind, or without a
    common motor amplitude.
    """
    _check(measured, "MEASURED")
    _check(simulated, "SIMULATED")
    meas_sys = _system(measured, "MEASURED")
    sim_sys = _system(simulated, "SIMULATED")
    m_amps = np.asarray(measured["motor_amplitude"].values, dtype=float)
    s_amps = np.asarray(simulated["motor_amplitude"].values, dtype=float)
    common = [a for a in m_amps if np.any(np.isclose(s_amps, a, rtol=0, atol=1e-9))]
    if not common:
        raise CompareError("MEASURED and SIMULATED have no motor amplitude in common "
                           f"(measured: {', '.join(f'{a:g}' for a in m_amps)}; simulated: "
                           f"{', '.join(f'{a:g}' for a in s_amps)} deg)")
    n = len(common)
    full = {k: jnp.full(n, v, dtype=jnp.float64) for k, v in sim_sys.items()}
    optional = {k: full[k] for k in optional_parameter_names("series", "dimensional")
                if k in full}
    system = SeriesSpringWing(full["inertia"], full["stiffness"], full["drag"], full["loss"],
                              jnp.deg2rad(jnp.asarray(common, dtype=jnp.float64)),
                              jnp.ones(n, dtype=jnp.float64), **optional)
    res = jax.device_get(_resonances(system, config))
    freqs = np.asarray(measured["frequency"].values, dtype=float)
    gain = measured["gain"].transpose("motor_amplitude", "frequency")
    rows = []
    for k, amp in enumerate(common):
        g = np.asarray(gain.sel(motor_amplitude=amp).values, dtype=float)
        f_s, g_s, interior = smooth_peak(freqs, g)
        f_p, g_p = polyfit_resonance(freqs, g)
        ok = bool(res.converged[k])
        rows.append(AmplitudeComparison(
            motor_amplitude=float(amp),
            measured_frequency=f_s, measured_gain=g_s,
            polyfit_frequency=f_p, polyfit_gain=g_p,
            simulated_frequency=float(res.resonant_frequency[k]) if ok else math.nan,
            simulated_gain=float(res.peak_gain[k]) if ok else math.nan,
            points=int(np.isfinite(g).sum()), peak_interior=interior, simulated_converged=ok,
        ))
    return Comparison(tuple(rows), meas_sys, sim_sys)


def relative_error(simulated, measured):
    """`(simulated - measured) / measured`, NaN where either is missing."""
    if not (math.isfinite(simulated) and math.isfinite(measured)) or measured == 0:
        return math.nan
    return (simulated - measured) / measured
