"""W6: the interactive CLI commands as a user runs them: `springwing point`, `resonance`,
`optimise` (non-dimensional and dimensional), `step` and `point --flow-speed`, each as a
subprocess, cold and warm.

Every command runs three times in a row with one fresh temporary `SPRINGWING_CACHE_DIR`: run 1
finds an empty cache (it traces, exports the pre-traced function and compiles), runs 2 and 3
find it warm (they deserialise the exported function and load the compiled executable); the
warm figure is the faster of runs 2 and 3. Wall and CPU time (user + system of the child) are
both recorded: on a loaded machine the CPU time is the steadier figure. `import springwing_jax`
alone is timed the same way, since it is the floor of every command.

Targets: every command < 3 s warm and < 15 s cold (wall). `SPRINGWING_W6_COMMANDS=step,point`
(names as in `COMMANDS`) runs a selection. The 1-minute load average before each run is
recorded with it.
"""

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from ._harness import row, target

NAME = "W6"

COMMANDS = {
    "point": ["point", "--inertia", "1.15e-2", "--stiffness", "0.416", "--drag", "1.07e-3",
              "--loss", "0.1", "--motor-amplitude", "40", "--frequency", "1.0", "--json"],
    "resonance": ["resonance", "--inertia", "1.15e-2", "--stiffness", "0.416", "--drag",
                  "1.07e-3", "--loss", "0.1", "--motor-amplitude", "40", "--json"],
    "optimise (non-dimensional)": ["optimise", "--weis-fogh", "3", "--loss", "0.1", "--json"],
    "optimise (dimensional)": ["optimise", "--inertia", "1.15e-2", "--drag", "1.07e-3",
                               "--loss", "0.1", "--motor-amplitude", "40", "--frequency", "0.9",
                               "--json"],
    "step": ["step", "--inertia", "1.15e-2", "--stiffness", "0.416", "--drag", "1.07e-3",
             "--loss", "0.1", "--motor-amplitude", "30", "--frequency", "1",
             "--to-motor-amplitude", "40", "--json"],
    "point --flow-speed": ["point", "--inertia", "1.15e-2", "--stiffness", "0.416", "--drag",
                           "1.07e-3", "--loss", "0.1", "--motor-amplitude", "30", "--frequency",
                           "1", "--flow-speed", "0.3", "--flow-radius", "0.07", "--json"],
}
RUNS = 3


def _springwing():
    exe = Path(sys.executable).with_name("springwing")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "springwing_jax.cli"]


def _timed(cmd, env):
    """(wall s, child CPU s) of one subprocess run; raises if it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def run(ctx):
    rows, targets, details = [], [], {}
    base_env = dict(os.environ)
    base_env.pop("XLA_FLAGS", None)
    imp = [_timed([sys.executable, "-c", "import springwing_jax"], base_env) for _ in range(2)]
    details["import_springwing_jax"] = dict(wall_s=min(w for w, _ in imp),
                                            cpu_s=min(c for _, c in imp))
    commands = dict(list(COMMANDS.items())[:2]) if ctx.quick else COMMANDS
    chosen = os.environ.get("SPRINGWING_W6_COMMANDS")  # e.g. "step,point --flow-speed"
    if chosen:
        commands = {k: v for k, v in COMMANDS.items()
                    if k in {c.strip() for c in chosen.split(",")}}
    for name, args in commands.items():
        cache = Path(ctx.tmpdir) / f"w6-cache-{name.split()[0]}-{len(details)}"
        env = dict(base_env, SPRINGWING_CACHE_DIR=str(cache))
        ctx.log(f"W6: `springwing {name}`, {RUNS} runs from an empty cache ...")
        runs, loads = [], []
        for _ in range(RUNS):
            loads.append(os.getloadavg()[0])
            runs.append(_timed(_springwing() + args, env))
        cold, warm = runs[0], min(runs[1:])
        warm_load = loads[1 + runs[1:].index(warm)]
        details[name] = dict(runs=[dict(wall_s=w, cpu_s=c, load_1min_before=ld)
                                   for (w, c), ld in zip(runs, loads)])
        for label, (w, c), ld in (("cold cache", cold, loads[0]),
                                  ("warm cache", warm, warm_load)):
            rows.append(row(NAME, f"`springwing {name}` subprocess ({label})", points=1,
                            seconds=w, cpu_s=c, note=f"CPU {c:.2f} s, load {ld:.1f}"))
        targets.append(target(f"W6 `springwing {name}` warm (s)", "< 3", warm[0], warm[0] < 3,
                              note=f"CPU {warm[1]:.2f} s, load {warm_load:.1f}"))
        targets.append(target(f"W6 `springwing {name}` cold (s)", "< 15", cold[0], cold[0] < 15,
                              note=f"CPU {cold[1]:.2f} s, load {loads[0]:.1f}"))
    imp = details["import_springwing_jax"]
    rows.append(row(NAME, "`python -c 'import springwing_jax'` (the floor)", points=1,
                    seconds=imp["wall_s"], cpu_s=imp["cpu_s"], note=f"CPU {imp['cpu_s']:.2f} s"))
    return dict(rows=rows, details=details, targets=targets)
