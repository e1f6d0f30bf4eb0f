"""Perspective-corrected size rates (``DecisionConfig(size_rates='perspective')``) against references
written out here: numpy.polyfit rates of the exact angular extents (angles between pixel rays)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skysentry import InvalidValueError
from skysentry.decide import Decider, DecisionConfig, decide_track
from skysentry.sim.campaign import CampaignConfig

F = 600.0
DT = 0.07
N = 20


def ray_angle(a, b):
    """Angle [rad] between the rays through image points ``a`` and ``b`` ((..., 2) arrays, focal F)."""
    pa = np.concatenate([a, np.full(a.shape[:-1] + (1,), F)], axis=-1)
    pb = np.concatenate([b, np.full(b.shape[:-1] + (1,), F)], axis=-1)
    c = (pa * pb).sum(-1) / (np.linalg.norm(pa, axis=-1) * np.linalg.norm(pb, axis=-1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def drifting_track(w=0.03, az0=0.5, rho=0.01, n=260):
    """A sphere of angular radius ``rho`` at constant range, its line of sight swinging outwards in
    azimuth: pixel width F (tan(az + ρ) − tan(az − ρ)), height 2 ρ F / cos(az)."""
    s = np.arange(n) * DT
    az = az0 + w * s
    x = F * np.tan(az)
    y = np.zeros_like(s)
    sx = F * (np.tan(az + rho) - np.tan(az - rho))
    sy = 2 * rho * F / np.cos(az)
    return s, x, y, sx, sy


def polyfit_rate(t, v, i):
    tt = t[i - N + 1 : i + 1] - t[i]
    return np.polyfit(tt, v[i - N + 1 : i + 1], 2)[1]


def test_decision_size_rates_are_the_rates_of_the_angular_extent():
    s, x, y, sx, sy = drifting_track()
    cfg = DecisionConfig(size_rates="perspective", x_lim_rule="fixed", x_lim=1e6)
    tl = decide_track(s, x, y, sx, sy, config=cfg)
    ax = ray_angle(np.stack([x - sx / 2, y], -1), np.stack([x + sx / 2, y], -1))
    ay = ray_angle(np.stack([x, y - sy / 2], -1), np.stack([x, y + sy / 2], -1))
    for i in range(N + 5, s.size, 37):
        # reference: the fitted pixel size times the fitted rate of log(angular extent)
        want_x = np.polyval(
            np.polyfit(s[i - N + 1 : i + 1] - s[i], sx[i - N + 1 : i + 1], 2), 0.0
        ) * polyfit_rate(s, np.log(ax), i)
        want_y = np.polyval(
            np.polyfit(s[i - N + 1 : i + 1] - s[i], sy[i - N + 1 : i + 1], 2), 0.0
        ) * polyfit_rate(s, np.log(ay), i)
        # (to within 0.5 % of the image rate: the decider's correction is first order in the box size)
        assert abs(tl["dsx_decision"][i] - want_x) < 5e-3 * tl["dsx"][i] + 1e-3
        assert abs(tl["dsy_decision"][i] - want_y) < 5e-3 * tl["dsy"][i] + 1e-3
        # the image rates grow, the corrected ones stay ~0 (the range is constant)
        assert tl["dsx"][i] > 0.1
        assert abs(tl["dsx_decision"][i]) < 0.05 * tl["dsx"][i]
    # the paper's rule reads the drift as closing, the corrected one does not
    assert decide_track(s, x, y, sx, sy, config=dataclasses.replace(cfg, size_rates="image")).first_decision[
        1
    ] == ("collision")
    assert tl.first_decision is None


def test_image_size_rates_are_the_paper_default():
    s, x, y, sx, sy = drifting_track()
    tl = decide_track(s, x, y, sx, sy)
    ok = np.isfinite(tl["dsx"])
    assert DecisionConfig().size_rates == "image"
    np.testing.assert_array_equal(tl["dsx_decision"][ok], tl["dsx"][ok])
    np.testing.assert_array_equal(tl["dsy_decision"][ok], tl["dsy"][ok])


def test_fixed_line_of_sight_decides_the_same():
    # collision course off the image centre: the ray is fixed, both rules decide C at the same sample
    s = np.arange(0.0, 19.7, DT)
    z = 63.0 * (20.0 - s)
    x, y = np.full_like(s, 350.0), np.full_like(s, -140.0)
    a = decide_track(s, x, y, F / z, F / z)
    b = decide_track(s, x, y, F / z, F / z, config=DecisionConfig(size_rates="perspective"))
    assert a.first_decision == b.first_decision
    assert a.first_decision[1] == "collision"


@pytest.mark.parametrize("w", [0.03, -0.03])
def test_min_is_the_smaller_of_image_and_perspective(w):
    s, x, y, sx, sy = drifting_track(w=w, az0=0.9)
    sx = sx * (1 + 0.01 * s)  # and closing a little
    tl = {
        r: decide_track(s, x, y, sx, sy, config=DecisionConfig(size_rates=r))
        for r in ("image", "perspective", "min")
    }
    ok = np.isfinite(tl["image"]["dsx"])
    for k in ("dsx_decision", "dsy_decision"):
        want = np.minimum(tl["image"][k][ok], tl["perspective"][k][ok])
        np.testing.assert_array_equal(tl["min"][k][ok], want)
    # outward drift: the perspective rates are the smaller; inward: the image rates
    smaller = "perspective" if w > 0 else "image"
    np.testing.assert_array_equal(tl["min"]["dsx_decision"][ok], tl[smaller]["dsx_decision"][ok])


def test_streaming_step_reports_the_compared_rates():
    s, x, y, sx, sy = drifting_track(n=60)
    d = Decider(DecisionConfig(size_rates="perspective"))
    steps = [d.step(*v) for v in zip(s, x, y, sx, sy, strict=True)]
    assert steps[0].decision_size_rates is None
    last = steps[-1]
    assert last.rates is not None and last.decision_size_rates is not None
    assert abs(last.decision_size_rates[0]) < 0.05 * last.rates[2]


def test_bad_size_rates():
    with pytest.raises(InvalidValueError, match="size_rates: unknown value"):
        Decider(DecisionConfig(size_rates="plate"))


def test_campaign_variant_perspective_sets_camera_and_decision():
    enc = CampaignConfig(variant="perspective").encounter(
        index=0, r=10.0, vi=64.0, cpa=20.0, beta=0.0, alpha=0.0
    )
    assert enc.camera.compensate_size
    assert enc.decision["size_rates"] == "min"
    for v in ("paper", "size-compensated"):
        e = CampaignConfig(variant=v).encounter(index=0, r=10.0, vi=64.0, cpa=20.0, beta=0.0, alpha=0.0)
        assert e.decision["size_rates"] == "image"
    # an explicit decision setting wins over the variant's
    e = CampaignConfig(variant="paper", decision={"size_rates": "perspective"}).encounter(
        index=0, r=10.0, vi=64.0, cpa=20.0, beta=0.0, alpha=0.0
    )
    assert e.decision["size_rates"] == "perspective"


def test_plot_draws_the_compared_rates(tmp_path):
    from skysentry.decide.plot import plot_timeline

    # a fixed off-axis line of sight: the same decision and title under both, so only the extra curve
    # of the compared rates can make the two figures differ
    s = np.arange(0.0, 19.7, DT)
    z = 63.0 * (20.0 - s)
    x, y = np.full_like(s, 350.0), np.full_like(s, -140.0)
    tls = {
        r: decide_track(s, x, y, F / z, F / z, config=DecisionConfig(size_rates=r)) for r in ("image", "min")
    }
    assert tls["image"].first_decision == tls["min"].first_decision
    for r, tl in tls.items():
        png = tmp_path / f"{r}.png"
        plot_timeline(tl, png)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "image.png").read_bytes() != (tmp_path / "min.png").read_bytes()
