"""The synchronous-asynchronous map, in the style of Fig. 3 of Gau, Lynch, Aiello, Wold,
Gravish and Sponberg, "Bridging two insect flight modes in evolution, physiology and
robophysics", Nature 623 (2023): the mean muscle power and the wingbeat frequency over the
drive's synchronous share `K_r` and the stretch activation's time to peak `t0 / T_n` (log
axis), the boundary of the region locked to the drive drawn, for the hawkmoth values of their
code (docs/model.md §2.7, §4.7).

Not a figure of Lynch et al. (2021): the validation report does not read it. Its grid is the
shipped `sweeps/self_excited.toml` (`GRID`; a test keeps the two the same), computed by the
`self_excited` sweep analysis.
"""

import numpy as np
import xarray as xr

from .. import style
from ._common import save_figure, write_data
from ._engine import analysis_sweep

HAWKMOTH = dict(inertia=5.69e-8, stiffness=2582 / 2230**2, drag=3.69e-8, loss=0.0,
                torque_amplitude=1.2202e-3, frequency=25.0, feedback_gain=1e-5,
                rate_ratio=0.62)
"""The hawkmoth of the authors' code (k = 2582 N/m through 2230 rad/m, T0 = 2.721 N through the
same), no structural loss, and the gain `g = 1e-5 N m s/rad` (`g / (I w_n) = 1.84`)."""
NATURAL_PERIOD = 2 * np.pi / np.sqrt(HAWKMOTH["stiffness"] / HAWKMOTH["inertia"])
RATIOS = (0.03, 3.0)
"""The time to peak's range in natural periods."""


def grid(quick):
    """`(sync_fraction, time_to_peak)` of the map: 100 x 100 (12 x 12 quick)."""
    n = 12 if quick else 100
    return (np.linspace(0.0, 1.0, n),
            np.geomspace(RATIOS[0] * NATURAL_PERIOD, RATIOS[1] * NATURAL_PERIOD, n))


def self_excited(ctx):
    """Mean muscle power and `f / f_s` over `K_r` x `t0 / T_n`, the locking boundary drawn
    (the edge of the `entrained` region) and the onset of self-excitation at `K_r = 0`. The
    unlocked points have no orbit, so no power (white in panel a); panel b shows their mean
    wingbeat frequency from the transient; the quiescent ones are grey."""
    kr, t0 = grid(ctx.quick)
    spec = dict(HAWKMOTH, sync_fraction=kr.tolist(), time_to_peak=t0.tolist())
    ds = ctx.step(f"self-excited map, {kr.size} x {t0.size} points (sweep analysis "
                  f"self_excited)", analysis_sweep, ctx, "self_excited", "parallel",
                  "dimensional", spec, chunk_size=500)
    ratio = t0 / NATURAL_PERIOD
    regime = ds.regime.values
    power = ds.mean_power.values
    freq = ds.frequency_ratio.values
    onset = float(np.nanmin(ds.onset_time_to_peak.values[0])) / NATURAL_PERIOD
    with style.styled():
        import matplotlib.colors as mcolors

        fig, axes = style.figure(1, 2, width=style.PAGE_WIDTH, aspect=0.62)
        x, y = np.meshgrid(kr, ratio, indexing="ij")
        shown = np.where(power > 0, power, np.nan)
        positive = shown[np.isfinite(shown)]
        norm = mcolors.LogNorm(vmin=max(positive.min(), positive.max() * 1e-4),
                               vmax=positive.max()) if positive.size else None
        panels = ((shown, "mean muscle power", "W", style.SEQUENTIAL, norm),
                  (freq, "wingbeat frequency f / f_s", "1", style.SEQUENTIAL_ALT, None))
        for ax, (values, name, unit, cmap, nrm) in zip(axes[0], panels):
            mesh = ax.pcolormesh(x, y, values, cmap=cmap, norm=nrm, shading="nearest",
                                 rasterized=True)
            style.colorbar(fig, mesh, ax, name, unit)
            locked = (regime == 2).astype(float)
            if 0 < locked.sum() < locked.size:
                ax.contour(x, y, locked, levels=[0.5], colors="k", linewidths=0.8)
            quiet = np.where(regime == 0, 1.0, np.nan)
            ax.pcolormesh(x, y, quiet, cmap=mcolors.ListedColormap(["0.85"]),
                          shading="nearest", rasterized=True)
            if np.isfinite(onset):
                ax.axhline(onset, color=style.OKABE_ITO[1], lw=0.8, ls="--")
            ax.set_yscale("log")
            ax.set_xlabel(style.label("synchronous share $K_r$"))
            ax.set_ylabel(style.label("time to peak $t_0 / T_n$"))
        axes[0, 0].set_title("a) power (white: unlocked, no orbit; black: locking boundary)")
        axes[0, 1].set_title(f"b) frequency (dashed: onset {onset:.4g} $T_n$ at $K_r$ = 0)")
        paths = save_figure(ctx, "self_excited", fig)
    out = ds.reset_coords(drop=False).load()
    data = xr.Dataset(
        {name: out[name] for name in ("regime", "mean_power", "frequency_ratio",
                                      "wingbeat_frequency", "wing_amplitude",
                                      "amplitude_spread", "floquet_modulus", "efficiency",
                                      "onset_time_to_peak", "converged")},
        coords=dict(sync_fraction=kr, time_to_peak=t0,
                    time_to_peak_ratio=("time_to_peak", ratio)),
        attrs=dict(natural_period=NATURAL_PERIOD, onset_ratio=onset,
                   regimes="0 quiescent, 1 self_excited, 2 entrained, 3 unlocked",
                   **{k: v for k, v in HAWKMOTH.items()}),
    )
    return paths + [write_data(ctx, "self_excited", data)]
