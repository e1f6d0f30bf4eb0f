"""DAA safety metrics (skysentry.sim.safety) on hand-built encounter records with known answers, the
Wilson interval against scipy, the paired risk-ratio interval's coverage by simulation, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from skysentry.errors import InvalidValueError
from skysentry.sim.safety import (
    NMAC_H_M,
    encounter_flags,
    paired_ratio_interval,
    plot_separation,
    safety_by_cell,
    safety_markdown,
    safety_metrics,
    wilson_interval,
    write_safety,
)


def _rec(na, nn, *, sa=100.0, sn=100.0, dec="C", ttc=10.0, r=10.0, cpa=0.0, la=None, ln=None, avoid=None):
    row = dict(
        R_m=r, V_i_mps=50.0, cpa=cpa, status="ok", decision=dec, t_tc_true_at_decision=ttc if dec != "undecided" else None,
        nmac_avoid=na, nmac_no_avoid=nn, min_sep_avoid_m=sa, min_sep_no_avoid_m=sn,
        avoidance_started=(dec == "C") if avoid is None else avoid,
    )  # fmt: skip
    if la is not None:
        row.update(lowc_avoid=la, lowc_no_avoid=ln)
    return row


def _records():
    """100 encounters: 2 NMAC both ways, 1 induced, 7 resolved, 90 without NMAC (known answers)."""
    recs = [_rec(True, True, sa=50, sn=20, la=True, ln=True) for _ in range(2)]
    recs += [_rec(True, False, sa=14, sn=822, la=True, ln=False)]  # the induced NMAC
    recs += [_rec(False, True, sa=300, sn=5, la=True, ln=True) for _ in range(7)]
    recs += [_rec(False, False, sa=900, sn=900, dec="NC", la=False, ln=False) for _ in range(80)]
    recs += [_rec(False, False, sa=700, sn=800, ttc=3.0, la=False, ln=True) for _ in range(10)]  # late alerts
    return recs


def test_known_counts_risk_ratio_and_induced():
    m = safety_metrics(_records())
    assert m["n"] == 100 and m["failed"] == 0
    assert m["nmac_avoid"] == 3 and m["nmac_no_avoid"] == 9
    assert m["induced_nmac"] == 1 and m["resolved_nmac"] == 7
    assert m["risk_ratio"] == pytest.approx(3 / 9)
    # by hand: se = sqrt((1 + 7) / (3 * 9)); bounds = rr * exp(-/+ 1.96 se)
    se = math.sqrt(8 / 27)
    assert m["risk_ratio_ci"][0] == pytest.approx(1 / 3 * math.exp(-1.959964 * se), rel=1e-6)
    assert m["risk_ratio_ci"][1] == pytest.approx(1 / 3 * math.exp(1.959964 * se), rel=1e-6)
    assert m["alerts"] == 20 and m["alert_rate"] == pytest.approx(0.2)
    assert m["late_alerts"] == 10  # t_TC 3 s < t_Cdec 5.6 s for a 10 m (GA) intruder
    assert m["sep_reduced"] == 11 and m["avoidances"] == 20  # 1 induced + 10 at 700 < 800
    assert m["min_sep_avoid_m"] == 14
    # LoWC: with 2 + 1 + 7 = 10, without 2 + 7 + 10 = 19; induced 1, ratio 10/19
    assert (m["lowc_avoid"], m["lowc_no_avoid"], m["induced_lowc"]) == (10, 19, 1)
    assert m["lowc_ratio"] == pytest.approx(10 / 19)
    lo, hi = m["p_nmac_no_avoid_ci"]
    assert lo < 0.09 < hi


def test_late_alert_uses_uav_time_for_small_intruders():
    assert encounter_flags(_rec(False, False, ttc=5.0, r=1.2))["late_alert"] is False  # 5.0 >= 4.3
    assert encounter_flags(_rec(False, False, ttc=5.0, r=10.0))["late_alert"] is True  # 5.0 < 5.6
    assert encounter_flags(_rec(False, False, dec="NC", ttc=1.0))["late_alert"] is False
    f = encounter_flags(_rec(True, False, sa=14, sn=822))
    assert f["induced_nmac"] and not f["resolved_nmac"] and f["sep_change_m"] == 14 - 822
    assert f["induced_lowc"] is None  # no LoWC columns in this row
    assert all(v is None for v in encounter_flags({"status": "failed"}).values())


def test_failed_rows_are_counted_not_used():
    recs = _records() + [{"R_m": 10.0, "V_i_mps": 50.0, "cpa": 0.0, "status": "failed"}]
    m = safety_metrics(recs)
    assert m["n"] == 100 and m["failed"] == 1 and m["nmac_avoid"] == 3


def test_risk_ratio_zero_and_undefined():
    # all NMACs resolved: ratio 0 with a finite upper bound (Haldane-Anscombe 0.5 correction)
    rr, lo, hi = paired_ratio_interval(0, 0, 12)
    assert rr == 0 and lo == 0 and hi < 1
    # corrected counts 0.5, 0.5, 12.5: rr' = 1 / 13, se = sqrt(13 / (1 * 13)) = 1
    assert hi == pytest.approx(1 / 13 * math.exp(1.959964), rel=1e-6)
    # no NMAC without avoidance: undefined
    assert all(math.isnan(v) for v in paired_ratio_interval(0, 0, 0))
    # only concordant pairs: ratio exactly 1, interval around it
    rr, lo, hi = paired_ratio_interval(5, 0, 0)
    assert rr == 1 and lo < 1 < hi


@pytest.mark.parametrize("k,n", [(0, 35), (35, 35), (7, 35), (1, 100), (293, 2339)])
def test_wilson_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-9) and hi == pytest.approx(ci.high, abs=1e-9)


def test_wilson_closed_form_at_zero_events():
    z2 = 1.959963984540054**2
    assert wilson_interval(0, 35) == (0.0, pytest.approx(z2 / (35 + z2)))
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_paired_risk_ratio_coverage_by_simulation():
    """The interval covers the true ratio of paired proportions at about the stated 95 %."""
    rng = np.random.default_rng(7)
    p = np.array([0.03, 0.02, 0.10, 0.85])  # both, only with avoidance, only without, neither
    true = (p[0] + p[1]) / (p[0] + p[2])
    n, reps, cover = 800, 2000, 0
    for _ in range(reps):
        a, b, c, _d = rng.multinomial(n, p)
        _, lo, hi = paired_ratio_interval(int(a), int(b), int(c))
        cover += lo <= true <= hi
    assert 0.93 <= cover / reps <= 0.97, cover / reps


@pytest.mark.parametrize(
    "args", [(-1, 0, 0), (0, 1.5, 0), (0, 0, None)]
)
def test_bad_counts(args):
    with pytest.raises(InvalidValueError):
        paired_ratio_interval(*args)


def test_bad_wilson():
    with pytest.raises(InvalidValueError, match="k, n"):
        wilson_interval(5, 3)


def test_cells_markdown_plot_and_files(tmp_path):
    recs = _records()
    for i, r in enumerate(recs):
        r["cpa"] = 0.0 if i % 2 else 120.0
    cells = safety_by_cell(recs)
    assert [c["cpa"] for c in cells] == [0.0, 120.0] and sum(c["n"] for c in cells) == 100
    assert {"risk_ratio_lo", "risk_ratio_hi", "alert_rate_lo"} <= set(cells[0])
    md = safety_markdown(recs)
    assert "all encounters" in md and "risk ratio" in md
    assert "| **all encounters** | 100 | 3 / 9 | 0.333 [" in md
    md2 = write_safety(tmp_path, recs, title="t")
    assert md2 == md
    assert (tmp_path / "safety.csv").read_text().count("\n") == 3
    # a cell without NMAC without avoidance has no risk ratio (0 / 0): empty cells, never "nan"
    no_nmac = [r for r in recs if not r.get("nmac_no_avoid")]
    write_safety(tmp_path / "none", no_nmac, title="t")
    text = (tmp_path / "none" / "safety.csv").read_text()
    assert "nan" not in text.lower()
    head, first = text.splitlines()[:2]
    assert dict(zip(head.split(","), first.split(","), strict=True))["risk_ratio"] == ""
    png = (tmp_path / "safety.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    plot_separation([], tmp_path / "empty.png")
    assert NMAC_H_M == pytest.approx(152.4)
