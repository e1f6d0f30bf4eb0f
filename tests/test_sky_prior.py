"""The brightness prior of the automatic sky mask's ground (``skysentry.detect.sky``, step 2): in a
visible camera the sky is brighter than the ground, so a bright cloud bank below a clear sky is not
ground; chosen per sequence from ``meta.json``'s sensor by ``evaluate``."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry.detect.sky import (
    estimate_horizon,
    estimate_sky_mask,
    ground_prior,
    resolve_ground_prior,
)
from skysentry.errors import InvalidValueError
from skysentry.evaluate.runner import EvaluateConfig


def _split_frame(lower: float, texture: float, seed: int = 0) -> np.ndarray:
    """A smooth sky (grey 150) above row 60 and a textured region of mean ``lower`` below it."""
    rng = np.random.default_rng(seed)
    img = np.full((120, 160), 150.0) + 1.0 * rng.standard_normal((120, 160))
    img[60:] = lower + texture * rng.standard_normal((60, 160))
    return img


@pytest.mark.parametrize(
    ("sensor", "prior"),
    [
        ("visible", "darker"),
        ("synthetic 8-bit grey camera, 480x360", "darker"),
        ("thermal infrared", "any"),
        ("FLIR Boson 640 (LWIR)", "any"),
        ("IR camera", "any"),
        ("Mirage colour camera", "darker"),  # "ir" inside a word is not a thermal sensor
        (None, "any"),
        ("", "any"),
        (7, "any"),
    ],
)
def test_prior_from_the_sensor_description(sensor, prior) -> None:
    assert ground_prior(sensor) == prior
    assert resolve_ground_prior("auto", sensor) == prior
    assert resolve_ground_prior("brighter", sensor) == "brighter"


def test_a_bright_lower_region_is_not_ground_under_the_darker_prior() -> None:
    cloud_bank = _split_frame(200.0, 20.0)  # brighter and textured below: clouds in a visible sky
    ground = _split_frame(80.0, 20.0)  # darker and textured below: ground
    for ground_opt, want_cloud, want_ground in (
        ("any", True, True),
        ("darker", False, True),
        ("brighter", True, False),
    ):
        hc = estimate_horizon(cloud_bank, ground=ground_opt)
        hg = estimate_horizon(ground, ground=ground_opt)
        assert hc.has_ground is want_cloud, ground_opt
        assert hg.has_ground is want_ground, ground_opt
    # the line errs a few rows into the sky (module docstring), so the lower side's mean is a little
    # closer to the sky's than the region's 50 / −70 grey levels
    assert 40.0 < estimate_horizon(cloud_bank).stats["ground_minus_sky"] <= 50.0
    assert -70.0 <= estimate_horizon(ground).stats["ground_minus_sky"] < -60.0
    # the mask: none for the cloud bank under the prior, the ground removed for the ground frame
    assert estimate_sky_mask(cloud_bank, ground="darker") is None
    m_any = estimate_sky_mask(cloud_bank)
    assert m_any is not None and not m_any[70:].any()
    m = estimate_sky_mask(ground, ground="darker")
    assert m is not None and not m[64:].any() and m[:50].mean() > 0.9


def test_bad_prior_values() -> None:
    frame = _split_frame(80.0, 20.0)
    with pytest.raises(InvalidValueError, match="ground"):
        estimate_horizon(frame, ground="dim")
    with pytest.raises(InvalidValueError, match="ground"):
        estimate_sky_mask(frame, ground="dim")
    with pytest.raises(InvalidValueError, match="ground"):
        resolve_ground_prior("dim", "visible")
    with pytest.raises(InvalidValueError, match="sky_ground"):
        EvaluateConfig(sky_ground="dim")


def test_the_default_prior_follows_the_detector_profile() -> None:
    """None resolves when the configuration is made: ``auto`` for the real-video profile, ``any`` for
    the paper profile (its ``paper15`` numbers were measured without a prior); explicit values win."""
    assert EvaluateConfig().sky_ground == "auto"
    assert EvaluateConfig(detector={"profile": "real"}).sky_ground == "auto"
    assert EvaluateConfig(detector={"profile": "paper"}).sky_ground == "any"
    assert EvaluateConfig(detector={"profile": "paper"}, sky_ground="auto").sky_ground == "auto"
    assert EvaluateConfig(sky_ground="any").sky_ground == "any"
    assert EvaluateConfig().to_dict()["sky_ground"] == "auto"  # what a thresholds file records
