"""Timing, accuracy and machine helpers shared by the workloads."""

import contextlib
import functools
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

import jax
import numpy as np


class Context:
    """What every workload gets: the size switch, repeats, a scratch folder and a logger."""

    def __init__(self, quick, repeats, tmpdir, references):
        self.quick = quick
        self.repeats = repeats
        self.tmpdir = tmpdir
        self.references = references  # a `ReferenceCache`

    def log(self, msg):
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def cpu_seconds():
    """CPU time (user + system) of this process so far, all threads."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def compile_jit(fn, *args):
    """Lower and compile `fn` (a `jax.jit`-wrapped function) for `args`; time each phase."""
    t0 = time.perf_counter()
    lowered = fn.lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    return compiled, dict(trace_lower_s=t1 - t0, compile_s=t2 - t1, total_s=t2 - t0)


def time_warm(compiled, *args, repeats):
    """Median wall time of `repeats` warm calls (after one untimed warm-up), with
    `block_until_ready`; also the CPU time / wall time ratio (how many cores were busy)."""
    out = jax.block_until_ready(compiled(*args))
    times, cpu = [], []
    for _ in range(repeats):
        c0, t0 = cpu_seconds(), time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
        cpu.append(cpu_seconds() - c0)
    med = statistics.median(times)
    return out, dict(median_s=med, times_s=times, cores_busy=sum(cpu) / sum(times))


def time_rounds(compiled, args, rounds, calls=1):
    """Interleaved wall and CPU times: `times[name] = [(wall, cpu), ...]` per round, each the
    mean of `calls` calls; `args[name]` are the arguments of `compiled[name]`. Calling the
    functions in turn, round by round, makes a host whose speed drifts shift them alike."""
    times = {k: [] for k in compiled}
    for _ in range(rounds):
        for k, c in compiled.items():
            t0, c0 = time.perf_counter(), cpu_seconds()
            for _ in range(calls):
                jax.block_until_ready(c(*args[k]))
            times[k].append(((time.perf_counter() - t0) / calls,
                             (cpu_seconds() - c0) / calls))
    return times


def time_interleaved(compiled, *args, repeats):
    """`time_warm` of several compiled functions of the same `args` (a dict name -> function),
    timed by `time_rounds`: `{name: (value, timing)}`, each timing also with `ratio_to_first`,
    the median over the rounds of this function's time over the first function's in the same
    round."""
    outs = {k: jax.block_until_ready(c(*args)) for k, c in compiled.items()}
    times = time_rounds(compiled, {k: args for k in compiled}, repeats)
    first = [w for w, _ in times[next(iter(compiled))]]
    out = {}
    for k, rounds in times.items():
        wall, cpu = [w for w, _ in rounds], [c for _, c in rounds]
        out[k] = (outs[k], dict(
            median_s=statistics.median(wall), times_s=wall, cores_busy=sum(cpu) / sum(wall),
            ratio_to_first=statistics.median([a / b for a, b in zip(wall, first)])))
    return out


def rel_err(value, ref):
    """Elementwise |value / ref - 1|; NaN (a failed or missing value) becomes inf."""
    value = np.asarray(value, dtype=float)
    ref = np.asarray(ref, dtype=float)
    err = np.abs(value - ref) / np.abs(ref)
    return np.where(np.isfinite(err), err, np.inf)


def max_or_none(x):
    x = np.asarray(x, dtype=float)
    return None if x.size == 0 else float(np.max(x))


class ReferenceCache:
    """Reference solutions keyed by the point's parameters, computed once per run."""

    def __init__(self, log):
        self._cache = {}
        self.seconds = 0.0
        self.log = log

    def get(self, params):
        from ._reference import reference

        key = tuple(sorted((k, float(v)) for k, v in params.items()))
        if key not in self._cache:
            t0 = time.perf_counter()
            self._cache[key] = reference(dict(key))
            self.seconds += time.perf_counter() - t0
        return self._cache[key]

    def many(self, points):
        return [self.get(p) for p in points]


def row(workload, method, *, points, seconds, max_err_gain=None, max_err_eff=None,
        ratio=None, accuracy_points=None, note="", **extra):
    """One line of the results table (also stored in the JSON)."""
    out = dict(workload=workload, method=method, points=int(points), seconds=float(seconds),
               points_per_s=float(points / seconds) if seconds > 0 else None,
               seconds_per_point=float(seconds / points) if points else None,
               max_rel_err_gain=max_err_gain, max_rel_err_efficiency=max_err_eff,
               accuracy_points=accuracy_points, speedup_of_engine=ratio, note=note)
    out.update(extra)
    return out


def target(name, wanted, measured, met, note=""):
    return dict(name=name, target=wanted, measured=measured, met=bool(met), note=note)


# --------------------------------------------------------------------------------------------
# Machine
# --------------------------------------------------------------------------------------------


def _lscpu():
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    out = {}
    for line in text.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            out[k.strip()] = v.strip()
    return out


@functools.cache
def machine():
    info = _lscpu()
    flags = info.get("Flags", "").split()
    mhz = None
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    mhz = float(line.split(":")[1])
                    break
    except OSError:
        pass
    return dict(
        model_name=info.get("Model name", platform.processor()),
        cpus=os.cpu_count(),
        threads_per_core=info.get("Thread(s) per core"),
        cpu_mhz=mhz,
        avx2="avx2" in flags,
        avx512f="avx512f" in flags,
        fma="fma" in flags,
        hypervisor=info.get("Hypervisor vendor"),
        memory_gib=_mem_gib(),
        python=platform.python_version(),
        jax=jax.__version__,
        platform=platform.platform(),
        commit=_git_commit(),
        **device(),
    )


def _git_commit():
    """`git describe`-like id of the checkout the benchmarks run from ("+dirty" if edited)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        # Not a checkout (an exported copy of one): the id it was exported from, if given.
        return os.environ.get("SPRINGWING_BENCHMARK_COMMIT")
    return head + ("+dirty" if dirty.strip() else "")


def device():
    """The device the engine runs on: JAX's backend, the card's name (`device_kind`, e.g.
    "NVIDIA H100 80GB HBM3"; the CPU's model name on the CPU backend), how many, and whether
    float64 is on (the package enables it at import; every figure here is float64)."""
    import jax.numpy as jnp

    devices = jax.devices()
    backend = jax.default_backend()
    kind = devices[0].device_kind if devices else None
    if backend == "cpu":
        kind = _lscpu().get("Model name", platform.processor()) or kind
    return dict(backend=backend, device_kind=kind, device_count=len(devices),
                float64=bool(jnp.zeros(()).dtype == jnp.float64))


def _mem_gib():
    try:
        import psutil

        return round(psutil.virtual_memory().total / 2**30, 1)
    except ImportError:
        return None


def cpu_times():
    """The machine's cumulative CPU jiffies from `/proc/stat` (Linux): `(total, steal)`, or
    None where there is no such file."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    # user nice system idle iowait irq softirq steal [guest guest_nice: counted in user]
    return sum(fields[:8]), fields[7] if len(fields) > 7 else 0


def steal_percent(before, after):
    """Percent of the CPU time between two `cpu_times()` that the hypervisor gave to other
    machines (steal): on a shared virtual machine, timings taken while it is high are slow."""
    if before is None or after is None or after[0] <= before[0]:
        return None
    return 100.0 * (after[1] - before[1]) / (after[0] - before[0])


def load_average():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def other_processes_cpu(sample_s=1.0):
    """Percent of one core used by processes other than this one and its children (psutil)."""
    try:
        import psutil
    except ImportError:
        return None
    me = os.getpid()
    mine = {me} | {c.pid for c in psutil.Process(me).children(recursive=True)}
    procs = [p for p in psutil.process_iter() if p.pid not in mine]
    for p in procs:
        with contextlib.suppress(Exception):
            p.cpu_percent(None)
    time.sleep(sample_s)
    total = 0.0
    for p in procs:
        with contextlib.suppress(Exception):
            total += p.cpu_percent(None)
    return round(total, 1)


def _device_dgemm(n=4096):
    """float64 matmul rate of JAX's default device (an accelerator), best of 3."""
    import jax.numpy as jnp

    a = jax.random.uniform(jax.random.key(0), (n, n), dtype=jnp.float64)
    mm = jax.jit(lambda x: x @ x)
    jax.block_until_ready(mm(a))
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(mm(a))
        times.append(time.perf_counter() - t0)
    return 2 * n**3 / min(times)


def peak_flops():
    """Theoretical float64 peak of the cores (stated assumptions) and a measured DGEMM rate.

    On an accelerator only the measured rate (`jit(x @ x)`, float64, on the device): no
    theoretical peak is assumed for a card (`theoretical_flops` is None).
    """
    m = machine()
    if m["backend"] != "cpu":
        return dict(theoretical_flops=None, assumptions=f"{m['device_kind']}: not modelled",
                    measured_dgemm_flops=_device_dgemm(),
                    dgemm_note="jax.jit(x @ x), 4096 x 4096 float64 on the device, best of 3")
    cores = m["cpus"] or 1
    ghz = (m["cpu_mhz"] or 0) / 1e3
    if m["avx512f"]:
        lanes, isa = 8, "AVX-512"
    elif m["avx2"]:
        lanes, isa = 4, "AVX2"
    else:
        lanes, isa = 2, "SSE2"
    fma_units = 2
    per_cycle = lanes * 2 * fma_units  # 2 flops per FMA lane
    theoretical = cores * ghz * 1e9 * per_cycle
    n = 2000
    a = np.random.default_rng(0).random((n, n))
    b = np.random.default_rng(1).random((n, n))
    a @ b
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    dgemm = 2 * n**3 / min(times)
    return dict(
        theoretical_flops=theoretical,
        assumptions=(f"{cores} cores x {ghz:.2f} GHz (/proc/cpuinfo, no turbo assumed) x "
                     f"{isa} {lanes} float64 lanes x 2 (FMA) x {fma_units} FMA units = "
                     f"{per_cycle} flop/cycle/core"),
        measured_dgemm_flops=dgemm,
        dgemm_note=f"numpy {n}x{n} float64 matmul (OpenBLAS, all cores), best of 3, this run",
    )


def fmt_si(x, unit=""):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:.3g}{prefix}{unit}"
    return f"{x:.3g}{unit}"
