//! Run-time CPU dispatch of the detection kernels (AVX-512 / AVX2 / baseline x86-64).
//!
//! The kernels of [`crate::morphology`], [`crate::hmm`] and [`crate::realvideo`] are written once as
//! plain, `#[inline(always)]` Rust loops that the compiler auto-vectorises. [`dispatch`] runs such a
//! kernel inside a function compiled for the best instruction set the CPU has, so the same source
//! becomes 512-bit (AVX-512: `x86-64-v4`), 256-bit (AVX2 + FMA: `x86-64-v3`) or 128-bit (SSE2, the
//! baseline `x86-64` target every build runs on) code. The target-feature functions and the CPU
//! detection come from the [`pulp`] crate (its `Simd::vectorize`), so this crate keeps
//! `unsafe_code = "forbid"`: the only `unsafe` is pulp's call of a `#[target_feature]` function
//! after `is_x86_feature_detected!` said yes.
//!
//! Results are bit-for-bit those of the baseline path: the kernels are element-wise (min, max,
//! add, multiply in a fixed order) or reduce in an explicit, fixed lane order, and Rust never
//! contracts `a·b + c` into an FMA on its own, so the wider code computes the very same
//! operations (tests force each level and compare).
//!
//! The level can be forced (tests, benchmarks, or to rule the SIMD paths out when debugging) with
//! [`force`] or the environment variable `SKYSENTRY_SIMD` = `baseline` | `avx2` | `avx512`, read
//! once; a forced level the CPU lacks falls back to the best it has below it.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level of the kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// The build target (x86-64 baseline: SSE2), no run-time dispatch.
    Baseline = 1,
    /// AVX2 + FMA (x86-64-v3).
    Avx2 = 2,
    /// AVX-512 F/BW/CD/DQ/VL (x86-64-v4).
    Avx512 = 3,
}

impl Level {
    /// Parse `baseline` / `avx2` / `avx512`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "baseline" | "scalar" | "sse2" => Some(Self::Baseline),
            "avx2" | "v3" => Some(Self::Avx2),
            "avx512" | "avx-512" | "v4" => Some(Self::Avx512),
            _ => None,
        }
    }
    /// The level's name (as [`Level::parse`] reads it).
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }
}

/// The best level this CPU supports.
pub fn detected() -> Level {
    static DETECTED: OnceLock<Level> = OnceLock::new();
    *DETECTED.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            if pulp::x86::V4::try_new().is_some() {
                return Level::Avx512;
            }
            if pulp::x86::V3::try_new().is_some() {
                return Level::Avx2;
            }
        }
        Level::Baseline
    })
}

/// 0 = not forced.
static FORCED: AtomicU8 = AtomicU8::new(0);

fn from_env() -> Option<Level> {
    static ENV: OnceLock<Option<Level>> = OnceLock::new();
    *ENV.get_or_init(|| {
        std::env::var("SKYSENTRY_SIMD")
            .ok()
            .and_then(|s| Level::parse(&s))
    })
}

/// Force the level of every later kernel call (`None`: back to automatic). Process-wide; a level the
/// CPU lacks gives the best one below it.
pub fn force(level: Option<Level>) {
    FORCED.store(level.map_or(0, |l| l as u8), Ordering::Relaxed);
}

/// The level the kernels run at now.
pub fn active() -> Level {
    let wanted = match FORCED.load(Ordering::Relaxed) {
        1 => Some(Level::Baseline),
        2 => Some(Level::Avx2),
        3 => Some(Level::Avx512),
        _ => from_env(),
    };
    let best = detected();
    wanted.map_or(best, |w| w.min(best))
}

struct Call<F>(F);

impl<R, F: FnOnce() -> R> pulp::WithSimd for Call<F> {
    type Output = R;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> R {
        (self.0)()
    }
}

/// Run `kernel` compiled for the [`active`] level. `kernel` and what it calls must be
/// `#[inline(always)]` down to the loops, or they keep the baseline code.
#[inline(always)]
pub fn dispatch<R>(kernel: impl FnOnce() -> R) -> R {
    dispatch_at(active(), kernel)
}

/// Run `kernel` at `level` (or the best level below it that the CPU has).
#[inline(always)]
pub fn dispatch_at<R>(level: Level, kernel: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if level >= Level::Avx512
            && let Some(s) = pulp::x86::V4::try_new()
        {
            return pulp::Simd::vectorize(s, Call(kernel));
        }
        if level >= Level::Avx2
            && let Some(s) = pulp::x86::V3::try_new()
        {
            return pulp::Simd::vectorize(s, Call(kernel));
        }
    }
    let _ = level;
    kernel()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_and_clamp() {
        for l in [Level::Baseline, Level::Avx2, Level::Avx512] {
            assert_eq!(Level::parse(l.name()), Some(l));
        }
        assert_eq!(Level::parse("sse9"), None);
        assert!(detected() >= Level::Baseline);
        assert_eq!(dispatch_at(Level::Avx512, || 41 + 1), 42);
        assert_eq!(dispatch_at(Level::Baseline, || 41 + 1), 42);
    }
}
