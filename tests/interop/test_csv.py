"""CSV import by a column map: the worked example of docs/interop.md, run as written, and the
one-line errors for unknown columns, units, streams and missing ones."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from ccrobot.cli import EXIT_OK, EXIT_USAGE, main
from ccrobot.frames import read_recording

DOC = Path(__file__).resolve().parents[2] / "docs" / "interop.md"


def _example(name: str) -> str:
    text = DOC.read_text()
    m = re.search(rf"<!-- example: {re.escape(name)} -->\n```\w+\n(.*?)```", text, re.S)
    assert m, f"docs/interop.md has no example {name}"
    return m.group(1)


@pytest.fixture
def example(tmp_path):
    csv = tmp_path / "lab.csv"
    cmap = tmp_path / "lab_columns.toml"
    csv.write_text(_example("lab.csv"))
    cmap.write_text(_example("lab_columns.toml"))
    return csv, cmap


def test_worked_example_imports_in_si(example, tmp_path, capsys):
    csv, cmap = example
    out = tmp_path / "lab.h5"
    assert main(["import", str(csv), "--columns", str(cmap), "-o", str(out)]) == EXIT_OK
    rec = read_recording(out)
    assert rec.kind == "imported_session"
    assert rec.meta["robot"] == "dual" and rec.meta["tip_force_N"] == [0.0, 0.0, 0.0]
    # the counts docs/interop.md states
    n = {k: s.time.size for k, s in rec.streams.items()}
    assert n == {"gauges": 17, "ft": 17, "command": 17, "tracker": 9}
    g, ft, trk = rec["gauges"], rec["ft"], rec["tracker"]
    np.testing.assert_allclose(g.time[:3], [0.0, 1e-3, 2e-3], rtol=0, atol=1e-15)  # ms -> s
    assert g["tension"].shape == (17, 8) and g["tension"][1, 0] == pytest.approx(2.1, abs=1e-12)
    assert g["tension"][1, 4] == pytest.approx(1.921, abs=1e-12)  # C5 in the fifth column
    assert ft["wrench"][0, 0] == pytest.approx(1.2e-3, abs=1e-15)  # mN -> N
    assert ft["wrench"][0, 3] == pytest.approx(0.05e-3, abs=1e-15)  # N mm -> N m
    np.testing.assert_allclose(trk.time, np.arange(0, 17, 2) * 1e-3, atol=1e-15)
    T = trk["T_base_tip"][1]
    assert T[0, 3] == pytest.approx(0.125e-3, abs=1e-15) and T[2, 3] == pytest.approx(0.052)
    # the quaternion (0, sin(a/2), 0, cos(a/2)) is a rotation by a about y
    a = 2 * np.arcsin(0.0024)
    assert T[0, 2] == pytest.approx(np.sin(a), abs=1e-6) and np.allclose(T[3], [0, 0, 0, 1])
    assert rec["command"]["direction"].dtype.kind == "i"


def test_worked_example_is_read_by_identify_and_estimate(example, tmp_path):
    from ccrobot.identify import fit_data_from_sessions
    from ccrobot.robot import load_robot

    csv, cmap = example
    out = tmp_path / "lab.h5"
    assert main(["import", str(csv), "--columns", str(cmap), "-o", str(out)]) == EXIT_OK
    data = fit_data_from_sessions([read_recording(out)], load_robot("dual"))  # identify's reader
    assert data.n == 9 and data.tensions.shape == (9, 8)
    est = tmp_path / "est"
    assert main(["estimate", str(out), "--out", str(est)]) == EXIT_OK
    m = json.loads((est / "metrics.json").read_text())
    assert m["n_frames"] == 17  # one estimate per F/T sample; no truth: the errors are NaN
    assert read_recording(est / "estimates.h5")["estimate"]["force"].shape == (17, 3)


def _run_import(tmp_path, csv_text, map_text, *extra):
    csv, cmap = tmp_path / "x.csv", tmp_path / "x.toml"
    csv.write_text(csv_text)
    cmap.write_text(map_text)
    return main(["import", str(csv), "--columns", str(cmap), "-o", str(tmp_path / "x.h5"), *extra])


_MAP = """
[columns]
t_s = { stream = "time", unit = "s" }
Fx = { stream = "ft.wrench", index = 1, unit = "N" }
Fy = { stream = "ft.wrench", index = 2, unit = "N" }
Fz = { stream = "ft.wrench", index = 3, unit = "N" }
Mx = { stream = "ft.wrench", index = 4, unit = "N m" }
My = { stream = "ft.wrench", index = 5, unit = "N m" }
Mz = { stream = "ft.wrench", index = 6, unit = "N m" }
"""
_CSV = "t_s,Fx,Fy,Fz,Mx,My,Mz\n0,1,2,3,4,5,6\n0.001,1,2,3,4,5,6\n"


@pytest.mark.parametrize(
    "csv_text, map_text, extra, words",
    [
        (_CSV.replace("Mz\n", "Mz,extra1,extra2\n").replace("6\n", "6,0,0\n"), _MAP, (),
         ["unknown columns extra1, extra2"]),
        (_CSV, _MAP.replace('unit = "N m" }\nMz', 'unit = "lbf in" }\nMz'), (),
         ["unknown units", "My", "lbf in", "N mm"]),
        (_CSV, _MAP.replace('"ft.wrench", index = 6', '"ft.wrenches", index = 6'), (),
         ["unknown streams", "ft.wrenches"]),
        (_CSV.replace(",Mz", "").replace(",6\n", "\n"), _MAP, (), ["missing columns Mz"]),
        (_CSV, _MAP, ("--for", "estimate,identify"),
         ["missing streams gauges.tension (estimate)", "tracker.T_base_tip (identify)",
          "command.direction (identify)", "robot (identify)"]),
        (_CSV.replace("0.001,1", "0.001,one"), _MAP, (), ["line 3", "'Fx'", "'one'"]),
        (_CSV, _MAP.replace('index = 6, unit = "N m" }', 'unit = "N m" }'), (), ["index"]),
        (_CSV + "0.002,1,2,3,4,5,\n", _MAP, (), ["line 4", "Mz empty"]),
    ],
)  # fmt: skip
def test_bad_maps_and_rows_are_named_in_one_line(
    tmp_path, capsys, csv_text, map_text, extra, words
):
    assert _run_import(tmp_path, csv_text, map_text, *extra) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "x.h5").exists()


def test_a_small_map_imports_and_ignore_skips_columns(tmp_path):
    csv = _CSV.replace("Mz\n", "Mz,note\n").replace("6\n", "6,x\n")
    assert _run_import(tmp_path, csv, 'ignore = ["note"]\n' + _MAP) == EXIT_OK
    rec = read_recording(tmp_path / "x.h5")
    np.testing.assert_array_equal(rec["ft"]["wrench"], [[1, 2, 3, 4, 5, 6]] * 2)
