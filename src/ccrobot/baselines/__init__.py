"""Baseline models of the paper, through the same inputs and result type as ``ccrobot.solve``:
the core's TBCM, BCM(SM) and EB(SM) beams, and a Cosserat rod with (CRM(SM)) and without
(CRM) the superelastic law. See ``docs/baselines.md``."""

from ccrobot.baselines.cantilever import solve_cantilever
from ccrobot.baselines.models import DEFAULT_MODELS, MODELS, solve_model
from ccrobot.baselines.rod import solve_rod

__all__ = ["DEFAULT_MODELS", "MODELS", "solve_cantilever", "solve_model", "solve_rod"]
