"""Encounter scenarios in the DAIDALUS ``.daa`` layout (NASA DAIDALUS, ``Scenarios/*.daa``).

Layout: a header row ``NAME, sx, sy, sz, vx, vy, vz, time`` (Euclidean; ``x, y, z`` are accepted
too), a units row (``unitless, [m], [m], [ft], [knot], [knot], [fpm], [s]`` ...), then one row per
aircraft state, the own craft first at each time. Axes as DAIDALUS: x east, y north, z up; we map
them to NED as north = y, east = x, down = −z. Only the first time step is used (both aircraft then
fly straight lines). Geodetic files (``lat, lon, alt``) are rejected with a clear message.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path

from .. import _core
from .._io import atomic_open, check_regular_file
from ..errors import InputError
from .core import EncounterConfig, ExplicitStates

__all__ = ["DaaScenario", "encounter_scenario", "read_daa", "write_daa"]

_LEN = {"[m]": 1.0, "[km]": 1000.0, "[ft]": 0.3048, "[nmi]": 1852.0, "[NM]": 1852.0}
_SPD = {"[m/s]": 1.0, "[mps]": 1.0, "[knot]": 1852.0 / 3600.0, "[kn]": 1852.0 / 3600.0, "[kts]": 1852.0 / 3600.0,
        "[fpm]": 0.3048 / 60.0, "[ft/min]": 0.3048 / 60.0, "[km/h]": 1000.0 / 3600.0}  # fmt: skip
_TIME = {"[s]": 1.0, "[min]": 60.0}


@dataclass(frozen=True)
class DaaScenario:
    """Own and intruder names and straight-line NED states (m, m/s) at time ``time`` [s]."""

    own_name: str
    intruder_name: str
    states: ExplicitStates
    time: float = 0.0


def _unit(table: dict[str, float], u: str, col: str, path: Path) -> float:
    u = u.strip()
    if u not in table:
        raise InputError(f"{path}: unknown unit {u!r} for column {col!r} (expected one of {', '.join(table)})")
    return table[u]


#: magnitudes a .daa row may hold, in SI units after the units row: positions [m], velocities [m/s],
#: time [s]
_LIMITS = {"s": 1e7, "v": 1e4, "t": 1e6}


def read_daa(path: str | os.PathLike[str]) -> DaaScenario:
    """Read the first time step of a ``.daa`` file (own craft = first row)."""
    p = Path(path)
    try:
        check_regular_file(p)  # (a FIFO would block the read: a hang)
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text .daa file (undecodable bytes)") from None
    rows = [r for r in csv.reader(ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#"))]
    if len(rows) < 4:
        raise InputError(f"{p}: expected a header row, a units row and at least two aircraft rows")
    header = [h.strip().lower() for h in rows[0]]
    if "lat" in header or "lon" in header:
        raise InputError(f"{p}: geodetic (lat, lon, alt) files are not supported; use Euclidean sx, sy, sz")
    alias = {"x": "sx", "y": "sy", "z": "sz"}
    header = [alias.get(h, h) for h in header]
    need = ["name", "sx", "sy", "sz", "vx", "vy", "vz", "time"]
    missing = [n for n in need if n not in header]
    if missing:
        raise InputError(f"{p}: header lacks column(s) {', '.join(missing)} (expected NAME, sx, sy, sz, vx, vy, vz, time)")
    idx = {n: header.index(n) for n in need}
    units = [u.strip() for u in rows[1]]
    if len(units) < len(header):
        raise InputError(f"{p}: units row has {len(units)} entries for {len(header)} columns")
    scale = {
        **{c: _unit(_LEN, units[idx[c]], c, p) for c in ("sx", "sy", "sz")},
        **{c: _unit(_SPD, units[idx[c]], c, p) for c in ("vx", "vy", "vz")},
        "time": _unit(_TIME, units[idx["time"]], "time", p),
    }
    data = []
    for line_no, r in enumerate(rows[2:], start=3):
        if len(r) < len(header):
            raise InputError(f"{p}: line {line_no}: expected {len(header)} fields, got {len(r)}")
        try:
            vals = {c: float(r[idx[c]]) * scale[c] for c in need if c != "name"}
        except ValueError:
            raise InputError(f"{p}: line {line_no}: a numeric field is not a number") from None
        for c, v in vals.items():
            if v != v or v in (float("inf"), float("-inf")):
                raise InputError(f"{p}: line {line_no}: {c} is not finite")
            # an encounter of this simulator: within 10⁷ m (beyond, a 300-digit closest approach, not a
            # scenario), speeds below 10⁴ m/s, times within 10⁶ s
            lim = _LIMITS[c[0] if c != "time" else "t"]
            if abs(v) > lim:
                raise InputError(f"{p}: line {line_no}: {c} = {v:.3g} is beyond ±{lim:g} (SI units)")
        data.append((r[idx["name"]].strip(), vals))
    t0 = data[0][1]["time"]
    first = [d for d in data if d[1]["time"] == t0]
    if len(first) < 2:
        raise InputError(f"{p}: need the own craft and one intruder at the first time {t0}")
    names = sorted({d[0] for d in data})
    if len(first) > 2 or len(names) > 2:
        raise InputError(f"{p}: {len(names)} aircraft ({', '.join(names)}); simulate flies the own craft and one intruder")
    if first[0][0] == first[1][0]:
        raise InputError(f"{p}: own craft and intruder have the same name {first[0][0]!r}")

    def ned(v: dict[str, float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        return (v["sy"], v["sx"], -v["sz"]), (v["vy"], v["vx"], -v["vz"])

    op, ov = ned(first[0][1])
    ip, iv = ned(first[1][1])
    return DaaScenario(first[0][0], first[1][0], ExplicitStates(own_pos=op, own_vel=ov, intruder_pos=ip, intruder_vel=iv), t0)


def write_daa(path: str | os.PathLike[str], scenario: DaaScenario) -> None:
    """Write a two-aircraft ``.daa`` file (SI units) atomically."""
    s = scenario.states
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["NAME", "sx", "sy", "sz", "vx", "vy", "vz", "time"])
        w.writerow(["unitless", "[m]", "[m]", "[m]", "[m/s]", "[m/s]", "[m/s]", "[s]"])
        for name, pos, vel in ((scenario.own_name, s.own_pos, s.own_vel), (scenario.intruder_name, s.intruder_pos, s.intruder_vel)):
            w.writerow([name, repr(pos[1]), repr(pos[0]), repr(-pos[2]), repr(vel[1]), repr(vel[0]), repr(-vel[2]), repr(scenario.time)])


def encounter_scenario(config: EncounterConfig, *, own_name: str = "Ownship", intruder_name: str = "Intruder") -> DaaScenario:
    """The straight lines of an encounter (Section IV geometry or explicit states) as a scenario at t = 0."""
    d = json.loads(_core.straight_lines_json(config.to_json()))
    st = ExplicitStates(
        own_pos=tuple(d["own_pos"]), own_vel=tuple(d["own_vel"]),
        intruder_pos=tuple(d["intruder_pos"]), intruder_vel=tuple(d["intruder_vel"]),
    )  # fmt: skip
    return DaaScenario(own_name, intruder_name, st, 0.0)
