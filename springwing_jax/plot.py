"""Figures of sweep results (matplotlib, Agg backend): heatmaps of 2-D slices (`heatmap`) and
line plots of one variable against a dimension or another variable (`line_plot`)."""

import numpy as np


class PlotError(ValueError):
    """A bad plot request; the message names the option."""


def _parse_sel(ds, sel):
    out = {}
    for item in sel or ():
        if "=" not in item:
            raise PlotError(f"--sel {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        if key not in ds.dims:
            raise PlotError(f"--sel {key}: not a dimension (dimensions: {', '.join(ds.dims)})")
        try:
            out[key] = float(value)
        except ValueError:
            raise PlotError(f"--sel {key}: {value!r} is not a number") from None
    return out


def slice_2d(ds, var, x, y, sel=None):
    """The 2-D slice `var(y, x)` of a sweep Dataset, other dims fixed by `sel` (nearest)."""
    if var not in ds.data_vars:
        raise PlotError(f"--var {var}: not in the results (have {', '.join(ds.data_vars)})")
    for opt, dim in (("--x", x), ("--y", y)):
        if dim not in ds.dims:
            raise PlotError(f"{opt} {dim}: not a dimension (dimensions: {', '.join(ds.dims)})")
    if x == y:
        raise PlotError("--x and --y must differ")
    chosen = _parse_sel(ds, sel)
    for opt, dim in (("--x", x), ("--y", y)):
        if dim in chosen:
            raise PlotError(f"--sel {dim}: is the {opt} axis; it cannot also be fixed")
    others = [d for d in ds[var].dims if d not in (x, y)]
    for d in others:
        if d not in chosen:
            if ds.sizes[d] == 1:
                chosen[d] = float(ds[d].values[0])
            else:
                raise PlotError(f"--sel {d}=VALUE is needed: {d} has {ds.sizes[d]} values")
    da = ds[var].sel(chosen, method="nearest") if chosen else ds[var]
    return da.transpose(y, x), chosen


def heatmap(ds, var, x, y, out, *, sel=None, peak_line=None):
    """Draw `var` over (`x`, `y`) with contour lines and a colour bar; write PNG or PDF.

    For series dimensional results plotted over frequency, `peak_line` (default: on) overlays
    the sampled peak-gain frequency per value of `y`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    da, chosen = slice_2d(ds, var, x, y, sel)
    z = np.asarray(da.values, dtype=float)
    xs, ys = ds[x].values, ds[y].values
    fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
    finite = np.isfinite(z)
    if finite.sum() > 4 and len(xs) > 1 and len(ys) > 1 and np.ptp(z[finite]) > 0:
        cs = ax.contour(xs, ys, np.where(finite, z, np.nan), levels=8, colors="white",
                        linewidths=0.7)
        ax.clabel(cs, fontsize=7, fmt="%.3g")
    units = da.attrs.get("units", "")
    fig.colorbar(mesh, ax=ax, label=f"{var} ({units})" if units not in ("", "1") else var)
    if peak_line is None:
        peak_line = (ds.attrs.get("model") == "series" and ds.attrs.get("form") == "dimensional"
                     and x == "frequency" and "gain" in ds)
    if peak_line:
        gain, _ = slice_2d(ds, "gain", x, y, sel)
        g = np.asarray(gain.values, dtype=float)
        ok = np.isfinite(g).any(axis=1)
        peak = np.array([xs[np.nanargmax(row)] if good else np.nan for row, good in zip(g, ok)])
        ax.plot(peak, ys, "r.-", lw=1.2, label="peak gain (sampled)")
        ax.legend(loc="upper right", fontsize=8)

    def label(dim):
        u = ds[dim].attrs.get("units", "")
        return f"{dim} ({u})" if u not in ("", "1") else dim

    ax.set_xlabel(label(x))
    ax.set_ylabel(label(y))
    title = f"{ds.attrs.get('form', '')} {ds.attrs.get('model', '')}: {var}".strip()
    if chosen:
        title += "  [" + ", ".join(f"{k}={v:g}" for k, v in chosen.items()) + "]"
    ax.set_title(title, fontsize=10)
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _label(ds, name):
    u = ds[name].attrs.get("units", "")
    return f"{name} ({u})" if u not in ("", "1") else name


def slice_lines(ds, var, x, sel=None):
    """The data of a line plot of `var` against `x`: `(y, xs, along, legend, chosen)`.

    `x` is a dimension or a data variable. The other dimensions are fixed by `sel` (nearest)
    or, when they have one value, by that value. The line runs along `x` when it is a dimension,
    else along the first remaining dimension of `var`; at most one dimension is left over, and
    each of its values is one line. `y` and `xs` are DataArrays over `(legend, along)` (or
    `(along,)`), `legend` that dimension's name or None.
    """
    if var not in ds.data_vars:
        raise PlotError(f"--var {var}: not in the results (have {', '.join(ds.data_vars)})")
    if x not in ds.dims and x not in ds.data_vars:
        raise PlotError(f"--x {x}: neither a dimension nor a variable (dimensions: "
                        f"{', '.join(ds.dims)})")
    if x == var:
        raise PlotError("--x and --var must differ")
    chosen = _parse_sel(ds, sel)
    if x in chosen:
        raise PlotError(f"--sel {x}: is the --x axis; it cannot also be fixed")
    dims = list(ds[var].dims) + [d for d in ds[x].dims if d not in ds[var].dims]
    free = []
    for d in dims:
        if d in chosen or d == x:
            continue
        if ds.sizes[d] == 1:
            chosen[d] = float(ds[d].values[0])
        else:
            free.append(d)
    y, xs = ds[var], ds[x]
    if chosen:
        y = y.sel({k: v for k, v in chosen.items() if k in y.dims}, method="nearest")
        xs = xs.sel({k: v for k, v in chosen.items() if k in xs.dims}, method="nearest")
    along = x if x in ds.dims else (free.pop(0) if free else None)
    if along is None:
        raise PlotError(f"--x {x}: has a single value here; nothing to draw a line along")
    if len(free) > 1:
        raise PlotError(f"--sel: too many dimensions left for a line plot ({', '.join(free)}); "
                        f"fix all but one with --sel KEY=VALUE")
    legend = free[0] if free else None
    order = (legend, along) if legend else (along,)
    y, xs = (a.broadcast_like(y).broadcast_like(xs) for a in (y, xs))
    return y.transpose(*order), xs.transpose(*order), along, legend, chosen


def line_plot(ds, var, x, out, *, sel=None):
    """Draw `var` against `x` (a dimension or a data variable), one line per value of the
    remaining dimension (at most one; others fixed with `sel`); write PNG or PDF."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y, xs, _, legend, chosen = slice_lines(ds, var, x, sel)
    fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
    if legend is None:
        ax.plot(np.asarray(xs.values, float), np.asarray(y.values, float), ".-", lw=1.2)
    else:
        units = ds[legend].attrs.get("units", "")
        units = "" if units in ("", "1") else f" {units}"
        for i, value in enumerate(y[legend].values):
            ax.plot(np.asarray(xs.values[i], float), np.asarray(y.values[i], float), ".-",
                    lw=1.2, label=f"{legend} = {float(value):g}{units}")
        ax.legend(fontsize=8)
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, var))
    if x in ds.dims and ds[x].size > 2 and np.all(ds[x].values > 0):
        v = np.asarray(ds[x].values, float)
        if np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0]), rtol=1e-6) and v[-1] / v[0] > 5:
            ax.set_xscale("log")  # a geomspace axis
    title = f"{ds.attrs.get('form', '')} {ds.attrs.get('model', '')}: {var}".strip()
    if chosen:
        title += "  [" + ", ".join(f"{k}={v:g}" for k, v in chosen.items()) + "]"
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.savefig(out, dpi=130)
    plt.close(fig)
