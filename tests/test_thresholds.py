"""Every printed number of Section V (issue 3 item 2) to its printed precision.

References are the paper's printed values; sweeps are re-implemented here with numpy from the
printed formulas, independently of the Rust core.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from skysentry import InvalidValueError
from skysentry.decide import (
    IntruderClass,
    ThresholdInputs,
    cpa_c_eq10,
    cpa_nc_eq12,
    derive_thresholds,
    dv_minus,
    dv_plus,
    focal_length_from_printed,
    m_max_txdel,
    speed_bounds,
    table1_speeds,
    vi0,
    x_lim_eq10,
    x_lim_modified,
)


def trunc(v, d):
    return math.floor(v * 10**d * (1 + 1e-12)) / 10**d


@pytest.fixture(scope="module")
def th():
    return derive_thresholds()


@pytest.fixture(scope="module")
def th766():
    return derive_thresholds(ThresholdInputs(r_max=0.766))


# --- size-speed curves, eq. (4)-(5), written out from the paper --------------------------------


def ref_vi0(r):
    return 8.75e-4 * r**3 - 0.177 * r**2 + 12 * r - 30.7


def ref_dvp(r):
    return 15 if r <= 5 else 15 + 12 * (r - 5) if r <= 13 else 111 if r < 21 else 111 * math.exp(-(r - 21) * 0.05)


def ref_dvm(r):
    return -15 if r <= 7 else -15 - 6 * (r - 7) if r <= 23 else -111 if r < 35 else -111 * math.exp(-(r - 35) * 0.045)


def ref_bounds(r):
    if r < 7:
        return 10.0, 25.0, 40.0
    return ref_vi0(r) + ref_dvm(r), ref_vi0(r), ref_vi0(r) + ref_dvp(r)


@pytest.mark.parametrize("r", [0.5, 3.0, 5.0, 6.0, 7.0, 9.0, 13.0, 17.0, 21.0, 23.0, 30.0, 35.0, 50.0, 80.0])
def test_curves(r):
    assert vi0(r) == pytest.approx(ref_vi0(r), abs=1e-12)
    assert dv_plus(r) == pytest.approx(ref_dvp(r), abs=1e-12)
    assert dv_minus(r) == pytest.approx(ref_dvm(r), abs=1e-12)
    assert speed_bounds(r) == pytest.approx(ref_bounds(r), abs=1e-12)


def test_table1_speed_columns():
    printed = {
        1.2: (17, 20, 23),
        5.0: (10, 25, 40),
        10.0: (37, 64, 127),
        20.0: (52, 145, 256),
        40.0: (133, 222, 265),
        60.0: (205, 241, 257),
    }
    got = table1_speeds()
    assert set(got) == set(printed)
    for r, want in printed.items():
        for g, w in zip(got[r], want, strict=True):
            assert abs(g - w) <= 0.5 + 1e-9, (r, got[r], want)
    # the R = 10 row is the curves at R = 9, not at 10 (39/72/147)
    at10 = table1_speeds((10.0,), size_for={})[10.0]
    assert abs(at10[2] - 127) > 10


# --- Section V step by step ----------------------------------------------------------------


def test_focal_length_follows_from_printed_numbers():
    iv = focal_length_from_printed()
    lo, hi = iv["intersection"]
    assert lo <= 600.0 < hi
    assert hi - lo < 0.1  # nothing else round fits
    assert iv["S_LIM0_UAV"][0] < 600 < iv["S_LIM0_UAV"][1]
    assert iv["S_LIM0_GA"][0] < 600 < iv["S_LIM0_GA"][1]


def test_t_cdec(th):
    # 4 s turn + 20/(23+40) ~ 0.3 s (UAV, R = 1 m) and + 150/(23+72) ~ 1.6 s (GA, R = 7.5 m)
    assert round(th["t_Cdec_UAV"], 1) == 4.3
    assert round(th["t_Cdec_GA"], 1) == 5.6
    assert th["V_i_max_UAV"] == 40.0  # from the "below 7 m: 10-40 m/s" rule
    assert th["R_V0_min_UAV"] == pytest.approx(1 / 63)
    assert th["R_V0_min_GA"] == pytest.approx(7.5 / 95)


def test_s_lim0(th):
    assert trunc(th["S_LIM0_UAV"], 2) == 0.51
    assert trunc(th["S_LIM0_GA"], 2) == 1.51
    assert th["S_LIM0"] == pytest.approx(0.51)


def test_min_sqrt_kfrv0(th):
    # independent sweep: R = 0.5:0.5:80, V_o in {17, 23}, V_i in {min, max}, alpha, beta grids
    best = math.inf
    for r in np.arange(0.5, 80.01, 0.5):
        vmin, _, vmax = ref_bounds(r)
        for vo in (17, 23):
            for vi in (vmin, vmax):
                for a in np.radians(np.arange(-30, 31, 10)):
                    for b in np.radians(np.arange(-90, 91, 10)):
                        vz = vo + vi * math.cos(b) * math.cos(a)
                        if vz > 0:
                            best = min(best, math.sqrt(600 * r / vz))
    assert round(best, 4) == 2.1822
    assert th["min_sqrt_kfRV0"] == pytest.approx(best, rel=1e-12)
    assert (th["min_sqrt_kfRV0_R"], th["min_sqrt_kfRV0_Vo"], th["min_sqrt_kfRV0_Vi"]) == (0.5, 23.0, 40.0)


def test_eq10_coefficients(th):
    assert round(th["coef_1.1129"], 4) == 1.1129
    assert round(th["coef_1.5584"], 4) == 1.5584


def test_kb_range(th):
    # k_b = 1 : 4.064 (printed, truncated): V_o = 20, fastest intruder, alpha = 30, beta = 75 deg
    assert th["k_b_min"] == 1.0
    assert trunc(th["k_b_max"], 3) == 4.064
    vi = max(ref_bounds(r)[2] for r in np.arange(0.5, 80.01, 0.5))
    a, b = math.radians(30), math.radians(75)
    vz = 20 + vi * math.cos(b) * math.cos(a)
    xf, yf = vi * math.sin(b) * math.cos(a) / vz, vi * math.sin(a) / vz
    ref = (1 / math.sqrt(1 + xf**2) / math.sqrt(1 + yf**2)) ** -0.8
    assert th["k_b_max"] == pytest.approx(ref, rel=1e-12)


def test_max_r_reading_of_eq9(th):
    # our reading of the garbled eq. (9), re-implemented: the paper prints 0.766, we get 0.736
    best = -math.inf
    for r in np.arange(0.5, 80.01, 0.5):
        vmin, _, vmax = ref_bounds(r)
        for vo in (17, 23):
            for vi in (vmin, vmax):
                k = 600 * r / (vo + vi)
                tc = math.sqrt(k / 0.51)
                dT = tc**2 / (k + tc)
                t2 = tc + dT
                rr = (-t2 + math.sqrt((t2**2 + t2 * dT) * (1 + 0.07 / dT))) / dT
                best = max(best, rr)
    assert th["max_r_derived"] == pytest.approx(best, rel=1e-12)
    assert th["max_r"] == th["max_r_derived"]


def test_x_lim_original_rule(th766):
    # printed: x_LIM = 53.18 : 63 with CPA_C = 10, k_b = 1 : 4.064 and max r = 0.766.
    # 53.17 with max r = 0.766 exactly (53.18 needs 0.7661: the printed 0.766 is rounded)
    assert abs(th766["x_LIM_orig_min"] - 53.18) < 0.02
    assert round(th766["x_LIM_orig_max"]) == 63
    # the printed form with the printed coefficients
    for kb in (1.0, 2.0, 4.064):
        printed = 10 * ((1.1129 * kb + math.sqrt(0.51 * kb)) / (1.5584 * math.sqrt(kb) - 0.766)) ** 2
        assert x_lim_eq10(10.0, kb, 0.51, 2.1822, 0.766) == pytest.approx(printed, rel=2e-4)


def test_t_xdel(th):
    assert int(th["M_max"]) == 2
    assert th["t_xdel"] == pytest.approx(0.14)
    # independent: fit a quadratic to x = 1/t, N = 20, dt = 0.07, windows ending at t = 4 - m dt
    for m in range(5):
        ti = 4.0 - m * 0.07
        tt = ti + 0.07 * np.arange(19, -1, -1)
        s = -tt
        a2, a1, _ = np.polyfit(s - s[-1], 1 / tt, 2)
        if a1 > 1 / 16:
            break
    assert m == 2
    assert m_max_txdel(4.0, 0.07, 20) == 2


def test_cpa_nc(th):
    assert round(th["coef_0.68286"], 5) == 0.68286
    # printed CPA_NC = 113.7 : 135.1 "considering x_LIM = 53 : 63"
    assert round(cpa_nc_eq12(53.0, 0.51, th["min_sqrt_kfRV0"], 0.14), 1) == 113.7
    assert round(cpa_nc_eq12(63.0, 0.51, th["min_sqrt_kfRV0"], 0.14), 1) == 135.1


def test_modified_rule(th, th766):
    # printed: lower bounds x_LIM = 28 : 56 (CPA_C = 20), CPA_NC = 59 : 119
    assert math.ceil(th["x_LIM_min"]) == 28
    assert math.ceil(th["x_LIM_max"]) == 56
    assert round(th["CPA_NC_min"]) == 59
    assert round(th["CPA_NC_max"]) == 119
    # printed 0.4593; 1/2.1822 = 0.4583 (0.4593 is a typo: with it x_LIM would be 27.54 : 55.61)
    assert round(th["coef_0.4593"], 4) == round(1 / 2.1822, 4)
    assert x_lim_modified(20.0, 1.0, 0.51, 1 / 0.4593) == pytest.approx(20 * (math.sqrt(0.51) + 0.4593) ** 2)
    # printed CPA_C = 5.2 : 8.8 from eq. (10) (max r = 0.766) at the modified x_LIM
    assert round(th766["CPA_C_recomputed_min"], 1) == 5.2
    assert round(th766["CPA_C_recomputed_max"], 1) == 8.8
    assert cpa_c_eq10(th["x_LIM_min"], 1.0, 0.51, th["min_sqrt_kfRV0"], 0.766) == pytest.approx(
        th766["CPA_C_recomputed_min"]
    )


def test_json_roundtrip_and_keys(th):
    d = json.loads(th.to_json())
    for key in ("S_LIM0", "t_Cdec_UAV", "t_Cdec_GA", "x_LIM_min", "CPA_NC_min", "t_xdel", "M_max", "k_b_max"):
        assert key in d["values"]
        assert d["equations"][key]
    back = ThresholdInputs.from_dict(d["inputs"])
    assert back == th.inputs
    assert "S_LIM0" in th.table()


def test_inputs_change_results():
    base = derive_thresholds()
    slower = derive_thresholds(ThresholdInputs(own_speed=(17.0, 20.0)))
    assert slower["t_Cdec_UAV"] > base["t_Cdec_UAV"] - 1e-12
    f800 = derive_thresholds(ThresholdInputs(focal_px=800.0, s_lim0_round=0.0))
    assert f800["S_LIM0_UAV"] == pytest.approx(base["S_LIM0_UAV"] * 800 / 600)
    ga_curve = derive_thresholds(ThresholdInputs(ga=IntruderClass(7.5, None, 150.0)))
    assert ga_curve["V_i_max_GA"] == pytest.approx(ref_bounds(7.5)[2])


@pytest.mark.parametrize(
    ("change", "arg"),
    [
        ({"focal_px": float("nan")}, "focal_px"),
        ({"dt": 0.0}, "dt"),
        ({"horizon": 2}, "horizon"),
        ({"own_speed": (23.0, 17.0)}, "own_speed"),
        ({"size_sweep": (0.0, 0.5, 80.0)}, "size_sweep"),
        ({"uav": IntruderClass(-1.0, None, 20.0)}, "uav.size_min"),
        ({"alpha_grid": (30.0, 10.0, -30.0)}, "alpha_grid"),
        ({"kb_max": -1.0}, "kb_max"),
        # wrong types were an AttributeError ('validate') or a TypeError from len() / iteration
        ({"uav": None}, "uav: expected an IntruderClass, got NoneType"),
        ({"ga": {"size_min": 7.5, "speed_max": 72.0, "separation": 150.0}}, "ga: expected an IntruderClass"),
        ({"own_speed": None}, "own_speed: expected .min, max., got None"),
        ({"own_speed": 5}, "own_speed: expected .min, max., got 5"),
        ({"kb_own_speeds": None}, "kb_own_speeds: expected a tuple"),
        # the core allocates by the horizon: 10**9 aborted the process (SIGABRT), 2**64 an OverflowError
        ({"horizon": 10**9}, "horizon: at most 100000 samples"),
        ({"horizon": 2**64}, "horizon: at most 100000 samples"),
        # finite but extreme: x_LIM of eq. (10) overflowed to inf
        ({"cpa_c": 1e308}, "x_LIM_orig_min = inf is not finite"),
    ],
)
def test_bad_inputs(change, arg):
    with pytest.raises(InvalidValueError, match=arg):
        derive_thresholds(dataclasses.replace(ThresholdInputs(), **change))


def test_bad_inputs_rust_rechecks():
    from skysentry import _core

    with pytest.raises(InvalidValueError, match="focal_px"):
        _core.derive_thresholds(focal_px=-1.0)
    with pytest.raises(InvalidValueError, match="r_max"):
        x_lim_eq10(10.0, 1.0, 0.51, 2.1822, 5.0)


def test_unknown_field():
    with pytest.raises(InvalidValueError, match="bogus"):
        ThresholdInputs.from_dict({"bogus": 1})


@pytest.mark.parametrize(
    ("d", "needle"),
    [
        (None, "ThresholdInputs: expected a mapping of field → value, got NoneType"),
        ([("dt", 0.07)], "expected a mapping"),
        ({1: 2, "a": 1}, "1: unknown ThresholdInputs field"),  # sorting int and str keys was a TypeError
        ({"uav": {"foo": 1}}, "uav: expected the keys separation, size_min, speed_max"),
    ],
)
def test_from_dict_of_a_non_mapping_or_bad_keys(d, needle):
    with pytest.raises(InvalidValueError) as exc:
        ThresholdInputs.from_dict(d)
    assert needle in str(exc.value)


def test_from_dict_leaves_bad_values_to_validate():
    with pytest.raises(InvalidValueError, match="own_speed: expected"):
        derive_thresholds(ThresholdInputs.from_dict({"own_speed": 5}))  # tuple(5) was a TypeError
    with pytest.raises(InvalidValueError, match="uav: expected an IntruderClass, got list"):
        derive_thresholds(ThresholdInputs.from_dict({"uav": [1.0, None, 20.0]}))
    assert derive_thresholds(ThresholdInputs.from_dict(ThresholdInputs().to_dict()))["S_LIM0"] == 0.51
