"""The compiled-code cache is keyed by the package source (ccrobot._numba_cache): an edit to a
callee in another file is seen by a fresh process (numba's own cache would keep the old
callee inlined into the cached caller)."""

import os
import shutil
import subprocess
import sys
import textwrap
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
