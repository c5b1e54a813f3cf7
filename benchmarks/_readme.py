"""The benchmark README's tables, generated from a results JSON of `python -m benchmarks`.

`python -m benchmarks._readme [benchmarks/results.json]` prints Markdown: the run's provenance
(command, date, commit, device, load), the results table and the targets table, to paste
under "Results" in `benchmarks/README.md`. Nothing in the tables is typed by hand.
"""

import json
import sys
from pathlib import Path


def _num(x, fmt):
    return "-" if x is None or isinstance(x, str) else format(x, fmt)


def _si(x):
    from ._harness import fmt_si

    return fmt_si(x) if isinstance(x, (int, float)) else "-"


def provenance(res):
    m = res["machine"]
    load = res.get("load_average_before"), res.get("load_average_after")
    load_text = ", ".join("-" if v is None else f"{v[0]:.2f}" for v in load)
    steal = res.get("cpu_steal_percent")
    steal = "" if steal is None else f"; CPU steal over the run {steal:.0f}%"
    return (f"`{res['command']}`, started {res['started']}, {res['wall_s']:.0f} s wall, at "
            f"commit `{m.get('commit') or 'unknown'}`, on **{m.get('device_kind')}** "
            f"({m.get('backend')} backend, {m.get('device_count')} device(s), float64 "
            f"{'on' if m.get('float64') else 'OFF'}); {m['cpus']} CPUs, jax {m['jax']}, "
            f"Python {m['python']}. 1-minute load average before / after: {load_text} "
            f"(the machine has {m['cpus']} cores)" + steal + ".")


def rows_table(rows):
    out = ["| workload | method | points | time / point | points/s | max rel err gain | "
           "max rel err efficiency | engine speed-up | note |",
           "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        ratio = r.get("speedup_of_engine")
        out.append(
            f"| {r['workload']} | {r['method']} | {r['points']:,} | "
            f"{_num(r.get('seconds_per_point'), '.3g')}s | {_si(r.get('points_per_s'))} | "
            f"{_num(r.get('max_rel_err_gain'), '.1e')} | "
            f"{_num(r.get('max_rel_err_efficiency'), '.1e')} | "
            f"{'' if ratio is None else format(ratio, ',.0f') + 'x'} | {r.get('note', '')} |")
    return "\n".join(out)


def targets_table(targets):
    out = ["| target | wanted | measured | |", "|---|---|---|---|"]
    for t in targets:
        m = t["measured"]
        shown = f"{m:.4g}" if isinstance(m, float) else str(m)
        note = f" ({t['note']})" if t.get("note") else ""
        out.append(f"| {t['name']} | {t['target']} | {shown}{note} | "
                   f"{'met' if t['met'] else 'MISSED'} |")
    return "\n".join(out)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else Path(__file__).with_name("results.json")
    res = json.loads(path.read_text())
    print(provenance(res))
    print()
    print(rows_table(res["rows"]))
    print()
    print(targets_table(res["targets"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
