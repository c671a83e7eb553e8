"""``ccrobot compare`` from the command line."""

from __future__ import annotations

import csv

from ccrobot.cli import main


def test_cli_compare_quick(tmp_path, capsys):
    rc = main(["compare", "--quick", "--models", "tbcm,crm", "--out", str(tmp_path)])
    assert rc == 0
    assert (tmp_path / "compare.csv").exists() and (tmp_path / "compare-planeA.png").exists()
    assert "median rate" in capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    assert {r["model"] for r in rows} == {"tbcm", "crm"}
    assert all(int(r["n_converged"]) == int(r["n_solves"]) for r in rows)
    # a PNG that matplotlib wrote whole (signature and the IEND chunk last)
    png = (tmp_path / "compare-planeA.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[-8:-4] == b"IEND"


def test_cli_compare_bad_model(tmp_path):
    assert main(["compare", "--models", "tbcm,nope", "--out", str(tmp_path)]) == 2

