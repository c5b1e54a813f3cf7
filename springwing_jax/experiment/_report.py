"""A comparison written out: `compare.json`, a `COMPARE.md` table and the two figures of the
paper's `fig:comparison` b-c (Lynch et al. 2021): simulated against measured resonant frequency
and peak gain, with the identity line. Everything goes to a temporary folder beside the target,
renamed into place when complete."""

import json
import math
from pathlib import Path

from ._compare import relative_error
from ._output import atomic_write

FIGURES = ("resonant_frequency.png", "peak_gain.png")


def _num(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def comparison_record(comparison, measured="", simulated=""):
    """The JSON-ready dict of a `Comparison`."""
    rows = []
    for r in comparison.rows:
        rows.append({
            "motor_amplitude": r.motor_amplitude,
            "resonant_frequency": {
                "measured": _num(r.measured_frequency),
                "measured_polyfit": _num(r.polyfit_frequency),
                "simulated": _num(r.simulated_frequency),
                "relative_error": _num(relative_error(r.simulated_frequency,
                                                      r.measured_frequency)),
                "relative_error_polyfit": _num(relative_error(r.simulated_frequency,
                                                              r.polyfit_frequency)),
            },
            "peak_gain": {
                "measured": _num(r.measured_gain),
                "measured_polyfit": _num(r.polyfit_gain),
                "simulated": _num(r.simulated_gain),
                "relative_error": _num(relative_error(r.simulated_gain, r.measured_gain)),
                "relative_error_polyfit": _num(relative_error(r.simulated_gain, r.polyfit_gain)),
            },
            "measured_points": r.points,
            "measured_peak_interior": r.peak_interior,
            "simulated_converged": r.simulated_converged,
        })
    return {
        "measured": str(measured),
        "simulated": str(simulated),
        "measured_system": comparison.measured_system,
        "simulated_system": comparison.simulated_system,
        "units": {"motor_amplitude": "deg", "resonant_frequency": "Hz", "peak_gain": "1"},
        "measured_estimator": "exact maximum of a smoothing spline (GCV) through the points",
        "measured_polyfit_estimator": "5th-order polynomial on the 12 points nearest the peak",
        "simulated_estimator": "exact maximiser of the engine's gain (springwing resonance)",
        "relative_error": "(simulated - measured) / measured",
        "amplitudes": rows,
    }


def _fmt(x, spec):
    return "n/a" if x is None else format(x, spec)


def markdown_table(record):
    """The `COMPARE.md` text of a comparison record."""
    lines = [
        "# Measured against simulated resonance",
        "",
        f"Measured: `{record['measured']}`; simulated: `{record['simulated']}`.",
        "Measured f_r and G_peak: exact maximum of a smoothing spline through the measured "
        "points (polyfit: the paper's 5th-order polynomial on the 12 points nearest the peak). "
        "Simulated: the engine's exact resonance. Error: (simulated - measured) / measured.",
        "",
        "| motor amplitude (deg) | f_r measured (Hz) | f_r polyfit (Hz) | f_r simulated (Hz) "
        "| f_r error | G_peak measured | G_peak polyfit | G_peak simulated | G_peak error |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in record["amplitudes"]:
        f, g = row["resonant_frequency"], row["peak_gain"]
        lines.append(
            f"| {row['motor_amplitude']:g} | {_fmt(f['measured'], '.4f')} | "
            f"{_fmt(f['measured_polyfit'], '.4f')} | {_fmt(f['simulated'], '.4f')} | "
            f"{_fmt(f['relative_error'], '+.2%')} | {_fmt(g['measured'], '.4f')} | "
            f"{_fmt(g['measured_polyfit'], '.4f')} | {_fmt(g['simulated'], '.4f')} | "
            f"{_fmt(g['relative_error'], '+.2%')} |")
    return "\n".join(lines) + "\n"


def _figure(record, key, label, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = record["amplitudes"]

    def column(which):
        return [math.nan if r[key][which] is None else r[key][which] for r in rows]

    sim = column("simulated")
    fig, ax = plt.subplots(figsize=(4.4, 4.2), constrained_layout=True)
    ax.plot(column("measured"), sim, "o", color="C0", label="smoothing-spline peak")
    for r, x, y in zip(rows, column("measured"), sim):
        if math.isfinite(x) and math.isfinite(y):
            ax.annotate(f"{r['motor_amplitude']:g} deg", (x, y), textcoords="offset points",
                        xytext=(4, -10), fontsize=7)
    ax.plot(column("measured_polyfit"), sim, "s", mfc="none", color="C1",
            label="5th-order polynomial peak")
    values = [v for v in column("measured") + column("measured_polyfit") + sim
              if math.isfinite(v)]
    if values:
        lo, hi = min(values), max(values)
        pad = 0.05 * (hi - lo) if hi > lo else 0.05 * abs(hi) + 1e-3
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=1, label="identity")
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"measured {label}")
    ax.set_ylabel(f"simulated {label}")
    ax.set_title(f"{label.split(' (')[0]}: simulated against measured", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_comparison(record, out):
    """Write `compare.json`, `COMPARE.md` and the two figures into the folder `out`."""
    def write(tmp):
        tmp = Path(tmp)
        tmp.mkdir()
        (tmp / "compare.json").write_text(json.dumps(record, indent=2) + "\n")
        (tmp / "COMPARE.md").write_text(markdown_table(record))
        _figure(record, "resonant_frequency", "resonant frequency (Hz)", tmp / FIGURES[0])
        _figure(record, "peak_gain", "peak gain G_K", tmp / FIGURES[1])

    atomic_write(out, write)
