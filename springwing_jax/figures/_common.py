"""Shared pieces of the paper figures: the run context (output folder, grids, progress log,
memoised engine results shared between figures) and the writers of data and images."""

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import style

# The paper's experimental system (Lynch et al. 2021, "Experimental and numerical methods").
INERTIAS = (7.0e-3, 11.5e-3, 23.0e-3)  # kg m^2, total (wing + transmission + added mass)
STIFFNESSES = (0.163, 0.416, 0.632)  # N m/rad
DRAG = 1.07e-3  # N m s^2, the stated drag torque coefficient Gamma
PAPER_AMPLITUDES = np.arange(10.0, 65.0 + 1e-9, 5.0)  # deg, 12 motor amplitudes
MAP_LOSS = 0.1
"""Loss factor of the dimensional gain and efficiency maps: the paper gives no number for its
springs; 0.1 is the hawkmoth-thorax value it cites (the shipped `paper_experiment` sweep)."""
Q_LOSSES = (0.0, 0.1, 0.2)
"""Loss factors of the quality-factor fits: 0 (the undamped equations the paper's simulations
are based on), 0.1 (hawkmoth thorax) and 0.2 (cockroach leg)."""


@dataclass
class Grids:
    """Grid sizes of one run: the paper's grids in full mode, small ones with `quick`."""

    quick: bool

    @property
    def amplitudes(self):
        return np.array([10.0, 30.0, 50.0]) if self.quick else PAPER_AMPLITUDES

    @property
    def map_frequencies(self):
        if self.quick:
            return np.round(np.arange(0.5, 3.9 + 1e-9, 0.4), 10)
        return np.round(np.arange(0.3, 4.0 + 1e-9, 0.05), 10)

    @property
    def map_amplitudes(self):
        return np.array([10.0, 30.0, 50.0]) if self.quick else np.arange(10.0, 65.0 + 1e-9, 2.5)

    @property
    def nondim_n(self):
        return np.linspace(0.5, 10.0, 12 if self.quick else 100)

    @property
    def nondim_k(self):
        return np.linspace(0.3, 3.0, 12 if self.quick else 100)

    @property
    def curve_n(self):
        return np.geomspace(0.5, 10.0, 8 if self.quick else 40)

    @property
    def curve_losses(self):
        return np.round(np.arange(0.0, 0.5 + 1e-9, 0.1 if self.quick else 0.05), 10)

    @property
    def gradient_n(self):
        return np.geomspace(0.5, 10.0, 4 if self.quick else 16)


@dataclass
class Context:
    """One `make_all` run: where to write, how big the grids are, the log, shared results."""

    out: Path
    quick: bool = False
    stream: object = None
    start: float = field(default_factory=time.perf_counter)
    memo: dict = field(default_factory=dict)

    def __post_init__(self):
        self.out = Path(self.out)
        self.grids = Grids(self.quick)
        if self.stream is None:
            self.stream = sys.stderr

    def log(self, text):
        """One progress line with the elapsed time of the run."""
        if self.stream is False:
            return
        self.stream.write(f"[{time.perf_counter() - self.start:7.1f} s] {text}\n")
        self.stream.flush()

    def step(self, text, fn, *args, **kwargs):
        """Run `fn(*args, **kwargs)` as a logged step: a line before, a line with its time after."""
        self.log(f"{text} ...")
        t0 = time.perf_counter()
        value = fn(*args, **kwargs)
        self.log(f"{text}: done in {time.perf_counter() - t0:.1f} s")
        return value

    def shared(self, key, fn):
        """`fn()` once per run: results several figures draw from (memoised under `key`)."""
        if key not in self.memo:
            self.memo[key] = fn()
        return self.memo[key]

    def path(self, name, suffix):
        return self.out / f"{name}{suffix}"


def write_data(ctx, name, ds):
    """Write the data behind figure `name` to `OUT/name.nc` (netCDF) and return the path."""
    ds = ds.copy()
    ds.attrs.setdefault("figure", name)
    ds.attrs["quick"] = int(ctx.quick)
    path = ctx.path(name, ".nc")
    path.parent.mkdir(parents=True, exist_ok=True)
    for var in ds.variables.values():
        if var.dtype == bool:
            var.encoding["dtype"] = "i1"
    ds.to_netcdf(path)
    return path


def read_data(out, name):
    """The data behind figure `name` in folder `out` (loaded into memory), or None."""
    import xarray as xr

    path = Path(out) / f"{name}.nc"
    if not path.exists():
        return None
    with xr.open_dataset(path) as ds:
        return ds.load()


def save_figure(ctx, name, fig):
    """Write the figure as `OUT/name.png` and `OUT/name.pdf`."""
    return style.save(fig, ctx.out / name)
