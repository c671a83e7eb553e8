"""The mutation check's harness (tools/mutants.py, `make mutants`) and its mutant list.

Cheap: the real list is checked against the current source without running it (every edit
applies exactly once, every named test file exists, at least 20 mutants over the areas the
issue names, the four bugs an external review planted past the suite among them); the harness itself runs on a tiny
fake repository (a killed, a survived and a stale mutant, the report's format).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def mutants():
    spec = importlib.util.spec_from_file_location("ccrobot_mutants", ROOT / "tools" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look the module up
    spec.loader.exec_module(mod)
    return mod


def test_the_mutant_list_applies_to_the_current_source(mutants):
    items = mutants.load_mutants(mutants.DEFAULT_LIST)
    assert len(items) >= 20
    assert mutants.stale(items, ROOT) == {}  # every edit matches exactly once
    assert {m.area for m in items} >= {"beams", "cables", "statics", "baselines", "twin"}
    ids = {m.id for m in items}
    # the four bugs an external review once planted past the suite
    assert {
        "beams-secant-at-tip",
        "robot-pitch-diameter-as-radius",
        "twin-body-weight-sign",
        "cables-near-parallel-acos",
    } <= ids
    for m in items:
        assert all(t.startswith("tests/") for t in m.tests), m.id


def test_the_docs_count_the_mutants_of_the_list_per_area(mutants):
    """docs/testing.md's count of the list, in all and per area, is the list's."""
    import collections
    import re

    items = mutants.load_mutants(mutants.DEFAULT_LIST)
    text = " ".join((ROOT / "docs" / "testing.md").read_text().split())
    m = re.search(r"\((\d+) in (\d+) areas: ([^;]+);", text)
    assert m, "docs/testing.md: the mutation check's count (N in K areas: ...;) is missing"
    assert int(m[1]) == len(items)
    counts = collections.Counter(x.area for x in items)
    assert int(m[2]) == len(counts)
    stated, names = {}, []
    for token in re.split(r", | and ", m[3].strip()):  # "cables, robot and control 7 each"
        got = re.fullmatch(r"([a-z]+) (\d+)(?: each)?", token)
        names.append(got[1] if got else token)
        if got:
            stated.update(dict.fromkeys(names, int(got[2])))
            names = []
    assert not names, names
    assert stated == dict(counts)


def write_fake_repo(root: Path) -> None:
    """A package ``ccrobot`` with one function and one test of it."""
    (root / "src" / "ccrobot").mkdir(parents=True)
    (root / "src" / "ccrobot" / "__init__.py").write_text(
        "def capstan_ratio(mu, angle):\n    import math\n    return math.exp(-mu * angle)\n"
    )
    (root / "tests").mkdir()
    (root / "tests" / "test_fake.py").write_text(
        "import math\nimport ccrobot\n\n\ndef test_ratio():\n"
        "    assert abs(ccrobot.capstan_ratio(0.2, 1.0) - math.exp(-0.2)) < 1e-15\n"
    )
    (root / "pyproject.toml").write_text('[tool.pytest.ini_options]\naddopts = "-ra"\n')


def write_list(path: Path) -> None:
    path.write_text("""
[[mutant]]
id = "sign"
area = "cables"
description = "friction sign"
tests = ["tests/test_fake.py"]
[[mutant.edit]]
file = "src/ccrobot/__init__.py"
old = "math.exp(-mu * angle)"
new = "math.exp(mu * angle)"

[[mutant]]
id = "equivalent"
area = "cables"
description = "an equivalent rewrite: survives"
tests = ["tests/test_fake.py"]
[[mutant.edit]]
file = "src/ccrobot/__init__.py"
old = "math.exp(-mu * angle)"
new = "math.exp(-(mu * angle))"

[[mutant]]
id = "gone"
area = "beams"
description = "text no longer in the code"
tests = ["tests/test_fake.py"]
[[mutant.edit]]
file = "src/ccrobot/__init__.py"
old = "math.exp(+mu * angle)"
new = "1.0"
""")


def test_harness_scores_killed_survived_and_stale_and_writes_the_report(mutants, tmp_path):
    repo = tmp_path / "repo"
    write_fake_repo(repo)
    write_list(tmp_path / "list.toml")
    items = mutants.load_mutants(tmp_path / "list.toml")
    assert mutants.stale(items, repo) == {"gone": mutants.stale(items, repo)["gone"]}
    work = tmp_path / "work"
    work.mkdir()
    out = {m.id: mutants.run_mutant(m, m.tests, work, 120, source=repo) for m in items}
    assert out["sign"].status == mutants.KILLED
    assert out["sign"].failed_test == "tests/test_fake.py::test_ratio"
    assert out["equivalent"].status == mutants.SURVIVED
    assert out["gone"].status == mutants.STALE and "occurs 0 times" in out["gone"].detail
    assert (
        mutants.run_mutant(None, ("tests/test_fake.py",), work, 120, source=repo).status
        == mutants.SURVIVED
    )  # the baseline passes
    assert list(work.iterdir()) == []  # scratch copies removed
    assert (repo / "src" / "ccrobot" / "__init__.py").read_text().count("-mu") == 1  # untouched

    rep = mutants.report(items, list(out.values()), None, 12.3, 2)
    s = rep["summary"]
    assert (s["killed"], s["survived"], s["stale"], s["scored"]) == (1, 1, 1, 2)
    assert s["score"] == 0.5
    mutants.write_report(rep, tmp_path / "report")
    data = json.loads((tmp_path / "report" / "mutants.json").read_text())
    assert [r["id"] for r in data["mutants"]] == ["sign", "equivalent", "gone"]
    assert {"date", "machine", "jobs", "wall_s", "summary", "mutants"} <= set(data)
    md = (tmp_path / "report" / "mutants.md").read_text()
    assert "**Score 50.0 %**" in md and "| sign | cables |" in md


def test_a_mutant_that_breaks_the_import_is_killed_not_an_error(mutants, tmp_path):
    repo = tmp_path / "repo"
    write_fake_repo(repo)
    m = mutants.Mutant(
        "syntax",
        "cables",
        "broken",
        (mutants.Edit("src/ccrobot/__init__.py", "def capstan_ratio", "def capstan_ratio("),),
        ("tests/test_fake.py",),
    )
    work = tmp_path / "work"
    work.mkdir()
    assert mutants.run_mutant(m, m.tests, work, 120, source=repo).status == mutants.KILLED


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "no \\[\\[mutant\\]\\] tables"),
        (
            '[[mutant]]\nid = "a"\narea = "beams"\ndescription = "d"\ntests = ["tests/x.py"]\n',
            "at least one",
        ),
        ('[[mutant]]\nid = "a"\narea = "moon"\ndescription = "d"\ntests = ["t"]\n', "area"),
        (
            '[[mutant]]\nid = "a"\narea = "beams"\ndescription = "d"\ntests = ["tests/x.py"]\n'
            '[[mutant.edit]]\nfile = "tests/x.py"\nold = "a"\nnew = "b"\n',
            "src/ only",
        ),
        (
            '[[mutant]]\nid = "a"\narea = "beams"\ndescription = "d"\ntests = ["tests/x.py"]\n'
            '[[mutant.edit]]\nfile = "src/x.py"\nold = "a"\nnew = "a"\n',
            "must change",
        ),
    ],
)
def test_bad_mutant_lists_are_refused(mutants, tmp_path, text, match):
    p = tmp_path / "list.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        mutants.load_mutants(p)
