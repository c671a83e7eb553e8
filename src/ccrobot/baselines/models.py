"""The model registry: one call runs any of the paper's models on the same load case.

=========  ==========================================================  =====================
name       model                                                       paper's name
=========  ==========================================================  =====================
tbcm       core, ``beam="tbcm"`` (Timoshenko BCM), robot's material    This
tbcm_ng    the same, solved by the per-beam Python loop (``method=     This(NG)
           "loop"``): same results to 1e-9, the paper's speed baseline
bcm_sm     core, ``beam="bcm"`` (Awtar's BCM, no shear), robot's law   BCM(SM)
eb_sm      core, ``beam="eb"`` (linear Euler-Bernoulli beam per notch  EB(SM)
           with the secant stiffness of the robot's law)
crm        Cosserat rod (Simo-Reissner), linear material, same E       CRM
crm_sm     Cosserat rod (Simo-Reissner), robot's material law          CRM(SM)
=========  ==========================================================  =====================
"""

from __future__ import annotations

from typing import Any

from ccrobot.robot.description import Robot
from ccrobot.statics import StaticsResult, solve

from .rod import solve_rod

MODELS = {
    "tbcm": "core TBCM (shear), robot's material",
    "tbcm_ng": "core TBCM, per-beam Python loop (the paper's This(NG))",
    "bcm_sm": "core BCM (no shear), robot's material",
    "eb_sm": "core linear Euler-Bernoulli beam, robot's material (secant)",
    "crm": "Cosserat rod, linear material",
    "crm_sm": "Cosserat rod, robot's material",
}
_CORE_BEAM = {"tbcm": "tbcm", "tbcm_ng": "tbcm", "bcm_sm": "bcm", "eb_sm": "eb"}
# the comparison's default set: This(NG) gives This's numbers ~800x slower
DEFAULT_MODELS = ("tbcm", "bcm_sm", "eb_sm", "crm", "crm_sm")
_ROD_MATERIAL = {"crm": "linear", "crm_sm": "robot"}
_CORE_ONLY = ("method", "max_beam_angle", "parallel", "beam")
_ROD_ONLY = ("theory", "steps_per_beam", "web_radius", "material")


def solve_model(name: str, robot: Robot, tensions: Any, **kwargs: Any) -> StaticsResult:
    """Solve one load case (or batch) with the model called ``name``.

    Parameters
    ----------
    name : {"tbcm", "tbcm_ng", "bcm_sm", "eb_sm", "crm", "crm_sm"}
        See the module table.
    robot, tensions
        As in :func:`ccrobot.solve`.
    **kwargs
        ``contact``, ``tip_force``, ``unloading``, ``x0``, ``tol``, ``max_iter``,
        ``anderson``, ``continuation`` for every model; core-only (``method``,
        ``max_beam_angle``, ``parallel``) and rod-only (``theory``, ``steps_per_beam``,
        ``web_radius``) options are accepted only by their models. ``x0`` must come from the
        same family for the core models (a core ``StaticsResult``); the rod accepts any.

    Returns
    -------
    StaticsResult
        With ``info["model"] = name``.

    Examples
    --------
    >>> import ccrobot
    >>> from ccrobot.baselines import solve_model
    >>> robot = ccrobot.load_robot("single")
    >>> a = solve_model("tbcm", robot, {"C1": 2.0})
    >>> b = solve_model("crm_sm", robot, {"C1": 2.0})
    >>> bool(a.converged and b.converged)
    True
    """
    if name not in MODELS:
        raise ValueError(f"model = {name!r}: must be one of {', '.join(MODELS)}")
    if name in _CORE_BEAM:
        bad = sorted(set(kwargs) & set(_ROD_ONLY))
        if bad:
            raise ValueError(f"model {name!r} (core) does not take {', '.join(bad)}")
        x0 = kwargs.get("x0")
        if isinstance(x0, StaticsResult) and x0.info.get("model") in _ROD_MATERIAL:
            kwargs["x0"] = x0.state  # the rod's in-plane beam tip state is the core's state
        if name == "tbcm_ng":
            if kwargs.get("method", "loop") != "loop":
                raise ValueError("model 'tbcm_ng' is the loop method: drop method=")
            kwargs["method"] = "loop"
        result = solve(robot, tensions, beam=_CORE_BEAM[name], **kwargs)
    else:
        bad = sorted(set(kwargs) & set(_CORE_ONLY))
        if bad:
            raise ValueError(f"model {name!r} (rod) does not take {', '.join(bad)}")
        result = solve_rod(robot, tensions, material=_ROD_MATERIAL[name], **kwargs)
    result.info["model"] = name
    return result
