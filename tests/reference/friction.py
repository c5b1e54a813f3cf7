"""Generate `tests/reference/friction.json`: an independent scipy reference of the spring-wing
models with Coulomb bearing friction.

Run from the repository root (a few minutes on one core):

    .venv/bin/python tests/reference/friction.py

scipy and numpy only: nothing of `springwing_jax` is imported. The equations are those of
Lynch, Gau, Sponberg, Gravish, J. R. Soc. Interface (2021) (`docs/model.md` §2) with a Coulomb
friction torque `f sign(th')` on the wing (`docs/model.md` §2.5):

    series:   I th'' + Gamma |th'| th' + f sign(th') = k (ph - th) + (gamma k / w)(ph' - th')
    parallel: I th'' + k th + (gamma k / w) th' + Gamma |th'| th' + f sign(th') = T0 sin wt

How it differs from the engine, so that agreement means something:

- The friction is handled as the hybrid system it is, with no assumption about the orbit: a
  mode `+1`, `-1` (sliding) or `0` (stuck). Sliding ends at a velocity zero (a terminal
  `solve_ivp` event); there the wing slides on in the direction of the net torque of
  everything else, `R`, if `|R| > f`, and sticks otherwise; a stuck wing keeps its angle until
  `|R| = f` (an event), then slides along `R`. So the reference sticks where the physics does.
- Steady state by Newton on the FULL-period map `y(0) -> y(T)` (no half-wave symmetry), with a
  central-difference Jacobian, from a transient of `SETTLE` periods from rest.
- Integration: adaptive `solve_ivp(DOP853, rtol=1e-12)` in dimensional time, restarted at every
  mode change and at every sign change of the motor power's factors (events, and the known
  zeros of the drive), so that each piece is smooth; the Fourier and work integrals are extra
  states; `max(P, 0)` per piece.
- Floquet modulus: the largest `|eigenvalue|` of that central-difference Jacobian at the orbit
  (its error is about `rtol / step`, 1e-6).
- Sticking: the total time per period the wing spends stuck (`stuck_fraction` of the period).

Its own error is measured by a second run of every point at `rtol = 1e-13`: the per-point
differences are stored (`error`).
"""

import json
import os
import sys

import numpy as np
from scipy.integrate import solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "friction.json")
RTOL = 1e-12
SETTLE = 60
ACCEPT = 1e-11


class Rig:
    """One dimensional system with friction `f` (N m); `series` or parallel."""

    def __init__(self, series, inertia, stiffness, drag, loss, drive, frequency, friction):
        self.series = series
        self.I, self.k, self.G, self.g = inertia, stiffness, drag, loss
        self.D, self.freq, self.f = drive, frequency, friction
        self.w = 2 * np.pi * frequency
        self.T = 1 / frequency
        self.cs = loss * stiffness / self.w

    def rest_torque(self, t, th, om):
        """Every torque on the wing but the friction's, and the motor torque and the velocity
        the motor works through: `(R * I, T_motor, motor_velocity)`."""
        if self.series:
            ph, phd = self.D * np.sin(self.w * t), self.D * self.w * np.cos(self.w * t)
            motor = self.k * (ph - th) + self.cs * (phd - om)
            return motor - self.G * abs(om) * om, motor, phd
        motor = self.D * np.sin(self.w * t)
        return motor - self.k * th - self.cs * om - self.G * abs(om) * om, motor, om

    def rates(self, t, y, mode):
        th, om = y[0], y[1]
        if mode == 0:
            om = 0.0
        net, motor, mvel = self.rest_torque(t, th, om)
        acc = 0.0 if mode == 0 else (net - self.f * mode) / self.I
        power = motor * mvel
        if self.series:
            struct = self.cs * (self.D * self.w * np.cos(self.w * t) - om) ** 2
        else:
            struct = self.cs * om**2
        return [om, acc,
                th * np.sin(self.w * t), th * np.cos(self.w * t),
                self.G * abs(om) ** 3, power, max(power, 0.0), struct, self.f * abs(om)]

    def mode_at(self, t, th, om):
        if om != 0.0:
            return int(np.sign(om))
        net = self.rest_torque(t, th, 0.0)[0]
        return int(np.sign(net)) if abs(net) > self.f else 0

    def run(self, t0, t1, y0, measure=False):
        """Integrate from `(th, om) = y0` at `t0` to `t1`; returns the end state, and with
        `measure` the whole augmented state (integrals from `t0`) and the time stuck."""
        y = np.concatenate([np.asarray(y0, float), np.zeros(7)])
        t = t0
        mode = self.mode_at(t, y[0], y[1])
        stuck = 0.0
        # The known zeros of the motor power's drive factor, ph' (series) or sin wt
        # (parallel), split the pieces: `max(P, 0)` has a kink there. (Its kinks at the zeros
        # of the motor torque are left to the step control.)
        quarter = self.T / 4
        first = 1 if self.series else 0
        known = [quarter * n for n in range(first, int(4 * t1 / self.T) + 3, 2)]
        scale = max(abs(y[0]), 1e-3)
        atol = 1e-3 * RTOL * scale * np.array([1, self.w, self.T, self.T] + [1e3] * 5)
        while t < t1 - 1e-15 * self.T:
            nxt = min([k for k in known if k > t + 1e-13 * self.T] + [t1])
            if mode != 0:
                def event(tt, yy):
                    return yy[1]
                event.direction = -mode
            else:
                def event(tt, yy):
                    return abs(self.rest_torque(tt, yy[0], 0.0)[0]) - self.f
                event.direction = 1
            event.terminal = True
            sol = solve_ivp(lambda tt, yy: self.rates(tt, yy, mode), (t, nxt), y,
                            method="DOP853", rtol=RTOL, atol=atol, events=[event])
            if sol.status < 0:
                raise RuntimeError(sol.message)
            y_new, t_new = sol.y[:, -1].copy(), sol.t[-1]
            if mode == 0:
                stuck += t_new - t
            if sol.status == 1:
                y_new[1] = 0.0
                net = self.rest_torque(t_new, y_new[0], 0.0)[0]
                if mode == 0:  # |R| = f: the wing breaks away along R
                    mode = int(np.sign(net))
                else:  # a velocity zero: slides on along R, or sticks
                    mode = int(np.sign(net)) if abs(net) > self.f else 0
            t, y = t_new, y_new
        if measure:
            return y, stuck
        return y[:2]

    def period_map(self, y):
        return self.run(0.0, self.T, y)

    def steady(self):
        y = np.zeros(2)
        for _ in range(SETTLE):
            y = self.period_map(y)
        scale = np.array([max(abs(y[0]), 1e-6), max(abs(y[1]), 1e-6 * self.w)])
        for _ in range(12):
            r = self.period_map(y) - y
            if np.all(np.abs(r) <= ACCEPT * scale):
                break
            jac = self.jacobian(y, scale)
            y = y - np.linalg.solve(jac - np.eye(2), r)
        else:
            raise RuntimeError("Newton did not converge")
        return y, self.jacobian(y, scale)

    def jacobian(self, y, scale, rel=1e-6):
        cols = []
        for i in range(2):
            h = rel * scale[i]
            e = np.zeros(2)
            e[i] = h
            cols.append((self.period_map(y + e) - self.period_map(y - e)) / (2 * h))
        return np.stack(cols, axis=1)

    def observables(self):
        y, jac = self.steady()
        out, stuck = self.run(0.0, self.T, y, measure=True)
        a = out[2] * 2 / self.T
        b = out[3] * 2 / self.T
        amp = float(np.hypot(a, b))
        w_aero, w_net, w_pos, w_struct, w_fric = out[4:9]
        res = dict(amplitude=amp, phase=float(np.arctan2(b, a)),
                   efficiency=float(w_aero / w_pos), work_aero=float(w_aero),
                   work_structural=float(w_struct), work_motor_net=float(w_net),
                   work_motor_positive=float(w_pos), work_friction=float(w_fric),
                   floquet_modulus=float(np.max(np.abs(np.linalg.eigvals(jac)))),
                   stuck_fraction=float(stuck / self.T))
        if self.series:
            res["gain"] = amp / self.D
        return res


PAPER = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1)


def point_set():
    """The systems: the paper's series rig (30 deg) across resonance, undamped and damped, and a
    parallel rig, each at two frictions; a low-frequency series point whose wing clearly sticks,
    and a parallel one."""
    pts = []
    for freq, friction in ((0.6, 0.004), (0.93, 0.004), (1.5, 0.004), (0.93, 0.02),
                           (1.5, 0.02)):
        pts.append(dict(model="series", **PAPER, motor_amplitude=float(np.deg2rad(30.0)),
                        frequency=freq, friction=friction))
    pts.append(dict(model="series", **dict(PAPER, loss=0.0), motor_amplitude=float(
        np.deg2rad(30.0)), frequency=1.2, friction=0.01))
    for freq, friction in ((0.6, 0.004), (0.95, 0.004), (1.5, 0.01)):
        pts.append(dict(model="parallel", **PAPER, torque_amplitude=0.05, frequency=freq,
                        friction=friction))
    # Sticking: a slow series drive (the spring barely deflects at the reversals) and a weak
    # parallel one.
    pts.append(dict(model="series", **PAPER, motor_amplitude=float(np.deg2rad(30.0)),
                    frequency=0.2, friction=0.02))
    pts.append(dict(model="parallel", **PAPER, torque_amplitude=0.05, frequency=0.3,
                    friction=0.03))
    # 2% either side of the friction at which these two start to stick (the engine's
    # threshold, 0.0049173 and 0.0023067 N m): the reference must show no stuck time below it
    # and some above it.
    for friction in (0.00482, 0.00502):
        pts.append(dict(model="series", **PAPER, motor_amplitude=float(np.deg2rad(30.0)),
                        frequency=0.2, friction=friction))
    for friction in (0.00226, 0.00235):
        pts.append(dict(model="parallel", **PAPER, torque_amplitude=0.05, frequency=0.3,
                        friction=friction))
    return pts


def rig_of(p):
    drive = p["motor_amplitude"] if p["model"] == "series" else p["torque_amplitude"]
    return Rig(p["model"] == "series", p["inertia"], p["stiffness"], p["drag"], p["loss"],
               drive, p["frequency"], p["friction"])


def main():
    global RTOL
    points = []
    for p in point_set():
        rig = rig_of(p)
        ref = rig.observables()
        RTOL, saved = 1e-13, RTOL
        tight = rig.observables()
        RTOL = saved
        err = {k: abs(tight[k] - ref[k]) for k in ref}
        points.append(dict(inputs=p, reference=ref, error=err))
        print(p["model"], p["frequency"], p["friction"],
              {k: f"{v:.10g}" for k, v in ref.items()}, file=sys.stderr)
    with open(OUT, "w") as f:
        json.dump(dict(rtol=RTOL, points=points), f, indent=1)


if __name__ == "__main__":
    main()
