"""The canonical (solver-facing) form shared by every model.

Every model of the package, dimensional or not, is integrated in drive-phase time `tau = w t`
with the wing angle scaled by a reference angle `s` (`p = th / s`). Dividing the dimensional
equations of docs/model.md §2 by `I w^2 s` gives, for both models (docs/model.md §3),

    p'' + K p + gamma K p' + c |p'| p' = forcing(tau),

with `K = k / (I w^2)` and `c = Gamma s / I`. The series model drives the spring through the
motor angle `m = D sin(tau)` (in units of `s`): forcing `= K (m + gamma m')`. The parallel
model is driven by the torque `D sin(tau)` (in units of `I w^2 s`). `c = 1 / N_s` where `N_s` is
the Weis-Fogh number built on the scale `s`.

A Coulomb bearing friction `f` adds `mu sign(p')` to the left side, `mu = f / (I w^2 s)`
(docs/model.md §2.5, §5.1). It is an optional term: with `friction = None` (the default of every
model) no friction operation is traced at all. The half-period flow starts at a velocity
reversal and, on an orbit with one reversal per half period, the wing moves one way all along
it, so there `sign(p')` is the constant `direction = -sign(p0)` (`from_reversal`): the term is a
constant torque on each half period, exact, with no smoothing.

A cubic spring `k3` (docs/model.md §2.6) makes the spring torque `K d + K3 d^3` on the
deflection `d` (`m - p` series, `p` parallel), `K3 = k3 s^2 / (I w^2)`: the optional field
`cubic`, absent (`None`) by default, like the friction, so a linear model traces the program
it had before. The spring stays odd and conservative: the half-wave symmetry, the shooting and
the energy balance hold unchanged (its work over a period is zero, and the motor power already
carries its torque).

A delayed stretch activation (docs/model.md §2.7) adds an optional term too: with `feedback`
set (a `Feedback`, `None` by default) the wing feels `-G q`, `q` the output of the two-pole
filter `q'' + (a3 + a4) q' + a3 a4 q = a3 a4 p'` of the wing velocity (`a3 = r3 / w`,
`a4 = r4 / w`, `G = (1 - K_r) g / (I w)`), whose two states are carried LAST in the state
tuple (after the work states of the observables pass). Without it nothing of it is traced.
For an autonomous (self-excited) orbit `w` is the orbit's own frequency, an unknown of the
solve: `at_frequency` rescales the drive-phase clock (`K / nu^2`, `G / nu`, `a / nu`), so the
structural term `gamma K p'` stays `gamma k / w` at the orbit's own `w`.

Working in this form keeps every integration well scaled (one period is `2 pi` long and angles
are O(1)) whatever the dimensional units.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

# Layout of the integrated state (a tuple of scalars: under `vmap` each is one contiguous
# vector). The shooting solve integrates only the first `SHOOTING_SIZE` states; the observables
# pass integrates all `STATE_SIZE`.
ANGLE, VELOCITY, FOURIER_SIN, FOURIER_COS, WORK_AERO, WORK_MOTOR, WORK_STRUCT = range(7)
SHOOTING_SIZE = 4
STATE_SIZE = 7
# With a friction term the observables pass carries its work as one more state, last.
WORK_FRICTION = 7
# With a stretch-activation feedback the observables pass carries the Fourier integrals of the
# muscle torque after the works, and both passes end with the filter's two states.
TORQUE_SIN, TORQUE_COS = 7, 8
FILTER_SIZE = 2


class Feedback(eqx.Module):
    """The canonical delayed stretch-activation feedback (docs/model.md §2.7, eq. (M36)):
    the torque `-gain q` on the wing, `q` the response of the filter
    `q'' + (rise + decay) q' + rise decay q = rise decay p'` to the wing velocity.

    **Fields:** `gain` `G = (1 - K_r) g / (I w)`, `rise` `a3 = r3 / w`, `decay`
    `a4 = r4 / w` (all canonical, `w` the frequency of the drive-phase clock).
    """

    gain: jnp.ndarray
    rise: jnp.ndarray
    decay: jnp.ndarray

    def at_frequency(self, nu):
        """The same feedback on a clock `nu` times faster: `G / nu`, `a / nu`."""
        return Feedback(self.gain / nu, self.rise / nu, self.decay / nu)

    def filter_rates(self, v, q, r):
        """`(q', r')` of the filter states `(q, r = q')` driven by the wing velocity `v`."""
        product = self.rise * self.decay
        return r, product * (v - q) - (self.rise + self.decay) * r


class CanonicalOscillator(eqx.Module):
    """`p'' + K p + gamma K p' + c|p'|p' = forcing(tau)`, one operating point.

    **Fields:**

    - `stiffness`: reduced stiffness `K` (-).
    - `loss`: structural loss factor `gamma` (-).
    - `drag`: non-dimensional drag `c` (-).
    - `drive`: drive amplitude `D`: motor angle (series) or torque (parallel), canonical units.
    - `series`: static; `True` for the series model, `False` for the parallel model.
    - `friction`: Coulomb friction `mu` (canonical torque, `>= 0`), or `None` (default): no
      friction term, nothing of it traced.
    - `direction`: the sign of `p'` the friction opposes, `+-1`, constant over the integrated
      half period (`from_reversal`); `None` (default) for `sign(p')` itself.
    - `cubic`: cubic stiffness `K3` (canonical, any sign): the spring torque is
      `K d + K3 d^3`; `None` (default): a linear spring, nothing of the term traced.
    - `feedback`: a `Feedback` (delayed stretch activation, parallel only; its two filter
      states carried last), or `None` (default): no such term, nothing of it traced.
    """

    stiffness: jnp.ndarray
    loss: jnp.ndarray
    drag: jnp.ndarray
    drive: jnp.ndarray
    series: bool = eqx.field(static=True)
    friction: jnp.ndarray | None = None
    direction: jnp.ndarray | None = None
    cubic: jnp.ndarray | None = None
    feedback: Feedback | None = None

    def __check_init__(self):
        if self.feedback is not None and (self.series or self.friction is not None
                                          or self.cubic is not None):
            raise ValueError("a stretch-activation feedback needs a parallel oscillator "
                             "with a linear spring and without friction (docs/model.md §2.7)")

    @property
    def state_size(self):
        """The number of states of the observables pass: `STATE_SIZE`, plus the friction work,
        or plus the muscle torque's Fourier integrals and the filter states."""
        if self.feedback is not None:
            return STATE_SIZE + 2 + FILTER_SIZE
        return STATE_SIZE + (self.friction is not None)

    @property
    def shooting_size(self):
        """The number of states of the shooting pass: `SHOOTING_SIZE`, plus the filter's."""
        return SHOOTING_SIZE + (FILTER_SIZE if self.feedback is not None else 0)

    def at_frequency(self, nu):
        """This AUTONOMOUS oscillator (no drive) on a drive-phase clock `nu` times faster
        (`tau' = nu tau`, the orbit's own frequency `nu` in units of the clock's): `K / nu^2`,
        the feedback's `G / nu`, `a3 / nu`, `a4 / nu`; `gamma`, `c` (the angle scale is
        unchanged) and the zero drive stay."""
        return dataclasses.replace(self, stiffness=self.stiffness / nu**2,
                                   feedback=self.feedback.at_frequency(nu))

    def muscle_torque(self, sc, q):
        """The parallel actuator's torque with a feedback: `D sin tau - G q` (canonical)."""
        return self.drive * sc[0] - self.feedback.gain * q

    def from_reversal(self, p0):
        """This oscillator on the half period that starts at the velocity reversal `(p0, 0)`:
        the wing travels from `p0` towards `-p0`, so the friction opposes `direction =
        -sign(p0)` all along it (exact on an orbit with one reversal per half period, which
        `sticking_margin` checks). Itself where there is no friction term."""
        if self.friction is None:
            return self
        return dataclasses.replace(self, direction=-jnp.sign(p0))

    def friction_torque(self, v):
        """The Coulomb torque `mu sign(p')` (on the left side), with `direction` for the sign
        where it is set."""
        sign = jnp.sign(v) if self.direction is None else self.direction
        return self.friction * sign

    def without_friction(self):
        return dataclasses.replace(self, friction=None, direction=None)

    def sticking_margin(self, sc, p0):
        """`d R - mu` at the reversal `(p0, 0)` at phase `sc` (canonical torque), `R` the
        acceleration without the friction and `d = -sign(p0)` the direction the wing leaves
        in: positive when the wing leaves the reversal that way (the net torque of everything
        else exceeds the friction and points along `d`); zero or negative when the friction
        holds it (it sticks), or when it would leave the other way: the one-reversal orbit is
        then not the motion (docs/model.md §5.11)."""
        rest = self.without_friction().acceleration(sc, p0, jnp.zeros_like(p0))
        return -jnp.sign(p0) * rest - self.friction

    def reversal_saltation(self, sc, p0):
        """The velocity factor `(|R| - mu) / (|R| + mu)` of the saltation matrix
        `diag(1, a+ / a-)` at the reversal `(p0, 0)`: `a-` and `a+` the accelerations just
        before and after it, where the friction torque jumps by `2 mu` (docs/model.md §4.6)."""
        d = -jnp.sign(p0)
        rest = self.without_friction().acceleration(sc, p0, jnp.zeros_like(p0))
        return (rest - self.friction * d) / (rest + self.friction * d)

    def with_drive(self, drive):
        return eqx.tree_at(lambda o: o.drive, self, drive)

    def drive_unit_forcing(self):
        """Complex amplitude of the forcing per unit drive: forcing = Im(F e^{i tau})."""
        if self.series:
            return jax.lax.complex(self.stiffness, self.loss * self.stiffness)
        return jax.lax.complex(jnp.ones_like(self.stiffness), jnp.zeros_like(self.stiffness))

    # The drive phase enters only through `sc = (sin tau, cos tau)`; the integrator advances it by
    # rotation instead of evaluating sines at every stage.

    def motor(self, sc):
        """Motor angle and velocity (series) in units of `s`; unused for the parallel model."""
        sin, cos = sc
        return self.drive * sin, self.drive * cos

    def torques(self, sc, p, v):
        """Canonical torques on the wing: (motor, aero, structural, elastic).

        Motor torque is what the actuator transmits: the series spring's elastic plus structural
        torque `K (m - p) + gamma K (m' - p')`, or the applied torque `D sin tau` (parallel).
        """
        aero = self.drag * jnp.abs(v) * v
        if self.series:
            m, mdot = self.motor(sc)
            elastic = self.stiffness * (m - p)
            if self.cubic is not None:
                elastic = elastic + self.cubic * (m - p) ** 3
            structural = self.loss * self.stiffness * (mdot - v)
            motor = elastic + structural
        else:
            elastic = self.stiffness * p
            if self.cubic is not None:
                elastic = elastic + self.cubic * p**3
            structural = self.loss * self.stiffness * v
            motor = self.drive * sc[0]
        return motor, aero, structural, elastic

    def spring_slope(self, sc, p):
        """`-d(acceleration)/dp` of the spring: `K`, or `K + 3 K3 d^2` with a cubic term (`d`
        the deflection), for the variational equation (`_floquet.with_variations`)."""
        if self.cubic is None:
            return self.stiffness
        d = self.motor(sc)[0] - p if self.series else p
        return self.stiffness + 3 * self.cubic * d**2

    def acceleration(self, sc, p, v):
        motor, aero, structural, elastic = self.torques(sc, p, v)
        if self.series:
            acc = motor - aero
        else:
            acc = motor - elastic - structural - aero
        if self.friction is not None:
            acc = acc - self.friction_torque(v)
        return acc

    def motor_power(self, sc, p, v):
        """Actuator power: torque times MOTOR velocity (series) or wing velocity (parallel)."""
        a, b = self.motor_power_factors(sc, p, v)
        return a * b

    def motor_power_factors(self, sc, p, v):
        """The two smooth factors whose product is `motor_power`: (torque, velocity).

        The rectified work splits its quadrature at the sign changes of each factor separately;
        locating the roots of the product instead would miss the thin negative lobes where the
        two factors change sign close together.
        """
        motor, _, _, _ = self.torques(sc, p, v)
        if self.series:
            return motor, self.motor(sc)[1]
        return motor, v

    def structural_power(self, sc, p, v):
        """Power dissipated by the hysteretic term: `gamma K (m' - p')^2` or `gamma K p'^2`."""
        rate = self.motor(sc)[1] - v if self.series else v
        return self.loss * self.stiffness * rate**2

    def rates(self, sc, y):
        """Right-hand side of the augmented state tuple: dynamics, Fourier and work integrals."""
        if self.feedback is not None:
            return self._rates_with_feedback(sc, y)
        p, v = y[ANGLE], y[VELOCITY]
        sin, cos = sc
        out = (v, self.acceleration(sc, p, v), p * sin, p * cos)
        if len(y) >= STATE_SIZE:
            out += (
                self.drag * jnp.abs(v) ** 3,
                self.motor_power(sc, p, v),
                self.structural_power(sc, p, v),
            )
            if self.friction is not None:
                # The friction's power `mu sign(p') p'`: with the half period's `direction`,
                # linear in the velocity, so the Runge-Kutta method keeps its order.
                out += (self.friction_torque(v) * v,)
        return out

    def _rates_with_feedback(self, sc, y):
        """`rates` with the stretch-activation feedback: the shooting states, the works and the
        muscle torque's Fourier integrals (observables pass), the two filter states last."""
        p, v, q, r = y[ANGLE], y[VELOCITY], y[-2], y[-1]
        sin, cos = sc
        muscle = self.muscle_torque(sc, q)
        # The wing's equation is `torques`' (parallel): the muscle's torque in the drive's place.
        _, aero, structural, elastic = self.torques(sc, p, v)
        acc = muscle - elastic - structural - aero
        out = (v, acc, p * sin, p * cos)
        if len(y) > self.shooting_size:
            out += (self.drag * jnp.abs(v) ** 3, muscle * v, self.structural_power(sc, p, v),
                    muscle * sin, muscle * cos)
        return out + self.feedback.filter_rates(v, q, r)

    def vector_field(self, tau, y, args=None):
        """`rates` as an array function of drive phase, with the signature `diffrax.ODETerm`
        expects, for integrating the canonical form with diffrax's own solvers."""
        return jnp.stack(self.rates((jnp.sin(tau), jnp.cos(tau)), tuple(y)))
