"""`skysentry thresholds` and `skysentry decide` end to end (subprocess)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from skysentry.decide.io import write_track_csv


def run(*args):
    return subprocess.run([sys.executable, "-m", "skysentry.cli", *args], capture_output=True, text=True)


@pytest.fixture()
def track(tmp_path):
    s = np.arange(0.0, 19.75, 0.07)
    z = 63.0 * (20.0 - s)
    p = tmp_path / "track.csv"
    write_track_csv(p, s, np.zeros_like(s), np.zeros_like(s), 600 / z, 600 / z)
    return p


def test_thresholds_table():
    r = run("thresholds")
    assert r.returncode == 0, r.stderr
    assert "S_LIM0" in r.stdout and "eq. (10)" in r.stdout


def test_thresholds_json_keys_and_inputs():
    r = run("thresholds", "--json", "--r-max", "0.766", "--focal-px", "600", "--dt", "0.07")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    v = d["values"]
    assert round(v["t_Cdec_UAV"], 1) == 4.3 and round(v["t_Cdec_GA"], 1) == 5.6
    assert v["S_LIM0"] == pytest.approx(0.51)
    assert round(v["x_LIM_orig_max"]) == 63
    assert v["M_max"] == 2 and v["t_xdel"] == pytest.approx(0.14)
    assert d["inputs"]["r_max"] == 0.766


def test_thresholds_options_change_output(tmp_path):
    out = tmp_path / "th.json"
    r = run("thresholds", "--json", "--horizon", "10", "--ga-speed", "curve", "--out", str(out))
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["inputs"]["horizon"] == 10 and d["inputs"]["ga"]["speed_max"] is None
    assert d["values"]["V_i_max_GA"] == pytest.approx(94.712890625)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--focal-px", "nan"), "--focal-px"),
        (("--horizon", "2"), "horizon"),
        (("--dt", "-1"), "dt"),
        (("--bogus",), "unrecognized arguments"),
    ],
)
def test_thresholds_bad_input(args, needle):
    r = run("thresholds", *args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr


def test_decide_timeline_out_and_plot(track, tmp_path):
    out, png = tmp_path / "tl.csv", tmp_path / "tl.png"
    r = run("decide", str(track), "--out", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "first decision: collision" in r.stdout
    assert r.stdout.count("\n") > 250
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0].keys() >= {"t", "dx", "dy", "dsx", "dsy", "x_lim", "s_lim", "state"}
    assert rows[-1]["state"] == "collision"
    cfg = json.loads((tmp_path / "tl.csv.config.json").read_text())
    assert cfg["decision_config"]["cpa_c"] == 20.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_decide_outputs_have_no_nan(track, tmp_path):
    """Before the fit has N samples the rates are undefined: null in --json (strict JSON: Python's bare
    NaN token is rejected by other readers), an empty cell in --out, "–" in the table — never "nan"."""

    def refuse(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    r = run("decide", str(track), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout, parse_constant=refuse)
    assert d["rows"][0]["dx"] is None and isinstance(d["rows"][-1]["dx"], float)
    out = tmp_path / "tl.csv"
    r = run("decide", str(track), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "nan" not in r.stdout.lower() and "–" in r.stdout
    text = out.read_text()
    assert "nan" not in text.lower()
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["dx"] == "" and float(rows[-1]["dx"]) == float(rows[-1]["dx"])


def test_decide_json_and_options(track):
    r = run("decide", str(track), "--json", "--rule", "fixed", "--x-lim", "1e6", "--fixed-s-lim", "1e6")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["first_decision"] is None
    assert d["config"]["x_lim_rule"] == "fixed"


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("t,x,y,sx\n0,0,0,1\n", "missing column(s) sy"),
        ("t,x,y,sx,sy\n0,0,0,1,abc\n", ":2: column sy: not a number"),
        ("t,x,y,sx,sy\n0,0,0,1,1\n0,0,0,1,1\n", "t: time must be strictly increasing"),
        ("t,x,y,sx,sy\n0,0,0,1,-1\n", "sy: image sizes must be > 0"),
        ("t,x,y,sx,sy\n0,nan,0,1,1\n", "x: must be finite"),
        ("t,x,y,sx,sy\n0,0,0,1,1\n1,0,0,1,1\n", "horizon: N = 20 is longer than the track"),
    ],
)
def test_decide_bad_track(tmp_path, content, needle):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    out = tmp_path / "never.csv"
    r = run("decide", str(p), "--out", str(out))
    assert r.returncode == 2
    assert needle in r.stderr
    assert r.stderr.count("\n") == 1
    assert not out.exists()


def test_decide_missing_file_and_bad_option(tmp_path, track):
    r = run("decide", str(tmp_path / "none.csv"))
    assert r.returncode == 2 and "cannot read track file" in r.stderr
    r = run("decide", str(track), "--size-rule", "any")
    assert r.returncode == 2 and "invalid choice" in r.stderr
    r = run("decide", str(track), "--horizon", "2")
    assert r.returncode == 2 and "horizon" in r.stderr
