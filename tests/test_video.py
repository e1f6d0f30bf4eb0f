"""Frame sources and sinks: lossless round trips and one test per bad input."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from skysentry.detect.synthetic import make_sequence
from skysentry.errors import DtypeError, InputError, InvalidValueError, ShapeError
from skysentry.video import frame_count, read_frames, write_frames, write_video


@pytest.fixture(scope="module")
def frames() -> np.ndarray:
    return make_sequence((36, 52), 12, seed=4)[0]


@pytest.mark.parametrize("suffix", [".mkv", ".avi"])
def test_ffv1_round_trip_is_lossless(tmp_path, frames, suffix) -> None:
    path = tmp_path / f"clip{suffix}"
    write_video(path, frames, fps=25)
    back = list(read_frames(path))
    assert frame_count(path) == len(frames) == len(back)
    for a, b in zip(frames, back, strict=True):
        assert b.ndim == 2 and b.dtype == np.uint8
        np.testing.assert_array_equal(a, b)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_png_folder_round_trip(tmp_path, frames, dtype) -> None:
    data = frames.astype(dtype) * (257 if dtype is np.uint16 else 1)
    written = write_frames(tmp_path / "seq", data)
    assert [p.name for p in written] == [f"frame_{k:06d}.png" for k in range(len(data))]
    back = list(read_frames(tmp_path / "seq"))
    assert frame_count(tmp_path / "seq") == len(data)
    for a, b in zip(data, back, strict=True):
        assert b.dtype == dtype
        np.testing.assert_array_equal(a, b)


def test_colour_images_become_grey(tmp_path) -> None:
    img = np.zeros((8, 8, 3), np.uint8)
    img[..., 2] = 200  # red in BGR
    cv2.imwrite(str(tmp_path / "a.png"), img)
    (g,) = list(read_frames(tmp_path))
    assert g.shape == (8, 8) and g[0, 0] == cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)[0, 0]


def test_missing_path(tmp_path) -> None:
    with pytest.raises(InputError, match="no such file"):
        list(read_frames(tmp_path / "nope.mkv"))
    with pytest.raises(InputError, match="no such file"):
        frame_count(tmp_path / "nope.mkv")


def test_undecodable_video(tmp_path) -> None:
    bad = tmp_path / "garbage.mkv"
    bad.write_bytes(os.urandom(4096))
    with pytest.raises(InputError, match="garbage.mkv"):
        list(read_frames(bad))


def test_truncated_video(tmp_path, frames) -> None:
    path = tmp_path / "clip.mkv"
    write_video(path, frames, fps=25)
    data = path.read_bytes()
    cut = tmp_path / "cut.mkv"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="truncated"):
        list(read_frames(cut))


def test_undecodable_image_in_folder(tmp_path, frames) -> None:
    write_frames(tmp_path, frames[:2])
    (tmp_path / "frame_000001.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="frame_000001.png"):
        list(read_frames(tmp_path))


def test_empty_folder(tmp_path) -> None:
    with pytest.raises(InputError, match="no images"):
        list(read_frames(tmp_path))


def test_frame_size_change_in_folder(tmp_path) -> None:
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((8, 8), np.uint8))
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((9, 8), np.uint8))
    with pytest.raises(InputError, match="b.png"):
        list(read_frames(tmp_path))


def test_unreadable_file(tmp_path, frames) -> None:
    path = tmp_path / "clip.mkv"
    write_video(path, frames, fps=25)
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):  # running as root: permissions do not apply
            path.chmod(0o644)
            path.write_bytes(b"")
        with pytest.raises(InputError, match="clip.mkv"):
            list(read_frames(path))
    finally:
        path.chmod(0o644)


def test_write_video_bad_inputs(tmp_path, frames) -> None:
    with pytest.raises(InvalidValueError, match="suffix"):
        write_video(tmp_path / "a.mp4", frames, fps=25)
    with pytest.raises(InvalidValueError, match="fps"):
        write_video(tmp_path / "a.mkv", frames, fps=0)
    with pytest.raises(DtypeError, match="uint8"):
        write_video(tmp_path / "a.mkv", frames.astype(np.uint16), fps=25)
    with pytest.raises(ShapeError, match="differs"):
        write_video(tmp_path / "a.mkv", [frames[0], frames[0][:-1]], fps=25)
    with pytest.raises(InvalidValueError, match="no frames"):
        write_video(tmp_path / "a.mkv", [], fps=25)
    assert list(tmp_path.iterdir()) == []  # every failure left nothing behind
