"""The one guarded HDF5 reader (ccrobot.hdf5) behind every HDF5 path: crafted files for each.

Paths: a complete session file (read_recording), a runtime log complete or not (read_log,
the replay backend, ``ccrobot run --backend replay``), the format-1 sensing layout and the
format-1 twin layout. Crafted files: external storage pointing at another file's bytes, a
virtual dataset, an external link, a few hundred kB declaring GiB, a pipe for a file.
"""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest

from ccrobot.cli import main
from ccrobot.frames import Recording, Stream, read_recording, write_recording
from ccrobot.hdf5 import MAX_EXPANSION, open_hdf5
from ccrobot.runtime.log import read_log
from ccrobot.runtime.replay import ReplayBackend
from ccrobot.sensing.sessions import load_session as load_sensing_session
from ccrobot.twin.sessions import load_session as load_twin_session

N = 200


def _log(path, *, complete: bool, n: int = N, edit=None):
    """A small runtime log written with h5py the way SessionLog lays it out."""
    rng = np.random.default_rng(0)
    with h5py.File(path, "w", libver="latest") as f:
        f.attrs["format"] = "ccrobot.recording"
        f.attrs["format_version"] = 2
        f.attrs["kind"] = "runtime_log"
        f.attrs["meta"] = json.dumps({"complete": complete, "backend": "sim"})
        f.attrs["complete"] = False
        g = f.create_group("gauges")
        g.create_dataset("time", data=np.arange(n) * 1e-3, maxshape=(None,), chunks=(64,))
        g.create_dataset("tension", data=rng.uniform(0.2, 0.4, (n, 8)), chunks=(64, 8))
        g.create_dataset("known_state", data=np.zeros(n, bool), chunks=(64,))
        if edit is not None:
            edit(f)
        if complete:
            f.attrs["n_samples"] = json.dumps({k: int(f[k]["time"].shape[0]) for k in f})
            f.attrs["complete"] = True
    return path


def _secret(tmp_path):
    """Another file's bytes: what external storage would read."""
    p = tmp_path / "secret.bin"
    np.full((N, 8), 42.0).tofile(p)
    return p


def _external(secret):
    def edit(f):
        del f["gauges/tension"]
        f["gauges"].create_dataset("tension", shape=(N, 8), dtype="f8",
                                   external=[(str(secret), 0, N * 64)])  # fmt: skip

    return edit


def _virtual(f):
    layout = h5py.VirtualLayout(shape=(N, 8), dtype="f8")
    layout[:] = h5py.VirtualSource(f["gauges/tension"])
    f["gauges"].create_virtual_dataset("tension_v", layout)
    f["gauges"].move("tension", "tension_src")
    f["gauges"].move("tension_v", "tension")
    del f["gauges/tension_src"]


def _huge(rows: int):
    """Every dataset of /gauges declares ``rows`` rows (gzip, unwritten) beside real data."""

    def edit(f):
        for k in list(f["gauges"]):
            del f["gauges"][k]
        g = f["gauges"]
        g.create_dataset("time", shape=(rows,), dtype="f8", chunks=(4096,), compression="gzip")
        g.create_dataset("tension", shape=(rows, 8), dtype="f8", chunks=(4096, 8),
                         compression="gzip")  # fmt: skip
        g.create_dataset("known_state", shape=(rows,), dtype="?", chunks=(4096,))
        # 744 kB of incompressible measurements beside them: a file of ~0.75 MB
        n_ft = 12_000
        ft = f.create_group("ft")
        ft.create_dataset("time", data=np.arange(n_ft) * 1e-3)
        ft.create_dataset("wrench", data=np.random.default_rng(1).normal(size=(n_ft, 6)))
        ft.create_dataset("saturated", data=np.zeros((n_ft, 6), bool))
        g["time"][:1] = 0.0  # one chunk written: the rest is declared, never stored
        g["tension"][:1] = 0.3

    return edit


# 2.68 GiB of tensions declared: (rows, 8) float64
ROWS_2_68_GIB = int(2.68 * 2**30 / 64)


# -- runtime logs, complete and incomplete, and the replay paths --------------------------
@pytest.mark.parametrize("complete", [False, True])
def test_a_plain_log_reads(tmp_path, complete):
    rec = read_log(_log(tmp_path / "a.h5", complete=complete))
    assert rec["gauges"].time.size == N and rec.meta["complete"] is complete


@pytest.mark.parametrize("complete", [False, True])
def test_a_log_pointing_at_another_files_bytes_is_refused(tmp_path, complete, capsys):
    path = _log(tmp_path / "crafted.h5", complete=complete, edit=_external(_secret(tmp_path)))
    with pytest.raises(ValueError, match="/gauges/tension uses external storage"):
        read_log(path)
    with pytest.raises(ValueError, match="external storage"):
        ReplayBackend(path)
    assert main(["run", "--backend", "replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert "external storage" in err and err.count("\n") == 1


@pytest.mark.parametrize("complete", [False, True])
def test_a_virtual_dataset_in_a_log_is_refused(tmp_path, complete):
    path = _log(tmp_path / "v.h5", complete=complete, edit=_virtual)
    with pytest.raises(ValueError, match="/gauges/tension is a virtual dataset"):
        read_log(path)


@pytest.mark.parametrize("complete", [False, True])
def test_a_small_log_declaring_gib_is_refused_before_reading(tmp_path, complete, monkeypatch):
    path = _log(tmp_path / "big.h5", complete=complete, edit=_huge(ROWS_2_68_GIB))
    assert path.stat().st_size < 1.5e6  # ~0.75 MB of data, 2.68 GiB of tensions declared
    monkeypatch.setattr(h5py.Dataset, "__getitem__", _no_read)
    with pytest.raises(ValueError, match=r"asks for \d+ bytes but the file stores \d+"):
        read_log(path)
    monkeypatch.undo()
    assert main(["run", "--backend", "replay", str(path)]) == 2


def _no_read(self, *a):
    raise AssertionError(f"read {self.name} before the guards")


def test_incomplete_is_told_by_the_mark_not_by_an_error(tmp_path):
    path = _log(tmp_path / "a.h5", complete=False)
    with open_hdf5(path) as h:
        assert h.complete is False
    with pytest.raises(ValueError, match="no completion mark .*is False"):
        read_recording(path)
    with h5py.File(path, "a") as f:
        del f.attrs["complete"]
    with open_hdf5(path) as h:
        assert h.complete is None
    with pytest.raises(ValueError, match="no completion mark .*missing"):
        read_log(path)  # no mark at all: refused even where an unfinished log is read


def test_an_incomplete_log_is_cut_to_the_rows_every_dataset_holds(tmp_path):
    def ragged(f):
        f["gauges/time"].resize((N - 7,))

    rec = read_log(_log(tmp_path / "a.h5", complete=False, edit=ragged))
    assert rec["gauges"].time.size == N - 7 == rec["gauges"]["tension"].shape[0]


# -- complete session files -------------------------------------------------------------
def _recording(n=N, value=0.0):
    return Recording("calibration_session", {
        "gauges": Stream(np.arange(n) * 1e-3, {"tension": np.full((n, 8), value)}),
    })  # fmt: skip


def test_highly_compressible_data_is_not_mistaken_for_a_crafted_size(tmp_path):
    """Constant columns compress about as far as deflate goes; the bound must let them in."""
    path = write_recording(_recording(n=200_000), tmp_path / "zeros.h5")
    with open_hdf5(path) as h:
        info = h.dataset("gauges/tension")
        assert info.bytes_for() > 100 * info.stored_bytes  # strongly compressed
        assert info.bytes_for() <= MAX_EXPANSION * info.stored_bytes
    assert read_recording(path)["gauges"]["tension"].shape == (200_000, 8)


def test_session_file_with_external_storage_or_huge_declaration(tmp_path):
    path = write_recording(_recording(), tmp_path / "a.h5")
    secret = _secret(tmp_path)
    with h5py.File(path, "a") as f:
        _external(secret)(f)
    with pytest.raises(ValueError, match="external storage"):
        read_recording(path)
    path = write_recording(_recording(), tmp_path / "b.h5")
    with h5py.File(path, "a") as f:
        del f["gauges/tension"]
        f["gauges"].create_dataset("tension", shape=(N, 8), dtype="f8")  # contiguous, unwritten
        f.attrs["n_samples"] = json.dumps({"gauges": N})
    with pytest.raises(ValueError, match="asks for 12800 bytes but the file stores 0"):
        read_recording(path)


def test_an_external_link_is_refused(tmp_path):
    other = write_recording(_recording(), tmp_path / "other.h5")
    path = write_recording(_recording(), tmp_path / "a.h5")
    with h5py.File(path, "a") as f:
        del f["gauges/tension"]
        f["gauges/tension"] = h5py.ExternalLink(str(other), "/gauges/tension")
    with pytest.raises(ValueError, match="/gauges/tension is a ExternalLink: links refused"):
        read_recording(path)


def test_a_pipe_or_a_folder_is_refused_before_opening(tmp_path):
    fifo = tmp_path / "fifo.h5"
    os.mkfifo(fifo)
    for p in (fifo, tmp_path):
        with pytest.raises(ValueError, match="not a regular file|is a folder"):
            read_recording(p)
        with pytest.raises(ValueError, match="not a regular file|is a folder"):
            read_log(p) if p.is_fifo() else open_hdf5(p)
    with pytest.raises(FileNotFoundError):
        open_hdf5(tmp_path / "missing.h5")


def test_the_budget_of_one_file(tmp_path):
    path = write_recording(_recording(), tmp_path / "a.h5")
    with open_hdf5(path, budget_bytes=N * 64 + N * 8 - 1) as h:
        h.read("gauges/time")
        with pytest.raises(ValueError, match="passes the budget"):
            h.read("gauges/tension")


# -- the format-1 layouts -----------------------------------------------------------------
def _sensing_v1(path, edit=None):
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = 1
        f.attrs["session_id"] = "old"
        f["time_s"] = np.arange(N) * 1e-3
        for i in range(1, 9):
            f[f"gauge{i}_counts"] = np.full(N, 1000.0 + i)
        if edit is not None:
            edit(f)
    return path


def test_format1_sensing_file_through_the_guards(tmp_path, monkeypatch):
    assert load_sensing_session(_sensing_v1(tmp_path / "ok.h5")).session_id == "old"
    secret = _secret(tmp_path)

    def external(f):
        del f["gauge1_counts"]
        f.create_dataset(
            "gauge1_counts", shape=(N,), dtype="f8", external=[(str(secret), 0, N * 8)]
        )

    def huge(f):
        for k in list(f):
            del f[k]
        for k in ["time_s", *(f"gauge{i}_counts" for i in range(1, 9))]:
            f.create_dataset(k, shape=(ROWS_2_68_GIB,), dtype="f8", chunks=(4096,),
                             compression="gzip")  # fmt: skip

    with pytest.raises(ValueError, match="/gauge1_counts uses external storage"):
        load_sensing_session(_sensing_v1(tmp_path / "x.h5", external))
    path = _sensing_v1(tmp_path / "h.h5", huge)
    monkeypatch.setattr(h5py.Dataset, "__getitem__", _no_read)
    with pytest.raises(ValueError, match="asks for .* bytes but the file stores 0"):
        load_sensing_session(path)


def test_format1_twin_file_through_the_guards(tmp_path):
    secret = _secret(tmp_path)
    path = tmp_path / "t.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "ccrobot.twin.session"
        f.attrs["format_version"] = 1
        f.create_dataset("command/time_s", shape=(N,), dtype="f8",
                         external=[(str(secret), 0, N * 8)])  # fmt: skip
    with pytest.raises(ValueError, match="/command/time_s uses external storage"):
        load_twin_session(path)
    with h5py.File(path, "a") as f:
        del f["command/time_s"]
        f.create_dataset("command/time_s", shape=(ROWS_2_68_GIB,), dtype="f8", chunks=(4096,))
    with pytest.raises(ValueError, match="asks for .* bytes but the file stores 0"):
        load_twin_session(path)


def test_an_uncompressed_dataset_cannot_expand(tmp_path):
    """Only a compressing filter lets data outgrow its stored bytes: an uncompressed chunked
    dataset that stores one chunk of 64 rows but declares 6400 is refused."""
    path = write_recording(_recording(), tmp_path / "a.h5")
    with h5py.File(path, "a") as f:
        del f["gauges/tension"], f["gauges/time"]
        g = f["gauges"]
        g.create_dataset("time", shape=(6400,), dtype="f8", chunks=(64,))
        g.create_dataset("tension", shape=(6400, 8), dtype="f8", chunks=(64, 8))
        g["time"][:64] = np.arange(64) * 1e-3
        g["tension"][:64] = 0.3
        f.attrs["n_samples"] = json.dumps({"gauges": 6400})
    with pytest.raises(ValueError, match=r"/gauges/tension: shape \(6400, 8\) asks for 409600 bytes but the file stores 4096"):
        read_recording(path)
