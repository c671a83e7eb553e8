"""The session file that the processes of one test run share (tests/shared_sessions.py): what
is read back is the recording that was built, bit for bit; the key misses on any change of the
package's files or the libraries; a broken file is rebuilt; no cache, no file."""

from __future__ import annotations

import shutil
from types import SimpleNamespace

import numpy as np

from ccrobot.frames import Recording, Stream
from shared_sessions import FOLDER, differences, shared_recording, source_key


class _Cache:
    """pytest's ``config.cache`` over a temporary folder (its ``mkdir`` only)."""

    def __init__(self, root):
        self.root = root

    def mkdir(self, name):
        path = self.root / name
        path.mkdir(exist_ok=True)
        return path


def _never():
    raise AssertionError("built although the shared file was there")


def test_the_shared_file_gives_back_the_built_session_bit_for_bit(probe_session, tmp_path):
    config = SimpleNamespace(cache=_Cache(tmp_path))
    built = []

    def build():
        built.append(1)
        return probe_session

    first = shared_recording(config, "probe", build, key="0000000000000001")
    assert first is probe_session and built == [1]
    (path,) = (tmp_path / FOLDER).iterdir()
    assert path.name == "probe-0000000000000001.h5"
    again = shared_recording(config, "probe", _never, key="0000000000000001")
    assert again is not probe_session
    assert differences(probe_session, again) == []
    assert set(again.streams) >= {"ft", "gauges", "tracker", "truth"}
    # another key (another source or library version) misses: built again, and its file
    # replaces the earlier source's (a session of another name is kept)
    (tmp_path / FOLDER / "probe-2-0123456789abcdef.h5").write_bytes(b"")
    shared_recording(config, "probe", build, key="fedcba9876543210")
    assert built == [1, 1]
    assert sorted(p.name for p in (tmp_path / FOLDER).iterdir()) == [
        "probe-2-0123456789abcdef.h5",
        "probe-fedcba9876543210.h5",
    ]


def test_a_broken_shared_file_is_rebuilt_and_no_cache_builds(probe_session, tmp_path):
    config = SimpleNamespace(cache=_Cache(tmp_path))
    (tmp_path / FOLDER).mkdir()
    broken = tmp_path / FOLDER / "probe-k.h5"
    broken.write_bytes(b"not an HDF5 file")
    assert shared_recording(config, "probe", lambda: probe_session, key="k") is probe_session
    assert differences(shared_recording(config, "probe", _never, key="k"), probe_session) == []
    calls = []
    none = SimpleNamespace()  # -p no:cacheprovider: no config.cache
    shared_recording(none, "probe", lambda: calls.append(1) or probe_session)
    shared_recording(none, "probe", lambda: calls.append(1) or probe_session)
    assert calls == [1, 1]


def test_the_key_covers_every_file_and_the_libraries(tmp_path):
    import ccrobot

    pkg = tmp_path / "ccrobot"
    shutil.copytree(ccrobot.__path__[0], pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    key = source_key(pkg)
    assert len(key) == 16 and source_key(pkg) == key
    (pkg / "__pycache__").mkdir(exist_ok=True)
    (pkg / "__pycache__" / "x.pyc").write_bytes(b"\0")
    assert source_key(pkg) == key  # bytecode is not source
    kernel = pkg / "sensing" / "network.py"
    text = kernel.read_text()
    kernel.write_text(text + "#\n")
    assert source_key(pkg) != key  # an edit, a mutant
    kernel.write_text(text)
    assert source_key(pkg) == key
    preset = next(pkg.rglob("*.toml"))  # data files count too
    preset.write_bytes(preset.read_bytes() + b"\n")
    assert source_key(pkg) != key
    preset.write_bytes(preset.read_bytes()[:-1])
    assert source_key(pkg) == key
    assert source_key(pkg, versions="numpy 0") != key


def test_differences_sees_one_ulp_the_meta_and_a_missing_stream():
    t = np.arange(4) * 1e-3
    wrench = np.linspace(-1.0, 1.0, 24).reshape(4, 6)
    wrench[2, 3] = np.nan
    a = Recording("twin_session", {"ft": Stream(t, {"wrench": wrench})}, {"seed": 0})
    same = Recording("twin_session", {"ft": Stream(t.copy(), {"wrench": wrench.copy()})},
                     {"seed": 0})  # fmt: skip
    assert differences(a, same) == []  # NaN where NaN
    ulp = wrench.copy()
    ulp[1, 1] = np.nextafter(ulp[1, 1], np.inf)
    assert differences(a, Recording("twin_session", {"ft": Stream(t, {"wrench": ulp})},
                                    {"seed": 0})) == ["ft/wrench"]  # fmt: skip
    other = Recording("twin_session", {"ft": Stream(t, {"wrench": wrench})}, {"seed": 1})
    assert differences(a, other) == ["meta"]
    assert differences(a, Recording("twin_session", {}, {"seed": 0})) == ["streams ['ft'] != []"]
