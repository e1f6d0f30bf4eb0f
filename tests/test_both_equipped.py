"""Two equipped aircraft (--both-equipped): head-on encounters never converge under the right-of-way rule
(each turns away from the side the other drifts to; right on a head-on collision course), and the
single-equipped simulation is unchanged."""

from __future__ import annotations

import pytest

from skysentry.cli import main
from skysentry.errors import InvalidValueError
from skysentry.sim.campaign import CampaignConfig
from skysentry.sim.core import EncounterConfig, simulate_encounter
from skysentry.sim.safety import NMAC_H_M

HEAD_ON = [
    (r, v, cpa, tau)
    for r, v in ((5.0, 25.0), (10.0, 64.0))
    for cpa in (0.0, 2.0, 5.0)
    for tau in (0.0, 90.0, 180.0)
]


@pytest.mark.parametrize("r,v,cpa,tau", HEAD_ON)
def test_head_on_both_turn_right_and_never_converge(r, v, cpa, tau):
    base = dict(intruder_size=r, intruder_speed=v, cpa=cpa, tau_deg=tau, beta_h_deg=0.0, alpha_v_deg=0.0)
    one = simulate_encounter(EncounterConfig(**base))
    both = simulate_encounter(EncounterConfig(**base, both_equipped=True))
    # both decided C and both manoeuvred in the same rotational sense (head-on: each away from the other)
    assert both.decision == "C" and both.intruder_decision == "C"
    assert both.intruder_avoidance_time is not None
    assert both.turn_direction == both.intruder_turn_direction != 0
    if cpa == 0.0:
        assert both.turn_direction == 1  # head-on collision course: both turn right (ICAO Annex 2)
    # the two manoeuvres add up: never closer than with one equipped aircraft, and clear of the NMAC cylinder
    assert both.min_sep_avoid_m >= one.min_sep_avoid_m
    assert both.min_sep_avoid_m > NMAC_H_M
    # "without avoidance" means neither manoeuvres: the same straight-line geometry as single-equipped
    assert both.min_sep_no_avoid_m == pytest.approx(one.min_sep_no_avoid_m, abs=1.0)


def test_single_equipped_unchanged():
    base = dict(intruder_size=10.0, intruder_speed=64.0, cpa=2.0, tau_deg=180.0)
    a = simulate_encounter(EncounterConfig(**base))
    assert a.intruder_decision == "" and a.intruder_avoidance_time is None
    assert a.turn_direction == -1  # the paper's rule: towards the side the intruder is seen on


def test_campaign_option_and_bad_value(tmp_path):
    cfg = CampaignConfig(both_equipped=True)
    enc = cfg.encounter(index=0, r=5.0, vi=25.0, cpa=0.0, beta=0.0, alpha=0.0)
    assert enc.both_equipped is True
    with pytest.raises(InvalidValueError, match="both_equipped"):
        CampaignConfig(both_equipped="yes")  # type: ignore[arg-type]
    assert main(["simulate", "--cpa", "0", "--speed", "25", "--intruder-size", "5", "--both-equipped"]) == 0
