"""The Weis-Fogh numbers of the flyers the paper names and the quality factor each would have
(Lynch et al. 2021, Fig. N_values and the discussion of `Q = c1 N + c2`): by the engine's own
fit of Q against N (the `quality_factor` figure) and by the paper's fit."""

import numpy as np
import xarray as xr

from .. import style
from ..closed_forms import quality_factor_fit
from ._common import MAP_LOSS, save_figure, write_data
from ._stats import linear_fit
from .experiment import resonance_table

FLYERS = {"fruit_fly": 1.0, "hawkmoth": 3.6, "bumblebee": 3.1}
"""Weis-Fogh numbers the paper quotes from Weis-Fogh (1973); the fruit fly's is `N <= 1`,
taken at its bound."""
BAND = (1.0, 10.0)
"""The range of N of observed flyers and robots."""


def engine_fits(res):
    """`linear_fit` of Q against N per loss factor of a resonance table."""
    return {float(loss): linear_fit(res.weis_fogh.sel(loss=loss).values,
                                    res.quality_factor.sel(loss=loss).values)
            for loss in res.loss.values}


def insects(ctx):
    """N of the fruit fly, hawkmoth and bumblebee and the [1, 10] band of flyers and robots,
    with the Q each would have by the engine's fits and by the paper's."""
    fits = engine_fits(resonance_table(ctx))
    names = list(FLYERS)
    n = np.array([FLYERS[k] for k in names])
    losses = np.array(sorted(fits))
    q_engine = np.array([[fits[g]["slope"] * x + fits[g]["intercept"] for x in n]
                         for g in losses])
    q_paper = np.asarray(quality_factor_fit(n))
    n_line = np.linspace(0.5, 12, 100)
    with style.styled():
        fig, axes = style.figure(1, 1)
        ax = axes[0, 0]
        ax.axvspan(*BAND, color="0.9", lw=0, label="flyers and robots")
        for j, g in enumerate(losses):
            f = fits[g]
            ax.plot(n_line, f["slope"] * n_line + f["intercept"], color=style.OKABE_ITO[j],
                    label=f"engine fit, gamma = {g:g}")
        ax.plot(n_line, quality_factor_fit(n_line), "k--", label="paper: 0.18 N + 1.11")
        for i, name in enumerate(names):
            ax.plot(n[i], q_paper[i], "kD", ms=3)
            j0 = list(losses).index(MAP_LOSS) if MAP_LOSS in losses else 0
            ax.plot(n[i], q_engine[j0, i], "o", color=style.OKABE_ITO[j0], ms=3)
            ax.annotate(name.replace("_", " "), (n[i], q_paper[i]), fontsize=5.5,
                        xytext=(3, -8 if name == "bumblebee" else 4),
                        textcoords="offset points")
        ax.set_xlabel(style.label("Weis-Fogh number N"))
        ax.set_ylabel(style.label("quality factor Q"))
        ax.legend(fontsize=5.5, loc="upper left")
        paths = save_figure(ctx, "insects", fig)
    data = xr.Dataset(
        {
            "weis_fogh": (("flyer",), n, {"units": "1"}),
            "q_engine": (("loss", "flyer"), q_engine, {"units": "1"}),
            "q_paper": (("flyer",), q_paper, {"units": "1"}),
        },
        coords=dict(flyer=names, loss=losses),
        attrs={"band_low": BAND[0], "band_high": BAND[1]},
    )
    return paths + [write_data(ctx, "insects", data)]
