"""Make the synthetic flapper recordings in `examples/trials/` (for the worked example of
`docs/tutorials/measured-trials.md`).

The rig is the paper's series system (Lynch et al. 2021: I = 11.5e-3 kg m^2, k = 0.416 N m/rad,
Gamma = 1.07e-3 N m s^2) with a spring loss factor gamma = 0.1, PLUS a small Coulomb friction
torque in the wing bearing that the model does not have (0.004 N m, smoothed over 0.05 rad/s):
the paper attributes its measured gains falling below the simulated ones to such friction, and
the example shows the same. Each trial starts from rest and is integrated with scipy's DOP853
(no springwing-jax code), then recorded as a lab rig would: 250 Hz sampling with 20 us timestamp
jitter, 0.03 deg sensor noise, a 4096-count encoder, saved as whitespace-separated milliseconds
and counts without a header, named `rig_A<deg>_f<Hz>.txt`.

    python examples/make_trials.py      # rewrites examples/trials/ (deterministic seed)
"""

from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

INERTIA, STIFFNESS, DRAG, LOSS = 11.5e-3, 0.416, 1.07e-3, 0.1
FRICTION, FRICTION_SPEED = 0.004, 0.05  # N m, rad/s (unmodelled by the engine)
AMPLITUDES = (15.0, 30.0, 45.0)  # deg
FREQUENCIES = tuple(round(f, 2) for f in np.arange(0.5, 1.65, 0.1))  # Hz
DURATION, RATE = 10.0, 250.0  # s, Hz
COUNTS_PER_REV = 4096


def record(amp_deg, frequency, rng):
    w = 2 * np.pi * frequency
    ph0 = np.deg2rad(amp_deg)
    c_struct = LOSS * STIFFNESS / w

    def rhs(t, y):
        th, om = y
        ph, phd = ph0 * np.sin(w * t), ph0 * w * np.cos(w * t)
        torque = STIFFNESS * (ph - th) + c_struct * (phd - om)
        torque -= DRAG * abs(om) * om + FRICTION * np.tanh(om / FRICTION_SPEED)
        return [om, torque / INERTIA]

    n = int(DURATION * RATE)
    t = np.arange(n) / RATE + rng.normal(0.0, 20e-6, n)
    t[0] = abs(t[0])
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], method="DOP853", rtol=1e-9, atol=1e-12,
                    dense_output=True)

    def encoder(angle):
        deg = np.rad2deg(angle) + rng.normal(0.0, 0.03, n)
        return np.round(deg / 360.0 * COUNTS_PER_REV).astype(int)

    return np.c_[t * 1e3, encoder(ph0 * np.sin(w * t)), encoder(sol.sol(t)[0])]


def main():
    folder = Path(__file__).parent / "trials"
    folder.mkdir(exist_ok=True)
    for old in folder.glob("rig_*.txt"):
        old.unlink()
    rng = np.random.default_rng(2021)
    for amp in AMPLITUDES:
        for f in FREQUENCIES:
            path = folder / f"rig_A{amp:g}_f{f:g}.txt"
            header = (f"# synthetic trial: motor {amp:g} deg at {f:g} Hz; columns: time (ms), "
                      f"motor (counts), wing (counts), {COUNTS_PER_REV} counts/rev")
            np.savetxt(path, record(amp, f, rng), fmt="%.3f %d %d", header=header, comments="")
    print(f"wrote {len(AMPLITUDES) * len(FREQUENCIES)} trials to {folder}")


if __name__ == "__main__":
    main()
