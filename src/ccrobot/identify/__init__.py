"""Identification: a robot's parameters from its own recordings (tracked tip poses under
measured tensions), with an identifiability report.

>>> from ccrobot.identify import KINDS
>>> KINDS[:3]
('beam_depth', 'root_length', 'thickness')
"""

from ccrobot.identify.data import MIN_FRAMES, FitData, fit_data_from_sessions
from ccrobot.identify.drive import DriveComplianceFit, fit_drive_compliance
from ccrobot.identify.fit import DEFAULT_PARAMETERS, IdentifyResult, identify, predict
from ccrobot.identify.multistart import MultiStartResult, identify_multistart, start_points
from ccrobot.identify.params import KINDS, Parameter, apply_parameters, parameters_from_names
from ccrobot.identify.sequence import StrokeSolution, solve_strokes

__all__ = [
    "DEFAULT_PARAMETERS",
    "DriveComplianceFit",
    "KINDS",
    "MIN_FRAMES",
    "FitData",
    "IdentifyResult",
    "MultiStartResult",
    "Parameter",
    "StrokeSolution",
    "apply_parameters",
    "fit_data_from_sessions",
    "fit_drive_compliance",
    "identify",
    "identify_multistart",
    "parameters_from_names",
    "predict",
    "solve_strokes",
    "start_points",
]
