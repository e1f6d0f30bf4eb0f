"""The camera's image size measures (`camera.size_measure`, crates/skysentry-core/src/sim/sizemeasure.rs)
against closed-form pinhole geometry: an R x R square parallel to the image plane (the `rectangle`
intruder seen by the fixed-attitude camera) spans f R / Z on each box side and f R sqrt(2) / Z along its
diagonal, its largest extent (eq. (1): a length W at depth Z spans f W / Z pixels)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysentry.errors import InvalidValueError
from skysentry.sim.campaign import CampaignConfig
from skysentry.sim.core import CameraConfig, EncounterConfig, Simulation


def _samples(measure: str, n: int = 40):
    cam = CameraConfig(pixelization="none", fixed_attitude=True, size_measure=measure)
    cfg = EncounterConfig(intruder_size=10.0, intruder_speed=60.0, cpa=3.0, beta_h_deg=20.0,
                          intruder_shape="rectangle", camera=cam)  # fmt: skip
    sim = Simulation(cfg)
    out = []
    while (s := sim.next_sample()) is not None and len(out) < n:
        if s["ideal"] is not None:
            out.append(s)
        sim.feed(s["ideal"])
    return out


def test_box_and_largest_extent_of_a_square_facing_the_camera():
    f, r = 600.0, 10.0
    box, feret = _samples("bounding_box"), _samples("feret")
    assert len(box) == len(feret) == 40
    for b, e in zip(box, feret, strict=True):
        x, y, sx, sy = b["ideal"]
        # depth of the intruder's reference point: range times f / |(x, y, f)| (pinhole)
        rel = np.subtract(b["intruder_pos"], b["own_pos"])
        z = np.linalg.norm(rel) * f / math.sqrt(x * x + y * y + f * f)
        assert sx == pytest.approx(f * r / z, rel=1e-6) and sy == pytest.approx(f * r / z, rel=1e-6)
        # same sample, same centroid; the largest extent is the square's diagonal, reported as both sizes
        assert e["t"] == b["t"] and e["ideal"][:2] == pytest.approx([x, y])
        assert e["ideal"][2] == pytest.approx(math.sqrt(2.0) * f * r / z, rel=1e-6)
        assert e["ideal"][3] == e["ideal"][2]


def test_bad_size_measure():
    with pytest.raises(InvalidValueError, match="camera.size_measure"):
        CameraConfig(size_measure="area")
    with pytest.raises(InvalidValueError, match="size_measure: unknown value 'box'"):
        CampaignConfig(size_measure="box")


def test_cli_bad_size_measure_is_one_line(tmp_path, capsys):
    from skysentry.cli import main

    assert main(["campaign", "table1", "--out", str(tmp_path / "a"), "--size-measure", "box"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error: argument --size-measure")
    assert not (tmp_path / "a").exists()
