"""Farming sweep chunks to a dask.distributed cluster.

Each task solves one chunk on a worker (the jitted chunk function is compiled once per worker
process and cached) and returns numpy arrays; the client writes each result to the work store as
it arrives, so only one process ever writes (the client, holding the output's lock) and
resumption works exactly as in-process. A worker that dies takes its running tasks with it; the
scheduler reruns them on another worker. SIGINT/SIGTERM stop the client between results.

On a SLURM cluster, start the cluster with dask-jobqueue and pass its address:

```python
from dask_jobqueue import SLURMCluster
cluster = SLURMCluster(cores=2, memory="8GB", walltime="01:00:00")
cluster.scale(jobs=10)
print(cluster.scheduler_address)   # springwing sweep FILE --out OUT --scheduler ADDRESS
```

When the client process has a JAX persistent compilation cache (the CLI always sets one), every
worker is pointed at the same folder as it starts (a worker plugin), so workers reuse each
other's and earlier runs' compilations instead of each compiling the chunk function afresh.
On a cluster the folder must be on a shared file system to be shared; otherwise each node
keeps its own.
"""

import hashlib
import json

import jax

from .._cache import use_compilation_cache
from ._chunks import solve_chunk


class SchedulerError(ValueError):
    """The dask scheduler cannot be reached (the CLI reports it as a bad `--scheduler`)."""


def _cache_plugin():
    """A worker plugin that sets the client's compilation cache on each worker, or None."""
    from distributed.diagnostics.plugin import WorkerPlugin

    path = jax.config.jax_compilation_cache_dir
    if not path:
        return None

    class CompilationCache(WorkerPlugin):
        name = "springwing-compilation-cache"

        def setup(self, worker):
            use_compilation_cache(path)  # an unwritable folder on a node: no cache there

    return CompilationCache()


def run_distributed(spec, todo, on_result, stop, *, scheduler=None, workers=None):
    """Solve the chunks `todo` on a dask cluster; `on_result(index, arrays)` in this process as
    each arrives, until `stop` is true. `distributed` is imported only here: it is slow to import
    and only dask runs need it."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TypeError) as err:
            raise SchedulerError(f"--scheduler: cannot connect to {scheduler!r} ({err})") from None
    plugin = _cache_plugin()
    if plugin is not None:
        client.register_plugin(plugin)
    # Keys unique to this sweep: a shared scheduler must never hand one sweep another's chunk.
    tag = hashlib.sha1(json.dumps(spec.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
    try:
        futures = {
            client.submit(solve_chunk, spec, start, key=f"springwing-{tag}-chunk-{index}",
                          retries=3, pure=False): index
            for index, start in todo
        }
        for future in as_completed(futures):
            if stop:
                break
            on_result(futures[future], future.result())
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
