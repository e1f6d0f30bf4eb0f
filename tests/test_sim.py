"""Simulator tests: closed-form CPA, camera projection, trim and the Fig. 7 turn, avoidance, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skysentry import _core
from skysentry.errors import InvalidValueError, StateError
from skysentry.sim import (
    AvoidanceConfig,
    CameraConfig,
    EncounterConfig,
    Simulation,
    level_turn,
    simulate_encounter,
)


def _result(**kw):
    return simulate_encounter(EncounterConfig(**kw))


@settings(max_examples=15, deadline=None)
@given(
    beta=st.floats(-75, 75),
    alpha=st.floats(-30, 30),
    tau=st.sampled_from([0.0, 90.0, 180.0, -90.0]),
    cpa=st.floats(0, 120),
    vi=st.floats(10, 250),
)
def test_closed_form_cpa_matches_brute_force(beta, alpha, tau, cpa, vi):
    cfg = EncounterConfig(intruder_size=5.0, intruder_speed=vi, cpa=cpa, beta_h_deg=beta, alpha_v_deg=alpha,
                          tau_deg=tau, t_before=10.0, t_after=2.0, record=True,
                          avoidance=AvoidanceConfig(enabled=False))
    sim = Simulation(cfg)
    s = sim.next_sample()
    intr0 = np.array(s["intruder_pos"])
    # straight lines from the Section IV construction (independent numpy geometry)
    b, a = math.radians(beta), math.radians(alpha)
    u = np.array([math.cos(a) * math.cos(b), math.cos(a) * math.sin(b), -math.sin(a)])
    v_i = -vi * u
    v_o = np.array([20.0, 0.0, 0.0])
    miss = 5.0 * cpa * np.array([0.0, math.cos(math.radians(tau)), math.sin(math.radians(tau))])
    p_i0 = np.array([200.0, 0.0, -300.0]) + miss - 10.0 * v_i
    t = s["t"]
    assert np.allclose(intr0, p_i0 + v_i * t, atol=1e-6)
    # brute force sampled minimum of |r(t)|
    ts = np.linspace(0, 20, 200001)
    rel = (p_i0 - np.array([0.0, 0.0, -300.0]))[None, :] + (v_i - v_o)[None, :] * ts[:, None]
    d = np.linalg.norm(rel, axis=1)
    r = simulate_encounter(EncounterConfig(**{**cfg.__dict__, "record": False}))
    assert r.cpa_true_m == pytest.approx(d.min(), abs=1e-2 + 1e-3 * d.min())
    assert r.t_cpa == pytest.approx(ts[d.argmin()], abs=2e-4 + 1e-3 * abs(r.t_cpa))
    assert r.miss_distance_m == pytest.approx(5.0 * cpa)
    assert r.cpa_true_m <= r.miss_distance_m + 1e-9


def test_camera_matches_hand_worked_pinhole():
    cfg = EncounterConfig(intruder_size=10.0, intruder_speed=50.0, cpa=20.0, beta_h_deg=25.0, alpha_v_deg=15.0,
                          tau_deg=90.0, camera=CameraConfig(pixelization="none"))
    sim = Simulation(cfg)
    checked = 0
    while (s := sim.next_sample()) is not None and checked < 50:
        rel = np.array(s["intruder_pos"]) - np.array(s["own_pos"])
        # reference camera: X east (right), Y down, Z north (forward); x = f X / Z (eq. 1)
        x, y = 600.0 * rel[1] / rel[0], 600.0 * rel[2] / rel[0]
        assert s["ideal"][0] == pytest.approx(x, rel=1e-9, abs=1e-9)
        assert s["ideal"][1] == pytest.approx(y, rel=1e-9, abs=1e-9)
        # size of the projected vertex set is of the order f R / Z
        assert 0.2 * 600 * 10 / rel[0] < s["ideal"][2] < 1.5 * 600 * 10 / rel[0]
        sim.feed(s["ideal"])
        checked += 1
    assert checked == 50


def test_trim_flies_straight_and_level():
    r = simulate_encounter(EncounterConfig(intruder_size=1.2, cpa=120.0, beta_h_deg=50.0, record=True,
                                           avoidance=AvoidanceConfig(enabled=False)))
    tr = r.trajectory
    t, own = tr["t"], tr["own"]
    if r.avoidance_started:
        k = int(r.avoidance_time / 0.01)
        t, own = t[:k], own[:k]
    assert np.allclose(own[:, 0], 20.0 * t, atol=1e-3)
    assert np.allclose(own[:, 1], 0.0, atol=1e-3)
    assert np.allclose(own[:, 2], -300.0, atol=1e-3)


@pytest.mark.parametrize("va", [17.0, 20.0, 23.0])
def test_fig7_ninety_degree_turn_about_four_seconds(va):
    out = level_turn(va, 90.0)
    assert 2.5 < out["time_s"] < 5.0
    assert out["altitude_loss_m"] < 5.0
    path = out["path"]
    course = np.degrees(np.arctan2(np.diff(path[:, 2]), np.diff(path[:, 1])))
    assert abs(course[-1] - 90.0) < 3.0  # settled on the new course


def test_avoidance_increases_separation_head_on():
    r = _result(intruder_size=1.2, intruder_speed=20.0, cpa=0.0)
    assert r.decision == "C" and r.avoidance_started
    assert r.min_sep_no_avoid_m < 1.0 and r.nmac_no_avoid
    assert r.min_sep_avoid_m > 20.0 > r.min_sep_no_avoid_m
    off = _result(intruder_size=1.2, intruder_speed=20.0, cpa=0.0, avoidance=AvoidanceConfig(enabled=False))
    assert off.min_sep_avoid_m == pytest.approx(off.min_sep_no_avoid_m)


def test_stepwise_with_external_measurements():
    cfg = EncounterConfig(intruder_size=5.0, intruder_speed=25.0, cpa=0.0, seed=3)
    one = simulate_encounter(cfg)
    sim = Simulation(cfg)
    while (s := sim.next_sample()) is not None:
        sim.feed(s["ideal"])
    assert sim.result().decision == one.decision
    assert sim.result().decision_time == one.decision_time
    # a perception that never sees the intruder never decides
    blind = Simulation(cfg)
    while blind.next_sample() is not None:
        blind.feed(None)
    assert blind.result().decision == "undecided"
    with pytest.raises(StateError):
        blind.feed(None)


@pytest.mark.parametrize(
    "kw",
    [
        {"intruder_size": -1.0},
        {"intruder_speed": 0.0},
        {"own_speed": float("nan")},
        {"cpa": -5.0},
        {"beta_h_deg": 95.0},
        {"turbulence": "storm"},
        {"intruder_shape": "blimp"},
    ],
)
def test_bad_encounter_config(kw):
    with pytest.raises(InvalidValueError):
        EncounterConfig(**kw)


def test_unknown_parameters_rejected():
    with pytest.raises(InvalidValueError, match="bogus"):
        EncounterConfig.from_dict({"bogus": 1})
    with pytest.raises(InvalidValueError, match="horizonn"):
        simulate_encounter(EncounterConfig(decision={"horizonn": 10}))
    with pytest.raises(InvalidValueError, match="own_speed"):
        simulate_encounter(EncounterConfig(own_speed=5.0))  # below stall: no trim
    with pytest.raises(InvalidValueError):
        _core.simulate_encounter_json(json.dumps({"cpa": "zero"}))


def test_compensate_refuses_a_centroid_it_cannot_compensate():
    """A NaN centroid was compensated into (nan, nan), 1e308 into (inf, inf); 'a' was a ValueError."""
    sim = Simulation(EncounterConfig(cpa=0.0))
    sim.next_sample()
    for x, needle in ((float("nan"), "raw_x: must be finite"), (math.inf, "raw_x: must be finite"), ("a", "raw_x: must be a number")):
        with pytest.raises(InvalidValueError, match=needle):
            sim.compensate(x, 2.0)
    with pytest.raises(InvalidValueError, match="raw_y: must be finite"):
        sim.compensate(2.0, float("nan"))
    with pytest.raises(InvalidValueError, match=r"raw_x, raw_y: the compensated centroid .* is not finite"):
        sim.compensate(1e308, 1e308)
    assert all(math.isfinite(v) for v in sim.compensate(np.float32(10.0), 2))
