"""Bad inputs raise ValueError naming the field.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot

# 14. Bad inputs
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(tensions=[math.nan] + [0.0] * 7), r"tensions\[.*0.*\] = nan.*finite"),
        (dict(tensions=[0.0, -1.0] + [0.0] * 6), r"tensions\[.*1.*\] = -1.0 N.*>= 0.*C2"),
        (dict(tensions=[0.0] * 7), r"tensions have shape \(7,\).*8 cables"),
        (dict(tensions={"C9": 1.0}), r"unknown cable name 'C9'"),
        (dict(tensions={"C1": 1.0}, contact=ccrobot.Contact([0.1, 0, 0], s=-1e-3)), r"contact\.s"),
        (
            dict(tensions={"C1": 1.0}, contact=ccrobot.Contact([0.1, 0, 0], s=0.0202)),
            r"contact\.s = 20\.2 mm.*outside",
        ),
        (dict(tensions={"C1": 1.0}, tip_force=[0.0, math.nan, 0.0]), r"tip_force"),
        (dict(tensions={"C1": 1.0}, tip_force=[0.0, 1.0]), r"tip_force has shape"),
        (dict(tensions={"C1": 1.0}, beam="timoshenko"), r"beam = 'timoshenko'"),
        (dict(tensions={"C1": 1.0}, method="newton"), r"method = 'newton'"),
        (dict(tensions={"C1": 1.0}, tol=0.0), r"tol = 0\.0"),
        (dict(tensions={"C1": 1.0}, max_iter=0), r"max_iter = 0"),
        (dict(tensions={"C1": 1.0}, anderson=-1), r"anderson = -1"),
        (dict(tensions={"C1": 1.0}, x0=np.zeros((5, 3))), r"x0 has shape"),
        (dict(tensions=np.ones((2, 8)), unloading=[True, False, True]), r"unloading has shape"),
    ],
)
def test_bad_solve_inputs_raise_value_error_naming_the_field(single, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.solve(single, **kwargs)


def test_bad_tension_message_shows_a_plain_index(single):
    t = np.zeros((3, 8))
    t[2, 0] = math.nan
    with pytest.raises(ValueError, match=r"tensions\[2, 0\] = nan"):
        ccrobot.solve(single, t)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(force=[0.0, math.nan, 0.0], s=0.01), r"contact\.force .*finite"),
        (dict(force=[0.0, 1.0], s=0.01), r"contact\.force has shape"),
        (dict(force=[0.0, 0.0, 1.0], s=math.nan), r"contact\.s"),
        (dict(force=[0.0, 0.0, 1.0], s=0.01, radius=-1e-3), r"contact\.radius"),
    ],
)
def test_bad_contact_raises_value_error_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.Contact(**kwargs)


# --------------------------------------------------------------------------------------
