"""Live 3D view in the browser (viser, ``pip install 'ccrobot[viz]'``).

:class:`LiveView` is a loop subscriber: it keeps the newest :class:`Estimate` and pushes it
to the browser at most ``max_rate_hz`` times a second (the loop never waits for the view).
The scene, in the robot base frame (z along the undeformed backbone), scaled so that the
robot is about one scene unit long:

* the backbone (base, beam tips, tip) as a thick orange polyline
  (:data:`ROBOT_RGB`; grey while the estimate is invalid);
* the eight cables as thin blue polylines;
* the tip pose as a coordinate frame;
* a placeholder for the contact force arrow and its location band: the contact estimator
  (perception issue) does not exist yet, so the arrow stays hidden and a label says so;
* the loop statistics (frames, valid / invalid estimates, loop rate, safe state and its
  reason) in a side panel (latency percentiles are in ``stats.json`` at the end).

``viser`` is imported when a view is made, never when this module is imported.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["ROBOT_RGB", "LiveView"]

#: Colour of the backbone when the estimate is valid (the browser test looks for it).
ROBOT_RGB = (255, 110, 0)
INVALID_RGB = (150, 150, 150)
CABLE_RGB = (40, 90, 220)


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
    """

    def __init__(
        self,
        robot_length: float,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        max_rate_hz: float = 30.0,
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
        self._last = -np.inf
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
            "/contact/label", "contact: estimator not built yet", position=(0.25, 0.0, 0.5)
        )
        self.stats_md = self.server.gui.add_markdown("**ccrobot run**: waiting for data")

    def __call__(self, estimate, stats) -> None:
        """Loop subscriber: publish ``estimate`` unless the last update is too recent."""
        now = time.perf_counter()
        if now - self._last < self._period:
            return
        self._last = now
        self.show(estimate, stats)

    def show(self, estimate, stats=None) -> None:
        """Push one estimate (and the statistics so far) to the browser."""
        s = self.scale
        if estimate.ring_position is not None:
            pts = np.asarray(estimate.ring_position) * s
            self.backbone.points = _segments(pts)
        rgb = ROBOT_RGB if estimate.valid else INVALID_RGB
        self.backbone.colors = _colors(rgb, self.backbone.points.shape)
        if estimate.cable_points is not None:
            cp = np.asarray(estimate.cable_points) * s  # (8, P, 3)
            segs = [_segments(c[np.all(np.isfinite(c), axis=1)]) for c in cp]
            segs = [x for x in segs if len(x)]
            if segs:
                self.cables.points = np.concatenate(segs)
                self.cables.colors = _colors(CABLE_RGB, self.cables.points.shape)
        if estimate.T_base_tip is not None and np.all(np.isfinite(estimate.T_base_tip)):
            self.tip.position = estimate.T_base_tip[:3, 3] * s
            self.tip.wxyz = _wxyz_from_matrix(estimate.T_base_tip[:3, :3])
        if estimate.contact_force is not None:  # pragma: no cover - no contact estimator yet
            self.contact_arrow.visible = True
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

    @staticmethod
    def _stats_text(estimate, stats) -> str:
        lines = [
            f"**estimate** {'valid' if estimate.valid else 'INVALID: ' + estimate.reason}",
            f"t = {estimate.time:.3f} s",
        ]
        if estimate.T_base_tip is not None:
            p = np.asarray(estimate.T_base_tip)[:3, 3] * 1e3
            lines.append(f"tip = ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) mm")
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
        self.server.stop()
