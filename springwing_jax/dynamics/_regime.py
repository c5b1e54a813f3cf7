"""The regime of a blended drive: locked to the synchronous drive, or not, as a transient shows
it (docs/model.md §4.7, §5.13).

`solve_self_excited` finds the orbit locked to the drive where one is stable (`entrained`) and
the self-excited limit cycle at `K_r = 0`. Where the locked orbit is unstable or is not found,
the motion is not locked to the drive, and the only way to say what it does is to follow it:
`self_excited_regime` integrates those points from rest (a `K_r = 0` point from the
describing-function amplitude) for `settle_periods` drive periods, then measures
`measure_periods` more: its velocity reversals give the mean wingbeat frequency (the reversals'
count over their time span) and each stroke's amplitude (`|th|` at a reversal, on the cubic
Hermite interpolant of the angle between samples), and the state sampled once per drive period
(a stroboscope) says whether it repeats at the drive's period. A point whose stroboscope and
strokes repeat (to `lock_tolerance` of the amplitude) is `entrained` (a stable locked orbit
the shooting missed); the others are `unlocked`, with that frequency, the mean stroke
amplitude and the strokes' spread `(max - min) / mean`.

The transient is the 4-state system of eq. (M36) in the canonical form on the drive's clock:
with `TransientConfig(steps_per_period=n)` (the sweeps' `REGIME_TRANSIENT`, 64) fixed
Dormand-Prince 8 steps on the engine's `lax.scan` integrator (`_integrate.integrate`), period by
period; with `steps_per_period=None` diffrax's adaptive `diffeqsolve` (PID controller), sampled
at the same 64 points per period. Both feed the same stroke and stroboscope tracker.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._autonomous import autonomous_estimate
from .._flow import tableau
from .._integrate import batch_max, integrate
from .._selfexcited import Regime, SelfExcitedResult, solve_self_excited
from .._steady import SolverConfig
from .._twins import jit_twin
from ._simulate import TransientConfig, _solver

REGIME_TRANSIENT = TransientConfig(steps_per_period=64)
"""The transient of a regime sweep: 64 fixed Dormand-Prince 8 steps per drive period."""

SETTLE_PERIODS = 200
MEASURE_PERIODS = 100
LOCK_TOLERANCE = 1e-3
_SAMPLES = 64  # per drive period, of the adaptive path's dense output


class Motion(eqx.Module):
    """What a transient's measuring window shows, canonical units (drive clock).

    **Fields:** `frequency` (the mean wingbeat frequency over the drive's, `f / f_s`: the
    reversals' rate, two per wingbeat), `amplitude` (mean `|p|` at the reversals),
    `spread` (`(max - min) / mean` of those), `strobe_spread` (the largest range of `p` and `p'`
    sampled once per drive period, over `amplitude`), `reversals` (their count), `success`.
    """

    frequency: jnp.ndarray
    amplitude: jnp.ndarray
    spread: jnp.ndarray
    strobe_spread: jnp.ndarray
    reversals: jnp.ndarray
    success: jnp.ndarray


class _Tracker(eqx.Module):
    count: jnp.ndarray
    first: jnp.ndarray
    last: jnp.ndarray
    low: jnp.ndarray
    high: jnp.ndarray
    total: jnp.ndarray
    strobe: jnp.ndarray  # (p min, p max, v min, v max)


def _start_tracker(like):
    inf = jnp.full_like(like, jnp.inf)
    zero = jnp.zeros_like(like)
    return _Tracker(count=zero, first=inf, last=-inf, low=inf, high=-inf, total=zero,
                    strobe=jnp.stack([inf, -inf, inf, -inf]))


def _reversals(tau, p, v):
    """Velocity reversals between consecutive samples: `(mask, time, |p|)` per interval, each
    located on the cubic Hermite interpolant of `p` (from `p`, `p'` at the samples) by two
    Newton steps on its derivative from the linear interpolation of `p'`."""
    h = tau[1:] - tau[:-1]
    p0, p1, v0, v1 = p[:-1], p[1:], v[:-1], v[1:]
    mask = (v0 > 0) != (v1 > 0)
    s = jnp.where(mask, v0 / jnp.where(mask, v0 - v1, 1.0), 0.5)

    def hermite(s):
        s2, s3 = s * s, s * s * s
        value = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (
            -2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
        slope = (6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * h * v0 + (
            -6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * h * v1
        curve = (12 * s - 6) * p0 + (6 * s - 4) * h * v0 + (-12 * s + 6) * p1 + (
            6 * s - 2) * h * v1
        return value, slope, curve

    for _ in range(2):
        _, slope, curve = hermite(s)
        s = jnp.clip(s - slope / jnp.where(curve == 0, 1.0, curve), 0.0, 1.0)
    value, _, _ = hermite(s)
    return mask, tau[:-1] + s * h, jnp.abs(value)


def _update(tr, tau, p, v):
    """The tracker after one drive period's samples `(tau, p, v)` (both ends included; the
    first sample is the stroboscope's)."""
    mask, when, peak = _reversals(tau, p, v)
    n = jnp.sum(mask.astype(p.dtype))
    first = jnp.min(jnp.where(mask, when, jnp.inf))
    last = jnp.max(jnp.where(mask, when, -jnp.inf))
    strobe = jnp.stack([jnp.minimum(tr.strobe[0], p[0]), jnp.maximum(tr.strobe[1], p[0]),
                        jnp.minimum(tr.strobe[2], v[0]), jnp.maximum(tr.strobe[3], v[0])])
    return _Tracker(count=tr.count + n, first=jnp.minimum(tr.first, first),
                    last=jnp.maximum(tr.last, last),
                    low=jnp.minimum(tr.low, jnp.min(jnp.where(mask, peak, jnp.inf))),
                    high=jnp.maximum(tr.high, jnp.max(jnp.where(mask, peak, -jnp.inf))),
                    total=tr.total + jnp.sum(jnp.where(mask, peak, 0.0)), strobe=strobe)


def _motion_of(tr, ok):
    amplitude = tr.total / tr.count
    # reversals per unit drive phase, two per wingbeat, times the drive period 2 pi
    frequency = (tr.count - 1) / (tr.last - tr.first) * np.pi
    strobe = jnp.maximum(tr.strobe[1] - tr.strobe[0], tr.strobe[3] - tr.strobe[2]) / amplitude
    good = ok & (tr.count >= 3)
    nan = jnp.full_like(amplitude, jnp.nan)
    return Motion(frequency=jnp.where(good, frequency, nan),
                  amplitude=jnp.where(good, amplitude, nan),
                  spread=jnp.where(good, (tr.high - tr.low) / amplitude, nan),
                  strobe_spread=jnp.where(good, strobe, nan), reversals=tr.count,
                  success=good)


def motion_transient(osc, y0, config=REGIME_TRANSIENT, settle_periods=SETTLE_PERIODS,
                     measure_periods=MEASURE_PERIODS):
    """The `Motion` of the canonical oscillator `osc` (with its feedback; drive clock) from the
    state `y0 = (p, p', q, r)` at drive phase 0: `settle_periods` periods left to settle, then
    `measure_periods` periods measured. Fixed steps on the engine's scan
    (`config.steps_per_period`) or diffrax's adaptive solve (`None`)."""
    zero = jnp.zeros_like(y0[0])
    start = (y0[0], y0[1], zero, zero, y0[2], y0[3])
    n = config.steps_per_period
    tab = tableau()
    if n is not None:
        def period(y, _):
            return integrate(osc.rates, 0.0, y, 2 * np.pi, n, tab), None

        settled, _ = jax.lax.scan(period, start, None, length=settle_periods)
        grid = np.linspace(0.0, 2 * np.pi, n + 1)

        def measure(carry, k):
            y, tr = carry
            y1, nodes = integrate(osc.rates, 0.0, y, 2 * np.pi, n, tab, save_nodes=2)
            tau = 2 * np.pi * (settle_periods + k) + jnp.asarray(grid)
            return (y1, _update(tr, tau, nodes[0], nodes[1])), None

        (y_end, tr), _ = jax.lax.scan(measure, (settled, _start_tracker(zero)),
                                      jnp.arange(measure_periods, dtype=float))
        ok = jnp.all(jnp.isfinite(jnp.stack(y_end)))
        return _motion_of(tr, ok)
    import diffrax as dfx

    term = dfx.ODETerm(osc.vector_field)
    controller = dfx.PIDController(rtol=config.rtol, atol=config.atol, pcoeff=0.3, icoeff=0.3)
    t_settle = 2 * np.pi * settle_periods
    t_end = 2 * np.pi * (settle_periods + measure_periods)
    ts = jnp.asarray(np.linspace(t_settle, t_end, _SAMPLES * measure_periods + 1))
    sol = dfx.diffeqsolve(term, _solver(config.solver), 0.0, t_end, None, jnp.stack(start),
                          saveat=dfx.SaveAt(ts=ts), stepsize_controller=controller,
                          max_steps=config.max_steps, throw=False)
    ys = sol.ys
    ok = (sol.result == dfx.RESULTS.successful) & jnp.all(jnp.isfinite(ys))
    idx = np.arange(measure_periods)[:, None] * _SAMPLES + np.arange(_SAMPLES + 1)[None, :]

    def measure(tr, k):
        rows = jnp.asarray(idx)[k]
        return _update(tr, ts[rows], ys[rows, 0], ys[rows, 1]), None

    tr, _ = jax.lax.scan(measure, _start_tracker(zero), jnp.arange(measure_periods))
    return _motion_of(tr, ok)


def self_excited_regime(model, config=SolverConfig(), transient_config=REGIME_TRANSIENT, *,
                        settle_periods=SETTLE_PERIODS, measure_periods=MEASURE_PERIODS,
                        lock_tolerance=LOCK_TOLERANCE, branch=None) -> SelfExcitedResult:
    """`solve_self_excited`, with every point it leaves without an orbit classified from a
    transient (`classify_unlocked`; the module docstring). Points on an orbit are as
    `solve_self_excited` gives them, and a batch none of whose points needs a transient
    integrates none. `branch` as for `solve_self_excited`."""
    result = solve_self_excited(model, config, branch=branch)
    return classify_unlocked(model, result, transient_config, settle_periods=settle_periods,
                             measure_periods=measure_periods, lock_tolerance=lock_tolerance)


def needs_transient(model, result):
    """Whether a point of `solve_self_excited`'s `result` is left without an orbit: `unlocked`,
    or a `K_r = 0` point above the onset whose limit cycle was not solved."""
    autonomous = model.blend == 0
    return (result.regime == Regime.unlocked) | (
        autonomous & (result.regime == Regime.self_excited) & ~result.converged)


def classify_unlocked(model, result, transient_config=REGIME_TRANSIENT, *,
                      settle_periods=SETTLE_PERIODS, measure_periods=MEASURE_PERIODS,
                      lock_tolerance=LOCK_TOLERANCE) -> SelfExcitedResult:
    """`result` (of `solve_self_excited(model)`) with the points `needs_transient` picks
    classified from a transient: an `unlocked` point gets the transient's mean wingbeat
    frequency, mean stroke amplitude and spread, or turns `entrained` where the transient
    repeats at the drive's period (a stable locked orbit the shooting missed: its stroboscope
    and strokes within `lock_tolerance` of the amplitude); a `K_r = 0` point gets the
    transient's frequency and amplitude."""
    autonomous = model.blend == 0
    need = needs_transient(model, result)

    def run():
        osc = model.canonical_blended()
        _, amp = autonomous_estimate(model.canonical_autonomous())
        # K_r = 0: from the describing function's amplitude (rad, over the drive clock's
        # angle scale); with a drive, from rest
        p0 = jnp.where(autonomous & jnp.isfinite(amp) & (amp > 0), amp / model.angle_scale(),
                       0.0)
        zero = jnp.zeros_like(p0)
        return motion_transient(osc, (p0, zero, zero, zero), transient_config, settle_periods,
                                measure_periods)

    def skip():
        nan = jnp.full_like(result.wing_amplitude, jnp.nan)
        return Motion(frequency=nan, amplitude=nan, spread=nan, strobe_spread=nan,
                      reversals=nan, success=jnp.zeros_like(need))

    motion = jax.lax.cond(batch_max(need.astype(jnp.int32)) > 0, run, skip)
    locked = motion.success & (motion.strobe_spread < lock_tolerance) & (
        motion.spread < lock_tolerance)
    fs = jnp.asarray(model.frequency, float)
    use = need & motion.success
    regime = Regime.where(need & ~autonomous & locked, Regime.entrained, result.regime)
    return eqx.tree_at(
        lambda r: (r.regime, r.wingbeat_frequency, r.frequency_ratio, r.wing_amplitude,
                   r.amplitude_spread), result,
        (regime, jnp.where(use, motion.frequency * fs, result.wingbeat_frequency),
         jnp.where(use, motion.frequency, result.frequency_ratio),
         jnp.where(use, motion.amplitude * model.angle_scale(), result.wing_amplitude),
         jnp.where(use, motion.spread, result.amplitude_spread)))


@jit_twin
def self_excited_regime_jit(model, config=SolverConfig(), transient_config=REGIME_TRANSIENT, *,
                            branch=None):
    """`self_excited_regime` compiled by `jit_twin`."""
    return self_excited_regime(model, config, transient_config, branch=branch)


@jit_twin
def classify_unlocked_jit(model, result, transient_config=REGIME_TRANSIENT):
    """`classify_unlocked` compiled by `jit_twin`."""
    return classify_unlocked(model, result, transient_config)
