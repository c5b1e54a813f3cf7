"""springwing-jax: fast, exact and differentiable spring-wing flapping-flight physics.

Importing the package enables JAX's float64 mode (`jax_enable_x64`): the steady-state solves
reach 1e-8 relative accuracy, which float32 cannot represent.
"""

import importlib.metadata

import jax

jax.config.update("jax_enable_x64", True)

from . import closed_forms as closed_forms  # noqa: E402
from . import physics as physics  # noqa: E402
from ._canonical import CanonicalOscillator as CanonicalOscillator  # noqa: E402
from ._observables import PeriodObservables as PeriodObservables  # noqa: E402
from ._observables import period_observables as period_observables  # noqa: E402
from ._point import PointResult as PointResult  # noqa: E402
from ._point import point_timeseries as point_timeseries  # noqa: E402
from ._point import solve_point as solve_point  # noqa: E402
from ._point import solve_point_jit as solve_point_jit  # noqa: E402
from ._point import solve_steady_state as solve_steady_state  # noqa: E402
from ._steady import STATUS_MESSAGES as STATUS_MESSAGES  # noqa: E402
from ._steady import SolverConfig as SolverConfig  # noqa: E402
from ._steady import SteadyState as SteadyState  # noqa: E402
from ._steady import steady_state as steady_state  # noqa: E402
from .models import AbstractSpringWing as AbstractSpringWing  # noqa: E402
from .models import NondimensionalParallel as NondimensionalParallel  # noqa: E402
from .models import NondimensionalSeries as NondimensionalSeries  # noqa: E402
from .models import ParallelSpringWing as ParallelSpringWing  # noqa: E402
from .models import SeriesSpringWing as SeriesSpringWing  # noqa: E402

try:
    __version__ = importlib.metadata.version("springwing-jax")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"
