"""Measured flapping trials through the same analysis as simulated points (Lynch et al. 2021,
"Data Analysis" and supplementary "Data Processing").

Read a trial (`read_trial`, or a `Trial` of arrays), analyse it with the rig's parameters
(`analyse_trial` -> `TrialAnalysis`, the measured twin of `PointResult`), gather a folder into a
Dataset shaped like a dimensional series sweep (`analyse`, `trials_dataset`), and compare its
resonance with a simulated sweep's (`compare`, `comparison_record`, `write_comparison`), and fit
the rig's parameters to its measured response (`measured_response`, `fit`, `fit_record`,
`write_fit`).
"""

from .._parameters import system_parameters as system_parameters
from ._analyse import SINGLE_FREQUENCY_THRESHOLD as SINGLE_FREQUENCY_THRESHOLD
from ._analyse import ProcessingOptions as ProcessingOptions
from ._analyse import Rig as Rig
from ._analyse import TrialAnalysis as TrialAnalysis
from ._analyse import analyse_trial as analyse_trial
from ._analyse import trial_timeseries as trial_timeseries
from ._compare import AmplitudeComparison as AmplitudeComparison
from ._compare import CompareError as CompareError
from ._compare import Comparison as Comparison
from ._compare import compare as compare
from ._compare import smooth_peak as smooth_peak
from ._dataset import trials_dataset as trials_dataset
from ._drives import Drive as Drive
from ._drives import FolderError as FolderError
from ._drives import drive_from_name as drive_from_name
from ._drives import folder_drives as folder_drives
from ._fit import FIT_CONFIG as FIT_CONFIG
from ._fit import FitResult as FitResult
from ._fit import FitStatus as FitStatus
from ._fit import ModelComparison as ModelComparison
from ._fit import ParameterEstimate as ParameterEstimate
from ._fit import fit as fit
from ._fitreport import fit_record as fit_record
from ._fitreport import write_fit as write_fit
from ._output import OutputError as OutputError
from ._pipeline import Analysed as Analysed
from ._pipeline import Skipped as Skipped
from ._pipeline import analyse as analyse
from ._record import measured_observables as measured_observables
from ._record import simulated_observables as simulated_observables
from ._report import comparison_record as comparison_record
from ._report import write_comparison as write_comparison
from ._response import FitError as FitError
from ._response import MeasuredResponse as MeasuredResponse
from ._response import measured_response as measured_response
from ._sinefit import SineFit as SineFit
from ._sinefit import fit_sine as fit_sine
from ._trial import Trial as Trial
from ._trial import TrialError as TrialError
from ._trial import TrialFormat as TrialFormat
from ._trial import read_trial as read_trial
