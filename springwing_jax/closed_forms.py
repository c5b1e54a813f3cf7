"""Closed forms (docs/model.md §6; paper: Bennett's resonance, parallel efficiency, Weis-Fogh
diagram, quality-factor fit). Pure `jax.numpy`; they vectorise and differentiate.

These assume sinusoidal wing motion; the engine's exact steady states differ from them where the
drag makes the motion non-sinusoidal (`tests/test_closed_forms.py` states by how much).
"""

import jax.numpy as jnp

QUALITY_FIT_C1 = 0.18
QUALITY_FIT_C1_CI = 0.01
QUALITY_FIT_C2 = 1.11
QUALITY_FIT_C2_CI = 0.03


def bennett_reduced_stiffness(weis_fogh):
    """Series resonant (optimal) reduced stiffness, `K_hat = sqrt(1 + 4 / N^2)` (Bennett et al.)."""
    return jnp.sqrt(1 + 4 / weis_fogh**2)


def bennett_frequency(natural_frequency, weis_fogh):
    """Series resonant frequency, `w_r = w_n / (1 + 4 / N^2)^(1/4)` (same units as the input)."""
    return natural_frequency / (1 + 4 / weis_fogh**2) ** 0.25


def parallel_resonant_reduced_stiffness(weis_fogh):
    """Parallel resonance, `K_hat = 1` for every `N`."""
    return jnp.ones_like(jnp.asarray(weis_fogh, dtype=float))


def parallel_resonant_efficiency(weis_fogh, loss):
    """Parallel efficiency at resonance, `eta = 1 / (1 + (3 pi / 8) gamma N)`."""
    return 1 / (1 + 3 * jnp.pi / 8 * loss * weis_fogh)


def weis_fogh_works(weis_fogh, loss):
    """Non-dimensional works per half-stroke at parallel resonance, torques normalised by the
    peak aero torque: `(W_aero, W_struct) = (4/3, (pi/2) gamma N)`."""
    w_aero = jnp.full_like(jnp.asarray(weis_fogh, dtype=float), 4 / 3)
    return w_aero, jnp.pi / 2 * loss * weis_fogh


def weis_fogh_torques(q, weis_fogh, reduced_stiffness, loss):
    """Normalised torques against normalised angle `q` (the Weis-Fogh diagram, first quarter).

    **Returns:** `(aero, structural, elastic, inertial)` =
    `(1 - q^2, gamma K N sqrt(1 - q^2), K N q, -N q)`.
    """
    n, k = weis_fogh, reduced_stiffness
    return 1 - q**2, loss * k * n * jnp.sqrt(1 - q**2), k * n * q, -n * q


def quality_factor_fit(weis_fogh):
    """The paper's empirical fit `Q = c1 N + c2`, `c1 = 0.18 +- 0.01`, `c2 = 1.11 +- 0.03`."""
    return QUALITY_FIT_C1 * weis_fogh + QUALITY_FIT_C2
