"""Optional extras (ccrobot.extras, docs/cli.md): the core runs without scikit-learn and Dask;
a command that needs one names its extra in one line and exits with code 6."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from ccrobot.cli import EXIT_MISSING_EXTRA, exit_code_of, main
from ccrobot.extras import MissingExtraError, require


@pytest.fixture
def without(monkeypatch):
    """Make ``import NAME`` fail for the given top-level modules (and their submodules)."""

    def hide(*names):
        for name in list(sys.modules):
            if name.split(".")[0] in names:
                monkeypatch.delitem(sys.modules, name)
        for name in names:
            monkeypatch.setitem(sys.modules, name, None)

    return hide


def test_require_names_the_extra(without):
    without("sklearn")
    with pytest.raises(MissingExtraError, match=r"needs the optional extra 'fit' \(scikit-learn"):
        require("sklearn", "fit", "this")
    assert exit_code_of(MissingExtraError("x")) == EXIT_MISSING_EXTRA


def _sessions(tmp_path):
    out = tmp_path / "s"
    assert (
        main(
            [
                "calibrate",
                "simulate",
                "-o",
                str(out),
                "--sessions",
                "3",
                "--duration-s",
                "6",
                "--rate-Hz",
                "100",
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_calibrate_fit_without_scikit_learn(tmp_path, capsys, without):
    sessions = _sessions(tmp_path)
    capsys.readouterr()
    without("sklearn")
    code = main(["calibrate", "fit", str(sessions), "-o", str(tmp_path / "cal.json")])
    err = capsys.readouterr().err
    assert code == EXIT_MISSING_EXTRA and len(err.splitlines()) == 1
    assert "optional extra 'fit'" in err and "pip install 'ccrobot[fit]'" in err
    assert "--candidates linear linear_hyst" in err and not (tmp_path / "cal.json").exists()
    # the linear candidates need no extra (numpy and scipy)
    code = main(
        [
            "calibrate",
            "fit",
            str(sessions),
            "-o",
            str(tmp_path / "cal.json"),
            "--candidates",
            "linear",
            "linear_hyst",
            "--test-sessions",
            "3",
            "--quiet",
        ]
    )
    assert code == 0 and (tmp_path / "cal.json").is_file()
    assert "test sessions ['session03']" in capsys.readouterr().out  # "3" is session03


def test_sweep_and_multistart_without_dask(tmp_path, capsys, without):
    spec = tmp_path / "spec.toml"
    spec.write_text('robot = "dual"\n[keys]\n"cables.mu" = [0.2, 0.25]\n')
    without("distributed", "dask")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == EXIT_MISSING_EXTRA
    err = capsys.readouterr().err
    assert "optional extra 'cluster'" in err and "--workers 0" in err
    assert len(err.splitlines()) == 1


def test_linear_pipeline_equals_scikit_learn():
    """The numpy linear fit is scikit-learn's StandardScaler + LinearRegression."""
    pytest.importorskip("sklearn")
    from sklearn.linear_model import LinearRegression
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    from ccrobot.sensing.least_squares import LinearPipeline

    rng = np.random.default_rng(3)
    x = rng.normal(size=(500, 6)) * [1, 10, 0.1, 3, 1e3, 1] + [0, 5, -2, 0, 1e4, 0]
    y = x @ rng.normal(size=(6, 2)) + rng.normal(scale=0.1, size=(500, 2))
    ours = LinearPipeline().fit(x, y)
    ref = Pipeline([("scale", StandardScaler()), ("model", LinearRegression())]).fit(x, y)
    for a, b in (
        (ours.named_steps["scale"].mean_, ref.named_steps["scale"].mean_),
        (ours.named_steps["scale"].scale_, ref.named_steps["scale"].scale_),
        (ours.named_steps["model"].coef_, ref.named_steps["model"].coef_),
        (ours.named_steps["model"].intercept_, ref.named_steps["model"].intercept_),
    ):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.predict(x), ref.predict(x), rtol=1e-9, atol=1e-12)


def test_the_core_commands_need_no_extra(tmp_path, capsys, without):
    """`make demo` installs the core only: the demo and the simulated bench's calibration
    (a linear fit) run with scikit-learn and Dask unimportable."""
    from ccrobot.twin.sensors import calibration_fit, tension_calibration

    without("sklearn", "distributed", "dask")
    assert main(["demo", "--out", str(tmp_path / "demo"), "--quiet"]) == 0
    assert (tmp_path / "demo" / "shape.png").is_file()
    calibration_fit.cache_clear()
    unit, cal = tension_calibration(5)  # a seed no other test uses: fitted here
    assert cal.model_kind == "linear"
    calibration_fit.cache_clear()
