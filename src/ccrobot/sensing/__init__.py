"""Cable-tension sensing from motor-bracket strain gauges.

Modules, in the direction data flow:

* :mod:`~ccrobot.sensing.channels` - which gauge and cable belong to which bracket
* :mod:`~ccrobot.sensing.el3164` - EL3164 counts, volts, status bits, sample flags
* :mod:`~ccrobot.sensing.sessions` - calibration sessions: CSV files, the
  :class:`ccrobot.frames.Recording` HDF5 format, validation
* :mod:`~ccrobot.sensing.features` - causal hysteresis/creep features
* :mod:`~ccrobot.sensing.network` - exported models, numpy/numba evaluation
* :mod:`~ccrobot.sensing.calibration` - the calibration and its JSON file
* :mod:`~ccrobot.sensing.inference` - batch and single-sample tension estimation
* :mod:`~ccrobot.sensing.drift` - tare and online zero tracking
* :mod:`~ccrobot.sensing.metrics`, :mod:`~ccrobot.sensing.fitting` (``ccrobot calibrate`` is
  :mod:`ccrobot.cli.calibrate`)

Algorithms only: the simulated bracket + gauge chain and the simulated calibration rig live in
:mod:`ccrobot.twin.bracket` and :mod:`ccrobot.twin.calibration_rig`; the inference benchmark
and the calibration report in :mod:`ccrobot.bench.inference` and
:mod:`ccrobot.bench.calibration_report`.

See docs/sensing.md.

Conventions (frames, units, signs): docs/conventions.md
"""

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
from ccrobot.sensing.inference import TensionEstimate, TensionEstimator, estimate_tensions
from ccrobot.sensing.metrics import error_metrics
from ccrobot.sensing.sessions import Session, load_session, load_sessions, write_session

__all__ = [
    "Calibration",
    "ChannelLayout",
    "FeatureSpec",
    "FitOptions",
    "FitResult",
    "Session",
    "TensionEstimate",
    "TensionEstimator",
    "ZeroTracker",
    "ZeroTrackingParams",
    "apply_calibration",
    "counts_from_voltage",
    "error_metrics",
    "estimate_tensions",
    "features_from_volts",
    "fit_calibration",
    "flags_from_counts",
    "load_calibration",
    "load_session",
    "load_sessions",
    "offset_from_known_state",
    "offsets_for_session",
    "save_calibration",
    "score_sessions",
    "voltage_from_counts",
    "write_session",
]

#: Names of :mod:`ccrobot.sensing.fitting`, imported on first use: the fit needs scipy.linalg
#: (with numpy.f2py: 0.7-1.0 s of CPU per process at load 12 on the 2-core machine), which
#: applying a calibration never does, and ``ccrobot calibrate``'s parser (so every
#: ``ccrobot`` command) imports this package.
_FITTING = ("FitOptions", "FitResult", "fit_calibration", "score_sessions")


def __getattr__(name: str):
    if name in _FITTING:
        from ccrobot.sensing import fitting

        return getattr(fitting, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
