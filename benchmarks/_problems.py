"""The workloads' operating points and the engine's batched solve, shared by the modules."""

import math

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax._integrate import compiler_options

CONFIG = sw.SolverConfig(steps=16)

# W1: the paper's experimental grid (docs/model.md §1.5).
PAPER_INERTIA = (7.0e-3, 11.5e-3, 23.0e-3)
PAPER_STIFFNESS = (0.163, 0.416, 0.632)
PAPER_DRAG = 1.07e-3
PAPER_LOSS = 0.1
PAPER_AMPLITUDE_DEG = tuple(range(10, 66, 5))  # 12 values
PAPER_FREQUENCY_HZ = tuple(round(0.5 + 0.2 * i, 10) for i in range(18))  # 0.5 ... 3.9

# W2: the non-dimensional series efficiency map, 50 x 100 x 20 = 1e5 points.
MAP_SHAPE = (50, 100, 20)
MAP_QUICK_SHAPE = (8, 8, 8)
# On a GPU the same box, 1e6 points (gamma 10x denser): a GPU needs about a million
# independent points in one call to fill it, where two CPU cores are full at 1e4.
GPU_MAP_SHAPE = (50, 100, 200)


def on_accelerator():
    """Whether JAX's default backend is a GPU (or another accelerator), not the CPU."""
    return jax.default_backend() != "cpu"


def map_shape(quick=False):
    """The W2 map's shape for this platform (`--quick`: the smoke size everywhere)."""
    if quick:
        return MAP_QUICK_SHAPE
    return GPU_MAP_SHAPE if on_accelerator() else MAP_SHAPE


def batch_size(cpu, gpu, quick_size=None, quick=False):
    """A workload's batch: `cpu` points on the CPU, `gpu` on an accelerator, `quick_size` with
    `--quick`."""
    if quick and quick_size is not None:
        return quick_size
    return gpu if on_accelerator() else cpu


def paper_grid():
    """Flat fields (dimensional series; motor amplitude in rad) of the 1944-point W1 grid,
    ordered (inertia, stiffness, amplitude, frequency) C-style."""
    i, k, a, f = np.meshgrid(PAPER_INERTIA, PAPER_STIFFNESS, PAPER_AMPLITUDE_DEG,
                             PAPER_FREQUENCY_HZ, indexing="ij")
    n = i.size
    return dict(inertia=i.ravel(), stiffness=k.ravel(), drag=np.full(n, PAPER_DRAG),
                loss=np.full(n, PAPER_LOSS), motor_amplitude=np.deg2rad(a.ravel()),
                frequency=f.ravel())


def map_axes(shape=MAP_SHAPE):
    n_n, n_k, n_g = shape
    return (np.geomspace(0.5, 10.0, n_n), np.linspace(0.3, 3.0, n_k),
            np.linspace(0.0, 0.5, n_g))


def efficiency_map(shape=MAP_SHAPE):
    """Flat `(weis_fogh, reduced_stiffness, loss)` of the W2 map, ordered (N, K_hat, gamma)."""
    n, k, g = np.meshgrid(*map_axes(shape), indexing="ij")
    return dict(weis_fogh=n.ravel(), reduced_stiffness=k.ravel(), loss=g.ravel())


def map_hard_points(shape=MAP_SHAPE):
    """Flat indices of lightly damped map points: gamma = 0, large N, K_hat near (and off)
    the undamped series resonance `sqrt(1 + 4 / N^2)` (docs/model.md §6.1)."""
    ns, ks, gs = map_axes(shape)
    out = []

    def index(i_n, k_value, i_g):
        i_k = int(np.argmin(np.abs(ks - k_value)))
        return int(np.ravel_multi_index((i_n, i_k, i_g), shape))

    top = len(ns) - 1
    mid = int(np.argmin(np.abs(ns - 5.0)))
    out.append(index(top, math.sqrt(1 + 4 / ns[top] ** 2), 0))  # N = 10 at resonance
    out.append(index(top, 0.5, 0))  # N = 10, far below resonance
    out.append(index(mid, math.sqrt(1 + 4 / ns[mid] ** 2), 0))  # N ~ 5 at resonance
    out.append(index(top, 1.5, 0))  # N = 10 above resonance
    return list(dict.fromkeys(out))


def take(fields, idx):
    return {k: np.asarray(v)[idx] for k, v in fields.items()}


def point_list(fields):
    """Dict of arrays -> list of dicts of floats."""
    n = len(next(iter(fields.values())))
    return [{k: float(v[i]) for k, v in fields.items()} for i in range(n)]


def series_model(fields):
    return sw.SeriesSpringWing(**{k: jnp.asarray(np.asarray(v, dtype=np.float64))
                                  for k, v in fields.items()})


def nondimensional_model(fields):
    return sw.NondimensionalSeries(**{k: jnp.asarray(np.asarray(v, dtype=np.float64))
                                      for k, v in fields.items()})


def _solve(model):
    return jax.vmap(lambda m: sw.solve_point(m, CONFIG))(model)


solve_batch = jax.jit(_solve)
"""`jit(vmap(solve_point))` with the default `SolverConfig(steps=16)`."""

solve_batch_tuned = jax.jit(_solve, compiler_options=compiler_options() or None)
"""`solve_batch` compiled with the engine's `compiler_options()` (on a CPU: 512-bit vectors,
results bitwise the same; W2R measures what they buy): the W2 engine."""


def nondimensional_as_series(fields, forcing_amplitude):
    """Dimensional series fields (I = 1, w = 1) of non-dimensional points driven at the engine's
    solved motor amplitude `A`, for the reference and the baselines (as
    `_reference.nondimensional_params`, vectorised)."""
    n = np.asarray(fields["weis_fogh"], dtype=np.float64)
    return dict(inertia=np.ones_like(n),
                stiffness=np.asarray(fields["reduced_stiffness"], dtype=np.float64),
                drag=1.0 / n, loss=np.asarray(fields["loss"], dtype=np.float64),
                motor_amplitude=np.asarray(forcing_amplitude, dtype=np.float64),
                frequency=np.full_like(n, 1 / (2 * math.pi)))
