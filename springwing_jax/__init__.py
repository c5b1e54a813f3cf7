"""springwing-jax: fast, exact and differentiable spring-wing flapping-flight physics.

Implements the spring-wing models of Lynch, Gau, Sponberg and Gravish, "Dimensional analysis of
spring-wing systems reveals performance metrics for resonant flapping-wing flight", J. R. Soc.
Interface (2021); the model, conventions and numerical method are in docs/model.md.

Importing the package enables JAX's float64 mode (`jax_enable_x64`): the steady-state solves
reach 1e-8 relative accuracy, which float32 cannot represent.

The public API follows one rule: functions take a model and return an `equinox.Module` result;
none is jitted; each has an `equinox.filter_jit` twin named `<name>_jit`, which traces the numbers
inside its model arguments, Python floats included (`_twins.py`), so a new value does not compile a
new program.
"""

import importlib.metadata

import jax

jax.config.update("jax_enable_x64", True)

from . import closed_forms as closed_forms  # noqa: E402
from . import continuation as continuation  # noqa: E402
from . import dynamics as dynamics  # noqa: E402
from . import physics as physics  # noqa: E402
from ._integrate import compiler_options as compiler_options  # noqa: E402
from ._observable import Observable as Observable  # noqa: E402
from ._observable import observables as observables  # noqa: E402
from ._onset import onset_time_to_peak as onset_time_to_peak  # noqa: E402
from ._optimise import MinimumGradient as MinimumGradient  # noqa: E402
from ._optimise import StiffnessOptimum as StiffnessOptimum  # noqa: E402
from ._optimise import efficiency_gradient as efficiency_gradient  # noqa: E402
from ._optimise import minimum_gradient_stiffness as minimum_gradient_stiffness  # noqa: E402
from ._optimise import minimum_gradient_stiffness_jit as minimum_gradient_stiffness_jit  # noqa: E402,E501
from ._optimise import optimal_stiffness as optimal_stiffness  # noqa: E402
from ._optimise import optimal_stiffness_jit as optimal_stiffness_jit  # noqa: E402
from ._point import PointResult as PointResult  # noqa: E402
from ._point import point_timeseries as point_timeseries  # noqa: E402
from ._point import solve_point as solve_point  # noqa: E402
from ._point import solve_point_jit as solve_point_jit  # noqa: E402
from ._resonance import PAPER_FREQUENCIES as PAPER_FREQUENCIES  # noqa: E402
from ._resonance import BranchResonance as BranchResonance  # noqa: E402
from ._resonance import Resonance as Resonance  # noqa: E402
from ._resonance import polyfit_resonance as polyfit_resonance  # noqa: E402
from ._resonance import resonance as resonance  # noqa: E402
from ._resonance import resonance_jit as resonance_jit  # noqa: E402
from ._resonance import sampled_gains as sampled_gains  # noqa: E402
from ._selfexcited import Regime as Regime  # noqa: E402
from ._selfexcited import SelfExcitedResult as SelfExcitedResult  # noqa: E402
from ._selfexcited import regime_name as regime_name  # noqa: E402
from ._selfexcited import solve_self_excited as solve_self_excited  # noqa: E402
from ._selfexcited import solve_self_excited_gathered as solve_self_excited_gathered  # noqa: E402,E501
from ._selfexcited import solve_self_excited_jit as solve_self_excited_jit  # noqa: E402
from ._steady import SolverConfig as SolverConfig  # noqa: E402
from ._steady import Status as Status  # noqa: E402
from ._steady import SteadyState as SteadyState  # noqa: E402
from ._steady import steady_state as steady_state  # noqa: E402
from .dynamics import AmplitudeStep as AmplitudeStep  # noqa: E402
from .dynamics import Constant as Constant  # noqa: E402
from .dynamics import FrequencyStep as FrequencyStep  # noqa: E402
from .dynamics import LinearRamp as LinearRamp  # noqa: E402
from .dynamics import ResonantStepResponse as ResonantStepResponse  # noqa: E402
from .dynamics import StepResponse as StepResponse  # noqa: E402
from .dynamics import Transient as Transient  # noqa: E402
from .dynamics import TransientConfig as TransientConfig  # noqa: E402
from .dynamics import floquet_multipliers as floquet_multipliers  # noqa: E402
from .dynamics import resonant_step_response as resonant_step_response  # noqa: E402
from .dynamics import resonant_step_response_jit as resonant_step_response_jit  # noqa: E402
from .dynamics import self_excited_regime as self_excited_regime  # noqa: E402
from .dynamics import self_excited_regime_jit as self_excited_regime_jit  # noqa: E402
from .dynamics import simulate as simulate  # noqa: E402
from .dynamics import step_response as step_response  # noqa: E402
from .dynamics import step_response_jit as step_response_jit  # noqa: E402
from .dynamics import transient as transient  # noqa: E402
from .dynamics import transient_jit as transient_jit  # noqa: E402
from .models import AbstractSpringWing as AbstractSpringWing  # noqa: E402
from .models import NondimensionalParallel as NondimensionalParallel  # noqa: E402
from .models import NondimensionalSeries as NondimensionalSeries  # noqa: E402
from .models import ParallelSpringWing as ParallelSpringWing  # noqa: E402
from .models import SeriesSpringWing as SeriesSpringWing  # noqa: E402
from .models import StretchActivation as StretchActivation  # noqa: E402

try:
    __version__ = importlib.metadata.version("springwing-jax")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"
