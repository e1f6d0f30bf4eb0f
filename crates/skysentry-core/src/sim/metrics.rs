//! Per-encounter safety metrics: minimum separation, NMAC and loss of well clear.
//!
//! * NMAC: horizontal separation < 500 ft (152.4 m) and vertical < 100 ft (30.48 m) at the same time;
//! * loss of well clear (LoWC): horizontal < 2000 ft (609.6 m) and vertical < 250 ft (76.2 m)
//!   (the DAA well-clear cylinder used by DAIDALUS' default configuration).
//!
//! The trajectories are sampled at every integration step; the minimum 3-D separation of each step
//! is refined with the closed-form closest approach of the linearly interpolated relative motion over
//! the step, so a fast pass between two samples is not missed. The cylinder flags are evaluated at the
//! samples and at that interpolated closest point (resolution v_rel · dt, ≤ 3 m at 0.01 s).

/// Feet to metres.
pub const FT: f64 = 0.3048;
/// NMAC horizontal / vertical limits [m].
pub const NMAC_H: f64 = 500.0 * FT;
pub const NMAC_V: f64 = 100.0 * FT;
/// Well-clear horizontal / vertical limits [m].
pub const WC_H: f64 = 2000.0 * FT;
pub const WC_V: f64 = 250.0 * FT;

/// Running separation statistics between two trajectories.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeparationTracker {
    pub min_sep: f64,
    pub t_min: f64,
    pub min_h: f64,
    pub min_v_at_min_h: f64,
    pub nmac: bool,
    pub lowc: bool,
    last: Option<(f64, [f64; 3])>,
}

impl Default for SeparationTracker {
    fn default() -> Self {
        Self {
            min_sep: f64::INFINITY,
            t_min: f64::NAN,
            min_h: f64::INFINITY,
            min_v_at_min_h: f64::NAN,
            nmac: false,
            lowc: false,
            last: None,
        }
    }
}

impl SeparationTracker {
    /// Add the relative position `rel` (intruder − own, NED) at time `t`.
    pub fn push(&mut self, t: f64, rel: [f64; 3]) {
        let h = rel[0].hypot(rel[1]);
        let v = rel[2].abs();
        if h < NMAC_H && v < NMAC_V {
            self.nmac = true;
        }
        if h < WC_H && v < WC_V {
            self.lowc = true;
        }
        if h < self.min_h {
            self.min_h = h;
            self.min_v_at_min_h = v;
        }
        let d = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
        if d < self.min_sep {
            self.min_sep = d;
            self.t_min = t;
        }
        if let Some((t0, r0)) = self.last {
            let dt = t - t0;
            if dt > 0.0 {
                let w: [f64; 3] = std::array::from_fn(|i| (rel[i] - r0[i]) / dt);
                let ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
                if ww > 0.0 {
                    let s = (-(r0[0] * w[0] + r0[1] * w[1] + r0[2] * w[2]) / ww).clamp(0.0, dt);
                    let r: [f64; 3] = std::array::from_fn(|i| r0[i] + w[i] * s);
                    let dm = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
                    let (hm, vm) = (r[0].hypot(r[1]), r[2].abs());
                    self.nmac |= hm < NMAC_H && vm < NMAC_V;
                    self.lowc |= hm < WC_H && vm < WC_V;
                    if dm < self.min_sep {
                        self.min_sep = dm;
                        self.t_min = t0 + s;
                    }
                }
            }
        }
        self.last = Some((t, rel));
    }

    /// Merge another tracker's extremes (used to join "before avoidance" with the shadow).
    pub fn merged(&self, other: &SeparationTracker) -> SeparationTracker {
        let mut out = *self;
        if other.min_sep < out.min_sep {
            out.min_sep = other.min_sep;
            out.t_min = other.t_min;
        }
        if other.min_h < out.min_h {
            out.min_h = other.min_h;
            out.min_v_at_min_h = other.min_v_at_min_h;
        }
        out.nmac |= other.nmac;
        out.lowc |= other.lowc;
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn refines_between_samples() {
        let mut s = SeparationTracker::default();
        // relative motion passes 3 m from origin between samples at t=0 and t=1
        s.push(0.0, [-50.0, 3.0, 0.0]);
        s.push(1.0, [50.0, 3.0, 0.0]);
        assert!((s.min_sep - 3.0).abs() < 1e-12);
        assert!((s.t_min - 0.5).abs() < 1e-12);
        assert!(s.nmac && s.lowc);
        let mut far = SeparationTracker::default();
        far.push(0.0, [100.0, 0.0, 40.0]);
        assert!(!far.nmac && far.lowc);
    }
}
