//! Software-in-the-loop simulator of seed 001 (Bauer et al., Sections III–VI; issue 4).
//!
//! * [`aircraft`]: Aerosonde 6-DoF (Beard & McLain 2012, Chapters 3–4, Appendix E.2 parameters);
//! * [`autopilot`]: successive loop closure and straight-line waypoint following (B&M Chapters 6, 10, 11);
//! * [`intruder`]: scalable 3-D vertex set (Fig. 4) or the Section VI rectangle, constant velocity;
//! * [`encounter`]: the Section IV geometry (β horizontal, α vertical, D_a = R_0 · scl · CPA in
//!   direction τ) and the closed-form closest point of approach;
//! * [`camera`]: pinhole eq. (1), earth → body → camera, pixelization, Δt sampling, ego-motion
//!   compensation of the centroid (optionally of the sizes), optional finite field of view;
//! * [`avoidance`]: the Section V turn towards the intruder to ±80°, hold, return to path;
//! * [`predict`]: the self-checking avoidance's predicted miss of each turn option;
//! * [`sizemeasure`]: the image size measures (the paper's bounding box, the largest extent);
//! * [`selfcheck`]: the `safe` profile's check of the turn once the turn's parallax gives the range;
//! * [`equipped`]: both aircraft equipped (the intruder decides and avoids too; right-of-way rule);
//! * [`metrics`]: minimum separation, NMAC and loss of well clear;
//! * [`wind`]: optional Dryden gusts (B&M Section 4.4) and the seeded generator;
//! * [`run`]: one encounter end to end ([`simulate_encounter`]) and the step-wise [`Simulation`].

pub mod aircraft;
pub mod autopilot;
pub mod avoidance;
pub mod camera;
pub mod encounter;
pub mod equipped;
pub mod intruder;
pub mod metrics;
pub mod predict;
pub mod run;
pub mod selfcheck;
pub mod sizemeasure;
pub mod wind;

pub use run::{
    EncounterConfig, EncounterResult, Sample, Simulation, adaptive_t_before, level_turn,
    simulate_encounter, simulate_encounter_json,
};
