"""Every command keeps its contract under every bad input (docs/errors.md).

The table is ``tests/bad_inputs.py``. Each case runs in-process through ``skysentry.cli.main`` in a
fresh empty folder holding only the case's files, and must: exit with status 2, print exactly one stderr
line starting ``skysentry: error:`` that contains the case's substring (the option or file it names),
print no traceback, and leave the folder exactly as it was (no output, no temporary file, no folder).

What needs a process of its own (OpenCV/FFmpeg log lines written by C code, Ctrl-C, a closed stdout)
is in ``test_errors_process.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from bad_inputs import Case, cases
from skysentry.cli import main

HEADER = "frame,present,x,y,w,h,range_m\n"
META = {"fps": 10.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}


def _frames(folder: Path, n: int = 4, shape: tuple[int, int] = (24, 32), dtype: type = np.uint8) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for k in range(n):
        img = rng.integers(90, 110, shape).astype(dtype)
        cv2.imwrite(str(folder / f"{k:06d}.png"), img)


def _frames_mixed(folder: Path) -> None:
    _frames(folder, 2)
    cv2.imwrite(str(folder / "000009.png"), np.zeros((10, 12), np.uint8))


def _frames_f32(folder: Path) -> None:
    folder.mkdir()
    for k in range(3):
        img = np.full((24, 32), 3.0e38, np.float32)
        img[5 + k, 7] = -3.0e38
        cv2.imwrite(str(folder / f"{k:06d}.tif"), img)


def _frames_f32_nan(folder: Path) -> None:
    """Float frames, one NaN pixel in frame 0 (a sampled frame of the automatic sky mask)."""
    folder.mkdir()
    for k in range(3):
        img = np.full((24, 32), 100.0, np.float32)
        if k == 0:
            img[5, 7] = np.nan
        cv2.imwrite(str(folder / f"{k:06d}.tif"), img)


def _frames_f32_large(folder: Path) -> None:
    folder.mkdir()
    for k in range(3):
        img = np.full((24, 32), 3.0e38, np.float32)
        img[5 + k, 7] = 2.0e38
        cv2.imwrite(str(folder / f"{k:06d}.tif"), img)


def _frames_u16(folder: Path) -> None:
    folder.mkdir()
    for k in range(3):
        img = np.full((24, 32), 65535, np.uint16)
        img[5 + k, 7] = 0
        cv2.imwrite(str(folder / f"{k:06d}.png"), img)


def _dataset(
    root: Path, truth: str | None = None, meta: bytes | None = None, truth_bytes: bytes | None = None
) -> None:
    seq = root / "seq01"
    _frames(seq / "frames", 3)
    (seq / "truth.csv").write_text(
        truth or HEADER + "".join(f"{k},1,10,12,2,2,{1000 - k}\n" for k in range(3))
    )
    if truth_bytes is not None:
        (seq / "truth.csv").write_bytes(truth_bytes)
    if meta is None:
        (seq / "meta.json").write_text(json.dumps(META))
    else:
        (seq / "meta.json").write_bytes(meta)


BINARY = bytes(range(256)) * 8 + b"\xff\xfe\x00\x9c"

TRACK = "t,x,y,sx,sy\n" + "".join(
    f"{0.07 * k:.2f},{1 + 0.1 * k},{2 - 0.05 * k},{3 + 0.02 * k},{3 + 0.02 * k}\n" for k in range(80)
)

DAA_HEAD = "NAME, sx, sy, sz, vx, vy, vz, time\nunitless, [m], [m], [m], [m/s], [m/s], [m/s], [s]\n"


def _truncated_mkv(path: Path) -> None:
    from skysentry.video import write_video

    full = path.with_name("full.tmp.mkv")
    write_video(full, (np.full((24, 32), 90 + k, np.uint8) for k in range(12)), 10.0)
    data = full.read_bytes()
    full.unlink()
    path.write_bytes(data[: len(data) // 2])


def _png(path: Path, img: np.ndarray) -> None:
    cv2.imwrite(str(path), img)


#: kind → writer(path)
FILE_KINDS: dict[str, Callable[[Path], None]] = {
    "empty": lambda p: p.write_bytes(b""),
    "text": lambda p: p.write_text("hello, this is not what you think it is\n"),
    "binary": lambda p: p.write_bytes(BINARY),
    "folder": lambda p: p.mkdir(),
    "folder_nonempty": lambda p: (p.mkdir(), (p / "keep.txt").write_text("keep\n")),
    "folder_text_png": lambda p: (p.mkdir(), (p / "000000.png").write_text("not a png\n")),
    "frames": _frames,
    "frames_mixed_sizes": _frames_mixed,
    "frames_f32_extreme": _frames_f32,
    "frames_f32_large": _frames_f32_large,
    "frames_f32_nan": _frames_f32_nan,
    "frames_u16": _frames_u16,
    "truncated_mkv": _truncated_mkv,
    "png_8x8": lambda p: _png(p, np.full((8, 8), 255, np.uint8)),
    "png_black": lambda p: _png(p, np.zeros((24, 32), np.uint8)),
    "json_number": lambda p: p.write_text("42\n"),
    "json_list": lambda p: p.write_text("[1, 2, 3]\n"),
    "json_object": lambda p: p.write_text("{}\n"),
    "json_patch_bad_sum": lambda p: p.write_text('{"offsets": [[0, 0], [0, 1]], "weights": [0.9, 0.9]}\n'),
    "json_unknown_field": lambda p: p.write_text('{"polarity": "dark", "colour": "red"}\n'),
    "json_scale_overflow": lambda p: p.write_text('{"scale": 1e39}\n'),
    "json_bad_threshold": lambda p: p.write_text('{"thresholds": {"greedy1": 7}}\n'),
    # valid JSON the parser cannot take: nested deeper than its recursion limit, an integer longer
    # than Python converts (both used to escape as RecursionError / a message naming no file)
    "json_deep": lambda p: p.write_text("[" * 100_000 + "]" * 100_000 + "\n"),
    "json_huge_int": lambda p: p.write_text('{"fps": ' + "9" * 5001 + "}\n"),
    "track": lambda p: p.write_text(TRACK),
    "track_missing_column": lambda p: p.write_text("t,x,y,sx\n0,1,2,3\n"),
    "track_not_number": lambda p: p.write_text("t,x,y,sx,sy\n0,1,2,3,4\n0.07,one,2,3,4\n"),
    "track_header_only": lambda p: p.write_text("t,x,y,sx,sy\n"),
    "track_nan": lambda p: p.write_text("t,x,y,sx,sy\n0,1,2,3,4\nnan,1,2,3,4\n0.14,1,2,3,4\n"),
    "track_time_backwards": lambda p: p.write_text("t,x,y,sx,sy\n0,1,2,3,4\n0.2,1,2,3,4\n0.1,1,2,3,4\n"),
    "daa": lambda p: p.write_text(
        DAA_HEAD + "own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, 3000, 1000, 0, -40, 0, 0\n"
    ),
    "daa_three_aircraft": lambda p: p.write_text(
        DAA_HEAD
        + "own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, 3000, 1000, 0, -40, 0, 0\nthird, 500, 3000, 1000, 0, -40, 0, 0\n"
    ),
    "daa_fast": lambda p: p.write_text(
        DAA_HEAD + "own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, 3000, 1000, 0, -1e9, 0, 0\n"
    ),
    "daa_far": lambda p: p.write_text(DAA_HEAD + "own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, 1e300, 1000, 0, -40, 0, 0\n"),
    "daa_still": lambda p: p.write_text(DAA_HEAD + "own, 0, 0, 1000, 0, 0, 0, 0\nintr, 0, 3000, 1000, 0, 0, 0, 0\n"),
    "daa_nan": lambda p: p.write_text(
        DAA_HEAD + "own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, nan, 1000, 0, -40, 0, 0\n"
    ),
    "dataset": _dataset,
    "dataset_truth_far": lambda p: _dataset(
        p, truth=HEADER + "".join(f"{k},1,1e6,-5e5,2,2,1000\n" for k in range(3))
    ),
    "dataset_truth_binary": lambda p: _dataset(p, truth_bytes=BINARY),
    "dataset_meta_binary": lambda p: _dataset(p, meta=BINARY),
    "dataset_meta_fps_huge_int": lambda p: _dataset(p, meta=json.dumps({**META, "fps": 10**400}).encode()),
    "dataset_meta_fps_1e308": lambda p: _dataset(p, meta=json.dumps({**META, "fps": 1e308}).encode()),
    "dataset_meta_fps_tiny": lambda p: _dataset(p, meta=json.dumps({**META, "fps": 1e-300}).encode()),
    "frames_tiny": lambda p: _frames(p, 3, (5, 5)),
    "dataset_tiny": lambda p: (_dataset(p), [_frames(p / "seq01" / "frames", 3, (5, 5))]),
    "dataset_mixed_depth": lambda p: (
        _dataset(p),
        cv2.imwrite(str(p / "seq01" / "frames" / "000002.png"), np.full((24, 32), 40000, np.uint16)),
    ),
    "fifo": lambda p: os.mkfifo(p),
    "dataset_truth_fifo": lambda p: (_dataset(p), (p / "seq01" / "truth.csv").unlink(), os.mkfifo(p / "seq01" / "truth.csv")),
    "dataset_meta_fifo": lambda p: (_dataset(p), (p / "seq01" / "meta.json").unlink(), os.mkfifo(p / "seq01" / "meta.json")),
    "json_config_p_enter_nan": lambda p: p.write_text('{"p_enter": NaN}\n'),
    "json_config_mask_string": lambda p: p.write_text('{"mask": "nosuch.png"}\n'),
    "json_config_alpha_tiny": lambda p: p.write_text('{"clutter_alpha": 1e-320}\n'),
    "render_config_long": lambda p: p.write_text(
        json.dumps({"n_frames": 10**9, "fmt": "png", "polarity": "dark", "encounter": None})
    ),
    "json_fps_zero": lambda p: p.write_text('{"fps": 0}\n'),
    "json_fps_string": lambda p: p.write_text('{"fps": "10"}\n'),
    "json_fps_huge_int": lambda p: p.write_text('{"fps": 1' + "0" * 400 + "}\n"),
    "dataset_meta_deep": lambda p: _dataset(p, meta=("[" * 100_000 + "]" * 100_000).encode()),
    "dataset_meta_huge_int": lambda p: _dataset(p, meta=('{"fps": ' + "9" * 5001 + "}").encode()),
}


def _snapshot(root: Path) -> dict[str, tuple[bool, int]]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            out[str(p.relative_to(root))] = (p.is_dir(), 0 if p.is_dir() else p.stat().st_size)
    return out


def make_files(root: Path, files: dict[str, str]) -> None:
    for name, kind in files.items():
        path = root / name.rstrip("/")
        path.parent.mkdir(parents=True, exist_ok=True)
        FILE_KINDS[kind](path)


class _Timeout(Exception):
    pass


@pytest.fixture
def alarm() -> Iterator[None]:
    """A case that is accepted by mistake would run a whole command: stop it after 30 s."""

    def on_alarm(signum: int, frame: object) -> None:
        raise _Timeout("case ran for 30 s: the bad input was accepted")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, 30.0)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _inject(spec: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """``module:function=interrupt|enospc`` (or ``module:Class.method``): make it raise."""
    import errno
    import importlib

    target, _, how = spec.partition("=")
    module, _, attr = target.partition(":")
    owner = importlib.import_module(module)
    *path, name = attr.split(".")
    for part in path:
        owner = getattr(owner, part)

    def fail(*args: object, **kwargs: object) -> None:
        if how == "interrupt":
            raise KeyboardInterrupt
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(owner, name, fail)


def run_case(
    case: Case, root: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> str:
    make_files(root, case.files)
    if case.inject:
        _inject(case.inject, monkeypatch)
    before = _snapshot(root)
    monkeypatch.chdir(root)
    monkeypatch.setenv("SKYSENTRY_TEST", "1")
    rc = main(list(case.argv))  # argument errors too return their status (no SystemExit)
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert "Traceback" not in cap.err, cap.err
    assert rc == case.rc, f"exit status {rc}; stderr: {cap.err}"
    assert len(lines) == 1, f"expected one stderr line, got {cap.err!r}"
    assert lines[0].startswith("skysentry: error: "), lines[0]
    assert case.expect in lines[0], f"{case.expect!r} not in {lines[0]!r}"
    assert ".tmp" not in lines[0], f"the message names a temporary file: {lines[0]!r}"
    after = _snapshot(root)
    assert after == before, f"files left behind: {sorted(set(after) - set(before))}"
    return lines[0]


CASES = cases()


def test_table_is_large_and_unique() -> None:
    assert len(CASES) >= 300
    keys = [(c.argv, tuple(sorted(c.files.items())), c.inject) for c in CASES]
    assert len(set(keys)) == len(keys)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(
    case: Case,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    alarm: None,
) -> None:
    root = tmp_path / "case"
    root.mkdir()
    try:
        run_case(case, root, capsys, monkeypatch)
    finally:
        shutil.rmtree(root, ignore_errors=True)
