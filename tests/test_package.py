"""Package-level checks: public API, error hierarchy, CLI wiring."""

from __future__ import annotations

import subprocess
import sys

import pytest

import skysentry
from skysentry import errors
from skysentry._io import atomic_open


def test_version_matches_native_module() -> None:
    from skysentry import _core

    assert skysentry.__version__ == _core.__version__
    assert skysentry.__version__.count(".") == 2


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [
        (errors.ShapeError, ValueError),
        (errors.InvalidValueError, ValueError),
        (errors.DtypeError, TypeError),
        (errors.StateError, RuntimeError),
        (errors.InputError, OSError),
    ],
)
def test_error_hierarchy(cls: type[Exception], builtin: type[Exception]) -> None:
    assert issubclass(cls, errors.SkysentryError)
    assert issubclass(cls, builtin)


def test_atomic_open_leaves_nothing_on_failure(tmp_path) -> None:
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError), atomic_open(target) as fh:
        fh.write("partial")
        raise RuntimeError("boom")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []
    with atomic_open(target) as fh:
        fh.write("whole")
    assert target.read_text() == "whole"


def test_cli_help_and_unknown_command() -> None:
    ok = subprocess.run([sys.executable, "-m", "skysentry.cli", "--help"], capture_output=True, text=True)
    assert ok.returncode == 0
    assert "skysentry" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "skysentry.cli", "no-such-command"], capture_output=True, text=True)
    assert bad.returncode != 0
    assert "invalid choice" in bad.stderr


def test_atomic_open_honours_umask(tmp_path) -> None:
    import os

    target = tmp_path / "report.html"
    old = os.umask(0o022)
    try:
        with atomic_open(target) as fh:
            fh.write("x")
    finally:
        os.umask(old)
    assert (target.stat().st_mode & 0o777) == 0o644


def test_top_level_api_is_the_stage_api() -> None:
    from skysentry import decide, detect

    assert skysentry.Detector is detect.Detector
    assert skysentry.DetectorConfig is detect.DetectorConfig
    assert skysentry.Decider is decide.Decider
    assert skysentry.derive_thresholds is decide.derive_thresholds
    assert set(skysentry.__all__) <= set(dir(skysentry))


def test_bench_lists_every_stage_benchmark() -> None:
    r = subprocess.run([sys.executable, "-m", "skysentry.cli", "bench", "--help"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "detect" in r.stdout and "campaign" in r.stdout
