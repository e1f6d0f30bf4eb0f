"""Thresholds files written by ``skysentry calibrate`` and read by ``detect``, ``evaluate`` and ``watch``.

A light module (json and the standard library only; :mod:`skysentry.detect.config` for the detector's
fingerprint) so that the onboard side can read a file without importing the evaluator.

A thresholds file is JSON (strict: ``-inf`` is written as the string ``"-inf"``)::

    {"format": "skysentry-thresholds", "format_version": 1, "skysentry_version": "0.1.0",
     "datasets": [{"name": "dev", "path": "...", "sequences": 126, "hours": 0.36}, ...],
     "sequences": 131, "hours": 0.38, "far_per_hour": 1.0, "gap_s": 1.0, "margin": 3.0,
     "detector": {DetectorConfig.to_dict() without thresholds, mask, search_mask, polarity},
     "evaluate": {"polarity": "auto", "sky": "auto", "sky_margin": 4, "sky_ground": "auto", "border": 4,
                  "evidence_border": 2, "mask": null},
     "polarities": ["both", "bright"], "frame_rates": [30.0],
     "thresholds": {"greedy1": 0.61, "greedy2": 0.0123, "isd": 5.2, "baseline": 41.0},
     "in_sample": {...}, "cross_validation": {...} or null}

Threshold keys are the evaluator's rules (:data:`skysentry.evaluate.rules.ALL_RULES`); ``isd`` is on the
−log10 scale, i.e. the detector's ``isd_log10`` (:meth:`ThresholdsFile.detector_thresholds`).

**Compatibility.** A threshold only means something for the statistics it was calibrated on. A file is
refused (:class:`~skysentry.errors.InvalidValueError`, naming every differing field) when the detector
configuration in use differs from the file's ``detector``, when the detector's polarity is not one of the
file's ``polarities``, and (for ``evaluate``) when an evaluate option that changes the statistics differs
from the file's ``evaluate``; ``force=True`` (``--force-thresholds``) uses it anyway and returns the
differences so the caller can warn.

**Frame rate.** The detector's parameters count frames (the transition patch moves ≤ 1 px a frame,
the clutter background learns per frame, confirmation counts frames), so the same thresholds mean a
different false-alarm rate at another frame rate: the dev + real clips at 15 and 10 fps gave ≈ 8
false-alarm events an hour at the thresholds calibrated at 30 fps (docs/evaluation.md, "Robustness
to frame rate"). ``frame_rates`` (files from session 11 on) lists the calibration data's rates, and
:meth:`ThresholdsFile.frame_rate_mismatch` says when a source's rate is outside
:data:`FRAME_RATE_TOLERANCE` of all of them — a warning, not a refusal: the file is still the best
guess until the sensor is calibrated.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .._io import atomic_open, read_json
from ..errors import InputError, InvalidValueError

__all__ = [
    "EVALUATE_STAT_OPTIONS",
    "FORMAT",
    "FRAME_RATE_TOLERANCE",
    "FORMAT_VERSION",
    "SHIPPED_REAL",
    "ThresholdsFile",
    "detector_fingerprint",
    "load_shipped_thresholds",
    "load_thresholds",
    "shipped_thresholds_path",
    "thresholds_in_use",
    "write_thresholds",
]

#: A source's frame rate fits a file's when their ratio is within this factor (either way).
FRAME_RATE_TOLERANCE = 4.0 / 3.0
FORMAT = "skysentry-thresholds"
FORMAT_VERSION = 1
#: The shipped thresholds of the real-video profile (package data, re-made by scripts/calibrate_defaults.sh).
SHIPPED_REAL = "data/thresholds_real.json"
#: Options of ``skysentry evaluate`` that change the per-frame statistics (checked by ``evaluate``).
EVALUATE_STAT_OPTIONS = ("polarity", "sky", "sky_margin", "sky_ground", "border", "evidence_border", "mask")
_RULES = ("greedy1", "greedy2", "isd", "isd_log10", "baseline")
#: the values a file's threshold can take, per rule (the statistic's range; the file's "isd" is the
#: ISD's −log10 form, "baseline" the single-frame evidence maximum)
_FILE_RANGES = {
    "greedy1": (0.0, 1.0),
    "greedy2": (-1.0, 1.0),
    "isd": (0.0, math.inf),
    "isd_log10": (0.0, math.inf),
    "baseline": (0.0, math.inf),
}
_DETECTOR_RULE = {
    "greedy1": "greedy1",
    "greedy2": "greedy2",
    "isd": "isd_log10",
    "isd_log10": "isd_log10",
    "baseline": "baseline",
}
#: lowest value of each detector statistic (DetectorConfig's threshold ranges): where a -inf threshold goes
_STAT_LOW = {"greedy1": 0.0, "greedy2": -1.0, "isd_log10": 0.0, "baseline": 0.0}
_NOT_FINGERPRINT = ("thresholds", "mask", "search_mask", "polarity")


def _normalise(obj: Any) -> Any:
    """JSON round trip (tuples → lists) so two configurations compare as their files would."""
    return json.loads(json.dumps(obj, allow_nan=True))


def detector_fingerprint(config: Any) -> dict[str, Any]:
    """The fields of a :class:`~skysentry.detect.DetectorConfig` (or its ``to_dict()``) that change the
    statistics and are the same for every sequence: all but thresholds, masks and polarity."""
    d = config.to_dict() if hasattr(config, "to_dict") else dict(config)
    return _normalise({k: v for k, v in d.items() if k not in _NOT_FINGERPRINT})


def _encode(v: float) -> float | str:
    return v if math.isfinite(v) else ("-inf" if v < 0 else "inf")


def _decode(v: Any, where: str) -> float:
    if isinstance(v, str) and v in ("-inf", "inf"):
        return float(v)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise InputError(f"{where}: expected a finite number or '-inf', got {v!r}")
    return float(v)


def _diff(a: Any, b: Any, prefix: str) -> list[str]:
    """Differences ``key: file X, here Y`` between two JSON-like dicts."""
    out = []
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a:
                out.append(f"{prefix}{k}: not in the file, here {b[k]!r}")
            elif k not in b:
                out.append(f"{prefix}{k}: file {a[k]!r}, not here")
            elif a[k] != b[k]:
                fa, fb = json.dumps(a[k]), json.dumps(b[k])
                if len(fa) > 60 or len(fb) > 60:
                    out.append(f"{prefix}{k} differs")
                else:
                    out.append(f"{prefix}{k}: file {fa}, here {fb}")
    elif a != b:
        out.append(f"{prefix.rstrip('.')}: file {a!r}, here {b!r}")
    return out


@dataclass(frozen=True)
class ThresholdsFile:
    """A loaded thresholds file (``record`` is the whole JSON object)."""

    path: Path
    thresholds: dict[str, float]
    far_per_hour: float
    detector: dict[str, Any]
    evaluate: dict[str, Any]
    polarities: tuple[str, ...]
    record: dict[str, Any]

    def detector_thresholds(self) -> dict[str, float]:
        """Thresholds as :class:`~skysentry.detect.DetectorConfig` keys (``isd`` → ``isd_log10``; the
        single-frame ``baseline`` only for the real-video profile, whose detector declares it — the
        paper profile's single-frame statistic, the morphology maximum, is not a detector rule). A
        ``-inf`` threshold (no false alarm possible on the calibration data) becomes the lowest value of
        the rule's statistic: it declares on every frame."""
        paper = self.detector.get("profile") == "paper"
        out: dict[str, float] = {}
        for rule, h in self.thresholds.items():
            key = _DETECTOR_RULE.get(rule)
            if key is not None and not (paper and key == "baseline"):
                out[key] = h if math.isfinite(h) else _STAT_LOW[key]
        return out

    @property
    def frame_rates(self) -> tuple[float, ...]:
        """Frame rates (fps) of the calibration data; () for a file that does not record them."""
        return tuple(self.record.get("frame_rates") or ())

    def frame_rate_mismatch(self, fps: float | None) -> str | None:
        """A one-line warning when ``fps`` is outside :data:`FRAME_RATE_TOLERANCE` of every
        calibration frame rate; None when it fits, or when either side does not know its rate."""
        rates = self.frame_rates
        if fps is None or not rates or not (math.isfinite(fps) and fps > 0):
            return None
        if any(1.0 / FRAME_RATE_TOLERANCE <= fps / r <= FRAME_RATE_TOLERANCE for r in rates):
            return None
        shown = ", ".join(f"{r:g}" for r in rates)
        return (
            f"{self.path.name}: thresholds calibrated on {shown} fps footage, this source is {fps:g} fps: "
            "the detector counts frames, so its false-alarm rate changes with the frame rate "
            "(docs/evaluation.md, Robustness to frame rate); calibrate on footage of this sensor"
        )

    def differences(
        self, detector: Any, *, polarity: str | None = None, evaluate: Mapping[str, Any] | None = None
    ) -> list[str]:
        """Why this file does not fit a detector configuration (and evaluate options); [] if it does."""
        out = _diff(self.detector, detector_fingerprint(detector), "")
        if polarity is not None and self.polarities and polarity not in self.polarities:
            out.append(f"polarity: file {list(self.polarities)}, here {polarity!r}")
        if evaluate is not None:
            here = _normalise({k: evaluate.get(k) for k in EVALUATE_STAT_OPTIONS})
            there = {k: self.evaluate.get(k) for k in EVALUATE_STAT_OPTIONS}
            out += _diff(there, here, "evaluate.")
        return out

    def check(
        self,
        detector: Any,
        *,
        polarity: str | None = None,
        evaluate: Mapping[str, Any] | None = None,
        force: bool = False,
    ) -> list[str]:
        """Refuse (InvalidValueError) a file calibrated for another configuration unless ``force``;
        return the differences (empty when it fits)."""
        diff = self.differences(detector, polarity=polarity, evaluate=evaluate)
        if diff and not force:
            shown = "; ".join(diff[:4]) + (f"; and {len(diff) - 4} more" if len(diff) > 4 else "")
            raise InvalidValueError(
                f"{self.path}: thresholds calibrated with another detector configuration ({shown}); "
                "re-run `skysentry calibrate` with this configuration or pass --force-thresholds"
            )
        return diff


def load_thresholds(path: str | os.PathLike[str]) -> ThresholdsFile:
    """Read and validate a thresholds file (InputError naming the file on any problem)."""
    p = Path(path)
    try:
        data = read_json(p)
    except FileNotFoundError:
        raise InputError(f"{p}: no such thresholds file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: not a readable JSON thresholds file ({exc})") from None
    return _from_record(data, p)


def _from_record(data: Any, p: Path) -> ThresholdsFile:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f'{p}: not a skysentry thresholds file (expected "format": "{FORMAT}")')
    if data.get("format_version") != FORMAT_VERSION:
        raise InputError(
            f"{p}: format_version {data.get('format_version')!r} is not supported (expected {FORMAT_VERSION})"
        )
    for key, typ in (("thresholds", dict), ("detector", dict), ("evaluate", dict), ("polarities", list)):
        if not isinstance(data.get(key), typ):
            raise InputError(f"{p}: '{key}' missing or not a JSON {typ.__name__.replace('dict', 'object')}")
    th: dict[str, float] = {}
    for rule, v in data["thresholds"].items():
        if rule not in _RULES:
            raise InputError(f"{p}: thresholds: unknown rule {rule!r} (expected {', '.join(_RULES)})")
        th[rule] = _decode(v, f"{p}: thresholds[{rule}]")
        lo, hi = _FILE_RANGES[rule]
        if math.isfinite(th[rule]) and not lo <= th[rule] <= hi:
            # (±inf stay: a rule that never, or always, declares at the calibrated rate)
            raise InputError(
                f"{p}: thresholds[{rule}]: {th[rule]:g} is outside [{lo:g}, {hi:g}], the range of the "
                f"{rule} statistic"
            )
    if not th:
        raise InputError(f"{p}: thresholds: no rule")
    for key in ("gap_s", "margin"):  # the scoring options a file carries (evaluate --thresholds reads them)
        v = data.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0):
            raise InputError(f"{p}: {key!r} must be a finite number >= 0, got {v!r}")
    far = data.get("far_per_hour")
    if isinstance(far, bool) or not isinstance(far, int | float) or not math.isfinite(far) or far < 0:
        raise InputError(f"{p}: 'far_per_hour' must be a number >= 0, got {far!r}")
    if not all(isinstance(x, str) for x in data["polarities"]):
        raise InputError(f"{p}: 'polarities' must be a list of strings")
    rates = data.get("frame_rates")
    if rates is not None and (
        not isinstance(rates, list)
        or not all(
            isinstance(r, int | float) and not isinstance(r, bool) and math.isfinite(r) and r > 0 for r in rates
        )
    ):
        raise InputError(f"{p}: 'frame_rates' must be a list of positive numbers (fps), got {rates!r}")
    return ThresholdsFile(
        path=p,
        thresholds=th,
        far_per_hour=float(far),
        detector=data["detector"],
        evaluate=data["evaluate"],
        polarities=tuple(data["polarities"]),
        record=data,
    )


def _strict(obj: Any) -> Any:
    """Replace non-finite floats by None (NaN: undefined, e.g. the latency of a rule that detects none)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): _strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_strict(v) for v in obj]
    return obj


def write_thresholds(path: str | os.PathLike[str], record: Mapping[str, Any]) -> Path:
    """Write a thresholds record atomically (strict JSON: infinite thresholds as strings, other
    non-finite numbers as null)."""
    rec = _strict(json.loads(json.dumps(record, default=str)))
    rec["thresholds"] = {k: _encode(float(v)) for k, v in record["thresholds"].items()}
    _from_record(json.loads(json.dumps(rec, default=str)), Path(path))  # never write a file we cannot read
    text = json.dumps(rec, indent=2, allow_nan=False, default=str)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    return Path(path)


def shipped_thresholds_path() -> Path:
    """Path of the shipped real-video thresholds (package data; it may not exist in a development tree)."""
    return Path(str(resources.files("skysentry.detect").joinpath(SHIPPED_REAL)))


def thresholds_in_use(explicit: ThresholdsFile | None, detector: Any) -> ThresholdsFile | None:
    """The thresholds file behind a detector configuration: ``explicit`` (``--thresholds FILE``) when
    given, else the shipped file when the configuration is the real profile with exactly the shipped
    thresholds, else None (thresholds set by hand, or the paper profile's)."""
    if explicit is not None:
        return explicit
    if getattr(detector, "profile", None) != "real" or not getattr(detector, "thresholds", None):
        return None
    try:
        shipped = load_shipped_thresholds()
    except InputError:
        return None
    if shipped is None or dict(detector.thresholds) != shipped.detector_thresholds():
        return None
    return shipped


def load_shipped_thresholds() -> ThresholdsFile | None:
    """The shipped real-video thresholds, or None when the package has none."""
    p = shipped_thresholds_path()
    return load_thresholds(p) if p.is_file() else None
