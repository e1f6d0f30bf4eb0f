"""The `safe` avoidance profile (issue 13: an avoidance that checks itself) on encounters of the Table I
grid, generated from the grid's own parameters: the turn `checked` predicts safer at the decision,
checked 2 s and 3 s into it against its mirror with the range that the turn's own-motion parallax makes
observable
(`skysentry_core::sim::selfcheck`, docs/simulator.md "Profile safe")."""

from __future__ import annotations

import dataclasses
import json
import math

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
        key = (p["R_m"], p["V_i_mps"], p["cpa"], p["beta_h_deg"], p["alpha_v_deg"])
        if key == (r, vi, cpa, beta, alpha) and (tau is None or p["tau_deg"] == tau):
            return EncounterConfig.from_dict(json.loads(p["config_json"]))
    raise AssertionError("not a grid point")


def _fly(cfg, profile):
    return simulate_encounter(dataclasses.replace(cfg, avoidance=AvoidanceConfig(profile=profile)))


# Grid points where the paper's turn towards the intruder induces an NMAC (paper variant, seed 0;
# separations: without avoidance / with the paper's turn), (R, V_i, CPA, beta, alpha, tau). The
# prediction at the decision (`checked`'s, step 1 of the profile) already picks the mirror turn here.
MIRRORED = [
    (10.0, 64.0, 20.0, 0.0, 0.0, 0.0),  # 200 m / 71 m: head-on, passing 200 m to the side
    (20.0, 145.0, 10.0, 0.0, 0.0, 180.0),  # 200 m / 38 m
    (40.0, 133.0, 10.0, 0.0, 0.0, 0.0),  # 400 m / 28 m
    (20.0, 52.0, 20.0, 0.0, 0.0, 180.0),  # 400 m / 68 m
    (40.0, 133.0, 20.0, -25.0, 0.0, 180.0),  # 743 m / 120 m
    (60.0, 257.0, 10.0, -25.0, 0.0, 180.0),  # 551 m / 57 m
    (10.0, 127.0, 20.0, -25.0, 0.0, 180.0),  # 186 m / 76 m: induced by session 5's safe (reversal too late)
    (10.0, 127.0, 20.0, 25.0, 0.0, 0.0),  # its mirror image
]


@pytest.mark.parametrize("geom", MIRRORED)
def test_safe_turns_the_other_way_where_the_paper_induces_an_nmac(geom):
    cfg = _encounter(*geom)
    paper, safe, checked = _fly(cfg, "paper"), _fly(cfg, "safe"), _fly(cfg, "checked")
    assert paper.decision == "C" and paper.nmac_avoid and not paper.nmac_no_avoid  # the paper's failure
    assert safe.decision == "C" and safe.decision_time == paper.decision_time  # same decision
    assert safe.min_sep_no_avoid_m == pytest.approx(paper.min_sep_no_avoid_m)
    # the mirror turn from the decision on, never worse than not avoiding
    assert safe.turn_direction == -paper.turn_direction and not safe.turn_reversed
    assert safe.min_sep_avoid_m >= safe.min_sep_no_avoid_m
    assert not safe.nmac_avoid
    # the turn `checked` chose, kept by the checks (which find no reason to reverse, or do not run
    # because turning away takes the intruder out of the camera's view)
    assert safe.min_sep_avoid_m == pytest.approx(checked.min_sep_avoid_m)


# Grid points where the paper's turn induces an NMAC and the prediction at the decision keeps it (the
# scale ambiguity: some plausible small, slow intruder favours it), so it is the check 2 s into the
# turn, with the range from the turn's parallax, that reverses it (without / paper's turn / safe):
REVERSED = [
    (10.0, 37.0, 20.0, 0.0, 15.0, 180.0),  # 200 m / 116 m / 241 m
    (20.0, 145.0, 10.0, 0.0, 30.0, 0.0),  # 200 m / 92 m / 226 m
    (20.0, 256.0, 10.0, 0.0, -15.0, 0.0),  # 200 m / 45 m / 203 m
    (10.0, 64.0, 20.0, 0.0, 30.0, 180.0),  # 200 m / 103 m / 206 m
]


@pytest.mark.parametrize("geom", REVERSED)
def test_safe_reverses_the_turn_where_the_paper_induces_an_nmac(geom):
    cfg = _encounter(*geom)
    paper, safe, checked = _fly(cfg, "paper"), _fly(cfg, "safe"), _fly(cfg, "checked")
    assert paper.decision == "C" and paper.nmac_avoid and not paper.nmac_no_avoid  # the paper's failure
    assert checked.turn_direction == paper.turn_direction  # the decision's prediction keeps the turn
    assert safe.decision == "C" and safe.decision_time == paper.decision_time
    assert safe.min_sep_avoid_m >= safe.min_sep_no_avoid_m
    assert not safe.nmac_avoid
    # reversed at the first check, because the reversal was predicted to clear the floor
    assert safe.turn_reversed
    assert safe.turn_direction == -paper.turn_direction
    assert 2.0 <= safe.reversal_time - safe.decision_time < 2.0 + 0.071  # first camera sample after 2 s
    assert safe.check_sep_reverse_m > max(safe.check_sep_keep_m, 1.5 * 152.4)
    assert safe.check_size_m > 0 and safe.check_range_m > 0


# Fast intruders that the paper's turn brings into an NMAC and that session 6's `safe` still lost
# (paper variant, seed 0; without / paper's turn / session 6's safe / now): the first check, 2 s into
# the turn, predicts the reversal clear of the NMAC the turn heads for, but below the 229 m floor; the
# floor held it until 3 s, too late. The fitted range is 1.7-2.0 km, beyond the floor's range
# (selfcheck::CHECK_FLOOR_RANGE_M = 1250 m), so the reversal now comes at 2 s.
FAST = [
    (20.0, 256.0, 10.0, -25.0, 30.0, 180.0),  # 188 m / 101 m / 95 m / 172 m
    (20.0, 256.0, 10.0, 0.0, 15.0, 180.0),  # 200 m / 50 m / 121 m / 195 m
    (20.0, 256.0, 10.0, 25.0, 30.0, 0.0),  # 188 m / 101 m / 101 m / 172 m
]


@pytest.mark.parametrize("geom", FAST)
def test_safe_reverses_early_against_a_fast_far_intruder(geom):
    cfg = _encounter(*geom)
    paper, safe = _fly(cfg, "paper"), _fly(cfg, "safe")
    assert paper.decision == "C" and paper.nmac_avoid and not paper.nmac_no_avoid  # the paper's failure
    assert safe.decision_time == paper.decision_time
    assert safe.turn_reversed
    assert 2.0 <= safe.reversal_time - safe.decision_time < 2.0 + 0.071  # the first check
    assert safe.check_range_m > 1250.0  # beyond the floor's range ...
    assert safe.check_sep_reverse_m < 1.5 * 152.4  # ... where the floor would have held it
    assert not safe.nmac_avoid
    # not a dominance: against a 276 m/s closure no turn started at the decision beats flying on
    # (188-200 m), but the early reversal keeps 90 % of it where the paper's turn kept 25-54 %
    assert safe.min_sep_avoid_m > 0.9 * safe.min_sep_no_avoid_m
    assert safe.min_sep_avoid_m > paper.min_sep_avoid_m + 50.0


def test_safe_fits_a_size_the_decision_prior_excludes():
    """R = 60 m, 205 m/s, CPA 20, beta = -50 deg: 834 m without avoidance, 123 m with the paper's turn.

    The decision's size-speed prior admits only W <= 35 m here (the measured size rate makes every
    larger W imply a speed below its size's band); restricted to it, the fit took 35 m and the check
    kept the turn into the NMAC. The lines of sight flown fit a size beyond the prior best."""
    cfg = _encounter(60.0, 205.0, 20.0, -50.0, 0.0, 180.0)
    paper, safe = _fly(cfg, "paper"), _fly(cfg, "safe")
    assert paper.nmac_avoid and not paper.nmac_no_avoid and paper.min_sep_no_avoid_m > 800.0
    assert safe.check_size_m > 70.0  # outside the prior's plausible sizes (R <= 70 m)
    assert safe.turn_reversed and not safe.nmac_avoid and not safe.lowc_avoid
    assert safe.min_sep_avoid_m > 0.95 * safe.min_sep_no_avoid_m


def test_safe_is_the_default_avoidance():
    from skysentry.sim.sample import SampleConfig

    assert AvoidanceConfig().profile == "safe"
    assert EncounterConfig().avoidance.profile == "safe"
    assert CampaignConfig().avoidance == "safe" and SampleConfig().avoidance == "safe"
    # a configuration that names no profile flies safe's manoeuvre, not the paper's
    cfg = dataclasses.replace(_encounter(20.0, 256.0, 10.0, 0.0, 15.0, 180.0), avoidance=AvoidanceConfig())
    default, paper = simulate_encounter(cfg), _fly(cfg, "paper")
    assert default.min_sep_avoid_m == _fly(cfg, "safe").min_sep_avoid_m
    assert default.turn_reversed and not paper.turn_reversed
    assert default.min_sep_avoid_m > paper.min_sep_avoid_m + 50.0


def test_safe_on_the_issues_example():
    """R = 60 m, 257 m/s, CPA 20, beta = 50 deg: 822 m without avoidance, 14 m with the paper's turn."""
    cfg = _encounter(60.0, 257.0, 20.0, 50.0, 0.0, 0.0)
    paper, safe = _fly(cfg, "paper"), _fly(cfg, "safe")
    assert paper.min_sep_avoid_m < 20.0 < 800.0 < paper.min_sep_no_avoid_m
    assert safe.turn_reversed and not safe.nmac_avoid and not safe.lowc_avoid
    # not a dominance here: the reversal 2 s late keeps 97 % of the separation without avoidance
    assert safe.min_sep_avoid_m > 0.95 * safe.min_sep_no_avoid_m


# Crossings where the paper's pass-behind turn is right and the bearing-rate rule (turn away from the
# drift) makes an NMAC of it (paper / bearing_rate: 341 / 72 m and 596 / 103 m): the check keeps
# the paper's turn.
KEPT = [
    (5.0, 25.0, 10.0, -75.0, 15.0, 180.0),
    (10.0, 64.0, 10.0, 75.0, 0.0, 0.0),
]


@pytest.mark.parametrize("geom", KEPT)
def test_safe_keeps_the_paper_turn_where_it_passes_behind(geom):
    cfg = _encounter(*geom)
    paper, safe = _fly(cfg, "paper"), _fly(cfg, "safe")
    assert paper.decision == "C" and not paper.nmac_avoid
    assert not safe.turn_reversed and safe.turn_direction == paper.turn_direction
    assert safe.min_sep_avoid_m == pytest.approx(paper.min_sep_avoid_m)
    # the checks ran and found the reversal worse
    assert safe.check_sep_keep_m is not None and not safe.check_sep_reverse_m > safe.check_sep_keep_m


def test_safe_on_a_true_head_on_collision():
    """CPA 0 head-on (Fig. 7's case): the paper's turn is kept and clears the NMAC cylinder."""
    cfg = _encounter(5.0, 25.0, 0.0, 0.0, 0.0, None)
    paper, safe = _fly(cfg, "paper"), _fly(cfg, "safe")
    assert safe.turn_direction == paper.turn_direction != 0
    assert safe.min_sep_no_avoid_m < 5.0 < 152.4 < safe.min_sep_avoid_m


def test_other_profiles_report_no_check():
    r = _fly(_encounter(10.0, 64.0, 20.0, 0.0, 0.0, 0.0), "paper")
    assert r.turn_reversed is False and r.reversal_time is None and r.check_range_m is None
    assert math.isfinite(r.bearing_at_decision_deg)


def test_bad_profile_names_the_option():
    with pytest.raises(InvalidValueError, match="avoidance.profile.*'safe'"):
        AvoidanceConfig(profile="safest")
    with pytest.raises(InvalidValueError, match="avoidance: unknown profile.*'safe'"):
        CampaignConfig(avoidance="SAFE")


def test_cli_bad_profile_is_one_line(tmp_path, capsys):
    from skysentry.cli import main

    for argv in (
        ["campaign", "table1", "--out", str(tmp_path / "a"), "--avoidance", "safest"],
        ["simulate", "--avoidance", "Safe"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("skysentry: error: argument --avoidance")
        assert "'safe'" in err[0]
    assert not (tmp_path / "a").exists()  # no partial output
