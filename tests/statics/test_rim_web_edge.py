"""The rim force of a closed notch whose open web would buckle (docs/model.md section 4, the
rims): the bracket starts from a placeholder gap at N = 0, where the open web has no response,
and an interpolant can land where the web still buckles; the solve must go on above it.

The loads are those of the first web of segment B (`dual`, beam 12) at the equilibrium of
working-range set 1296 (tests/statics/test_working_range.py): 24.8 N of compression on a
notch closed at 0.39 rad."""

from __future__ import annotations

import numpy as np

import ccrobot
from ccrobot.statics import loop as statics_loop
from ccrobot.statics._contact import RIM_OK, _response, beam_with_rims, rim_gap

# (F_r [N], F_z [N], M [N m]) of beam 12 and its state (r [m], z [m], theta [rad])
LOADS = np.array([-1.4398033889847239e00, -2.4801278109587646e01, 7.2437226352965100e-03])
STATE = np.array([2.2818006529309138e-04, 9.6112756506558546e-04, 3.9452735243008924e-01])


def test_the_rims_hold_a_closed_web_under_compression_beyond_its_buckling_load():
    """Compressions 0.9-1.1 x: the open web buckles at every one (no response at N = 0), the
    rims hold the gap at 0 with 2.4-2.9 N (before the guard about half of these failed: the
    first interpolant fell at the edge of the web's stability, about 1.8 N), and the loop
    reference finds the same rim force."""
    model = ccrobot.Solver(ccrobot.load_robot("dual")).model
    bm, mat = model.beam[12], model.material
    h = bm[1]
    for f in np.linspace(0.9, 1.1, 41):
        Fz = f * LOADS[1]
        assert not _response(LOADS[0], Fz, LOADS[2], STATE, 0.0, 1.0, bm, mat, 0)[3]
        y, th, xa, EI, N, code = beam_with_rims(LOADS[0], Fz, LOADS[2], STATE, bm, mat, 0)
        assert code == RIM_OK, f
        assert 2.4 < N < 2.9, (f, N)  # [N]
        assert abs(rim_gap(h * (1.0 + xa), th, 1.0, bm)) < 1e-13 * h  # [m]
        load = np.array([LOADS[0], Fz, LOADS[2]])
        _, buckled, failed, n_loop = statics_loop.beam_with_rims(model, 12, load, STATE, 0)
        assert not buckled and not failed
        assert abs(n_loop - N) < 1e-9 * N  # [N]
