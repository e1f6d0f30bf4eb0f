"""The self-checking avoidance profile ("checked") on encounters of the Table I grid where the paper's
manoeuvre induces an NMAC or cuts the separation, generated from the grid's own parameters."""

from __future__ import annotations

import dataclasses
import json

import pytest

from skysentry.errors import InvalidValueError
from skysentry.sim.campaign import CampaignConfig, build_grid
from skysentry.sim.core import AvoidanceConfig, EncounterConfig, simulate_encounter

_GRID: list | None = None


def _encounter(r, vi, cpa, beta, alpha, tau):
    """The Table I grid point (paper variant, seed 0) with these parameters."""
    global _GRID
    if _GRID is None:
        _GRID = build_grid(CampaignConfig(variant="paper"))
    for p in _GRID:
        if (p["R_m"], p["V_i_mps"], p["cpa"], p["beta_h_deg"], p["alpha_v_deg"]) == (r, vi, cpa, beta, alpha) and (
            tau is None or p["tau_deg"] == tau
        ):
            return EncounterConfig.from_dict(json.loads(p["config_json"]))
    raise AssertionError("not a grid point")


def _fly(cfg, profile):
    return simulate_encounter(dataclasses.replace(cfg, avoidance=AvoidanceConfig(profile=profile)))


# grid points where the paper's turn towards the intruder induces an NMAC (measured: paper
# variant, seed 0): (R, V_i, CPA, beta, alpha, tau)
INDUCED = [
    (10.0, 64.0, 20.0, 0.0, 0.0, 0.0),  # 200 m without avoidance, 71 m with the paper's turn
    (40.0, 133.0, 10.0, 0.0, 0.0, 0.0),  # 400 m without, 28 m with
    (20.0, 145.0, 10.0, 0.0, 0.0, 180.0),  # 200 m without, 38 m with
    (10.0, 127.0, 20.0, 25.0, 0.0, 0.0),  # 186 m without, 76 m with
    (10.0, 64.0, 60.0, -25.0, 0.0, 180.0),  # 567 m without, 54 m with (CPA 60: a false alarm)
    (40.0, 133.0, 20.0, -25.0, 0.0, 180.0),  # 743 m without, 120 m with
]


@pytest.mark.parametrize("geom", INDUCED)
def test_checked_never_reduces_separation_where_paper_induces_nmac(geom):
    cfg = _encounter(*geom)
    paper = _fly(cfg, "paper")
    assert paper.decision == "C" and paper.nmac_avoid and not paper.nmac_no_avoid  # the paper's failure
    checked = _fly(cfg, "checked")
    assert checked.decision == "C"
    assert checked.min_sep_avoid_m >= checked.min_sep_no_avoid_m - 1e-6
    assert not checked.nmac_avoid
    # the predictions that justify the choice are reported
    assert checked.predicted_rel_miss_paper < 1.0 < checked.predicted_rel_miss_mirror
    assert checked.turn_direction in (-paper.turn_direction, 0)


def test_checked_keeps_paper_turn_on_a_true_collision():
    """Head-on at CPA 0 (the paper's Fig. 7 case): both profiles turn the same way and avoid the collision."""
    cfg = _encounter(5.0, 25.0, 0.0, 0.0, 0.0, None)
    paper, checked = _fly(cfg, "paper"), _fly(cfg, "checked")
    assert checked.turn_direction == paper.turn_direction != 0
    assert checked.min_sep_avoid_m == pytest.approx(paper.min_sep_avoid_m)
    assert checked.min_sep_no_avoid_m < 5.0 < 100.0 < checked.min_sep_avoid_m


def test_paper_profile_reports_no_prediction():
    r = _fly(_encounter(10.0, 64.0, 20.0, 0.0, 0.0, 0.0), "paper")
    assert r.predicted_rel_miss_paper is None and r.avoidance_declined is False


def test_bad_profile():
    with pytest.raises(InvalidValueError, match="avoidance.profile"):
        AvoidanceConfig(profile="clever")
    with pytest.raises(InvalidValueError, match="avoidance: unknown profile"):
        CampaignConfig(avoidance="clever")


# the issue's example and further induced-NMAC grid points of the paper's turn (paper variant, seed 0)
ISSUE_NAMED = INDUCED + [
    (60.0, 257.0, 20.0, 50.0, 0.0, 0.0),  # the issue's: 822 m without avoidance, 14 m with the paper's turn
    (60.0, 205.0, 20.0, -50.0, 0.0, 180.0),  # 834 m without, 123 m with
    (40.0, 222.0, 20.0, 50.0, 0.0, 0.0),  # 553 m without, 146 m with
]


@pytest.mark.parametrize("geom", ISSUE_NAMED)
def test_bearing_rate_profile_keeps_separation_on_named_geometries(geom):
    """Turning away from the side the bearing drifts to: separation with avoidance >= without."""
    cfg = _encounter(*geom)
    paper = _fly(cfg, "paper")
    assert paper.nmac_avoid and not paper.nmac_no_avoid
    br = _fly(cfg, "bearing_rate")
    assert br.decision == "C" and br.avoidance_started
    assert br.min_sep_avoid_m >= br.min_sep_no_avoid_m
    assert not br.nmac_avoid
    # the rule: away from the drift of the compensated image x (the rate at the decision)
    dx = br.rates_at_decision[0]
    assert abs(dx) > 0.5 and br.turn_direction == (-1 if dx > 0 else 1)
