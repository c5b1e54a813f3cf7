"""Physical helpers of the paper's section on the experimental system (docs/model.md §1).

All functions are pure `jax.numpy` expressions, so they vectorise and differentiate.
"""

import jax.numpy as jnp

WATER_DENSITY = 997.0
"""Density of water in kg/m^3 used throughout the paper."""


def drag_coefficient(alpha):
    """Dickinson's drag coefficient, `C_D(alpha) = 1.92 - 1.55 cos(2.04 alpha - 9.82)`.

    Implemented literally as written (docs/model.md §1.2), with `alpha` in **radians** and
    `alpha = 0` for the paper's vertical wing, which gives `C_D(0) = 3.35` (the paper uses 3.4).

    **Arguments:**

    - `alpha`: angle in radians.

    **Returns:** the drag coefficient (-).
    """
    return 1.92 - 1.55 * jnp.cos(2.04 * alpha - 9.82)


def drag_torque_coefficient(span, chord, drag_coeff=3.4, density=WATER_DENSITY, r3_hat_cubed=0.25):
    """Quasi-steady drag torque coefficient `Gamma = 0.5 rho C_D R^5 / AR * r3_hat^3`.

    With aspect ratio `AR = R / c`; a rectangular wing has `r3_hat^3 = 1/4`.

    **Arguments:**

    - `span`: wing length `R` (m).
    - `chord`: wing chord `c` (m).
    - `drag_coeff`: `C_D` (-), default the paper's 3.4.
    - `density`: fluid density (kg/m^3).
    - `r3_hat_cubed`: cube of the non-dimensional third moment of area.

    **Returns:** `Gamma` in N m s^2.
    """
    aspect_ratio = span / chord
    return 0.5 * density * drag_coeff * span**5 / aspect_ratio * r3_hat_cubed


def added_mass_inertia(span, chord, density=WATER_DENSITY):
    """Added-mass inertia of a fluid cylinder of radius `c/2` and length `R` about its base.

    `m_A = rho (pi/4) R c^2`, `I_A = m_A c^2 / 16 + m_A R^2 / 3`. The paper's wing
    (`R = 0.10`, `c = 0.036`, water) gives `I_A = 3.465e-4 kg m^2`.

    **Returns:** `I_A` in kg m^2.
    """
    mass = density * jnp.pi / 4 * span * chord**2
    return mass * chord**2 / 16 + mass * span**2 / 3


def torsion_spring_stiffness(shear_modulus, radius, length):
    """Stiffness of a circular torsion rod, `k = mu pi r^4 / (2 L)` (N m/rad)."""
    return shear_modulus * jnp.pi * radius**4 / (2 * length)


def weis_fogh_number(inertia, drag, wing_amplitude):
    """Weis-Fogh number `N = I / (Gamma th0)`: peak inertial over peak aerodynamic torque."""
    return inertia / (drag * wing_amplitude)


def reduced_stiffness(stiffness, inertia, frequency):
    """Reduced stiffness `K_hat = k / (I w^2)` with `w = 2 pi f` (`frequency` in Hz)."""
    omega = 2 * jnp.pi * frequency
    return stiffness / (inertia * omega**2)


def stiffness_from_reduced(reduced, inertia, frequency):
    """Inverse of `reduced_stiffness`: `k = K_hat I w^2`."""
    omega = 2 * jnp.pi * frequency
    return reduced * inertia * omega**2


def natural_frequency(stiffness, inertia):
    """Undamped natural frequency `f_n = sqrt(k / I) / (2 pi)` in Hz."""
    return jnp.sqrt(stiffness / inertia) / (2 * jnp.pi)


def normalised_torque(torque_amplitude, inertia, wing_amplitude, frequency):
    """Parallel forcing in non-dimensional form, `T_hat = T0 / (I th0 w^2)` (docs/model.md §3)."""
    omega = 2 * jnp.pi * frequency
    return torque_amplitude / (inertia * wing_amplitude * omega**2)
