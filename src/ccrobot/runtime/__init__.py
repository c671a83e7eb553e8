"""Live runtime: one loop from the rig, the simulated bench or a recording to live estimates.

The loop (see docs/runtime.md):

* :mod:`~ccrobot.runtime.backend` - the :class:`Backend` interface, yielding :class:`Reading`
  objects (a :class:`ccrobot.frames.Frame` plus new/lost counts, F/T status, PLC answer)
* :mod:`~ccrobot.runtime.sim` - the simulated bench (truth knots cached and interpolated,
  sensors stepped per sample; real time or as fast as possible; injected :class:`Faults`)
* :mod:`~ccrobot.runtime.replay` - a recorded session at any speed
* :mod:`~ccrobot.runtime.plant` - the interactive simulated plant (the sim's sensors on a
  perturbed TBCM that follows commanded tensions; a probe to press on)
* :mod:`~ccrobot.runtime.control_run` - closed-loop runs: the plant, a controller stage of
  :mod:`ccrobot.control.closed_loop` (tip tracking, contact-force regulation) and the loop
* :mod:`~ccrobot.runtime.rig_backend` - the rig file's ADS + Net F/T links as a backend
* :mod:`~ccrobot.runtime.tension` - tensions from the gauges (calibration + the tare)
* :mod:`~ccrobot.runtime.estimate` - the pluggable estimate stage (:class:`Estimator`, what
  it publishes: :class:`Estimate`) and the shape from the tensions
* :mod:`~ccrobot.runtime.contact_stage` - the contact estimator as the estimate stage, and
  the rows of the log's ``estimate`` stream
* :mod:`~ccrobot.runtime.lifecycle` - the run's phases (taring, running, safe state)
* :mod:`~ccrobot.runtime.loop` - :func:`run_loop` and :class:`LoopStats`
* :mod:`~ccrobot.runtime.log` - crash-safe HDF5 runtime logs (SWMR, flushed on a period)
* :mod:`~ccrobot.runtime.view` - the live 3D view (viser, imported only when a view is made)
* :mod:`~ccrobot.runtime.session` - :func:`run_session`, what ``ccrobot run`` calls

The hardware side:

* :mod:`~ccrobot.runtime.netft` - ATI Net F/T over RDT/UDP: packets, counts to SI, a client
  with a bounded in-order sample ring (newest sample or every sample since the last read)
* :mod:`~ccrobot.runtime.ads` - TwinCAT over ADS (pyads, imported only when a backend opens):
  block sum reads of the PLC's sample ring, counter notifications, setpoints, heartbeat,
  safe-state flag
* :mod:`~ccrobot.runtime.watchdog` - stale data, packet loss, F/T status, EL3164 error bits,
  a silent PLC, loop overruns; latched :class:`SafeState` with a :class:`Fault` reason
* :mod:`~ccrobot.runtime.rig` - the rig TOML file (ms, mm at the edge; SI inside)
"""

from __future__ import annotations

import importlib

# the names below, each imported from its module on first use: a process that needs one
# part (the contact estimator's child process, ``python -m
# ccrobot.runtime.contact_worker``, imports this package first) does not import the rest
_EXPORTS = {
    "AdsBackend": "ads",
    "AdsBlock": "ads",
    "AdsCommunicationError": "ads",
    "AdsConfig": "ads",
    "AdsVariables": "ads",
    "Backend": "backend",
    "ContactFromTensions": "contact_stage",
    "Estimate": "estimate",
    "Estimator": "estimate",
    "FTBlock": "netft",
    "Fault": "watchdog",
    "Faults": "sim",
    "LoopStats": "loop",
    "NetFTClient": "netft",
    "NetFTConfig": "netft",
    "Phase": "lifecycle",
    "RdtStats": "netft",
    "Reading": "backend",
    "ReplayBackend": "replay",
    "RigBackend": "rig_backend",
    "RigConfig": "rig",
    "RunOptions": "session",
    "SafeState": "watchdog",
    "SessionLog": "log",
    "ShapeFromTensions": "estimate",
    "SimBackend": "sim",
    "TensionStage": "tension",
    "Watchdog": "watchdog",
    "WatchdogConfig": "watchdog",
    "counts_per_unit_from_xml": "netft",
    "load_rig": "rig",
    "read_log": "log",
    "rig_from_dict": "rig",
    "run_loop": "loop",
    "run_session": "session",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ccrobot.runtime' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"ccrobot.runtime.{module}"), name)
    globals()[name] = value  # once: later lookups find it without this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
