"""Figures of sweep results (matplotlib, Agg backend): heatmaps of 2-D slices (`heatmap`) and
line plots of one variable against a dimension or another variable (`line_plot`).

Drawn in the package style (`springwing_jax.style`, as `springwing figures`): every axis, colour
bar and title says what it shows in the words of the quantity's own declaration (an
observable's description and unit, stored by the sweep; a parameter's, from the model), and a
heatmap of a dimensional series sweep over frequency shows the exact resonance (`resonance`) of
each row where the Dataset fixes every parameter of the system.
"""

import numpy as np

from . import style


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


def describe(ds, name):
    """`(description, unit)` of a data variable (its stored `long_name` and `units`) or of a
    parameter coordinate (the model's declaration of it; the unit as stored)."""
    from ._parameters import _DECLARED, FLOW

    attrs = ds[name].attrs
    unit = attrs.get("units", "")
    description = attrs.get("long_name")
    if description is None:
        declared = {**_DECLARED, **FLOW}.get(name)
        description = declared["description"] if declared else name.replace("_", " ")
    return description, unit


def axis_label(ds, name, width=48):
    """`description (unit)` of `name`, wrapped at `width` characters; "(-)" if dimensionless."""
    import textwrap

    description, unit = describe(ds, name)
    return "\n".join(textwrap.wrap(style.label(description, unit), width))


def _title(ds, var, chosen):
    description, _ = describe(ds, var)
    title = description[:1].upper() + description[1:]
    model, form = ds.attrs.get("model"), ds.attrs.get("form")
    about = f"{form} {model} model" if model and form else ""
    fixed = ", ".join(f"{k} = {v:g}" + (f" {u}" if (u := ds[k].attrs.get("units", ""))
                                         not in ("", "1") else "")
                      for k, v in chosen.items())
    second = "; ".join(part for part in (about, fixed) if part)
    return title + ("\n" + second if second else "")


def _parameter_values(ds, y, chosen):
    """The series dimensional system's parameters along `y` (arrays of its length), from the
    Dataset's dimensions (`y`, `chosen`) and scalar coordinates, or None if one is missing."""
    from ._parameters import parameter_names

    values = {}
    n = ds.sizes[y]
    for name in parameter_names("series", "dimensional"):
        if name == "frequency":
            continue
        if name == y:
            v = np.asarray(ds[y].values, dtype=float)
        elif name in chosen:
            v = np.full(n, float(ds[name].sel({name: chosen[name]}, method="nearest")))
        elif name in ds.coords and ds[name].ndim == 0:
            v = np.full(n, float(ds[name].values))
        else:
            return None
        values[name] = v
    return values


def exact_resonance(ds, x, y, chosen):
    """The resonant frequency (Hz) of each `y` row of a dimensional series Dataset plotted over
    `x = frequency`, from `resonance_jit` at the row's parameters; None where the data do not
    fix the system (another model or form, `x` not the frequency, a parameter missing) or it has
    no resonance (no drag or no stiffness). NaN where a search did not converge."""
    if not (ds.attrs.get("model") == "series" and ds.attrs.get("form") == "dimensional"
            and x == "frequency" and y in ds.dims):
        return None
    values = _parameter_values(ds, y, chosen)
    if values is None or np.any(values["drag"] <= 0) or np.any(values["stiffness"] <= 0):
        return None
    if any(k.startswith("flow_") for k in ds.coords):
        return None
    from ._resonance import resonance_jit
    from .models import SeriesSpringWing

    out = []
    for i in range(ds.sizes[y]):
        wing = SeriesSpringWing(
            inertia=values["inertia"][i], stiffness=values["stiffness"][i],
            drag=values["drag"][i], loss=values["loss"][i],
            motor_amplitude=float(np.deg2rad(values["motor_amplitude"][i])), frequency=1.0)
        r = resonance_jit(wing)
        out.append(float(r.resonant_frequency) if bool(r.converged) else np.nan)
    return np.asarray(out)


def heatmap(ds, var, x, y, out, *, sel=None, peak_line=None):
    """Draw `var` over (`x`, `y`) with contour lines and a colour bar; write PNG or PDF.

    For dimensional series results plotted over frequency, `peak_line` (default: on) overlays
    the resonant frequency of each row of `y`: the exact one (`resonance`) where the Dataset
    fixes every parameter of the system, else the sampled peak of the gain.
    """
    da, chosen = slice_2d(ds, var, x, y, sel)
    z = np.asarray(da.values, dtype=float)
    xs, ys = ds[x].values, ds[y].values
    with style.styled() as plt:
        fig, axes = style.figure(width=style.COLUMN_WIDTH * 1.45)
        ax = axes[0, 0]
        mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap=style.SEQUENTIAL)
        finite = np.isfinite(z)
        if finite.sum() > 4 and len(xs) > 1 and len(ys) > 1 and np.ptp(z[finite]) > 0:
            cs = ax.contour(xs, ys, np.where(finite, z, np.nan), levels=8, colors="white",
                            linewidths=0.5)
            ax.clabel(cs, fontsize=5.5, fmt="%.3g")
        style.colorbar(fig, mesh, ax, var, describe(ds, var)[1])
        if peak_line is None:
            peak_line = (ds.attrs.get("model") == "series"
                         and ds.attrs.get("form") == "dimensional"
                         and x == "frequency" and "gain" in ds)
        if peak_line:
            exact = exact_resonance(ds, x, y, chosen)
            if exact is not None:
                ax.plot(exact, ys, color=style.OKABE_ITO[1], ls="--",
                        label="resonance (exact)")
            else:
                gain, _ = slice_2d(ds, "gain", x, y, sel)
                g = np.asarray(gain.values, dtype=float)
                ok = np.isfinite(g).any(axis=1)
                peak = np.array([xs[np.nanargmax(row)] if good else np.nan
                                 for row, good in zip(g, ok)])
                ax.plot(peak, ys, ".-", color=style.OKABE_ITO[1], label="peak gain (sampled)")
            if len(xs) > 1:
                ax.set_xlim(xs.min(), xs.max())
            ax.legend(loc="upper right", frameon=True, framealpha=0.8)
        ax.set_xlabel(axis_label(ds, x))
        ax.set_ylabel(axis_label(ds, y))
        ax.set_title(_title(ds, var, chosen))
        fig.savefig(out)
        plt.close(fig)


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
    y, xs, _, legend, chosen = slice_lines(ds, var, x, sel)
    with style.styled() as plt:
        fig, axes = style.figure(width=style.COLUMN_WIDTH * 1.45)
        ax = axes[0, 0]
        if legend is None:
            ax.plot(np.asarray(xs.values, float), np.asarray(y.values, float), ".-")
        else:
            units = ds[legend].attrs.get("units", "")
            units = "" if units in ("", "1") else f" {units}"
            for i, value in enumerate(y[legend].values):
                dashes = style.LINESTYLES[(i // len(style.OKABE_ITO)) % len(style.LINESTYLES)]
                ax.plot(np.asarray(xs.values[i], float), np.asarray(y.values[i], float),
                        marker=".", ls=dashes, label=f"{legend} = {float(value):g}{units}")
            ax.legend()
        ax.set_xlabel(axis_label(ds, x))
        ax.set_ylabel(axis_label(ds, var))
        if x in ds.dims and ds[x].size > 2 and np.all(ds[x].values > 0):
            v = np.asarray(ds[x].values, float)
            if (np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0]), rtol=1e-6)
                    and v[-1] / v[0] > 5):
                ax.set_xscale("log")  # a geomspace axis
        ax.set_title(_title(ds, var, chosen))
        ax.grid(alpha=0.3)
        fig.savefig(out)
        plt.close(fig)


def is_branch(ds):
    """Whether `ds` is a continued branch (`springwing continue`, `Branch.to_dataset`)."""
    return "arclength" in ds.dims and "parameter" in ds.attrs


def branch_plot(ds, out, var=None):
    """The response curve of a branch: `var` (the gain, or the wing amplitude of a parallel
    system) against the continued parameter, stable orbits solid, unstable dashed, folds
    marked, and the linear spring's curve (where the file has it) thin for comparison."""
    name = ds.attrs["parameter"]
    if var is None:
        var = "gain" if np.isfinite(np.asarray(ds["gain"].values, float)).any() else (
            "wing_amplitude")
    if var not in ds.data_vars or "arclength" not in ds[var].dims:
        raise PlotError(f"--var {var}: not a variable of the branch")
    x, y = np.asarray(ds[name].values, float), np.asarray(ds[var].values, float)
    stable = np.asarray(ds["stable"].values, bool)
    with style.styled() as plt:
        fig, axes = style.figure(width=style.COLUMN_WIDTH * 1.45)
        ax = axes[0, 0]
        if f"linear_{var}" in ds:
            ax.plot(ds["linear_value"].values, ds[f"linear_{var}"].values, lw=0.8,
                    color=style.OKABE_ITO[2], label="linear spring")
        # One line per run of equal stability, each sharing its end point with the next.
        runs = np.split(np.arange(len(x)), np.nonzero(np.diff(stable.astype(int)))[0] + 1)
        drawn = set()
        for run in runs:
            ok = bool(stable[run[0]])
            idx = np.concatenate([run, [run[-1] + 1]]) if run[-1] + 1 < len(x) else run
            label = ("stable" if ok else "unstable") if ok not in drawn else None
            drawn.add(ok)
            ax.plot(x[idx], y[idx], ls="-" if ok else "--", color=style.OKABE_ITO[0],
                    label=label)
        folds = np.asarray(ds.attrs.get(f"fold_{name}", []), float).reshape(-1)
        if folds.size and var == "gain":
            ax.plot(folds, np.asarray(ds.attrs["fold_gain"], float).reshape(-1), "o",
                    color=style.OKABE_ITO[1], label="fold")
        elif folds.size:
            for f in folds:
                ax.axvline(f, color=style.OKABE_ITO[1], lw=0.6, ls=":")
        ax.set_xlabel(axis_label(ds, name))
        ax.set_ylabel(axis_label(ds, var))
        ax.legend()
        ax.grid(alpha=0.3)
        fig.savefig(out)
        plt.close(fig)
