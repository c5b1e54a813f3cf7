"""The `hysteresis` sweep analysis: a frequency-response branch at every grid point, and its
folds (`continuation.hysteresis_map`; docs/model.md §5.12).

A branch is a Python loop around one compiled corrector, not a vmapped program, so this
analysis does not run in chunks: the grid's branches are continued one after the other (the
corrector compiled once) and the Dataset is written whole at the end, or not at all. Without
chunks there is nothing to resume: `--resume`, `--scheduler` and `--workers` are refused.
"""

import shutil
from pathlib import Path

import numpy as np

from .._parameters import UNITS, make_model
from .._steady import SolverConfig
from ._layout import attributes
from ._progress import Progress
from ._store import StoreError, write_dataset

VARIABLES = ("jump_up", "jump_down", "hysteresis_width", "peak_gain", "folds", "converged")


def run_hysteresis(spec, out=None, *, overwrite=False, progress=None, resume=False,
                   scheduler=None, workers=None):
    """Continue the branch over `spec.span` at every point of `spec`'s grid; return the
    Dataset (and write it to `out`, whole, when given): `jump_up`, `jump_down` (Hz, the folds a
    quasi-static sweep up and down jumps at; NaN where the branch does not fold),
    `hysteresis_width` (Hz), `peak_gain` (of the stable branch), `folds` (their number) and
    `converged` (the branch reached the end of the span with every point within the
    accuracy)."""
    for flag, given in (("--resume", resume), ("--scheduler", scheduler),
                        ("--workers", workers)):
        if given:
            raise StoreError(f"{flag}: the hysteresis analysis runs its branches one after the "
                             "other and writes the result whole (nothing to resume or farm out)")
    from ..continuation import hysteresis_map

    first = {k: float(v[0]) for k, v in spec.axes.items()}
    model = make_model(spec.model, "dimensional", {**spec.scalars, **first, "frequency": 1.0})
    # The grid in the model's units (motor amplitudes in rad); coordinates in the file's.
    grid = {k: np.deg2rad(v) if k == "motor_amplitude" else np.asarray(v, float)
            for k, v in spec.axes.items()}
    bar = Progress(spec.size, spec.size, enabled=progress)
    try:
        ds = hysteresis_map(model, grid, "frequency", spec.span,
                            solver=SolverConfig(**spec.solver), progress=lambda: bar.update(1))
    finally:
        bar.close()
    ds = ds.assign_coords({k: np.asarray(v, float) for k, v in spec.axes.items()})
    ds = ds.assign_coords({k: v for k, v in spec.scalars.items()})
    for name in ds.coords:
        ds[name].attrs["units"] = UNITS.get(name, "")
    ds["converged"] = ds["complete"]
    ds = ds.drop_vars("complete")[list(VARIABLES)]
    ds.attrs = {**attributes(spec), "span": list(spec.span)}
    ds.attrs.pop("integrator", None)
    if out is not None:
        _write_whole(ds, Path(out), overwrite)
    return ds


def _write_whole(ds, out, overwrite):
    tmp = out.with_name(out.name + ".writing")
    if tmp.exists():
        shutil.rmtree(tmp) if tmp.is_dir() else tmp.unlink()
    write_dataset(ds, tmp, zarr_store=out.suffix == ".zarr")
    if out.exists():
        if not overwrite:
            raise StoreError(f"{out}: exists (use --overwrite)")
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    tmp.rename(out)
