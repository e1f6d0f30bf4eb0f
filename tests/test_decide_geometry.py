"""Eq. (1)-(7) against closed-form 3-D geometry computed here, not by skysentry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysentry import InvalidValueError
from skysentry.decide import (
    cpa_eq3,
    cpa_nc_eq12,
    eq2_params,
    k_b_eq7,
    k_eq6,
    m_max_txdel,
    pinhole_eq1,
    r_eq9,
    r_v0_eq6,
    speed_bounds,
    time_to_collision,
    vi0,
    x_lim_modified,
)

F = 600.0


def straight_line(xa, ya, v, r, t):
    """Closed-form intruder state at time-to-collision t: miss vector (xa, ya, 0) at Z = 0, relative
    velocity v = (vx, vy, vz) with vz < 0. Returns x, y, S and their real-time derivatives by the
    quotient rule (d/ds = -d/dt)."""
    vx, vy, vz = v
    X, Y, Z = xa - vx * t, ya - vy * t, -vz * t
    dX, dY, dZ = vx, vy, vz  # d/ds of the relative position
    x, y, S = F * X / Z, F * Y / Z, F * r / Z
    dx = F * (dX * Z - X * dZ) / Z**2
    dy = F * (dY * Z - Y * dZ) / Z**2
    dS = -F * r * dZ / Z**2
    return x, y, S, dx, dy, dS


@pytest.mark.parametrize(("cpa", "r", "vx", "vz"), [(0.0, 1.0, 0.0, -63.0), (3.0, 2.0, 10.0, -40.0), (200.0, 1.2, -5.0, -25.0)])
@pytest.mark.parametrize("t", [0.5, 4.3, 10.0])
def test_eq2_matches_closed_form(cpa, r, vx, vz, t):
    x, _, S, dx, _, dS = straight_line(cpa * r, 0.0, (vx, 0.0, vz), r, t)
    got = eq2_params(F, r, vx, vz, cpa, t)
    assert got == pytest.approx((x, S, dx, dS), rel=1e-12, abs=1e-12)
    if dS != 0:
        assert cpa_eq3(got[2], got[3]) == pytest.approx(cpa, rel=1e-12, abs=1e-12)
        assert time_to_collision(got[1], got[3]) == pytest.approx(t, rel=1e-12)


def test_eq1_pinhole():
    assert pinhole_eq1(F, (2.0, -1.0, 100.0), (3.0, 1.5)) == pytest.approx((12.0, -6.0, 18.0, 9.0))
    with pytest.raises(InvalidValueError, match="Z"):
        pinhole_eq1(F, (0.0, 0.0, 0.0), (1.0, 1.0))


def test_eq6_and_eq7():
    a, b = math.radians(20.0), math.radians(50.0)
    vz = 20.0 + 100.0 * math.cos(b) * math.cos(a)
    assert k_eq6(20.0, 100.0, a, b) == pytest.approx(120.0 / vz)
    assert r_v0_eq6(6.0, 20.0, 100.0) == pytest.approx(0.05)
    x, y = 300.0, -200.0
    c = F / math.hypot(F, x) * F / math.hypot(F, y)
    assert k_b_eq7(F, x, y) == pytest.approx(c**-0.8)
    assert k_b_eq7(F, x, y, 1.0) == pytest.approx(1.0 / c)
    assert k_b_eq7(F, 0.0, 0.0) == 1.0


def test_kb_is_a_lower_bound_of_k_for_moderate_angles():
    # collision course: the line of sight is along the relative velocity (Fig. 3 convention)
    rng = np.random.default_rng(3)
    for _ in range(200):
        vo, vi = rng.uniform(17, 23), rng.uniform(10, 150)
        a, b = math.radians(rng.uniform(-30, 30)), math.radians(rng.uniform(-60, 60))
        vz = vo + vi * math.cos(b) * math.cos(a)
        x = F * vi * math.sin(b) * math.cos(a) / vz
        y = F * vi * math.sin(a) / vz
        assert k_b_eq7(F, x, y) <= k_eq6(vo, vi, a, b) + 1e-12


@pytest.mark.parametrize(
    ("fn", "args", "arg"),
    [
        (eq2_params, (F, 1.0, 0.0, 5.0, 0.0, 1.0), "V_z"),
        (eq2_params, (F, -1.0, 0.0, -5.0, 0.0, 1.0), "R"),
        (eq2_params, (float("nan"), 1.0, 0.0, -5.0, 0.0, 1.0), "focal_px"),
        (cpa_eq3, (1.0, 0.0), "dS"),
        (time_to_collision, (1.0, -1.0), "dS"),
        (k_b_eq7, (F, float("inf"), 0.0), "x"),
        # finite but extreme inputs overflowed to a silent inf or NaN result
        (speed_bounds, (1e308,), r"speed_bounds: the result \(nan, nan, nan\) is not finite at r=1e\+308"),
        (vi0, (1e308,), "vi0: the result nan is not finite"),
        (pinhole_eq1, (1e308, (1e308, 1e308, 1e-308), (1.0, 1.0)), "pinhole_eq1: the result .* focal_px=1e"),
        (cpa_eq3, (1e308, 1e-308), "cpa_eq3: the result inf is not finite at dx=1e\\+308, ds=1e-308"),
        (time_to_collision, (1e308, 1e-308), "time_to_collision: the result inf"),
        (k_b_eq7, (F, 1e308, 1e308), "k_b_eq7: the result inf .* x=1e\\+308"),
        (k_b_eq7, (5e-324, 1.0, 1.0), "k_b_eq7: the result inf .* focal_px=5e-324"),
        (r_eq9, (1e308, 1e-308, 1e-308), "r_eq9: the result nan"),
        (x_lim_modified, (20.0, 1e-320, 0.51, 1e-320), "x_lim_modified: the result inf"),
        (cpa_nc_eq12, (1e308, 1e308, 1e-308, 1e308), "cpa_nc_eq12: the result inf"),
        # arguments the core could not convert: a TypeError, a ValueError, an OverflowError
        (pinhole_eq1, (F, None, (1.0, 1.0)), "pinhole_eq1: .*arguments: focal_px, xyz, size"),
        (pinhole_eq1, (F, (1.0, 1.0), (1.0, 1.0)), "pinhole_eq1: expected tuple of length 3"),
        (m_max_txdel, (4.0, 0.07, -1), "horizon"),
        (m_max_txdel, (4.0, 0.07, 20, -1), "m_max_txdel: .*max_steps"),
        (m_max_txdel, (4.0, 0.07, 10**9), "horizon: at most 100000"),  # aborted the process (SIGABRT)
    ],
)
def test_bad_inputs(fn, args, arg):
    with pytest.raises(InvalidValueError, match=arg):
        fn(*args)
