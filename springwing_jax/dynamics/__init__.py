"""Beyond the steady state: transients (diffrax), step responses and orbit stability.

The steady-state engine gives each periodic orbit exactly; this package asks what happens
around it: how a wing gets onto its orbit from rest or after a change of drive
(`simulate`, `transient`), how many wingbeats it needs to follow a step in the drive
(`step_response`), and how stable the orbit is (`floquet_multipliers`; the largest modulus
is `PointResult.floquet_modulus`), and what a blended drive's wing does where it is not
locked to the drive (`self_excited_regime`).
"""

from .._floquet import floquet_multipliers as floquet_multipliers
from ._drives import AbstractDrive as AbstractDrive
from ._drives import AmplitudeStep as AmplitudeStep
from ._drives import Constant as Constant
from ._drives import FrequencyStep as FrequencyStep
from ._drives import LinearRamp as LinearRamp
from ._flow_steady import FlowSteadyState as FlowSteadyState
from ._flow_steady import flow_steady_state as flow_steady_state
from ._flow_steady import flow_steady_state_jit as flow_steady_state_jit
from ._plant import Flow as Flow
from ._regime import REGIME_TRANSIENT as REGIME_TRANSIENT
from ._regime import Motion as Motion
from ._regime import classify_unlocked as classify_unlocked
from ._regime import classify_unlocked_jit as classify_unlocked_jit
from ._regime import motion_transient as motion_transient
from ._regime import self_excited_regime as self_excited_regime
from ._regime import self_excited_regime_jit as self_excited_regime_jit
from ._simulate import Transient as Transient
from ._simulate import TransientConfig as TransientConfig
from ._simulate import simulate as simulate
from ._simulate import steady_start as steady_start
from ._simulate import transient as transient
from ._simulate import transient_jit as transient_jit
from ._step import ResonantStepResponse as ResonantStepResponse
from ._step import StepResponse as StepResponse
from ._step import resonant_step_response as resonant_step_response
from ._step import resonant_step_response_jit as resonant_step_response_jit
from ._step import step_response as step_response
from ._step import step_response_jit as step_response_jit
