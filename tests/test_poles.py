"""Ground-anchored vertical structure (skysentry.detect.poles): what the zone takes and what it leaves."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry.detect.poles import GroundPoles, check_poles, zone_reference
from skysentry.errors import InvalidValueError

H, W = 120, 160


def _sky() -> np.ndarray:
    """Evidence of a quiet sky: below 1 noise level everywhere."""
    return np.random.default_rng(0).uniform(0.0, 0.9, (H, W)).astype(np.float32)


def _ground(rows: int = 30) -> np.ndarray:
    """The bottom ``rows`` rows are ground (outside the search mask)."""
    g = np.zeros((H, W), bool)
    g[H - rows :, :] = True
    return g


def _pole(z: np.ndarray, col: int, top: int, bottom: int, *, slope: float = 0.0, value: float = 4.0) -> None:
    for r in range(top, bottom + 1):
        z[r, int(round(col + slope * (r - top)))] = value


def test_a_mast_standing_on_the_ground_is_in_the_zone_with_its_lamp_head() -> None:
    z = _sky()
    _pole(z, 40, 30, H - 20)  # from row 30 down into the ground band (rows 90…119)
    z[27:31, 38:43] = 12.0  # the lamp head, wider than the pole
    zone = GroundPoles((H, W), _ground()).zone(z)
    assert zone is not None
    # (inside the mask and within 3 px of it: the ground beyond, where the evidence is 0, is not computed)
    assert zone[27:31, 38:43].all() and zone[30 : H - 30 + 3, 40].all()
    # 3 px around the structure and no further
    assert zone[24, 40] and not zone[23, 40] and not zone[60, 45]


def test_structure_that_floats_in_the_sky_is_left_alone() -> None:
    """A helicopter seen from behind (a vertical tail boom under a rotor), a compact aircraft and a
    vertical line longer than ``length`` that does not reach the ground: no zone."""
    z = _sky()
    _pole(z, 80, 20, 45)  # 26 px vertical, ends 45 rows above the ground band
    z[18:21, 70:91] = 6.0  # its rotor
    z[60:64, 120:124] = 15.0  # a compact target
    assert GroundPoles((H, W), _ground()).zone(z) is None


def test_short_and_horizontal_structure_on_the_ground_is_not_a_pole() -> None:
    """A run shorter than ``length`` that touches the ground, and a horizontal line (a wire, the
    horizon) along the ground's edge: not vertical structure."""
    z = _sky()
    _pole(z, 30, H - 30 - 10, H - 30)  # 11 px tall, its foot on the ground's top row
    z[H - 31, 50:150] = 5.0  # a wire along the horizon
    assert GroundPoles((H, W), _ground(), length=15).zone(z) is None
    # the same short post is a pole once the required length is below its height
    assert GroundPoles((H, W), _ground(), length=9).zone(z) is not None


def test_a_leaning_pole_stays_one_run() -> None:
    """One column every 10 rows (≈ 6°): the one-pixel widening keeps it a vertical run."""
    z = _sky()
    _pole(z, 60, 20, H - 25, slope=0.1)
    zone = GroundPoles((H, W), _ground()).zone(z)
    assert zone is not None and zone[20, 60]


def test_the_frame_bottom_anchors_without_a_mask() -> None:
    z = _sky()
    _pole(z, 100, 50, H - 1)
    assert GroundPoles((H, W), None).zone(z) is not None
    z2 = _sky()
    _pole(z2, 100, 50, H - 10)  # stops 9 rows above the bottom: floats
    assert GroundPoles((H, W), None).zone(z2) is None


def test_below_the_level_is_not_structure() -> None:
    z = _sky()
    _pole(z, 40, 30, H - 1, value=1.9)
    assert GroundPoles((H, W), _ground(), level=2.0).zone(z) is None
    assert GroundPoles((H, W), _ground(), level=1.5).zone(z) is not None


def test_apply_zeroes_the_evidence_in_the_zone_only() -> None:
    z = _sky()
    _pole(z, 40, 30, H - 1)
    z[27:31, 38:43] = 12.0
    z[60:64, 120:124] = 15.0
    e = z.copy()
    poles = GroundPoles((H, W), _ground())
    zone = poles.apply(e, z)
    assert zone is not None and poles.last_zone is zone
    assert (e[zone] == 0).all()
    np.testing.assert_array_equal(e[~zone], z[~zone])
    assert e[60:64, 120:124].min() == 15.0  # the target kept


@pytest.mark.parametrize(
    ("length", "level", "radius", "arg"),
    [
        (2, 2.0, 3, "pole_length"),
        (1002, 2.0, 3, "pole_length"),
        (15.5, 2.0, 3, "pole_length"),
        (True, 2.0, 3, "pole_length"),
        ("15", 2.0, 3, "pole_length"),
        (15, 0.0, 3, "pole_level"),
        (15, -1.0, 3, "pole_level"),
        (15, float("nan"), 3, "pole_level"),
        (15, float("inf"), 3, "pole_level"),
        (15, "abc", 3, "pole_level"),
        (15, 2.0, -1, "pole_radius"),
        (15, 2.0, 65, "pole_radius"),
        (15, 2.0, 1.5, "pole_radius"),
    ],
)
def test_bad_parameters_are_refused(length, level, radius, arg) -> None:
    with pytest.raises(InvalidValueError, match=arg):
        check_poles(length, level, radius)


def test_off_and_ground_shape() -> None:
    assert check_poles(None, 2.0, 3) == (None, 2.0, 3)
    with pytest.raises(InvalidValueError, match="ground"):
        GroundPoles((H, W), np.zeros((H, W + 1), bool))
    with pytest.raises(InvalidValueError, match="pole_length"):
        GroundPoles((H, W), None, length=None)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(6))
def test_zone_equals_a_scipy_reference_on_random_structure(seed: int) -> None:
    """Random frames with random vertical, leaning and floating lines, blobs and noise above the level
    (in the ground too): inside the mask (where the evidence is not 0 anyway) the zone equals the
    scipy.ndimage form of the same definition on the whole frame, pixel for pixel."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.0, 2.5, (H, W)).astype(np.float32)  # some noise pixels above the level of 2
    for _ in range(8):
        col, top = int(rng.integers(2, W - 2)), int(rng.integers(0, H - 20))
        bottom = int(rng.integers(top + 5, H))
        _pole(z, col, top, bottom, slope=float(rng.uniform(-0.12, 0.12)), value=float(rng.uniform(1.5, 9)))
    for _ in range(5):
        r, c = int(rng.integers(0, H - 5)), int(rng.integers(0, W - 5))
        z[r : r + 5, c : c + 5] = 8.0
    ground = _ground(int(rng.integers(0, 40)))
    length, radius = int(rng.choice([9, 15, 21])), int(rng.integers(0, 5))
    ours = GroundPoles((H, W), ground, length=length, level=2.0, radius=radius).zone(z)
    ours = np.zeros((H, W), bool) if ours is None else ours
    ref = zone_reference(z, ground, length=length, level=2.0, radius=radius)
    sky = ~ground
    assert (ref & sky).any()  # the cases hold anchored structure reaching into the sky
    np.testing.assert_array_equal(ours & sky, ref & sky)
