"""The spring-wing models, one per file."""

from ._base import AbstractSpringWing as AbstractSpringWing
from ._base import ParameterError as ParameterError
from ._base import parameters as parameters
from .nondimensional import NondimensionalParallel as NondimensionalParallel
from .nondimensional import NondimensionalSeries as NondimensionalSeries
from .parallel import ParallelSpringWing as ParallelSpringWing
from .series import SeriesSpringWing as SeriesSpringWing
from .stretch import StretchActivation as StretchActivation
