"""The measured frequency response a fit is made to: one complex first harmonic per trial.

A series rig's response is the wing's first harmonic relative to the motor's, `G e^{i psi}`
with the kinematic gain `G = th0 / ph0` and the phase `psi` (docs/model.md §4.1); a parallel
rig's is the wing's response to the applied torque, `(th0 / T0) e^{i psi}` (rad per N m). Each
trial contributes its drive (the motor amplitude and frequency its sine fit found, or a sweep's
grid drive) and, where the records hold them, the standard errors of gain and phase that
`analyse` measures from the noise in the sine fits' residuals (`amplitude_stderr`).
"""

import equinox as eqx
import numpy as np

from .._parameters import DRIVES


class FitError(ValueError):
    """Records or a fit request that cannot be fitted; the message names the problem."""


class MeasuredResponse(eqx.Module):
    """One complex first harmonic per trial, with its drive and its uncertainty.

    **Fields** (1-D numpy arrays over trials unless said):

    - `model`: `"series"` or `"parallel"` (static).
    - `amplitude`: the drive amplitude, motor `ph0` (rad) or torque `T0` (N m).
    - `frequency`: the drive frequency (Hz).
    - `magnitude`: `|response|`, the gain `th0 / ph0` (series) or `th0 / T0` (rad/(N m)).
    - `phase`: the phase `psi` (rad) of the wing relative to the motor or the torque.
    - `magnitude_stderr`, `phase_stderr`: their standard errors, or None where the records have
      none (an engine-made sweep): a fit then weighs every trial alike (`weighted = False`).
    - `source`: a name per trial (its file, or its grid drive).
    - `nominal_amplitude`, `nominal_frequency`: the nominal drive of each trial (the records'
      grid), the amplitude in the records' unit (deg for the motor, N m for the torque).
    """

    model: str = eqx.field(static=True)
    amplitude: np.ndarray
    frequency: np.ndarray
    magnitude: np.ndarray
    phase: np.ndarray
    magnitude_stderr: np.ndarray | None
    phase_stderr: np.ndarray | None
    source: tuple
    nominal_amplitude: np.ndarray
    nominal_frequency: np.ndarray

    def __check_init__(self):
        if self.model not in DRIVES:
            raise FitError(f"model must be series or parallel, got {self.model!r}")
        n = len(self.frequency)
        if n == 0:
            raise FitError("no trials to fit")
        names = ("amplitude", "frequency", "magnitude", "phase", "nominal_amplitude",
                 "nominal_frequency") + (
            ("magnitude_stderr", "phase_stderr") if self.weighted else ())
        for name in names:
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (n,):
                raise FitError(f"{name} has shape {values.shape}, expected ({n},)")
            bad = ~np.isfinite(values)
            if bad.any():
                raise FitError(f"{self.source[int(np.argmax(bad))]}: {name} is not finite")
        for name in ("amplitude", "frequency", "magnitude") + (
                ("magnitude_stderr", "phase_stderr") if self.weighted else ()):
            values = np.asarray(getattr(self, name), dtype=float)
            if not np.all(values > 0):
                raise FitError(f"{self.source[int(np.argmax(~(values > 0)))]}: {name} must be "
                               "positive")
        if (self.magnitude_stderr is None) != (self.phase_stderr is None):
            raise FitError("give both magnitude_stderr and phase_stderr, or neither")

    @property
    def weighted(self):
        """Whether the records carry their own standard errors."""
        return self.magnitude_stderr is not None

    @property
    def n_trials(self):
        return len(self.frequency)


def _values(ds, name, cells):
    return np.asarray(ds[name].transpose(*DRIVES[ds.attrs["model"]]).values, dtype=float)[cells]


def measured_response(ds, model="series"):
    """The `MeasuredResponse` of a Dataset: an analysed experiment (`analyse`) or an engine-made
    dimensional sweep (`springwing sweep`, steady state) over drive amplitude x frequency.

    Trials of an analysed experiment are taken at their FITTED drives with the standard errors
    `analyse` measured (`gain_stderr`, `phase_stderr`); a sweep's points at their grid drives,
    without standard errors. Grid cells without a trial are left out.

    **Arguments:**

    - `ds`: the Dataset (`springwing_jax.sweep.open_results` opens either kind).
    - `model`: the model the fit is of; the Dataset's must be the same.

    **Returns:** a `MeasuredResponse`. Raises `FitError` naming the problem: records of another
    model or form, other dimensions, no trial, a trial with a NaN value.
    """
    if model not in DRIVES:
        raise FitError(f"--model must be series or parallel, got {model!r}")
    got, form = ds.attrs.get("model"), ds.attrs.get("form")
    if got != model or form != "dimensional":
        raise FitError(f"MEASURED holds {form or 'unknown'} {got or 'unknown'} records; a fit "
                       f"of the {model} model needs dimensional {model} records")
    dims = DRIVES[model]
    for dim in dims:
        if dim not in ds.dims:
            raise FitError(f"MEASURED has no {dim!r} dimension")
    key = "gain" if model == "series" else "wing_amplitude"
    for name in (key, "phase"):
        if name not in ds:
            raise FitError(f"MEASURED has no {name!r} variable")
    extra = [d for d in ds[key].dims if d not in dims]
    if extra:
        raise FitError(f"MEASURED has other dimensions ({', '.join(extra)}); a fit takes one "
                       "system's records over drive amplitude x frequency")
    amp_axis = np.asarray(ds[dims[0]].values, dtype=float)
    freq_axis = np.asarray(ds["frequency"].values, dtype=float)
    amp_grid, freq_grid = np.meshgrid(amp_axis, freq_axis, indexing="ij")
    experiment = ds.attrs.get("analysis") == "experiment"
    if experiment:
        sources = ds["source"].transpose(*dims).values
        cells = np.vectorize(lambda s: isinstance(s, str) and s != "")(sources)
    else:
        cells = np.ones(amp_grid.shape, dtype=bool)
    if not cells.any():
        raise FitError("MEASURED holds no trials")
    if experiment:
        source = tuple(str(s) for s in sources[cells])
    else:
        unit = "deg" if model == "series" else "N m"
        source = tuple(f"{a:g} {unit}, {f:g} Hz" for a, f in zip(amp_grid[cells],
                                                                  freq_grid[cells]))

    def values(name):
        out = _values(ds, name, cells)
        bad = ~np.isfinite(out)
        if bad.any():
            raise FitError(f"{source[int(np.argmax(bad))]}: {name} is NaN in MEASURED (a trial "
                           "that could not be analysed, or a point that did not converge)")
        return out

    phase = values("phase")
    if experiment:
        amplitude = np.deg2rad(values("fitted_motor_amplitude"))
        frequency = values("fitted_frequency")
        magnitude = values("gain")
        if not {"gain_stderr", "phase_stderr"} <= set(ds.data_vars):
            raise FitError("MEASURED has no gain_stderr and phase_stderr (analysed by an older "
                           "springwing analyze: analyse the trials again)")
        mag_se, phase_se = values("gain_stderr"), values("phase_stderr")
    else:
        amplitude = amp_grid[cells]
        if model == "series":
            amplitude = np.deg2rad(amplitude)
        frequency = freq_grid[cells]
        magnitude = values(key) / (1.0 if model == "series" else amplitude)
        mag_se = phase_se = None
    return MeasuredResponse(model, amplitude, frequency, magnitude, phase, mag_se, phase_se,
                            source, amp_grid[cells], freq_grid[cells])
