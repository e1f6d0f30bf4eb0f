"""API half of the error contract (docs/errors.md): typed errors from Detector and HmmFilter, the
detector's threading rule, and the output-commit helpers of ``skysentry._io``."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skysentry._io import (
    atomic_dir,
    atomic_open,
    atomic_path,
    commit_outputs,
    csv_ready,
    public_message,
    read_json,
)
from skysentry.detect import Detector, DetectorConfig, HmmFilter
from skysentry.errors import DtypeError, InputError, InvalidValueError, ShapeError, StateError


@pytest.mark.parametrize("profile", ["paper", "real"])
@pytest.mark.parametrize("index", [-1, "bank size", 2**70, "a", 0.5, None, True])
def test_posterior_index_is_a_typed_error(index: object, profile: str) -> None:
    det = Detector((8, 8), profile=profile)
    if index == "bank size":
        index = det.n_filters  # one past the last filter (1 in the paper profile, 2 in the real one)
    with pytest.raises(InvalidValueError, match="index"):
        det.posterior(index)  # type: ignore[arg-type]
    hf = HmmFilter((8, 8))
    with pytest.raises(InvalidValueError, match="index"):
        hf.posterior(index)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="index"):
        hf.log_out(index)  # type: ignore[arg-type]


def test_posterior_of_a_bank_by_numpy_integer() -> None:
    det = Detector((8, 8), profile="paper", patch=["paper", "full"])
    assert det.posterior(np.int64(1)).shape == (8, 8)
    with pytest.raises(InvalidValueError, match=r"filter 2 out of range \(bank of 2\)"):
        det.posterior(2)


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"scale": 1e39}, "overflows float32"),
        ({"thresholds": {"greedy1": -1.0}}, "outside [0, 1]"),
        ({"thresholds": {"greedy1": 1.5}}, "outside [0, 1]"),
        ({"thresholds": {"greedy2": 1.01}}, "outside [-1, 1]"),
        ({"thresholds": {"isd": 2.0}}, "outside [0, 1]"),
        ({"thresholds": {"isd_log10": -0.5}}, "outside [0, inf]"),
    ],
)
def test_config_refuses_what_no_statistic_can_cross(kw: dict, needle: str) -> None:
    with pytest.raises(InvalidValueError) as exc:
        DetectorConfig(**kw)
    assert needle in str(exc.value)


def test_uint16_scale_overflow_refused_and_detector_not_poisoned() -> None:
    det = Detector((16, 16), profile="paper", scale=1e34)  # fine for uint8 (255e34), not uint16 (65535e34)
    rng = np.random.default_rng(0)
    with pytest.raises(InvalidValueError, match="uint16"):
        det.step(rng.integers(0, 65536, (16, 16)).astype(np.uint16))
    assert det.frame_index == 0
    r = det.step(rng.integers(0, 256, (16, 16)).astype(np.uint8))
    assert r.frame == 1 and np.isfinite([r.greedy1, r.greedy2, r.isd, r.isd_log10]).all()


def test_four_threads_on_one_detector_get_state_error_never_a_race() -> None:
    det = Detector((240, 320))
    frame = np.random.default_rng(1).integers(0, 256, (240, 320)).astype(np.uint8)
    ok: list[int] = []
    errors: list[BaseException] = []
    lock = threading.Lock()

    def work() -> None:
        for _ in range(15):
            try:
                det.step(frame)
                with lock:
                    ok.append(1)
            except BaseException as exc:  # noqa: BLE001 - everything is recorded and checked
                with lock:
                    errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(isinstance(e, StateError) and "one thread at a time" in str(e) for e in errors), errors
    assert len(ok) + len(errors) == 60
    assert det.frame_index == len(ok)  # every successful call counted once: no lost or doubled step
    # and the posterior is what the same frames give in one thread
    ref = Detector((240, 320))
    for _ in range(len(ok)):
        ref.step(frame)
    np.testing.assert_array_equal(det.posterior(), ref.posterior())


def test_commit_outputs_all_or_nothing(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "sub" / "b.csv"
    with pytest.raises(RuntimeError):
        with commit_outputs():
            with atomic_open(a) as fh:
                fh.write("a\n")
            with atomic_open(b) as fh:
                fh.write("b\n")
            assert not a.exists() and not b.exists()  # nothing appears before the end
            raise RuntimeError("the last output failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no file, no temporary, no folder
    with commit_outputs():
        with atomic_open(a) as fh:
            fh.write("a\n")
        with atomic_open(b) as fh:
            fh.write("b\n")
    assert a.read_text() == "a\n" and b.read_text() == "b\n"


def test_atomic_dir_and_reads_inside_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with commit_outputs(), atomic_dir(out) as d:
        with atomic_path(d / "video.bin") as tmp:  # inside a staged folder: renamed at once...
            tmp.write_bytes(b"x")
        assert (d / "video.bin").read_bytes() == b"x"  # ...so it can be read back before the end
        assert not out.exists()
    assert (out / "video.bin").read_bytes() == b"x"
    with pytest.raises(KeyboardInterrupt):
        with atomic_dir(out) as d:
            (d / "new.txt").write_text("new")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["video.bin"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_write_errors_name_the_users_path(tmp_path: Path) -> None:
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    with pytest.raises(InputError) as exc:
        with atomic_open(blocker / "b.csv", what="--detections") as fh:
            fh.write("never")
    assert str(exc.value).startswith(f"--detections: {blocker / 'b.csv'}: cannot write")
    with atomic_path(tmp_path / "c.png") as tmp:
        assert public_message(f"cannot save {tmp}") == f"cannot save {tmp_path / 'c.png'}"


def test_nested_output_sets_commit_with_the_outer_one(tmp_path: Path) -> None:
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    with pytest.raises(RuntimeError):
        with commit_outputs():
            with commit_outputs(), atomic_open(a) as fh:  # e.g. a library call that commits its own files
                fh.write("a")
            assert not a.exists()
            with atomic_open(b) as fh:
                fh.write("b")
            raise RuntimeError("later failure")
    assert list(tmp_path.iterdir()) == []


def test_read_json_fails_only_as_oserror_or_valueerror(tmp_path: Path) -> None:
    """Every way a JSON input can fail is an OSError or a ValueError, so one ``except`` at each reader
    names the file (a deep nesting used to escape as RecursionError, a traceback)."""
    good = tmp_path / "good.json"
    good.write_text('{"fps": 30, "deep": [[[1]]]}')
    assert read_json(good) == {"fps": 30, "deep": [[[1]]]}
    with pytest.raises(FileNotFoundError):
        read_json(tmp_path / "missing.json")
    with pytest.raises(OSError):
        read_json(tmp_path)  # a folder
    cases = {
        "syntax.json": b"{fps: 30}",
        "bytes.json": b"\xff\xfe\x00\x9c",
        "deep.json": b"[" * 100_000 + b"]" * 100_000,
        "deep_object.json": b'{"a": ' * 50_000 + b"1" + b"}" * 50_000,
        "long_int.json": b'{"fps": ' + b"9" * 5001 + b"}",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError) as info:
            read_json(tmp_path / name)
        assert type(info.value) is not RecursionError and "\n" not in str(info.value), name
    with pytest.raises(ValueError, match="nested too deeply"):
        read_json(tmp_path / "deep.json")


def test_csv_ready_blanks_nan_only() -> None:
    row = {"a": float("nan"), "b": np.float32("nan"), "c": np.float64(2.5), "d": float("-inf"), "e": "x", "f": 3}
    assert csv_ready(row) == {"a": "", "b": "", "c": 2.5, "d": float("-inf"), "e": "x", "f": 3}


def test_sizes_that_would_abort_the_process_are_typed_errors() -> None:
    """A failed allocation aborts the process (SIGABRT, nothing to catch), and an overflowing capacity
    panics: every size the core allocates by is bounded first (fuzzing found each of these)."""
    from skysentry import _core
    from skysentry.decide import Decider, DecisionConfig
    from skysentry.errors import ShapeError
    from skysentry.sim import EncounterConfig, simulate_encounter

    with pytest.raises(ShapeError, match="states"):
        Detector((40000, 40000), profile="paper")
    with pytest.raises(ShapeError, match="states"):
        HmmFilter((1, 2**31 - 1))
    for horizon in (10**9, 2**63):
        with pytest.raises(InvalidValueError, match="horizon: at most"):
            Decider(DecisionConfig(horizon=horizon))
    with pytest.raises(InvalidValueError, match="pool"):
        _core.pooled_max(np.ones((10, 10), np.float32), 2**62)
    with pytest.raises(InvalidValueError, match="pool"):
        _core.pooled_rules(np.ones((10, 10), np.float32), 10**9)
    with pytest.raises(InvalidValueError, match="norm_box"):
        _core.normalised_evidence(np.ones((30, 30), np.float32), box_size=10**9 + 1, floor_fraction=0.5, floor_min=0.1)
    # and the run lengths that hung or ran out of memory
    with pytest.raises(InvalidValueError, match="dt"):
        simulate_encounter(EncounterConfig(dt=1e-7))
    with pytest.raises(InvalidValueError, match="t_max"):
        _core.level_turn(20.0, 90.0, t_max=1e6)
    with pytest.raises(InvalidValueError, match="dt"):
        _core.level_turn(20.0, 90.0, dt=1e-300)
    assert _core.join_pool(10**6) is False  # (refused, like a pool that cannot be built)


def test_write_video_refuses_odd_sizes_instead_of_cropping(tmp_path: Path) -> None:
    """OpenCV's FFV1 writer crops an odd row or column silently (3×5 read back as 2×4)."""
    from skysentry.errors import ShapeError
    from skysentry.video import read_frames, write_video

    for shape in ((3, 5), (49, 64), (48, 65)):
        p = tmp_path / "odd.mkv"
        with pytest.raises(ShapeError, match="even sizes"):
            write_video(p, [np.zeros(shape, np.uint8)] * 2, 30.0)
        assert not p.exists()
    frame = (np.arange(48 * 64).reshape(48, 64) % 251).astype(np.uint8)
    write_video(tmp_path / "even.mkv", [frame] * 2, 30.0)
    back = list(read_frames(tmp_path / "even.mkv"))
    assert back[0].shape == (48, 64) and np.array_equal(back[0], frame)  # lossless, uncropped


def test_numpy_scalars_are_the_numbers_they_hold() -> None:
    """np.float32(0.01) as p_enter was refused with "must be a probability in [0, 1], got 0.0099…",
    np.int64(47) as norm_box with "must be an odd integer in [3, 1001], got np.int64(47)"."""
    from skysentry.detect.clutter import ClutterBackground

    c = DetectorConfig(p_enter=np.float32(0.01), norm_box=np.int64(47), scale=np.float32(1.0))
    assert type(c.p_enter) is float and c.p_enter == float(np.float32(0.01))
    assert type(c.norm_box) is int and c.norm_box == 47
    assert c.to_dict() == DetectorConfig(p_enter=float(np.float32(0.01)), norm_box=47, scale=1.0).to_dict()
    b = ClutterBackground((8, 8), alpha=np.float32(0.5), radius=np.int64(1), register=np.int32(0))
    assert (b.alpha, b.radius, b.register) == (0.5, 1, 0)
    with pytest.raises(InvalidValueError, match="p_enter"):  # the checks still apply to the value
        DetectorConfig(p_enter=np.float32(1.5))


def test_write_frames_stays_in_its_folder(tmp_path: Path) -> None:
    from skysentry.video import write_frames

    frames = [np.zeros((4, 6), np.uint8)]
    for prefix in ("../x_", "a/b_", None):
        with pytest.raises(InvalidValueError, match="prefix"):
            write_frames(tmp_path / "f", frames, prefix=prefix)  # type: ignore[arg-type]
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        write_frames(tmp_path / "file", frames)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
    assert [p.name for p in write_frames(tmp_path / "f", frames, prefix="k")] == ["k000000.png"]


@pytest.mark.parametrize("shape", [(float("inf"), 5), (30.7, 40.2), (True, 5), (24, 32, 1), "ab", None])
def test_shapes_are_two_integers(shape: object) -> None:
    """(inf, 5) was an OverflowError from int(), (30.7, 40.2) a silent (30, 40)."""
    from skysentry.errors import ShapeError

    for cls in (Detector, HmmFilter):
        with pytest.raises(ShapeError, match="shape"):
            cls(shape)  # type: ignore[arg-type]
    assert Detector((np.int64(24), 32), profile="paper").shape == (24, 32)


def _step_with_motion(profile: str, motion: object) -> None:
    Detector((20, 20), profile=profile).step(np.zeros((20, 20), np.uint8), motion=motion)  # type: ignore[arg-type]


def _clutter(shape: object) -> None:
    from skysentry.detect.clutter import ClutterBackground

    ClutterBackground(shape)  # type: ignore[arg-type]


def _sim() -> Any:
    import skysentry.sim

    return skysentry.sim


def _from_dict_rows() -> list[tuple[str, Callable[[], object], type[Exception], str]]:
    """``from_dict`` of a non-mapping was a TypeError ('NoneType' object is not iterable), of a mapping
    with an int and a str key one from sorting the unknown keys; every from_dict classmethod."""
    from skysentry.decide import DecisionConfig, ThresholdInputs
    from skysentry.scenes.config import SceneConfig, SequenceConfig
    from skysentry.sim import CampaignConfig, EncounterConfig
    from skysentry.sim.sample import SampleConfig
    from skysentry.sim.vision import VisionConfig
    from skysentry.sim.vision_campaign import VisionCampaignConfig

    classes = (
        (DetectorConfig, "config: unknown field(s) 1, a"),
        (DecisionConfig, "1: unknown DecisionConfig field"),
        (ThresholdInputs, "1: unknown ThresholdInputs field"),
        (EncounterConfig, "config: unknown parameter(s) 1, a"),
        (SampleConfig, "sample config: unknown parameter(s) 1, a"),
        (CampaignConfig, "campaign config: unknown parameter(s) 1, a"),
        (VisionConfig, "vision config: unknown parameter(s) 1, a"),
        (VisionCampaignConfig, "vision campaign config: unknown parameter(s) 1, a"),
        (SceneConfig, "SceneConfig: unknown field(s) 1, a"),
        (SequenceConfig, "SequenceConfig: unknown field(s) 1, a"),
    )
    rows: list[tuple[str, Callable[[], object], type[Exception], str]] = []
    for cls, unknown in classes:
        for bad in (None, [("a", 1)], 5):
            rows.append((f"{cls.__name__}.from_dict({bad!r})", lambda c=cls, b=bad: c.from_dict(b), InvalidValueError, "expected a"))
        rows.append((f"{cls.__name__}.from_dict(int key)", lambda c=cls: c.from_dict({1: 2, "a": 3}), InvalidValueError, unknown))
    return rows


def _camera_mount(extra: dict) -> None:
    from skysentry.onboard.camera import CameraMount

    CameraMount.from_dict({**CameraMount().to_dict(), **extra})


def _tracker(change: dict) -> None:
    from skysentry.imageparams import Camera, ImageParamsTracker

    ImageParamsTracker.from_dict({**ImageParamsTracker(Camera(focal_px=600.0, cx=1.0, cy=1.0)).to_dict(), **change})


def _extraction_json(text: object) -> None:
    from skysentry.imageparams import ExtractionConfig

    ExtractionConfig.from_json(text)  # type: ignore[arg-type]


def _rule_track(stat: object) -> None:
    from skysentry.evaluate import RuleTrack

    RuleTrack(stat, np.zeros(3), np.zeros(3))  # type: ignore[arg-type]


def _feed(measurement: object) -> None:
    from skysentry.sim import EncounterConfig, Simulation

    sim = Simulation(EncounterConfig(cpa=0.0))
    sim.next_sample()
    sim.feed(measurement)


def _camera_json(text: object) -> None:
    from skysentry.imageparams import Camera

    Camera.from_json(text)  # type: ignore[arg-type]


def _centred(camera: object) -> None:
    from skysentry.imageparams import ImageParams, to_camera_centred

    to_camera_centred(ImageParams(x=1.0, y=1.0, sx=1.0, sy=1.0, row=1, col=1, area=1, peak=1.0, ok=True), camera)  # type: ignore[arg-type]


def _make_sequence(shape: object, n: object, seed: object = 0) -> None:
    from skysentry.detect import make_sequence

    make_sequence(shape, n, seed=seed)  # type: ignore[arg-type]


def _with_at(v: float) -> np.ndarray:
    """A 5×5 float64 evidence of ones with ``v`` at (2, 3)."""
    z = np.ones((5, 5))
    z[2, 3] = v
    return z


def _evaluate_events() -> Any:
    import skysentry.evaluate.events

    return skysentry.evaluate.events


def _calibrate() -> Any:
    import importlib  # (skysentry.evaluate.calibrate is also the package's calibrate() function)

    return importlib.import_module("skysentry.evaluate.calibrate")


def _imageparams() -> Any:
    import skysentry.imageparams

    return skysentry.imageparams


def _report_video() -> Any:
    import skysentry.report.video

    return skysentry.report.video


def _clutter_update(z: object, dy: object = 0.0, *, kappa: object = None, mask: object = None, warm: bool = True) -> None:
    """``ClutterBackground.update`` of ``z`` after one frame (``warm``), or ``update_evidence`` with ``kappa``."""
    from skysentry.detect.clutter import ClutterBackground

    c = ClutterBackground((5, 5))
    if warm:
        c.update(np.ones((5, 5), np.float32))
    if kappa is None:
        c.update(z, dy)  # type: ignore[arg-type]
    else:
        c.update_evidence(z, dy, 0.0, kappa=kappa, cap=16.0, floor=0.0, mask=mask)  # type: ignore[arg-type]


def _from_thresholds(th: object, **kw: Any) -> None:
    from skysentry.decide import DecisionConfig, derive_thresholds

    DecisionConfig.from_thresholds(derive_thresholds() if th is ... else th, **kw)  # type: ignore[arg-type]


def _decide(kw: dict[str, float]) -> None:
    from skysentry.decide import Decider, DecisionConfig, decide_track

    config = DecisionConfig(**kw)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="x_LIM"):
        decide_track(np.arange(30.0), np.zeros(30), np.zeros(30), np.ones(30), np.ones(30), config=config)
    Decider(config)


def _states(own_pos: object) -> None:
    from skysentry.sim.core import ExplicitStates

    ExplicitStates(own_pos=own_pos, own_vel=(20, 0, 0), intruder_pos=(1000, 0, -300), intruder_vel=(-20, 0, 0))  # type: ignore[arg-type]


def _scenes() -> Any:
    import skysentry.scenes

    return skysentry.scenes


def _video() -> Any:
    import skysentry.video

    return skysentry.video


_FRAME = np.zeros((4, 4), np.uint8)


#: Wrong-typed arguments of the public API (found by fuzzing): each was an untyped TypeError,
#: ValueError, OverflowError, IndexError or AttributeError from deep inside. Rows: id, call,
#: expected error class, substring of its message.
WRONG_TYPED: list[tuple[str, Callable[[], object], type[Exception], str]] = [
    ("mask ragged", lambda: DetectorConfig(mask=[[1, 0], [1]]), ShapeError, "mask: expected a non-empty 2-D"),
    ("search_mask ragged", lambda: DetectorConfig(search_mask=[[1], [1, 0]]), ShapeError, "search_mask"),
    ("Detector mask ragged", lambda: Detector((2, 2), mask=[[1, 0], [1]]), ShapeError, "ragged"),
    ("from_dict mask ragged", lambda: DetectorConfig.from_dict({"mask": [[1, 0], [1]]}), ShapeError, "mask"),
    ("confirm (inf, 1)", lambda: DetectorConfig(confirm=(float("inf"), 1)), InvalidValueError, "confirm"),
    ("confirm {rule: (inf, 1)}", lambda: DetectorConfig(confirm={"isd": (1, float("inf"))}), InvalidValueError, "confirm[isd]"),
    ("DetectorConfig.from_dict None", lambda: DetectorConfig.from_dict(None), InvalidValueError, "config: expected a mapping"),  # type: ignore[arg-type]
    ("DetectorConfig.from_dict list", lambda: DetectorConfig.from_dict([("profile", "paper")]), InvalidValueError, "config: expected a mapping"),  # type: ignore[arg-type]
    ("DetectorConfig.from_dict int keys", lambda: DetectorConfig.from_dict({1: 2, "a": 3}), InvalidValueError, "unknown field(s) 1, a"),  # type: ignore[dict-item]
    *(
        (f"step motion {m!r} ({p})", lambda m=m, p=p: _step_with_motion(p, m), InvalidValueError, "motion")
        for p in ("real", "paper")
        for m in ("ab", 5, (1.0,), (1.0, 2.0, 3.0), (None, None), {"a": 1}, (1j, 0), (True, 0))
    ),
    ("ClutterBackground(None)", lambda: _clutter(None), ShapeError, "shape"),
    ("ClutterBackground((inf, 5))", lambda: _clutter((float("inf"), 5)), ShapeError, "shape"),
    ("ClutterBackground('ab')", lambda: _clutter("ab"), ShapeError, "shape"),
    *_from_dict_rows(),
    ("EncounterConfig states missing", lambda: _sim().EncounterConfig.from_dict({"states": {"own_pos": (0, 0, 0)}}), InvalidValueError, "states: missing parameter(s) own_vel, intruder_pos, intruder_vel"),
    ("CameraMount int key", lambda: _camera_mount({1: 2}), InputError, "unknown key(s) 1"),
    ("tracker from_dict camera None", lambda: _tracker({"camera": None}), InvalidValueError, "camera must be a mapping"),
    ("tracker from_dict camera keys", lambda: _tracker({"camera": {"f": 1.0}}), InvalidValueError, "camera must be a mapping"),
    ("tracker from_dict extraction keys", lambda: _tracker({"extraction": {"zz": 1}}), InvalidValueError, "extraction must be a mapping"),
    ("ExtractionConfig.from_json('x')", lambda: _extraction_json("x"), InvalidValueError, "ExtractionConfig JSON: not readable"),
    ("ExtractionConfig.from_json(None)", lambda: _extraction_json(None), InvalidValueError, "ExtractionConfig JSON: not readable"),
    ("RuleTrack(None, ...)", lambda: _rule_track(None), DtypeError, "RuleTrack: stat must be a numeric array, got NoneType"),
    ("RuleTrack('abc', ...)", lambda: _rule_track("abc"), DtypeError, "RuleTrack: stat must be a numeric array, got str"),
    ("RuleTrack(object array, ...)", lambda: _rule_track(np.array([None] * 3)), DtypeError, "dtype object"),
    ("Simulation.feed('abcd')", lambda: _feed("abcd"), InvalidValueError, "measurement: expected [x, y, sx, sy] or None"),
    ("Simulation.feed(5)", lambda: _feed(5), InvalidValueError, "measurement: expected [x, y, sx, sy] or None"),
    ("Simulation.feed(['a', 1, 1, 1])", lambda: _feed(["a", 1, 1, 1]), InvalidValueError, "measurement.x: must be a number"),
    # video: a path of None was a TypeError from Path(), fps '30' or None one from np.isfinite, frames
    # None one from enumerate(); fps=True wrote a 1 fps video (each refused before anything is written)
    ("read_frames(None)", lambda: list(_video().read_frames(None)), InvalidValueError, "path: expected a file or folder path, got NoneType"),
    ("read_frames(123)", lambda: list(_video().read_frames(123)), InvalidValueError, "path: expected a file or folder path, got int"),
    ("frame_count(None)", lambda: _video().frame_count(None), InvalidValueError, "path: expected a file or folder path"),
    ("write_video(None, ...)", lambda: _video().write_video(None, [_FRAME], 30.0), InvalidValueError, "path: expected a file or folder path"),
    *(
        (f"write_video(fps={fps!r})", lambda fps=fps: _video().write_video("x.mkv", [_FRAME], fps), InvalidValueError, "fps: must be a positive finite number")
        for fps in ("30", None, True, 10**400, float("nan"))
    ),
    ("write_video(frames=None)", lambda: _video().write_video("x.mkv", None, 30.0), InvalidValueError, "frames: expected an iterable of 2-D arrays, got NoneType"),
    ("write_frames(None, ...)", lambda: _video().write_frames(None, [_FRAME]), InvalidValueError, "folder: expected a file or folder path"),
    ("write_frames(frames=None)", lambda: _video().write_frames("f", None), InvalidValueError, "frames: expected an iterable"),
    # imageparams: Camera.from_json of non-JSON was a JSONDecodeError, of None a TypeError;
    # to_camera_centred(params, None) an AttributeError
    ("Camera.from_json('xx')", lambda: _camera_json("xx"), InvalidValueError, "Camera JSON: not readable"),
    ("Camera.from_json(None)", lambda: _camera_json(None), InvalidValueError, "Camera JSON: not readable"),
    ("to_camera_centred(p, None)", lambda: _centred(None), InvalidValueError, "camera must be a Camera, got NoneType"),
    # detect: load(None) was a TypeError from Path(); a patch offset of 2**63 an OverflowError from the
    # core, inf one from int(), -2**63 passed the core's abs() check; scales={1: 'a'} a KeyError
    ("DetectorConfig.load(None)", lambda: DetectorConfig.load(None), InvalidValueError, "path: expected a file path, got NoneType"),  # type: ignore[arg-type]
    ("DetectorConfig.save(None)", lambda: DetectorConfig().save(None), InvalidValueError, "path: expected a file path"),  # type: ignore[arg-type]
    *(
        (f"patch offset {o!r} ({p})", lambda o=o, p=p: Detector((20, 20), profile=p, patch={"offsets": [[o, 0]]}), InvalidValueError, needle)
        for p in ("paper", "real")
        for o, needle in ((2**63, "exceeds ±64"), (-(2**63), "exceeds ±64"), (65, "exceeds ±64"), (float("inf"), "integer [dr, dc] pairs"))
    ),
    ("scales={1: 'a'}", lambda: Detector((20, 20), scales={1: "a"}), InvalidValueError, "scales: expected increasing integer factors"),  # type: ignore[arg-type]
    # make_sequence(None, ...) was a TypeError from len(), n_frames=1.5 one from numpy, seed='x' one from SeedSequence
    ("make_sequence(None, 5)", lambda: _make_sequence(None, 5), ShapeError, "shape: expected (height, width)"),
    ("make_sequence(n_frames=1.5)", lambda: _make_sequence((20, 20), 1.5), InvalidValueError, "n_frames: must be an integer ≥ 1, got 1.5"),
    ("make_sequence(seed='x')", lambda: _make_sequence((20, 20), 3, seed="x"), InvalidValueError, "seed: expected a non-negative integer, got 'x'"),
    # ClutterBackground: evidence 'abc' or ragged was numpy's ValueError (complex dropped its imaginary
    # part), a motion of 'a' or None a TypeError, of 1e19 an OverflowError (i64), kappa='a' a
    # ValueError, a wrong-shaped mask on the first frame numpy's broadcast ValueError
    *(
        (f"ClutterBackground.update({z!r:.20})", lambda z=z: _clutter_update(z), InvalidValueError, "evidence: expected a 2-D array of real numbers")
        for z in ("abc", [[1.0], [1.0, 2.0]], np.ones((5, 5), complex))
    ),
    *(
        (f"ClutterBackground.update(dy={dy!r})", lambda dy=dy: _clutter_update(np.ones((5, 5), np.float32), dy), InvalidValueError, needle)
        for dy, needle in (("a", "motion: expected two numbers"), (None, "motion: expected two numbers"), (1e19, "motion: at most 1e+06 px"), (1e300, "motion: at most"))
    ),
    # NaN / inf evidence entered the background and stayed (a NaN background pixel for good)
    *(
        (
            f"ClutterBackground.{'update_evidence' if k else 'update'}({bad!r}, warm={warm})",
            lambda bad=bad, k=k, warm=warm: _clutter_update(_with_at(bad), kappa=k, warm=warm),
            InvalidValueError,
            "evidence: non-finite value",
        )
        for bad in (float("nan"), float("inf"), -float("inf"), 1e39)
        for k in (None, 0.5)
        for warm in (True, False)
    ),
    ("ClutterBackground.update_evidence(kappa='a')", lambda: _clutter_update(np.ones((5, 5), np.float32), kappa="a"), InvalidValueError, "kappa: must be a number, got 'a'"),
    ("ClutterBackground.update_evidence(dy=1e300)", lambda: _clutter_update(np.ones((5, 5), np.float32), 1e300, kappa=0.5), InvalidValueError, "motion: at most"),
    ("ClutterBackground.update_evidence first mask", lambda: _clutter_update(np.ones((5, 5), np.float32), kappa=0.5, mask=np.ones((3, 3), bool), warm=False), ShapeError, "mask: shape (3, 3) differs"),
    # decide: from_thresholds(None) was a TypeError, ({}) a KeyError, an unknown keyword a TypeError
    # from __init__; s_lim0=1e308 or sqrt_kfrv0_min=5e-324 gave x_LIM = inf at every step (never NC)
    ("from_thresholds(None)", lambda: _from_thresholds(None), InvalidValueError, "thresholds: expected a derive_thresholds() result, got NoneType"),
    ("from_thresholds({})", lambda: _from_thresholds({}), InvalidValueError, "thresholds: missing S_LIM0, min_sqrt_kfRV0"),
    ("from_thresholds(S_LIM0='a')", lambda: _from_thresholds({"S_LIM0": "a", "min_sqrt_kfRV0": 1.0}), InvalidValueError, "thresholds['S_LIM0']: expected a number"),
    ("from_thresholds(foo=1)", lambda: _from_thresholds(..., foo=1), InvalidValueError, "foo: unknown DecisionConfig field"),
    ("from_thresholds(rule='original') no max_r", lambda: _from_thresholds({"S_LIM0": 1.0, "min_sqrt_kfRV0": 1.0}, rule="original"), InvalidValueError, "thresholds: missing max_r"),
    *(
        (f"Decider({kw})", lambda kw=kw: _decide(kw), InvalidValueError, "config: x_LIM(k_b = 1) = inf is not finite")
        for kw in ({"s_lim0": 1e308}, {"sqrt_kfrv0_min": 5e-324})
    ),
    # scenes: koschmieder_transmission('a', …) was numpy's ValueError, (…, None) a TypeError, a NaN
    # range gave NaN and -1e308 inf; get_aircraft([]) a TypeError (unhashable); project_points of a list
    # a TypeError, of a 1-D array an IndexError, at Z = 0 inf; head_on_attitude(nan) a NaN matrix
    ("koschmieder_transmission('a', 1)", lambda: _scenes().koschmieder_transmission("a", 1.0), InvalidValueError, "range_m must be real numbers"),
    ("koschmieder_transmission(1, None)", lambda: _scenes().koschmieder_transmission(1.0, None), InvalidValueError, "visibility_m must be > 0, got None"),
    ("koschmieder_transmission(nan, 1000)", lambda: _scenes().koschmieder_transmission(float("nan"), 1000.0), InvalidValueError, "range_m must be finite and >= 0"),
    ("koschmieder_transmission(-1e308, 1e-300)", lambda: _scenes().koschmieder_transmission(-1e308, 1e-300), InvalidValueError, "range_m must be finite and >= 0"),
    ("get_aircraft([])", lambda: _scenes().get_aircraft([]), InvalidValueError, "unknown aircraft []"),
    ("project_points Z = 0", lambda: _scenes().project_points(np.array([[1.0, 1.0, 0.0]]), 600.0, 0.0, 0.0), InvalidValueError, "points_cam: a point has no finite projection"),
    ("project_points 1-D", lambda: _scenes().project_points(np.array([1.0, 1.0, 1.0]), 600.0, 0.0, 0.0), ShapeError, "points_cam must have shape (K, 3), got (3,)"),
    ("project_points f_px None", lambda: _scenes().project_points(np.ones((1, 3)), None, 0.0, 0.0), InvalidValueError, "f_px must be a finite number"),
    ("head_on_attitude(nan)", lambda: _scenes().head_on_attitude(float("nan")), InvalidValueError, "heading_offset_rad must be a finite number"),
    ("head_on_attitude('a')", lambda: _scenes().head_on_attitude("a"), InvalidValueError, "heading_offset_rad must be a finite number"),
    # sim: ExplicitStates(own_pos=None or 5) was a TypeError from len(); EncounterConfig(decision=None)
    # or autopilot=[1, 2] one from dict(); level_turn(20, 'x') a ValueError, a non-JSON autopilot value a
    # TypeError from json.dumps
    *(
        (f"ExplicitStates(own_pos={p!r})", lambda p=p: _states(p), InvalidValueError, f"states.own_pos: expected 3 values, got {p!r}")
        for p in (None, 5)
    ),
    ("EncounterConfig(decision=None)", lambda: _sim().EncounterConfig(decision=None), InvalidValueError, "decision: expected a mapping of parameter → value, got NoneType"),
    ("EncounterConfig(autopilot=[1, 2])", lambda: _sim().EncounterConfig(autopilot=[1, 2]), InvalidValueError, "autopilot: expected a mapping"),
    ("EncounterConfig(decision={'a': object()})", lambda: _sim().EncounterConfig(decision={"a": object()}), InvalidValueError, "decision: Object of type object is not JSON serializable"),
    ("level_turn(20, 'x')", lambda: _sim().level_turn(20.0, "x"), InvalidValueError, "delta_deg: must be a number, got 'x'"),
    # an int beyond float's range: float(10**400) and math.isfinite(10**400) raised OverflowError in every
    # check below (skysentry._numbers.real_number takes it as ±inf, which the finiteness checks refuse)
    ("Detector.step(motion=(10**400, 0))", lambda: _step_with_motion("real", (10**400, 0)), InvalidValueError, "motion: must be finite"),
    ("ClutterBackground.update(dy=10**400)", lambda: _clutter_update(np.ones((5, 5), np.float32), 10**400), InvalidValueError, "motion: must be finite"),
    ("ClutterBackground.update_evidence(kappa=10**400)", lambda: _clutter_update(np.ones((5, 5), np.float32), kappa=10**400), InvalidValueError, "kappa: must be finite"),
    ("gap_frames(10**400, 30)", lambda: _evaluate_events().gap_frames(10**400, 30.0), InvalidValueError, "gap_s must be a finite number"),
    ("check_far(-10**400)", lambda: _calibrate().check_far(-(10**400)), InvalidValueError, "--far: false-alarm rate must be a finite number"),
    ("head_on_attitude(10**400)", lambda: _scenes().head_on_attitude(10**400), InvalidValueError, "heading_offset_rad must be a finite number"),
    ("project_points(f_px=10**400)", lambda: _scenes().project_points(np.ones((1, 3)), 10**400, 0.0, 0.0), InvalidValueError, "f_px must be a finite number"),
    ("euler_to_rotation(10**400, 0, 0)", lambda: _imageparams().euler_to_rotation(10**400, 0.0, 0.0), InvalidValueError, "roll must be finite"),
    ("OverlayVideoWriter(fps=10**400)", lambda: _report_video().OverlayVideoWriter("x.webm", fps=10**400), InvalidValueError, "fps must be a positive number"),
    ("level_turn(autopilot={'phi_max_deg': object()})", lambda: _sim().level_turn(20.0, autopilot={"phi_max_deg": object()}), InvalidValueError, "autopilot: Object of type object"),
]


@pytest.mark.parametrize(("call", "exc", "needle"), [r[1:] for r in WRONG_TYPED], ids=[r[0] for r in WRONG_TYPED])
def test_wrong_typed_arguments_are_typed_errors(call: Callable[[], object], exc: type[Exception], needle: str) -> None:
    with pytest.raises(exc) as info:
        call()
    assert needle in str(info.value)


def test_motion_takes_two_numbers_of_any_numeric_type() -> None:
    det = Detector((20, 20))
    frame = np.zeros((20, 20), np.uint8)
    assert det.step(frame, motion=np.array([1.5, 0.5])).motion == (1.5, 0.5)  # type: ignore[arg-type]
    assert det.step(frame, motion=(np.float32(1.0), np.int64(2))).motion == (1.0, 2.0)


def test_real_number_takes_real_numbers_only() -> None:
    """The one "is it a real number" test of the argument checks: ints, floats and numpy's scalars as
    Python floats; bools, strings, complex and None refused; an int beyond float's range as ±inf."""
    from skysentry._numbers import real_number

    for v, want in ((3, 3.0), (-2.5, -2.5), (np.float32(1.5), 1.5), (np.int64(7), 7.0), (float("nan"), None)):
        got = real_number(v)
        if want is None:
            assert got is not None and np.isnan(got)
        else:
            assert got == want and type(got) is float
    assert real_number(10**400) == float("inf") and real_number(-(10**400)) == float("-inf")
    for v in (True, np.bool_(False), "1", 1 + 0j, np.complex128(1), None, [1.0], np.array(1.0)):
        assert real_number(v) is None, v
