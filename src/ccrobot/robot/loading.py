"""Robot files: TOML in designer units (mm, deg, GPa, N), converted to SI once, here.

A robot file looks like ``presets/dual.toml``; every key carries its unit in its name.
Unknown keys are rejected (a misspelt key would otherwise be silently ignored).
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from ccrobot.files import check_regular_file
from ccrobot.robot.description import (
    DEFAULT_STRAIN_LIMIT,
    FT_SENSOR_CARRIES,
    N_CABLES,
    Cables,
    Material,
    Robot,
    Segment,
)
from ccrobot.units import DEG, MM

GPA = 1e9

#: Largest robot file read [bytes] (the presets are about 2 kB).
MAX_FILE_BYTES = 1 << 20
#: Most beams a robot may have, over all its segments (the presets have 12 to 24).
MAX_BEAMS = 1000

PRESETS = ("single", "dual", "single-linear", "dual-linear")

_TOP_KEYS = {"name", "description", "outer_diameter_mm", "tip_cap_length_mm", "material",
             "cables", "ft_sensor", "segment"}
_MATERIAL_KEYS = {"model", "E_GPa", "nu", "E_m_GPa", "eps_onset", "strain_limit"}
_CABLE_KEYS = {"angles_deg", "pitch_diameter_mm", "channel_bottom_mm", "channel_height_mm",
               "channel_parity", "end_segment", "mu", "drive_compliance_mm_per_N"}
_SENSOR_KEYS = {"position_mm", "rpy_deg", "carries"}
_SEGMENT_KEYS = {"name", "n_beams", "beam_height_mm", "beam_thickness_mm", "beam_depth_mm",
                 "ring_length_mm", "gap_mm", "twist_deg", "root_length_mm",
                 "beam_thickness_factors", "rim_radius_mm", "notch_gap_mm"}


def _cut(value, limit: int = 80) -> str:
    """repr of ``value`` cut to ``limit`` characters (a long list is not shown whole)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    more = f", {len(value)} entries" if isinstance(value, list | tuple | set | dict) else ""
    return f"{text[:limit]}...(cut{more})"


def _table(doc: dict, key: str, where: str) -> dict:
    value = doc.get(key)
    if not isinstance(value, dict):
        raise ValueError(f"{where}: missing table [{key}]")
    return value


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {_cut(unknown)}; allowed: {sorted(allowed)}"
        )


def _number(table: dict, key: str, where: str, default: float | None = None,
            positive: bool = False, nonnegative: bool = False) -> float:
    """A number from ``table`` in file units, checked where the file's key and value can be
    named (the dataclasses check again, in SI)."""
    if key not in table:
        if default is None:
            raise ValueError(f"{where}: missing key '{key}'")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}.{key} = {_cut(value)}: must be a finite number")
    if positive and not value > 0:
        raise ValueError(f"{where}.{key} = {value!r}: must be > 0")
    if nonnegative and not value >= 0:
        raise ValueError(f"{where}.{key} = {value!r}: must be >= 0")
    return float(value)


#: Range of every angle in a robot file [deg] (a turn either way).
ANGLE_RANGE_DEG = (-360.0, 360.0)


def _numbers(table: dict, key: str, where: str, n: int, lo: float, hi: float,
             default: list | None = None) -> list[float]:
    """A list of ``n`` numbers in [lo, hi] (booleans, strings and nested lists refused)."""
    value = table.get(key, default)
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(
            f"{where}.{key} = {_cut(value)}: must be a list of {n} entries (a list of {n} numbers)"
        )
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise ValueError(
                f"{where}.{key}[{i}] = {_cut(v)}: must be a number in [{lo:g}, {hi:g}]"
            )
    return [float(v) for v in value]


def _angle(table: dict, key: str, where: str) -> float:
    v = _number(table, key, where, 0.0)
    lo, hi = ANGLE_RANGE_DEG
    if not lo <= v <= hi:
        raise ValueError(f"{where}.{key} = {v!r}: must lie in [{lo:g}, {hi:g}] deg")
    return v


def _list(table: dict, key: str, where: str, n: int) -> list:
    value = table.get(key)
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(f"{where}.{key} = {_cut(value)}: must be a list of {n} entries")
    return value


def _build(cls, where: str, **fields):
    """Construct a description dataclass; its validation errors name the file and table."""
    try:
        return cls(**fields)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc} (the value is shown in SI units: m, rad, Pa)") from None


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (angles in rad), shape (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def robot_from_toml_dict(doc: dict, source: str = "<robot>") -> Robot:
    """Build a :class:`Robot` (SI) from a parsed TOML document in designer units."""
    _check_keys(doc, _TOP_KEYS, source)
    mat = _table(doc, "material", source)
    _check_keys(mat, _MATERIAL_KEYS, f"{source} [material]")
    model = mat.get("model", "linear")
    material = _build(
        Material, f"{source} [material]",
        model=model,
        E=_number(mat, "E_GPa", f"{source} [material]", positive=True) * GPA,
        nu=_number(mat, "nu", f"{source} [material]"),
        E_m=_number(mat, "E_m_GPa", f"{source} [material]", 0.0) * GPA,
        eps_onset=_number(mat, "eps_onset", f"{source} [material]", 0.0),
        # dimensionless in the file too (0.08 = 8 %), like eps_onset
        strain_limit=_number(mat, "strain_limit", f"{source} [material]",
                             DEFAULT_STRAIN_LIMIT, positive=True),
    )
    cab = _table(doc, "cables", source)
    where = f"{source} [cables]"
    _check_keys(cab, _CABLE_KEYS, where)
    angles = [v * DEG for v in _numbers(cab, "angles_deg", where, N_CABLES, *ANGLE_RANGE_DEG)]
    parity = _list(cab, "channel_parity", where, N_CABLES)
    for a, v in enumerate(parity):
        if isinstance(v, bool) or v not in (0, 1):
            raise ValueError(f"{where}.channel_parity[{a}] = {_cut(v)}: must be 0 or 1")
    end_seg = _list(cab, "end_segment", where, N_CABLES)
    for a, v in enumerate(end_seg):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{where}.end_segment[{a}] = {_cut(v)}: must be an integer (1-based)")
    cables = _build(
        Cables, where,
        angles=tuple(angles),
        pitch_radius=_number(cab, "pitch_diameter_mm", where, positive=True) * MM / 2,
        channel_bottom=_number(cab, "channel_bottom_mm", where, nonnegative=True) * MM,
        channel_height=_number(cab, "channel_height_mm", where, positive=True) * MM,
        channel_parity=tuple(parity),
        end_segment=tuple(int(v) - 1 for v in end_seg),  # 1-based in files
        mu=_number(cab, "mu", where, nonnegative=True),
        drive_compliance=_number(cab, "drive_compliance_mm_per_N", where, 0.0,
                                 nonnegative=True) * MM,
    )
    segs_doc = doc.get("segment")
    if not isinstance(segs_doc, list) or not segs_doc:
        raise ValueError(f"{source}: at least one [[segment]] table is required")
    if len(segs_doc) > MAX_BEAMS:
        raise ValueError(f"{source}: {len(segs_doc)} [[segment]] tables: at most {MAX_BEAMS} "
                         f"beams in all (MAX_BEAMS), so at most {MAX_BEAMS} segments")
    segments = []
    total_beams = 0
    for k, s in enumerate(segs_doc):
        where = f"{source} [[segment]] #{k + 1}"
        if not isinstance(s, dict):
            raise ValueError(f"{where} = {_cut(s)}: must be a table")
        _check_keys(s, _SEGMENT_KEYS, where)
        n_beams = s.get("n_beams")
        if isinstance(n_beams, bool) or not isinstance(n_beams, int):
            raise ValueError(f"{where}.n_beams = {_cut(n_beams)}: must be an integer")
        total_beams += max(n_beams, 0)
        if total_beams > MAX_BEAMS:
            raise ValueError(f"{where}.n_beams = {n_beams}: brings the robot to {total_beams} "
                             f"beams; at most {MAX_BEAMS} in all (MAX_BEAMS)")
        segments.append(
            _build(
                Segment, where,
                name=str(s.get("name", chr(ord("A") + k))),
                n_beams=n_beams,
                beam_height=_number(s, "beam_height_mm", where, positive=True) * MM,
                beam_thickness=_number(s, "beam_thickness_mm", where, positive=True) * MM,
                beam_depth=_number(s, "beam_depth_mm", where, positive=True) * MM,
                ring_length=_number(s, "ring_length_mm", where, positive=True) * MM,
                gap=_number(s, "gap_mm", where, 0.0, nonnegative=True) * MM,
                twist=_angle(s, "twist_deg", where) * DEG,
                root_length=_number(s, "root_length_mm", where, 0.0, nonnegative=True) * MM,
                beam_thickness_factors=tuple(
                    _numbers(s, "beam_thickness_factors", where, n_beams, 0.5, 1.5)
                    if "beam_thickness_factors" in s else ()),
                rim_radius=(_number(s, "rim_radius_mm", where, positive=True) * MM
                            if "rim_radius_mm" in s else None),
                notch_gap=(_number(s, "notch_gap_mm", where, positive=True) * MM
                           if "notch_gap_mm" in s else None),
            )
        )
    T = np.eye(4)
    carries = "robot_and_guides"
    if "ft_sensor" in doc:
        ft = _table(doc, "ft_sensor", source)
        where = f"{source} [ft_sensor]"
        _check_keys(ft, _SENSOR_KEYS, where)
        pos = _numbers(ft, "position_mm", where, 3, -1e4, 1e4, default=[0.0, 0.0, 0.0])
        rpy = _numbers(ft, "rpy_deg", where, 3, *ANGLE_RANGE_DEG, default=[0.0, 0.0, 0.0])
        carries = ft.get("carries", carries)
        if carries not in FT_SENSOR_CARRIES:
            raise ValueError(f"{where}.carries = {_cut(carries)}: must be one of "
                             f"{', '.join(map(repr, FT_SENSOR_CARRIES))}")
        T[:3, :3] = rotation_from_rpy(*(float(v) * DEG for v in rpy))
        T[:3, 3] = np.asarray(pos, dtype=float) * MM
    for a, v in enumerate(end_seg):
        if not 1 <= v <= len(segments):
            raise ValueError(
                f"{source} [cables].end_segment[{a}] = {v}: must be a segment number in "
                f"[1, {len(segments)}] (1-based, in file order)"
            )
    return _build(
        Robot, source,
        name=str(doc.get("name", Path(source).stem)),
        description=str(doc.get("description", "")),
        outer_diameter=_number(doc, "outer_diameter_mm", source, positive=True) * MM,
        tip_cap_length=_number(doc, "tip_cap_length_mm", source, positive=True) * MM,
        segments=tuple(segments),
        cables=cables,
        material=material,
        T_base_sensor=tuple(map(tuple, T)),
        ft_sensor_carries=carries,
    )


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a robot: a preset name (``single``, ``dual``, ``single-linear``, ``dual-linear``) or
    the path of a TOML robot file.

    Raises
    ------
    ValueError
        For a malformed file, naming the table, key, value and allowed range.
    FileNotFoundError
        For a path that does not exist (and is not a preset name).

    Examples
    --------
    >>> robot = load_robot("dual")
    >>> robot.n_beams, round(robot.length * 1e3, 1)
    (24, 40.3)
    """
    if isinstance(name_or_path, str) and name_or_path in PRESETS:
        text = resources.files("ccrobot.robot").joinpath(f"presets/{name_or_path}.toml")
        return robot_from_toml_dict(tomllib.loads(text.read_text()), f"preset '{name_or_path}'")
    path = Path(name_or_path)
    if not path.exists():
        raise FileNotFoundError(
            f"robot '{name_or_path}': no such file, and not a preset (presets: {', '.join(PRESETS)})"
        )
    return robot_from_toml_dict(_parse_file(path), str(path))


def _parse_file(path: Path) -> dict:
    """The parsed TOML of a robot file: a regular file (not a folder or a device such as
    /dev/zero) of at most ``MAX_FILE_BYTES``, in UTF-8; checked before its bytes are read
    (:func:`ccrobot.files.check_regular_file`, the check every input file of the CLI gets)."""
    check_regular_file(path, max_bytes=MAX_FILE_BYTES, what="robot file")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read as a robot file: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:  # grew since the stat
        raise ValueError(f"{path}: more than {MAX_FILE_BYTES} bytes: a robot file may hold at "
                         f"most {MAX_FILE_BYTES} bytes (MAX_FILE_BYTES, 1 MiB)")
    try:
        text = data.decode("utf-8-sig")  # a byte-order mark (Windows editors) is not TOML
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file (byte {exc.start}): a robot file is "
                         "TOML text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc
    except RecursionError:
        raise ValueError(f"{path}: arrays or tables nested too deeply for a robot file") from None
