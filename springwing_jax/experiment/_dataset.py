"""Analysed trials as a labelled Dataset shaped like a dimensional series sweep.

Lynch et al. (2021, "Results") present their trials as maps over motor amplitude and drive
frequency (their `fig:expResultsPlots`), the same maps a simulated sweep gives. The Dataset has
dimensions `motor_amplitude` (deg) x `frequency` (Hz), the nominal drives of the trials, so
`springwing plot` draws it unchanged; grid cells without a trial are NaN (False, 0 or "" for
flags, counts and names). Its variables: the measured observables under the names and units a
sweep uses, the fit-quality variables of `TrialAnalysis`, the `source` file of each cell, and
`simulated_<name>` for the engine's values at each trial's FITTED drive.
"""

import json

import numpy as np
import xarray as xr

from .._observable import observables
from .._parameters import UNITS
from .._steady import SolverConfig
from ._analyse import ProcessingOptions, TrialAnalysis
from ._record import (
    SIMULATED_PREFIX,
    measured_observables,
    simulated_observables,
    unmeasured_observables,
)
from ._simulate import simulate_drives

RIG_FIELDS = ("inertia", "stiffness", "drag", "loss")


def _axis(values):
    return np.unique(np.round(np.asarray(values, dtype=float), 9))


def _fill(dtype):
    kind = np.dtype(dtype).kind
    return np.nan if kind == "f" else (False if kind == "b" else 0)


def trials_dataset(analyses, rig, *, options=ProcessingOptions(), config=SolverConfig(),
                   simulate=True, skipped=(), source=""):
    """The Dataset of a set of analysed trials.

    **Arguments:**

    - `analyses`: `TrialAnalysis` records with distinct, finite nominal drives.
    - `rig`: the `Rig` they were analysed with (stored as scalar coordinates, as a sweep stores
      its fixed parameters).
    - `options`, `config`: the processing options and engine settings, recorded in the attributes.
    - `simulate`: add the engine's values at each fitted drive (`simulated_*`).
    - `skipped`: `(source, reason)` pairs of trials left out, recorded in the attributes.
    - `source`: the trial file or folder, recorded in the attributes.
    """
    from .. import __version__

    analyses = list(analyses)
    if not analyses:
        raise ValueError("no analysed trials")
    amps = np.array([a.motor_amplitude for a in analyses], dtype=float)
    freqs = np.array([a.frequency for a in analyses], dtype=float)
    if not (np.all(np.isfinite(amps)) and np.all(np.isfinite(freqs))):
        bad = next(a.source for a, x, y in zip(analyses, amps, freqs)
                   if not (np.isfinite(x) and np.isfinite(y)))
        raise ValueError(f"{bad or 'a trial'}: nominal drive (motor_amplitude, frequency) unknown")
    amp_axis, freq_axis = _axis(amps), _axis(freqs)
    i = np.searchsorted(amp_axis, np.round(amps, 9))
    j = np.searchsorted(freq_axis, np.round(freqs, 9))
    if len(set(zip(i, j))) != len(analyses):
        raise ValueError("two trials have the same nominal drive")
    shape = (len(amp_axis), len(freq_axis))
    dims = ("motor_amplitude", "frequency")

    def grid(values, dtype):
        out = np.full(shape, _fill(dtype), dtype=dtype)
        out[i, j] = values
        return out

    data = {}
    for name, obs in measured_observables().items():
        values = [getattr(a, name) for a in analyses]
        data[name] = (dims, grid(values, obs.dtype),
                      {"units": obs.unit, "long_name": f"measured {obs.description}"})
    for name, obs in observables(TrialAnalysis).items():
        values = [getattr(a, name) for a in analyses]
        data[name] = (dims, grid(values, obs.dtype),
                      {"units": obs.unit, "long_name": obs.description})
    names = grid([a.source for a in analyses], object)
    names[names == 0] = ""
    data["source"] = (dims, names, {"long_name": "trial file of each grid cell"})
    if simulate:
        sim = simulate_drives(rig, np.deg2rad([a.fitted_motor_amplitude for a in analyses]),
                              [a.fitted_frequency for a in analyses], config)
        for name, obs in simulated_observables().items():
            data[SIMULATED_PREFIX + name] = (
                dims, grid(np.asarray(getattr(sim, name)).astype(obs.dtype), obs.dtype),
                {"units": obs.unit, "long_name": f"engine at the fitted drive: {obs.description}"})
    coords = {
        "motor_amplitude": ("motor_amplitude", amp_axis, {"units": UNITS["motor_amplitude"]}),
        "frequency": ("frequency", freq_axis, {"units": UNITS["frequency"]}),
    }
    for name in RIG_FIELDS:
        coords[name] = ((), float(getattr(rig, name)), {"units": UNITS[name]})
    processing = {
        "cutoff": options.cutoff, "filter": "Butterworth order 5, forward and backward",
        "discard": options.discard, "window": options.window,
        "min_periods": options.min_periods,
        "single_frequency_threshold": options.single_frequency_threshold,
    }
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({
        "title": "springwing-jax analysed experiment: dimensional series system",
        "analysis": "experiment",
        "model": "series",
        "form": "dimensional",
        "source": str(source),
        "trials": len(analyses),
        "skipped": json.dumps([{"source": s, "reason": r} for s, r in skipped]),
        "processing": json.dumps(processing),
        "solver": json.dumps({k: getattr(config, k) for k in
                              ("steps", "rtol", "atol", "max_iterations", "residual_tol")}),
        "springwing_jax_version": __version__,
        "dimensions": "nominal drive of each trial; cells without a trial are NaN",
        "not_measured": json.dumps(unmeasured_observables()),
    })
    return ds
