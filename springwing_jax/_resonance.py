"""Resonance of a dimensional series system and its quality factor (docs/model.md §4.4).

For a fixed motor amplitude the resonant frequency `f_r` maximises the kinematic gain `G_K(f)`.
It is found from the exact derivative `dG_K/df` (forward mode through the steady state, via the
implicit function theorem) by bisection on its sign, after a coarse scan has bracketed it; the
half-maximum frequencies, where `G_K = G_K(f_r) / 2`, are root solves by bisection on the gain
itself (`_maximise.search`). `Q = f_r / (f_hi - f_lo)`. The paper's own estimator (5th-order
polynomial through the 12 samples nearest the sampled peak) is `polyfit_resonance`.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._maximise import search
from ._observable import observable
from ._point import solve_point
from ._steady import SolverConfig
from ._twins import jit_twin
from .closed_forms import bennett_frequency
from .models import SeriesSpringWing
from .models._base import require_point
from .physics import natural_frequency

PAPER_FREQUENCIES = np.round(np.arange(0.5, 4.0 + 1e-9, 0.2), 10)
"""The paper's sampled drive frequencies (Hz): 0.5 to 3.9 in 0.2 steps (stop not on the grid)."""


class Resonance(eqx.Module):
    """Resonance of one series system at one motor amplitude. `quality_factor` is NaN when the
    gain never falls to half its peak below `f_r` (`has_lower_half` False)."""

    resonant_frequency: Float[Array, "*batch"] = observable(
        "Hz", "frequency of maximum kinematic gain")
    peak_gain: Float[Array, "*batch"] = observable("1", "kinematic gain at resonance")
    quality_factor: Float[Array, "*batch"] = observable(
        "1", "Q = f_r / (f_hi - f_lo), full width at half the peak gain")
    lower_frequency: Float[Array, "*batch"] = observable(
        "Hz", "half-maximum frequency below resonance")
    upper_frequency: Float[Array, "*batch"] = observable(
        "Hz", "half-maximum frequency above resonance")
    natural_frequency: Float[Array, "*batch"] = observable("Hz", "sqrt(k / I) / (2 pi)")
    weis_fogh: Float[Array, "*batch"] = observable("1", "Weis-Fogh number at resonance")
    reduced_stiffness: Float[Array, "*batch"] = observable(
        "1", "reduced stiffness at resonance")
    bennett_frequency: Float[Array, "*batch"] = observable(
        "Hz", "f_n / (1 + 4/N^2)^(1/4) at that N")
    efficiency: Float[Array, "*batch"] = observable("1", "dynamic efficiency at resonance")
    error_estimate: Float[Array, "*batch"] = observable(
        "1", "estimated relative error of the solve at the resonance (PointResult.error_estimate)")
    converged: Bool[Array, "*batch"] = observable(
        "1", "peak bracketed and all solves converged", dtype=np.bool_)
    has_lower_half: Bool[Array, "*batch"] = observable(
        "1", "the gain falls to half its peak below resonance", dtype=np.bool_, sweep=False)


class BranchResonance(eqx.Module):
    """Resonance of a series system with a cubic spring, from its frequency-response branch
    (`continuation.branch_resonance`; `resonance` returns it for a model with `cubic_stiffness`).

    The peak is the largest gain of the branch's STABLE orbits (what a quasi-static sweep can
    reach), at a fold where the stable branch ends there. `quality_factor` follows (M12) only
    where its definition holds, one half-maximum crossing of the stable branch on each side of
    the peak (`quality_factor_defined`); it is NaN otherwise.
    """

    resonant_frequency: Float[Array, ""] = observable(
        "Hz", "frequency of the largest gain of the stable branch")
    peak_gain: Float[Array, ""] = observable("1", "kinematic gain there")
    jump_up_frequency: Float[Array, ""] = observable(
        "Hz", "fold at which a quasi-static sweep jumps up in amplitude (NaN: none)")
    jump_down_frequency: Float[Array, ""] = observable(
        "Hz", "fold at which a quasi-static sweep jumps down in amplitude (NaN: none)")
    hysteresis_width: Float[Array, ""] = observable(
        "Hz", "|jump_down - jump_up|: the range with two stable orbits (NaN: no fold)")
    quality_factor: Float[Array, ""] = observable(
        "1", "Q = f_r / (f_hi - f_lo) where one half-maximum crossing lies on each side")
    lower_frequency: Float[Array, ""] = observable(
        "Hz", "half-maximum frequency below resonance (NaN unless the only one)")
    upper_frequency: Float[Array, ""] = observable(
        "Hz", "half-maximum frequency above resonance (NaN unless the only one)")
    natural_frequency: Float[Array, ""] = observable("Hz", "sqrt(k / I) / (2 pi)")
    efficiency: Float[Array, ""] = observable("1", "dynamic efficiency at resonance")
    error_estimate: Float[Array, ""] = observable(
        "1", "estimated relative error of the orbit at resonance")
    converged: Bool[Array, ""] = observable(
        "1", "the branch covers the span and the peak is inside it", dtype=np.bool_)
    quality_factor_defined: Bool[Array, ""] = observable(
        "1", "one half-maximum crossing of the stable branch on each side of the peak",
        dtype=np.bool_)



def resonance(system: SeriesSpringWing, config: SolverConfig = SolverConfig(), *,
              scan_points: int = 48, span: tuple[float, float] = (0.1, 4.0)
              ) -> Resonance | BranchResonance:
    """Resonance of a `SeriesSpringWing` at its motor amplitude (its own `frequency` is ignored).

    **Arguments:**

    - `system`: a `SeriesSpringWing` of scalars (`jax.vmap` over amplitudes or systems).
    - `config`: solver settings.
    - `scan_points`, `span`: the bracketing scan, `scan_points` frequencies geometrically spaced
      over `span` times the natural frequency.

    **Returns:** a `Resonance`; for a system with a `cubic_stiffness` (other than a concrete
    zero), a `BranchResonance` from its frequency-response branch instead (the
    peak of the stable orbits, the jump frequencies and the hysteresis width; docs/model.md
    §4.4), which needs concrete values (not under `jit` or `vmap`).
    """
    if _folds_possible(system):
        from .continuation import branch_resonance

        return branch_resonance(system, config, span=span)[0]
    return resonance_and_gains(system, config, scan_points=scan_points, span=span)[0]


def _folds_possible(system):
    """Whether `system` has a cubic spring (a traced one is refused: the branch is Python)."""
    k3 = getattr(system, "cubic_stiffness", None)
    if k3 is None:
        return False
    if isinstance(k3, jax.core.Tracer):
        raise ValueError("cubic_stiffness: the resonance of a cubic spring follows its "
                         "response branch (springwing_jax.continuation), which needs concrete "
                         "values: call resonance outside jit and vmap")
    return bool(np.asarray(k3) != 0)


def resonance_and_gains(system, config=SolverConfig(), frequencies=(), *, scan_points=48,
                        span=(0.1, 4.0)):
    """`resonance(system, ...)` and the kinematic gains at `frequencies` (Hz, a fixed 1-D
    grid: what `sampled_gains` returns), from one search: the gains are evaluated by the
    search's own loop body after it (`search(also_at=...)`), so that the solver is traced and
    compiled once for both (`springwing resonance` reports the paper's polynomial estimate
    from `PAPER_FREQUENCIES` beside the exact peak).

    **Returns:** `(Resonance, gains)`.
    """
    if not isinstance(system, SeriesSpringWing):
        raise TypeError(f"resonance: system must be a SeriesSpringWing (a dimensional series "
                        f"system), got {type(system).__name__}")
    require_point(system)
    f_n = natural_frequency(system.stiffness, system.inertia)

    def gain(f):
        res = solve_point(eqx.tree_at(lambda s: s.frequency, system, f), config)
        return res.gain, res

    grid = f_n * jnp.geomspace(span[0], span[1], scan_points)
    found = search(gain, grid, half_width=True,
                   also_at=np.asarray(frequencies, dtype=float).reshape(-1))
    peak = found.aux
    f_r = found.x
    converged = found.ok & peak.converged
    nan = jnp.nan
    return Resonance(
        resonant_frequency=jnp.where(converged, f_r, nan),
        peak_gain=jnp.where(converged, peak.gain, nan),
        quality_factor=jnp.where(converged, f_r / (found.upper - found.lower), nan),
        lower_frequency=found.lower,
        upper_frequency=found.upper,
        natural_frequency=f_n,
        weis_fogh=peak.weis_fogh,
        reduced_stiffness=peak.reduced_stiffness,
        bennett_frequency=bennett_frequency(f_n, peak.weis_fogh),
        efficiency=peak.efficiency,
        error_estimate=peak.error_estimate,
        converged=converged,
        has_lower_half=found.has_lower,
    ), found.also


def polyfit_resonance(frequencies, gains, *, points=12, degree=5):
    """The paper's estimator: a 5th-order polynomial through the 12 samples nearest the sampled
    peak, maximised over their span. NumPy, for comparison with `resonance`.

    **Returns:** `(frequency, gain)` of the polynomial's maximum (NaN if fewer samples).
    """
    f = np.asarray(frequencies, dtype=float)
    g = np.asarray(gains, dtype=float)
    ok = np.isfinite(g)
    f, g = f[ok], g[ok]
    if len(f) < max(points, degree + 1):
        return float("nan"), float("nan")
    k = int(np.argmax(g))
    nearest = np.sort(np.argsort(np.abs(f - f[k]))[:points])
    fs, gs = f[nearest], g[nearest]
    poly = np.polynomial.Polynomial.fit(fs, gs, degree)
    crit = poly.deriv().roots()
    crit = crit[np.isreal(crit)].real
    cand = np.concatenate([crit[(crit >= fs[0]) & (crit <= fs[-1])], [fs[0], fs[-1]]])
    best = cand[np.argmax(poly(cand))]
    return float(best), float(poly(best))


def sampled_gains(system, frequencies, config=SolverConfig()):
    """Gains of `system` at each of `frequencies` (Hz), one vmapped solve."""
    freqs = jnp.asarray(frequencies, dtype=float)
    return jax.vmap(
        lambda f: solve_point(eqx.tree_at(lambda s: s.frequency, system, f), config).gain
    )(freqs)


@jit_twin
def resonance_jit(system, config=SolverConfig(), *, scan_points=48, span=(0.1, 4.0)):
    """`resonance`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return resonance(system, config, scan_points=scan_points, span=span)
