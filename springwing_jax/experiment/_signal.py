"""From raw encoder samples to filtered angles, velocities and accelerations.

Lynch et al. (2021, supplementary "Data Processing") interpolate the measured positions onto a
constant sample rate (the acquisition timestamps jitter), filter them with a 5th-order
Butterworth low-pass at 10 Hz, about 2.5 times the highest drive frequency, and differentiate the
filtered position for the velocity and the filtered velocity for the acceleration. Here the
resampling is linear interpolation (`numpy.interp`) onto the median sampling interval, the filter
is `scipy.signal.butter` in second-order sections applied forward and backward
(`scipy.signal.sosfiltfilt`, so it adds no phase lag and squares the magnitude response), and the
derivatives are second-order central differences (`numpy.gradient`).
"""

import equinox as eqx
import numpy as np
from scipy import signal

FILTER_ORDER = 5


class Kinematics(eqx.Module):
    """A trial on a uniform time grid: `time` (s), and for the motor angle `ph` and the wing
    angle `th` (rad) the raw resampled values (`*_raw`), the filtered values and their first and
    second time derivatives (rad/s, rad/s^2)."""

    time: np.ndarray
    ph_raw: np.ndarray
    th_raw: np.ndarray
    ph: np.ndarray
    dph: np.ndarray
    ddph: np.ndarray
    th: np.ndarray
    dth: np.ndarray
    ddth: np.ndarray

    @property
    def rate(self):
        """Sample rate (Hz) of the uniform grid."""
        return 1.0 / (self.time[1] - self.time[0])


def sample_rate(time):
    """The rate (Hz) of the uniform grid a trial is resampled onto: one over the median step."""
    return 1.0 / float(np.median(np.diff(time)))


def min_samples():
    """Fewest samples `sosfiltfilt` can filter with its default edge padding."""
    sections = -(-FILTER_ORDER // 2)
    return 3 * (2 * sections + 1) + 1


def kinematics(time, motor, wing, cutoff):
    """Resample, low-pass filter (forward and backward) and differentiate a trial.

    **Arguments:**

    - `time`: sample times (s), strictly increasing.
    - `motor`, `wing`: angles (rad) at those times.
    - `cutoff`: filter cutoff (Hz); must lie below half the sample rate.

    **Returns:** a `Kinematics`.
    """
    dt = 1.0 / sample_rate(time)
    n = int(np.floor((time[-1] - time[0]) / dt + 1e-9)) + 1
    grid = time[0] + dt * np.arange(n)
    sos = signal.butter(FILTER_ORDER, cutoff, btype="low", fs=1.0 / dt, output="sos")
    out = {}
    for key, values in (("ph", motor), ("th", wing)):
        raw = np.interp(grid, time, values)
        smooth = signal.sosfiltfilt(sos, raw)
        velocity = np.gradient(smooth, dt)
        out[f"{key}_raw"] = raw
        out[key] = smooth
        out[f"d{key}"] = velocity
        out[f"dd{key}"] = np.gradient(velocity, dt)
    return Kinematics(time=grid, **out)
