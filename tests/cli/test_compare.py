"""``ccrobot compare`` from the command line."""

from __future__ import annotations

from ccrobot.cli import main


def test_cli_compare_quick(tmp_path, capsys):
    rc = main(["compare", "--quick", "--models", "tbcm,crm", "--out", str(tmp_path)])
    assert rc == 0
    assert (tmp_path / "compare.csv").exists() and (tmp_path / "compare-planeA.png").exists()
    assert "median rate" in capsys.readouterr().out


def test_cli_compare_bad_model(tmp_path):
    assert main(["compare", "--models", "tbcm,nope", "--out", str(tmp_path)]) == 2

