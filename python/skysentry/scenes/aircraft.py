"""3-D vertex sets of the aircraft the renderer draws.

Each aircraft is a union of convex parts (fuselage, wing, tail surfaces), each part given by the eight
corners of a box in the body frame (x forward, y right, z down, metres, origin near the centre of
mass). The projection of a convex polytope is the convex hull of its projected vertices, so filling
the hull of each part's projected corners draws the exact silhouette of the vertex set.

Sizes: the Cessna 172 has an 11.0 m wing span and 8.3 m length (Section III of seed 000 names the
aircraft; the dimensions are the type's published ones). The ScanEagle-like camera aircraft has a 3.1 m
span and 1.55 m length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidValueError

__all__ = ["AircraftModel", "box_vertices", "cessna172", "get_aircraft", "scaneagle", "AIRCRAFT"]


def box_vertices(centre: tuple[float, float, float], size: tuple[float, float, float]) -> np.ndarray:
    """Return the 8 corners (8×3, metres) of an axis-aligned box with ``centre`` and ``size`` (x, y, z)."""
    c = np.asarray(centre, dtype=np.float64)
    h = np.asarray(size, dtype=np.float64) / 2.0
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return c + signs * h


@dataclass(frozen=True)
class AircraftModel:
    """An aircraft as a list of convex parts, each an (M, 3) vertex array in the body frame (metres)."""

    name: str
    parts: tuple[np.ndarray, ...]
    cruise_speed_mps: float

    @property
    def vertices(self) -> np.ndarray:
        """All vertices, stacked (K×3)."""
        return np.concatenate(self.parts, axis=0)

    @property
    def span_m(self) -> float:
        v = self.vertices
        return float(v[:, 1].max() - v[:, 1].min())

    @property
    def length_m(self) -> float:
        v = self.vertices
        return float(v[:, 0].max() - v[:, 0].min())


def cessna172() -> AircraftModel:
    """A Cessna 172-sized high-wing monoplane: 11.0 m span, 8.3 m length, cruise 60 m/s (≈ 117 kn)."""
    parts = (
        box_vertices((0.0, 0.0, 0.0), (8.3, 1.1, 1.5)),  # fuselage (nose at +4.15 m, tail at -4.15 m)
        box_vertices((0.9, 0.0, -0.85), (1.5, 11.0, 0.25)),  # high wing
        box_vertices((-3.65, 0.0, -0.2), (1.0, 3.4, 0.12)),  # horizontal tail
        box_vertices((-3.55, 0.0, -1.3), (1.2, 0.12, 1.3)),  # fin
        box_vertices((0.6, 0.0, 1.05), (0.4, 2.5, 0.6)),  # main landing gear (legs and wheels)
    )
    return AircraftModel("cessna172", parts, 60.0)


def scaneagle() -> AircraftModel:
    """A ScanEagle-like camera aircraft: 3.1 m span, 1.55 m length, cruise 25 m/s."""
    parts = (
        box_vertices((0.0, 0.0, 0.0), (1.55, 0.22, 0.22)),  # fuselage
        box_vertices((-0.2, 0.0, 0.0), (0.3, 3.1, 0.04)),  # swept wing (as its bounding slab)
        box_vertices((-0.3, 1.53, -0.12), (0.25, 0.03, 0.25)),  # winglets
        box_vertices((-0.3, -1.53, -0.12), (0.25, 0.03, 0.25)),
    )
    return AircraftModel("scaneagle", parts, 25.0)


AIRCRAFT = {"cessna172": cessna172, "scaneagle": scaneagle}


def get_aircraft(name: str) -> AircraftModel:
    """Look an aircraft model up by name (``'cessna172'`` or ``'scaneagle'``)."""
    try:
        return AIRCRAFT[name]()
    except (KeyError, TypeError):  # a list: TypeError (unhashable)
        raise InvalidValueError(
            f"unknown aircraft {name!r} (expected one of {', '.join(repr(k) for k in AIRCRAFT)})"
        ) from None
