"""`python -m benchmarks [--quick] [--only W1,W2,W3,W4] [--out benchmarks/results.json]`.

Runs the selected workloads in this process (the sweep and CLI start-up workloads in
subprocesses), prints the results table and the targets, and writes everything to JSON.
"""

import argparse
import importlib
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import springwing_jax as sw  # noqa: F401  (enables float64 before any benchmark code runs)

from ._harness import (
    Context,
    ReferenceCache,
    cpu_times,
    device,
    fmt_si,
    load_average,
    machine,
    other_processes_cpu,
    steal_percent,
)

WORKLOADS = {
    "W1": "w1_paper_grid",
    "W2": "w2_efficiency_map",
    "W3": "w3_sweep_scaling",
    "W4": "w4_gradients",
    "W6": "w6_interactive",
    "W2R": "w2_recomputation",
    "W5": "w5_dynamics",
}


def _parse(argv):
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="tiny smoke workloads (about a minute or two); figures not meaningful")
    p.add_argument("--only", default=",".join(WORKLOADS),
                   help="comma-separated workloads to run (default: W1,W2,W3,W4)")
    p.add_argument("--out", type=Path, default=Path(__file__).with_name("results.json"),
                   help="JSON results file (default: benchmarks/results.json)")
    p.add_argument("--no-compilation-cache", action="store_true",
                   help="with --quick, do not use the persistent JAX compilation cache "
                        "(~/.cache/springwing-jax-benchmarks) that makes repeated smoke runs fast; "
                        "full runs never use it, so their compile times are real")
    p.add_argument("--repeats", type=int, default=None,
                   help="warm repeats per timing, median reported (default 5; 2 with --quick)")
    args = p.parse_args(argv)
    chosen = [w.strip().upper() for w in args.only.split(",") if w.strip()]
    bad = [w for w in chosen if w not in WORKLOADS]
    if bad:
        p.error(f"--only: unknown workload {bad[0]!r} (choose from {', '.join(WORKLOADS)})")
    args.only = chosen
    if args.repeats is None:
        args.repeats = 2 if args.quick else 5
    if args.repeats < 1:
        p.error("--repeats must be at least 1")
    return args


def _json_default(x):
    try:
        import numpy as np

        if isinstance(x, np.generic):
            return x.item()
        if isinstance(x, np.ndarray):
            return x.tolist()
    except ImportError:
        pass
    return str(x)


def _clean(obj):
    """Replace non-finite floats (JSON has none) by strings."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _err(x):
    if x is None:
        return "-"
    if isinstance(x, str) or not math.isfinite(x):
        return "FAIL"
    return f"{x:.1e}"


def format_table(rows):
    head = ("workload", "method", "points", "s/point", "points/s", "err gain", "err eff",
            "engine speed-up", "note")
    lines = []
    for r in rows:
        ratio = r.get("speedup_of_engine")
        lines.append((
            r["workload"], r["method"], f"{r['points']:,}",
            fmt_si(r["seconds_per_point"], "s"), fmt_si(r["points_per_s"]),
            _err(r["max_rel_err_gain"]), _err(r["max_rel_err_efficiency"]),
            "-" if ratio is None else f"{ratio:,.1f}x", r.get("note", "")))
    widths = [max(len(h), *(len(x[i]) for x in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*x) for x in lines]
    return "\n".join(out)


def _percent(x):
    return "unknown" if x is None else f"{x:.0f}%"


def format_targets(targets, quick=False):
    out = []
    for t in targets:
        m = t["measured"]
        shown = f"{m:.4g}" if isinstance(m, float) else str(m)
        tag = ("met " if t["met"] else "miss") if quick else ("MET " if t["met"] else "MISS")
        out.append(f"  [{tag}] {t['name']}: target {t['target']}, "
                   f"measured {shown}" + (f" ({t['note']})" if t.get("note") else ""))
    return "\n".join(out)


def _quick_cache():
    from springwing_jax._cache import use_compilation_cache, user_cache_dir

    return use_compilation_cache(user_cache_dir("springwing-jax-benchmarks"))


def main(argv=None):
    args = _parse(argv)
    dev = device()
    if not dev["float64"]:
        raise SystemExit("benchmarks: float64 is off (jax_enable_x64); every figure here is "
                         "float64")
    started = time.time()
    cpu_before = cpu_times()
    cache = _quick_cache() if args.quick and not args.no_compilation_cache else None
    results = dict(
        command=" ".join(["python -m benchmarks", *(argv if argv is not None else sys.argv[1:])]),
        quick=args.quick,
        repeats=args.repeats,
        compilation_cache=cache,
        started=time.strftime("%Y-%m-%d %H:%M:%S %z"),
        machine=machine(),
        load_average_before=load_average(),
        other_processes_cpu_percent_before=other_processes_cpu(),
        workloads={},
        rows=[],
        targets=[],
    )
    with tempfile.TemporaryDirectory(prefix="springwing-bench-") as tmp:
        ctx = Context(args.quick, args.repeats, tmp, None)
        ctx.references = ReferenceCache(ctx.log)
        for name in args.only:
            module = importlib.import_module(f".{WORKLOADS[name]}", __package__)
            t0 = time.perf_counter()
            out = module.run(ctx)
            out["details"]["wall_s"] = time.perf_counter() - t0
            ctx.log(f"{name} done in {out['details']['wall_s']:.0f} s")
            results["workloads"][name] = out["details"]
            results["rows"].extend(out["rows"])
            results["targets"].extend(out["targets"])
            _write(args.out, results)  # partial results survive an interruption
    results["reference_seconds"] = ctx.references.seconds
    results["load_average_after"] = load_average()
    results["other_processes_cpu_percent_after"] = other_processes_cpu()
    results["wall_s"] = time.time() - started
    results["cpu_steal_percent"] = steal_percent(cpu_before, cpu_times())
    _write(args.out, results)
    print(format_table(results["rows"]))
    print()
    if args.quick:
        print("Targets (--quick: smoke-sized workloads, so these say nothing about the targets):")
    else:
        print("Targets:")
    print(format_targets(results["targets"], args.quick))
    print()
    m = results["machine"]
    print(f"device: {m['device_kind']} ({m['backend']} backend, {m['device_count']} device(s), "
          f"float64); commit {m.get('commit') or 'unknown'}")
    print(f"machine: {results['machine']['model_name']}, {results['machine']['cpus']} CPUs; "
          f"load average before {results['load_average_before']}, after "
          f"{results['load_average_after']}; CPU steal over the run "
          f"{_percent(results['cpu_steal_percent'])}; wall {results['wall_s']:.0f} s; "
          f"results in {args.out}")
    return 0


def _write(path, results):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_clean(results), indent=2, default=_json_default))
    tmp.replace(path)


if __name__ == "__main__":
    sys.exit(main())
