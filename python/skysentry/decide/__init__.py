"""skysentry.decide — image-parameter collision decision of Bauer et al. (seed 001, issue 3).

From the intruder's image centroid ``(x, y)`` and size ``(S_x, S_y)`` alone decide collision (C) or
non-collision (NC): :func:`derive_thresholds` selects the thresholds of Section V, :class:`RateEstimator`
estimates the rates, :class:`Decider` / :func:`decide_track` decide. The numerics live in the Rust core.
"""

from __future__ import annotations

from .decider import (
    STATE_NAMES,
    Decider,
    DecisionConfig,
    DecisionStep,
    DecisionTimeline,
    RateEstimator,
    decide_track,
)
from .thresholds import (
    TABLE1_SIZES,
    IntruderClass,
    ThresholdInputs,
    Thresholds,
    cpa_c_eq10,
    cpa_eq3,
    cpa_nc_coefficient_eq12,
    cpa_nc_eq12,
    delta_t_pixel_eq9,
    derive_thresholds,
    dv_minus,
    dv_plus,
    eq2_params,
    focal_length_from_printed,
    k_b_eq7,
    k_eq6,
    m_max_txdel,
    pinhole_eq1,
    r_eq9,
    r_v0_eq6,
    speed_bounds,
    t_cdec_eq8,
    table1_speeds,
    time_to_collision,
    vi0,
    x_lim_eq10,
    x_lim_modified,
)

__all__ = [
    "STATE_NAMES",
    "TABLE1_SIZES",
    "DecisionConfig",
    "DecisionStep",
    "DecisionTimeline",
    "Decider",
    "IntruderClass",
    "RateEstimator",
    "ThresholdInputs",
    "Thresholds",
    "cpa_c_eq10",
    "cpa_eq3",
    "cpa_nc_coefficient_eq12",
    "cpa_nc_eq12",
    "decide_track",
    "delta_t_pixel_eq9",
    "derive_thresholds",
    "dv_minus",
    "dv_plus",
    "eq2_params",
    "focal_length_from_printed",
    "k_b_eq7",
    "k_eq6",
    "m_max_txdel",
    "pinhole_eq1",
    "r_eq9",
    "r_v0_eq6",
    "speed_bounds",
    "t_cdec_eq8",
    "table1_speeds",
    "time_to_collision",
    "vi0",
    "x_lim_eq10",
    "x_lim_modified",
]
