"""Cable-tension sensing from motor-bracket strain gauges.

Modules, in the direction data flow:

* :mod:`~ccrobot.sensing.channels` - which gauge and cable belong to which bracket
* :mod:`~ccrobot.sensing.el3164` - EL3164 counts, volts, status bits, sample flags
* :mod:`~ccrobot.sensing.bracket` - physical model: tension -> strain -> volts
* :mod:`~ccrobot.sensing.protocol` - the paper's calibration protocol, simulated
* :mod:`~ccrobot.sensing.sessions` - session files (CSV/HDF5) and their validation
* :mod:`~ccrobot.sensing.features` - causal hysteresis/creep features
* :mod:`~ccrobot.sensing.network` - exported models, numpy/numba evaluation
* :mod:`~ccrobot.sensing.calibration` - the calibration and its JSON file
* :mod:`~ccrobot.sensing.inference` - batch and single-sample tension estimation
* :mod:`~ccrobot.sensing.drift` - tare and online zero tracking
* :mod:`~ccrobot.sensing.metrics`, :mod:`~ccrobot.sensing.fitting`,
  :mod:`~ccrobot.sensing.report`, :mod:`~ccrobot.sensing.bench`, :mod:`~ccrobot.sensing.cli`

See docs/sensing.md.
"""

from ccrobot.sensing.bench import bench_inference
from ccrobot.sensing.bracket import (
    BracketParams,
    DriftParams,
    DriveUnit,
    SessionConditions,
    compliance_from_params,
    make_drive_unit,
    strain_from_tension,
    voltage_from_strain,
)
from ccrobot.sensing.calibration import Calibration, load_calibration, save_calibration
from ccrobot.sensing.channels import ChannelLayout
from ccrobot.sensing.drift import (
    ZeroTracker,
    ZeroTrackingParams,
    apply_calibration,
    offset_from_known_state,
    offsets_for_session,
)
from ccrobot.sensing.el3164 import counts_from_voltage, flags_from_counts, voltage_from_counts
from ccrobot.sensing.features import FeatureSpec, features_from_volts
from ccrobot.sensing.fitting import FitOptions, FitResult, fit_calibration, score_sessions
from ccrobot.sensing.inference import TensionEstimate, TensionEstimator, estimate_tensions
from ccrobot.sensing.metrics import error_metrics
from ccrobot.sensing.protocol import ProtocolParams, simulate_protocol, simulate_session
from ccrobot.sensing.sessions import Session, load_session, load_sessions, write_session

__all__ = [
    "BracketParams",
    "Calibration",
    "ChannelLayout",
    "DriftParams",
    "DriveUnit",
    "FeatureSpec",
    "FitOptions",
    "FitResult",
    "ProtocolParams",
    "Session",
    "SessionConditions",
    "TensionEstimate",
    "TensionEstimator",
    "ZeroTracker",
    "ZeroTrackingParams",
    "apply_calibration",
    "bench_inference",
    "compliance_from_params",
    "counts_from_voltage",
    "error_metrics",
    "estimate_tensions",
    "features_from_volts",
    "fit_calibration",
    "flags_from_counts",
    "load_calibration",
    "load_session",
    "load_sessions",
    "make_drive_unit",
    "offset_from_known_state",
    "offsets_for_session",
    "save_calibration",
    "score_sessions",
    "simulate_protocol",
    "simulate_session",
    "strain_from_tension",
    "voltage_from_counts",
    "voltage_from_strain",
    "write_session",
]
