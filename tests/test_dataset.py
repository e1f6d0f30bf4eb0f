"""Dataset layout reader: truth parsing edge cases, meta validation, frame counts, --keep-going."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysentry.cli import main
from skysentry.errors import InputError
from skysentry.evaluate.dataset import load_dataset, load_sequence, read_meta, read_truth

HEADER = "frame,present,x,y,w,h,range_m\n"
META = {"fps": 10.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}


def make_seq(root: Path, name: str, n: int = 3, truth: str | None = None, meta: dict | None = None) -> Path:
    seq = root / name
    (seq / "frames").mkdir(parents=True)
    for k in range(n):
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), np.full((16, 16), 100 + k, np.uint8))
    if truth is None:
        truth = HEADER + "".join(f"{k},1,5,6,2,,{1000 - k}\n" for k in range(n))
    (seq / "truth.csv").write_text(truth)
    (seq / "meta.json").write_text(json.dumps(META if meta is None else meta))
    return seq


def test_valid_sequence_with_blank_cells(tmp_path):
    seq = make_seq(tmp_path, "s", truth=HEADER + "0,0,,,,,\n1,1,5.5,6.25,,,\n2,1,5,6,3,4,\n")
    info = load_sequence(seq)
    t = info.truth
    assert t.present.tolist() == [False, True, True]
    assert t.x[1] == 5.5 and t.y[1] == 6.25
    assert math.isnan(t.w[1]) and math.isnan(t.range_m[2]) and t.h[2] == 4.0
    assert t.onset == 1 and info.n_frames == 3 and info.fps == 10.0 and info.polarity == "dark"


def test_extra_columns_and_any_column_order(tmp_path):
    p = tmp_path / "truth.csv"
    p.write_text("range_m,frame,x,y,w,h,present,note\n,0,1,2,,,1,hello\n")
    t = read_truth(p)
    assert t.present.tolist() == [True] and t.x[0] == 1.0


def test_non_numeric_cell_names_file_and_line(tmp_path):
    p = tmp_path / "truth.csv"
    p.write_text(HEADER + "0,1,5,6,,,\n1,1,abc,6,,,\n")
    with pytest.raises(InputError, match=r"truth\.csv: line 3: column 'x': non-numeric value 'abc'"):
        read_truth(p)


def test_missing_columns(tmp_path):
    p = tmp_path / "truth.csv"
    p.write_text("frame,present,x,y\n0,1,2,3\n")
    with pytest.raises(InputError, match=r"line 1: missing column\(s\) w, h, range_m"):
        read_truth(p)


@pytest.mark.parametrize(
    ("body", "pattern"),
    [
        ("0,2,5,6,,,\n", r"line 2: column 'present' must be 0 or 1"),
        ("0,1,,6,,,\n", r"line 2: column 'x' is blank"),
        ("1,0,,,,,\n", r"line 2: frame 1 out of sequence"),
        ("0,0,,,,,\n0,0,,,,,\n", r"line 3: frame 0 out of sequence"),
        ("0,1,5,6,-1,,\n", r"line 2: column 'w' must be >= 0"),
        ("0.5,0,,,,,\n", r"line 2: column 'frame'"),
        ("0,1,5,nan,,,\n", r"line 2: column 'y'.*not finite"),
        ("0,1,5\n", r"line 2: 3 cells"),
        ("0,1,5,6,,,,7\n", r"line 2: 8 cells, header has 7"),  # extra cells with something in them
        ("0,1,1_8,6,,,\n", r"line 2: column 'x': non-numeric value '1_8'"),  # float() would read 18
        ("0,1,5,6,1e300,,\n", r"line 2: column 'w': 1e300 is beyond"),
        ("", r"no data rows"),
    ],
)
def test_truth_errors(tmp_path, body, pattern):
    p = tmp_path / "truth.csv"
    p.write_text(HEADER + body)
    with pytest.raises(InputError, match=pattern):
        read_truth(p)


def test_trailing_empty_cells_and_byte_order_marks_are_accepted(tmp_path):
    """What exporters write and means nothing: empty cells after the last column, a UTF-8 byte-order
    mark at the start of truth.csv, meta.json, a track CSV or a .daa file."""
    from skysentry.decide.io import read_track_csv
    from skysentry.evaluate.dataset import read_meta
    from skysentry.sim.daa import read_daa

    p = tmp_path / "truth.csv"
    p.write_bytes(b"\xef\xbb\xbf" + (HEADER + "0,1,5,6,,,,,\n").encode())
    assert read_truth(p).x[0] == 5.0
    m = tmp_path / "meta.json"
    m.write_bytes(b"\xef\xbb\xbf" + json.dumps(META).encode())
    assert read_meta(m)["fps"] == META["fps"]
    t = tmp_path / "track.csv"
    t.write_bytes(b"\xef\xbb\xbft,x,y,sx,sy\n0,1,2,3,4\n0.1,1,2,3,4\n0.2,1,2,3,4\n")
    assert list(read_track_csv(t)["t"]) == [0.0, 0.1, 0.2]
    d = tmp_path / "e.daa"
    d.write_bytes(
        b"\xef\xbb\xbfNAME, sx, sy, sz, vx, vy, vz, time\nunitless, [m], [m], [m], [m/s], [m/s], [m/s], [s]\n"
        b"own, 0, 0, 1000, 0, 20, 0, 0\nintr, 0, 3000, 1000, 0, -40, 0, 0\n"
    )
    assert read_daa(d).own_name == "own"


def test_empty_truth_file(tmp_path):
    p = tmp_path / "truth.csv"
    p.write_text("")
    with pytest.raises(InputError, match="empty file"):
        read_truth(p)


def test_frame_count_mismatch(tmp_path):
    seq = make_seq(tmp_path, "s", n=3, truth=HEADER + "0,0,,,,,\n1,0,,,,,\n")
    with pytest.raises(InputError, match=r"truth\.csv: 2 rows but frames has 3 frames"):
        load_sequence(seq)


@pytest.mark.parametrize(
    ("meta", "pattern"),
    [
        ({k: v for k, v in META.items() if k != "licence"}, "missing key"),
        ({**META, "polarity": "grey"}, "'polarity' must be one of"),
        ({**META, "fps": 0}, "'fps' must be a positive number"),
        ({**META, "fps": True}, "'fps' must be a positive number"),
        ({**META, "sensor": 3}, "'sensor' must be a string"),
    ],
)
def test_meta_errors(tmp_path, meta, pattern):
    p = tmp_path / "meta.json"
    p.write_text(json.dumps(meta))
    with pytest.raises(InputError, match=pattern):
        read_meta(p)


def test_meta_invalid_json(tmp_path):
    p = tmp_path / "meta.json"
    p.write_text("{fps: 1")
    with pytest.raises(InputError, match="meta.json: invalid JSON"):
        read_meta(p)


def test_empty_dataset(tmp_path):
    with pytest.raises(InputError, match="empty data set"):
        load_dataset(tmp_path)
    with pytest.raises(InputError, match="does not exist"):
        load_dataset(tmp_path / "nope")


def test_sequence_without_frames(tmp_path):
    seq = tmp_path / "s"
    seq.mkdir()
    (seq / "truth.csv").write_text(HEADER + "0,0,,,,,\n")
    (seq / "meta.json").write_text(json.dumps(META))
    with pytest.raises(InputError, match=r"no video\.\(mp4\|avi\|mkv\) and no frames/"):
        load_dataset(tmp_path)


def test_keep_going_scores_the_valid_sequences(tmp_path):
    make_seq(tmp_path, "a_good")
    make_seq(tmp_path, "b_bad", truth=HEADER + "0,1,x,1,,,\n1,0,,,,,\n2,0,,,,,\n")
    with pytest.raises(InputError, match="b_bad"):
        load_dataset(tmp_path)
    ds = load_dataset(tmp_path, keep_going=True)
    assert [s.name for s in ds.sequences] == ["a_good"]
    assert "b_bad" in ds.errors and "line 2" in ds.errors["b_bad"]


def test_single_sequence_folder_is_a_dataset(tmp_path):
    seq = make_seq(tmp_path, "only")
    assert [s.name for s in load_dataset(seq).sequences] == ["only"]


def test_cli_reports_bad_dataset(tmp_path, capsys):
    make_seq(tmp_path, "bad", truth=HEADER + "0,1,5,6,,,\n")
    rc = main(["evaluate", str(tmp_path)])
    err = capsys.readouterr().err
    assert (
        rc == 2 and err.startswith("skysentry: error:") and "truth.csv: 1 rows but frames has 3 frames" in err
    )
    assert len(err.strip().splitlines()) == 1


def test_cli_rejects_unknown_rule(tmp_path, capsys):
    make_seq(tmp_path, "s")
    assert main(["evaluate", str(tmp_path), "--rules", "greedy9"]) == 2
    assert "unknown rule(s) greedy9" in capsys.readouterr().err
