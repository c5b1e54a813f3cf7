"""The engine's steady state at each trial's fitted drive, one compiled batch.

Lynch et al. (2021, "Simulation") simulate the rig with its measured parameters at the
experiments' drives; here every trial is simulated at the motor amplitude and frequency its sine
fit found, by `solve_point` under `jax.jit(jax.vmap(...))`. Batches are padded to a power of two
(at least 8) so a few compiled shapes serve every folder size.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._point import solve_point
from .._steady import SolverConfig
from ..models import SeriesSpringWing


@functools.cache
def _batched(config):
    return jax.jit(jax.vmap(lambda m: solve_point(m, config)))


def simulate_drives(rig, motor_amplitude, frequency, config=SolverConfig()):
    """`PointResult` (numpy leaves) of `rig` at each drive.

    **Arguments:**

    - `rig`: the `Rig`.
    - `motor_amplitude`, `frequency`: 1-D arrays of drives (rad, Hz), one per trial.
    - `config`: the engine's `SolverConfig`.
    """
    amp = np.asarray(motor_amplitude, dtype=np.float64)
    freq = np.asarray(frequency, dtype=np.float64)
    n = len(amp)
    size = max(8, 1 << (n - 1).bit_length())

    def pad(x):
        return jnp.asarray(np.concatenate([x, np.full(size - n, x[0])]))

    def full(value):
        return jnp.full(size, value, dtype=jnp.float64)

    model = SeriesSpringWing(full(rig.inertia), full(rig.stiffness), full(rig.drag),
                             full(rig.loss), pad(amp), pad(freq))
    result = jax.device_get(_batched(config)(model))
    return jax.tree.map(lambda x: np.asarray(x)[:n], result)
