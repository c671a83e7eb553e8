"""Rig files: TOML in designer units (ms, mm) describing the hardware links, converted to SI here.

The keys and sections::

    name = "bench-1"
    robot = "dual"                   # a preset, or a robot TOML file (relative to this file)
    calibration = "cal/unit-3.json"  # the tension calibration (``ccrobot calibrate``), relative

    [ads]
    ams_net_id = "5.80.201.232.1.1"
    port = 851
    ip_address = "192.168.10.2"      # optional; "host" or "host:port"
    timeout_ms = 20
    buffer_length = 64
    n_gauges = 8
    n_axes = 4
    sample_period_ms = 1.0
    travel_unit = "mm"               # unit of the PLC's travel and setpoint variables

    [ads.variables]
    sample_counter = "GVL_Host.nSampleCounter"
    gauge_counts = "GVL_Host.aGaugeCounts"
    gauge_status = "GVL_Host.aGaugeStatus"
    encoder_travel = "GVL_Host.aEncoderTravel"
    setpoints = "GVL_Host.aSetpoints"
    heartbeat = "GVL_Host.nHostHeartbeat"
    safe_state = "GVL_Host.bSafeState"

    [netft]
    host = "192.168.1.1"
    port = 49152
    counts_per_N = 1000000
    counts_per_Nm = 1000000
    queue_length = 1024

    [watchdog]
    stale_after_ms = 30
    max_loss_rate = 0.05
    plc_timeout_ms = 30

Every key and section is optional; unknown keys are rejected (a misspelt key would otherwise
be silently ignored). ``robot`` and ``calibration`` paths are relative to the rig file's
folder (absolute paths are kept) and must name existing files; ``ccrobot run --robot`` /
``--calibration`` override them.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ccrobot.runtime.ads import AdsConfig, AdsVariables
from ccrobot.runtime.netft import NetFTConfig
from ccrobot.runtime.watchdog import WatchdogConfig

MS = 1e-3

_TOP_KEYS = {"name", "robot", "calibration", "ads", "netft", "watchdog"}
_ADS_KEYS = {
    "ams_net_id",
    "port",
    "ip_address",
    "timeout_ms",
    "buffer_length",
    "n_gauges",
    "n_axes",
    "sample_period_ms",
    "travel_unit",
    "variables",
}
_NETFT_KEYS = {
    "host",
    "port",
    "counts_per_N",
    "counts_per_Nm",
    "queue_length",
    "receive_timeout_ms",
}
# file key -> (config field, factor to SI)
_WATCHDOG_KEYS = {
    "stale_after_ms": ("stale_after_s", MS),
    "startup_grace_ms": ("startup_grace_s", MS),
    "max_loss_rate": ("max_loss_rate", None),
    "loss_window": ("loss_window", None),
    "max_gap": ("max_gap", None),
    "plc_timeout_ms": ("plc_timeout_s", MS),
    "loop_period_ms": ("loop_period_s", MS),
    "max_consecutive_misses": ("max_consecutive_misses", None),
    "max_iteration_ms": ("max_iteration_s", MS),
    "max_stall_ms": ("max_stall_s", MS),
}


@dataclass(frozen=True)
class RigConfig:
    """The hardware links of one rig (SI).

    Attributes
    ----------
    name : str
    ads : AdsConfig or None
        ``None`` when the file has no ``[ads]`` section.
    netft : NetFTConfig or None
        ``None`` when the file has no ``[netft]`` section.
    watchdog : WatchdogConfig
        Defaults where the file has no ``[watchdog]`` section.
    robot : str or None
        A robot preset name, or the absolute path of a robot TOML file.
    calibration : Path or None
        Absolute path of the tension calibration JSON.
    path : Path or None
        The rig file itself (None when made from a dict).
    """

    name: str = "rig"
    ads: AdsConfig | None = None
    netft: NetFTConfig | None = None
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    robot: str | None = None
    calibration: Path | None = None
    path: Path | None = None


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _scaled(table: dict, key: str, factor: float, where: str):
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}.{key} = {value!r}: must be a number")
    return value * factor


def _file_key(doc: dict, key: str, where: str, base: Path) -> Path | None:
    """The existing file named by ``doc[key]``, relative to ``base``; clear errors otherwise."""
    if key not in doc:
        return None
    value = doc[key]
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{where}: {key} = {value!r}: must be a file path (a non-empty string)")
    path = Path(value).expanduser()
    if not path.is_absolute():
        path = base / path
    if not path.exists():
        raise FileNotFoundError(
            f"{where}: {key} = {value!r}: no such file {str(path)!r} (paths are relative to "
            f"the rig file's folder {str(base)!r})"
        )
    if not path.is_file():
        raise ValueError(f"{where}: {key} = {value!r}: {str(path)!r} is not a regular file")
    return path.resolve()


def _robot_key(doc: dict, where: str, base: Path) -> str | None:
    from ccrobot.robot import PRESETS

    value = doc.get("robot")
    if value is None or (isinstance(value, str) and value in PRESETS):
        return value
    if not isinstance(value, str):
        raise ValueError(f"{where}: robot = {value!r}: must be a preset name or a file path")
    try:
        return str(_file_key(doc, "robot", where, base))
    except FileNotFoundError as e:
        raise FileNotFoundError(
            f"{e}; not a preset either (presets: {', '.join(PRESETS)})"
        ) from None


def rig_from_dict(doc: dict, where: str = "rig", base_dir: str | Path | None = None) -> RigConfig:
    """A :class:`RigConfig` from a parsed rig file (``tomllib`` output); ``robot`` and
    ``calibration`` paths are relative to ``base_dir`` (default: the working directory).

    Examples
    --------
    >>> rig = rig_from_dict({"netft": {"host": "192.168.1.1", "counts_per_N": 1e6},
    ...                      "watchdog": {"stale_after_ms": 20}})
    >>> rig.netft.counts_per_force, rig.watchdog.stale_after_s, rig.ads is None
    (1000000.0, 0.02, True)
    """
    _check_keys(doc, _TOP_KEYS, where)
    ads = netft = None
    if "ads" in doc:
        t = doc["ads"]
        _check_keys(t, _ADS_KEYS, f"{where}[ads]")
        if "variables" not in t:
            raise ValueError(f"{where}[ads]: missing table [ads.variables]")
        names = set(AdsVariables.__dataclass_fields__)
        _check_keys(t["variables"], names, f"{where}[ads.variables]")
        missing = sorted(names - set(t["variables"]))
        if missing:
            raise ValueError(f"{where}[ads.variables]: missing key(s) {missing}")
        kwargs = {
            k: t[k]
            for k in (
                "ams_net_id",
                "port",
                "ip_address",
                "buffer_length",
                "n_gauges",
                "n_axes",
                "travel_unit",
            )
            if k in t
        }
        if "timeout_ms" in t:
            kwargs["timeout_s"] = _scaled(t, "timeout_ms", MS, f"{where}[ads]")
        if "sample_period_ms" in t:
            kwargs["sample_period_s"] = _scaled(t, "sample_period_ms", MS, f"{where}[ads]")
        if "ams_net_id" not in kwargs:
            raise ValueError(f"{where}[ads]: missing key 'ams_net_id'")
        ads = AdsConfig(variables=AdsVariables(**t["variables"]), **kwargs)
    if "netft" in doc:
        t = doc["netft"]
        _check_keys(t, _NETFT_KEYS, f"{where}[netft]")
        if "host" not in t:
            raise ValueError(f"{where}[netft]: missing key 'host'")
        kwargs = {k: t[k] for k in ("host", "port", "queue_length") if k in t}
        if "counts_per_N" in t:
            kwargs["counts_per_force"] = float(_scaled(t, "counts_per_N", 1.0, f"{where}[netft]"))
        if "counts_per_Nm" in t:
            kwargs["counts_per_torque"] = float(_scaled(t, "counts_per_Nm", 1.0, f"{where}[netft]"))
        if "receive_timeout_ms" in t:
            kwargs["receive_timeout_s"] = _scaled(t, "receive_timeout_ms", MS, f"{where}[netft]")
        netft = NetFTConfig(**kwargs)
    watchdog = WatchdogConfig()
    if "watchdog" in doc:
        t = doc["watchdog"]
        _check_keys(t, set(_WATCHDOG_KEYS), f"{where}[watchdog]")
        kwargs = {}
        for key, (name, factor) in _WATCHDOG_KEYS.items():
            if key in t:
                kwargs[name] = (
                    t[key] if factor is None else _scaled(t, key, factor, f"{where}[watchdog]")
                )
        watchdog = WatchdogConfig(**kwargs)
    base = Path.cwd() if base_dir is None else Path(base_dir)
    name = doc.get("name", "rig")
    if not isinstance(name, str):
        raise ValueError(f"{where}: name = {name!r}: must be a string")
    return RigConfig(
        name=name,
        ads=ads,
        netft=netft,
        watchdog=watchdog,
        robot=_robot_key(doc, where, base),
        calibration=_file_key(doc, "calibration", where, base),
    )


def load_rig(path: str | Path) -> RigConfig:
    """Read a rig file (see the module docstring for its keys and sections).

    Raises
    ------
    FileNotFoundError
        The rig file, or a file it names, does not exist.
    ValueError
        A malformed file (TOML syntax, unknown key, bad value: named with the key).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"rig file {str(path)!r} does not exist (or is not a file)")
    try:
        with path.open("rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"rig file {str(path)!r}: not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"rig file {str(path)!r}: not UTF-8 text: {e}") from None
    rig = rig_from_dict(doc, where=str(path), base_dir=path.resolve().parent)
    return dataclasses.replace(rig, path=path.resolve())
