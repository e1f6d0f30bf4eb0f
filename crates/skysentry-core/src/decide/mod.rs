//! Image-parameter collision decision of seed 001 (Bauer et al., issue 3).
//!
//! From the intruder's image centroid `(x, y)` and image size `(S_x, S_y)` alone, decide collision
//! (C) or non-collision (NC) early enough to avoid.
//!
//! * [`geometry`]: pinhole relations eq. (1)–(3), `t_TC = S / (dS/dt)`, `R_V`, `k` (eq. 6), `k_b` (eq. 7);
//! * [`sizespeed`]: the intruder size–speed curves eq. (4)–(5) and Table I's speed columns;
//! * [`thresholds`]: the non-heuristic threshold selection of Sections II and V, eq. (8)–(12);
//! * [`perspective`]: perspective-corrected size rates (an option of the decision, issue 13);
//! * [`rates`]: the moving-horizon quadratic rate estimator of Section V;
//! * [`decision`]: the streaming decision logic ([`Decider`]).
//!
//! Sign convention: the paper's `t` in `t_TC` is the time to collision (it goes to zero) while the
//! rates are taken with respect to real time `s`. With `V_z < 0` for a closing intruder, `R_V < 0`
//! and `-f k R_V0 > 0`; this module works with the positive magnitude `K = f k |R_V0|` throughout.

pub mod decision;
pub mod geometry;
pub mod perspective;
pub mod rates;
pub mod sizespeed;
pub mod thresholds;

pub use decision::{
    Decider, DecisionConfig, DecisionState, DecisionStep, SizeRates, SizeRule, XLimRule,
};
pub use rates::QuadraticRate;
pub use thresholds::{ThresholdInputs, Thresholds, derive_thresholds};
