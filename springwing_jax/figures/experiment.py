"""Figures of the paper's nine experimental systems (Lynch et al. 2021, Figs. expResultsPlots,
comparison, dyn_eff_experiment, qfactor): gain and efficiency maps over motor amplitude x
frequency, resonance against natural frequency, and the quality factor and reduced stiffness
at resonance against the Weis-Fogh number. Systems and grids: docs/model.md §1.5; resonance and
Q: §4.4; the paper's Q fit: §6.3."""

import numpy as np
import xarray as xr

import springwing_jax as sw

from .. import style
from ..closed_forms import bennett_reduced_stiffness, quality_factor_fit
from ._common import DRAG, INERTIAS, MAP_LOSS, Q_LOSSES, STIFFNESSES, save_figure, write_data
from ._engine import analysis_sweep, solve_points
from ._stats import agreement, confidence_band, linear_fit

SYSTEM_DIMS = ("inertia", "stiffness")


def _coords(amplitudes, frequencies):
    return dict(
        inertia=("inertia", np.array(INERTIAS), {"units": "kg m^2", "long_name": "total inertia"}),
        stiffness=("stiffness", np.array(STIFFNESSES),
                   {"units": "N m/rad", "long_name": "series spring stiffness"}),
        motor_amplitude=("motor_amplitude", np.asarray(amplitudes, dtype=float),
                         {"units": "deg", "long_name": "motor amplitude"}),
        frequency=("frequency", np.asarray(frequencies, dtype=float),
                   {"units": "Hz", "long_name": "drive frequency"}),
    )


def _grid_states(ctx, amplitudes, frequencies, what):
    i, k, a, f = np.meshgrid(INERTIAS, STIFFNESSES, amplitudes, frequencies, indexing="ij")

    def compute():
        res = solve_points(ctx, sw.SeriesSpringWing, inertia=i, stiffness=k, drag=DRAG,
                           loss=MAP_LOSS, motor_amplitude=np.deg2rad(a), frequency=f)
        dims = ("inertia", "stiffness", "motor_amplitude", "frequency")
        return xr.Dataset(
            {
                "gain": (dims, res.gain, {"units": "1", "long_name": "kinematic gain G_K"}),
                "efficiency": (dims, res.efficiency,
                               {"units": "1", "long_name": "dynamic efficiency"}),
                "weis_fogh": (dims, res.weis_fogh, {"units": "1", "long_name": "Weis-Fogh N"}),
                "converged": (dims, res.converged),
            },
            coords=_coords(amplitudes, frequencies),
            attrs={"loss": MAP_LOSS, "drag": DRAG},
        )

    return ctx.step(f"steady states, {what} ({i.size} points)", compute)


def experiment_map(ctx):
    """Steady states on the map grid (motor amplitude x frequency) of the 9 systems."""
    g = ctx.grids
    return ctx.shared("experiment_map", lambda: _grid_states(
        ctx, g.map_amplitudes, g.map_frequencies, "9 systems on the map grid"))


def paper_grid(ctx):
    """Steady states on the paper's sampled grid (0.5 ... 3.9 Hz in 0.2 Hz steps)."""
    return ctx.shared("paper_grid", lambda: _grid_states(
        ctx, ctx.grids.amplitudes, sw.PAPER_FREQUENCIES, "9 systems on the paper's 0.2 Hz grid"))


def resonance_table(ctx):
    """Exact resonance (`resonance` analysis sweep) of the 9 systems x motor amplitudes x the
    loss factors of `Q_LOSSES`, dims `(inertia, stiffness, loss, motor_amplitude)`."""
    def compute():
        grid = dict(inertia=list(INERTIAS), stiffness=list(STIFFNESSES), drag=DRAG,
                    loss=list(Q_LOSSES), motor_amplitude=[float(a) for a in ctx.grids.amplitudes])
        ds = analysis_sweep(ctx, "resonance", "series", "dimensional", grid)
        return ds.transpose("inertia", "stiffness", "loss", "motor_amplitude")

    n = 9 * len(Q_LOSSES) * len(ctx.grids.amplitudes)
    return ctx.shared("resonance_table", lambda: ctx.step(
        f"exact resonance of {n} systems (9 systems x {len(Q_LOSSES)} loss factors x "
        f"{len(ctx.grids.amplitudes)} motor amplitudes)", compute))


def _panel_grid(name):
    fig, axes = style.figure(3, 3, width=style.PAGE_WIDTH, aspect=0.78, sharex=True, sharey=True)
    return fig, axes


def _label_panels(axes, ds):
    for r, k in enumerate(STIFFNESSES):
        for c, inertia in enumerate(INERTIAS):
            ax = axes[r, c]
            ax.set_title(f"I = {inertia * 1e3:g}e-3 kg m$^2$, k = {k:g} N m/rad", fontsize=6.5)
            if r == 2:
                ax.set_xlabel(style.label("frequency", "Hz"))
            if c == 0:
                ax.set_ylabel(style.label("motor amplitude", "deg"))


def _heatmaps(ctx, name, var, cbar_label, lines):
    ds = experiment_map(ctx)
    res = resonance_table(ctx).sel(loss=MAP_LOSS)
    with style.styled():
        fig, axes = _panel_grid(name)
        z = ds[var].values
        vmin, vmax = np.nanmin(z), np.nanmax(z)
        f, a = ds.frequency.values, ds.motor_amplitude.values
        for r in range(3):
            for c in range(3):
                ax = axes[r, c]
                mesh = ax.pcolormesh(f, a, z[c, r], shading="nearest", cmap=style.SEQUENTIAL,
                                     vmin=vmin, vmax=vmax, rasterized=True)
                amps = res.motor_amplitude.values
                for key, kw in lines:
                    if key == "sampled_peak":
                        g = ds.gain.values[c, r]
                        x = np.array([f[np.nanargmax(row)] if np.isfinite(row).any() else np.nan
                                      for row in g])
                        ax.plot(x, a, **kw)
                    else:
                        ax.plot(res[key].values[c, r], amps, **kw)
        _label_panels(axes, ds)
        axes[0, 0].legend(loc="upper right", fontsize=5.5, frameon=True, framealpha=0.8)
        style.colorbar(fig, mesh, axes[:, -1].tolist(), cbar_label, "1", shrink=0.9)
        fig.suptitle(f"series spring-wing, loss factor gamma = {MAP_LOSS:g}, "
                     f"Gamma = {DRAG:g} N m s$^2$", fontsize=7)
        paths = save_figure(ctx, name, fig)
    data = ds[[var, "converged"]].copy()
    for key in ("resonant_frequency", "bennett_frequency", "peak_gain"):
        data[key] = res[key].rename(motor_amplitude="resonance_amplitude")
    data.attrs["description"] = (f"{var} of the 9 systems over motor amplitude x frequency "
                                 f"(gamma = {MAP_LOSS:g}) with the exact resonance lines")
    return paths + [write_data(ctx, name, data)]


def gain_maps(ctx):
    """Kinematic gain over motor amplitude x frequency for the 9 systems (paper
    Fig. expResultsPlots), with the exact peak-gain line (`resonance`) and Bennett's line."""
    lines = [
        ("resonant_frequency", dict(color="white", lw=1.3, label="peak gain (exact)")),
        ("bennett_frequency", dict(color=style.OKABE_ITO[4], ls="--", lw=1.1,
                                   label="Bennett $f_n/(1+4/N^2)^{1/4}$")),
    ]
    return _heatmaps(ctx, "gain_maps", "gain", "kinematic gain $G_K$", lines)


def efficiency_maps(ctx):
    """Dynamic efficiency over motor amplitude x frequency for the 9 systems (paper
    Fig. dyn_eff_experiment): exact resonance (solid) and the sampled peak gain (dashed)."""
    lines = [
        ("resonant_frequency", dict(color="white", lw=1.3, label="resonance (exact)")),
        ("sampled_peak", dict(color=style.OKABE_ITO[4], ls="--", lw=1.0,
                              label="peak gain (sampled grid)")),
    ]
    return _heatmaps(ctx, "efficiency_maps", "efficiency", "dynamic efficiency $\\eta$", lines)


def _polyfit_table(ctx):
    grid = paper_grid(ctx)
    gains = grid.gain.values
    shape = gains.shape[:3]
    f_poly = np.full(shape, np.nan)
    g_poly = np.full(shape, np.nan)
    for idx in np.ndindex(shape):  # the paper's estimator is a numpy polynomial fit per curve
        f_poly[idx], g_poly[idx] = sw.polyfit_resonance(grid.frequency.values, gains[idx])
    return f_poly, g_poly


def resonance_vs_natural(ctx):
    """Natural frequency against the low-amplitude resonant frequency, and resonant frequency
    across motor amplitude, for the 9 systems (paper Fig. comparison a-b); the paper's polyfit
    estimator on its 0.2 Hz grid beside the exact maximiser."""
    res = resonance_table(ctx)
    f_poly, g_poly = ctx.step("paper's polyfit estimator on the 0.2 Hz grid", _polyfit_table, ctx)
    amps = res.motor_amplitude.values
    f_n = res.natural_frequency.isel(loss=0, motor_amplitude=0).values
    with style.styled():
        fig, axes = style.figure(1, 2, width=style.PAGE_WIDTH, aspect=0.8)
        ax = axes[0, 0]
        lo = res.resonant_frequency.isel(motor_amplitude=0)
        lim = [0.5 * np.nanmin(f_n), 1.1 * np.nanmax(f_n)]
        ax.plot(lim, lim, color="0.5", lw=0.8, label="$f_r = f_n$")
        for j, loss in enumerate(res.loss.values):
            ax.plot(f_n.ravel(), lo.sel(loss=loss).values.ravel(), "os^"[j % 3], mfc="none",
                    color=style.OKABE_ITO[j], label=f"gamma = {loss:g}")
        ax.set_xlabel(style.label("natural frequency $f_n$", "Hz"))
        ax.set_ylabel(style.label(f"resonant frequency at {amps[0]:g} deg", "Hz"))
        ax.legend(loc="upper left")
        ax.set_title("a) lowest motor amplitude")
        ax = axes[0, 1]
        sel = res.resonant_frequency.sel(loss=MAP_LOSS)
        for c, inertia in enumerate(INERTIAS):
            for r, k in enumerate(STIFFNESSES):
                lab = f"I = {inertia * 1e3:g}e-3" if r == 0 else None
                ax.plot(amps, sel.values[c, r], style.LINESTYLES[r], color=style.OKABE_ITO[c],
                        label=lab)
                ax.plot(amps, f_poly[c, r], "x", color=style.OKABE_ITO[c], ms=3)
        ax.plot([], [], "kx", ms=3, label="polyfit, 0.2 Hz grid")
        for r, k in enumerate(STIFFNESSES):
            ax.plot([], [], style.LINESTYLES[r], color="k", label=f"k = {k:g}")
        ax.set_xlabel(style.label("motor amplitude", "deg"))
        ax.set_ylabel(style.label("resonant frequency $f_r$", "Hz"))
        ax.set_title(f"b) exact peak gain, gamma = {MAP_LOSS:g}")
        ax.legend(fontsize=5.5, loc="center left", bbox_to_anchor=(1.0, 0.5))
        paths = save_figure(ctx, "resonance_vs_natural", fig)
    data = res[["resonant_frequency", "peak_gain", "natural_frequency", "weis_fogh",
                "converged"]].copy()
    dims = ("inertia", "stiffness", "motor_amplitude")
    data["polyfit_frequency"] = (dims, f_poly, {"units": "Hz", "long_name":
                                 "paper's estimator: 5th-order polynomial through 12 samples"})
    data["polyfit_gain"] = (dims, g_poly, {"units": "1"})
    data["polyfit_loss"] = MAP_LOSS
    data.attrs["paper_frequencies"] = sw.PAPER_FREQUENCIES
    return paths + [write_data(ctx, "resonance_vs_natural", data)]


HALF_POWER_SCAN = np.linspace(0.2, 2.5, 231)
"""Frequencies, in multiples of the resonant frequency, of the half-power width scan."""


def _half_power_q(ctx, res):
    """`Q` from the width at `G_peak / sqrt(2)` (the half-POWER width, the other common
    definition), on a scan of the gain around each exact resonance (linear interpolation of
    the crossings; NaN where the gain does not fall that low below resonance)."""
    fr = res.resonant_frequency.values
    peak = res.peak_gain.values
    i, k, loss, a = np.meshgrid(res.inertia.values, res.stiffness.values, res.loss.values,
                                res.motor_amplitude.values, indexing="ij")
    ok = np.isfinite(fr)
    f = np.where(ok, fr, 1.0)[..., None] * HALF_POWER_SCAN
    g = solve_points(ctx, sw.SeriesSpringWing, inertia=i[..., None], stiffness=k[..., None],
                     drag=DRAG, loss=loss[..., None], motor_amplitude=np.deg2rad(a)[..., None],
                     frequency=f).gain
    level = peak / np.sqrt(2.0)
    q = np.full(fr.shape, np.nan)
    j0 = int(np.argmin(np.abs(HALF_POWER_SCAN - 1.0)))
    for idx in zip(*np.nonzero(ok)):
        row, lev, x = g[idx], level[idx], f[idx]
        below = np.nonzero(row[:j0] < lev)[0]
        above = np.nonzero(row[j0:] < lev)[0]
        if below.size == 0 or above.size == 0:
            continue
        lo, hi = below[-1], j0 + above[0]
        f_lo = np.interp(lev, [row[lo], row[lo + 1]], [x[lo], x[lo + 1]])
        f_hi = np.interp(lev, [row[hi], row[hi - 1]], [x[hi], x[hi - 1]])
        q[idx] = fr[idx] / (f_hi - f_lo)
    return q


def quality_factor(ctx):
    """Q against N at resonance for the 9 systems x motor amplitudes with the linear fit and
    its 95% band, the paper's `Q = 0.18 N + 1.11`; K_hat against N at resonance with Bennett's
    curve (paper Fig. qfactor a-b)."""
    res = resonance_table(ctx)
    n_all = np.linspace(0.8 * float(np.nanmin(res.weis_fogh.values)),
                        1.05 * float(np.nanmax(res.weis_fogh.values)), 100)
    with style.styled():
        fig, axes = style.figure(1, 2, width=style.PAGE_WIDTH, aspect=0.8)
        ax_q, ax_k = axes[0, 0], axes[0, 1]
        for j, loss in enumerate(res.loss.values):
            r = res.sel(loss=loss)
            n, q, kh = (r[v].values.ravel() for v in ("weis_fogh", "quality_factor",
                                                       "reduced_stiffness"))
            fit = linear_fit(n, q)
            col = style.OKABE_ITO[j]
            ax_q.plot(n, q, "os^"[j % 3], mfc="none", color=col, ms=2.5)
            if np.isfinite(fit["slope"]):
                used = np.isfinite(n) & np.isfinite(q)
                x = np.linspace(n[used].min(), n[used].max(), 50)  # the fit's own range
                line = fit["slope"] * x + fit["intercept"]
                band = confidence_band(fit, x)
                ax_q.plot(x, line, color=col, label=(
                    f"gamma = {loss:g}: Q = {fit['slope']:.3f} N + {fit['intercept']:.3f}"))
                ax_q.fill_between(x, line - band, line + band, color=col, alpha=0.25, lw=0)
            rmse, r2, _ = agreement(kh, bennett_reduced_stiffness(n))
            ax_k.plot(n, kh, "os^"[j % 3], mfc="none", color=col, ms=2.5,
                      label=f"gamma = {loss:g}: R$^2$ = {r2:.3f}, RMSE = {rmse:.3f}")
        ax_q.plot(n_all, quality_factor_fit(n_all), "k--", label="paper: Q = 0.18 N + 1.11")
        ax_q.set_xlabel(style.label("Weis-Fogh number N at resonance"))
        ax_q.set_ylabel(style.label("quality factor Q"))
        ax_q.legend(fontsize=5.5)
        ax_q.set_title("a) quality factor (band: 95% CI of the fit)")
        ax_k.plot(n_all, bennett_reduced_stiffness(n_all), "k-",
                  label="Bennett $\\sqrt{1+4/N^2}$")
        ax_k.set_xlabel(style.label("Weis-Fogh number N at resonance"))
        ax_k.set_ylabel(style.label("reduced stiffness $\\hat K$ at resonance"))
        ax_k.legend(fontsize=5.5)
        ax_k.set_title("b) reduced stiffness")
        paths = save_figure(ctx, "quality_factor", fig)
    data = res[["quality_factor", "weis_fogh", "reduced_stiffness", "resonant_frequency",
                "peak_gain", "converged"]].copy()
    q_hp = ctx.step(f"half-power widths ({res.resonant_frequency.size} gain scans of "
                    f"{HALF_POWER_SCAN.size} frequencies)", _half_power_q, ctx, res)
    data["quality_factor_half_power"] = (res.resonant_frequency.dims, q_hp, {
        "units": "1", "long_name": "f_r / width at peak gain / sqrt(2) (half power)"})
    data.attrs["description"] = (
        "exact resonance of the 9 systems x motor amplitudes x loss factors: Q from the full "
        "width at half the peak gain (NaN where the gain never falls to half its peak below "
        "resonance), N and K_hat at the resonant wing amplitude")
    return paths + [write_data(ctx, "quality_factor", data)]
