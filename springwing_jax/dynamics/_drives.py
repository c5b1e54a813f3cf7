"""Drive schedules for transients: how the drive amplitude and frequency change in time.

A schedule is a small `equinox.Module` that, given the model's own (base) drive amplitude and
angular frequency, returns at time `t` the amplitude `A(t)`, its rate `A'(t)`, the drive phase
`phi(t)` (the integral of the angular frequency) and the angular frequency `phi'(t)`. The motor
angle (series) is `A(t) sin(phi(t))`, the applied torque (parallel) `A(t) sin(phi(t))`.

Units are the model's: amplitudes in rad (series motor amplitude) or N m (parallel torque
amplitude) for dimensional models, in the canonical units of the non-dimensional models (the
forcing amplitude, `ph0 / th0` or `T0 / (I th0 w^2)`); times in s for dimensional models and in
drive-phase units `tau = w t` for non-dimensional ones; frequencies in Hz for dimensional models
and in units of the model's drive frequency for non-dimensional ones.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def _check(name, value, *, positive=False):
    if isinstance(value, jax.core.Tracer) or value is None:
        return
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.ravel()[0]!r}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be positive, got {arr[~(arr > 0)].ravel()[0]!r}")
    if not positive and not np.all(arr >= 0):
        raise ValueError(f"{name} must be non-negative, got {arr[~(arr >= 0)].ravel()[0]!r}")


class AbstractDrive(eqx.Module):
    """A drive schedule. Subclasses are final."""

    kind: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def evaluate(self, t, amplitude, omega, frequency_to_omega):
        """`(A, A', phi, phi')` at time `t` for the base `amplitude` and angular `omega`;
        `frequency_to_omega` converts the schedule's frequencies to angular frequencies."""

    @abc.abstractmethod
    def change_times(self):
        """Times at which the schedule is not smooth (the solver's `jump_ts`)."""

    def final(self, amplitude, omega, frequency_to_omega):
        """`(A, w)` after every change."""
        return amplitude, omega


class Constant(AbstractDrive):
    """The model's own drive, unchanged."""

    kind = "constant"

    def evaluate(self, t, amplitude, omega, frequency_to_omega):
        t = jnp.asarray(t, dtype=float)
        return amplitude + 0 * t, 0 * t, omega * t, omega + 0 * t

    def change_times(self):
        return ()


class AmplitudeStep(AbstractDrive):
    """The drive amplitude jumps to `amplitude` at `time` (the phase runs on unchanged).

    **Fields:** `time` (s, or `tau` for non-dimensional models), `amplitude` (model units).
    """

    time: jnp.ndarray
    amplitude: jnp.ndarray

    kind = "amplitude_step"

    def __check_init__(self):
        _check("drive.time", self.time)
        _check("drive.amplitude", self.amplitude, positive=True)

    def evaluate(self, t, amplitude, omega, frequency_to_omega):
        t = jnp.asarray(t, dtype=float)
        a = jnp.where(t < self.time, amplitude, self.amplitude)
        return a, 0 * a, omega * t, omega + 0 * a

    def change_times(self):
        return (self.time,)

    def final(self, amplitude, omega, frequency_to_omega):
        return self.amplitude + 0 * amplitude, omega


class FrequencyStep(AbstractDrive):
    """The drive frequency jumps to `frequency` at `time`; the drive phase stays continuous.

    **Fields:** `time`, `frequency` (Hz for dimensional models; a multiple of the model's drive
    frequency for non-dimensional ones).
    """

    time: jnp.ndarray
    frequency: jnp.ndarray

    kind = "frequency_step"

    def __check_init__(self):
        _check("drive.time", self.time)
        _check("drive.frequency", self.frequency, positive=True)

    def evaluate(self, t, amplitude, omega, frequency_to_omega):
        t = jnp.asarray(t, dtype=float)
        w1 = frequency_to_omega(self.frequency)
        before = t < self.time
        phase = jnp.where(before, omega * t, omega * self.time + w1 * (t - self.time))
        return amplitude + 0 * t, 0 * t, phase, jnp.where(before, omega, w1)

    def change_times(self):
        return (self.time,)

    def final(self, amplitude, omega, frequency_to_omega):
        return amplitude, frequency_to_omega(self.frequency) + 0 * omega


class LinearRamp(AbstractDrive):
    """Amplitude and/or frequency change linearly from `start` to `end`.

    **Fields:** `start`, `end` (times, `start < end`), `amplitude` and `frequency`: the values
    reached at `end` (`None` keeps the model's own).
    """

    start: jnp.ndarray
    end: jnp.ndarray
    amplitude: jnp.ndarray | None = None
    frequency: jnp.ndarray | None = None

    kind = "linear_ramp"

    def __check_init__(self):
        _check("drive.start", self.start)
        _check("drive.end", self.end)
        _check("drive.amplitude", self.amplitude, positive=True)
        _check("drive.frequency", self.frequency, positive=True)
        if not isinstance(self.start, jax.core.Tracer) and not isinstance(
            self.end, jax.core.Tracer
        ):
            if not np.all(np.asarray(self.end, float) > np.asarray(self.start, float)):
                raise ValueError(
                    f"drive.end must be after drive.start, got start={self.start!r}, "
                    f"end={self.end!r}"
                )
        if self.amplitude is None and self.frequency is None:
            raise ValueError("drive: a linear ramp needs an amplitude or a frequency to reach")

    def evaluate(self, t, amplitude, omega, frequency_to_omega):
        t = jnp.asarray(t, dtype=float)
        a1 = amplitude if self.amplitude is None else self.amplitude
        w1 = omega if self.frequency is None else frequency_to_omega(self.frequency)
        length = self.end - self.start
        s = jnp.clip((t - self.start) / length, 0.0, 1.0)
        inside = (t >= self.start) & (t < self.end)
        a = amplitude + (a1 - amplitude) * s
        da = jnp.where(inside, (a1 - amplitude) / length, 0.0)
        w = omega + (w1 - omega) * s
        # Phase: the integral of w(t), continuous through the ramp.
        during = omega * jnp.minimum(t, self.start) + (omega + 0.5 * (w1 - omega) * s) * (
            jnp.clip(t, self.start, self.end) - self.start
        )
        phase = during + w1 * jnp.maximum(t - self.end, 0.0)
        return a, da, phase, w

    def change_times(self):
        return (self.start, self.end)

    def final(self, amplitude, omega, frequency_to_omega):
        a1 = amplitude if self.amplitude is None else self.amplitude + 0 * amplitude
        w1 = omega if self.frequency is None else frequency_to_omega(self.frequency) + 0 * omega
        return a1, w1


KINDS = {cls.kind: cls for cls in (Constant, AmplitudeStep, FrequencyStep, LinearRamp)}


def as_drive(drive):
    """A schedule from a schedule or its kind's name (`"constant"` only: the others need values).

    Raises `ValueError` naming the unknown kind.
    """
    if drive is None:
        return Constant()
    if isinstance(drive, AbstractDrive):
        return drive
    if isinstance(drive, str) and drive == "constant":
        return Constant()
    kinds = ", ".join(KINDS)
    if isinstance(drive, str) and drive in KINDS:
        name = KINDS[drive].__name__
        raise ValueError(f"drive {drive!r} needs its values: use springwing_jax.{name}(...)")
    raise ValueError(f"drive must be a drive schedule ({kinds}), got {drive!r}")
