"""The robot flattened into the arrays the compiled solver works on.

Frames and numbering (model.md section 1): ring 0 runs from the base plane z = 0 to beam 1;
ring k (k >= 1) starts at the tip of beam k. Beam k (1-based) has its base frame
T_b,k = T_ring,k-1 * pre_k, with pre_k = tz(gap) rz(twist) tz(ring_length) the constant
transform through ring k-1, and bends in the x-z plane of ``T_b,k rz(alpha_k)`` with
alpha_k = 0 for odd and pi/2 for even beams of its segment (so +theta of an even beam bends
toward +y). The last ring carries the tip frame at ``tip_cap_length``.

A cable is a polyline of nodes, each fixed in one ring frame: the base entry (ring 0, z = 0,
on the pitch circle), the bottom and top of each of its channels, and its anchor (channel
bottom of its end ring). Span j runs from node j to j + 1; it crosses the cut at the tip of
beam i exactly when ring(node j) < i <= ring(node j + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ccrobot.beams.material import LINEAR, SUPERELASTIC
from ccrobot.beams.tbcm import shear_parameter
from ccrobot.kinematics import (
    transform_from_rotation_z,
    transform_from_translation,
)
from ccrobot.robot.description import N_CABLES, Robot

# Columns of ModelArrays.beam
B_ALPHA, B_H, B_W, B_B, B_DL, B_PHI, B_EI, B_E, B_RIM, B_GAP = range(10)
N_BEAM_COLUMNS = 10


@dataclass(frozen=True, eq=False)
class ModelArrays:
    """Flat, contiguous float64/int64 arrays describing one robot for the solver kernels.

    Attributes
    ----------
    beam : (N, 8) float
        Per beam: alpha [rad], effective length h + 2 dL [m], w [m], b [m], dL [m],
        shear number Phi = 12 k_s [-], linear EI [N m^2], axial number e = w^2 / (12 h^2) [-],
        rim radius [m], notch gap of the straight robot [m] (columns ``B_*``).
    ring_pre : (N + 1, 4, 4) float
        Constant transform through ring k to the base of beam k + 1 (row N: to the tip frame).
    node_ring : (8, J) int
        Ring of each cable node (-1 past the cable's last node).
    node_local : (8, J, 3) float
        Node position in its ring frame [m].
    n_nodes : (8,) int
    cross : (8, N) int
        Span of cable a that crosses the cut at the tip of beam i (-1: none).
    material : (4,) float
        [model code, E [Pa], E_m [Pa], eps_onset [-]].
    ring_start, ring_length : (N + 1,) float
        Undeformed arc length of each ring's proximal face and the ring's length [m].
    ring_twist_offset, ring_twist : (N + 1,) float
        Where inside the ring its twist happens [m] and the twist [rad] (0 for plain rings).
    ring_frame_twist : (N + 1,) float
        Cumulative twist of each ring's frame relative to the base [rad].
    beam_start : (N,) float
        Arc length of each beam's base [m].
    straight_lengths : (8,) float
        Cable path lengths of the straight robot [m].
    T_base_sensor : (4, 4) float
    entry_directions : (8, 3) float
        d_a: the unit vector (base frame) along which cable a leaves its base entry toward
        its drive, i.e. the direction of its pull on what the F/T sensor carries.
    ft_mode : (1,) float
        1.0: the F/T sensor carries the robot and the entry guides; 0.0: the robot only.
    length : float
        Undeformed backbone length [m].
    mu : float
        Cable friction coefficient [-].
    """

    beam: np.ndarray
    ring_pre: np.ndarray
    node_ring: np.ndarray
    node_local: np.ndarray
    n_nodes: np.ndarray
    cross: np.ndarray
    material: np.ndarray
    ring_start: np.ndarray
    ring_length: np.ndarray
    ring_twist_offset: np.ndarray
    ring_twist: np.ndarray
    ring_frame_twist: np.ndarray
    beam_start: np.ndarray
    beam_segment: np.ndarray
    straight_lengths: np.ndarray
    T_base_sensor: np.ndarray
    entry_directions: np.ndarray
    ft_mode: np.ndarray
    length: float
    mu: float

    @property
    def n_beams(self) -> int:
        return self.beam.shape[0]

    @cached_property
    def ring_start_list(self) -> list[float]:
        """``ring_start`` as Python floats (for the scalar contact lookup)."""
        return self.ring_start.tolist()

    @cached_property
    def ring_length_list(self) -> list[float]:
        """``ring_length`` as Python floats (for the scalar contact lookup)."""
        return self.ring_length.tolist()

    @cached_property
    def straight_state(self) -> np.ndarray:
        """(N, 3) state of the undeformed robot: r = 0, z = h + 2 dL, theta = 0."""
        x = np.zeros((self.n_beams, 3))
        x[:, 1] = self.beam[:, B_H]
        return x


def cable_entry_directions(robot: Robot) -> np.ndarray:
    """d_a (8, 3): the unit vector, in the base frame, along which cable a leaves its base
    entry toward its drive (the direction in which its tension T_a pulls the entry guide).

    The model's cables arrive axially (the base entry's deflection angle is measured from
    +z: model.md section 1), so d_a = (0, 0, -1) for every cable. With a contact force F_c,
    the paper's contact-force equation F_c = F_s - sum_a T_a d_a holds for the F/T sensor's
    force ``sensed_wrench[:3]`` (docs/model.md section 7).

    Examples
    --------
    >>> from ccrobot.robot import load_robot
    >>> cable_entry_directions(load_robot("dual"))[0].tolist()
    [0.0, 0.0, -1.0]
    """
    d = np.zeros((N_CABLES, 3))
    d[:, 2] = -1.0
    return d


def model_arrays_from_robot(robot: Robot) -> ModelArrays:
    """Flatten ``robot`` (SI) into :class:`ModelArrays`."""
    segs = robot.segments
    n = robot.n_beams
    mat = robot.material
    beam = np.zeros((n, N_BEAM_COLUMNS))
    beam_segment = np.zeros(n, dtype=np.int64)
    ring_pre = np.zeros((n + 1, 4, 4))
    ring_start = np.zeros(n + 1)
    ring_len = np.zeros(n + 1)
    ring_twist_offset = np.zeros(n + 1)
    ring_twist = np.zeros(n + 1)
    ring_frame_twist = np.zeros(n + 1)
    beam_start = np.zeros(n)
    seg_first_ring = []  # ring before the segment's first beam
    s = 0.0
    twist_total = 0.0
    i = 0
    for si, seg in enumerate(segs):
        seg_first_ring.append(i)
        for j in range(seg.n_beams):
            k = i  # ring before this beam
            if j == 0:
                pre = (transform_from_translation(z=seg.gap)
                       @ transform_from_rotation_z(seg.twist)
                       @ transform_from_translation(z=seg.ring_length))
                ring_len[k] = seg.gap + seg.ring_length
                ring_twist_offset[k] = seg.gap
                ring_twist[k] = seg.twist
            else:
                pre = transform_from_translation(z=seg.ring_length)
                ring_len[k] = seg.ring_length
            ring_pre[k] = pre
            ring_start[k] = s
            ring_frame_twist[k] = twist_total
            twist_total += ring_twist[k]
            s += ring_len[k]
            beam_start[i] = s
            h_eff = seg.beam_height + 2.0 * seg.root_length
            w = seg.beam_thickness * (seg.beam_thickness_factors[j]
                                      if seg.beam_thickness_factors else 1.0)
            b = seg.beam_depth
            beam[i] = (
                0.0 if j % 2 == 0 else math.pi / 2,
                h_eff,
                w,
                b,
                seg.root_length,
                12.0 * shear_parameter(w, h_eff, mat.nu),
                mat.E * b * w**3 / 12.0,
                w * w / (12.0 * h_eff * h_eff),
                robot.outer_diameter / 2 if seg.rim_radius is None else seg.rim_radius,
                seg.beam_height if seg.notch_gap is None else seg.notch_gap,
            )
            beam_segment[i] = si
            s += seg.beam_height
            i += 1
    ring_pre[n] = transform_from_translation(z=robot.tip_cap_length)
    ring_start[n] = s
    ring_len[n] = robot.tip_cap_length
    ring_frame_twist[n] = twist_total
    seg_first_ring.append(n)  # sentinel: the last ring

    cab = robot.cables
    paths = []
    for a in range(N_CABLES):
        phi = cab.angles[a]
        r = cab.pitch_radius
        nodes = [(0, (r * math.cos(phi), r * math.sin(phi), 0.0))]
        end = cab.end_segment[a]
        for si in range(end + 1):
            k0 = seg_first_ring[si]
            nb = segs[si].n_beams
            for k in range(k0 + cab.channel_parity[a], k0 + nb, 2):
                if k == k0 and si > 0:
                    continue  # no channels in a transition ring (model.md section 1)
                local_phi = phi - ring_frame_twist[k]
                xy = (r * math.cos(local_phi), r * math.sin(local_phi))
                nodes.append((k, (*xy, cab.channel_bottom)))
                nodes.append((k, (*xy, cab.channel_bottom + cab.channel_height)))
        k_end = seg_first_ring[end + 1]
        local_phi = phi - ring_frame_twist[k_end]
        nodes.append((k_end, (r * math.cos(local_phi), r * math.sin(local_phi),
                              cab.channel_bottom)))
        paths.append(nodes)
    J = max(len(p) for p in paths)
    node_ring = -np.ones((N_CABLES, J), dtype=np.int64)
    node_local = np.zeros((N_CABLES, J, 3))
    n_nodes = np.zeros(N_CABLES, dtype=np.int64)
    cross = -np.ones((N_CABLES, n), dtype=np.int64)
    for a, nodes in enumerate(paths):
        n_nodes[a] = len(nodes)
        for j, (k, p) in enumerate(nodes):
            node_ring[a, j] = k
            node_local[a, j] = p
        for j in range(len(nodes) - 1):
            k_lo, k_hi = nodes[j][0], nodes[j + 1][0]
            if k_lo == k_hi and not (np.allclose(nodes[j][1][:2], nodes[j + 1][1][:2])
                                     and nodes[j + 1][1][2] > nodes[j][1][2]):
                # the compiled kernel takes a span inside one ring to run along its axis
                raise ValueError(f"cable C{a + 1}: span {j} inside ring {k_lo} is not axial")
            for ib in range(k_lo, k_hi):  # beam ib (0-based) has its tip at ring ib + 1
                cross[a, ib] = j
    material = np.array([
        LINEAR if mat.model == "linear" else SUPERELASTIC, mat.E, mat.E_m, mat.eps_onset,
    ])
    arrays = ModelArrays(
        beam=beam, ring_pre=ring_pre, node_ring=node_ring, node_local=node_local,
        n_nodes=n_nodes, cross=cross, material=material, ring_start=ring_start,
        ring_length=ring_len, ring_twist_offset=ring_twist_offset, ring_twist=ring_twist,
        ring_frame_twist=ring_frame_twist, beam_start=beam_start, beam_segment=beam_segment,
        straight_lengths=np.zeros(N_CABLES), T_base_sensor=np.asarray(robot.T_base_sensor),
        entry_directions=cable_entry_directions(robot),
        ft_mode=np.array([1.0 if robot.ft_sensor_carries == "robot_and_guides" else 0.0]),
        length=robot.length, mu=cab.mu,
    )
    arrays.straight_lengths[:] = _straight_cable_lengths(arrays)
    return arrays


def _straight_cable_lengths(m: ModelArrays) -> np.ndarray:
    """Cable path lengths [m] of the undeformed robot, from the ring frames at zero deflection."""
    n = m.n_beams
    T_ring = np.zeros((n + 1, 4, 4))
    T_ring[0] = np.eye(4)
    for i in range(n):
        h_eff, dL = m.beam[i, B_H], m.beam[i, B_DL]
        # beam frame shifted back by dL, straight beam of length h + 2 dL, shifted back by dL
        T_ring[i + 1] = T_ring[i] @ m.ring_pre[i] @ transform_from_translation(z=h_eff - 2 * dL)
    lengths = np.zeros(N_CABLES)
    for a in range(N_CABLES):
        pts = [T_ring[m.node_ring[a, j]] @ np.r_[m.node_local[a, j], 1.0]
               for j in range(m.n_nodes[a])]
        pts = np.array(pts)[:, :3]
        lengths[a] = np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
    return lengths
