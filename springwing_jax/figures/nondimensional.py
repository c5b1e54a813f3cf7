"""Figures of the non-dimensional analysis (Lynch et al. 2021, Figs. spring_wing_intro b,
structure_dyneff a-b, DynEff a-c): the Weis-Fogh torque diagram, parallel and series dynamic
efficiency over `(N, K_hat)` and along the undamped resonance curve. Closed forms:
docs/model.md §6.1-§6.2; minimum-gradient curves: §6.5."""

import numpy as np
import xarray as xr

import springwing_jax as sw

from .. import style
from ..closed_forms import (
    bennett_reduced_stiffness,
    parallel_resonant_efficiency,
    weis_fogh_torques,
)
from ._common import save_figure, write_data
from ._engine import analysis_sweep, solve_points, timeseries

DIAGRAM_CASES = ((1.0, 0.0), (3.0, 0.1), (6.0, 0.2))
"""(N, gamma) of the Weis-Fogh diagram panels (parallel resonance, K_hat = 1)."""
MAP_LOSSES = (0.0, 0.1, 0.2, 0.5)
"""Loss factors of the series efficiency maps (paper Fig. DynEff a)."""
BENNETT_CHECK_N = (1.0, 2.0, 3.0, 5.0, 10.0)
"""N at which the gamma = 0 efficiency on Bennett's curve is reported."""
PARALLEL_LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
PARALLEL_ENGINE_N = (0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0)


def weis_fogh_diagram(ctx):
    """Normalised aero, inertial, elastic and structural torques against normalised wing angle
    over a half stroke (paper Figs. spring_wing_intro b, structure_dyneff a): the closed forms
    `1 - q^2`, `-N q`, `K N q`, `gamma K N sqrt(1 - q^2)` at parallel resonance (`K_hat = 1`),
    with the engine's steady state (`point_timeseries`) overlaid, torques divided by its peak
    aero torque and angle by its first-harmonic amplitude."""
    n = np.array([c[0] for c in DIAGRAM_CASES])
    g = np.array([c[1] for c in DIAGRAM_CASES])
    ts = ctx.step("parallel steady-state time series for the Weis-Fogh diagram", timeseries,
                  ctx, sw.NondimensionalParallel, weis_fogh=n, reduced_stiffness=np.ones_like(n),
                  loss=g)
    q = np.linspace(-1, 1, 201)
    names = ("aero", "structural", "elastic", "inertial")
    closed = np.stack([np.stack(weis_fogh_torques(q, ni, 1.0, gi)) for ni, gi in zip(n, g)])
    closed = np.asarray(closed)
    # One downstroke of the simulation: the samples where the wing velocity is positive.
    peak = np.max(ts["aero"], axis=1, keepdims=True)
    sim = {k: ts[k] / peak for k in names}
    sim["motor"] = ts["motor"] / peak
    with style.styled():
        fig, axes = style.figure(1, len(n), width=style.PAGE_WIDTH, aspect=1.05, sharey=False)
        for c in range(len(n)):
            ax = axes[0, c]
            down = ts["velocity"][c] > 0
            order = np.argsort(ts["angle"][c][down])
            for j, name in enumerate(names):
                col = style.OKABE_ITO[j]
                ax.plot(q, closed[c, j], color=col, label=f"{name} (closed form)")
                ax.plot(ts["angle"][c][down][order], sim[name][c][down][order], "o", ms=2,
                        mfc="none", color=col, label=f"{name} (engine)" if c == 0 else None)
            ax.axhline(0, color="0.6", lw=0.5)
            ax.set_title(f"N = {n[c]:g}, gamma = {g[c]:g}, $\\hat K$ = 1")
            ax.set_xlabel(style.label("normalised wing angle q"))
        axes[0, 0].set_ylabel(style.label("torque / peak aero torque"))
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=5, fontsize=5.5)
        paths = save_figure(ctx, "weis_fogh_diagram", fig)
    data = xr.Dataset(
        {
            "closed_form": (("case", "torque", "q"), closed,
                            {"units": "1", "long_name": "torque / peak aero torque"}),
            "sim_angle": (("case", "sample"), ts["angle"], {"units": "1"}),
            "sim_velocity": (("case", "sample"), ts["velocity"], {"units": "1"}),
            **{f"sim_{k}": (("case", "sample"), v, {"units": "1"}) for k, v in sim.items()},
        },
        coords=dict(case=np.arange(len(n)), torque=list(names), q=q,
                    weis_fogh=("case", n), loss=("case", g)),
        attrs={"reduced_stiffness": 1.0, "model": "nondimensional parallel"},
    )
    return paths + [write_data(ctx, "weis_fogh_diagram", data)]


def parallel_efficiency(ctx):
    """Parallel dynamic efficiency at resonance against N for increasing gamma (paper
    Fig. structure_dyneff b): the closed form `1 / (1 + (3 pi / 8) gamma N)` with the engine's
    `NondimensionalParallel(N, 1, gamma)` points on it."""
    n_line = np.geomspace(0.3, 10.0, 200)
    losses = np.array(PARALLEL_LOSSES)
    n_pts = np.array(PARALLEL_ENGINE_N)
    res = ctx.step("parallel steady states at K_hat = 1", solve_points, ctx,
                   sw.NondimensionalParallel, weis_fogh=n_pts[None, :],
                   reduced_stiffness=1.0, loss=losses[:, None])
    closed = np.asarray(parallel_resonant_efficiency(n_line[None, :], losses[:, None]))
    with style.styled():
        fig, axes = style.figure(1, 1)
        ax = axes[0, 0]
        for j, loss in enumerate(losses):
            col = style.OKABE_ITO[j % 8]
            ax.plot(n_line, closed[j], color=col, label=f"gamma = {loss:g}")
            ax.plot(n_pts, res.efficiency[j], "o", mfc="none", color=col)
        ax.plot([], [], "ko", mfc="none", label="engine, $\\hat K$ = 1")
        ax.set_xscale("log")
        ax.set_xlabel(style.label("Weis-Fogh number N"))
        ax.set_ylabel(style.label("dynamic efficiency $\\eta$"))
        ax.set_title("parallel spring-wing at resonance")
        ax.legend(fontsize=5.5)
        paths = save_figure(ctx, "parallel_efficiency", fig)
    data = xr.Dataset(
        {
            "closed_form": (("loss", "n_line"), closed, {"units": "1"}),
            "engine_efficiency": (("loss", "weis_fogh"), res.efficiency, {"units": "1"}),
            "engine_closed_form": (("loss", "weis_fogh"),
                                   np.asarray(parallel_resonant_efficiency(n_pts[None, :],
                                                                           losses[:, None]))),
        },
        coords=dict(loss=losses, weis_fogh=n_pts, n_line=n_line),
    )
    return paths + [write_data(ctx, "parallel_efficiency", data)]


def _series_map(ctx):
    g = ctx.grids
    n, k = g.nondim_n, g.nondim_k
    losses = np.array(MAP_LOSSES)
    res = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n[None, :, None],
                       reduced_stiffness=k[None, None, :], loss=losses[:, None, None])
    return losses, n, k, res


def _resonance_curve(ctx):
    g = ctx.grids
    n, losses = g.curve_n, g.curve_losses
    kb = np.asarray(bennett_reduced_stiffness(n))
    res = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n[None, :],
                       reduced_stiffness=kb[None, :], loss=losses[:, None])
    return n, losses, kb, res


def series_efficiency_maps(ctx):
    """Series dynamic efficiency over `(N, K_hat)` for gamma = 0, 0.1, 0.2, 0.5 with Bennett's
    curve and the minimum-gradient curve (paper Fig. DynEff a); efficiency along the undamped
    resonance curve `K_hat = sqrt(1 + 4/N^2)` for gamma = 0 ... 0.5 against the parallel closed
    form (Fig. DynEff b), and their sum of squared differences against gamma (Fig. DynEff c)."""
    g = ctx.grids
    losses, n, k, res = ctx.step(f"series efficiency maps ({4 * n_size(g)} points)",
                                 _series_map, ctx)
    if ctx.quick:
        grad = None
        ctx.log("minimum-gradient curves: skipped in quick mode (a second-derivative search "
                "that takes minutes to compile)")
    else:
        grid = dict(loss=[x for x in MAP_LOSSES if x > 0],
                    weis_fogh=[float(x) for x in g.gradient_n])
        grad = ctx.step(f"minimum-gradient curves ({len(grid['loss']) * len(g.gradient_n)} "
                        "searches with exact second derivatives)", analysis_sweep, ctx,
                        "minimum_gradient", "series", "nondimensional", grid, 16)
    cn, closs, kb, curve = ctx.step(
        f"efficiency along Bennett's curve ({g.curve_n.size * g.curve_losses.size} points)",
        _resonance_curve, ctx)
    check_n = np.array(BENNETT_CHECK_N)
    check = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=check_n,
                         reduced_stiffness=np.asarray(bennett_reduced_stiffness(check_n)),
                         loss=0.0)
    par = np.asarray(parallel_resonant_efficiency(cn[None, :], closs[:, None]))
    ssd = np.nansum((curve.efficiency - par) ** 2, axis=1)
    with style.styled():
        fig = style.pyplot().figure(figsize=(style.PAGE_WIDTH, 0.62 * style.PAGE_WIDTH),
                                    constrained_layout=True)
        sub = fig.subfigures(2, 1, height_ratios=[1.0, 0.95])
        top = sub[0].subplots(1, 4, sharey=True)
        nline = np.linspace(n[0], n[-1], 200)
        for j, loss in enumerate(losses):
            ax = top[j]
            mesh = ax.pcolormesh(n, k, res.efficiency[j].T, shading="nearest",
                                 cmap=style.SEQUENTIAL, vmin=0, vmax=1, rasterized=True)
            z = res.efficiency[j].T
            if np.isfinite(z).sum() > 4:
                cs = ax.contour(n, k, z, levels=[0.5, 0.7, 0.8, 0.9, 0.95, 0.99], colors="w",
                                linewidths=0.4)
                ax.clabel(cs, fontsize=4.5, fmt="%.2g")
            ax.plot(nline, bennett_reduced_stiffness(nline), "k-", lw=1.0,
                    label="Bennett $\\sqrt{1+4/N^2}$")
            if grad is not None and loss in grad.loss.values:
                gk = grad.reduced_stiffness.sel(loss=loss)
                ax.plot(gk.weis_fogh.values, gk.values, "--", color=style.OKABE_ITO[4],
                        lw=1.0, label="min $|\\nabla\\eta|$")
            ax.set_ylim(k[0], k[-1])
            ax.set_title(f"gamma = {loss:g}")
            ax.set_xlabel(style.label("N"))
        top[0].set_ylabel(style.label("$\\hat K$"))
        top[-1].legend(fontsize=5, loc="upper right", frameon=True, framealpha=0.8)
        style.colorbar(sub[0], mesh, top.tolist(), "dynamic efficiency $\\eta$", "1",
                       shrink=0.9)
        bottom = sub[1].subplots(1, 2, width_ratios=[1.6, 1.0])
        ax = bottom[0]
        for j, loss in enumerate(closs):
            col = style.pyplot().get_cmap(style.SEQUENTIAL_ALT)(j / max(len(closs) - 1, 1))
            ax.plot(cn, curve.efficiency[j], color=col, lw=1.0)
            ax.plot(cn, par[j], "--", color=col, lw=0.7)
        ax.plot([], [], "k-", label="series (engine), on Bennett's curve")
        ax.plot([], [], "k--", lw=0.7, label="parallel closed form")
        ax.set_xscale("log")
        ax.set_xlabel(style.label("N"))
        ax.set_ylabel(style.label("dynamic efficiency $\\eta$"))
        ax.set_title(f"b) gamma = 0 (top) ... {closs[-1]:g} (bottom), "
                     f"steps of {closs[1] - closs[0]:g}")
        ax.legend(fontsize=5.5, loc="lower left")
        ax = bottom[1]
        ax.plot(closs, ssd, "o-", color=style.OKABE_ITO[0])
        ax.set_xlabel(style.label("loss factor gamma"))
        ax.set_ylabel(style.label("sum of squared differences"))
        ax.set_title("c) series vs parallel")
        paths = save_figure(ctx, "series_efficiency_maps", fig)
    data = xr.Dataset(
        {
            "efficiency": (("loss", "weis_fogh", "reduced_stiffness"), res.efficiency,
                           {"units": "1", "long_name": "series dynamic efficiency"}),
            "gain": (("loss", "weis_fogh", "reduced_stiffness"), res.gain, {"units": "1"}),
            "curve_efficiency": (("curve_loss", "curve_n"), curve.efficiency,
                                 {"units": "1", "long_name": "efficiency on Bennett's curve"}),
            "curve_reduced_stiffness": (("curve_n",), kb, {"units": "1"}),
            "curve_parallel": (("curve_loss", "curve_n"), par,
                               {"units": "1", "long_name": "parallel closed form"}),
            "curve_ssd": (("curve_loss",), ssd, {"units": "1"}),
            "check_efficiency": (("check_n",), check.efficiency,
                                 {"units": "1", "long_name": "gamma = 0, on Bennett's curve"}),
            "check_reduced_stiffness": (("check_n",),
                                        np.asarray(bennett_reduced_stiffness(check_n))),
        },
        coords=dict(loss=losses, weis_fogh=n, reduced_stiffness=k, curve_loss=closs,
                    curve_n=cn, check_n=check_n),
    )
    if grad is not None:
        data["gradient_reduced_stiffness"] = grad.reduced_stiffness.rename(
            loss="gradient_loss", weis_fogh="gradient_n")
        data["gradient_converged"] = grad.converged.rename(
            loss="gradient_loss", weis_fogh="gradient_n")
    return paths + [write_data(ctx, "series_efficiency_maps", data)]


def n_size(g):
    return g.nondim_n.size * g.nondim_k.size
