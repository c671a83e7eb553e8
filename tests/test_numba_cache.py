"""The compiled-code cache is keyed per kernel module on the package modules it depends on
(ccrobot._numba_cache): an edit to a callee in another file is seen by a fresh process (numba's
own cache would keep the old callee inlined into the cached caller), and an edit outside a
kernel's dependencies recompiles nothing."""

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import ccrobot
from ccrobot import _numba_cache

MODULE = Path(_numba_cache.__file__)

INIT = f"""
import importlib.util
from pathlib import Path
spec = importlib.util.spec_from_file_location("_keying", {str(MODULE)!r})
keying = importlib.util.module_from_spec(spec)
spec.loader.exec_module(keying)
keying.configure(Path(__file__).parent)
"""
CALLEE = "from numba import njit\n\n@njit(cache=True)\ndef callee(x):\n    return x + {k}\n"
CALLER = textwrap.dedent("""
    from numba import njit
    from pkgx.a import callee

    @njit(cache=True)
    def caller(x):
        return 2 * callee(x)
""")


def _run(tmp_path, base):
    env = dict(os.environ, PYTHONPATH=str(tmp_path), NUMBA_CACHE_DIR=str(base))
    env.pop("CCROBOT_NUMBA_CACHE_KEYED", None)
    code = (
        "import numba, pkgx.b as b; print(b.caller(1), b.caller.stats.cache_hits.total(),"
        " b.caller.stats.cache_misses.total())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout.split()
    return int(out[0]), int(out[1]), int(out[2])


def _folders(base):
    return {p.name for p in base.iterdir() if p.is_dir()}


def test_edit_of_a_callee_is_seen_and_an_unrelated_edit_recompiles_nothing(tmp_path):
    pkg = tmp_path / "pkgx"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(INIT)
    (pkg / "a.py").write_text(CALLEE.format(k=1))
    (pkg / "b.py").write_text(CALLER)
    (pkg / "c.py").write_text('"""A module no kernel imports."""\nX = 1\n')
    base = tmp_path / "cache"
    assert _run(tmp_path, base) == (4, 0, 1)  # compiled
    key_b = _numba_cache.module_key(pkg, pkg / "b.py")
    assert key_b in _folders(base) and any((base / key_b).glob("b.caller-*.nbi"))
    assert _run(tmp_path, base) == (4, 1, 0)  # unchanged source: loaded from the cache
    (pkg / "c.py").write_text('"""A module no kernel imports (edited)."""\nX = 2\n')
    assert _run(tmp_path, base) == (4, 1, 0)  # an edit outside its modules: still loaded
    assert _numba_cache.module_key(pkg, pkg / "b.py") == key_b
    (pkg / "a.py").write_text(CALLEE.format(k=2))  # edit the callee only
    assert _run(tmp_path, base) == (6, 0, 1)  # 2 * (1 + 2): the fresh process recompiled
    assert _numba_cache.module_key(pkg, pkg / "b.py") != key_b


def _kernel_modules(root):
    # cached kernels: njit(cache=True) or numerics.jit.inner (which caches)
    return sorted(
        p for p in root.rglob("*.py") if "cache=True" in (t := p.read_text()) or "@inner" in t
    )


def test_real_kernels_keys_follow_their_dependencies_only(tmp_path):
    root = Path(ccrobot.__file__).parent
    assert _numba_cache.configured is not None
    copy = tmp_path / "ccrobot"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("__pycache__"))
    kernels = [p.relative_to(copy) for p in _kernel_modules(copy)]
    assert Path("statics/_entry.py") in kernels and Path("baselines/_rod_kernel.py") in kernels

    def keys():
        return {k: _numba_cache.module_key(copy, copy / k) for k in kernels}

    before = keys()
    assert before == {k: _numba_cache.module_key(root, root / k) for k in kernels}
    # an edit to a CLI docstring, the bench or a new module: no kernel's key changes
    for rel in ("cli/solve.py", "cli/__init__.py", "bench/speed.py"):
        f = copy / rel
        f.write_text('"""edited"""\n' + f.read_text())
    (copy / "new_module.py").write_text("x = 1\n")
    assert keys() == before
    # an edit to a callee in another file: the kernels that import it, and only those
    f = copy / "beams/tbcm.py"
    f.write_bytes(f.read_bytes() + b"\n# edited\n")
    after = keys()
    changed = {k for k in kernels if after[k] != before[k]}
    assert Path("statics/_entry.py") in changed and Path("statics/_kernel.py") in changed
    assert Path("beams/tbcm.py") in changed
    assert Path("cables/friction.py") not in changed  # does not import the beam model
    for k in changed:
        assert Path("beams/tbcm.py") in {
            p.relative_to(copy) for p in _numba_cache.dependencies(copy, copy / k)
        }


def test_dependencies_resolve_every_import_form(tmp_path):
    pkg = tmp_path / "pkgy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .leaf import f\n")
    (pkg / "sub" / "leaf.py").write_text("import numpy\nf = 1\n")
    (pkg / "sub" / "other.py").write_text("g = 2\n")
    (pkg / "top.py").write_text("h = 3\n")
    (pkg / "user.py").write_text(
        "from pkgy.sub import other\nfrom . import top as t\n"
        "def late():\n    import pkgy.sub\n    return pkgy.sub.f\n"
    )
    deps = {p.relative_to(pkg).as_posix() for p in _numba_cache.dependencies(pkg, pkg / "user.py")}
    assert deps == {"user.py", "sub/other.py", "top.py", "sub/__init__.py", "sub/leaf.py"}
    deep = pkg / "sub" / "deep.py"
    deep.write_text("from ..top import h\nfrom .other import g\n")
    deps = {p.relative_to(pkg).as_posix() for p in _numba_cache.dependencies(pkg, deep)}
    assert deps == {"sub/deep.py", "top.py", "sub/other.py"}


def _hash_folder(base, name, age_s, now, stamp=True):
    d = base / name
    (d / "statics").mkdir(parents=True)
    (d / "statics" / "k.nbi").write_bytes(b"x")
    t = now - age_s
    if stamp:
        (d / _numba_cache.STAMP).touch()
        os.utime(d / _numba_cache.STAMP, (t, t))
    os.utime(d, (t, t))
    return d


def test_prune_removes_only_stale_hash_folders(tmp_path):
    """Unused for more than 7 days: removed; beyond the KEEP most recent, unused for more
    than a day: removed; used today: kept, however many; never a folder of another name, a
    file or a symlink."""
    now = 1.8e9
    day = 86400.0
    week_old = _hash_folder(tmp_path, "1" * 16, 8 * day, now)
    unstamped = _hash_folder(tmp_path, "2" * 16, 9 * day, now, stamp=False)  # folder mtime
    today = [_hash_folder(tmp_path, f"{k:016x}", 3600.0 * (k + 1), now) for k in range(10, 20)]
    older = [_hash_folder(tmp_path, f"{k:016x}", 2 * day + k, now) for k in range(30, 33)]
    other = tmp_path / "statics_1b73fc9c400763d9f1f75c5de2400552bf16f18f"  # numba's own
    other.mkdir()
    os.utime(other, (now - 30 * day, now - 30 * day))
    (tmp_path / ("a" * 16)).write_text("a file with a hash name")
    target = _hash_folder(tmp_path / "elsewhere", "b" * 16, 30 * day, now)
    (tmp_path / ("c" * 16)).symlink_to(target)
    removed = _numba_cache.prune(tmp_path, now=now)
    assert set(removed) == {week_old, unstamped}
    assert all(d.exists() for d in today + older)  # within KEEP and 7 days: kept
    assert other.exists() and (tmp_path / ("a" * 16)).is_file() and target.exists()
    assert (tmp_path / ("c" * 16)).is_symlink()


def test_prune_keeps_the_most_recent(tmp_path, monkeypatch):
    monkeypatch.setattr(_numba_cache, "KEEP", 8)
    now = 1.8e9
    day = 86400.0
    today = _hash_folder(tmp_path, "0" * 16, 0.0, now)
    ages = [2 * day + 10 * k for k in range(12)]  # all between 1 and 7 days old
    folders = [_hash_folder(tmp_path, f"{k + 1:016x}", a, now) for k, a in enumerate(ages)]
    removed = _numba_cache.prune(tmp_path, now=now)
    # the 8 most recently used stay (today's and 7 others)
    assert set(removed) == set(folders[7:])
    assert today.exists() and all(d.exists() for d in folders[:7])


def test_kernel_folders_are_stamped_when_used():
    """Every kernel module of this process has its folder under the base, stamped today."""
    base = _numba_cache.configured
    from ccrobot.statics import _entry  # noqa: F401  (a kernel module, imported)

    root = Path(ccrobot.__file__).parent
    folder = base / _numba_cache.module_key(root, root / "statics" / "_entry.py")
    assert (folder / _numba_cache.STAMP).exists()
    assert time.time() - (folder / _numba_cache.STAMP).stat().st_mtime < 86400.0


def _race_saver(path: str, who: int, barrier, rounds: int, locked: bool) -> None:
    from numba.core.caching import IndexDataCacheFile

    from ccrobot import _numba_cache_lock

    f = IndexDataCacheFile(path, "kernel.f-1.py311", "stamp")
    save = _numba_cache_lock.locked_save if locked else _numba_cache_lock._original
    barrier.wait()
    for r in range(rounds):
        save(f, (who, r), ("compiled for", who, r))  # a new signature each round


def test_concurrent_saves_never_pair_a_key_with_another_keys_data(tmp_path):
    """Four processes save different signatures of one function into one cache folder at
    the same moment, 40 each: with the lock every index entry loads its own data (numba's own
    save lets one process's index and another's data win: a key then loads foreign code)."""
    import multiprocessing as mp

    from numba.core.caching import IndexDataCacheFile

    from ccrobot import _numba_cache_lock

    assert _numba_cache_lock._original is not None  # installed when ccrobot was imported
    ctx = mp.get_context("fork")
    barrier = ctx.Barrier(4)
    procs = [ctx.Process(target=_race_saver, args=(str(tmp_path), w, barrier, 40, True))
             for w in range(4)]  # fmt: skip
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    f = IndexDataCacheFile(str(tmp_path), "kernel.f-1.py311", "stamp")
    index = f._load_index()
    assert len(index) == 160  # no entry lost either
    for key in index:
        assert f.load(key) == ("compiled for", *key)
