"""A fit written out: `fit.json`, a `FIT.md` report, the fitted response against the measured
one and the residuals as figures, and `fitted.toml`, a sweep file of the fitted rig on the
measured drives (so `springwing sweep` and `springwing compare` take the fitted system).
Everything goes to a temporary folder beside the target, renamed into place when complete."""

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .._parameters import DRIVES, UNITS, model_class
from ._fit import FIT_CONFIG, STRONG_CORRELATION, WELL_DETERMINED
from ._output import atomic_write

FIGURES = ("response.png", "residuals.png")
CURVE_POINTS = 48
"""Frequencies of each fitted curve in `response.png`."""


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def fit_record(result, measured="", config=FIT_CONFIG):
    """The JSON-ready dict of a `FitResult` (what `fit.json` holds)."""
    free = list(result.free)
    params = {}
    for name, p in result.parameters.items():
        params[name] = {
            "estimate": _num(p.estimate), "stderr": _num(p.stderr),
            "ci95": [_num(p.ci95[0]), _num(p.ci95[1])] if p.free else None,
            "initial": _num(p.initial), "free": p.free, "determined": p.determined,
            "unit": UNITS.get(name, ""),
        }
    corr = {a: {b: _num(result.correlation[i, j]) for j, b in enumerate(free)}
            for i, a in enumerate(free)}
    r = result.response
    drive = DRIVES[result.model][0]
    trials = []
    for i in range(r.n_trials):
        trials.append({
            "source": r.source[i],
            drive: float(np.rad2deg(r.amplitude[i])) if result.model == "series"
            else float(r.amplitude[i]),
            "frequency": float(r.frequency[i]),
            f"nominal_{drive}": float(r.nominal_amplitude[i]),
            "nominal_frequency": float(r.nominal_frequency[i]),
            "gain": float(r.magnitude[i]), "gain_fitted": _num(result.fitted_magnitude[i]),
            "gain_stderr": _num(r.magnitude_stderr[i]) if r.weighted else None,
            "phase": float(r.phase[i]), "phase_fitted": _num(result.fitted_phase[i]),
            "phase_stderr": _num(r.phase_stderr[i]) if r.weighted else None,
        })
    return {
        "measured": str(measured),
        "model": result.model,
        "form": "dimensional",
        "parameters": params,
        "free": free,
        "correlation": corr,
        "residual_rms": dict(result.residual_rms),
        "normalised_residual_rms": dict(result.normalised_rms),
        "chi2": result.chi2,
        "dof": result.dof,
        "reduced_chi2": result.reduced_chi2,
        "misfit_p_value": _num(result.misfit_p_value),
        "interval_scale": result.interval_scale,
        "widened": result.widened,
        "weighted": result.weighted,
        "n_trials": result.n_trials,
        "converged": result.converged,
        "status": result.status,
        "iterations": result.iterations,
        "aic": result.aic,
        "bic": result.bic,
        "singular_values": [float(s) for s in result.singular_values],
        "condition": _num(result.condition),
        "engine_error_estimate": _num(result.error_estimate),
        "warnings": list(result.warnings),
        "model_comparison": [
            {"without": c.without, "chi2": c.chi2, "dof": c.dof, "aic": c.aic, "bic": c.bic,
             "delta_aic": c.delta_aic, "delta_bic": c.delta_bic,
             "f_statistic": _num(c.f_statistic), "p_value": c.p_value,
             "supported": c.supported, "converged": c.converged}
            for c in result.comparisons],
        "units": {"gain": "1" if result.model == "series" else "rad/(N m)", "phase": "rad",
                  drive: UNITS[drive], "frequency": "Hz",
                  "residual_rms": "gain: of ln(gain), relative; phase: rad"},
        "definitions": {
            "residuals": "(ln G_model - ln G) / s_lnG and wrap(psi_model - psi) / s_psi per "
                         "trial, at its fitted drive",
            "ci95": "95% interval of ln(parameter), mapped back; Student t of dof when widened",
            "aic": "chi2 + 2 k", "bic": "chi2 + k ln(2 n_trials)",
        },
        "solver": config.to_dict(),
        "trials": trials,
    }


def _fmt(x, spec=".4g"):
    return "n/a" if x is None else format(x, spec)


def markdown_report(record):
    """The `FIT.md` text of a fit record."""
    lines = [
        f"# Fit of the {record['model']} model",
        "",
        f"Measured: `{record['measured']}`, {record['n_trials']} trials; free: "
        f"{', '.join(record['free'])}. Status: **{record['status']}** after "
        f"{record['iterations']} Levenberg-Marquardt steps.",
        "",
        "| parameter | estimate | stderr | 95% interval | initial | free | unit |",
        "|---|---:|---:|---|---:|:-:|---|",
    ]
    for name, p in record["parameters"].items():
        ci = (f"[{_fmt(p['ci95'][0], '.6g')}, {_fmt(p['ci95'][1], '.6g')}]"
              if p["free"] and p["determined"] else ("not determined" if p["free"] else ""))
        lines.append(f"| {name} | {_fmt(p['estimate'], '.6g')} | "
                     f"{_fmt(p['stderr']) if p['free'] else ''} | {ci} | "
                     f"{_fmt(p['initial'], '.6g')} | {'yes' if p['free'] else 'no'} | "
                     f"{p['unit']} |")
    well, poor, undetermined = [], [], []
    for name in record["free"]:
        p = record["parameters"][name]
        if not p["determined"]:
            undetermined.append(name)
        elif p["stderr"] is not None and p["stderr"] <= WELL_DETERMINED * abs(p["estimate"]):
            well.append(f"{name} ({p['stderr'] / p['estimate']:.2%})")
        else:
            poor.append(f"{name} ({_fmt(p['stderr'] and p['stderr'] / p['estimate'], '.2%')})")
    lines += ["", f"**Well determined** (relative standard error at most "
                  f"{WELL_DETERMINED:.0%}): {', '.join(well) or 'none'}.",
              f"**Poorly determined**: {', '.join(poor) or 'none'}.",
              f"**Not determined by these records**: {', '.join(undetermined) or 'none'}."]
    free = record["free"]
    pairs = [f"{a} and {b} ({record['correlation'][a][b]:+.3f})"
             for i, a in enumerate(free) for b in free[i + 1:]
             if record["correlation"][a][b] is not None
             and abs(record["correlation"][a][b]) >= STRONG_CORRELATION]
    lines.append(f"**Strongly correlated pairs** (|correlation| at least "
                 f"{STRONG_CORRELATION:g}): {', '.join(pairs) or 'none'}.")
    misfit = (f"chi-square {record['chi2']:.4g} on {record['dof']} degrees of freedom (reduced "
              f"{record['reduced_chi2']:.4g}")
    if record["weighted"]:
        p = record["misfit_p_value"]
        misfit += f", p {'< 1e-16' if p < 1e-16 else f'= {p:.3g}'})"
        misfit += (f"; the misfit exceeds the measurement noise, and the intervals are widened "
                   f"by sqrt(chi2/dof) = {record['interval_scale']:.4g}." if record["widened"]
                   else "; the measurement noise explains the misfit: the intervals are the "
                   "records' own (not widened).")
    else:
        misfit += "); the records carry no standard errors: intervals from the residual scatter."
    rms = record["residual_rms"]
    lines += ["", "## Misfit", "", misfit,
              f"Residual RMS: gain {rms['gain']:.3g} (relative), phase {rms['phase']:.3g} rad; "
              f"in units of the noise {record['normalised_residual_rms']['gain']:.3g} and "
              f"{record['normalised_residual_rms']['phase']:.3g}. AIC {record['aic']:.6g}, "
              f"BIC {record['bic']:.6g}. Condition of the weighted Jacobian "
              f"{_fmt(record['condition'], '.3g')}."]
    if record["model_comparison"]:
        lines += ["", "## Which terms the data support", "",
                  "Each free parameter that may be zero is dropped (fixed at 0) and the records "
                  "refitted; delta = criterion without it minus with it (positive favours the "
                  "term). The term is supported when both AIC and BIC favour it.", "",
                  "| without | chi2 | delta AIC | delta BIC | F | p (F-test) | supported |",
                  "|---|---:|---:|---:|---:|---:|:-:|"]
        for c in record["model_comparison"]:
            note = "" if c["converged"] else " (refit did not converge)"
            lines.append(f"| {c['without']} | {c['chi2']:.6g} | {c['delta_aic']:+.4g} | "
                         f"{c['delta_bic']:+.4g} | {_fmt(c['f_statistic'])} | "
                         f"{c['p_value']:.3g} | {'yes' if c['supported'] else 'no'}{note} |")
    if record["warnings"]:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in record["warnings"]]
    lines += ["", f"Figures: `{FIGURES[0]}` (measured and fitted gain and phase against "
              f"frequency per drive amplitude), `{FIGURES[1]}` (residuals in units of the "
              "noise). `fitted.toml`: the fitted rig on the measured drives, a sweep file."]
    return "\n".join(lines) + "\n"


def fitted_sweep(record):
    """A sweep file (TOML text) of the fitted rig on the measured drives' grid."""
    drive = DRIVES[record["model"]][0]
    amps = sorted({round(t[f"nominal_{drive}"], 9) for t in record["trials"]})
    freqs = sorted({round(t["nominal_frequency"], 9) for t in record["trials"]})
    lines = [f"# The rig fitted by springwing fit to {record['measured']} "
             f"({', '.join(record['free'])} free), on the measured drives.",
             f'model = "{record["model"]}"', 'form = "dimensional"', "", "[grid]"]
    for name, p in record["parameters"].items():
        lines.append(f"{name} = {p['estimate']!r}")
    lines.append(f"{drive} = [{', '.join(f'{a:g}' for a in amps)}]")
    lines.append(f"frequency = [{', '.join(f'{f:g}' for f in freqs)}]")
    return "\n".join(lines) + "\n"


def _curves(record, config):
    """Fitted gain and phase on `CURVE_POINTS` frequencies per drive amplitude."""
    from ._simulate import _batched

    model = record["model"]
    drive = DRIVES[model][0]
    trials = record["trials"]
    groups = {}
    for t in trials:
        groups.setdefault(t[f"nominal_{drive}"], []).append(t)
    freqs = np.linspace(min(t["frequency"] for t in trials),
                        max(t["frequency"] for t in trials), CURVE_POINTS)
    amps = np.concatenate([np.full(CURVE_POINTS, np.mean([t[drive] for t in g]))
                           for g in groups.values()])
    f_all = np.tile(freqs, len(groups))
    n = len(amps)
    size = max(8, 1 << (n - 1).bit_length())

    def pad(x):
        return jnp.asarray(np.concatenate([x, np.full(size - n, x[0])]), dtype=jnp.float64)

    a_si = np.deg2rad(amps) if model == "series" else amps
    system = {k: jnp.full(size, p["estimate"], dtype=jnp.float64)
              for k, p in record["parameters"].items()}
    m = model_class(model, "dimensional")(**system, **{drive: pad(a_si), "frequency": pad(f_all)})
    res = jax.device_get(_batched(config)(m))
    mag = np.asarray(res.wing_amplitude)[:n] / a_si
    phase = np.asarray(res.phase)[:n]
    return [(key, g, freqs, mag[i * CURVE_POINTS:(i + 1) * CURVE_POINTS],
             phase[i * CURVE_POINTS:(i + 1) * CURVE_POINTS])
            for i, (key, g) in enumerate(groups.items())]


def _figures(record, config, folder):
    from .. import style

    unit = "deg" if record["model"] == "series" else "N m"
    ylabel = "gain $G_K$" if record["model"] == "series" else "response th0/T0 (rad/(N m))"
    curves = _curves(record, config)
    with style.styled():
        fig, axes = style.figure(2, 1, width=style.COLUMN_WIDTH * 1.3, aspect=0.55, sharex=True)
        ax_g, ax_p = axes[:, 0]
        for i, (key, g, freqs, mag, phase) in enumerate(curves):
            colour = style.OKABE_ITO[i % len(style.OKABE_ITO)]
            f = [t["frequency"] for t in g]
            ax_g.errorbar(f, [t["gain"] for t in g], yerr=[t["gain_stderr"] or 0 for t in g],
                          fmt="o", color=colour, mfc="none", label=f"{key:g} {unit} measured")
            ax_g.plot(freqs, mag, "-", color=colour, label=f"{key:g} {unit} fitted")
            ax_p.errorbar(f, [t["phase"] for t in g], yerr=[t["phase_stderr"] or 0 for t in g],
                          fmt="o", color=colour, mfc="none")
            ax_p.plot(freqs, phase, "-", color=colour)
        ax_g.set_ylabel(ylabel)
        ax_g.legend(ncol=2)
        ax_p.set_ylabel("phase psi (rad)")
        ax_p.set_xlabel("drive frequency (Hz)")
        ax_g.set_title(f"Measured and fitted ({', '.join(record['free'])} free)")
        fig.savefig(folder / FIGURES[0])
        style.pyplot().close(fig)

        fig, axes = style.figure(2, 1, width=style.COLUMN_WIDTH * 1.3, aspect=0.55, sharex=True)
        ax_g, ax_p = axes[:, 0]
        for i, (key, g, *_rest) in enumerate(curves):
            colour = style.OKABE_ITO[i % len(style.OKABE_ITO)]
            f = [t["frequency"] for t in g]

            def z(t, name, log):
                se = t[f"{name}_stderr"] / (t[name] if log else 1.0) if record["weighted"] else 1.0
                d = (math.log(t[f"{name}_fitted"] / t[name]) if log
                     else t[f"{name}_fitted"] - t[name])
                return d / se

            ax_g.plot(f, [z(t, "gain", True) for t in g], "o-", color=colour,
                      label=f"{key:g} {unit}")
            ax_p.plot(f, [z(t, "phase", False) for t in g], "o-", color=colour)
        for ax, name in ((ax_g, "gain"), (ax_p, "phase")):
            ax.axhline(0, color="k", lw=0.6)
            ax.set_ylabel(f"{name} residual\n" + ("(standard errors)" if record["weighted"]
                                                   else "(ln ratio, rad)"))
        ax_g.legend()
        ax_p.set_xlabel("drive frequency (Hz)")
        fig.savefig(folder / FIGURES[1])
        style.pyplot().close(fig)


def write_fit(record, out, config=FIT_CONFIG):
    """Write `fit.json`, `FIT.md`, `fitted.toml` and the two figures into the folder `out`,
    whole or not at all."""
    def write(tmp):
        tmp = Path(tmp)
        tmp.mkdir()
        (tmp / "fit.json").write_text(json.dumps(record, indent=2) + "\n")
        (tmp / "FIT.md").write_text(markdown_report(record))
        (tmp / "fitted.toml").write_text(fitted_sweep(record))
        _figures(record, config, tmp)

    atomic_write(out, write)
