"""Heatmaps of 2-D slices of sweep results (matplotlib, Agg backend)."""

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
