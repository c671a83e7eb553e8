"""Robot descriptions (SI dataclasses) and robot files (TOML, designer units)."""

from ccrobot.robot.description import CABLE_NAMES, N_CABLES, Cables, Material, Robot, Segment
from ccrobot.robot.loading import PRESETS, load_robot

__all__ = ["CABLE_NAMES", "N_CABLES", "PRESETS", "Cables", "Material", "Robot", "Segment",
           "load_robot"]
