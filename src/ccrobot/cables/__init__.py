"""Cable routing through the rings: node positions, span directions, deflection angles and
capstan friction (the cable-span kernel shared by the core solver and the rod baseline)."""

from ccrobot.cables.friction import spans_with_memory
from ccrobot.cables.spans import cable_spans

__all__ = ["cable_spans", "spans_with_memory"]
