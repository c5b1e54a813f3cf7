"""Nonlinear least-squares sine fit, and how much of a signal is not at one frequency.

Lynch et al. (2021, "Data Analysis" and supplementary "Data Processing") fit the motor angle to
`ph(t) = ph0 sin(w t)` and the wing angle to `th(t) = th0 sin(w t + psi)` by nonlinear least
squares, for amplitude, frequency and phase. The fit here also has an offset (an encoder's zero
is arbitrary): `y(t) ~ A sin(2 pi f (t - t_c) + p) + c`, with `t_c` the middle of the fitted
window so that amplitude and phase are well conditioned. It starts from the peak of the
zero-padded periodogram and a linear least-squares fit at that frequency, and is refined by
`scipy.optimize.least_squares` (Levenberg-Marquardt) with the exact Jacobian.
"""

import equinox as eqx
import numpy as np
from scipy import fft, optimize


class SineFit(eqx.Module):
    """`y(t) ~ amplitude sin(2 pi frequency (t - centre) + phase) + offset`, `amplitude > 0`,
    `phase` in (-pi, pi]; `r_squared` is one minus the residual over the total sum of squares."""

    amplitude: float
    frequency: float
    phase: float
    offset: float
    centre: float
    r_squared: float

    def __call__(self, t):
        return self.amplitude * np.sin(
            2 * np.pi * self.frequency * (t - self.centre) + self.phase) + self.offset


def wrap(angle):
    """An angle wrapped into (-pi, pi]."""
    return float(np.pi - np.mod(np.pi - angle, 2 * np.pi))


def dominant_frequency(t, y):
    """Frequency (Hz) of the highest peak of the zero-padded periodogram of `y` (mean removed)."""
    dt = t[1] - t[0]
    n = fft.next_fast_len(16 * len(y), real=True)
    spectrum = np.abs(fft.rfft(y - np.mean(y), n))
    freqs = fft.rfftfreq(n, dt)
    k = int(np.argmax(spectrum[1:])) + 1
    return float(freqs[k])


def _linear(t, y, frequency, centre):
    """Amplitude, phase and offset of the least-squares sine at a fixed frequency."""
    arg = 2 * np.pi * frequency * (t - centre)
    basis = np.stack([np.sin(arg), np.cos(arg), np.ones_like(t)], axis=1)
    (a, b, c), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a)), float(c)


def fit_sine(t, y, frequency_guess=None):
    """Least-squares fit of `A sin(2 pi f (t - t_c) + p) + c` to samples `y` at times `t`.

    **Arguments:**

    - `t`, `y`: uniformly sampled times (s) and values.
    - `frequency_guess`: starting frequency (Hz); default the periodogram's peak.

    **Returns:** a `SineFit`.
    """
    centre = 0.5 * (t[0] + t[-1])
    f0 = dominant_frequency(t, y) if frequency_guess is None else float(frequency_guess)
    amp, phase, offset = _linear(t, y, f0, centre)
    s = t - centre

    def residual(x):
        a, f, p, c = x
        return a * np.sin(2 * np.pi * f * s + p) + c - y

    def jacobian(x):
        a, f, p, _ = x
        arg = 2 * np.pi * f * s + p
        sn, cs = np.sin(arg), np.cos(arg)
        return np.stack([sn, a * cs * 2 * np.pi * s, a * cs, np.ones_like(s)], axis=1)

    scale = max(amp, np.finfo(float).tiny)
    fit = optimize.least_squares(residual, [amp, f0, phase, offset], jac=jacobian, method="lm",
                                 x_scale=[scale, f0, 1.0, scale], xtol=1e-12, ftol=1e-12)
    a, f, p, c = fit.x
    if a < 0:
        a, p = -a, p + np.pi
    total = float(np.sum((y - np.mean(y)) ** 2))
    r2 = 1.0 - float(np.sum(fit.fun**2)) / total if total > 0 else np.nan
    return SineFit(float(a), float(f), wrap(p), float(c), float(centre), r2)


def off_drive_power(t, y, frequency):
    """Fraction of the variance of `y` that is NOT in its component at `frequency` (Hz).

    Over a whole number of periods the component at `frequency` is the least-squares sine at
    that frequency and is orthogonal to the rest of the signal, so the fraction is
    `1 - (A^2 / 2) / var(y)`: 0 for a pure sine of that frequency, near 1 for a signal at another
    frequency (harmonics, subharmonics, noise, drift all count).
    """
    amp, _, _ = _linear(t, y, frequency, 0.5 * (t[0] + t[-1]))
    var = float(np.var(y))
    return max(0.0, 1.0 - 0.5 * amp**2 / var) if var > 0 else np.nan


NOISE_HARMONICS = 5
"""Harmonics of the drive removed from a fit's residual before its noise is measured: a
nonlinear orbit's harmonics are signal, not noise (the drag's odd ones above all)."""


def amplitude_stderr(t, residual, frequency, band_top=None):
    """Standard error of a sine fit's complex amplitude, from the noise its residual holds.

    A least-squares sine at `frequency` over a whole number of periods of `N` uniform samples
    estimates each quadrature component with variance `2 P(f) / N`, where `P(f)` is the noise's
    two-sided power spectral density per sample at the drive frequency (for white noise of
    variance `s^2`, `P = s^2`); coloured noise (a filtered, resampled, quantised signal) is
    covered as long as `P` is measured near `f`. `P(f)` is the mean periodogram of the residual,
    its first `NOISE_HARMONICS` harmonics of the drive and offset removed, over the Fourier bins
    between `f / 4` and `4 f` (and below `band_top`, the filter's pass band) that are not
    harmonics of the drive. The standard error of the amplitude is `sqrt(2 P / N)`, and that of
    the phase is the same divided by the amplitude.

    **Arguments:**

    - `t`, `residual`: uniform sample times (s) over whole periods, and the fit's residual.
    - `frequency`: the fitted drive frequency (Hz).
    - `band_top`: highest frequency (Hz) of the bins used; default no limit.

    **Returns:** the standard error (units of the signal); NaN when no bin qualifies.
    """
    n = len(t)
    centre = 0.5 * (t[0] + t[-1])
    arg = 2 * np.pi * frequency * (t - centre)
    columns = [np.ones_like(t)]
    for k in range(1, NOISE_HARMONICS + 1):
        columns += [np.sin(k * arg), np.cos(k * arg)]
    basis = np.stack(columns, axis=1)
    coef, *_ = np.linalg.lstsq(basis, residual, rcond=None)
    noise = residual - basis @ coef
    dt = t[1] - t[0]
    freqs = fft.rfftfreq(n, dt)
    power = np.abs(fft.rfft(noise)) ** 2 / n
    per_harmonic = n * dt * frequency  # bins between harmonics (whole periods: an integer)
    harmonic = np.abs(freqs / frequency - np.round(freqs / frequency)) * per_harmonic < 1.0
    top = 4 * frequency if band_top is None else min(4 * frequency, band_top)
    use = (freqs >= frequency / 4) & (freqs <= top) & ~harmonic
    if not np.any(use):
        return np.nan
    # the removed columns take 2 K + 1 of the n degrees of freedom
    psd = float(np.mean(power[use])) * n / (n - basis.shape[1])
    return float(np.sqrt(2 * psd / n))
