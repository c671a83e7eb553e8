"""What a fit reads from a recording: per tracker frame the measured tensions, the commanded
friction direction, the tracked tip pose and the known tip force; checked against the robot.

A session (:class:`ccrobot.frames.Recording`) must hold the streams ``tracker``
(``T_base_tip``), ``gauges`` (``tension``) and ``command`` (``direction``), and its metadata
``robot`` (the robot it was recorded on) and ``tip_force_N`` (a dead tip force, base frame,
zeros for none). Tensions are the latest gauge sample at or before each tracker frame (as
Table 2 feeds the models). Where a ``truth`` stream is present (simulated sessions), frames
interpolated from a truth knot that did not converge are left out, as Table 2 does: they are
not data a real bench would give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccrobot.frames import Recording
from ccrobot.robot.description import N_CABLES, Robot
from ccrobot.robot.loading import PRESETS, load_robot

__all__ = ["MIN_FRAMES", "FitData", "fit_data_from_sessions"]

#: Fewest usable tracker frames a session must give (a stroke at 20 Hz gives hundreds).
MIN_FRAMES = 8
_NEEDED = {"tracker": ("T_base_tip",), "gauges": ("tension",), "command": ("direction",)}


@dataclass(frozen=True, eq=False)
class FitData:
    """Frames of one or more sessions, concatenated in time order per session.

    Attributes
    ----------
    tensions : (n, 8) measured proximal tensions [N]
    unloading : (n,) bool, commanded direction (the friction guess of the first sweep)
    tip_force : (n, 3) dead tip force, base frame [N]
    T_meas : (n, 4, 4) tracked tip poses, base frame [m]
    start : (n,) bool, True at the first frame of each session (no friction memory there)
    session : (n,) int, index of the session of each frame
    names : tuple of str, a name per session
    time : (n,) tracker time [s]
    """

    tensions: np.ndarray
    unloading: np.ndarray
    tip_force: np.ndarray
    T_meas: np.ndarray
    start: np.ndarray
    session: np.ndarray
    names: tuple
    time: np.ndarray

    @property
    def n(self) -> int:
        return len(self.tensions)


def _frames_of(rec: Recording, where: str, robot: Robot):
    if not isinstance(rec, Recording):
        raise ValueError(f"{where}: not a recording ({type(rec).__name__})")
    for stream, names in _NEEDED.items():
        if stream not in rec.streams:
            raise ValueError(
                f"{where}: missing stream /{stream} (identification needs "
                f"{', '.join('/' + s for s in _NEEDED)})"
            )
        for n in names:
            if n not in rec[stream].data:
                raise ValueError(f"{where}: missing dataset /{stream}/{n}")
    for key in ("robot", "tip_force_N"):
        if key not in rec.meta:
            raise ValueError(f"{where}: missing metadata {key!r}")
    g, trk, cmd = rec["gauges"], rec["tracker"], rec["command"]
    ten = np.asarray(g["tension"], dtype=float)
    if ten.ndim != 2 or ten.shape[1] != N_CABLES:
        raise ValueError(
            f"{where}: /gauges/tension has shape {ten.shape}: must be (n, "
            f"{N_CABLES}), one column per cable of the robot"
        )
    rec_robot = str(rec.meta["robot"])
    if rec_robot in PRESETS:  # recorded on a preset: its segments and beams must match
        other = load_robot(rec_robot)
        shape = [s.n_beams for s in other.segments]
        if shape != [s.n_beams for s in robot.segments]:
            raise ValueError(
                f"{where}: recorded on robot {rec_robot!r} (segments of "
                f"{shape} beams); the robot {robot.name!r} has segments of "
                f"{[s.n_beams for s in robot.segments]} beams"
            )
    if "truth" in rec.streams and "ring_position" in rec["truth"].data:
        R = rec["truth"]["ring_position"].shape[1]
        if R != robot.n_beams + 2:
            raise ValueError(
                f"{where}: recorded on a robot with {R - 2} beams (truth ring "
                f"positions); the robot {robot.name!r} has {robot.n_beams}"
            )
    tf = np.asarray(rec.meta["tip_force_N"], dtype=float)
    if tf.shape != (3,) or not np.all(np.isfinite(tf)):
        raise ValueError(
            f"{where}: metadata tip_force_N = {rec.meta['tip_force_N']!r}: must be "
            "3 finite numbers [N]"
        )
    t = np.asarray(trk.time, dtype=float)
    i = np.clip(np.searchsorted(g.time, t, side="right") - 1, 0, len(g.time) - 1)
    tens = np.clip(ten[i], 0.0, None)
    j = np.clip(np.searchsorted(cmd.time, t, side="right") - 1, 0, len(cmd.time) - 1)
    d = np.asarray(cmd["direction"])
    # the direction of the last motion (a rest keeps it): forward-fill the nonzero directions
    nz = np.where(d != 0, np.arange(len(d)), -1)
    last = np.maximum.accumulate(nz)
    dir_last = np.where(last >= 0, d[np.maximum(last, 0)], 0)
    unl = dir_last[j] < 0
    T = np.asarray(trk["T_base_tip"], dtype=float)
    ok = np.all(np.isfinite(tens), axis=1) & np.all(np.isfinite(T.reshape(len(T), -1)), axis=1)
    if "truth" in rec.streams and "status" in rec["truth"].data:
        tk, good = rec["truth"].time, rec["truth"]["status"] == 0
        k0 = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 1)
        k1 = np.clip(np.searchsorted(tk, t, side="left"), 0, len(tk) - 1)
        ok &= good[k0] & good[k1]
    n_ok = int(ok.sum())
    if n_ok < MIN_FRAMES:
        raise ValueError(
            f"{where}: {n_ok} usable tracker frames (of {len(t)}): at least "
            f"{MIN_FRAMES} are needed (MIN_FRAMES)"
        )
    return tens[ok], unl[ok], np.broadcast_to(tf, (n_ok, 3)), T[ok], t[ok]


def fit_data_from_sessions(sessions, robot: Robot, names=None) -> FitData:
    """:class:`FitData` of ``sessions`` (Recordings) on ``robot``; ValueError naming the
    session for one from another robot, a missing stream or metadata, or too few frames."""
    sessions = list(sessions)
    if not sessions:
        raise ValueError("no sessions given: identification needs at least one recording")
    names = (
        tuple(names)
        if names is not None
        else tuple(
            str(s.meta.get("case", f"session {k + 1}"))
            if isinstance(s, Recording)
            else f"session {k + 1}"
            for k, s in enumerate(sessions)
        )
    )
    robots = {str(s.meta.get("robot")) for s in sessions if isinstance(s, Recording)}
    if len(robots) > 1:
        raise ValueError(
            f"sessions from more than one robot ({', '.join(sorted(robots))}): "
            "identify one robot at a time"
        )
    parts = [_frames_of(s, f"session {names[k]!r}", robot) for k, s in enumerate(sessions)]
    start = np.concatenate([np.arange(len(p[0])) == 0 for p in parts])
    return FitData(
        tensions=np.concatenate([p[0] for p in parts]),
        unloading=np.concatenate([p[1] for p in parts]),
        tip_force=np.concatenate([p[2] for p in parts]),
        T_meas=np.concatenate([p[3] for p in parts]),
        start=start,
        session=np.concatenate([np.full(len(p[0]), k) for k, p in enumerate(parts)]),
        names=names,
        time=np.concatenate([p[4] for p in parts]),
    )
