"""One plotting style for every figure of the package (the paper figures, `springwing plot`).

Readable at single-column width (3.4 in) and colour-blind safe: sequential maps `cividis`
(efficiency, gain) and `viridis`, qualitative lines in the Okabe-Ito palette, every axis and
colour bar labelled with its unit. Use `figure(...)` to make a figure and `save(...)` to write it;
nothing else sets rcParams.
"""

import contextlib
from pathlib import Path

COLUMN_WIDTH = 3.4
"""Single-column width of a two-column journal page (inches)."""

PAGE_WIDTH = 7.0
"""Full-page (two-column) width (inches)."""

OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
             "#000000")
"""The Okabe-Ito colour-blind-safe qualitative palette (blue first; yellow late: it is pale)."""

SEQUENTIAL = "cividis"
"""Sequential colour map for magnitudes (gain, efficiency): perceptually uniform, CVD-safe."""

SEQUENTIAL_ALT = "viridis"
"""Second sequential map, for a quantity shown beside a `SEQUENTIAL` one."""

LINESTYLES = ("-", "--", "-.", ":")

RC = {
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 6.5,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "lines.linewidth": 1.2,
    "lines.markersize": 3.5,
    "axes.linewidth": 0.6,
    "axes.prop_cycle": None,  # set in `rc()` (needs matplotlib's cycler)
    "legend.frameon": False,
    "figure.dpi": 100,
    "savefig.dpi": 200,
    "image.cmap": SEQUENTIAL,
    "pdf.fonttype": 42,
}


def rc():
    """The rcParams of the style (a dict for `matplotlib.rc_context`)."""
    from cycler import cycler

    params = dict(RC)
    params["axes.prop_cycle"] = cycler(color=list(OKABE_ITO))
    return params


def pyplot():
    """`matplotlib.pyplot` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def styled():
    """Context in which figures are drawn in the package style."""
    plt = pyplot()
    with plt.rc_context(rc()):
        yield plt


def figure(nrows=1, ncols=1, *, width=COLUMN_WIDTH, aspect=0.75, **kwargs):
    """`(fig, axes)` of `width` inches and height `aspect * width * nrows / ncols`
    (constrained layout). Call inside `styled()`."""
    plt = pyplot()
    height = aspect * width * nrows / ncols
    kwargs.setdefault("constrained_layout", True)
    kwargs.setdefault("squeeze", False)
    return plt.subplots(nrows, ncols, figsize=(width, height), **kwargs)


def label(name, unit=None):
    """An axis label `name (unit)`; a dimensionless quantity (`unit` None, "" or "1") has no
    unit in brackets and says so with "(-)"."""
    return f"{name} ({unit})" if unit not in (None, "", "1", "-") else f"{name} (-)"


def colorbar(fig, mappable, ax, name, unit=None, **kwargs):
    """A colour bar labelled `name (unit)`."""
    cb = fig.colorbar(mappable, ax=ax, **kwargs)
    cb.set_label(label(name, unit))
    cb.ax.tick_params(labelsize=6.5)
    return cb


def save(fig, path_stem):
    """Write `path_stem.png` and `path_stem.pdf`; close the figure. Returns the two paths."""
    plt = pyplot()
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    for p in paths:
        fig.savefig(p)
    plt.close(fig)
    return paths
