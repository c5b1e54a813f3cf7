"""Generate `tests/reference/cubic.json`: an independent scipy reference of the spring-wing
models with a cubic spring, and quasi-static frequency sweeps through a folded response.

Run from the repository root (a few minutes on one core):

    .venv/bin/python tests/reference/cubic.py

scipy and numpy only: nothing of `springwing_jax` is imported. The equations are those of
Lynch, Gau, Sponberg, Gravish, J. R. Soc. Interface (2021) (`docs/model.md` §2) with the spring
torque `k d + k3 d^3` on the deflection `d` (`docs/model.md` §2.6):

    series:   I th'' + Gamma |th'| th' = k d + k3 d^3 + (gamma k / w) d',   d = ph - th
    parallel: I th'' + k th + k3 th^3 + (gamma k / w) th' + Gamma |th'| th' = T0 sin wt

How it differs from the engine, so that agreement means something:

- Integration: adaptive `solve_ivp(DOP853, rtol=1e-12)` in dimensional time from `t = 0`
  (not from a velocity reversal), the first-harmonic and work integrals as extra states, the
  rectified motor work `max(P, 0)` integrated piecewise between the sign changes of the power's
  two factors (terminal events, restarted), no half-wave symmetry assumed.
- Steady states (`points`): a transient of `SETTLE` periods from rest, then Newton on the FULL
  period map with a central-difference Jacobian; the Floquet modulus from that Jacobian.
- Sweeps (`sweeps`): quasi-static, as an experimenter sweeps a rig: at each frequency of a grid
  (up, then down), the state at the end of the previous frequency's last period is carried to
  the next frequency (at `t = 0`, where the motor is at its zero), `SWEEP_SETTLE` periods are
  integrated there, and Newton on the full-period map polishes the orbit the wing settled on.
  So the sweep stays on a stable orbit until that orbit ceases to exist and jumps to the other.

Its own error is measured by a second run of every steady point at `rtol = 1e-13` (`error`).
"""

import json
import os

import numpy as np
from scipy.integrate import solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "cubic.json")
RTOL = 1e-12
SETTLE = 80
SWEEP_SETTLE = 60

# The folded rig: the paper's I = 11.5e-3 kg m^2, k = 0.416 N m/rad series system (docs/model.md
# §1.5) at 30 deg, with a lighter loss and a hardening spring.
RIG = dict(series=True, inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.05,
           drive=np.deg2rad(30.0), cubic=0.1)
SWEEP = np.round(np.arange(1.30, 1.56 + 1e-9, 0.005), 6)


class Rig:
    def __init__(self, series, inertia, stiffness, drag, loss, drive, cubic, frequency):
        self.series = series
        self.I, self.k, self.G, self.g, self.D, self.k3 = (inertia, stiffness, drag, loss,
                                                           drive, cubic)
        self.w = 2 * np.pi * frequency
        self.T = 1 / frequency
        self.cs = loss * stiffness / self.w

    def factors(self, t, th, om):
        """The motor power's two factors: torque and the velocity it works through."""
        if self.series:
            ph, phd = self.D * np.sin(self.w * t), self.D * self.w * np.cos(self.w * t)
            d = ph - th
            return self.k * d + self.k3 * d**3 + self.cs * (phd - om), phd
        return self.D * np.sin(self.w * t), om

    def rates(self, t, y):
        th, om = y[0], y[1]
        torque, vel = self.factors(t, th, om)
        aero = self.G * abs(om) * om
        if self.series:
            acc = (torque - aero) / self.I
            phd = vel
            struct = self.cs * (phd - om) ** 2
        else:
            acc = (torque - self.k * th - self.k3 * th**3 - self.cs * om - aero) / self.I
            struct = self.cs * om**2
        power = torque * vel
        s, c = np.sin(self.w * t), np.cos(self.w * t)
        return [om, acc, th * s, th * c, self.G * abs(om) ** 3, power, max(power, 0.0), struct]

    def run(self, y0, periods, rtol, measure=False):
        """Integrate from `t = 0`; with `measure`, restarted at every sign change of the power's
        factors (the rectified integrand's kinks)."""
        t1 = periods * self.T
        y = np.concatenate([y0, np.zeros(6)])
        if not measure:
            sol = solve_ivp(self.rates, (0.0, t1), y, method="DOP853", rtol=rtol, atol=rtol * 1e-3)
            return sol.y[:, -1]
        t = 0.0
        events = [lambda tt, yy: self.factors(tt, yy[0], yy[1])[0],
                  lambda tt, yy: self.factors(tt, yy[0], yy[1])[1]]
        for e in events:
            e.terminal = True
        while t < t1 - 1e-15 * t1:
            sol = solve_ivp(self.rates, (t, t1), y, method="DOP853", rtol=rtol,
                            atol=rtol * 1e-3, events=events)
            t, y = sol.t[-1], sol.y[:, -1]
            if sol.status == 1:
                # Step just past the kink so that the event does not fire again at once.
                h = 1e-12 * self.T
                sol = solve_ivp(self.rates, (t, t + h), y, method="DOP853", rtol=rtol,
                                atol=rtol * 1e-3)
                t, y = sol.t[-1], sol.y[:, -1]
        return y

    def period_map(self, y, rtol):
        return self.run(y, 1, rtol)[:2]

    def steady(self, y0, rtol):
        """Newton on the full-period map from `y0`; its central-difference Jacobian."""
        y = np.array(y0, float)
        scale = np.array([1.0, self.w])
        for _ in range(20):
            jac = self.jacobian(y, scale, rtol)
            r = self.period_map(y, rtol) - y
            dy = np.linalg.solve(jac - np.eye(2), -r)
            y = y + dy
            if np.all(np.abs(dy) <= 1e-13 * scale * max(1.0, np.max(np.abs(y / scale)))):
                break
        return y, self.jacobian(y, scale, rtol)

    def jacobian(self, y, scale, rtol, rel=1e-6):
        cols = []
        for j in range(2):
            e = np.zeros(2)
            e[j] = rel * scale[j] * max(1.0, abs(y[j]) / scale[j])
            cols.append((self.period_map(y + e, rtol) - self.period_map(y - e, rtol))
                        / (2 * e[j]))
        return np.stack(cols, axis=1)

    def observables(self, y, rtol):
        end = self.run(y, 1, rtol, measure=True)
        a, b = 2 * end[2] / self.T, 2 * end[3] / self.T
        amp = float(np.hypot(a, b))
        return dict(wing_amplitude=amp, phase=float(np.arctan2(b, a)),
                    gain=amp / self.D if self.series else float("nan"),
                    efficiency=float(end[4] / end[6]), work_aero=float(end[4]),
                    work_motor_net=float(end[5]), work_motor_positive=float(end[6]),
                    work_structural=float(end[7]))


def point_set():
    """Steady points on single-valued parts of the response (series hardening and softening,
    parallel hardening), damped enough that a transient from rest settles."""
    out = []
    for f in (0.8, 1.0, 1.8):
        out.append(dict(RIG, frequency=f))
    out.append(dict(RIG, cubic=-0.02, frequency=0.9))
    out.append(dict(series=False, inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1,
                    drive=0.02, cubic=0.3, frequency=1.1))
    return out


def solve(p, rtol, y0=None, settle=SETTLE):
    rig = Rig(**{k: v for k, v in p.items() if k != "frequency"}, frequency=p["frequency"])
    y = rig.run(np.zeros(2) if y0 is None else y0, settle, 1e-10)[:2]
    y, jac = rig.steady(y, rtol)
    obs = rig.observables(y, rtol)
    obs["floquet_modulus"] = float(np.max(np.abs(np.linalg.eigvals(jac))))
    return y, obs


def sweep(direction):
    freqs = SWEEP if direction == "up" else SWEEP[::-1]
    y = None
    rows = []
    for f in freqs:
        p = dict(RIG, frequency=float(f))
        y, obs = solve(p, RTOL, y0=y, settle=SETTLE if y is None else SWEEP_SETTLE)
        rows.append(dict(frequency=float(f), **obs))
        print(direction, f, obs["gain"], obs["floquet_modulus"], flush=True)
    return rows


def main():
    points = []
    for p in point_set():
        y, obs = solve(p, RTOL)
        _, tight = solve(p, 1e-13, y0=y, settle=0)
        err = {k: abs(obs[k] - tight[k]) for k in obs if np.isfinite(obs[k])}
        points.append(dict(parameters=p, observables=obs, error=err))
        print(p, obs, flush=True)
    sweeps = dict(up=sweep("up"), down=sweep("down"))
    with open(OUT, "w") as f:
        json.dump(dict(rtol=RTOL, sweep_settle=SWEEP_SETTLE, rig=RIG, points=points,
                       sweeps=sweeps), f, indent=1)


if __name__ == "__main__":
    main()
