"""Generate `tests/reference/points.json`: an independent scipy reference of the spring-wing models.

Run from the repository root (about 20-40 minutes on one core; `--workers 2` halves it):

    .venv/bin/python tests/reference/generate.py --workers 2

scipy and numpy only: nothing of `springwing_jax` is imported, and the equations are written
here from the model definitions of Lynch, Gau, Sponberg, Gravish, "Dimensional analysis of
spring-wing systems reveals performance metrics for resonant flapping-wing flight",
J. R. Soc. Interface (2021) (see `docs/model.md`):

    series:   I th'' + Gamma |th'| th' = k (ph - th) + (gamma k / w)(ph' - th'),  ph = ph0 sin wt
    parallel: I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = T0 sin wt

How it differs from the engine, so that agreement means something:

- Steady state by Newton on the FULL-period map `y(0) -> y(T)` (no half-wave symmetry used),
  Jacobian from the variational equations integrated alongside, started from a describing-
  function estimate, with backtracking. Accepted when the period map repeats the state to
  `ACCEPT` relative to the orbit's range.
- Integration: adaptive `solve_ivp(DOP853, rtol=1e-13, atol=1e-15 x scale)` in dimensional time.
- Measurement over one period split at every velocity reversal and every zero of the motor
  torque and of the velocity the motor power uses (solve_ivp events and the known zeros of the
  drive), the Fourier and work integrals as extra states per piece, `max(P, 0)` per piece by its
  sign at the piece's midpoint. Motor power: series `T_motor ph'` (MOTOR velocity), parallel
  `T th'`.
- Non-dimensional points `(N, K_hat, gamma)`: `I = 1`, `w = 1`, `k = K_hat`, `Gamma = 1/N`, and
  the drive amplitude (`A = ph0/th0`, or `T_hat`) found by a secant iteration so that the
  first-harmonic wing amplitude is 1 (to `1e-13`).
- Floquet modulus: the largest `|eigenvalue|` of the full-period monodromy matrix at the orbit.

Its own error is measured by a second run of every point at `rtol = 2.5e-14` (the floor scipy
allows is 2.2e-14) and `atol / 40`: the per-point differences are stored (`error`) and their
maxima in `stated_error`. Derivatives of gain and efficiency with respect to every parameter of
a few points of each kind are central differences of this reference with relative steps
`h, 2h, 4h`; the stored value is the Richardson extrapolation of the `h` and `2h` differences,
and its error estimate the difference from the same extrapolation of `2h, 4h` plus the
reference's own error amplified by `1/h`.

Analyses (`analyses`): the resonance (maximum of the gain over frequency, half-maximum
frequencies, Q) and optimal springs (maximum of gain or efficiency over the stiffness) of a few
systems, each a root of the central-difference derivative of this reference (relative step 1e-4:
truncation and noise both about 1e-8 relative in the location) by `scipy.optimize.brentq`, and
half-maxima by `brentq` on the reference gain itself.

Corners (`--corners`, writing `corners.json`; points.json untouched): the corners and edges of the
domain N in [0.01, 1e5], K_hat in [0.001, 1000], gamma in [0, 10] (`corner_point_set`: the 8
corners and 12 edge midpoints of the box for each non-dimensional kind, the points issue 33
names, and dimensional systems put at four corners from the non-dimensional results), about 30
minutes with `--workers 2` on a loaded 2-core machine:

    .venv/bin/python tests/reference/generate.py --corners --workers 2

The same Newton, measurement and tight second run, on `CornerSystem`: absolute tolerances
scaled to the wing amplitude and to the aerodynamic work (at the corners the drive's scale is up
to 1e5 times the wing's and the aerodynamic work 1e-9 of `I w^2 s^2 T`), and scipy's implicit
Radau instead of DOP853 where `gamma K_hat >= 1000` (at `gamma K_hat = 1e4`, DOP853 is
stability-limited: 150 s a solve against Radau's 23 s). A few points (`CROSS_CHECK`) are solved
by both integrators; the difference is stored per point (`cross_check`) and enters
`stated_error` with the tight-run difference (`error`).
"""

import argparse
import functools
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-13, 1e-15
TIGHT_RTOL, TIGHT_ATOL_FACTOR = 2.5e-14, 1 / 40
ACCEPT = 1e-11
DERIVATIVE_STEP = 1e-3  # relative (absolute for a zero-valued parameter: never used)
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "points.json")
CORNERS_OUT = os.path.join(HERE, "corners.json")


class ReferenceError(RuntimeError):
    pass


class System:
    """One dimensional point: the right-hand sides, torques and powers written from the models."""

    def __init__(self, series, inertia, stiffness, drag, loss, drive, frequency, tight=False):
        self.series = series
        self.inertia, self.stiffness, self.drag, self.loss = inertia, stiffness, drag, loss
        self.drive, self.frequency = drive, frequency
        self.w = 2 * math.pi * frequency
        self.period = 1.0 / frequency
        self.cs = loss * stiffness / self.w
        self.rtol = TIGHT_RTOL if tight else RTOL
        self.atol_factor = TIGHT_ATOL_FACTOR if tight else 1.0
        # Angle scale for the absolute tolerance: the motor amplitude or T0 / (I w^2).
        s = drive if series else drive / (inertia * self.w**2)
        self.scale = np.array([s, s * self.w])

    # --- model ---------------------------------------------------------------------------
    def motor_torque(self, t, th, om):
        wt = self.w * t
        if self.series:
            ph = self.drive * math.sin(wt)
            phd = self.drive * self.w * math.cos(wt)
            return self.stiffness * (ph - th) + self.cs * (phd - om)
        return self.drive * math.sin(wt)

    def power_velocity(self, t, om):
        """The velocity the motor power uses: motor velocity (series), wing velocity (parallel)."""
        if self.series:
            return self.drive * self.w * math.cos(self.w * t)
        return om

    def acceleration(self, t, th, om):
        tm = self.motor_torque(t, th, om)
        if self.series:
            net = tm
        else:
            net = tm - self.stiffness * th - self.cs * om
        return (net - self.drag * abs(om) * om) / self.inertia

    def structural_power(self, t, om):
        if self.series:
            return self.cs * (self.drive * self.w * math.cos(self.w * t) - om) ** 2
        return self.cs * om**2

    def rhs(self, t, y):
        return [y[1], self.acceleration(t, y[0], y[1])]

    def rhs_variational(self, t, y):
        th, om = y[0], y[1]
        a_th = -self.stiffness / self.inertia
        a_om = (-self.cs - 2 * self.drag * abs(om)) / self.inertia
        m = y[2:]
        return [om, self.acceleration(t, th, om),
                m[2], m[3], a_th * m[0] + a_om * m[2], a_th * m[1] + a_om * m[3]]

    # --- integration ---------------------------------------------------------------------
    def integrate(self, fun, y0, t0, t1, atol, **kw):
        sol = solve_ivp(fun, (t0, t1), y0, method="DOP853", rtol=self.rtol,
                        atol=atol * self.atol_factor, **kw)
        if sol.status != 0:
            raise ReferenceError(sol.message)
        return sol

    def period_map(self, y):
        return self.integrate(self.rhs, y, 0.0, self.period, ATOL * self.scale).y[:, -1]

    def monodromy(self, y):
        y0 = np.concatenate([y, [1.0, 0.0, 0.0, 1.0]])
        atol = np.concatenate([ATOL * self.scale, np.full(4, ATOL)])
        sol = self.integrate(self.rhs_variational, y0, 0.0, self.period, atol)
        return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)

    # --- steady state --------------------------------------------------------------------
    def harmonic_guess(self):
        """Describing-function estimate of `(th, th')` at t = 0 (drag as `8/(3 pi) Gamma w |X|`)."""
        w, k, cs = self.w, self.stiffness, self.cs
        force = (k + 1j * cs * w) * self.drive if self.series else complex(self.drive)
        x = self.scale[0]
        for _ in range(100):
            c_eq = 8 / (3 * math.pi) * self.drag * w * abs(x)
            den = -self.inertia * w**2 + k + 1j * w * (cs + c_eq)
            x = 0.5 * x + 0.5 * force / den
        return np.array([x.imag, w * x.real])

    def steady_state(self, y=None, max_newton=60):
        y = self.harmonic_guess() if y is None else np.asarray(y, float)
        for _ in range(max_newton):
            y1, mono = self.monodromy(y)
            f = y1 - y
            fn = np.max(np.abs(f) / self.scale)
            if fn < ACCEPT:
                return y, mono, fn
            dy = np.linalg.solve(mono - np.eye(2), f)
            lam = 1.0
            while True:
                y_try = y - lam * dy
                f_try = self.period_map(y_try) - y_try
                if np.max(np.abs(f_try) / self.scale) < fn or lam < 1e-4:
                    break
                lam *= 0.5
            y = y_try
        raise ReferenceError(f"Newton did not converge (residual {fn:.2e})")

    # --- observables ---------------------------------------------------------------------
    def measure(self, y0):
        period, w = self.period, self.w
        atol2 = ATOL * self.scale

        def ev_velocity(t, y):
            return y[1]

        def ev_torque(t, y):
            return self.motor_torque(t, y[0], y[1])

        events = (ev_velocity, ev_torque) if self.series else (ev_velocity,)
        sol = self.integrate(self.rhs, y0, 0.0, period, atol2, events=events, dense_output=True)
        # Known zeros of the drive: motor velocity (series) or applied torque (parallel).
        breaks = [0.0, period] + ([period / 4, 3 * period / 4] if self.series else [period / 2])
        for te in sol.t_events:
            breaks.extend(float(t) for t in te)
        breaks = np.unique(np.clip(np.asarray(breaks), 0.0, period))
        breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-13 * period])]
        breaks[-1] = period

        def augmented(sign):
            def f(t, y):
                th, om = y[0], y[1]
                p = self.motor_torque(t, th, om) * self.power_velocity(t, om)
                return [om, self.acceleration(t, th, om),
                        th * math.sin(w * t), th * math.cos(w * t),
                        self.drag * abs(om) ** 3, self.structural_power(t, om), p, sign * p]
            return f

        atol8 = self.measure_atol()
        y = np.concatenate([y0, np.zeros(6)])
        for a, b in zip(breaks[:-1], breaks[1:]):
            mid = 0.5 * (a + b)
            th, om = sol.sol(mid)
            p_mid = self.motor_torque(mid, th, om) * self.power_velocity(mid, om)
            y = self.integrate(augmented(1.0 if p_mid > 0 else 0.0), y, a, b, atol8).y[:, -1]
        fs, fc, w_aero, w_struct, w_net, w_pos = y[2:]
        a_sin, b_cos = 2 / period * fs, 2 / period * fc
        amplitude = math.hypot(a_sin, b_cos)
        return dict(amplitude=amplitude, phase=math.atan2(b_cos, a_sin), work_aero=w_aero,
                    work_structural=w_struct, work_motor_net=w_net, work_motor_positive=w_pos,
                    efficiency=w_aero / w_pos, pieces=len(breaks) - 1)

    def measure_atol(self):
        """Absolute tolerances of the 8 measured states: state, Fourier integrals, 4 works."""
        work_scale = self.inertia * self.w**2 * self.scale[0] ** 2 * self.period
        return np.concatenate([ATOL * self.scale, ATOL * self.scale[0] * self.period * np.ones(2),
                               ATOL * work_scale * np.ones(4)])

    def first_harmonic(self, y0):
        """Wing amplitude only (for the non-dimensional root solve), no splitting."""
        w = self.w

        def f(t, y):
            th, om = y[0], y[1]
            return [om, self.acceleration(t, th, om), th * math.sin(w * t), th * math.cos(w * t)]

        atol = np.concatenate([ATOL * self.scale, ATOL * self.scale[0] * self.period * np.ones(2)])
        y = self.integrate(f, np.concatenate([y0, [0.0, 0.0]]), 0.0, self.period, atol).y[:, -1]
        return math.hypot(*(2 / self.period * y[2:]))


class CornerSystem(System):
    """`System` for the corners of the domain (`--corners`): tolerances scaled to the WING and to
    the aerodynamic work, and a choice of integrator.

    At the corners the drive's angle scale is far from the wing's (series `K_hat = 0.001`: motor
    amplitude 1e3-1e5 times the wing's; parallel `gamma K_hat = 1e4`: `T0 / (I w^2)` 1e4 times),
    and the aerodynamic work 1e-9 to 1e-5 of `I w^2 s^2 T`, so that `System`'s absolute
    tolerances would bound neither the wing's state nor the aerodynamic work to 1e-13. Here the
    angle scale is the describing-function wing amplitude `|x|`, and every work state's absolute
    tolerance `ATOL` times the describing-function aerodynamic work `(4 / 3 pi) Gamma w^3 |x|^3 T`
    (the smallest of the works that matter: the structural work is checked relative to the
    net motor work, which includes the aerodynamic one).

    `method`: "DOP853" (explicit; stability-limited where `gamma K_hat / (I w)` or `Gamma |th'| / I`
    is large) or "Radau" (implicit, order 5, finite-difference Jacobian).
    """

    def __init__(self, *args, method="DOP853", **kw):
        super().__init__(*args, **kw)
        self.method = method
        th, om = self.harmonic_guess()
        x = math.hypot(th, om / self.w)
        self.scale = np.array([x, x * self.w])

    def integrate(self, fun, y0, t0, t1, atol, **kw):
        sol = solve_ivp(fun, (t0, t1), y0, method=self.method, rtol=self.rtol,
                        atol=atol * self.atol_factor, **kw)
        if sol.status != 0:
            raise ReferenceError(sol.message)
        return sol

    def measure_atol(self):
        x = self.scale[0]
        aero = 4 / (3 * math.pi) * self.drag * (x * self.w) ** 3 * self.period
        return np.concatenate([ATOL * self.scale, ATOL * x * self.period * np.ones(2),
                               ATOL * aero * np.ones(4)])


# --- the four model kinds ----------------------------------------------------------------------

DIMENSIONAL_FIELDS = {
    "series": ("inertia", "stiffness", "drag", "loss", "motor_amplitude", "frequency"),
    "parallel": ("inertia", "stiffness", "drag", "loss", "torque_amplitude", "frequency"),
}
NONDIMENSIONAL_FIELDS = ("weis_fogh", "reduced_stiffness", "loss")


def solve_dimensional(kind, params, tight=False, system=System):
    series = kind == "series"
    drive = params["motor_amplitude" if series else "torque_amplitude"]
    sys_ = system(series, params["inertia"], params["stiffness"], params["drag"], params["loss"],
                  drive, params["frequency"], tight)
    y0, mono, residual = sys_.steady_state()
    out = sys_.measure(y0)
    w = sys_.w
    out.update(
        weis_fogh=params["inertia"] / (params["drag"] * out["amplitude"]),
        reduced_stiffness=params["stiffness"] / (params["inertia"] * w**2),
        floquet_modulus=float(np.max(np.abs(np.linalg.eigvals(mono)))),
        period_residual=residual,
    )
    if series:
        out["gain"] = out["amplitude"] / drive
        out["forcing_amplitude"] = drive / out["amplitude"]
    else:
        out["forcing_amplitude"] = drive / (params["inertia"] * out["amplitude"] * w**2)
    return out


def solve_nondimensional(kind, params, tight=False, system=System, noise_floor=False):
    """`(N, K_hat, gamma)` with `I = w = 1`: secant on log(drive) for unit wing amplitude.

    `noise_floor`: accept `|log(amplitude)| < 1e-12` at once (the corners: there the amplitude's
    noise in the drive, from the Newton's `ACCEPT`, reaches 4e-13 and stalls the secant)."""
    series = kind == "series"
    n, k_hat, loss = params["weis_fogh"], params["reduced_stiffness"], params["loss"]

    def make(drive):
        return system(series, 1.0, k_hat, 1.0 / n, loss, drive, 1 / (2 * math.pi), tight)

    def log_amplitude(log_drive, y=None):
        s = make(math.exp(log_drive))
        y0, _, _ = s.steady_state(y)
        return math.log(s.first_harmonic(y0)), y0

    # Start: the describing-function drive for unit amplitude.
    c_eq = 8 / (3 * math.pi) / n
    if series:
        x_over_d = (k_hat + 1j * loss * k_hat) / (-1 + k_hat + 1j * loss * k_hat + 1j * c_eq)
    else:
        x_over_d = 1 / (-1 + k_hat + 1j * loss * k_hat + 1j * c_eq)
    u0 = -math.log(abs(x_over_d))
    f0, y_prev = log_amplitude(u0)
    u1 = u0 - f0
    for _ in range(40):
        f1, y1 = log_amplitude(u1, y_prev * math.exp(u1 - u0))
        # Converged, or at the integration's noise floor in log(amplitude) (~1e-14).
        if abs(f1) < 1e-14 or (abs(f1) < 1e-12 and (noise_floor or f1 == f0
                                                     or abs(u1 - u0) < 1e-14)):
            break
        u0, u1, f0 = u1, u1 - f1 * (u1 - u0) / (f1 - f0), f1
        y_prev = y1
    else:
        raise ReferenceError("non-dimensional root solve did not converge")
    drive = math.exp(u1)
    s = make(drive)
    y0, mono, residual = s.steady_state(y1)
    out = s.measure(y0)
    out.update(
        weis_fogh=1.0 / ((1.0 / n) * out["amplitude"]),
        reduced_stiffness=k_hat,
        forcing_amplitude=drive / out["amplitude"],
        floquet_modulus=float(np.max(np.abs(np.linalg.eigvals(mono)))),
        period_residual=residual,
    )
    if series:
        out["gain"] = out["amplitude"] / drive
    return out


def solve(form, kind, params, tight=False, method=None):
    """One point; `method` None: `System` (the points.json path), else `CornerSystem(method)`."""
    if method is None:
        fn = solve_dimensional if form == "dimensional" else solve_nondimensional
        return fn(kind, params, tight)
    system = functools.partial(CornerSystem, method=method)
    if form == "dimensional":
        return solve_dimensional(kind, params, tight, system)
    return solve_nondimensional(kind, params, tight, system, noise_floor=True)


# --- the point set -----------------------------------------------------------------------------

def _dimensional_from_canonical(kind, inertia, frequency, scale, k_hat, c, loss):
    """Dimensional fields from `K_hat`, the canonical drag `c = Gamma s / I` on the drive's angle
    scale `s` (motor amplitude, or `T0 / (I w^2)`), and `gamma`."""
    w = 2 * math.pi * frequency
    p = dict(inertia=inertia, stiffness=k_hat * inertia * w**2, drag=c * inertia / scale,
             loss=loss, frequency=frequency)
    if kind == "series":
        p["motor_amplitude"] = scale
    else:
        p["torque_amplitude"] = scale * inertia * w**2
    return p


def point_set():
    """The reference points over the documented box N in [0.3, 30], K_hat in [0.2, 5], gamma in
    [0, 0.5] (lightly damped and far-from-resonance points included), deterministic."""
    rng = np.random.default_rng(20260214)
    points = []
    # Dimensional: hand-picked corners, then log-uniform random units.
    hand = {
        "series": [(7.0e-3, 1.2, 0.6, 1.0, 0.5, 0.0), (2.3e-2, 0.8, 0.3, 0.2, 1.5, 0.1),
                   (1.15e-2, 2.0, 1.0, 5.0, 0.05, 0.0), (2.0, 0.3, 0.2, 1.3, 0.1, 0.3),
                   (1.0e-4, 15.0, 0.8, 2.5, 5.0, 0.5), (3.0e-2, 1.0, 0.4, 0.5, 0.035, 0.2),
                   (11.5e-3, 1.0, math.radians(30), 0.416 / (11.5e-3 * (2 * math.pi) ** 2),
                    1.07e-3 * math.radians(30) / 11.5e-3, 0.1),
                   (1.0e-2, 1.0, 0.5, 1.0, 0.03, 0.0)],
        "parallel": [(7.0e-3, 1.2, 0.3, 1.0, 0.5, 0.0), (2.3e-2, 0.8, 0.1, 0.4, 6.0, 0.0),
                     (2.0, 0.3, 0.8, 1.5, 0.1, 0.3), (1.0e-4, 15.0, 0.4, 0.6, 0.05, 0.5),
                     (1.15e-2, 2.0, 0.2, 3.0, 0.07, 0.3), (1.0e-2, 1.0, 0.5, 1.0, 0.03, 0.0)],
    }
    counts = {"series": 20, "parallel": 14}
    for kind in ("series", "parallel"):
        rows = list(hand[kind])
        for _ in range(counts[kind]):
            inertia = math.exp(rng.uniform(math.log(1e-4), math.log(1.0)))
            frequency = math.exp(rng.uniform(math.log(0.3), math.log(20.0)))
            scale = rng.uniform(0.1, 1.2) if kind == "series" else rng.uniform(0.05, 1.0)
            k_hat = math.exp(rng.uniform(math.log(0.2), math.log(5.0)))
            c = math.exp(rng.uniform(math.log(0.03), math.log(3.0)))
            loss = 0.0 if rng.uniform() < 0.25 else rng.uniform(0.0, 0.5)
            rows.append((inertia, frequency, scale, k_hat, c, loss))
        for row in rows:
            points.append(dict(form="dimensional", kind=kind,
                               params=_dimensional_from_canonical(kind, *row)))
    # Non-dimensional: corners of the box, the insects' N, Bennett's stiffness, random.
    hand_nd = [(0.3, 0.2, 0.0), (0.3, 5.0, 0.5), (30.0, 1.0, 0.0), (30.0, 5.0, 0.0),
               (30.0, 0.2, 0.5), (10.0, 0.5, 0.0), (3.6, math.sqrt(1 + 4 / 3.6**2), 0.1),
               (3.1, 1.0, 0.2), (1.0, 1.723, 0.0), (5.0, 1.2, 0.05)]
    for kind, count in (("series", 14), ("parallel", 10)):
        rows = list(hand_nd)
        for _ in range(count):
            rows.append((math.exp(rng.uniform(math.log(0.3), math.log(30.0))),
                         math.exp(rng.uniform(math.log(0.2), math.log(5.0))),
                         0.0 if rng.uniform() < 0.25 else rng.uniform(0.0, 0.5)))
        for n, k_hat, loss in rows:
            points.append(dict(form="nondimensional", kind=kind,
                               params=dict(weis_fogh=n, reduced_stiffness=k_hat, loss=loss)))
    return points


# Points (indices into the point set, per form and kind) that get derivatives: damped (gamma > 0,
# so that gamma has a two-sided difference) and away from the efficiency = 1 band.
DERIVATIVE_POINTS = {("dimensional", "series"): [1, 5, 6], ("dimensional", "parallel"): [2, 3, 4],
                     ("nondimensional", "series"): [4, 6, 9],
                     ("nondimensional", "parallel"): [6, 7, 9]}


# --- analyses: scipy maximisers over this reference --------------------------------------------

def _stationary(fn, lo, hi, h_rel=1e-4):
    """Root of the central-difference derivative of `fn` (relative step `h_rel`) in `[lo, hi]`,
    bracketed by a coarse scan; brentq to 1e-14. Returns `(x, fn(x))`."""
    from scipy.optimize import brentq

    def derivative(x):
        h = h_rel * x
        return (fn(x + h) - fn(x - h)) / (2 * h)

    grid = np.geomspace(lo, hi, 13)
    values = [fn(x) for x in grid]
    i = int(np.clip(np.argmax(values), 1, len(grid) - 2))
    x = brentq(derivative, grid[i - 1], grid[i + 1], xtol=1e-14 * grid[i], rtol=1e-14)
    return x, fn(x)


PAPER_SYSTEM = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1,
                    motor_amplitude=math.radians(30.0))
ANALYSES = [
    # Resonance of the README's series system (frequency ignored), and one whose peak gain is
    # below 2, so that the gain never falls to half its peak below resonance (Q undefined).
    dict(analysis="resonance", params=PAPER_SYSTEM),
    dict(analysis="resonance", params=dict(PAPER_SYSTEM, drag=8e-3, motor_amplitude=1.0)),
    # Optimal springs: non-dimensional series (reduced stiffness ignored), and the README's
    # dimensional system at 1 Hz (stiffness ignored).
    dict(analysis="optimal", objective="efficiency", form="nondimensional", kind="series",
         params=dict(weis_fogh=3.0, loss=0.1)),
    dict(analysis="optimal", objective="gain", form="nondimensional", kind="series",
         params=dict(weis_fogh=3.0, loss=0.1)),
    dict(analysis="optimal", objective="efficiency", form="nondimensional", kind="parallel",
         params=dict(weis_fogh=3.0, loss=0.1)),
    dict(analysis="optimal", objective="efficiency", form="dimensional", kind="series",
         params=dict(PAPER_SYSTEM, frequency=1.0)),
]


def job_analysis(spec):
    from scipy.optimize import brentq

    t = time.time()
    p = spec["params"]
    if spec["analysis"] == "resonance":
        def gain(f):
            return solve("dimensional", "series", dict(p, frequency=f))["gain"]

        f_n = math.sqrt(p["stiffness"] / p["inertia"]) / (2 * math.pi)
        f_r, peak = _stationary(gain, 0.1 * f_n, 2.0 * f_n)
        out = dict(resonant_frequency=f_r, peak_gain=peak, natural_frequency=f_n)
        upper = brentq(lambda f: gain(f) - peak / 2, f_r, 20 * f_n, xtol=1e-14 * f_r,
                       rtol=1e-14)
        out["upper_frequency"] = upper
        # Below resonance the gain tends to 1 as f -> 0: a lower half-maximum exists iff the
        # gain at a low frequency (0.05 f_n, where it is within 0.3% of 1) is below half the peak.
        low = 0.05 * f_n
        if gain(low) < peak / 2:
            lower = brentq(lambda f: gain(f) - peak / 2, low, f_r, xtol=1e-14 * f_r, rtol=1e-14)
            out.update(lower_frequency=lower, quality_factor=f_r / (upper - lower))
        else:
            out.update(lower_frequency=None, quality_factor=None, gain_at_low=gain(low))
    else:
        form, kind, obj = spec["form"], spec["kind"], spec["objective"]
        if form == "nondimensional":
            def value(k):
                return solve(form, kind, dict(p, reduced_stiffness=k))[obj]
            lo, hi = 0.3, 3.0
        else:
            def value(k):
                return solve(form, kind, dict(p, stiffness=k))[obj]
            w = 2 * math.pi * p["frequency"]
            lo, hi = 0.3 * p["inertia"] * w**2, 3.0 * p["inertia"] * w**2
        x, best = _stationary(value, lo, hi)
        ref = solve(form, kind, dict(p, **{("reduced_stiffness" if form == "nondimensional"
                                            else "stiffness"): x}))
        out = dict(stiffness=x, value=best, gain=ref.get("gain"), efficiency=ref["efficiency"],
                   reduced_stiffness=ref["reduced_stiffness"])
    return dict(spec, reference=out, seconds=time.time() - t)


# --- work units ----------------------------------------------------------------------------

OBSERVABLES = ("gain", "phase", "efficiency", "amplitude", "work_aero", "work_structural",
               "work_motor_net", "work_motor_positive", "weis_fogh", "reduced_stiffness",
               "forcing_amplitude", "floquet_modulus")


def job_point(point):
    t = time.time()
    base = solve(point["form"], point["kind"], point["params"])
    tight = solve(point["form"], point["kind"], point["params"], tight=True)
    error = {}
    for key in OBSERVABLES:
        if key in base:
            diff = abs(base[key] - tight[key])
            if key == "phase":
                diff = abs(math.remainder(base[key] - tight[key], 2 * math.pi))
            error[key] = diff
    base = {k: v for k, v in base.items() if k in OBSERVABLES or k in ("pieces",
                                                                        "period_residual")}
    return dict(point, reference=base, error=error, seconds=time.time() - t)


def job_derivative(args):
    point, name, h_rel = args
    params = point["params"]
    value = params[name]
    out = []
    for sign in (1, -1):
        p = dict(params)
        p[name] = value * (1 + sign * h_rel)
        r = solve(point["form"], point["kind"], p)
        out.append({k: r[k] for k in ("gain", "efficiency") if k in r})
    return point["index"], name, h_rel, out


# --- the corners and edges of the domain (`--corners`, corners.json) ---------------------------

DOMAIN = dict(weis_fogh=(0.01, 1e5), reduced_stiffness=(0.001, 1000.0), loss=(0.0, 10.0))
# Implicit (Radau) where the structural damping rate gamma K_hat (I = w = 1) makes the explicit
# DOP853 stability-limited: at gamma K_hat = 1e4 DOP853 takes 150 s a solve, Radau 23 s.
RADAU_FROM = 1000.0
# Points also solved with the other integrator; the difference is stored (`cross_check`).
CROSS_CHECK = {(1.0, 50.0, 5.0), (0.2, 10.0, 2.0), (0.01, 1000.0, 10.0), (100.0, 50.0, 0.5),
               (0.01, 0.001, 10.0)}
# Dimensional systems put at corners: (kind, N, K_hat, gamma, inertia, frequency, wing amplitude).
CORNER_DIMENSIONAL = [
    ("series", 0.01, 1000.0, 10.0, 2.0e-3, 3.0, 0.6),
    ("series", 1e5, 0.001, 0.0, 1.15e-2, 1.0, 0.5),
    ("series", 0.01, 0.001, 10.0, 5.0e-2, 0.5, 0.3),
    ("series", 1e5, 1000.0, 0.0, 1.0e-4, 20.0, 1.0),
    ("parallel", 0.01, 1000.0, 10.0, 5.0e-2, 0.5, 0.3),
    ("parallel", 1e5, 0.001, 0.0, 2.0e-3, 3.0, 0.6),
    ("parallel", 0.01, 0.001, 10.0, 1.0e-4, 20.0, 1.0),
    ("parallel", 1e5, 1000.0, 0.0, 1.15e-2, 1.0, 0.5),
]


def corner_method(n, k_hat, loss):
    return "Radau" if loss * k_hat >= RADAU_FROM else "DOP853"


def corner_point_set():
    """Non-dimensional points of both kinds: the 8 corners of the domain box, the 12 edge
    midpoints (geometric in N and K_hat, arithmetic in gamma), and the issue's points."""
    (n0, n1), (k0, k1), (g0, g1) = DOMAIN.values()
    mid = (math.sqrt(n0 * n1), math.sqrt(k0 * k1), 0.5 * (g0 + g1))
    rows = [(n, k, g) for n in (n0, n1) for k in (k0, k1) for g in (g0, g1)]
    rows += [(mid[0], k, g) for k in (k0, k1) for g in (g0, g1)]
    rows += [(n, mid[1], g) for n in (n0, n1) for g in (g0, g1)]
    rows += [(n, k, mid[2]) for n in (n0, n1) for k in (k0, k1)]
    rows += [(0.05, 0.5, 0.0), (100.0, 50.0, 0.5), (1e4, 50.0, 0.5), (0.2, 10.0, 2.0),
             (1.0, 50.0, 5.0)]
    points = []
    for kind in ("series", "parallel"):
        for n, k, g in rows:
            points.append(dict(form="nondimensional", kind=kind, method=corner_method(n, k, g),
                               cross_check=(n, k, g) in CROSS_CHECK,
                               params=dict(weis_fogh=n, reduced_stiffness=k, loss=g)))
    return points


def dimensional_at(kind, weis_fogh, reduced_stiffness, loss, forcing_amplitude, inertia,
                   frequency, wing_amplitude):
    """Dimensional fields whose steady state is the non-dimensional point (docs/model.md §3):
    `Gamma = I / (N th0)`, `k = K_hat I w^2`, drive `A th0` (series) or `A I th0 w^2`."""
    w = 2 * math.pi * frequency
    p = dict(inertia=inertia, stiffness=reduced_stiffness * inertia * w**2,
             drag=inertia / (weis_fogh * wing_amplitude), loss=loss, frequency=frequency)
    if kind == "series":
        p["motor_amplitude"] = forcing_amplitude * wing_amplitude
    else:
        p["torque_amplitude"] = forcing_amplitude * inertia * wing_amplitude * w**2
    return p


def _differences(base, other):
    out = {}
    for key in OBSERVABLES:
        if key in base:
            diff = abs(base[key] - other[key])
            if key == "phase":
                diff = abs(math.remainder(base[key] - other[key], 2 * math.pi))
            out[key] = diff
    return out


def job_corner(point):
    """`job_point` with the point's integrator, and a cross-check by the other one if asked."""
    import warnings

    t = time.time()
    method = point["method"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Radau: rtol 2.5e-14 is raised to 2.2e-14 (100 eps)
        base = solve(point["form"], point["kind"], point["params"], method=method)
        tight = solve(point["form"], point["kind"], point["params"], tight=True, method=method)
        other = None
        if point.get("cross_check"):
            other_method = "DOP853" if method == "Radau" else "Radau"
            t1 = time.time()
            other = solve(point["form"], point["kind"], point["params"], method=other_method)
            other_seconds = time.time() - t1
    out = dict(point, error=_differences(base, tight))
    if other is not None:
        out["cross_check"] = dict(_differences(base, other), method=other_method,
                                  seconds=other_seconds)
    else:
        out.pop("cross_check", None)
    out["reference"] = {k: v for k, v in base.items()
                        if k in OBSERVABLES or k in ("pieces", "period_residual")}
    out["seconds"] = time.time() - t
    return out


def _corner_key(point):
    return json.dumps([point["form"], point["kind"], point["method"],
                       bool(point.get("cross_check")),
                       point["params"]], sort_keys=True)


def corners_main(workers):
    t0 = time.time()
    points = corner_point_set()
    results = []
    # Finished points are kept, one JSON line each, in `corners.json.partial` (removed at the
    # end), so that a run that stops part-way resumes where it stopped.
    partial = CORNERS_OUT + ".partial"
    cached = {}
    if os.path.exists(partial):
        with open(partial) as f:
            for line in f:
                r = json.loads(line)
                cached[_corner_key(r)] = r

    def run(batch):
        todo = [p for p in batch if _corner_key(p) not in cached]
        results.extend(dict(cached[_corner_key(p)], index=p["index"]) for p in batch
                       if _corner_key(p) in cached)
        for r in pool.map(job_corner, todo):
            with open(partial, "a") as f:
                f.write(json.dumps(r) + "\n")
            results.append(r)
            p, q = r["params"], r["reference"]
            print(f"corner {r['index']:3d} {r['form']:14s} {r['kind']:8s} {r['method']:6s} "
                  f"N={q['weis_fogh']:.4g} K={q['reduced_stiffness']:.4g} "
                  f"gamma={p['loss']:g} {r['seconds']:6.1f} s", file=sys.stderr, flush=True)

    for i, p in enumerate(points):
        p["index"] = i
    with ProcessPoolExecutor(workers) as pool:
        # Slowest first, so that the two workers end together.
        run(sorted(points, key=lambda p: -p["params"]["loss"] * p["params"]["reduced_stiffness"]))
        by_nd = {(r["kind"], *r["params"].values()): r for r in results}
        dimensional = []
        for kind, n, k, g, inertia, frequency, th0 in CORNER_DIMENSIONAL:
            nd = by_nd[(kind, n, k, g)]
            dimensional.append(dict(
                form="dimensional", kind=kind, method=nd["method"], cross_check=False,
                index=len(points) + len(dimensional),
                params=dimensional_at(kind, n, k, g, nd["reference"]["forcing_amplitude"],
                                      inertia, frequency, th0)))
        run(dimensional)
    results.sort(key=lambda r: r["index"])
    stated = {}
    for r in results:
        for source in (r["error"], r.get("cross_check", {})):
            for k, v in source.items():
                if k in OBSERVABLES:
                    ref = abs(r["reference"][k]) if k != "phase" else 1.0
                    stated[k] = max(stated.get(k, 0.0), v / ref if ref > 0 else v)
    doc = dict(
        description=("Independent scipy reference of the spring-wing models at the corners and "
                     "edges of the domain N in [0.01, 1e5], K_hat in [0.001, 1000], gamma in "
                     "[0, 10]; generated by `tests/reference/generate.py --corners` (see its "
                     "docstring and CornerSystem)."),
        domain=DOMAIN, rtol=RTOL, atol=ATOL, tight_rtol=TIGHT_RTOL,
        tight_atol_factor=TIGHT_ATOL_FACTOR, radau_from_loss_times_stiffness=RADAU_FROM,
        stated_error=dict(sorted(stated.items()),
                          note=("max over points of |run - tighter run| and, where computed, "
                                "|run - run by the other integrator| (`cross_check`), relative "
                                "to the value (phase: absolute, rad)")),
        seconds=time.time() - t0,
        points=[{k: r[k] for k in ("index", "form", "kind", "method", "params", "reference",
                                   "error", "cross_check", "seconds") if k in r}
                for r in results],
    )
    with open(CORNERS_OUT, "w") as f:
        json.dump(doc, f, indent=1)
    os.remove(partial)
    print(f"{len(results)} corner points, {time.time() - t0:.0f} s; stated error {stated}",
          file=sys.stderr)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--limit", type=int, default=None, help="first points only (testing)")
    parser.add_argument("--no-derivatives", action="store_true")
    parser.add_argument("--analyses-only", action="store_true",
                        help="recompute only the analyses, keeping the stored points")
    parser.add_argument("--corners", action="store_true",
                        help="the corners and edges of the domain instead, to corners.json")
    args = parser.parse_args()
    if args.corners:
        corners_main(args.workers)
        return
    if args.analyses_only:
        with open(OUT) as f:
            doc = json.load(f)
        t0 = time.time()
        with ProcessPoolExecutor(args.workers) as pool:
            analyses = list(pool.map(job_analysis, ANALYSES))
        doc["analyses"] = [{k: v for k, v in a.items() if k != "seconds"} for a in analyses]
        doc["analyses_seconds"] = time.time() - t0
        with open(OUT, "w") as f:
            json.dump(doc, f, indent=1)
        print(f"{len(analyses)} analyses, {time.time() - t0:.0f} s", file=sys.stderr)
        return
    points = point_set()[: args.limit]
    for i, p in enumerate(points):
        p["index"] = i
    t0 = time.time()
    with ProcessPoolExecutor(args.workers) as pool:
        results = []
        for r in pool.map(job_point, points):
            results.append(r)
            print(f"point {r['index']:3d} {r['form']:14s} {r['kind']:8s} {r['seconds']:6.1f} s",
                  file=sys.stderr, flush=True)
        derivatives = []
        if not args.no_derivatives:
            by_group = {}
            for p in points:
                by_group.setdefault((p["form"], p["kind"]), []).append(p)
            tasks = []
            for group, idx in DERIVATIVE_POINTS.items():
                for j in idx:
                    if j >= len(by_group.get(group, [])):
                        continue
                    point = by_group[group][j]
                    names = (DIMENSIONAL_FIELDS[point["kind"]] if point["form"] == "dimensional"
                             else NONDIMENSIONAL_FIELDS)
                    for name in names:
                        for m in (1, 2, 4):
                            tasks.append((point, name, m * DERIVATIVE_STEP))
            raw = {}
            for index, name, h_rel, out in pool.map(job_derivative, tasks):
                raw[(index, name, h_rel)] = out
                print(f"derivative point {index} {name} h={h_rel:g}", file=sys.stderr,
                      flush=True)
        analyses = list(pool.map(job_analysis, ANALYSES)) if args.limit is None else []
        for a in analyses:
            print(f"analysis {a['analysis']} {a['seconds']:.0f} s", file=sys.stderr, flush=True)
    by_index = {r["index"]: r for r in results}
    stated = {}
    for r in results:
        for k, v in r["error"].items():
            ref = abs(r["reference"][k]) if k != "phase" else 1.0
            rel = v / ref if ref > 0 else v
            stated[k] = max(stated.get(k, 0.0), rel)
    if not args.no_derivatives:
        keys = sorted({(i, n) for i, n, _ in raw})
        for index, name in keys:
            point = by_index[index]
            value = point["params"][name]
            entry = dict(index=index, form=point["form"], kind=point["kind"], parameter=name,
                         relative_steps=[DERIVATIVE_STEP * m for m in (1, 2, 4)])
            for obs in ("gain", "efficiency"):
                if obs not in raw[(index, name, DERIVATIVE_STEP)][0]:
                    continue
                d = []
                for m in (1, 2, 4):
                    plus, minus = raw[(index, name, m * DERIVATIVE_STEP)]
                    d.append((plus[obs] - minus[obs]) / (2 * m * DERIVATIVE_STEP * value))
                rich_1 = (4 * d[0] - d[1]) / 3
                rich_2 = (4 * d[1] - d[2]) / 3
                noise = 3 * stated[obs] * abs(point["reference"][obs]) / (
                    DERIVATIVE_STEP * abs(value))
                entry[obs] = dict(central=d, value=rich_1,
                                  error=abs(rich_1 - rich_2) + noise)
            derivatives.append(entry)
    doc = dict(
        description=("Independent scipy DOP853 reference of the spring-wing models; generated by "
                     "tests/reference/generate.py (see its docstring)."),
        rtol=RTOL, atol=ATOL, tight_rtol=TIGHT_RTOL, tight_atol_factor=TIGHT_ATOL_FACTOR,
        stated_error=dict(sorted(stated.items()),
                          note=("max over points of |run - tighter run|, relative to the value "
                                "(phase: absolute, rad)")),
        seconds=time.time() - t0,
        points=[{k: r[k] for k in ("index", "form", "kind", "params", "reference", "error")}
                for r in results],
        derivatives=derivatives,
        analyses=[{k: v for k, v in a.items() if k != "seconds"} for a in analyses],
    )
    with open(OUT if args.limit is None else OUT + ".partial", "w") as f:
        json.dump(doc, f, indent=1)
    print(f"{len(results)} points, {len(derivatives)} derivative entries, "
          f"{time.time() - t0:.0f} s; stated error {stated}", file=sys.stderr)


if __name__ == "__main__":
    main()
