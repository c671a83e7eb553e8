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


# Contact radius: on the tube surface or on the backbone, nothing else
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [0.1, 0.5e-3, 2e-3, "surface + 5 um", 2e-6])
def test_a_contact_radius_off_the_tube_is_refused_naming_value_and_allowed(single, radius):
    surface = single.outer_diameter / 2
    if radius == "surface + 5 um":
        radius = surface + 5e-6
    c = ccrobot.Contact([0.0, 0.1, 0.0], s=0.01, radius=radius)
    for contact in (c, [c], ccrobot.Contact([0.0, 0.1, 0.0], s=[0.01, 0.012], radius=radius)):
        with pytest.raises(ValueError) as info:
            ccrobot.solve(single, {"C1": 1.0}, contact=contact)
        message = str(info.value)
        assert "contact.radius" in message and f"{radius * 1e3:.6g} mm" in message
        assert f"{surface * 1e3:.6g} mm (the tube surface" in message
        assert "0 (the backbone)" in message and "within 0.001 mm" in message
    with pytest.raises(ValueError, match=rf"contact\.radius = {radius * 1e3:.6g} mm"):
        ccrobot.solve(single, {"C1": 1.0}, contact=c, method="loop")


def test_a_contact_radius_on_the_surface_or_backbone_solves_as_before(single):
    surface = single.outer_diameter / 2
    base = ccrobot.solve(single, {"C1": 1.0}, contact=ccrobot.Contact([0, 0.1, 0], s=0.01))
    for r in (surface, surface + 0.5e-6, np.float64(surface)):
        res = ccrobot.solve(single, {"C1": 1.0},
                            contact=ccrobot.Contact([0, 0.1, 0], s=0.01, radius=r))
        assert res.converged
        np.testing.assert_allclose(res.tip_position, base.tip_position, atol=1e-8)
    assert ccrobot.solve(single, {"C1": 1.0},
                         contact=ccrobot.Contact([0, 0.1, 0], s=0.01, radius=0)).converged


# Flags are booleans
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["unloading", "continuation", "full_output", "parallel"])
@pytest.mark.parametrize("value", ["False", "True", 0, 1, None, [0, 1]])
def test_a_flag_that_is_not_a_bool_is_refused_naming_field_and_value(single, flag, value):
    if value is None and flag == "parallel":
        return  # parallel=None is the documented default (automatic)
    if isinstance(value, list) and flag != "unloading":
        value = object()
    with pytest.raises(ValueError) as info:
        ccrobot.solve(single, np.ones((2, 8)), **{flag: value})
    message = str(info.value)
    assert f"{flag} = " in message and "bool" in message
    if isinstance(value, str):
        assert repr(value) in message


@pytest.mark.parametrize("flag", ["continuation", "full_output"])
def test_solver_flags_are_checked_at_construction(single, flag):
    with pytest.raises(ValueError, match=rf"{flag} = 'False'"):
        ccrobot.Solver(single, **{flag: "False"})


def test_single_solve_refuses_a_string_unloading(single):
    with pytest.raises(ValueError, match=r"unloading = 'False'"):
        ccrobot.solve(single, {"C1": 3.0}, unloading="False")
    with pytest.raises(ValueError, match=r"unloading = 'False'"):
        ccrobot.solve(single, {"C1": 3.0}, unloading="False", method="loop")


def test_bool_flags_numpy_bools_and_bool_arrays_are_accepted(single):
    t = {"C1": 3.0}
    ref = ccrobot.solve(single, t, unloading=True)
    for value in (np.True_, np.array(True)):
        res = ccrobot.solve(single, t, unloading=value)
        np.testing.assert_array_equal(np.reshape(res.tip_position, -1), ref.tip_position)
    res = ccrobot.solve(single, np.full((2, 8), 1.0), unloading=np.array([True, False]),
                        parallel=np.False_, continuation=np.True_, full_output=np.True_)
    assert res.converged.all()


# tip_force: exactly three components
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0.1, [0.1], np.zeros((2, 4)), "abc"])
def test_a_tip_force_without_three_components_is_refused(single, value):
    with pytest.raises(ValueError, match=r"tip_force (has shape|= 'abc')"):
        ccrobot.solve(single, {"C1": 1.0}, tip_force=value)


# Cable keys, numbers, bools and the empty batch
# --------------------------------------------------------------------------------------


def test_duplicate_cable_keys_after_case_folding_are_refused(single):
    with pytest.raises(ValueError, match=r"cable keys 'C1' and 'c1' both name cable C1"):
        ccrobot.solve(single, {"C1": 3.0, "c1": 0.0})


def test_numpy_scalars_are_accepted_where_numbers_are(single):
    ref = ccrobot.solve(single, {"C1": 3.0, "C2": 1.0},
                        contact=ccrobot.Contact([0, 0.05, 0], s=0.01, theta=0.5))
    for f, i in ((np.float64, np.int64), (np.float32, np.int32)):
        res = ccrobot.solve(single, {"C1": f(3.0), "C2": i(1)},
                            contact=ccrobot.Contact([0, 0.05, 0], s=f(0.01), theta=f(0.5)),
                            tol=f(ref.info["tol"]) if f is np.float64 else ref.info["tol"],
                            max_iter=i(200))
        assert res.converged
        np.testing.assert_allclose(res.tip_position, ref.tip_position,
                                   atol=0 if f is np.float64 else 1e-7)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(tensions={"C1": True}), r"tensions\['C1'\] = True: must be a number"),
        (dict(tensions={"C1": "3"}), r"tensions\['C1'\] = '3': must be a number"),
        (dict(tensions=np.ones(8, dtype=bool)), r"tensions have dtype bool"),
        (dict(tensions=["1"] * 8), r"tensions have dtype <U1"),
        (dict(tensions={"C1": 1.0}, tol=True), r"tol = True"),
        (dict(tensions={"C1": 1.0}, tol="1e-9"), r"tol = '1e-9'"),
        (dict(tensions={"C1": 1.0}, max_iter=np.True_), r"max_iter = "),
        (dict(tensions={"C1": 1.0}, max_iter=10.0), r"max_iter = 10\.0"),
    ],
)
def test_bools_and_strings_are_not_numbers(single, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.solve(single, **kwargs)


@pytest.mark.parametrize("name", ["s", "theta"])
@pytest.mark.parametrize("value", [True, np.True_, "0.01", None])
def test_contact_s_and_theta_refuse_bools_and_strings(name, value):
    kwargs = dict(force=[0.0, 0.0, 1.0], s=0.01)
    kwargs[name] = value
    with pytest.raises(ValueError, match=rf"contact\.{name} = "):
        ccrobot.Contact(**kwargs)


@pytest.mark.parametrize("shape", [(0, 8), (0, 3, 8), (3, 0, 8)])
def test_an_empty_batch_gives_an_empty_result(single, shape):
    res = ccrobot.solve(single, np.zeros(shape))
    assert res.tip_position.shape == (*shape[:-1], 3)
    assert np.shape(res.converged) == shape[:-1]
    res = ccrobot.solve(single, np.zeros(shape), tip_force=[0.0, 0.0, 0.1],
                        unloading=True, full_output=False)
    assert res.tip_position.shape == (*shape[:-1], 3)


# Messages never embed whole arrays
# --------------------------------------------------------------------------------------


def test_messages_name_the_first_bad_entry_and_a_count_not_the_array(single):
    t = np.zeros((100_000, 8))
    t[7, 2] = math.nan
    t[9, 0] = math.inf
    with pytest.raises(ValueError) as info:
        ccrobot.solve(single, t)
    message = str(info.value)
    assert "tensions[7, 2] = nan" in message and "2 of 800000 values" in message
    assert len(message) < 300
    f = np.zeros((50_000, 3))
    f[3, 1] = math.nan
    for call, field in ((lambda: ccrobot.Contact(f, s=0.01), "contact.force"),
                        (lambda: ccrobot.Contact([0, 0, 1], s=np.r_[np.zeros(9999), np.nan]),
                         "contact.s"),
                        (lambda: ccrobot.solve(single, {"C1": 1.0}, tip_force=f), "tip_force")):
        with pytest.raises(ValueError) as info:
            call()
        message = str(info.value)
        assert field in message and "1 of" in message and len(message) < 300, message
    with pytest.raises(ValueError) as info:
        ccrobot.solve(single, {"C1": 1.0}, contact=[ccrobot.Contact([0, 0, 1], s=0.01),
                                                   list(range(100_000))])
    assert len(str(info.value)) < 300
