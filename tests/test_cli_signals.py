"""SIGINT / SIGTERM to real ``tangentkit bake`` processes: exit 130 / 143, one line, no file left behind.

Each test starts the installed command on small generated meshes and sends the signal at one moment:
as soon as the process has blocked the signals (its imports still running: where a Ctrl-C used to be
swallowed by trimesh's ``except BaseException``), in the middle of the bake (where it used to crash inside
the rasterizer), and while the first output is being written (where SIGTERM used to leave a 0-byte
temporary). The moment "signals blocked" is read from /proc (the main thread's SigBlk mask).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tangentkit as tk
from tangentkit import _atomic
from tangentkit._errors import OptionError
from tangentkit.scenes import bumped_torus

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc and uses POSIX signals")

COMMAND = shutil.which("tangentkit") or str(Path(sys.executable).with_name("tangentkit"))


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("signal_meshes")
    scene = bumped_torus(high_resolution=(120, 60), low_resolution=(16, 8))
    tk.save(scene.high, folder / "high.ply")
    tk.save(scene.low, folder / "low.obj")
    return folder


def _blocked(pid: int) -> bool:
    """Whether the process's main thread blocks and catches SIGINT and SIGTERM (tangentkit's handling is on)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        command = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    if COMMAND.encode() not in command.split(b"\0"):  # not yet exec'd (between fork and exec every signal is blocked)
        return False
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    blocked, caught = (int(fields[name].strip(), 16) for name in ("SigBlk", "SigCgt"))
    bits = [1 << (number - 1) for number in (signal.SIGINT, signal.SIGTERM)]
    # OpenBLAS blocks every signal for a moment while numpy starts its threads: a caught SIGTERM tells
    # tangentkit's handler (nothing else in the process catches SIGTERM) from that
    return all(blocked & bit and caught & bit for bit in bits)


def _start(meshes, out: Path, *extra: str) -> subprocess.Popen:
    argv = [COMMAND, "bake", str(meshes / "high.ply"), str(meshes / "low.obj"), "-o", str(out / "map.png"), *extra]
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not _blocked(process.pid):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the signal handling was never installed"
        time.sleep(0.002)
    return process


def _finish(process: subprocess.Popen, number: int) -> tuple[int, list[str]]:
    process.send_signal(number)
    _, stderr = process.communicate(timeout=60)
    lines = [line for line in stderr.splitlines() if "first run: compiling" not in line]
    return process.returncode, lines


def _assert_interrupted(code: int, lines: list[str], number: int, out: Path) -> None:
    name = "SIGINT" if number == signal.SIGINT else "SIGTERM"
    assert code == 128 + number, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"tangentkit bake: interrupted by {name}"), lines


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_imports_ends_the_run_at_once_with_nothing_written(meshes, tmp_path, number):
    process = _start(meshes, tmp_path, "--size", "256")
    code, lines = _finish(process, number)
    _assert_interrupted(code, lines, number, tmp_path)
    assert "nothing written" in lines[0]
    assert os.listdir(tmp_path) == []


def test_sigint_in_the_middle_of_the_bake_exits_130_without_a_crash(meshes, tmp_path):
    process = _start(meshes, tmp_path, "--size", "1024", "--samples", "3")
    time.sleep(1.5)  # past the imports: loading, rasterizing and casting
    assert process.poll() is None, "the bake ended before the signal; make it larger"
    code, lines = _finish(process, signal.SIGINT)
    _assert_interrupted(code, lines, signal.SIGINT, tmp_path)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("number", [signal.SIGTERM])
def test_a_signal_while_the_outputs_are_written_leaves_all_or_none_and_no_temporary(meshes, tmp_path, number):
    (tmp_path / "map.png").write_bytes(b"the previous map")  # a rerun over an old output
    process = _start(meshes, tmp_path, "--size", "512", "--glb", str(tmp_path / "low.glb"), "--miss-map", str(tmp_path / "miss.png"))
    deadline = time.monotonic() + 60
    while not any(name.startswith(".map.") for name in os.listdir(tmp_path)):  # the writes have begun
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.001)
    code, lines = _finish(process, number)
    _assert_interrupted(code, lines, number, tmp_path)
    left = sorted(os.listdir(tmp_path))
    if "nothing written" in lines[0]:
        assert left == ["map.png"] and (tmp_path / "map.png").read_bytes() == b"the previous map"
    else:  # the signal came after the last rename: every output is complete
        assert left == ["low.glb", "map.png", "miss.png"]
        assert tk.read_image(tmp_path / "map.png").shape == (512, 512, 3)
        assert tk.load(tmp_path / "low.glb").tangents is not None


# the mechanism itself, in-process


def test_a_transaction_replaces_existing_files_only_at_its_end_and_new_ones_at_once(tmp_path):
    (tmp_path / "old.txt").write_text("before")
    with _atomic.transaction():
        for name in ("old.txt", "new.txt"):
            with _atomic.atomic_path(tmp_path / name) as temporary:
                temporary.write_text(name)
        live = _atomic.live_temporaries()  # the replacement of old.txt waits, registered
        assert len(live) == 1 and Path(live[0]).parent == tmp_path and Path(live[0]).name.startswith(".old.")
        assert (tmp_path / "old.txt").read_text() == "before"
        assert (tmp_path / "new.txt").read_text() == "new.txt"  # readable inside the command
    assert (tmp_path / "old.txt").read_text() == "old.txt"
    assert sorted(os.listdir(tmp_path)) == ["new.txt", "old.txt"]
    assert _atomic.live_temporaries() == []


def test_an_aborted_transaction_removes_what_it_created_and_keeps_what_it_would_have_replaced(tmp_path):
    (tmp_path / "old.txt").write_text("before")
    with pytest.raises(RuntimeError, match="boom"):
        with _atomic.transaction():
            for name in ("old.txt", "new.txt"):
                with _atomic.atomic_path(tmp_path / name) as temporary:
                    temporary.write_text(name)
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == ["old.txt"]
    assert (tmp_path / "old.txt").read_text() == "before"
    assert _atomic.live_temporaries() == []


def test_a_failed_transaction_leaves_no_file_and_removes_the_folders_it_made(tmp_path):
    with pytest.raises(RuntimeError, match="boom"):
        with _atomic.transaction():
            folder = _atomic.make_folders(tmp_path / "report" / "deep")
            with _atomic.atomic_path(folder / "a.png") as temporary:
                temporary.write_bytes(b"x")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []
    assert _atomic.live_temporaries() == []


def test_two_outputs_of_one_transaction_may_not_share_a_path(tmp_path):
    with pytest.raises(OptionError, match="two outputs of this command would be written to .*same.png"):
        with _atomic.transaction():
            for _ in range(2):
                with _atomic.atomic_path(tmp_path / "same.png") as temporary:
                    temporary.write_bytes(b"x")
    assert os.listdir(tmp_path) == []


def test_an_atomic_path_onto_another_ones_temporary_writes_that_temporary(tmp_path):
    with _atomic.transaction():
        with _atomic.atomic_path(tmp_path / "out.png") as outer:
            with _atomic.atomic_path(outer) as inner:  # what write_image does when handed a temporary
                inner.write_bytes(b"data")
            assert outer.read_bytes() == b"data"
    assert os.listdir(tmp_path) == ["out.png"] and (tmp_path / "out.png").read_bytes() == b"data"


def test_outside_a_transaction_atomic_path_renames_at_once(tmp_path):
    with _atomic.atomic_path(tmp_path / "now.txt") as temporary:
        temporary.write_text("x")
    assert os.listdir(tmp_path) == ["now.txt"]
