"""One trial analysed as the engine analyses a simulated point: gain, phase, works, efficiency.

This follows Lynch et al. (2021, "Data Analysis"): the motor and wing angles are resampled,
filtered and differentiated (`_signal.py`), each is fitted with a sine on a steady window
(`_sinefit.py`), and the torques (docs/model.md §2.4) are computed from the filtered kinematics
and the rig's known parameters:

- aerodynamic `Gamma |th'| th'`, inertial `I th''`, elastic `k (ph - th)`,
- structural `(gamma k / w)(ph' - th')`, with `w = 2 pi f` at the fitted motor frequency,
- motor torque = elastic + structural (what the series spring transmits).

The works are integrals over the whole drive periods of the window, per period:
`W_aero = int Gamma |th'|^3 dt`, `W_struct = int (gamma k / w)(ph' - th')^2 dt`, net motor work
`int T_motor ph' dt` and rectified motor work `int max(T_motor ph', 0) dt`. As in the engine, it
is the motor POWER (torque times the motor's velocity) that is rectified: negative actuator work
is not recovered. The paper writes these integrals against `d theta`; rectified power is the form
for which `eta = 1` on the undamped series resonance, and the form the engine computes, so a
measured and a simulated efficiency mean the same thing (docs/model.md §4.2-§4.3). Dynamic
efficiency is
`eta = W_aero / W_motor+`, and `energy_residual = (W_net - W_aero - W_struct) / W_net` (zero when
the rig obeys the series equation of motion with the given parameters: unmodelled losses such as
bearing friction show up in it).

Angles are taken relative to their fitted offsets (an encoder's zero is arbitrary).
"""

import math

import equinox as eqx
import numpy as np

from .._observable import observable
from ..models import SeriesSpringWing
from ..models._base import check_field, parameters
from ._signal import kinematics, min_samples, sample_rate
from ._sinefit import amplitude_stderr, dominant_frequency, fit_sine, off_drive_power, wrap
from ._trial import Trial, TrialError

SINGLE_FREQUENCY_THRESHOLD = 0.05
"""A trial is `single_frequency` when at most this fraction of the variance of the motor and of
the wing angle lies off the drive frequency. Lynch et al. (2021, supplementary "Data
Processing") found wing motion consistent with a single-frequency sine except near the rig's
limits (low amplitude with high frequency, and high amplitude); the threshold asks the
drive-frequency component to carry at least 95% of each signal's variance."""


class Rig(eqx.Module):
    """The mechanical system of a series-elastic flapper; each trial supplies the drive.

    **Fields:** `inertia` (kg m^2), `stiffness` (N m/rad), `drag` (`Gamma`, N m s^2), `loss`
    (structural loss factor `gamma`), as in `SeriesSpringWing`.
    """

    inertia: float
    stiffness: float
    drag: float
    loss: float

    def __check_init__(self):
        declared = parameters(SeriesSpringWing)
        for name in ("inertia", "stiffness", "drag", "loss"):
            zero_ok = declared[name]["nonnegative"]
            check_field(name, getattr(self, name), positive=not zero_ok, nonnegative=zero_ok)

    def at(self, motor_amplitude, frequency):
        """The `SeriesSpringWing` of this rig at a drive (`motor_amplitude` in rad, Hz)."""
        return SeriesSpringWing(self.inertia, self.stiffness, self.drag, self.loss,
                                motor_amplitude, frequency)


class ProcessingOptions(eqx.Module):
    """How a trial is processed.

    **Fields:**

    - `cutoff`: low-pass cutoff (Hz) of the 5th-order Butterworth filter; default 10 Hz as in
      Lynch et al. (2021).
    - `discard`: seconds of start-up transient dropped from the start of the trial; default (None)
      the first third of the trial.
    - `window`: `(start, end)` seconds from the start of the trial of the steady window instead;
      excludes `discard`.
    - `min_periods`: fewest whole drive periods the steady window must hold.
    - `single_frequency_threshold`: see `SINGLE_FREQUENCY_THRESHOLD`.
    """

    cutoff: float = 10.0
    discard: float | None = None
    window: tuple[float, float] | None = None
    min_periods: int = eqx.field(default=3, static=True)
    single_frequency_threshold: float = SINGLE_FREQUENCY_THRESHOLD

    def __check_init__(self):
        if not (math.isfinite(self.cutoff) and self.cutoff > 0):
            raise ValueError(f"--cutoff must be a positive number of Hz, got {self.cutoff}")
        if self.discard is not None and self.window is not None:
            raise ValueError("--discard and --window exclude each other")
        if self.discard is not None and not (math.isfinite(self.discard) and self.discard >= 0):
            raise ValueError(f"--discard must be a non-negative number of seconds, "
                             f"got {self.discard}")
        if self.window is not None:
            a, b = self.window
            if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
                raise ValueError(f"--window needs START,END seconds with 0 <= START < END, "
                                 f"got {a:g},{b:g}")
        if self.min_periods < 1:
            raise ValueError(f"min_periods must be at least 1, got {self.min_periods}")


class TrialAnalysis(eqx.Module):
    """One trial's record: the observables of a simulated point, measured, plus fit quality.

    The first fields have the names, meanings and units of `springwing sweep`'s variables
    (radians, joules per period). Then: `fitted_motor_amplitude` (deg) and `fitted_frequency`
    (Hz) of the motor's sine fit, `wing_frequency` (Hz) of the wing's, the `r_squared` of each
    fit, the `off_drive_power` fraction of each signal and `single_frequency`, the number of
    whole `periods` used, the window (s from the trial's start), `gain_stderr` and
    `phase_stderr` (standard errors from the noise near the drive frequency in the two sine
    fits' residuals, `amplitude_stderr`), the nominal drive and `source`.
    """

    wing_amplitude: float
    phase: float
    gain: float
    efficiency: float
    weis_fogh: float
    reduced_stiffness: float
    forcing_amplitude: float
    work_aero: float
    work_structural: float
    work_motor_net: float
    work_motor_positive: float
    energy_residual: float
    fitted_motor_amplitude: float = observable("deg", "motor amplitude ph0 of the motor's sine fit")
    fitted_frequency: float = observable("Hz", "drive frequency of the motor's sine fit")
    wing_frequency: float = observable("Hz", "frequency of the wing's sine fit")
    motor_r_squared: float = observable("1", "R^2 of the motor's sine fit")
    wing_r_squared: float = observable("1", "R^2 of the wing's sine fit")
    motor_off_drive_power: float = observable(
        "1", "fraction of the motor angle's variance off the fitted drive frequency")
    wing_off_drive_power: float = observable(
        "1", "fraction of the wing angle's variance off the fitted drive frequency")
    single_frequency: bool = observable(
        "1", f"both off-drive power fractions at most {SINGLE_FREQUENCY_THRESHOLD:g}",
        dtype=np.bool_)
    periods: int = observable("1", "whole drive periods in the steady window (0: no trial)",
                              dtype=np.int32)
    window_start: float = observable("s", "start of the steady window, from the trial's start")
    window_end: float = observable("s", "end of the whole periods used, from the trial's start")
    gain_stderr: float = observable(
        "1", "standard error of the gain, from the noise near the drive frequency in the two "
        "sine fits' residuals")
    phase_stderr: float = observable(
        "rad", "standard error of the phase, from the noise near the drive frequency in the two "
        "sine fits' residuals")
    motor_amplitude: float
    frequency: float
    source: str


class _Window(eqx.Module):
    """The steady whole-period span of a trial and its sine fits."""

    start: float
    periods: int
    motor: object
    wing: object
    kin: object


def _steady_window(trial, options):
    where = f"{trial.source}: " if trial.source else ""
    n = len(trial.time)
    if n < min_samples():
        raise TrialError(f"{where}too short: {n} samples; the filter needs at least "
                         f"{min_samples()}")
    rate = sample_rate(trial.time)
    if options.cutoff >= rate / 2:
        raise TrialError(f"{where}--cutoff {options.cutoff:g} Hz must be below half the sample "
                         f"rate ({rate / 2:g} Hz)")
    kin = kinematics(trial.time, trial.motor, trial.wing, options.cutoff)
    t = kin.time - kin.time[0]
    duration = float(t[-1])
    if options.window is not None:
        a, b = options.window
        if b > duration * (1 + 1e-9):
            raise TrialError(f"{where}--window ends at {b:g} s, after the trial ({duration:g} s)")
    else:
        a = duration / 3 if options.discard is None else options.discard
        b = duration
        if a >= duration:
            raise TrialError(f"{where}--discard {a:g} s is not shorter than the trial "
                             f"({duration:g} s)")
    inside = (t >= a) & (t <= b)
    f0 = dominant_frequency(t[inside], kin.ph_raw[inside]) if inside.sum() > 4 else math.nan
    if not f0 > 0:
        raise TrialError(f"{where}too short: the steady window holds {int(inside.sum())} samples")
    if f0 >= options.cutoff:
        raise TrialError(f"{where}drive frequency {f0:.3g} Hz is not below --cutoff "
                         f"{options.cutoff:g} Hz")

    def periods(f):
        return int(math.floor((b - a) * f + 1e-9))

    def too_short(f):
        if math.isfinite(trial.frequency):  # the nominal drive: the estimate of a short
            f = trial.frequency               # window is coarse
        need = options.min_periods / f
        if options.window is not None:
            rule = f"the --window must span at least {need:.3g} s"
        elif options.discard is not None:
            rule = f"the trial must be at least {options.discard + need:.3g} s long"
        else:
            rule = (f"the trial must be at least {1.5 * need:.3g} s long (the first third is "
                    "discarded as start-up transient)")
        return TrialError(f"{where}too short for the fit: its steady window of {b - a:.3g} s "
                          f"holds {periods(f)} whole periods at {f:.3g} Hz and the fit needs "
                          f"{options.min_periods}; {rule}")

    def whole_periods(f):
        n_per = periods(f)
        if n_per < options.min_periods:
            raise too_short(f)
        return n_per, (t >= a - 1e-12) & (t <= a + n_per / f + 1e-12)

    # A first fit on the whole periods of the periodogram's frequency refines the frequency;
    # the final fit is on the whole periods of the refined one.
    _, span = whole_periods(f0)
    f = fit_sine(t[span], kin.ph[span], f0).frequency
    n_per, span = whole_periods(f)
    motor = fit_sine(t[span], kin.ph[span], f)
    wing = fit_sine(t[span], kin.th[span], motor.frequency)
    return _Window(float(a), n_per, motor, wing, kin)


def _period_signals(window, rig):
    """Kinematics and torques on a grid of exactly `periods` whole periods of the fitted drive."""
    kin, motor, wing = window.kin, window.motor, window.wing
    f = motor.frequency
    t_rel = kin.time - kin.time[0]
    per_period = max(64, int(math.ceil(kin.rate / f)))
    grid = window.start + np.linspace(0.0, window.periods / f, window.periods * per_period + 1)

    def at(x):
        return np.interp(grid, t_rel, x)

    ph, dph = at(kin.ph) - motor.offset, at(kin.dph)
    th, dth, ddth = at(kin.th) - wing.offset, at(kin.dth), at(kin.ddth)
    w = 2 * np.pi * f
    k, gamma, drag = rig.stiffness, rig.loss, rig.drag
    elastic = k * (ph - th)
    structural = gamma * k / w * (dph - dth)
    motor_torque = elastic + structural
    return dict(
        time=grid, motor_angle=ph, motor_velocity=dph, angle=th, velocity=dth,
        acceleration=ddth, aero=drag * np.abs(dth) * dth, inertial=rig.inertia * ddth,
        elastic=elastic, structural=structural, motor=motor_torque,
        motor_power=motor_torque * dph,
    )


def trial_timeseries(trial, rig, options=ProcessingOptions()):
    """The steady window of a trial as time series (the measured twin of `point_timeseries`).

    **Returns:** a dict of arrays over the whole periods used: `time` (s from the trial's
    start), `motor_angle`, `angle` (rad, offsets removed), `motor_velocity`, `velocity`,
    `acceleration`, torques `aero`, `inertial`, `elastic`, `structural`, `motor` (N m), and
    `motor_power` (W).
    """
    return _period_signals(_steady_window(trial, options), rig)


def analyse_trial(trial, rig, options=ProcessingOptions()):
    """Analyse one trial of a series-elastic rig.

    **Arguments:**

    - `trial`: a `Trial` (seconds, radians; see `read_trial`).
    - `rig`: the `Rig` (inertia, stiffness, drag and loss of the system).
    - `options`: `ProcessingOptions`.

    **Returns:** a `TrialAnalysis`. Raises `TrialError`, naming the trial, for one that is too
    short for the filter and the fit, or whose drive is not below the cutoff.
    """
    if not isinstance(trial, Trial):
        raise TypeError("analyse_trial needs a Trial")
    window = _steady_window(trial, options)
    s = _period_signals(window, rig)
    motor, wing = window.motor, window.wing
    n = window.periods
    dt = s["time"][1] - s["time"][0]

    def per_period(x):
        return float(np.trapezoid(x, dx=dt)) / n

    w = 2 * np.pi * motor.frequency
    w_aero = per_period(rig.drag * np.abs(s["velocity"]) ** 3)
    w_struct = per_period(rig.loss * rig.stiffness / w * (s["motor_velocity"] - s["velocity"])**2)
    w_net = per_period(s["motor_power"])
    w_pos = per_period(np.maximum(s["motor_power"], 0.0))
    th0, ph0 = wing.amplitude, motor.amplitude
    kin = window.kin
    t_rel = kin.time - kin.time[0]
    span = (t_rel >= window.start - 1e-12) & (t_rel <= window.start + n / motor.frequency + 1e-12)
    off_motor = off_drive_power(t_rel[span], kin.ph_raw[span], motor.frequency)
    off_wing = off_drive_power(t_rel[span], kin.th_raw[span], motor.frequency)
    # relative standard errors of the two complex amplitudes; that of the response (wing over
    # motor) is their root sum of squares, the same for ln(gain) and for the phase
    rel = math.hypot(
        amplitude_stderr(t_rel[span], kin.ph[span] - motor(t_rel[span]), motor.frequency,
                         0.8 * options.cutoff) / motor.amplitude,
        amplitude_stderr(t_rel[span], kin.th[span] - wing(t_rel[span]), motor.frequency,
                         0.8 * options.cutoff) / wing.amplitude)
    with np.errstate(divide="ignore", invalid="ignore"):
        weis_fogh = float(np.divide(rig.inertia, rig.drag * th0))
        efficiency = float(np.divide(w_aero, w_pos))
        residual = float(np.divide(w_net - w_aero - w_struct, w_net))
    threshold = options.single_frequency_threshold
    return TrialAnalysis(
        wing_amplitude=th0,
        phase=wrap(wing.phase - motor.phase),
        gain=th0 / ph0,
        efficiency=efficiency,
        weis_fogh=weis_fogh,
        reduced_stiffness=rig.stiffness / (rig.inertia * w**2),
        forcing_amplitude=ph0 / th0,
        work_aero=w_aero,
        work_structural=w_struct,
        work_motor_net=w_net,
        work_motor_positive=w_pos,
        energy_residual=residual,
        fitted_motor_amplitude=float(np.rad2deg(ph0)),
        fitted_frequency=motor.frequency,
        wing_frequency=wing.frequency,
        motor_r_squared=motor.r_squared,
        wing_r_squared=wing.r_squared,
        motor_off_drive_power=off_motor,
        wing_off_drive_power=off_wing,
        single_frequency=bool(off_motor <= threshold and off_wing <= threshold),
        periods=n,
        window_start=window.start,
        window_end=window.start + n / motor.frequency,
        gain_stderr=th0 / ph0 * rel,
        phase_stderr=rel,
        motor_amplitude=trial.motor_amplitude,
        frequency=trial.frequency,
        source=trial.source,
    )
