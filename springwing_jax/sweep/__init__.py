"""Sweeps: grid files, chunked execution, durable resumable storage, the dask backend."""

from ._distributed import SchedulerError as SchedulerError
from ._grid import SweepError as SweepError
from ._grid import SweepSpec as SweepSpec
from ._grid import load_sweep as load_sweep
from ._grid import parse_sweep as parse_sweep
from ._run import SweepInterrupted as SweepInterrupted
from ._run import run_sweep as run_sweep
from ._store import StoreBusy as StoreBusy
from ._store import StoreError as StoreError
from ._store import StoreFault as StoreFault
from ._store import open_results as open_results
