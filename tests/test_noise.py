"""The sensor-noise estimate and the noise gate of the coarse evidence scales
(:mod:`skysentry.detect.noise`, ``DetectorConfig.noise_gate`` / ``noise_scales``): against frames of
known noise, its robustness to structure, the sample format, the gate's decisions and the front end
it switches, and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skysentry.detect import DetectorConfig
from skysentry.detect.noise import NoiseGate, grey_step, noise_sigma
from skysentry.detect.realvideo import RealVideoFrontEnd
from skysentry.errors import InvalidValueError, ShapeError


def _noisy(sigma, shape=(240, 320), seed=0, base=None):
    rng = np.random.default_rng(seed)
    if base is None:
        yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
        base = 60.0 + 0.2 * xx + 0.1 * yy  # a sky gradient: a plane the mask cancels
    return base + rng.normal(0.0, sigma, shape)


@pytest.mark.parametrize("sigma", [0.7, 2.0, 5.0, 12.0])
def test_recovers_the_sigma_of_white_gaussian_noise(sigma) -> None:
    f = _noisy(sigma).astype(np.float32)
    assert noise_sigma(f) == pytest.approx(sigma, rel=0.03)


def test_a_plane_has_no_noise_and_rounding_is_quantisation_only() -> None:
    yy, xx = np.mgrid[0:100, 0:120]
    assert noise_sigma((3.0 * xx - 2.0 * yy + 7.0).astype(np.float32)) == pytest.approx(0.0, abs=1e-5)
    # an 8-bit sky flat to within its rounding: well below one grey level
    flat = np.clip(np.round(_noisy(0.2)), 0, 255).astype(np.uint8)
    assert noise_sigma(flat) < 0.5


def test_structure_on_a_minority_of_pixels_is_not_noise() -> None:
    """Edges, a horizon and bright bodies on 8 % of the frame change the trimmed estimate by a few
    per cent, where Immerkær's untrimmed mean would count them."""
    base = np.full((240, 320), 100.0)
    base[180:, :] = 40.0  # a horizon
    for r, c in [(30, 40), (60, 200), (100, 100), (140, 260)]:
        base[r : r + 12, c : c + 16] += 80.0  # bodies with sharp edges
    base[::16, :] += 30.0  # thin lines (a wire, scan artefacts)
    f = _noisy(3.0, base=base).astype(np.float32)
    assert noise_sigma(f) == pytest.approx(3.0, rel=0.08)


def test_in_grey_level_steps_the_sample_format_does_not_matter() -> None:
    v8 = np.clip(np.round(_noisy(4.0)), 0, 255).astype(np.uint8)
    v16 = (64 * v8.astype(np.uint16) + 4000).astype(np.uint16)  # a 10-bit signal in 16-bit words
    assert grey_step(v8) == 1.0
    assert grey_step(v16) == 64.0
    assert grey_step(v8.astype(np.float32)) == 1.0  # floating point: frame units
    assert grey_step(np.full((9, 9), 7, np.uint8)) == 1.0  # one grey level
    assert noise_sigma(v16) == pytest.approx(noise_sigma(v8), rel=1e-6)
    assert noise_sigma(v16, step=1.0) == pytest.approx(64 * noise_sigma(v8), rel=1e-6)


def test_large_frames_are_read_on_every_other_row_and_column() -> None:
    f = _noisy(2.5, shape=(720, 1280)).astype(np.float32)
    assert noise_sigma(f) == pytest.approx(2.5, rel=0.03)


@pytest.mark.parametrize(
    "frame, kw, exc, text",
    [
        (np.zeros(10), {}, ShapeError, "2-D"),
        (np.zeros((2, 50)), {}, ShapeError, "3×3"),
        (np.array([[1.0, np.nan, 2.0]] * 4), {}, InvalidValueError, "NaN"),
        (np.zeros((5, 5), np.float32), {"step": 0}, InvalidValueError, "step"),
        (np.zeros((5, 5), np.float32), {"step": "1"}, InvalidValueError, "step"),
        ([[1, 2, 3]] * 3, {}, ShapeError, "2-D"),
    ],
)
def test_bad_input(frame, kw, exc, text) -> None:
    with pytest.raises(exc, match=text):
        noise_sigma(frame, **kw)


def test_the_gate_opens_on_noise_and_stays_shut_on_a_clean_sky() -> None:
    clean = [np.clip(np.round(_noisy(0.3, seed=k)), 0, 255).astype(np.uint8) for k in range(40)]
    noisy = [np.clip(np.round(_noisy(4.0, seed=k)), 0, 255).astype(np.uint8) for k in range(40)]
    g = NoiseGate(2.5)
    assert not any(g.update(f) for f in clean)
    g = NoiseGate(2.5)
    states = [g.update(f) for f in noisy]
    assert all(states)  # open from the first frame: the decision is causal but immediate
    assert g.sigma == pytest.approx(4.0, rel=0.05)
    g = NoiseGate(None)
    assert not any(g.update(f) for f in noisy)


def test_the_gate_has_hysteresis_and_a_running_estimate() -> None:
    """σ 2.7 opens a gate at 2.5; σ 2.2 (above 0.8·2.5) keeps it open; σ 1.5 closes it after the
    running estimate has fallen below 2.0; estimates are taken every ``every`` frames only."""
    g = NoiseGate(2.5, every=1)
    seq = [2.7] * 3 + [2.2] * 12 + [1.5] * 12
    states = [g.update(_noisy(s, seed=i).astype(np.float32)) for i, s in enumerate(seq)]
    assert all(states[:15])
    assert not states[-1]
    first_closed = states.index(False)
    assert 15 < first_closed < len(seq) - 1  # the running estimate takes a few estimates to fall
    g = NoiseGate(2.5, every=10)
    for i in range(25):
        g.update(_noisy(4.0 if i < 10 else 0.1, seed=i).astype(np.float32))
    assert g._count == 25
    # estimates at frames 0, 10 and 20: 4.0, then two of 0.1 folded in with weight 0.25
    assert g.sigma == pytest.approx(4.0 * 0.75**2 + 0.1 * (1 - 0.75**2), rel=0.05)
    g.reset()
    assert g.sigma is None and not g.open


@pytest.mark.parametrize(
    "level, every, text",
    [
        (0, 15, "noise_gate"),
        (-1.0, 15, "noise_gate"),
        (float("nan"), 15, "noise_gate"),
        ("2", 15, "noise_gate"),
        (True, 15, "noise_gate"),
        (2.5, 0, "noise_every"),
        (2.5, 1.5, "noise_every"),
        (2.5, True, "noise_every"),
    ],
)
def test_bad_gate_parameters(level, every, text) -> None:
    with pytest.raises(InvalidValueError, match=text):
        NoiseGate(level, every=every)


# ---- the detector's configuration and the front end the gate switches --------------------------------


def test_config_defaults_and_checks() -> None:
    cfg = DetectorConfig()
    assert cfg.noise_gate == 2.5 and cfg.noise_scales == (1, 4)
    d = cfg.to_dict()
    assert d["noise_scales"] == [1, 4] and DetectorConfig.from_dict(d) == cfg
    for bad, text in [
        (dict(noise_gate=0.0), "noise_gate"),
        (dict(noise_gate="high"), "noise_gate"),
        (dict(noise_scales=(2, 4)), "noise_scales"),
        (dict(noise_scales=(1, 4, 2)), "noise_scales"),
        (dict(noise_scales=[1, 32]), "noise_scales"),
    ]:
        with pytest.raises(InvalidValueError, match=text):
            DetectorConfig(**bad)
    assert DetectorConfig(noise_gate=None).noise_gate is None


def _moving_target(sigma, n=20, shape=(96, 128), seed=3):
    rng = np.random.default_rng(seed)
    frames = []
    for k in range(n):
        f = 100.0 + rng.normal(0.0, sigma, shape)
        r, c = 40 + k // 4, 30 + 2 * k
        f[r : r + 6, c : c + 8] += 25.0  # a 6×8 px aircraft, 25 grey levels brighter
        frames.append(np.clip(np.round(f), 0, 255).astype(np.uint8))
    return frames


@pytest.mark.parametrize("reference", [False, True])
def test_open_gate_is_the_noise_scales_and_closed_gate_the_scales(reference) -> None:
    """On noisy frames the gated front end's statistics equal, bit for bit, those of a front end
    configured with ``scales = noise_scales`` and no gate; on clean frames, those of ``scales``."""
    base = DetectorConfig(polarity="bright", motion="off")
    for sigma, expect in [(4.0, (1, 4)), (0.3, (1,))]:
        frames = _moving_target(sigma)
        gated = RealVideoFrontEnd(frames[0].shape, base, reference=reference)
        fixed = RealVideoFrontEnd(
            frames[0].shape, dataclasses.replace(base, scales=expect, noise_gate=None), reference=reference
        )
        for f in frames:
            a, b = gated.step(f), fixed.step(f)
            assert a["raw"] == b["raw"]
            np.testing.assert_array_equal(gated.evidence, fixed.evidence)
            assert a["noise"]["coarse"] == (expect != (1,))
        assert gated.noise.sigma == pytest.approx(sigma, rel=0.25, abs=0.2)
        gated.reset()
        assert gated.noise.sigma is None


def test_the_coarse_scale_keeps_a_noisy_aircraft_that_the_fine_scale_loses() -> None:
    """Why the gate exists: at σ = 6 the 6×8 px aircraft of contrast 25 has about 3 local noise
    levels at the frame's own scale and more at a fourth of its noise."""
    frames = _moving_target(6.0, n=30)
    ev = {}
    for gate in (None, 2.5):
        fe = RealVideoFrontEnd(
            frames[0].shape, DetectorConfig(polarity="bright", motion="off", noise_gate=gate)
        )
        for f in frames:
            fe.step(f)
        r, c = 40 + 29 // 4, 30 + 2 * 29
        ev[gate] = float(fe.evidence[r : r + 6, c : c + 8].max())
    assert ev[2.5] > ev[None] + 3.0, ev


def test_the_detector_reports_the_gate() -> None:
    from skysentry.detect import Detector

    frames = _moving_target(4.0, n=3)
    det = Detector(frames[0].shape, DetectorConfig(polarity="bright"))
    r = det.step(frames[0])
    assert r.coarse is True and r.noise_sigma == pytest.approx(4.0, rel=0.25)
    det = Detector(frames[0].shape, DetectorConfig(polarity="bright", noise_gate=None))
    r = det.step(frames[0])
    assert r.coarse is None and r.noise_sigma is None
    paper = Detector(frames[0].shape, DetectorConfig(profile="paper")).step(frames[0])
    assert paper.coarse is None and paper.noise_sigma is None


@pytest.mark.parametrize("shape", [(5, 5), (7, 9), (19, 64), (5, 300)])
def test_frames_too_small_for_the_noise_scales_keep_the_gate_shut(shape) -> None:
    """The gate is the detector's own choice: a frame that factor 4 would shrink below the 5×5
    element is processed at its own scale, never refused (an explicit ``scales`` still is)."""
    from skysentry.detect import Detector

    rng = np.random.default_rng(1)
    det = Detector(shape, DetectorConfig(polarity="bright", motion="off"))
    for _ in range(3):
        r = det.step(np.clip(100 + rng.normal(0, 8, shape), 0, 255).astype(np.uint8))
    assert r.coarse is None and r.noise_sigma is None
    assert 0.0 <= r.greedy1 <= 1.0


def test_only_the_noise_scales_that_fit_are_used() -> None:
    """A 30×200 frame: factor 4 fits (7 rows ≥ 5), factor 8 does not (3 rows)."""
    fe = RealVideoFrontEnd((30, 200), DetectorConfig(polarity="bright", noise_scales=(1, 4, 8)))
    assert fe._noise_scales == (1, 4) and fe.noise.level == 2.5


def test_detect_prints_the_noise_estimate_and_the_frames_on_coarse_scales(tmp_path) -> None:
    import subprocess
    import sys

    import cv2

    for k, f in enumerate(_moving_target(4.0, n=12)):
        cv2.imwrite(str(tmp_path / f"f{k:03d}.png"), f)
    cmd = [sys.executable, "-m", "skysentry.cli", "detect", str(tmp_path), "--no-progress", "--polarity", "bright"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    line = next(ln for ln in out.splitlines() if ln.startswith("noise: "))
    sigma = float(line.split()[1])
    assert sigma == pytest.approx(4.0, rel=0.25)
    assert line.endswith("evidence scales 1,4 in 12 of 12 frames"), line
    off = subprocess.run([*cmd, "--noise-gate", "off"], capture_output=True, text=True, check=True).stdout
    assert "noise: " not in off


def test_real_profile_options_are_refused_with_a_paper_config_file(tmp_path) -> None:
    """A paper-profile ``--config`` with ``--noise-gate`` is an error naming the option (exit 2, one
    line, nothing written); without it the same command runs."""
    import json
    import subprocess
    import sys

    import cv2

    frames = tmp_path / "frames"
    frames.mkdir()
    for k, f in enumerate(_moving_target(0.5, n=4)):
        cv2.imwrite(str(frames / f"f{k:03d}.png"), f)
    cfg = tmp_path / "paper.json"
    cfg.write_text(json.dumps(DetectorConfig(profile="paper", polarity="bright").to_dict()))
    stats = tmp_path / "s.csv"
    cmd = [sys.executable, "-m", "skysentry.cli", "detect", str(frames), "--no-progress", "--config", str(cfg)]
    bad = subprocess.run([*cmd, "--noise-gate", "3", "--stats", str(stats)], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "skysentry: error: --noise-gate: an option of the real profile; the paper profile "
        "(seed 000 exactly) has no such stage (drop --profile paper)"
    ]
    assert not stats.exists()
    ok = subprocess.run([*cmd, "--stats", str(stats)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert stats.exists()
