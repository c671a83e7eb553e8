"""Beam responses (TBCM variants, BCM, Euler-Bernoulli) and material laws."""

from ccrobot.beams.material import (
    LINEAR,
    SUPERELASTIC,
    curvature_from_moment,
    moment_from_curvature,
    secant_stiffness,
)
from ccrobot.beams.moment import mean_bending_moment
from ccrobot.beams.tbcm import (
    VARIANT_BCM,
    VARIANT_E,
    VARIANT_EB,
    VARIANT_H,
    VARIANTS,
    beam_coefficients,
    beam_response,
    shear_parameter,
)

__all__ = ["LINEAR", "SUPERELASTIC", "VARIANTS", "VARIANT_BCM", "VARIANT_E", "VARIANT_EB",
           "VARIANT_H", "beam_coefficients", "beam_response", "curvature_from_moment",
           "mean_bending_moment", "moment_from_curvature", "secant_stiffness", "shear_parameter"]
