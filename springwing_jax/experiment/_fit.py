"""A rig's parameters fitted to its measured frequency response, with honest intervals.

Weighted nonlinear least squares of the model's exact steady-state first harmonic at each
trial's drive against the measured one (`MeasuredResponse`): for trial `i` the two residuals

    (ln |H_i(p)| - ln |H_i|) / s_ln,i,    wrap(psi_i(p) - psi_i) / s_psi,i,

`H` the complex response (gain and phase; docs/model.md §4.1), `s_ln = s_|H| / |H|` and `s_psi`
the trial's own standard errors, so that the residuals are in units of the noise and the
covariance of the estimate is absolute. The model's response is `solve_point` (its steady state
by shooting, derivatives by the implicit function theorem at the orbit; docs/model.md §5.6),
every trial in one `vmap`. The free parameters are fitted in logarithms `u = ln(p / p_0)` from
their starting values `p_0` (so they stay positive) by optimistix's Levenberg-Marquardt, its
Jacobian by forward mode (few parameters, many residuals).

Statistics at the optimum, from the weighted Jacobian `J` (in `u`):

- covariance `s^2 (J^T J)^{-1}`; `s = 1` when the misfit is what the noise explains and
  `s = sqrt(chi2 / dof)` when it is more: when `chi2` is above the 95th percentile of the
  chi-square distribution of `dof` degrees of freedom (a model term missing, a systematic error
  of the analysis), and always for records without standard errors. Intervals are then
  widened by `s`, and quantiles are Student's t of `dof`, not normal;
- 95% intervals in `u`, mapped back (`p exp(+-q s_u)`: positive, asymmetric); `stderr` is the
  delta method's `p s_u`;
- identifiability: from the singular values `sigma_j` of `J` (columns scaled to relative
  changes of each parameter). A direction `v_j` along which the data bound `u` no better than
  a factor `e` (`s / sigma_j > 1`) or that is numerically null (`sigma_j < 1e-8 sigma_max`) is
  not determined; the parameters with a component `|v_ij| >= 0.25` on it are named in a
  warning and get no interval (their `stderr` and `ci95` are NaN);
- `aic = chi2 + 2 k`, `bic = chi2 + k ln m` (`m` residuals, `k` free parameters; the constant
  of the Gaussian likelihood, the same for every fit of one set of records, left out), or
  `m ln(chi2 / m) + ...` for records without standard errors;
- model choice: each free parameter that may be zero (drag, loss, a friction) is dropped in turn,
  that is fixed at zero, and the records refitted: `ModelComparison` holds both fits' `aic`,
  `bic` and the F-test of the nested models. The data support the term when both criteria
  are lower with it.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._parameters import DRIVES, model_class, system_parameters
from .._point import solve_point
from .._steady import SolverConfig
from ..models._base import parameters
from ._response import FitError, MeasuredResponse

FIT_CONFIG = SolverConfig(refinements=0)
"""The engine's settings of a fit: the floor resolution alone. The forward-mode Jacobian of the
refined solve compiles for about a minute and takes up to 10 GB; at the floor the fit compiles
in seconds. Each point's `error_estimate` is still computed, and a fit warns when one is above
`accuracy` at the optimum (then pass a `SolverConfig` with more `steps`)."""

WELL_DETERMINED = 0.05
"""A parameter is well determined when its relative standard error is at most this."""

STRONG_CORRELATION = 0.9
"""A pair of free parameters is strongly correlated when `|correlation|` is at least this."""

_UNDETERMINED_STDERR = 1.0  # a direction bounded no better than a factor e
_NULL = 1e-8  # relative singular value of a numerically null direction
_COMPONENT = 0.25  # a parameter takes part in a direction with at least this component
_MISFIT_LEVEL = 0.95  # chi2 above this quantile of its distribution widens the intervals


class FitStatus(eqx.Enumeration):
    """Outcome of a fit; each item's text says what happened."""

    converged = "converged"
    not_converged = ("the Levenberg-Marquardt iteration did not converge within max_steps "
                     "(a better starting value, or larger max_steps)")
    non_finite = ("the model could not be solved at some trials during the fit (a starting "
                  "value far from the rig's?)")


class ParameterEstimate(eqx.Module):
    """One model parameter of a fit: `estimate` (for a fixed one, its value), `stderr`, `ci95`
    `(low, high)` (NaN for a fixed or undetermined one), `initial` and `free`; `determined`
    is False for a free parameter the data cannot determine (see `FitResult.warnings`)."""

    estimate: float
    stderr: float
    ci95: tuple
    initial: float
    free: bool
    determined: bool = True


class ModelComparison(eqx.Module):
    """The fit with one free parameter dropped (`without`, fixed at zero) against the full one.

    `chi2`, `dof`, `aic`, `bic` of the fit without it; `delta_aic` and `delta_bic` are those of
    the fit without it minus the full fit's (positive: the parameter improves the criterion);
    `f_statistic` and `p_value` of the F-test of the nested fits; `supported` when both
    criteria are lower with the parameter; `converged` of the refit.
    """

    without: str
    chi2: float
    dof: int
    aic: float
    bic: float
    delta_aic: float
    delta_bic: float
    f_statistic: float
    p_value: float
    supported: bool
    converged: bool


class FitResult(eqx.Module):
    """A fit of a model's parameters to a measured response.

    **Fields:**

    - `model`: `"series"` or `"parallel"`; `parameters`: `{name: ParameterEstimate}` for every
      parameter of the rig (the model's parameters but the drive), in the model's order;
      `free`: the names fitted.
    - `correlation`: the correlation matrix of the free parameters (rows as `free`; the same for
      their logarithms, a diagonal rescaling); NaN in the rows of undetermined ones.
    - `chi2`, `dof`, `reduced_chi2`: the misfit (in units of the noise where `weighted`);
      `misfit_p_value`: the chance that the noise alone gives a `chi2` at least this large.
    - `interval_scale`: the factor the intervals were widened by (1 when the noise explains the
      misfit), `widened` whether it is above 1.
    - `residual_rms`: `{"gain": ..., "phase": ...}`, root-mean-square of `ln |H|` (relative
      gain) and phase (rad) misfits; `normalised_rms`, the same in units of the noise.
    - `n_trials`, `converged`, `status` (a `FitStatus`), `iterations`, `aic`, `bic`.
    - `singular_values` of the weighted Jacobian in log-parameters; `condition`.
    - `warnings`: sentences about undetermined parameters, widened intervals, the engine's
      accuracy; `comparisons`: a `ModelComparison` per dropped parameter.
    - `fitted_magnitude`, `fitted_phase`: the model's response at each trial's drive;
      `response`: the `MeasuredResponse` fitted; `weighted`; `error_estimate`: the engine's
      largest error estimate at the optimum.
    """

    model: str
    parameters: dict
    free: tuple
    correlation: np.ndarray
    chi2: float
    dof: int
    reduced_chi2: float
    misfit_p_value: float
    interval_scale: float
    widened: bool
    residual_rms: dict
    normalised_rms: dict
    n_trials: int
    converged: bool
    status: str
    iterations: int
    aic: float
    bic: float
    singular_values: np.ndarray
    condition: float
    warnings: tuple
    comparisons: tuple
    fitted_magnitude: np.ndarray
    fitted_phase: np.ndarray
    response: MeasuredResponse
    weighted: bool
    error_estimate: float

    def system(self):
        """`{name: value}` of the fitted rig (estimates of the free, values of the fixed)."""
        return {name: p.estimate for name, p in self.parameters.items()}


class _Data(eqx.Module):
    """The arrays of a fit, padded to a power-of-two number of trials (weight 0)."""

    initial: jax.Array
    free: jax.Array
    amplitude: jax.Array
    frequency: jax.Array
    log_magnitude: jax.Array
    phase: jax.Array
    log_stderr: jax.Array
    phase_stderr: jax.Array
    weight: jax.Array


def _pad(x, size):
    x = np.asarray(x, dtype=np.float64)
    return jnp.asarray(np.concatenate([x, np.full(size - len(x), x[0])]))


def _data(response, names, initial, free):
    n = response.n_trials
    size = max(8, 1 << (n - 1).bit_length())
    if response.weighted:
        log_se = response.magnitude_stderr / response.magnitude
        phase_se = response.phase_stderr
    else:
        log_se = phase_se = np.ones(n)
    return _Data(
        initial=jnp.asarray([initial[k] for k in names], dtype=jnp.float64),
        free=jnp.asarray([k in free for k in names]),
        amplitude=_pad(response.amplitude, size), frequency=_pad(response.frequency, size),
        log_magnitude=_pad(np.log(response.magnitude), size), phase=_pad(response.phase, size),
        log_stderr=_pad(log_se, size), phase_stderr=_pad(phase_se, size),
        weight=jnp.asarray(np.r_[np.ones(n), np.zeros(size - n)]),
    )


def _wrap(x):
    return x - 2 * jnp.pi * jnp.round(x / (2 * jnp.pi))


class _Problem(eqx.Module):
    """The residual function of one model, parameter list and solver configuration."""

    model: str = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    config: SolverConfig = eqx.field(static=True)

    def points(self, u, data):
        values = data.initial * jnp.exp(jnp.where(data.free, u, 0.0))
        system = dict(zip(self.names, values))
        cls = model_class(self.model, "dimensional")
        drive_name = DRIVES[self.model][0]

        def one(amplitude, frequency):
            model = cls(**system, **{drive_name: amplitude, "frequency": frequency})
            return solve_point(model, self.config)

        return jax.vmap(one)(data.amplitude, data.frequency)

    def residuals(self, u, data):
        """`(residuals, (log magnitude, phase, error estimate, converged))` at `u`."""
        r = self.points(u, data)
        log_mag = jnp.log(r.wing_amplitude / data.amplitude)
        ok = r.converged | (data.weight == 0)
        res = jnp.concatenate([(log_mag - data.log_magnitude) / data.log_stderr,
                               _wrap(r.phase - data.phase) / data.phase_stderr])
        weight = jnp.concatenate([data.weight, data.weight])
        # a trial the engine cannot solve rejects the step that led there; padding is zero
        res = jnp.where(weight == 0, 0.0, jnp.where(jnp.isfinite(res), res, 1e6))
        return res, (log_mag, r.phase, r.error_estimate, ok)


@eqx.filter_jit
def _solve(problem, data, u0, rtol, atol, max_steps):
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    sol = optx.least_squares(problem.residuals, solver, u0, args=data, has_aux=True,
                             max_steps=max_steps, throw=False)
    # the residuals and the Jacobian at the accepted point, as the solver's last linearisation
    # holds them: no second trace of the model's Jacobian to compile
    info = sol.state.f_info
    return (sol.value, info.residual, info.jac.as_matrix(), sol.aux,
            sol.result == optx.RESULTS.successful, sol.stats["num_steps"])


def declared_defaults(model):
    """`{name: default}` of the rig parameters the model gives a default (a term the rig may
    lack, such as a friction): a fit leaves them at it unless they are fixed or freed."""
    cls = model_class(model, "dimensional")
    return {f.name: f.default for f in dataclasses.fields(cls)
            if f.name in system_parameters(model) and f.default is not dataclasses.MISSING}


def _check_request(model, names, fixed, initial):
    for kind, values in (("fixed", fixed), ("initial", initial)):
        for k in values:
            if k not in names:
                close = [n for n in names if n.startswith(k[:3])]
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise FitError(f"unknown parameter {k!r} of the {model} model{hint}; its "
                               f"parameters are {', '.join(names)}")
    both = [k for k in initial if k in fixed]
    if both:
        raise FitError(f"{both[0]} is both fixed and free")
    if not initial:
        raise FitError("no free parameter")
    missing = [k for k in names if k not in fixed and k not in initial
               and k not in declared_defaults(model)]
    if missing:
        raise FitError(f"{missing[0]} is neither fixed nor free (give its value)")
    declared = parameters(model_class(model, "dimensional"))
    for k, v in {**fixed, **initial}.items():
        v = float(v)
        if not math.isfinite(v):
            raise FitError(f"{k} must be finite, got {v}")
        if k in initial and not v > 0:
            raise FitError(f"the starting value of the free {k} must be positive (the fit is in "
                           f"its logarithm), got {v:g}")
        if not declared[k]["nonnegative"] and not v > 0:
            raise FitError(f"{k} must be positive, got {v:g}")
        if v < 0:
            raise FitError(f"{k} must be non-negative, got {v:g}")


def _p(p):
    return "< 1e-16" if p < 1e-16 else f"= {p:.2g}"


def _quantile(dof, widened):
    from scipy import stats

    return float(stats.t.ppf(0.975, dof)) if widened else float(stats.norm.ppf(0.975))


def _criteria(chi2, m, k, weighted):
    if weighted:
        return chi2 + 2 * k, chi2 + k * math.log(m)
    base = m * math.log(max(chi2, np.finfo(float).tiny) / m)
    return base + 2 * k, base + k * math.log(m)


def _run(problem, data, free_idx, rtol, atol, max_steps):
    u0 = jnp.zeros(len(problem.names), dtype=jnp.float64)
    # the tolerances traced: one compiled program serves them all
    u, res, jac, aux, ok, steps = jax.device_get(
        _solve(problem, data, u0, jnp.asarray(rtol, dtype=jnp.float64),
               jnp.asarray(atol, dtype=jnp.float64), max_steps))
    return dict(u=np.asarray(u), res=np.asarray(res), jac=np.asarray(jac)[:, free_idx],
                log_mag=np.asarray(aux[0]), phase=np.asarray(aux[1]),
                error=np.asarray(aux[2]), solved=bool(np.all(aux[3])), ok=bool(ok),
                steps=int(steps))


def fit(response: MeasuredResponse, fixed: dict, initial: dict, *,
        config: SolverConfig = FIT_CONFIG, compare_without=None, max_steps: int = 100,
        rtol: float = 1e-8, atol: float = 1e-4, throw: bool = True) -> FitResult:
    """Fit a rig's free parameters to its measured response.

    **Arguments:**

    - `response`: the `MeasuredResponse` (`measured_response` of an analysed experiment).
    - `fixed`: `{name: value}` of the parameters held fixed (SI units).
    - `initial`: `{name: value}` of the free parameters' starting values (positive). Together
      the two name every parameter of the rig once (`system_parameters`), e.g. `inertia`,
      `stiffness`, `drag`, `loss`; one the model declares with a default (a term the rig may
      lack) may be left out and keeps its default.
    - `config`: the engine's `SolverConfig` (default `FIT_CONFIG`, the floor resolution).
    - `compare_without`: the free parameters to drop in turn (fixed at zero) for the model
      comparison; default every free one that may be zero; `()` for none.
    - `max_steps`, `rtol`, `atol`: of the Levenberg-Marquardt iteration, which stops when a step
      changes every `ln p` and every residual by less than `atol + rtol |value|` (residuals are
      in units of the noise: a change of `1e-4` of it moves no estimate; the engine's own
      round-off is about `1e-7` of it, so a much smaller `atol` only adds rejected steps).
    - `throw`: raise `FitError` with the `FitStatus` message when the fit does not converge,
      instead of returning it with `converged = False`.

    **Returns:** a `FitResult`. Raises `FitError` for an unknown or misspelled parameter, one
    both fixed and free, one missing, a non-positive starting value.
    """
    if not isinstance(response, MeasuredResponse):
        raise TypeError("fit needs a MeasuredResponse (measured_response of a Dataset)")
    model = response.model
    names = system_parameters(model)
    fixed = {k: float(v) for k, v in fixed.items() if v is not None}
    initial = {k: float(v) for k, v in initial.items()}
    _check_request(model, names, fixed, initial)
    declared = parameters(model_class(model, "dimensional"))
    free = tuple(k for k in names if k in initial)
    if compare_without is None:
        compare_without = tuple(k for k in free if declared[k]["nonnegative"])
    for k in compare_without:
        if k not in free:
            raise FitError(f"compare without {k!r}: not a free parameter")
        if not declared[k]["nonnegative"]:
            raise FitError(f"compare without {k!r}: {k} cannot be zero")
    if 2 * response.n_trials <= len(free):
        raise FitError(f"{len(free)} free parameters need more than {len(free) / 2:g} trials "
                       "(each gives a gain and a phase)")
    start = {**declared_defaults(model), **fixed, **initial}
    # A term the rig may lack and the request leaves at its default `None` (a friction) is
    # absent from the model: not a parameter of this fit.
    names = tuple(k for k in names if start[k] is not None)
    start = {k: start[k] for k in names}
    problem = _Problem(model, names, config)
    free_idx = [names.index(k) for k in free]
    run = _run(problem, _data(response, names, start, free), free_idx, rtol, atol, max_steps)
    status = (FitStatus.converged if run["ok"] and run["solved"] else
              FitStatus.non_finite if not run["solved"] else FitStatus.not_converged)
    converged = bool(status == FitStatus.converged)
    if throw and not converged:
        raise FitError(f"the fit did not converge: {_message(status)}")
    n = response.n_trials
    m, k = 2 * n, len(free)
    res = run["res"][np.r_[0:n, len(run["res"]) // 2:len(run["res"]) // 2 + n]]
    jac = run["jac"][np.r_[0:n, len(run["res"]) // 2:len(run["res"]) // 2 + n]]
    chi2 = float(res @ res)
    dof = m - k
    warnings = []
    from scipy import stats

    weighted = response.weighted
    p_misfit = float(stats.chi2.sf(chi2, dof)) if weighted else math.nan
    widened = (not weighted) or p_misfit < 1 - _MISFIT_LEVEL
    scale = math.sqrt(chi2 / dof) if widened else 1.0
    if weighted and widened:
        warnings.append(f"the misfit is larger than the measurement noise explains (reduced "
                        f"chi-square {chi2 / dof:.3g}, p {_p(p_misfit)}): a model term missing "
                        f"or a systematic error in the records; intervals widened by "
                        f"sqrt(chi2/dof) = {scale:.3g}")
    if not weighted:
        warnings.append("the records carry no standard errors: every trial weighed alike, "
                        "intervals from the residual scatter")
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    smax = sv[0] if sv.size else 0.0
    null = (sv < _NULL * smax) | (scale / np.where(sv > 0, sv, np.finfo(float).tiny)
                                  > _UNDETERMINED_STDERR)
    undetermined = sorted({free[i] for j in np.flatnonzero(null)
                           for i in np.flatnonzero(np.abs(vt[j]) >= _COMPONENT)},
                          key=free.index)
    for j in np.flatnonzero(null):
        involved = [free[i] for i in np.flatnonzero(np.abs(vt[j]) >= _COMPONENT)]
        combo = " + ".join(f"{vt[j, i]:+.2f} ln {free[i]}"
                           for i in np.flatnonzero(np.abs(vt[j]) >= _COMPONENT))
        warnings.append(
            f"{', '.join(involved)} {'is' if len(involved) == 1 else 'are'} not determined by "
            f"these records: the combination {combo} is free (singular value {sv[j]:.3g} of "
            f"the weighted Jacobian, condition {smax / max(sv[j], 1e-300):.3g}); fix "
            f"{'it' if len(involved) == 1 else 'one of them'} or add trials that separate them")
    keep = ~null
    inv = (vt[keep].T / sv[keep] ** 2) @ vt[keep]
    cov_u = scale**2 * inv
    sd_u = np.sqrt(np.diag(cov_u))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_u / np.outer(sd_u, sd_u)
    q = _quantile(dof, widened)
    estimate = start.copy()
    for i, name in zip(free_idx, free):
        estimate[name] = start[name] * math.exp(run["u"][i])
    out = {}
    for name in names:
        if name in free:
            j = free.index(name)
            ok = name not in undetermined
            p, s = estimate[name], sd_u[j]
            out[name] = ParameterEstimate(
                p, p * s if ok else math.nan,
                (p * math.exp(-q * s), p * math.exp(q * s)) if ok else (math.nan, math.nan),
                start[name], True, ok)
        else:
            out[name] = ParameterEstimate(start[name], math.nan, (math.nan, math.nan),
                                          start[name], False)
    for j, name in enumerate(free):
        if name in undetermined:
            corr[j, :] = corr[:, j] = math.nan
    err = float(np.nanmax(run["error"][:n]))
    if err > config.accuracy:
        warnings.append(f"the engine's error estimate at the optimum is {err:.2g}, above its "
                        f"accuracy {config.accuracy:g}: refit with more steps")
    aic, bic = _criteria(chi2, m, k, weighted)
    dl, dp = res[:n], res[n:]
    log_mag, phase = run["log_mag"][:n], run["phase"][:n]
    comparisons = tuple(
        _compare(problem, response, names, start, free, drop, free_idx, chi2, dof, aic, bic,
                 rtol, atol, max_steps)
        for drop in compare_without) if converged else ()
    if not converged:
        warnings.append(f"the fit did not converge: {_message(status)}")
    return FitResult(
        model=model, parameters=out, free=free, correlation=corr, chi2=chi2, dof=dof,
        reduced_chi2=chi2 / dof, misfit_p_value=p_misfit, interval_scale=scale,
        widened=bool(scale > 1 and widened),
        residual_rms={"gain": float(np.sqrt(np.mean((log_mag - np.log(response.magnitude))**2))),
                      "phase": float(np.sqrt(np.mean(_np_wrap(phase - response.phase)**2)))},
        normalised_rms={"gain": float(np.sqrt(np.mean(dl**2))),
                        "phase": float(np.sqrt(np.mean(dp**2)))},
        n_trials=n, converged=converged, status=_name(status), iterations=run["steps"],
        aic=aic, bic=bic, singular_values=sv, condition=float(smax / sv[-1]) if sv[-1] > 0
        else math.inf, warnings=tuple(warnings), comparisons=comparisons,
        fitted_magnitude=np.exp(log_mag), fitted_phase=phase, response=response,
        weighted=weighted, error_estimate=err,
    )


def _np_wrap(x):
    return x - 2 * np.pi * np.round(x / (2 * np.pi))


def _name(status):
    return next(n for n, item in FitStatus._name_to_item.items() if bool(item == status))


def _message(status):
    return FitStatus[status]


def _compare(problem, response, names, start, free, drop, free_idx, chi2, dof, aic, bic,
             rtol, atol, max_steps):
    sub_free = tuple(k for k in free if k != drop)
    sub_start = {**start, drop: 0.0}
    run = _run(problem, _data(response, names, sub_start, sub_free),
               [names.index(k) for k in sub_free], rtol, atol, max_steps)
    n = response.n_trials
    half = len(run["res"]) // 2
    res = run["res"][np.r_[0:n, half:half + n]]
    chi2_0 = float(res @ res)
    m, k0 = 2 * n, len(sub_free)
    aic0, bic0 = _criteria(chi2_0, m, k0, response.weighted)
    from scipy import stats

    f_stat = (chi2_0 - chi2) / (chi2 / dof) if chi2 > 0 else math.inf
    p_value = float(stats.f.sf(f_stat, 1, dof)) if math.isfinite(f_stat) else 0.0
    ok = run["ok"] and run["solved"]
    return ModelComparison(
        without=drop, chi2=chi2_0, dof=m - k0, aic=aic0, bic=bic0, delta_aic=aic0 - aic,
        delta_bic=bic0 - bic, f_statistic=f_stat, p_value=p_value,
        supported=bool(ok and aic0 > aic and bic0 > bic), converged=ok)
