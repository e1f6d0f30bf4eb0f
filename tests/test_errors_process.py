"""The error contract where it needs a process of its own (docs/errors.md): OpenCV/FFmpeg log lines
written by C code, Ctrl-C while the modules load and in the middle of a command, a closed stdout, and
a campaign whose main process is SIGKILLed (no worker may survive it)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from test_bad_input import BINARY, _truncated_mkv

EXE = shutil.which("skysentry") or ""
ENV = {**os.environ, "PYTHONWARNINGS": "error"}
for k in ("OPENCV_LOG_LEVEL", "OPENCV_FFMPEG_LOGLEVEL", "OPENCV_VIDEOIO_DEBUG"):
    ENV.pop(k, None)  # the command line must silence them itself


def _cmd(*args: str) -> list[str]:
    # the console script when installed (its name decides the early Ctrl-C handler); else the module
    return [EXE, *args] if EXE else [sys.executable, "-m", "skysentry.cli", *args]


def _one_error_line(stderr: str, needle: str) -> None:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("skysentry: error: ") and needle in lines[0], lines[0]
    assert "Traceback" not in stderr and "WARN" not in stderr


@pytest.mark.parametrize("kind", ["empty", "text", "binary", "truncated", "text_png", "moov"])
def test_unreadable_video_gives_one_line_without_native_logs(tmp_path: Path, kind: str) -> None:
    name = {"text_png": "frames", "moov": "clip.mp4"}.get(kind, f"{kind}.mkv")
    p = tmp_path / name
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "text":
        p.write_text("not a video\n" * 10)
    elif kind == "binary":
        p.write_bytes(BINARY)
    elif kind == "truncated":
        _truncated_mkv(p)
    elif kind == "moov":  # an MP4 header without its moov atom: FFmpeg logs "moov atom not found"
        p.write_bytes(b"\x00\x00\x00\x18ftypmp42\x00\x00\x00\x00mp42isom" + b"\x00" * 64)
    else:
        p.mkdir()
        (p / "000000.png").write_bytes(BINARY)
    r = subprocess.run(_cmd("detect", str(p)), capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 2
    _one_error_line(r.stderr, name)


@pytest.mark.parametrize("fourcc", ["abcd", "0x10"])
def test_unknown_record_fourcc_is_one_line_without_ffmpegs_message(tmp_path: Path, fourcc: str) -> None:
    """FFmpeg prints "OpenCV: FFMPEG: tag … is not found" from C when asked for a codec it does not
    know; the one error line names the option instead, and no video is left."""
    import cv2

    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(3):
        cv2.imwrite(str(frames / f"{k:06d}.png"), np.full((24, 32), 100 + k, np.uint8))
    out = tmp_path / "r.avi"
    r = subprocess.run(
        _cmd("detect", str(frames), "--record", str(out), "--record-fourcc", fourcc, "--threshold", "greedy1=0.5"),
        capture_output=True, text=True, env=ENV, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    _one_error_line(r.stderr, f"--record-fourcc {fourcc}")
    assert "FFMPEG" not in r.stderr and not out.exists()


def _wait_for_import(pid: int, marker: str, timeout: float = 20.0) -> None:
    """Until the process has mapped ``marker`` (a shared library loaded by an import under way)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if marker in Path(f"/proc/{pid}/maps").read_text():
                return
        except OSError:
            return
        time.sleep(0.005)


@pytest.mark.parametrize("marker", ["_multiarray_umath", "_core.cpython"])
def test_ctrl_c_while_modules_load(marker: str) -> None:
    assert EXE, "the skysentry console script is installed (pip install -e .)"
    p = subprocess.Popen(
        _cmd("thresholds"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV
    )
    _wait_for_import(p.pid, marker)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert err.strip() == "skysentry: error: interrupted", err


@pytest.mark.parametrize(
    ("sig", "rc", "line"),
    [
        (signal.SIGINT, 130, "interrupted"),
        (signal.SIGTERM, 143, "terminated (SIGTERM)"),
        (signal.SIGHUP, 129, "terminated (SIGHUP)"),
    ],
    ids=["SIGINT", "SIGTERM", "SIGHUP"],
)
def test_signal_during_demo_leaves_nothing(tmp_path: Path, sig: signal.Signals, rc: int, line: str) -> None:
    """The issue's case: Ctrl-C once stats.csv, timeline.csv and config.json are written, while the
    report is being made. Nothing may be left: no files, no temporary folder. The same for SIGTERM
    (``timeout``, a scheduler, systemd) and SIGHUP (a closed terminal), which used to end the process
    at once and leave the hidden staging folder: they clean up as Ctrl-C does and exit with 128 + the
    signal's number, as a process killed by it would."""
    p = subprocess.Popen(
        _cmd("demo", "--out", "demo", "--size", "320x240", "--no-video"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=tmp_path,
        # the signal at its default in the command, as from a terminal: a test run under `nohup` (or any
        # parent that ignores SIGHUP) passes the ignored disposition on, and the command rightly keeps it
        preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL),
    )
    end = time.monotonic() + 120
    while time.monotonic() < end and p.poll() is None:
        if any((d / "config.json").exists() for d in tmp_path.glob(".demo.*.tmp")):
            break
        time.sleep(0.005)
    assert p.poll() is None, "the demo ended before the signal could be sent"
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == rc, err
    assert err.strip().splitlines()[-1] == f"skysentry: error: {line}" and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == [], os.listdir(tmp_path)


def test_closed_stdout_ends_quietly() -> None:
    # `skysentry thresholds | head -3`
    p = subprocess.Popen(_cmd("thresholds"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    assert p.stdout is not None and p.stderr is not None
    head = [p.stdout.readline() for _ in range(3)]
    p.stdout.close()
    err = p.stderr.read().decode()
    p.stderr.close()
    p.wait(timeout=60)
    assert all(head) and err == "" and p.returncode == 0, (err, p.returncode)


def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.add(int(d.name))
    return out


def _has_core(pid: int) -> bool:
    try:
        return "skysentry/_core" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigkill_of_campaign_parent_leaves_no_worker(tmp_path: Path) -> None:
    env = {**ENV, "SKYSENTRY_TEST_BATCH_DELAY": "60"}
    p = subprocess.Popen(
        _cmd("campaign", "table1", "--out", str(tmp_path / "c"), "--workers", "2", "--no-progress"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        end = time.monotonic() + 120
        kids: set[int] = set()
        while time.monotonic() < end:  # the resource tracker and two workers that loaded the core
            kids = _children(p.pid)
            if len(kids) >= 3 and sum(_has_core(k) for k in kids) >= 2:
                break
            time.sleep(0.1)
        assert sum(_has_core(k) for k in kids) >= 2, kids
        time.sleep(0.5)  # the workers are inside their (slow) batch
        p.kill()
        p.wait(timeout=30)
        end = time.monotonic() + 60
        while time.monotonic() < end and any(_alive(k) for k in kids):
            time.sleep(0.1)
        survivors = [k for k in kids if _alive(k)]
        assert survivors == [], f"processes outlived their parent: {survivors}"
    finally:
        for k in _children(p.pid) | kids:
            if _alive(k):
                os.kill(k, signal.SIGKILL)


def test_float_tiff_extremes_run_without_warnings(tmp_path: Path) -> None:
    """Float frames at 3e38: accepted with a scale that keeps b = s·y + 1 in float32, no RuntimeWarning
    (PYTHONWARNINGS=error), finite statistics (a range beyond float32 is refused: test_bad_input)."""
    import cv2

    d = tmp_path / "f32"
    d.mkdir()
    for k in range(3):
        img = np.full((24, 32), 3.0e38, np.float32)
        img[5 + k, 7] = 2.5e38
        cv2.imwrite(str(d / f"{k:06d}.tif"), img)
    stats = tmp_path / "s.csv"
    r = subprocess.run(
        _cmd("detect", str(d), "--profile", "paper", "--scale", "1e-30", "--stats", str(stats)),
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert r.returncode == 0 and r.stderr == "", r.stderr
    rows = np.genfromtxt(stats, delimiter=",", names=True)
    for c in ("greedy1", "greedy2", "isd", "isd_log10"):
        assert np.isfinite(rows[c]).all(), (c, rows[c])
