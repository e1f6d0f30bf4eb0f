//! skysentry-core: pure-Rust core of skysentry, vision-based detect-and-avoid.
//!
//! Stages, each one module family, data flowing one way:
//! * detection (seed 000, James, Ford & Molloy): [`morphology`], [`hmm`], [`rules`], [`detector`];
//! * decision (seed 001, Bauer et al.): [`decide`];
//! * software-in-the-loop simulation: [`sim`].
//!
//! Safe Rust only; every fallible function returns [`error::CoreError`].

pub mod error;

// --- detection (seed 000) ---
pub mod defects;
pub mod detector;
pub mod hmm;
pub mod morphology;
pub mod motion;
pub mod parallel;
pub mod realvideo;
pub(crate) mod reduce;
pub mod registration;
pub mod rules;
pub mod simd;

// --- decision (seed 001) ---
pub mod decide;

// --- simulation (seed 001, Sections III-VI) ---
pub mod sim;

pub use error::{CoreError, CoreResult};
