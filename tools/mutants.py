"""Mutation check of the test suite (`make mutants`: tests that catch physics bugs).

Each mutant of ``tools/mutants.toml`` is a plausible physics bug (a sign, a unit, an
off-by-one, an evaluation point, a formula): one or more textual edits of files under
``src/``. For each mutant this script

1. copies ``src/``, ``tests/``, ``pyproject.toml`` and the docs the tests read (``docs/``,
   ``README.md``) to a scratch folder of its own,
2. applies every edit; an edit whose ``old`` text does not occur exactly once in its file
   makes the mutant **stale** (the list no longer matches the code: fix the list),
3. runs the mutant's own test files (``tests = [...]``) with pytest ``-x`` in that copy, with
   ``PYTHONPATH`` at the copy's ``src`` (checked: the copy's ccrobot is the one imported) and
   a fresh, empty numba cache inside the copy (``NUMBA_CACHE_DIR``; keying on),
4. scores it: **killed** when the tests fail (or time out), **survived** when they pass,
   **error** when pytest could not run them at all (exit codes 3-5: internal error, usage
   error, no tests collected); a collection error (exit code 2, e.g. the mutated package does
   not import) is a kill, since the baseline shows the same tests collect without it.

The tree is copied once at the start (a snapshot; edits made while the check runs reach no
mutant). Beside the mutants, the union of their tests runs once on an unmutated copy (the
*baseline*): a test that fails without a mutation would kill every mutant, so a failing
baseline makes the run invalid (exit code 2). Mutants run two at a time (``--jobs``),
longest-expected first; Ctrl-C or SIGTERM ends the pytest processes it started and removes
the scratch copies. Progress goes to stderr and
the report to ``--out`` (``mutants.json`` and ``mutants.md``). Exit code 0 when the score
(killed / (killed + survived)) reaches ``--min-score``, 1 below it, 2 for a stale mutant,
an error, a failing baseline or a bad list.

    python tools/mutants.py                       # every mutant, report in mutants-output/
    python tools/mutants.py --only cables-        # the mutants whose id starts so
    python tools/mutants.py --list                # the list, no runs
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import dataclasses
import datetime
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_LIST = ROOT / "tools" / "mutants.toml"
DEFAULT_OUT = ROOT / "mutants-output"
# the docs too: the tests that pin the docs' figures read them (without, the baseline fails)
COPIED = ("src", "tests", "pyproject.toml", "docs", "README.md")
AREAS = ("beams", "cables", "statics", "robot", "baselines", "twin", "estimation", "identify",
         "runtime", "sensing", "files", "metrics", "bench", "frames",
         "interop", "control")
#: A warm numba cache copied into each scratch copy (``--warm-cache``); None: fresh, empty.
WARM_CACHE: Path | None = None

KILLED, SURVIVED, STALE, ERROR, TIMEOUT = "killed", "survived", "stale", "error", "timeout"

# the pytest processes running now, so that an interrupted run ends them (and only them)
_RUNNING: set[subprocess.Popen] = set()
_LOCK = threading.Lock()
_STOP = threading.Event()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _kill(proc: subprocess.Popen) -> None:
    """End one pytest process we started, and its children (its own process group)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@dataclasses.dataclass(frozen=True)
class Edit:
    """Replace ``old`` (must occur exactly once) by ``new`` in ``file`` (relative to the
    repository root)."""

    file: str
    old: str
    new: str


@dataclasses.dataclass(frozen=True)
class Mutant:
    id: str
    area: str
    description: str
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]
    expected_s: float = 60.0


@dataclasses.dataclass
class Outcome:
    id: str
    status: str
    seconds: float
    detail: str = ""
    failed_test: str = ""


def load_mutants(path: Path) -> list[Mutant]:
    """Read and check a mutant list (TOML: ``[[mutant]]`` tables with ``id``, ``area``,
    ``description``, ``tests`` and ``[[mutant.edit]]`` tables ``file``, ``old``, ``new``)."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the mutant list: {exc}") from None
    items = doc.get("mutant")
    if not isinstance(items, list) or not items:
        raise ValueError(f"{path}: no [[mutant]] tables")
    out, seen = [], set()
    for k, m in enumerate(items):
        where = f"{path} [[mutant]] #{k + 1}"
        unknown = set(m) - {"id", "area", "description", "tests", "edit", "expected_s"}
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}")
        for key in ("id", "area", "description"):
            if not isinstance(m.get(key), str) or not m[key]:
                raise ValueError(f"{where}: '{key}' must be a non-empty string")
        if m["id"] in seen:
            raise ValueError(f"{where}: duplicate id {m['id']!r}")
        seen.add(m["id"])
        if m["area"] not in AREAS:
            raise ValueError(f"{where} ({m['id']}): area {m['area']!r} not one of {AREAS}")
        tests = m.get("tests")
        if not (isinstance(tests, list) and tests and all(isinstance(t, str) for t in tests)):
            raise ValueError(f"{where} ({m['id']}): 'tests' must be a list of test paths")
        edits = m.get("edit")
        if not isinstance(edits, list) or not edits:
            raise ValueError(f"{where} ({m['id']}): at least one [[mutant.edit]] is needed")
        es = []
        for e in edits:
            if set(e) != {"file", "old", "new"} or not all(isinstance(v, str) for v in e.values()):
                raise ValueError(f"{where} ({m['id']}): an edit needs exactly file, old, new")
            if e["old"] == e["new"] or not e["old"]:
                raise ValueError(f"{where} ({m['id']}): an edit must change a non-empty text")
            if not e["file"].startswith("src/"):
                raise ValueError(f"{where} ({m['id']}): mutants edit src/ only: {e['file']}")
            es.append(Edit(e["file"], e["old"], e["new"]))
        out.append(
            Mutant(
                m["id"],
                m["area"],
                m["description"],
                tuple(es),
                tuple(tests),
                float(m.get("expected_s", 60.0)),
            )
        )
    return out


def edited_texts(root: Path, edits: tuple[Edit, ...]) -> tuple[dict[Path, str], str]:
    """The edited text of every file ``edits`` touch under ``root``, and '' when every edit
    matched exactly once, else why not (then the texts are incomplete)."""
    texts: dict[Path, str] = {}
    for e in edits:
        p = root / e.file
        if p not in texts:
            if not p.is_file():
                return texts, f"{e.file}: no such file"
            texts[p] = p.read_text()
        n = texts[p].count(e.old)
        if n != 1:
            first = e.old.strip().splitlines()[0][:60]
            return texts, f"{e.file}: the text {first!r} occurs {n} times (must be once)"
        texts[p] = texts[p].replace(e.old, e.new)
    return texts, ""


def apply_edits(root: Path, edits: tuple[Edit, ...]) -> str:
    """Apply ``edits`` under ``root``; '' when every one matched exactly once, else why not
    (nothing is written then)."""
    texts, why = edited_texts(root, edits)
    if why:
        return why
    for p, text in texts.items():
        p.write_text(text)
    return ""


def stale(mutants: list[Mutant], root: Path = ROOT) -> dict[str, str]:
    """{id: why} of the mutants whose edits do not apply to the tree at ``root`` (no copy)."""
    out = {}
    for m in mutants:
        why = edited_texts(root, m.edits)[1]
        missing = [t for t in m.tests if not (root / t.split("::")[0]).exists()]
        if missing:
            why = why or f"no such test file: {', '.join(missing)}"
        if why:
            out[m.id] = why
    return out


def scratch_copy(dest: Path, source: Path = ROOT) -> None:
    """src/, tests/, pyproject.toml, docs/ and README.md of ``source`` into ``dest`` (no
    caches)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", "*.egg-info")
    for name in COPIED:
        s = source / name
        if name in ("docs", "README.md") and not s.exists():
            continue  # a tree without docs (the harness's own tests)
        if s.is_dir():
            shutil.copytree(s, dest / name, ignore=ignore)
        else:
            shutil.copy2(s, dest / name)


def _env(copy: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy / "src")
    env["NUMBA_CACHE_DIR"] = str(copy / ".numba_cache")  # fresh: the copy's own, empty
    env.pop("CCROBOT_NUMBA_CACHE_KEYED", None)  # keyed on
    env["MPLBACKEND"] = "Agg"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _failed_test(output: str) -> str:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" - ")[0].split(" ", 1)[1]
    return ""


def run_tests(
    copy: Path, tests: tuple[str, ...], timeout: float, python: str = sys.executable
) -> tuple[str, str, str]:
    """Run ``tests`` in ``copy``: (status, detail, first failed test); status KILLED (tests
    failed), SURVIVED (passed), TIMEOUT or ERROR (pytest could not run them)."""
    env = _env(copy)
    probe = subprocess.run(
        [python, "-c", "import ccrobot, sys; sys.stdout.write(ccrobot.__file__)"],
        cwd=copy,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    # a mutant that breaks the import is left to pytest (its tests fail on it); a copy that
    # imports another ccrobot (an installed one) would test the wrong code: an error
    if probe.returncode == 0 and not Path(probe.stdout).resolve().is_relative_to(copy.resolve()):
        return ERROR, f"imported {probe.stdout}, not the scratch copy", ""
    cmd = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header", *tests]
    proc = subprocess.Popen(
        cmd,
        cwd=copy,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    with _LOCK:
        _RUNNING.add(proc)
        if _STOP.is_set():  # interrupted while this one was starting
            _kill(proc)
    try:
        stdout, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(proc)
        return TIMEOUT, f"tests ran past {timeout:.0f} s", ""
    finally:
        with _LOCK:
            _RUNNING.discard(proc)
    if _STOP.is_set():
        return ERROR, "interrupted", ""
    r = subprocess.CompletedProcess(cmd, proc.returncode, stdout, "")
    tail = "\n".join(r.stdout.strip().splitlines()[-3:])
    if r.returncode == 0:
        return SURVIVED, tail, ""
    if r.returncode in (1, 2):
        # 2: collection failed (e.g. the mutated package does not import); the baseline run
        # shows that the same tests collect and pass without the mutation
        return KILLED, tail, _failed_test(r.stdout) or "(collection error)"
    return ERROR, f"pytest exit code {r.returncode}: {tail}", ""


def run_mutant(
    m: Mutant | None, tests: tuple[str, ...], workdir: Path, timeout: float, source: Path = ROOT
) -> Outcome:
    """One mutant (``None``: the baseline) in a fresh scratch copy under ``workdir``."""
    t0 = time.perf_counter()
    name = "baseline" if m is None else m.id
    copy = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=workdir))
    try:
        scratch_copy(copy, source)
        if WARM_CACHE is not None:  # safe: the cache keys each kernel on its import closure
            shutil.copytree(WARM_CACHE, copy / ".numba_cache")
        if m is not None:
            why = apply_edits(copy, m.edits)
            if why:
                return Outcome(name, STALE, time.perf_counter() - t0, why)
        status, detail, failed = run_tests(copy, tests, timeout)
        return Outcome(name, status, time.perf_counter() - t0, detail, failed)
    finally:
        shutil.rmtree(copy, ignore_errors=True)


def score(outcomes: list[Outcome]) -> dict:
    """Counts per status and the score killed / (killed + survived); a timeout counts as
    killed (the suite would not finish), stale and error mutants are not scored."""
    counts = {s: 0 for s in (KILLED, SURVIVED, TIMEOUT, STALE, ERROR)}
    for o in outcomes:
        counts[o.status] += 1
    killed = counts[KILLED] + counts[TIMEOUT]
    scored = killed + counts[SURVIVED]
    return {**counts, "scored": scored, "score": killed / scored if scored else None}


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def report(
    mutants: list[Mutant],
    outcomes: list[Outcome],
    baseline: Outcome | None,
    wall_s: float,
    jobs: int,
) -> dict:
    by_id = {o.id: o for o in outcomes}
    rows = []
    for m in mutants:
        if m.id not in by_id:
            continue
        o = by_id[m.id]
        rows.append(
            {
                "id": m.id,
                "area": m.area,
                "description": m.description,
                "files": sorted({e.file for e in m.edits}),
                "tests": list(m.tests),
                "status": o.status,
                "seconds": round(o.seconds, 1),
                "failed_test": o.failed_test,
                "detail": o.detail,
            }
        )
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": _machine(),
        "jobs": jobs,
        "load_average_at_end": load,
        "wall_s": round(wall_s, 1),
        "baseline": None if baseline is None else dataclasses.asdict(baseline),
        "summary": score(outcomes),
        "mutants": rows,
    }


def _fmt_load(load) -> str:
    return "n/a" if load is None else f"{load:.1f}"


def markdown(rep: dict) -> str:
    s = rep["summary"]
    pct = "n/a" if s["score"] is None else f"{100 * s['score']:.1f} %"
    lines = [
        "# Mutation check (`make mutants`)",
        "",
        f"{rep['date']}; {rep['machine']}; {rep['jobs']} workers; wall {rep['wall_s']:.0f} s; "
        f"load average at the end {_fmt_load(rep['load_average_at_end'])}",
        "",
        f"**Score {pct}**: {s['killed'] + s['timeout']} killed ({s['timeout']} by timeout), "
        f"{s['survived']} survived, of {s['scored']} scored; {s['stale']} stale, "
        f"{s['error']} error",
        "",
        "| mutant | area | what | status | s | killed by |",
        "|---|---|---|---|---|---|",
    ]
    for r in rep["mutants"]:
        by = r["failed_test"] or (r["detail"] if r["status"] != SURVIVED else "")
        lines.append(
            f"| {r['id']} | {r['area']} | {r['description']} | {r['status']} | "
            f"{r['seconds']:.0f} | {by.replace('|', '/')} |"
        )
    return "\n".join(lines) + "\n"


def write_report(rep: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (
        ("mutants.json", json.dumps(rep, indent=2) + "\n"),
        ("mutants.md", markdown(rep)),
    ):
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        os.replace(tmp, out / name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list-file", type=Path, default=DEFAULT_LIST)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="",
                    help="run the mutants whose id starts with this (a comma list: any of them)")
    ap.add_argument("--warm-cache", type=Path, default=None,
                    help="copy this numba cache into each copy (the keyed cache recompiles "
                         "exactly the kernels a mutant's edit reaches; default: an empty one)")
    ap.add_argument("--timeout", type=float, default=900.0, help="per mutant [s]")
    ap.add_argument("--min-score", type=float, default=0.9)
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--list", action="store_true", help="print the mutants and stop")
    args = ap.parse_args(argv)
    try:
        prefixes = tuple(p.strip() for p in args.only.split(","))
        mutants = [m for m in load_mutants(args.list_file) if m.id.startswith(prefixes)]
    except ValueError as exc:
        print(f"mutants: {exc}", file=sys.stderr)
        return 2
    global WARM_CACHE
    WARM_CACHE = args.warm_cache.resolve() if args.warm_cache else None
    if args.list:
        bad = stale(mutants)  # against the working tree
        for m in mutants:
            flag = f"  STALE: {bad[m.id]}" if m.id in bad else ""
            print(f"{m.id:34s} {m.area:10s} {m.description}{flag}")
        return 2 if bad else 0
    if not mutants:
        print(f"mutants: no mutant id starts with {args.only!r}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    lock = threading.Lock()
    done: list[Outcome] = []
    total = len(mutants) + (0 if args.no_baseline else 1)

    def show(o: Outcome) -> None:
        with lock:
            done.append(o)
            el = time.perf_counter() - t0
            s = score([d for d in done if d.id != "baseline"])
            extra = (
                f" <- {o.failed_test}"
                if o.failed_test
                else (f" ({o.detail})" if o.status in (STALE, ERROR, TIMEOUT) else "")
            )
            print(
                f"[{len(done):2d}/{total}] {el:6.0f} s  {o.status:8s} {o.id} "
                f"({o.seconds:.0f} s){extra}   [killed {s['killed'] + s['timeout']}, "
                f"survived {s['survived']}]",
                file=sys.stderr,
                flush=True,
            )

    work = Path(tempfile.mkdtemp(prefix="ccrobot-mutants-"))
    # one snapshot of the tree at the start: every copy is made from it, so an edit in the
    # working tree during the run reaches no mutant
    snapshot = work / "snapshot"
    snapshot.mkdir()
    scratch_copy(snapshot)
    union = tuple(dict.fromkeys(t for m in mutants for t in m.tests))
    print(
        f"mutants: {len(mutants)} mutants, {args.jobs} workers, scratch copies in {work}",
        file=sys.stderr,
        flush=True,
    )
    baseline = None
    # SIGTERM (e.g. a CI timeout) ends the run like Ctrl-C: the pytest processes we started
    # are ended, the queued mutants dropped and the scratch copies removed
    signal.signal(signal.SIGTERM, _interrupt)
    pool = cf.ThreadPoolExecutor(max_workers=args.jobs)
    futs = {}
    outcomes = []
    try:
        if not args.no_baseline:
            f = pool.submit(run_mutant, None, union, work, args.timeout, snapshot)
            f.add_done_callback(lambda f: f.cancelled() or show(f.result()))
            futs[f] = None
        for m in sorted(mutants, key=lambda m: -m.expected_s):
            f = pool.submit(run_mutant, m, m.tests, work, args.timeout, snapshot)
            f.add_done_callback(lambda f: f.cancelled() or show(f.result()))
            futs[f] = m
        for f in cf.as_completed(futs):
            o = f.result()
            if futs[f] is None:
                baseline = o
            else:
                outcomes.append(o)
        pool.shutdown()
    except KeyboardInterrupt:
        _STOP.set()
        pool.shutdown(wait=False, cancel_futures=True)
        with _LOCK:
            for proc in list(_RUNNING):
                _kill(proc)
        pool.shutdown(wait=True)
        print("mutants: interrupted; no report written", file=sys.stderr)
        return 130
    finally:
        shutil.rmtree(work, ignore_errors=True)
    rep = report(mutants, outcomes, baseline, time.perf_counter() - t0, args.jobs)
    write_report(rep, args.out)
    s = rep["summary"]
    print(markdown(rep).split("\n\n")[2], file=sys.stderr)
    print(f"mutants: report in {args.out}/mutants.md, {rep['wall_s']:.0f} s", file=sys.stderr)
    if baseline is not None and baseline.status != SURVIVED:
        print(
            f"mutants: the baseline (no mutation) did not pass: {baseline.status} "
            f"{baseline.failed_test} {baseline.detail}",
            file=sys.stderr,
        )
        return 2
    if s["stale"] or s["error"]:
        return 2
    return 0 if s["score"] is not None and s["score"] >= args.min_score else 1


if __name__ == "__main__":
    sys.exit(main())
