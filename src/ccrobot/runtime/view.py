"""Live 3D view in the browser (viser, ``pip install 'ccrobot[viz]'``).

:class:`LiveView` is a loop subscriber that never makes the loop wait: calling it only keeps
a reference to the newest :class:`Estimate` (older ones are dropped), and the view's own
thread pushes the newest to the browser at most ``max_rate_hz`` times a second. The scene,
in the robot base frame (z along the undeformed backbone), scaled so that the robot is
about one scene unit long:

* the backbone (base, beam tips, tip) as a thick orange polyline
  (:data:`ROBOT_RGB`; grey, :data:`INVALID_RGB`, while the estimate is invalid: stale,
  untared, in the safe state; the panel says why);
* the eight cables as thin blue polylines;
* the tip pose as a coordinate frame on the drawn tip (hidden while the tip pose is NaN);
* the estimated contact force as a red arrow at the contact location (its length
  ``arrow_m_per_N`` per newton), and the location band (``s_low`` .. ``s_high``) as a red
  stretch of the backbone; hidden without a valid contact estimate;
* the loop statistics (frames, valid / invalid estimates, loop rate, safe state and its
  reason) in a side panel (latency percentiles are in ``stats.json`` at the end).

An estimate without backbone points (the contact estimator's, or a shape estimate made
without ``full_output``) is drawn from a shape the view thread solves itself from the
estimate's tensions (and its contact force), when the view was given the ``robot``: that
work stays off the loop thread.

``viser`` is imported when a view is made, never when this module is imported.
"""

from __future__ import annotations

import threading
import time

import numpy as np

__all__ = ["ROBOT_RGB", "LiveView"]

#: Colour of the backbone when the estimate is valid (the browser test looks for it).
ROBOT_RGB = (255, 110, 0)
INVALID_RGB = (150, 150, 150)
CABLE_RGB = (40, 90, 220)
BAND_RGB = (220, 0, 0)


def _wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _colors(rgb, shape) -> np.ndarray:
    """One colour for every segment end, shape ``shape`` = (S, 2, 3), uint8."""
    return np.ascontiguousarray(np.broadcast_to(np.array(rgb, dtype=np.uint8), shape))


def _segments(points: np.ndarray) -> np.ndarray:
    """Polyline (P, 3) -> line segments (P-1, 2, 3)."""
    return np.stack([points[:-1], points[1:]], axis=1)


class LiveView:
    """The browser view of the live loop.

    Parameters
    ----------
    robot_length : float
        Robot length [m]; the scene is scaled by ``1 / robot_length``.
    host, port : str, int
        Where the viser server listens (``127.0.0.1``: this machine only; port 0: any free).
    max_rate_hz : float
        Largest scene update rate.
    robot : Robot, optional
        Lets the view thread solve the shape of estimates that carry no backbone points.
    arrow_m_per_N : float
        Length of the contact force arrow per newton of force, m (in the robot's scale).
    """

    def __init__(
        self,
        robot_length: float,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        max_rate_hz: float = 30.0,
        robot=None,
        arrow_m_per_N: float = 0.02,
    ):
        try:
            import viser
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("the live view needs viser: pip install 'ccrobot[viz]'") from exc
        if port == 0:
            import socket

            with socket.socket() as s:
                s.bind((host, 0))
                port = s.getsockname()[1]
        self.scale = 1.0 / float(robot_length)
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()
        self.url = f"http://{host}:{self.port}/"
        self._period = 1.0 / max_rate_hz
        self.updates = 0
        self._t_first = None
        self._frames_first = 0
        sc = self.server.scene
        self.server.initial_camera.position = (1.1, -1.1, 0.7)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.45)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        sc.set_up_direction("+z")
        sc.add_grid("/ground", width=1.0, height=1.0, cell_size=0.1)
        straight = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        self.backbone = sc.add_line_segments(
            "/robot/backbone", _segments(straight), ROBOT_RGB, thickness=0.04
        )
        self.cables = sc.add_line_segments(
            "/robot/cables", _segments(straight) + [0.03, 0, 0], CABLE_RGB, thickness=0.006
        )
        self.tip = sc.add_frame(
            "/robot/tip", axes_length=0.12, axes_radius=0.008, position=(0, 0, 1)
        )
        self.contact_arrow = sc.add_arrows(
            "/contact/force",
            np.zeros((1, 2, 3)),
            (220, 0, 0),
            shaft_radius=0.01,
            head_radius=0.025,
            head_length=0.05,
            visible=False,
        )
        self.contact_label = sc.add_label(
            "/contact/label", "contact: no estimate", position=(0.25, 0.0, 0.5)
        )
        self.contact_band = sc.add_line_segments(
            "/contact/band", _segments(straight), BAND_RGB, thickness=0.07, visible=False
        )
        self.stats_md = self.server.gui.add_markdown("**ccrobot run**: waiting for data")
        self.robot = robot
        self.robot_length = float(robot_length)
        self.arrow_scale = float(arrow_m_per_N)
        self._solver = None
        self._x0 = None
        self._latest = None
        self.dropped = 0  #: estimates replaced by a newer one before the view drew them
        self.published = 0
        self.errors: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-view", daemon=True)
        self._thread.start()

    def __call__(self, estimate, stats) -> None:
        """Loop subscriber: keep ``estimate`` as the newest (never blocks, never draws)."""
        self.published += 1
        if self._latest is not None:
            self.dropped += 1  # the previous one was never drawn
        self._latest = (estimate, stats)  # one reference swap; the view thread takes it

    def _run(self) -> None:
        """The view thread: draw the newest estimate at most ``max_rate_hz`` times a second."""
        while not self._stop.wait(self._period):
            item, self._latest = self._latest, None
            if item is None:
                continue
            try:
                self.show(*item)
            except Exception as e:  # noqa: BLE001 - the view must never stop the loop
                if len(self.errors) < 10:
                    self.errors.append(f"{type(e).__name__}: {e}")
        return None

    def _shape_for(self, estimate):
        """(backbone points, cable paths, tip pose) of an estimate that has none: solved here,
        in the view thread, from its tensions (and its contact force at its location)."""
        if self.robot is None or estimate.tension is None:
            return None, None, None
        t = np.asarray(estimate.tension, dtype=float)
        if t.shape != (8,) or not np.all(np.isfinite(t)):
            return None, None, None
        from ccrobot.statics import Contact, Solver

        if self._solver is None:
            self._solver = Solver(self.robot, max_iter=100)
        contact = None
        ce = estimate.contact
        if estimate.contact_force is not None and estimate.contact_s is not None:
            theta = float(getattr(ce, "theta", 0.0))
            s_mid = min(max(0.5 * sum(estimate.contact_s), 0.0), self.robot_length)
            contact = Contact(estimate.contact_force, s=s_mid,
                              theta=theta if np.isfinite(theta) else 0.0)  # fmt: skip
        x0 = None if self._x0 is None else self._x0.state
        res = self._solver.solve(np.maximum(t, 0.0), contacts=contact, x0=x0)
        if int(res.status) != 0:
            self._x0 = None
            return None, None, None
        self._x0 = res
        rings = np.concatenate(
            [np.zeros((1, 3)), res.T_base_beam_tip[:, :3, 3], res.tip_pose[None, :3, 3]]
        )
        return rings, res.cable_points, np.asarray(res.tip_pose)

    def _backbone_at(self, pts: np.ndarray, s: float) -> np.ndarray:
        """The point of the (scaled) backbone polyline at arc-length fraction ``s / L``."""
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        x = min(max(s / self.robot_length, 0.0), 1.0) * cum[-1]
        return np.array([np.interp(x, cum, pts[:, k]) for k in range(3)])

    def show(self, estimate, stats=None) -> None:
        """Push one estimate (and the statistics so far) to the browser (the view thread
        calls it; callable directly too)."""
        s = self.scale
        rings, cables = estimate.ring_position, estimate.cable_points
        T_tip = estimate.T_base_tip
        has_tip = T_tip is not None and bool(np.all(np.isfinite(T_tip)))
        if rings is None:
            rings, cables, T_view = self._shape_for(estimate)
            if T_view is not None and has_tip:
                T_tip = T_view  # the frame on the tip the view draws
        if rings is not None:
            pts = np.asarray(rings) * s
            self.backbone.points = _segments(pts)
        rgb = ROBOT_RGB if estimate.valid else INVALID_RGB
        self.backbone.colors = _colors(rgb, self.backbone.points.shape)
        time.sleep(0)  # hand the GIL to the loop between scene updates
        if cables is not None:
            cp = np.asarray(cables) * s  # (8, P, 3)
            segs = [_segments(c[np.all(np.isfinite(c), axis=1)]) for c in cp]
            segs = [x for x in segs if len(x)]
            if segs:
                self.cables.points = np.concatenate(segs)
                self.cables.colors = _colors(CABLE_RGB, self.cables.points.shape)
        time.sleep(0)
        if has_tip and np.all(np.isfinite(T_tip)):
            self.tip.position = np.asarray(T_tip)[:3, 3] * s
            self.tip.wxyz = _wxyz_from_matrix(np.asarray(T_tip)[:3, :3])
            self.tip.visible = True
        else:
            self.tip.visible = False  # no tip pose (NaN): no frame, never a stale one
        self._show_contact(estimate, None if rings is None else np.asarray(rings) * s)
        time.sleep(0)
        text = self._stats_text(estimate, stats)
        if stats is not None:
            if self._t_first is None:
                self._t_first, self._frames_first = time.perf_counter(), stats.frames
            dt = time.perf_counter() - self._t_first
            if dt > 0.5:
                rate = (stats.frames - self._frames_first) / dt
                text += f"  \nloop rate {rate:.0f} Hz"
        self.stats_md.content = text
        self.updates += 1

    def _show_contact(self, estimate, pts) -> None:
        """The force arrow at the contact location and the location band, or neither."""
        f, band = estimate.contact_force, estimate.contact_s
        if f is None or band is None or pts is None or not np.all(np.isfinite(f)):
            self.contact_arrow.visible = False
            self.contact_band.visible = False
            if f is not None and np.all(np.isfinite(f)):
                norm = float(np.linalg.norm(f))
                self.contact_label.text = f"no contact located (|F| = {norm:.3f} N)"
            else:
                self.contact_label.text = "contact: no estimate"
            return
        lo, hi = sorted(band)
        at = self._backbone_at(pts, 0.5 * (lo + hi))
        tip = at + np.asarray(f, dtype=float) * self.arrow_scale * self.scale
        self.contact_arrow.points = np.array([[tip, at]])  # the arrow points at the robot
        self.contact_arrow.visible = True
        ss = np.linspace(lo, hi, 8)
        self.contact_band.points = _segments(np.array([self._backbone_at(pts, x) for x in ss]))
        self.contact_band.visible = True
        self.contact_label.position = tuple(tip)
        self.contact_label.text = (
            f"F = {np.linalg.norm(f):.3f} N at s = {lo * 1e3:.1f}-{hi * 1e3:.1f} mm"
        )

    @staticmethod
    def _stats_text(estimate, stats) -> str:
        lines = [
            f"**estimate** {'valid' if estimate.valid else 'INVALID: ' + estimate.reason}",
            f"t = {estimate.time:.3f} s",
        ]
        T = estimate.T_base_tip
        if T is not None and np.all(np.isfinite(T)):
            p = np.asarray(T)[:3, 3] * 1e3
            lines.append(f"tip = ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) mm")
        else:
            lines.append("tip: **no estimate** (NaN)")
        if stats is not None:
            lines.append(
                f"frames {stats.frames}, valid {stats.estimates_valid}, "
                f"invalid {stats.estimates_invalid}"
            )
            if stats.safe_state_events:
                ev = stats.safe_state_events[0]
                lines.append(f"**SAFE STATE**: {ev['reason']} ({ev['detail']})")
            else:
                lines.append("safe state: no")
        return "  \n".join(lines)

    def close(self) -> None:
        """Stop the view thread and the server."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()
