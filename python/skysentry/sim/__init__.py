"""skysentry.sim — software-in-the-loop simulator and the Table I campaign of seed 001.

The Aerosonde 6-DoF, autopilot, camera, decision (``skysentry.decide``'s core) and avoidance run in the
Rust core, one call per encounter; this package configures, runs and collects them.
"""

from __future__ import annotations

from .campaign import (
    VARIANTS,
    CampaignConfig,
    build_grid,
    load_results,
    run_campaign,
    summarize,
    write_summary,
)
from .core import (
    AvoidanceConfig,
    CameraConfig,
    EncounterConfig,
    EncounterResult,
    ExplicitStates,
    Simulation,
    aerosonde_parameters,
    level_turn,
    simulate_encounter,
)

__all__ = [
    "VARIANTS",
    "AvoidanceConfig",
    "CameraConfig",
    "CampaignConfig",
    "EncounterConfig",
    "EncounterResult",
    "ExplicitStates",
    "Simulation",
    "aerosonde_parameters",
    "build_grid",
    "level_turn",
    "load_results",
    "run_campaign",
    "simulate_encounter",
    "summarize",
    "write_summary",
]
