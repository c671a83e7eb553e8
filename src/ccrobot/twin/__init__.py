"""The simulated bench: a high-fidelity twin of the paper's robot and its sensors.

These are **simulated experiments**: the truth is a model (the Cosserat rod with the
superelastic law plus effects the fast models leave out), not a measurement.

* :mod:`~ccrobot.twin.actuation` - capstan travel <-> cable tensions (pretension, cable
  elasticity, antagonistic pairs on one capstan)
* :mod:`~ccrobot.twin.truth` - the truth model and the truth robot
* :mod:`~ccrobot.twin.sensors` - gauges (the ``ccrobot.sensing`` chain), encoder, Nano17,
  optical tracker
* :mod:`~ccrobot.twin.protocols` - the paper's experiments (Table 2 cases, contact run)
* :mod:`~ccrobot.twin.probe` - the probe protocol (contacts over the whole robot)
* :mod:`~ccrobot.twin.bracket` - motor bracket + strain gauges: tension -> strain -> volts
* :mod:`~ccrobot.twin.calibration_rig` - the paper's tension-calibration protocol, simulated
* :mod:`~ccrobot.twin.sessions` - twin sessions: :class:`ccrobot.frames.Recording` of kind
  ``twin_session`` (SI, format 2; format-1 files converted on load)
(``ccrobot experiment table2 | run`` is :mod:`ccrobot.cli.experiment`; Table 2 itself is
:mod:`ccrobot.bench.table2`.)

See docs/twin.md.
"""

from ccrobot.twin.actuation import (
    ActuationResult,
    Drive,
    cable_displacement_from_travel,
    displacement_from_tensions,
    home_state,
    model_solver,
    solve_actuation,
)
from ccrobot.twin.probe import probe_protocol, run_probe
from ccrobot.twin.protocols import PROTOCOLS, Protocol, get_protocol, run_protocol
from ccrobot.twin.sessions import load_session, make_session, write_session
from ccrobot.twin.truth import Truth, body_mass, make_truth, truth_robot

__all__ = [
    "PROTOCOLS",
    "ActuationResult",
    "Drive",
    "Protocol",
    "Truth",
    "body_mass",
    "cable_displacement_from_travel",
    "displacement_from_tensions",
    "get_protocol",
    "home_state",
    "load_session",
    "make_session",
    "make_truth",
    "model_solver",
    "probe_protocol",
    "run_probe",
    "run_protocol",
    "solve_actuation",
    "truth_robot",
    "write_session",
]
