"""The compiled-code cache is keyed by the package source (ccrobot._numba_cache): an edit to a
callee in another file is seen by a fresh process (numba's own cache would keep the old
callee inlined into the cached caller)."""

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba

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
    code = "import numba, pkgx.b as b; print(b.caller(1), numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    return int(out[0]), Path(out[1])


def test_edit_of_a_callee_in_another_file_is_seen(tmp_path):
    pkg = tmp_path / "pkgx"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(INIT)
    (pkg / "a.py").write_text(CALLEE.format(k=1))
    (pkg / "b.py").write_text(CALLER)
    base = tmp_path / "cache"
    value, folder = _run(tmp_path, base)
    assert value == 4 and folder.parent == base and folder.name == _numba_cache.source_hash(pkg)
    assert any(folder.rglob("*.nbi")), "the kernels were cached"
    assert _run(tmp_path, base) == (4, folder)  # unchanged source: same folder, reused
    (pkg / "a.py").write_text(CALLEE.format(k=2))  # edit the callee only
    value, folder2 = _run(tmp_path, base)
    assert value == 6  # 2 * (1 + 2): the fresh process runs the new callee
    assert folder2 != folder


def test_real_kernels_cache_folder_follows_every_source_file(tmp_path):
    root = Path(ccrobot.__file__).parent
    key = _numba_cache.source_hash(root)
    # this process: the kernels were decorated with the folder keyed at import (the tree may
    # have been edited since, while the suite ran, so compare with what configure() chose)
    folder = _numba_cache.configured
    assert folder is not None and len(folder.name) == 16
    assert Path(numba.config.CACHE_DIR) == folder == Path(os.environ["NUMBA_CACHE_DIR"])
    copy = tmp_path / "ccrobot"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _numba_cache.source_hash(copy) == key
    seen = {key}
    for rel in ("cables/__init__.py", "statics/kernel.py", "beams/tbcm.py", "frames.py"):
        f = copy / rel
        if not f.exists():  # the layout may move; any file will do
            continue
        original = f.read_bytes()
        f.write_bytes(original + b"\n# edited\n")
        new = _numba_cache.source_hash(copy)
        assert new not in seen
        seen.add(new)
        f.write_bytes(original)
    (copy / "new_module.py").write_text("x = 1\n")  # a new file changes it too
    assert _numba_cache.source_hash(copy) not in seen


def test_keyed_folder_is_stable_for_children(tmp_path):
    root = Path(ccrobot.__file__).parent
    folder = _numba_cache.keyed_cache_dir(root, tmp_path)
    assert folder == tmp_path / _numba_cache.source_hash(root)
    assert _numba_cache.keyed_cache_dir(root, folder) == folder  # not keyed twice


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
    """Unused for more than 7 days: removed; beyond the 8 most recent, unused for more than a
    day: removed; used today: kept, however many; never the current folder, a folder of
    another name, a file or a symlink."""
    now = 1.8e9
    day = 86400.0
    current = _hash_folder(tmp_path, "0" * 16, 30 * day, now)  # old, but in use now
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
    removed = _numba_cache.prune(tmp_path, current, now=now)
    assert set(removed) == {week_old, unstamped, *older}
    assert current.exists() and all(d.exists() for d in today)  # 10 used today: all kept
    assert other.exists() and (tmp_path / ("a" * 16)).is_file() and target.exists()
    assert (tmp_path / ("c" * 16)).is_symlink()


def test_prune_keeps_the_eight_most_recent(tmp_path):
    now = 1.8e9
    day = 86400.0
    current = _hash_folder(tmp_path, "0" * 16, 0.0, now)
    ages = [2 * day + 10 * k for k in range(12)]  # all between 1 and 7 days old
    folders = [_hash_folder(tmp_path, f"{k + 1:016x}", a, now) for k, a in enumerate(ages)]
    removed = _numba_cache.prune(tmp_path, current, now=now)
    # the current one and the 7 most recent siblings stay (8 in all)
    assert set(removed) == set(folders[7:])
    assert all(d.exists() for d in folders[:7])


def test_configure_stamps_its_folder_and_prunes(tmp_path, monkeypatch):
    root = Path(ccrobot.__file__).parent
    stale = _hash_folder(tmp_path, "f" * 16, 8 * 86400.0, time.time())
    monkeypatch.delenv("CCROBOT_NUMBA_CACHE_KEYED", raising=False)
    monkeypatch.delenv("CCROBOT_NUMBA_CACHE_PRUNE", raising=False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_numba_cache, "configured", _numba_cache.configured)
    saved = numba.config.CACHE_DIR
    try:
        folder = _numba_cache.configure(root)
        assert (folder / _numba_cache.STAMP).exists() and not stale.exists()
        monkeypatch.setenv("CCROBOT_NUMBA_CACHE_PRUNE", "0")
        stale = _hash_folder(tmp_path, "e" * 16, 8 * 86400.0, time.time())
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
        _numba_cache.configure(root)
        assert stale.exists()  # pruning off
    finally:
        numba.config.CACHE_DIR = saved
