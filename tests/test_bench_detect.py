"""`skysentry bench detect`'s timing helpers: the speed-up's two sides alternate in rounds, and the table
shows the rounds' spread (and still formats JSON saved before it was recorded)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from skysentry.detect import bench


def test_interleaved_rounds_alternate_and_respect_the_caps() -> None:
    calls: list[str] = []

    def make(name: str, dt: float):
        def fn(i: int) -> None:
            calls.append(name)
            time.sleep(dt)

        return fn

    res = bench._time_interleaved(
        {"a": make("a", 0.001), "b": make("b", 0.003)}, budget=10.0, rounds=4, max_reps=20
    )
    # warm-up once each, then 4 rounds of a then b, each capped at 20 // 4 = 5 repetitions
    assert calls[:2] == ["a", "b"]
    body = calls[2:]
    assert body == (["a"] * 5 + ["b"] * 5) * 4
    for name, dt in (("a", 0.001), ("b", 0.003)):
        r = res[name]
        assert len(r["round_best"]) == 4
        assert r["best"] == min(r["round_best"]) and r["best"] >= dt
        assert r["median"] >= r["best"]
    assert res["b"]["best"] > res["a"]["best"]


def test_interleaved_rounds_stop_on_the_time_budget() -> None:
    n = {"a": 0}

    def slow(i: int) -> None:
        n["a"] += 1
        time.sleep(0.02)

    res = bench._time_interleaved({"a": slow}, budget=0.1, rounds=2, max_reps=1000)
    # 0.05 s a round: a few repetitions each, never the 500 the cap allows
    assert 2 <= n["a"] - 1 <= 10
    assert len(res["a"]["round_best"]) == 2


@pytest.mark.parametrize("bad", [{"rounds": 0}, {"fns": {}}])
def test_interleaved_rounds_refuse_nothing_to_time(bad) -> None:
    kw = {"fns": {"a": lambda i: None}, "budget": 0.01, "rounds": 2} | bad
    with pytest.raises(ValueError, match="_time_interleaved"):
        bench._time_interleaved(**kw)


def _row(**extra):
    row = dict(
        size="8x8", morph_fps=1.0, hmm_fps=1.0, full_fps=10.0, full_fps_median=9.0, full_baseline_simd_fps=5.0,
        real_fps=2.0, real_fps_median=2.0, np_morph_fps=1.0, np_hmm_fps=1.0, np_rules_fps=1.0, np_full_fps=1.0,
        speedup=10.0, hmm_bound_fps=1.0, hmm_vs_bound=1.0,
    )  # fmt: skip
    return row | extra


def _res(row):
    return {
        "copy_bandwidth_gbs": 1.0, "rayon_threads": "default", "load_average_1min": [0.0, 0.0],
        "rows": [row], "memory": {"size": "8x8", "detector_mb": 1, "rss_before_mb": 1, "rss_after_mb": 2, "peak_rss_mb": 2},
    }  # fmt: skip


def test_table_shows_the_rounds_spread_and_formats_older_json() -> None:
    new = bench.format_table(_res(_row(speedup_rounds=[9.2, 10.7])))
    assert "| 10.0× (9.2–10.7×) |" in new
    old = bench.format_table(_res(_row()))
    assert "| 10.0× |" in old


def test_bench_detect_runs_and_reports_the_rounds(tmp_path) -> None:
    out = tmp_path / "b.json"
    r = subprocess.run(
        [sys.executable, "-m", "skysentry.cli", "bench", "detect", "--sizes", "16x16", "--budget", "0.02", "--json", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    row = json.loads(out.read_text())["rows"][0]
    lo, hi = row["speedup_rounds"]
    assert 0 < lo <= hi
    # the reported speed-up, the ratio of the two best repetitions, lies within the rounds' range:
    # min(n)/min(o) ≥ n_a/o_a (a: numpy's best round) and ≤ n_b/o_b (b: ours)
    assert lo * 0.999 <= row["speedup"] <= hi * 1.001
    assert f"{row['speedup']:.1f}× ({lo:.1f}–{hi:.1f}×)" in r.stdout
