"""Decision logic on closed-form straight-line encounters (eq. (1)-(2) geometry written out here)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skysentry import DtypeError, InvalidValueError, ShapeError
from skysentry.decide import Decider, DecisionConfig, decide_track, derive_thresholds

F = 600.0
DT = 0.07


def encounter(cpa, r=1.0, v=63.0, t_end=20.0, ry=None, vx=0.0):
    """Head-on straight-line encounter: miss distance X_a = CPA R at Z = 0, closing speed v."""
    s = np.arange(0.0, t_end - 0.25, DT)
    ttc = t_end - s
    z = v * ttc
    x = F * (cpa * r - vx * ttc) / z
    sx = F * r / z
    sy = F * (r if ry is None else ry) / z
    return s, ttc, x, np.zeros_like(s), sx, sy


def test_collision_for_cpa0_at_expected_time():
    s, ttc, x, y, sx, sy = encounter(0.0)
    tl = decide_track(s, x, y, sx, sy)
    t, state = tl.first_decision
    assert state == "collision"
    # eq. (8): dS/dt = f R/(V t^2) reaches S_LIM0 = 0.51 at t_TC = sqrt(f R/(V S_LIM0)) = 4.32 s;
    # the fitted rate lags by about t_xdel = 0.14 s
    t_cdec = math.sqrt(F * 1.0 / (63.0 * 0.51))
    ttc_dec = 20.0 - t
    assert t_cdec - 0.25 < ttc_dec <= t_cdec + DT
    assert ttc_dec > 4.0  # still time for the 4 s avoidance turn
    i = int(np.argmin(np.abs(tl["t"] - t)))
    assert tl["t_tc"][i] == pytest.approx(ttc_dec, rel=0.05)
    assert abs(tl["cpa_x"][i]) < 1e-6


def test_non_collision_for_cpa200_at_expected_time():
    s, ttc, x, y, sx, sy = encounter(200.0)
    tl = decide_track(s, x, y, sx, sy)
    t, state = tl.first_decision
    assert state == "non-collision"
    # eq. (8): dx/dt = f R CPA/(V t^2) reaches x_LIM ~ 28 (printed modified rule, k_b ~ 1) at
    # t_NCdec = sqrt(f R CPA/(V x_LIM)) = 8.3 s
    t_ncdec = math.sqrt(F * 200.0 / (63.0 * 27.54))
    assert t_ncdec - 0.3 < 20.0 - t <= t_ncdec + DT
    # never decided collision afterwards as first decision
    assert tl.first_decision[1] == "non-collision"
    i = int(np.argmin(np.abs(tl["t"] - t)))
    assert tl["cpa_x"][i] == pytest.approx(200.0, rel=0.05)


@pytest.mark.parametrize("cpa", [0.0, 2.0, 4.0])
def test_guaranteed_collision_below_cpa_c(cpa):
    # the modified rule guarantees C for CPA < 5 (Section V) - for head-on UAVs of every size
    for r, v in ((1.0, 63.0), (5.0, 60.0), (20.0, 150.0)):
        s, _, x, y, sx, sy = encounter(cpa, r=r, v=v)
        assert decide_track(s, x, y, sx, sy).first_decision[1] == "collision"


def test_guaranteed_non_collision_above_cpa_nc():
    s, _, x, y, sx, sy = encounter(150.0, r=5.0, v=60.0)
    assert decide_track(s, x, y, sx, sy).first_decision[1] == "non-collision"


def test_all_thresholds_violated_is_non_collision():
    # Section VII raid 1: dx, dSx and dSy all beyond the limits at the first rates -> NC
    s = np.arange(0.0, 2.0, DT)
    x = 100.0 * s
    sx = 2.0 + 3.0 * s
    tl = decide_track(s, x, 0 * s, sx, sx)
    assert tl.first_decision == (pytest.approx(s[19]), "non-collision")


def test_size_rule_either_or_both():
    # tiny vertical extent: dS_y/dt stays below S_LIM
    s, _, x, y, sx, sy = encounter(0.0, r=1.0, ry=0.01, t_end=6.0)
    either = decide_track(s, x, y, sx, sy)
    both = decide_track(s, x, y, sx, sy, config=DecisionConfig(size_rule="both"))
    assert either.first_decision[1] == "collision"
    assert both.first_decision is None


def test_latching_and_state_column():
    s, _, x, y, sx, sy = encounter(0.0)
    tl = decide_track(s, x, y, sx, sy)
    codes = tl["state"]
    assert (codes[:19] == 0).all()
    first = int(np.argmax(codes != 0))
    assert tl["t"][first] == pytest.approx(tl.first_decision[0])
    assert np.isnan(tl["dx"][:19]).all() and np.isfinite(tl["dx"][19:]).all()


def test_streaming_equals_batch():
    s, _, x, y, sx, sy = encounter(30.0)
    tl = decide_track(s, x, y, sx, sy)
    d = Decider()
    steps = [d.step(*row) for row in zip(s, x, y, sx, sy, strict=True)]
    assert steps[-1].first_decision == tl.first_decision
    assert [st.state for st in steps] == tl.state_names
    np.testing.assert_allclose([np.nan if st.rates is None else st.rates[0] for st in steps], tl["dx"])
    d.reset()
    assert d.first_decision is None


def test_kb_scales_limits():
    d = Decider()
    kb = d.k_b(600.0, 0.0)
    assert kb == pytest.approx((1 / math.sqrt(2)) ** -0.8)
    assert d.s_lim(kb) == pytest.approx(0.51 * kb)
    # modified rule x_LIM = CPA_C (sqrt(k_b S_LIM0) + 1/(sqrt(k_b) 2.1822))^2
    assert d.x_lim(kb) == pytest.approx(20 * (math.sqrt(0.51 * kb) + 1 / (math.sqrt(kb) * 2.1822)) ** 2, rel=1e-4)


def test_config_from_thresholds_and_json():
    th = derive_thresholds()
    cfg = DecisionConfig.from_thresholds(th)
    assert cfg.cpa_c == 20.0 and cfg.s_lim0 == pytest.approx(0.51)
    orig = DecisionConfig.from_thresholds(th, rule="original")
    assert orig.r_max == pytest.approx(th["max_r"]) and orig.cpa_c == 10.0
    assert Decider(orig).x_lim(1.0) == pytest.approx(th["x_LIM_orig_min"])
    back = DecisionConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg


def test_gap_resets():
    s, _, x, y, sx, sy = encounter(0.0)
    keep = np.ones(s.size, bool)
    keep[100:110] = False  # 0.7 s outage
    tl = decide_track(s[keep], x[keep], y[keep], sx[keep], sy[keep], config=DecisionConfig(max_gap=0.5))
    assert np.isnan(tl["dx"][100:119]).all()
    assert np.isfinite(tl["dx"][119])


# --- bad input, one test each ---------------------------------------------------------------


def test_bad_nan():
    s, _, x, y, sx, sy = encounter(0.0)
    x[5] = np.nan
    with pytest.raises(InvalidValueError, match="x: must be finite.*index 5"):
        decide_track(s, x, y, sx, sy)


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_bad_sizes(bad):
    s, _, x, y, sx, sy = encounter(0.0)
    sy[7] = bad
    with pytest.raises(InvalidValueError, match="sy: image sizes must be > 0"):
        decide_track(s, x, y, sx, sy)


def test_bad_time_not_increasing():
    s, _, x, y, sx, sy = encounter(0.0)
    s[10] = s[9]
    with pytest.raises(InvalidValueError, match="t: time must be strictly increasing.*index 10"):
        decide_track(s, x, y, sx, sy)


def test_bad_horizon():
    s, _, x, y, sx, sy = encounter(0.0)
    with pytest.raises(InvalidValueError, match="horizon"):
        decide_track(s, x, y, sx, sy, config=DecisionConfig(horizon=2))


def test_bad_horizon_longer_than_track():
    s, _, x, y, sx, sy = encounter(0.0)
    with pytest.raises(InvalidValueError, match="horizon: N = 20 is longer than the track"):
        decide_track(s[:10], x[:10], y[:10], sx[:10], sy[:10])


@pytest.mark.parametrize(("field", "value"), [("size_rule", "any"), ("x_lim_rule", "heuristic")])
def test_bad_option(field, value):
    with pytest.raises(InvalidValueError, match=f"{field}: unknown value"):
        Decider(dataclasses.replace(DecisionConfig(), **{field: value}))


def test_bad_missing_rule_parameter():
    with pytest.raises(InvalidValueError, match="r_max"):
        Decider(DecisionConfig(x_lim_rule="original"))
    with pytest.raises(InvalidValueError, match="x_lim"):
        Decider(DecisionConfig(x_lim_rule="fixed"))


def test_bad_shapes_and_dtypes():
    s, _, x, y, sx, sy = encounter(0.0)
    with pytest.raises(ShapeError, match="sx"):
        decide_track(s, x, y, sx[:-1], sy)
    with pytest.raises(ShapeError, match="x"):
        decide_track(s, np.stack([x, x]), y, sx, sy)
    with pytest.raises(DtypeError, match="y"):
        decide_track(s, x, np.array(["a"] * s.size), sx, sy)


def test_native_decider_rechecks():
    from skysentry import _core

    d = _core.Decider()
    d.step(0.0, 0.0, 0.0, 1.0, 1.0)
    with pytest.raises(InvalidValueError, match="t"):
        d.step(0.0, 0.0, 0.0, 1.0, 1.0)
    with pytest.raises(InvalidValueError, match="sx"):
        d.step(1.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(InvalidValueError, match="size_rule"):
        _core.Decider(size_rule="x")
    with pytest.raises(InvalidValueError, match="sample 1"):
        _core.Decider().run(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2), np.ones(2), np.ones(2))
    with pytest.raises(DtypeError, match="t"):
        _core.Decider().run(np.array([0, 1]), np.zeros(2), np.zeros(2), np.ones(2), np.ones(2))


# --- properties ---------------------------------------------------------------------------

encounters = st.tuples(st.floats(0.0, 300.0), st.floats(0.5, 40.0), st.floats(30.0, 300.0))


@settings(max_examples=30, deadline=None)
@given(encounters, st.floats(-1e4, 1e4))
def test_decisions_do_not_depend_on_the_time_origin(enc, shift):
    cpa, r, v = enc
    s, _, x, y, sx, sy = encounter(cpa, r=r, v=v)
    a = decide_track(s, x, y, sx, sy)
    b = decide_track(s + shift, x, y, sx, sy)
    # equal up to decisions exactly at a limit (float round-off of the shifted stamps)
    assert (a["state"] != b["state"]).sum() <= 1
    if a.first_decision is not None and b.first_decision is not None:
        assert a.first_decision[1] == b.first_decision[1]
        assert b.first_decision[0] - shift == pytest.approx(a.first_decision[0], abs=DT + 1e-6)


@settings(max_examples=30, deadline=None)
@given(encounters)
def test_decisions_are_mirror_symmetric(enc):
    cpa, r, v = enc
    s, _, x, y, sx, sy = encounter(cpa, r=r, v=v)
    a = decide_track(s, x, y, sx, sy)
    b = decide_track(s, -x, y, sx, sy)  # intruder passing on the other side
    c = decide_track(s, y, x, sx, sy)  # the miss in the vertical instead of the horizontal
    assert a.state_names == b.state_names == c.state_names


def test_from_dict_of_a_non_mapping_or_int_keys():
    """None was a TypeError ('NoneType' object is not iterable), int and str keys one from sorting them."""
    for d in (None, [("horizon", 20)]):
        with pytest.raises(InvalidValueError, match="DecisionConfig: expected a mapping"):
            DecisionConfig.from_dict(d)
    with pytest.raises(InvalidValueError, match="1: unknown DecisionConfig field"):
        DecisionConfig.from_dict({1: 2, "a": 3})


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: Decider().x_lim(1e308), r"k_b: x_LIM\(1e\+308\) = inf is not finite"),
        (lambda: Decider().x_lim(5e-324), r"k_b: x_LIM\(5e-324\) = inf"),
        (lambda: Decider(DecisionConfig(s_lim0=1e308, x_lim_rule="fixed", x_lim=30.0)).s_lim(10.0), r"k_b: S_LIM\(10.0\) = inf"),
        # (with the modified rule x_LIM(1) of s_lim0=1e308 is already inf: refused by Decider() itself)
        (lambda: Decider(DecisionConfig(s_lim0=1e308)), r"config: x_LIM\(k_b = 1\) = inf is not finite"),
        (lambda: Decider(DecisionConfig(kb_exponent=2.0)).k_b(0.0, 1e308), r"x, y: k_b\(0.0, 1e\+308\)"),
    ],
)
def test_limits_that_overflow_are_refused(call, needle):
    """Finite but extreme arguments overflowed to a silent inf."""
    with pytest.raises(InvalidValueError, match=needle):
        call()
    assert math.isfinite(Decider().x_lim(1.0))


@pytest.mark.parametrize(
    ("t", "x", "needle"),
    [
        (np.arange(30.0) * 1e-300, np.zeros(30), "t: the rate fit of the 20 samples at t = 0.0 … 1.9e-299"),
        (1e300 + np.arange(30.0) * 1e290, np.zeros(30), "t: the rate fit .* too close together or too large"),
        (np.arange(30.0), 1e308 * (-1.0) ** np.arange(30), "x: the rate fit of the 20 samples at index 0–19"),
    ],
)
def test_track_whose_rate_fit_fails_is_refused(t, x, needle):
    """Time stamps 1e-300 apart made the fit singular: every rate NaN and the track silently undecided."""
    with pytest.raises(InvalidValueError, match=needle):
        decide_track(t, x, np.zeros(30), 1.0 + t, 1.0 + t)


def test_rates_undefined_after_a_gap_are_not_a_failed_fit():
    t = np.array([0.0, 1.0, 2.0, 100.0, 101.0])
    tl = decide_track(t, 0 * t, 0 * t, 1 + t, 1 + t, config=DecisionConfig(horizon=3, max_gap=5.0))
    assert np.isnan(tl["dsx"][3:]).all() and tl["dsx"][2] == pytest.approx(1.0)
    tl = decide_track(1e-20 * np.arange(30.0), np.zeros(30), np.zeros(30), 1 + np.arange(30.0), np.ones(30))
    assert np.isfinite(tl["dsx"][19:]).all()
