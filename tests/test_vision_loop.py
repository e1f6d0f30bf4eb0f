"""Vision in the loop (issue 6, items 1 and 4): the whole chain on rendered frames.

Every camera sample of the simulator is rendered (skysentry.scenes), detected (skysentry.detect),
measured (skysentry.imageparams) and fed to the simulator's decision and avoidance. References are
independent of the chain: the renderer's own ground truth (silhouette centroid and vertex-set box),
the simulator's geometric projection (Rust, its own camera and ego-motion code), the NMAC cylinder and
the paper's printed thresholds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from skysentry.errors import InvalidValueError
from skysentry.scenes import CameraConfig as SceneCamera
from skysentry.scenes import CloudConfig, Renderer, SceneConfig, head_on_attitude
from skysentry.sim import AvoidanceConfig, EncounterConfig
from skysentry.sim.vision import (
    VisionConfig,
    decision_thresholds,
    ned_to_camera,
    render_radiance,
    run_encounter,
    run_vision_encounter,
    scaled_aircraft,
    vision_encounter_config,
)

NMAC_H, NMAC_V = 152.4, 30.48  # 500 ft, 100 ft

HEAD_ON = dict(intruder_size=10.0, intruder_speed=64.0, cpa=0.0, t_before=30.0, t_after=3.0, seed=1)
# crossing from the right, passing 1.2 km to the left (CPA = 120 intruder sizes): seed 001's NC regime
CROSSING = dict(intruder_size=10.0, intruder_speed=64.0, cpa=120.0, beta_h_deg=25.0, tau_deg=180.0,
                t_before=30.0, t_after=3.0, seed=1)  # fmt: skip


@pytest.fixture(scope="module")
def head_on_run():
    return run_vision_encounter(EncounterConfig(**HEAD_ON), VisionConfig(), record=True)


@pytest.fixture(scope="module")
def crossing_run():
    return run_vision_encounter(EncounterConfig(**CROSSING), VisionConfig(), record=True)


@pytest.fixture(scope="module")
def straight_run():
    """Head-on without avoidance from 1.2 km to 46 m, small frames: the image-parameter checks."""
    enc = EncounterConfig(**{**HEAD_ON, "t_before": 14.0, "t_after": 0.5, "seed": 3},
                          avoidance=AvoidanceConfig(enabled=False))  # fmt: skip
    return run_vision_encounter(enc, VisionConfig(width=384, height=288), record=True)


def _nmac(rel: np.ndarray) -> bool:
    return bool(np.any((np.hypot(rel[:, 0], rel[:, 1]) < NMAC_H) & (np.abs(rel[:, 2]) < NMAC_V)))


def test_clear_sky_head_on_declares_decides_c_and_avoids(head_on_run):
    run = head_on_run
    res = run.result
    fr = run.frames
    # declared on the target (renderer truth box + 3 px), at a range where it spans only a few pixels
    assert run.first_detection_time is not None
    i = int(np.flatnonzero(fr["t"] == run.first_detection_time)[0])
    assert fr["on_target"][i] and fr["truth_w"][i] < 6.0
    assert run.false_declarations == 0
    # decided C, early enough for seed 001's design (t_Cdec of the smallest intruder: 4.3 s)
    assert res.decision == "C"
    assert res.t_tc_true_at_decision > 4.3
    assert run.range_at_decision_m < run.first_detection_range_m
    assert res.avoidance_started and res.turn_direction != 0
    # NMAC cleared: checked on the recorded trajectories against the 500 ft / 100 ft cylinder
    tr = res.trajectory
    rel = np.asarray(tr["intruder"]) - np.asarray(tr["own"])
    rel0 = np.asarray(tr["intruder"]) - np.asarray(tr["own_no_avoid"])
    assert _nmac(rel0) and not _nmac(rel)
    assert res.nmac_no_avoid and not res.nmac_avoid
    assert np.min(np.linalg.norm(rel, axis=1)) == pytest.approx(res.min_sep_avoid_m, rel=1e-6)
    assert res.min_sep_avoid_m > NMAC_H
    # the measurements fed to the decision are the frames' (not the simulator's ideal projection)
    sm = res.samples
    vis = np.asarray(sm["visible"], dtype=bool)
    assert vis.sum() == fr["measured"].sum() > 60
    assert np.allclose(np.asarray(sm["x"])[vis], fr["x"][fr["measured"]])


def test_large_cpa_crossing_decides_nc_and_does_not_turn(crossing_run):
    run = crossing_run
    res = run.result
    assert run.first_detection_time is not None
    assert res.decision == "NC"
    assert not res.avoidance_started and res.turn_direction == 0
    assert res.min_sep_avoid_m == pytest.approx(res.min_sep_no_avoid_m)
    # the true miss is the closed-form CPA of the straight lines, far outside the NMAC cylinder
    assert res.cpa_true_m > 1000.0 and not res.nmac_avoid
    # NC because a position rate left the ±x_LIM band (seed 001, Section V)
    sm = res.samples
    st = np.asarray(sm["state"])
    k = int(np.flatnonzero(st == 2)[0])
    rates = np.asarray(sm["rates"])[k]
    assert max(abs(rates[0]), abs(rates[1])) > sm["x_lim"][k]


def test_image_parameters_against_renderer_truth(straight_run):
    fr = straight_run.frames
    m = fr["measured"] & fr["present"]
    assert m.sum() > 150
    w, h = fr["truth_w"], fr["truth_h"]
    # centroid within a pixel of the silhouette's area centroid while the target spans <= 60 px
    # (ranges >= 120 m); closer, a target many times larger than the segmentation's first window can
    # be mis-segmented on single frames (docs/closed-loop.md, "Accuracy in the loop")
    ok = m & (w <= 60.0)
    assert np.max(np.abs(fr["px"][ok] - fr["truth_x"][ok])) < 1.0
    assert np.max(np.abs(fr["py"][ok] - fr["truth_y"][ok])) < 1.0
    err = np.hypot(fr["px"][m] - fr["truth_x"][m], fr["py"][m] - fr["truth_y"][m])
    assert np.mean(err < 1.0) > 0.98
    # S_x within a pixel once the wings are resolved (span >= 13 px, range <= ~500 m); beyond that
    # the 0.26 m thick wing is intermittently below the noise and S_x reads the fuselage (docs/closed-loop.md)
    big = ok & (w >= 13.0)
    assert big.sum() > 60
    assert np.max(np.abs(fr["psx"][big] - w[big])) < 1.0
    # S_y: within a pixel once the fin and the gear legs are resolved (>= 13 px); between 3 and 13 px
    # they are thinner than the core rule and S_y reads up to 3 px low, never high
    tall = ok & (h >= 13.0)
    mid = m & (h >= 3.0) & (h < 13.0)
    assert tall.sum() >= 5 and mid.sum() > 40
    assert np.max(np.abs(fr["psy"][tall] - h[tall])) < 1.0
    d = fr["psy"][mid] - h[mid]
    assert d.min() > -3.0 and d.max() < 1.0


def test_compensated_centroid_matches_simulator_projection(straight_run):
    """imageparams' ego-motion compensation (Python) against the simulator's (Rust): the trimmed
    own craft flies nose-up, the raw centroid is ~100 px below the principal point, and both
    compensations must put it back on the reference boresight."""
    fr = straight_run.frames
    # (targets spanning <= 60 px: see test_image_parameters_against_renderer_truth)
    m = fr["measured"] & np.isfinite(fr["ideal_x"]) & (fr["truth_w"] <= 60.0)
    raw_dy = fr["py"][m] - (288 - 1) / 2
    assert np.median(raw_dy) > 50.0  # the pitch compensation is exercised
    assert np.max(np.abs(fr["x"][m] - fr["ideal_x"][m])) < 0.5
    far = m & (fr["range_m"] > 300.0)
    # the silhouette's centroid lies ~0.18 m above the body origin (the high wing): f·0.18/Z < 0.4 px
    assert np.max(np.abs(fr["y"][far] - fr["ideal_y"][far])) < 0.5


def test_background_transfer_is_exact_for_the_renderer_model():
    """render_radiance moves the sky by the own attitude and blends the intruder over the moved sky:
    the result equals L_bg1 + a·t·(L0 − L_bg1), with a·t measured independently on a uniform sky."""
    cam = SceneCamera(width=96, height=72, focal_px=600.0, jitter_px=0.0, psf_sigma_px=0.7)
    grad = SceneConfig(camera=cam, clouds=CloudConfig(coverage=0.3, scale_px=30.0), max_shift_px=40.0, seed=4)
    flat = dataclasses.replace(
        grad, clouds=CloudConfig(coverage=0.0), sky_zenith=0.6, sky_horizon=0.6, sky_lateral_gradient=0.0
    )
    rg, rf = Renderer(grad), Renderer(flat)
    for r in (rg, rf):
        r.aircraft = scaled_aircraft("cessna172", 10.0)
    pos = np.array([1.5, -2.0, 900.0])
    att = head_on_attitude(0.2)
    shift = (7.3, -4.6)
    rad, truth = render_radiance(rg, 5, pos, att, shift)
    flat_rad, _ = rf.radiance(5, pos, intruder_attitude=att)
    at = (flat_rad - 0.6) / (flat.intruder_radiance - 0.6)
    bg1, _ = rg.radiance(5, None, own_shift_px=shift)
    expected = bg1 + at * (grad.intruder_radiance - bg1)
    assert truth.present
    assert np.max(np.abs(rad - expected)) < 1e-5
    assert np.max(np.abs(at)) > 0.05  # the intruder is there
    # without a shift the background is the renderer's own
    rad0, _ = render_radiance(rg, 5, pos, att, (0.0, 0.0))
    ref, _ = rg.radiance(5, pos, intruder_attitude=att)
    assert np.max(np.abs(rad0 - ref)) < 1e-6


def test_ned_to_camera_hand_worked():
    # level, heading north: a point 100 m north, 10 m east, 5 m down is at X=10, Y=5, Z=100
    assert np.allclose(ned_to_camera(0.0, 0.0, 0.0) @ [100.0, 10.0, 5.0], [10.0, 5.0, 100.0])
    # heading east: north is to the left
    assert np.allclose(
        ned_to_camera(0.0, 0.0, math.pi / 2) @ [100.0, 0.0, 0.0], [-100.0, 0.0, 0.0], atol=1e-9
    )
    # pitched up 10°: a level point ahead appears below the boresight
    q = ned_to_camera(0.0, math.radians(10.0), 0.0) @ [100.0, 0.0, 0.0]
    assert q[1] / q[2] == pytest.approx(math.tan(math.radians(10.0)))


def test_thresholds_derived_for_the_focal_length():
    # the paper's printed values for f = 600 px (Section V): S_LIM0 = 0.51 px/s, min √(k f R_V0) = 2.1822
    th = decision_thresholds(600.0)
    assert th["s_lim0"] == pytest.approx(0.51)
    assert th["sqrt_kfrv0_min"] == pytest.approx(2.1822, abs=1e-4)
    # S_LIM0 = f R_V0 / t_Cdec² (eq. 8) scales with f (rounded down to 0.01); √(k f R_V0) with √f
    th2 = decision_thresholds(1200.0)
    assert th2["s_lim0"] == pytest.approx(math.floor(2 * 0.5151 * 100) / 100)
    assert th2["sqrt_kfrv0_min"] == pytest.approx(2.1822 * math.sqrt(2.0), abs=2e-4)
    enc = vision_encounter_config(EncounterConfig(), VisionConfig(focal_px=1200.0, width=1280, height=960))
    assert enc.camera.focal_px == 1200.0 and enc.camera.pixelization == "none"
    assert enc.decision["s_lim0"] == th2["s_lim0"] and enc.decision["horizon"] == 60
    assert enc.camera.fov_h_deg == pytest.approx(2 * math.degrees(math.atan(640 / 1200)))
    # an explicit choice of the caller is kept
    enc2 = vision_encounter_config(EncounterConfig(decision={"s_lim0": 0.7, "horizon": 20}), VisionConfig())
    assert enc2.decision["s_lim0"] == 0.7 and enc2.decision["horizon"] == 20


def test_ideal_perception_is_the_simulator_with_the_same_camera():
    from skysentry.sim import simulate_encounter

    enc = EncounterConfig(**HEAD_ON)
    a = run_encounter(enc, perception="ideal", record=False)
    b = simulate_encounter(vision_encounter_config(enc, VisionConfig(), record=False))
    assert a.decision == b.decision == "C"
    assert a.decision_time == b.decision_time


def test_vision_config_roundtrip_and_bad_inputs():
    v = VisionConfig(width=320, height=240, focal_px=500.0, horizon=30, size_median=3)
    assert VisionConfig.from_dict(v.to_dict()) == v
    bad = [
        dict(width=8),
        dict(width=320.5),
        dict(focal_px=-1.0),
        dict(focal_px=float("nan")),
        dict(rule="greedy3"),
        dict(horizon=2),
        dict(size_median=0),
        dict(intruder_model="boeing"),
        dict(max_shift_px=0.0),
        dict(track_radius=-1),
    ]
    for kw in bad:
        with pytest.raises(InvalidValueError, match=next(iter(kw))):
            VisionConfig(**kw)
    with pytest.raises(InvalidValueError, match="unknown parameter"):
        VisionConfig.from_dict({"bogus": 1})
    with pytest.raises(InvalidValueError, match="perception"):
        run_encounter(EncounterConfig(), perception="telepathy")
    with pytest.raises(InvalidValueError, match="encounter"):
        vision_encounter_config({"cpa": 0})  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="size_m"):
        scaled_aircraft("cessna172", -3.0)


def test_declaration_on_target_box_and_margin():
    from skysentry.scenes import FrameTruth
    from skysentry.sim.vision import declaration_on_target

    tr = FrameTruth(frame=0, present=True, x=100.0, y=50.0, w=10.0, h=4.0)
    assert declaration_on_target(tr, (50, 100), 0.0)
    assert declaration_on_target(tr, (52, 105), 0.0)  # on the box corner
    assert not declaration_on_target(tr, (53, 105), 0.0)
    assert declaration_on_target(tr, (55, 108), 3.0)
    assert not declaration_on_target(tr, (50, 109), 3.0)
