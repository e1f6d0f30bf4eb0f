"""The automatic sky mask's small-ground and border-object steps (``skysentry.detect.sky``, steps 2 and 5):
a small corner of dark ground is ground, a wire entering a sky-only frame from the border is removed on
the side of the brightness prior, and a cloud edge or the block edges of a compressed sky are not —
neither as objects entering from the border (step 5) nor as structure joined to the ground (step 3)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from skysentry.detect.sky import estimate_horizon, estimate_sky_mask, sensor_of_source
from skysentry.errors import InputError, InvalidValueError


def _sky(h: int = 256, w: int = 320, seed: int = 0) -> np.ndarray:
    """A smooth sky: a vertical gradient with a little noise."""
    rng = np.random.default_rng(seed)
    return np.linspace(150.0, 170.0, h)[:, None] + np.zeros((1, w)) + 0.8 * rng.standard_normal((h, w))


def _wire(img: np.ndarray, grey: float = 60.0) -> np.ndarray:
    """A dark 2-px barbed wire from the left border (row 200) down to the bottom border (col 120)."""
    out = img.copy()
    cv2.line(out, (0, 200), (120, img.shape[0] - 1), grey, 2)
    for t in np.linspace(0.05, 0.95, 12):  # barbs
        x, y = int(120 * t), int(200 + (img.shape[0] - 1 - 200) * t)
        cv2.circle(out, (x, y), 2, grey, -1)
    return out


def test_a_small_dark_ground_corner_is_ground() -> None:
    """A textured dark mountain in a corner, ≈ 2.5 % of the frame: ground with the default minimum
    fraction (2 %), sky with the former 3 %."""
    rng = np.random.default_rng(1)
    img = _sky()
    rows, cols = np.mgrid[0:256, 0:320]
    corner = rows > 256 - 0.25 * (cols - 200)  # a triangle in the bottom-right corner
    img[corner] = 70.0 + 15.0 * rng.standard_normal(int(corner.sum()))
    frac = float(corner.mean())
    assert 0.02 < frac < 0.025
    hor = estimate_horizon(img, ground="darker")
    assert hor.has_ground and 0.02 <= hor.stats["ground_fraction"] < 0.03
    assert not estimate_horizon(img, ground="darker", min_ground_fraction=0.03).has_ground
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[corner].any()  # the mountain is not searched
    assert m[:150].all()  # the sky above it is


def test_a_wire_entering_a_sky_only_frame_is_removed() -> None:
    img = _wire(_sky())
    assert not estimate_horizon(img, ground="darker").has_ground  # no horizon: step 3 cannot help
    on_wire = np.zeros(img.shape, dtype=bool)
    cv2.line(on_wire.view(np.uint8), (0, 200), (120, 255), 1, 2)
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[on_wire].any()  # every wire pixel is out of the search region
    assert m.mean() > 0.9  # and little else
    assert m[:150].all()
    # without a prior a cloud edge cannot be told from an object: no step 5
    assert estimate_sky_mask(img) is None
    # switched off
    assert estimate_sky_mask(img, ground="darker", border_objects=False) is None
    # under the opposite prior a dark object is not one
    assert estimate_sky_mask(img, ground="brighter") is None


def test_a_pole_rising_from_the_border_beside_the_ground_is_removed() -> None:
    """In a frame with ground, a thin dark pole that stands on the image's bottom edge where the
    horizon line has left the frame is not connected to the ground (step 3 keeps it); step 5 removes
    it, judging its polarity against the sky beside it although the sky brightens towards the bottom."""
    rng = np.random.default_rng(3)
    img = np.linspace(120.0, 200.0, 256)[:, None] + np.zeros((1, 320)) + 0.8 * rng.standard_normal((256, 320))
    rows, cols = np.mgrid[0:256, 0:320]
    ground = rows > 200 + 0.3 * cols  # a dark textured wedge at the bottom left; the line leaves at col ≈ 187
    img[ground] = 60.0 + 15.0 * rng.standard_normal(int(ground.sum()))
    # the pole: 40 grey levels darker than the sky beside it, and brighter than the sky at the top of
    # the frame below row ≈ 140 (so a comparison with the whole sky's median would call it bright)
    img[60:, 279:282] -= 40.0
    hor = estimate_horizon(img, ground="darker")
    assert hor.has_ground
    pole = np.zeros(img.shape, dtype=bool)
    pole[64:, 279:282] = True
    kept = estimate_sky_mask(img, ground="darker", border_objects=False)
    assert kept is not None and kept[pole].mean() > 0.9  # steps 1–4 leave the pole in the search region
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[pole].any()
    assert not m[ground].any()
    assert m[:50].all() and m[100:180, :200].all()  # the sky away from pole and ground is searched


def test_a_bright_cloud_edge_at_the_border_is_sky() -> None:
    """A sharp bright cloud reaching in from the right border is not an object under ``darker``."""
    img = _sky()
    cv2.circle(img, (330, 128), 50, 240.0, -1)
    assert estimate_sky_mask(img, ground="darker") is None


def test_the_step_to_a_bright_bank_is_not_an_object() -> None:
    """The sharp edge between a clear sky and a bright (smooth) cloud bank across the whole frame is a
    thin textured line touching both sides; it reaches no darker than the sky beside it, so it stays."""
    img = _sky()
    img[180:] = 230.0 + 0.8 * np.random.default_rng(4).standard_normal((76, 320))
    assert not estimate_horizon(img, ground="darker").has_ground  # brighter below: not ground
    assert estimate_sky_mask(img, ground="darker") is None
    # the same step with the bank *darker* is ground (steps 1–4), not a border object
    dark = _sky()
    dark[180:] = 90.0 + 15.0 * np.random.default_rng(4).standard_normal((76, 320))
    m = estimate_sky_mask(dark, ground="darker")
    assert m is not None and not m[180:].any() and m[:160].all()


def test_compression_block_edges_are_not_objects() -> None:
    """A flat sky whose 8×8 blocks differ by one grey level (a codec's work): the robust texture test
    passes at every block edge, the contrast test does not."""
    rng = np.random.default_rng(2)
    blocks = rng.integers(0, 2, size=(32, 40)).astype(np.float64)
    img = 150.0 + np.kron(blocks, np.ones((8, 8)))
    img[180:220, 100:110] = 90.0  # something that does have contrast (so the range is not the blocks')
    assert estimate_sky_mask(img, ground="darker") is None


def _blocky_sky_over_ground(seed: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sky flat to the grey level whose codec blocks differ by one grey level (a clear sky in 8-bit
    video, enlarged three times as ``benchmarks/study_scale.py --zoom 3`` does), dark textured ground below row 200 and a dark pole
    standing on it up to row 100. Returns the frame, the sky rows' pixels away from the pole, and the
    pole's pixels."""
    rng = np.random.default_rng(seed)
    # 8×8 blocks, three in ten one grey level up, enlarged three times and rounded like 8-bit video
    small = 150.0 + np.kron((rng.random((11, 14)) < 0.3).astype(np.float64), np.ones((8, 8)))
    img = np.round(cv2.resize(small, None, fx=3.0, fy=3.0, interpolation=cv2.INTER_LINEAR))[:256, :320]
    img[200:] = np.round(70.0 + 15.0 * rng.standard_normal((56, 320)))  # integers, as in video
    img[100:200, 240:244] = 60.0
    sky = np.zeros(img.shape, dtype=bool)
    sky[:190] = True
    sky[:, 230:254] = False
    pole = np.zeros(img.shape, dtype=bool)
    pole[104:200, 240:244] = True
    return img, sky, pole


def test_block_edges_of_a_flat_sky_do_not_join_the_ground() -> None:
    """Step 3 on a sky flat to the grey level: the robust texture threshold is 0 there and every block
    edge passes it; the pieces of the grid that touch the ground (or the pole) joined it and were
    removed (as with ``structure_floor=0``, the test before session 16). With the floor of one
    grey-level step the sky is kept, and the pole is still removed."""
    img, sky, pole = _blocky_sky_over_ground()
    assert estimate_horizon(img, ground="darker").has_ground
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert m[sky].all()
    assert not m[pole].any()
    assert not m[205:].any()
    old = estimate_sky_mask(img, ground="darker", structure_floor=0.0)
    assert old is not None and old[sky].mean() < 0.9
    assert not old[pole].any()
    # the floor is in the frame's own grey-level steps: the same frame stored as 16 bits (× 257)
    # gives the same mask
    wide = (img.clip(0, 255).astype(np.uint16) * 257).astype(np.uint16)
    narrow = img.clip(0, 255).astype(np.uint8)
    assert np.array_equal(
        estimate_sky_mask(wide, ground="darker"), estimate_sky_mask(narrow, ground="darker")
    )


def test_a_colour_frame_is_masked_like_its_grey_conversion() -> None:
    """8-bit colour is converted in its own grey levels, as the video reader converts it, so a BGR
    frame is masked exactly like the reader's grey frame. The ground's channels vary independently,
    as in a real scene: converted in float32 (the code before session 16) its grey levels take every
    fraction, the grey-level step falls to ≈ 10⁻⁵, the floors vanish and the blocky sky is lost."""
    img, sky, pole = _blocky_sky_over_ground()
    grey = img.clip(0, 255).astype(np.uint8)
    bgr = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    noise = np.random.default_rng(9).integers(-6, 7, (56, 320, 3))
    bgr[200:] = np.clip(grey[200:, :, None].astype(int) + noise, 0, 255)
    m = estimate_sky_mask(bgr, ground="darker")
    assert m is not None
    assert np.array_equal(m, estimate_sky_mask(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), ground="darker"))
    assert m[sky].all() and not m[pole].any()
    as_float = estimate_sky_mask(cv2.cvtColor(bgr.astype(np.float32), cv2.COLOR_BGR2GRAY), ground="darker")
    assert as_float is not None and as_float[sky].mean() < 0.9


def test_structure_below_one_grey_level_step_is_not_joined_to_the_ground() -> None:
    """A 4-px pole standing on the ground one grey level darker than a sky flat to the grey level
    (texture ≈ 0.3) passes the robust texture test, whose threshold is 0 there, but not the floor of
    one step: it stays in the search region. 15 grey levels deep (texture ≈ 4) it is removed."""
    rng = np.random.default_rng(6)
    rows, cols = np.mgrid[0:256, 0:320]
    # flat to the grey level but for a smooth bright cloud far from the pole
    img = np.round(150.0 + 50.0 * np.exp(-((rows - 40.0) ** 2 + (cols - 60.0) ** 2) / (2 * 25.0**2)))
    img[200:] = np.round(70.0 + 15.0 * rng.standard_normal((56, 320)))  # integers, as in video
    pole = np.zeros(img.shape, dtype=bool)
    pole[104:200, 240:244] = True
    for depth, removed in ((1.0, False), (15.0, True)):
        f = img.copy()
        f[100:200, 240:244] -= depth
        m = estimate_sky_mask(f, ground="darker", border_objects=False)
        assert m is not None and not m[205:].any()
        assert m[:190, :200].all()
        if removed:
            assert not m[pole].any()
        else:
            assert m[pole].mean() > 0.9
    # the faint pole is removed by the robust test alone
    f = img.copy()
    f[100:200, 240:244] -= 1.0
    m = estimate_sky_mask(f, ground="darker", border_objects=False, structure_floor=0.0)
    assert m is not None and m[pole].mean() < 0.1


def test_faint_texture_below_a_flat_sky_is_not_ground() -> None:
    """Step 2 on a sky flat to the grey level: below row 80 16×16 blocks, half of them one grey level
    darker (median 7×7 texture ≈ 0.04 grey levels, less than quantisation noise makes). With the
    sky's median texture at 0 the texture ratio was ≈ 4·10⁴ and 69 % of the frame was "ground"
    (``texture_floor=0``); with the floor of 0.25 steps both sides count as 0.25 and the frame is sky."""
    rng = np.random.default_rng(7)
    img = np.full((256, 320), 150.0)
    img[80:] -= np.kron((rng.random((16, 20)) < 0.5).astype(np.float64), np.ones((16, 16)))[80:]
    hor = estimate_horizon(img, ground="darker")
    assert not hor.has_ground
    assert hor.stats["sky_texture"] == 0.0 and 0 < hor.stats["ground_texture"] < 0.1
    assert hor.stats["texture_ratio"] == pytest.approx(1.0)
    assert hor.stats["grey_step"] == 1.0
    assert estimate_sky_mask(img, ground="darker") is None
    old = estimate_horizon(img, ground="darker", texture_floor=0.0)
    assert old.has_ground and old.stats["texture_ratio"] > 1e4 and old.stats["ground_fraction"] > 0.6
    m = estimate_sky_mask(img, ground="darker", texture_floor=0.0)
    assert m is not None and m.mean() < 0.4
    # real ground below such a sky is still ground
    real = img.copy()
    real[200:] = np.round(70.0 + 15.0 * rng.standard_normal((56, 320)))
    assert estimate_horizon(real, ground="darker").has_ground


def test_a_large_textured_border_region_is_not_an_object() -> None:
    """Border-connected structure over more than ``border_max_fraction`` of the frame is texture: the
    frame is left unmasked (a smaller cap removes a wire, too)."""
    img = _wire(_sky())
    assert estimate_sky_mask(img, ground="darker", border_max_fraction=0.001) is None
    assert estimate_sky_mask(img, ground="darker", border_min_pixels=10_000) is None


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"structure_floor": -0.1}, "structure_floor"),
        ({"structure_floor": float("inf")}, "structure_floor"),
        ({"structure_floor": "1"}, "structure_floor"),
        ({"texture_floor": float("nan")}, "texture_floor"),
        ({"texture_floor": True}, "texture_floor"),
        ({"border_min_pixels": 0}, "border_min_pixels"),
        ({"border_min_pixels": 2.5}, "border_min_pixels"),
        ({"border_contrast": -0.1}, "border_contrast"),
        ({"border_contrast": float("nan")}, "border_contrast"),
        ({"border_max_fraction": 1.5}, "border_max_fraction"),
        ({"border_max_fraction": True}, "border_max_fraction"),
    ],
)
def test_bad_border_values(kw, match) -> None:
    with pytest.raises(InvalidValueError, match=match):
        estimate_sky_mask(_sky(), ground="darker", **kw)


def test_sensor_of_source(tmp_path) -> None:
    seq = tmp_path / "SEQ"
    (seq / "frames").mkdir(parents=True)
    video = seq / "video.mp4"
    video.write_bytes(b"")
    assert sensor_of_source(video) is None  # no meta.json
    (seq / "meta.json").write_text(json.dumps({"fps": 30, "sensor": "visible"}))
    assert sensor_of_source(video) == "visible"  # beside a video
    assert sensor_of_source(seq / "frames") == "visible"  # beside a frames folder
    (seq / "frames" / "meta.json").write_text(json.dumps({"sensor": "thermal infrared"}))
    assert sensor_of_source(seq / "frames") == "thermal infrared"  # in the folder itself
    (seq / "meta.json").write_text(json.dumps({"fps": 30}))
    assert sensor_of_source(video) is None  # no sensor key
    (seq / "meta.json").write_text("{not json")
    with pytest.raises(InputError, match=r"meta\.json: not a readable JSON file"):
        sensor_of_source(video)


def test_the_floors_follow_the_detector_profile(tmp_path, monkeypatch) -> None:
    """The paper profile's automatic mask keeps no floors (its ``paper15`` numbers were measured
    before them), the real-video profile the defaults: what ``floors_for_profile`` says and what
    ``evaluate``'s statistics extraction passes to the mask (the call recorded)."""
    from skysentry.detect import sky as sky_mod
    from skysentry.evaluate.dataset import load_dataset
    from skysentry.evaluate.runner import EvaluateConfig, extract_statistics

    assert sky_mod.floors_for_profile("paper") == {"texture_floor": 0.0, "structure_floor": 0.0}
    assert sky_mod.floors_for_profile("real") == {}
    seq_dir = tmp_path / "ds" / "SEQ"
    (seq_dir / "frames").mkdir(parents=True)
    img, sky, _pole = _blocky_sky_over_ground()
    for k in range(4):
        cv2.imwrite(str(seq_dir / "frames" / f"{k:06d}.png"), img.clip(0, 255).astype(np.uint8))
    rows = ["frame,present,x,y,w,h,range_m"] + [f"{k},1,100,50,3,3," for k in range(4)]
    (seq_dir / "truth.csv").write_text("\n".join(rows) + "\n")
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "visible", "source": "test", "licence": "CC0-1.0"}
    (seq_dir / "meta.json").write_text(json.dumps(meta))
    seq = load_dataset(tmp_path / "ds").sequences[0]
    seen: list[dict[str, object]] = []
    masks: list[np.ndarray | None] = []
    real = sky_mod.sky_mask_for_source

    def spy(source, **kw):
        seen.append(kw)
        masks.append(real(source, **kw))
        return masks[-1]

    monkeypatch.setattr(sky_mod, "sky_mask_for_source", spy)
    extract_statistics(seq, EvaluateConfig(detector={"profile": "paper"}))
    extract_statistics(seq, EvaluateConfig())
    assert seen[0]["texture_floor"] == 0.0 and seen[0]["structure_floor"] == 0.0
    assert "texture_floor" not in seen[1] and "structure_floor" not in seen[1]
    assert seen[0]["ground"] == "any" and seen[1]["ground"] == "darker"  # (the profiles' priors)
    paper_mask, real_mask = masks
    assert paper_mask is not None and real_mask is not None
    assert real_mask[sky].all() and paper_mask[sky].mean() < 0.9  # the block edges' grid
