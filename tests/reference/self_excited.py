"""Generate `tests/reference/self_excited.json`: an independent scipy reference of the spring-wing
with a delayed stretch activation (self-excited flight; Gau et al., Nature 623, 2023).

Run from the repository root (about ten minutes on one core):

    .venv/bin/python tests/reference/self_excited.py

scipy and numpy only: nothing of `springwing_jax` is imported. The system (`docs/model.md`
§2.7, eq. (M36)) is the dimensional 4-state one,

    I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = K_r T0 sin(w_s t) - (1 - K_r) g z,
    z'' + (r3 + r4) z' + r3 r4 z = r3 r4 th',

`r3 = ln(1 / rho) / ((1 - rho) t0)`, `r4 = rho r3`, with the hawkmoth values of the issue and
the gain `g = 1e-5 N m s/rad` (`g / (I w_n) = 1.84`). How it differs from the engine, so that
agreement means something:

- **Self-excited orbits** (`K_r = 0`): long transients, not shooting. `solve_ivp(DOP853,
  rtol=1e-12)` in dimensional time from the describing-function estimate (a textbook formula,
  written out here), the wing's velocity reversals at its maxima located as events; a run is
  settled when two successive periods and peak angles agree to 1e-13 (relative) and it is run
  on for 20 more periods. `w` in the structural term is the orbit's own frequency, iterated
  with the run: each settled frequency restarts it until it changes by less than 1e-13.
  The frequency is `1 / T`, `T` the mean of the last ten periods between events (interpolated
  by the dense output); the amplitude is the first harmonic of `th` over the last whole
  period (`(2 / T) integral th sin, cos`, integrated as extra states over exactly `T`); the
  mean muscle power is the net muscle work over that period over `T`, and the efficiency the
  aerodynamic work over the rectified muscle work, the period split at the sign changes of the
  muscle torque and of the velocity (events), `max(P, 0)` per piece.
- **Onset**: the rest state's characteristic polynomial
  `(I s^2 + (gamma k / w) s + k)(s + r3)(s + r4) + g r3 r4 s` by `numpy.roots`, the largest
  real part of its roots as a function of `t0`, `w` the imaginary part of that root
  (iterated), and `brentq` on the real part: the Hopf point. Transients from a small
  amplitude (1e-4 rad, where the drag is negligible) 3% below and above it give the growth
  per period of the peaks (`log(peak_k+1 / peak_k)`): negative below, positive above.
- **Blended drive**: transients from rest for `settle` drive periods, then `measure` more,
  sampled by the stroboscope (once per drive period): its spread, the mean wingbeat frequency
  (reversals counted), the spread of the stroke amplitudes; at a locked point the first
  harmonic over the last drive period.

Its own error is measured by a second run of every self-excited point at `rtol = 1e-13`: the
per-point differences are stored (`error`).
"""

import json
import os
import sys

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "self_excited.json")
RTOL = 1e-12
SETTLED = 1e-13

HAWKMOTH = dict(inertia=5.69e-8, drag=3.69e-8, stiffness=2582 / 2230**2,
                torque_amplitude=1.2202e-3, frequency=25.0)
GAIN = 1e-5
RHO = 0.62


def natural_period(p):
    return 2 * np.pi / np.sqrt(p["stiffness"] / p["inertia"])


class System:
    """The dimensional 4-state system of one point."""

    def __init__(self, inertia, stiffness, drag, loss, gain, time_to_peak, rate_ratio=RHO,
                 sync_fraction=0.0, torque_amplitude=0.0, frequency=1.0):
        self.I, self.k, self.G, self.gam = inertia, stiffness, drag, loss
        self.g = (1 - sync_fraction) * gain
        self.kr, self.T0 = sync_fraction, torque_amplitude
        self.ws = 2 * np.pi * frequency
        span = np.log(1 / rate_ratio) / (1 - rate_ratio)
        self.r3 = span / time_to_peak
        self.r4 = rate_ratio * self.r3
        self.w = np.sqrt(stiffness / inertia)  # the structural term's frequency, updated

    def muscle(self, t, z):
        return self.kr * self.T0 * np.sin(self.ws * t) - self.g * z

    def rates(self, t, y):
        th, om, z, zd = y[:4]
        tm = self.muscle(t, z)
        acc = (tm - self.k * th - self.gam * self.k / self.w * om - self.G * abs(om) * om) / self.I
        p = self.r3 * self.r4
        return [om, acc, zd, p * om - (self.r3 + self.r4) * zd - p * z]

    def describing_start(self):
        """The describing-function orbit `th = A cos(w t)` (textbook harmonic balance):
        `(w, A, state at t = 0)`."""
        p, s = self.r3 * self.r4, self.r3 + self.r4

        def real(w):
            den = (self.r3**2 + w**2) * (self.r4**2 + w**2)
            return self.k - self.I * w**2 + self.g * p * s * w**2 / den

        top = np.sqrt((self.k + self.g * p / s) / self.I) * 1.000001
        w = brentq(real, 1e-9 * top, top, xtol=1e-14)
        den = (self.r3**2 + w**2) * (self.r4**2 + w**2)
        damping = self.gam * self.k + self.g * p * w * (p - w**2) / den
        a = -damping / (8 / (3 * np.pi) * self.G * w**2)
        h = p / ((1j * w + self.r3) * (1j * w + self.r4))
        zph = h * 1j * w * (1j * a)  # th = Im(i A e^{iwt}) = A cos(wt)
        return w, a, [a, 0.0, np.imag(zph), np.imag(1j * w * zph)]

    def settle(self, y0, rtol, max_periods=20000):
        """Run until two successive periods and peaks agree to `SETTLED`, then 20 periods more;
        events at the wing's maxima. The system is autonomous, so every run of 50 periods
        starts its clock at 0 (event times far from the origin would lose digits).
        **Returns:** `(T, state at the last maximum)`."""
        def top(t, y):
            return y[1]
        top.direction = -1
        T = 2 * np.pi / self.w
        y = np.asarray(y0, float)
        periods, peaks, last = [], [], None
        after = None
        while len(periods) < max_periods:
            sol = solve_ivp(self.rates, (0.0, 50 * T), y, method="DOP853", rtol=rtol,
                            atol=1e-16, events=top)
            times = sol.t_events[0]
            periods += list(np.diff(times))
            peaks += [s[0] for s in sol.y_events[0]]
            last = sol.y_events[0][-1]
            # restart at the last maximum: the next run's first event is a period later
            y = last
            if len(periods) >= 12:
                dT = np.abs(np.diff(periods[-12:])) / periods[-1]
                dp = np.abs(np.diff(peaks[-12:])) / abs(peaks[-1])
                if after is None and np.all(dT < SETTLED) and np.all(dp < SETTLED):
                    after = len(periods) + 20
                if after is not None and len(periods) >= after:
                    break
        return np.mean(periods[-10:]), last

    def period_works(self, y0, T):
        """Over one period from the reversal state `y0`: the first harmonic of `th`, and the
        works, the period split at the sign changes of the muscle torque and the velocity."""
        w = 2 * np.pi / T

        def rates(t, y):
            base = self.rates(t, y[:4])
            th, om, z = y[0], y[1], y[2]
            tm = self.muscle(t, z)
            return base + [th * np.sin(w * t), th * np.cos(w * t), self.G * abs(om) ** 3,
                           self.gam * self.k / self.w * om**2, tm * om]

        def torque(t, y):
            return self.muscle(t, y[2])

        def velocity(t, y):
            return y[1]

        torque.terminal = velocity.terminal = True
        t, y = 0.0, np.concatenate([y0, np.zeros(5)])
        positive = 0.0
        while t < T:
            sol = solve_ivp(rates, (t, T), y, method="DOP853", rtol=RTOL, atol=1e-18,
                            events=[torque, velocity])
            t1, y1 = sol.t[-1], sol.y[:, -1]
            if t1 < T:  # step past the sign change: restart a hair later on the same piece
                piece = y1[8] - y[8]
                positive += max(piece, 0.0)
                # integrate through the root without stopping on it again
                sol2 = solve_ivp(rates, (t1, min(t1 + 1e-9 * T, T)), y1, method="DOP853",
                                 rtol=RTOL, atol=1e-18)
                positive += max(sol2.y[8, -1] - y1[8], 0.0)
                t, y = sol2.t[-1], sol2.y[:, -1]
            else:
                positive += max(y1[8] - y[8], 0.0)
                t, y = t1, y1
        a, b = 2 / T * y[4], 2 / T * y[5]
        return dict(amplitude=float(np.hypot(a, b)), work_aero=float(y[6]),
                    work_structural=float(y[7]), work_motor_net=float(y[8]),
                    work_motor_positive=float(positive))


def self_excited_point(p, rtol):
    sysm = System(**p)
    w, a, y0 = sysm.describing_start()
    sysm.w = w
    for _ in range(20):  # the structural term's frequency is the orbit's own
        T, y = sysm.settle(y0, rtol)
        w_new = 2 * np.pi / T
        change = abs(w_new - sysm.w) / w_new
        sysm.w, y0 = w_new, y
        if change < SETTLED or sysm.gam == 0:
            break
    if sysm.gam != 0:
        T, y = sysm.settle(y0, rtol)
    works = sysm.period_works(np.asarray(y, float), T)
    return dict(frequency=1 / T, amplitude=works["amplitude"], peak=float(y[0]),
                mean_power=works["work_motor_net"] / T,
                efficiency=works["work_aero"] / works["work_motor_positive"],
                work_aero=works["work_aero"], work_motor_net=works["work_motor_net"],
                work_motor_positive=works["work_motor_positive"])


def dominant_root(p, t0):
    """The root of the rest state's characteristic polynomial with the largest real part, the
    structural term's `gamma k / w` at that root's own frequency (iterated)."""
    sysm = System(**dict(p, time_to_peak=t0))
    w = np.sqrt(sysm.k / sysm.I)
    for _ in range(100):
        b = sysm.gam * sysm.k / w
        wing = np.array([sysm.I, b, sysm.k])
        filt = np.array([1.0, sysm.r3 + sysm.r4, sysm.r3 * sysm.r4])
        poly = np.polymul(wing, filt)
        poly[-2] += sysm.g * sysm.r3 * sysm.r4
        roots = np.roots(poly)
        oscillating = roots[np.imag(roots) > 1e-9 * w]
        if oscillating.size == 0:  # overdamped: no oscillating mode, all roots real
            return roots[np.argmax(np.real(roots))]
        root = oscillating[np.argmax(np.real(oscillating))]
        if abs(np.imag(root) - w) < 1e-15 * w:
            break
        w = np.imag(root)
    return root


def onset(p):
    tn = natural_period(p)
    lo, hi = 0.01 * tn, 1.0 * tn
    grid = np.geomspace(lo, hi, 200)
    re = [np.real(dominant_root(p, t)) for t in grid]
    k = next(i for i in range(1, len(re)) if re[i - 1] < 0 <= re[i])
    t0 = brentq(lambda t: np.real(dominant_root(p, t)), grid[k - 1], grid[k], xtol=1e-18,
                rtol=1e-15)
    return t0, float(np.imag(dominant_root(p, t0))) / (2 * np.pi)


def growth(p, t0, periods=40):
    """Growth per period of the peaks of a small transient (1e-4 rad) at `t0`."""
    sysm = System(**dict(p, time_to_peak=t0))
    sysm.w = np.imag(dominant_root(p, t0))

    def top(t, y):
        return y[1]
    top.direction = -1
    T = 2 * np.pi / sysm.w
    sol = solve_ivp(sysm.rates, (0, periods * T), [1e-4, 0, 0, 0], method="DOP853",
                    rtol=RTOL, atol=1e-20, events=top)
    peaks = np.array([s[0] for s in sol.y_events[0]])
    rates = np.diff(np.log(peaks[len(peaks) // 2:]))
    return float(np.mean(rates))


def blended_point(p, settle=400, measure=100, samples=64):
    """A transient from rest under the blended drive: the stroboscope's spread, the mean
    wingbeat frequency and the strokes' spread over the measuring window (`samples` per drive
    period, reversals as events), and the first harmonic over the last drive period."""
    sysm = System(**p)
    sysm.w = sysm.ws  # locked or not, the structural term at the drive's frequency
    Ts = 2 * np.pi / sysm.ws

    def top(t, y):
        return y[1]

    ts = np.arange(settle, settle + measure + 1) * Ts
    sol = solve_ivp(sysm.rates, (0, ts[-1]), [0, 0, 0, 0], method="DOP853", rtol=RTOL,
                    atol=1e-16, t_eval=ts, events=top, dense_output=True)
    strobe = sol.y[:2]
    rev = sol.t_events[0]
    peaks = np.abs(np.array([s[0] for s in sol.y_events[0]]))
    inside = rev >= ts[0]
    rev, peaks = rev[inside], peaks[inside]
    freq = (len(rev) - 1) / (rev[-1] - rev[0]) / 2
    amp = np.mean(peaks)
    t_last = np.linspace(ts[-2], ts[-1], 4097)
    th = sol.sol(t_last)[0]
    phase = sysm.ws * t_last
    weights = np.full(t_last.size, 2.0)
    weights[1:-1:2], weights[0], weights[-1] = 4.0, 1.0, 1.0
    dt = (t_last[1] - t_last[0]) / 3
    a = 2 / Ts * dt * np.sum(weights * th * np.sin(phase))
    b = 2 / Ts * dt * np.sum(weights * th * np.cos(phase))
    return dict(strobe_spread=float(max(np.ptp(strobe[0]) / amp,
                                        np.ptp(strobe[1]) / (amp * sysm.ws))),
                frequency=float(freq), frequency_ratio=float(freq * Ts),
                stroke_spread=float(np.ptp(peaks) / np.mean(peaks)),
                mean_stroke=float(np.mean(peaks)), amplitude=float(np.hypot(a, b)),
                phase=float(np.arctan2(b, a)))


def main():
    tn = natural_period(HAWKMOTH)
    mech = dict(inertia=HAWKMOTH["inertia"], stiffness=HAWKMOTH["stiffness"],
                drag=HAWKMOTH["drag"])
    cases = [(0.0, x) for x in (0.105, 0.11, 0.12, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0)]
    cases += [(0.1, x) for x in (0.13, 0.3, 0.5)]
    points = []
    # finished points are kept in a scratch file beside the fixture, so that a run that fails
    # later does not lose them (removed when the fixture is written)
    scratch = OUT + ".partial"
    done = json.load(open(scratch)) if os.path.exists(scratch) else {}
    for loss, ratio in cases:
        p = dict(mech, loss=loss, gain=GAIN, time_to_peak=ratio * tn, rate_ratio=RHO)
        key = repr(sorted(p.items()))
        if key not in done:
            done[key] = (self_excited_point(p, RTOL), self_excited_point(p, RTOL / 10))
            with open(scratch, "w") as f:
                json.dump(done, f)
        ref, fine = done[key]
        err = {k: abs(ref[k] - fine[k]) / max(abs(fine[k]), 1e-300) for k in ref}
        print(f"loss {loss} t0/Tn {ratio}: f {ref['frequency']:.12g} Hz, amplitude "
              f"{ref['amplitude']:.12g} rad, error {max(err.values()):.1e}", file=sys.stderr)
        points.append(dict(inputs=dict(p, time_to_peak_ratio=ratio), reference=ref, error=err))
    onsets = []
    for loss in (0.0, 0.1):
        p = dict(mech, loss=loss, gain=GAIN, rate_ratio=RHO)
        t0, f0 = onset(p)
        below, above = growth(p, 0.97 * t0), growth(p, 1.03 * t0)
        print(f"loss {loss}: onset t0/Tn {t0 / tn:.15g} at {f0:.12g} Hz, growth {below:.3e} / "
              f"{above:.3e}", file=sys.stderr)
        onsets.append(dict(inputs=p, time_to_peak=t0, frequency=f0, growth_below=below,
                           growth_above=above))
    blended = []
    for kr in (0.2, 0.03):
        p = dict(mech, loss=0.0, gain=GAIN, time_to_peak=0.3 * tn, rate_ratio=RHO,
                 sync_fraction=kr, torque_amplitude=HAWKMOTH["torque_amplitude"],
                 frequency=HAWKMOTH["frequency"])
        ref = blended_point(p)
        print(f"K_r {kr}: {ref}", file=sys.stderr)
        blended.append(dict(inputs=p, reference=ref))
    with open(OUT, "w") as f:
        json.dump(dict(rtol=RTOL, natural_period=tn, points=points, onsets=onsets,
                       blended=blended), f, indent=1)
    os.remove(scratch)


if __name__ == "__main__":
    main()
