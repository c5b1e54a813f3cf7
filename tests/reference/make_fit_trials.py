"""Make the synthetic trials of `tests/test_fit.py`: a series rig of known parameters, integrated
by scipy (no springwing-jax code), recorded as a lab rig would record it.

    .venv/bin/python tests/reference/make_fit_trials.py            # both sets, about 1 minute
    .venv/bin/python tests/reference/make_fit_trials.py --seed 7 --out /tmp/trials  # one more

The rig is the paper's series system (Lynch et al. 2021: I = 11.5e-3 kg m^2, k = 0.416 N m/rad,
Gamma = 1.07e-3 N m s^2) with a loss factor gamma = 0.1, written here from its equation

    I th'' + Gamma |th'| th' + f_c sign(th') = k (ph - th) + (gamma k / w)(ph' - th'),
    ph = ph0 sin(w t),

with an exact Coulomb bearing friction `f_c` (0 in `fit_trials/`, 0.004 N m in
`fit_trials_friction/`): each stretch between velocity reversals is one `solve_ivp(DOP853,
rtol=1e-10)` with the friction's sign fixed, the reversal located by an event; a reversal at
which the spring and structural torque cannot overcome the friction would stick, and the script
refuses such a drive. Each drive (3 motor amplitudes x 10 frequencies) starts from rest and
runs `SETTLE` seconds unrecorded, so the start-up transient has died out (a lab records a
settled rig); then `DURATION` seconds are recorded at `RATE` with 20 us timestamp jitter, 0.03
deg sensor noise and a 4096-count encoder, saved as milliseconds and counts (the format of
`examples/trials/`), named `trial_A<deg>_f<Hz>.txt`, with `truth.json` of the parameters and
of each trial's noise-free first harmonic (gain and phase of the wing relative to the motor over
the recorded whole periods), against which the measured values and their standard errors are
checked without the engine.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

INERTIA, STIFFNESS, DRAG, LOSS = 11.5e-3, 0.416, 1.07e-3, 0.1
AMPLITUDES = (15.0, 30.0, 45.0)  # deg
FREQUENCIES = tuple(round(0.6 + 0.1 * i, 2) for i in range(10))  # Hz, 0.6-1.5
SETTLE, DURATION, RATE = 60.0, 7.0, 200.0  # s, s, Hz
JITTER, NOISE, COUNTS_PER_REV = 20e-6, 0.03, 4096  # s, deg, counts
HERE = Path(__file__).resolve().parent
SETS = {"fit_trials": (0.0, 2030), "fit_trials_friction": (0.004, 2031)}


def trajectory(amp_deg, frequency, friction, t_end):
    """Dense solution pieces `[(t0, t1, sol)]` of the rig from rest over `[0, t_end]`."""
    w = 2 * np.pi * frequency
    ph0 = np.deg2rad(amp_deg)
    c_struct = LOSS * STIFFNESS / w

    def drive_torque(t, th, om):
        ph, phd = ph0 * np.sin(w * t), ph0 * w * np.cos(w * t)
        return STIFFNESS * (ph - th) + c_struct * (phd - om)

    def rhs(t, y, sign):
        th, om = y
        return [om, (drive_torque(t, th, om) - DRAG * abs(om) * om - friction * sign) / INERTIA]

    pieces, t, y = [], 0.0, np.array([0.0, 0.0])
    while t < t_end:
        torque = drive_torque(t, y[0], y[1])
        if y[1] != 0.0:
            sign = np.sign(y[1])
        elif abs(torque) > friction:
            sign = np.sign(torque)
        elif friction > 0:
            raise ValueError(f"{amp_deg:g} deg, {frequency:g} Hz: the wing sticks at t = {t:.4g} s")
        else:
            sign = 0.0
        def reversal(t, y, sign):
            return y[1]

        reversal.terminal, reversal.direction = True, -sign  # not the start's own zero
        sol = solve_ivp(rhs, (t, t_end), y, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True, events=reversal if friction > 0 else None,
                        args=(sign,))
        if sol.status == 1 and sol.t_events[0].size:
            t_new = float(sol.t_events[0][0])
            if t_new <= t:  # the event at the piece's own start
                raise ValueError("no progress at a reversal")
            y = np.array([sol.y_events[0][0][0], 0.0])
        else:
            t_new, y = float(sol.t[-1]), sol.y[:, -1]
        pieces.append((t, t_new, sol.sol))
        t = t_new
    return pieces


def record(amp_deg, frequency, friction, rng):
    n = int(DURATION * RATE)
    t_rec = np.arange(n) / RATE + rng.normal(0.0, JITTER, n)
    t_rec[0] = abs(t_rec[0])
    t_rec = np.sort(t_rec)
    pieces = trajectory(amp_deg, frequency, friction, SETTLE + t_rec[-1] + 1e-3)
    t = SETTLE + t_rec
    wing = np.empty(n)
    for t0, t1, sol in pieces:
        inside = (t >= t0) & (t <= t1)
        if inside.any():
            wing[inside] = sol(t[inside])[0]
    motor = np.deg2rad(amp_deg) * np.sin(2 * np.pi * frequency * t)

    def encoder(angle):
        deg = np.rad2deg(angle) + rng.normal(0.0, NOISE, n)
        return np.round(deg / 360.0 * COUNTS_PER_REV).astype(int)

    return np.c_[t_rec * 1e3, encoder(motor), encoder(wing)], first_harmonic(
        pieces, amp_deg, frequency, SETTLE, SETTLE + t_rec[-1])


def first_harmonic(pieces, amp_deg, frequency, t0, t1):
    """`(gain, phase)` of the noise-free wing over the whole periods in `[t0, t1]`: the
    least-squares `A sin(w t + psi)` (with an offset) on a fine grid, relative to the motor
    `ph0 sin(w t)`."""
    w = 2 * np.pi * frequency
    periods = int(np.floor((t1 - t0) * frequency))
    t = t0 + np.linspace(0.0, periods / frequency, periods * 400, endpoint=False)
    wing = np.empty_like(t)
    for a, b, sol in pieces:
        inside = (t >= a) & (t <= b)
        if inside.any():
            wing[inside] = sol(t[inside])[0]
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (s, c, _), *_ = np.linalg.lstsq(basis, wing, rcond=None)
    return float(np.hypot(s, c) / np.deg2rad(amp_deg)), float(np.arctan2(c, s))


def write_set(folder, friction, seed):
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("trial_*.txt"):
        old.unlink()
    rng = np.random.default_rng(seed)
    response = {}
    for amp in AMPLITUDES:
        for f in FREQUENCIES:
            header = (f"# synthetic trial: motor {amp:g} deg at {f:g} Hz, settled {SETTLE:g} s; "
                      f"columns: time (ms), motor (counts), wing (counts), {COUNTS_PER_REV} "
                      "counts/rev")
            name = f"trial_A{amp:g}_f{f:g}.txt"
            rows, (gain, phase) = record(amp, f, friction, rng)
            np.savetxt(folder / name, rows, fmt="%.3f %d %d", header=header, comments="")
            response[name] = {"gain": gain, "phase": phase}
    truth = dict(inertia=INERTIA, stiffness=STIFFNESS, drag=DRAG, loss=LOSS, friction=friction,
                 seed=seed, settle=SETTLE, duration=DURATION, rate=RATE, jitter=JITTER,
                 noise_deg=NOISE, counts_per_rev=COUNTS_PER_REV,
                 response_note="noise-free first harmonic of the wing relative to the motor over "
                               "the recorded whole periods (least squares on a fine grid)",
                 response=response)
    (folder / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")
    print(f"wrote {len(AMPLITUDES) * len(FREQUENCIES)} trials to {folder}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, help="one set with this noise seed")
    parser.add_argument("--friction", type=float, default=0.0, help="N m (with --seed)")
    parser.add_argument("--out", type=Path, help="folder of that set (with --seed)")
    args = parser.parse_args()
    if args.seed is not None:
        write_set(args.out or HERE / f"fit_trials_seed{args.seed}", args.friction, args.seed)
        return
    for name, (friction, seed) in SETS.items():
        write_set(HERE / name, friction, seed)


if __name__ == "__main__":
    main()
