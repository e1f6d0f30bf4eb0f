//! The `safe` avoidance profile: fly the turn `checked` chooses at the decision ([`super::predict`];
//! the paper's turn unless the mirror is predicted safer for the plausible sizes), then check it
//! against its mirror once the turn itself has made the intruder's range observable.
//!
//! Why not decide at the C decision: one image gives the geometry only per unit intruder size W
//! ([`super::predict`]: a small slow intruder close by and a large fast one far away give the same
//! image). On Table I the option each hypothesis prefers changes with W — the induced NMACs of the
//! paper's turn are large fast intruders for which the mirror turn is right, while for the small
//! slow ones that look the same the paper's turn is right (measured, docs/campaign-table1.md: a
//! choice at the decision from the true W gives 0 induced and 0 new NMACs; from the size–speed prior
//! alone at best 14 induced, or 4 new NMACs). The own craft's turn is a manoeuvre of known
//! acceleration (≈ 1 g at 45° bank), and its parallax on the line of sight depends on the range:
//! the classic observability of bearings-only target motion analysis. So:
//!
//! 1. at the C decision, start that turn and keep the decision's geometry per unit size
//!    ([`Snapshot`]: line of sight, its rate, range per unit size and its rate, own position and
//!    velocity);
//! 2. at each check time ([`CHECK_DELAYS_S`] after the decision), fit the size: for every size
//!    hypothesis W of the grid ([`super::predict::size_grid`]) the intruder is a straight line from
//!    the decision's state, W ρ u at W (ρ̇ u + ρ u̇) + v_own; its line of sight seen from the own
//!    craft's *flown* positions since the decision is compared with the measured one (mean squared
//!    error in pixels, [`los_residual`]); the best-fitting W wins ([`fit_size`]). The whole grid,
//!    not only the sizes the size–speed prior finds plausible at the decision: the prior rests on
//!    the image size rate, which the measured size distorts (Table I, R = 60 m, 205 m/s, CPA 20,
//!    β = −50°: every W above 35 m implies a speed below the band of its size, while the lines of
//!    sight flown fit W ≈ 97 m best; restricted to the prior the fit took 35 m and kept the turn
//!    into an NMAC, 123 m against 834 m without avoidance), and the parallax measures the range
//!    directly;
//! 3. with that W, predict from the current state the closest approach of continuing the turn and
//!    of reversing it (same ±80° tracking to the other side, the course rate starting from the
//!    current bank with a first-order roll response of [`ROLL_TAU_S`]);
//! 4. reverse when the reversal is predicted to avoid an NMAC that continuing does not, or both
//!    predict the same NMAC outcome and the reversal keeps more separation — and in either case the
//!    reversal's predicted separation is at least [`CHECK_MIN_SEP_M`] (one NMAC radius at both
//!    checks: a reversal is flown only when it is predicted to clear the NMAC cylinder, not merely
//!    to end closer to its edge) — a floor that applies only within [`CHECK_FLOOR_RANGE_M`] of the
//!    fitted range. Near the own craft its own manoeuvre (the roll reversal, the ±80° bearing hold,
//!    which the prediction flies only approximately) dominates the relative motion and the model
//!    errs by tens of metres; a far intruder that is still predicted to come within the NMAC
//!    cylinder is a fast one, whose straight line dominates, and there the floor only delays the
//!    reversal past the point where it helps. At most one reversal; the paper's return to path
//!    follows as usual.

use super::predict::{
    LosGeometry, NMAC_H, Option3, OwnKinematics, geometry_from_state, predict, size_grid,
};

/// Check times after the C decision [s].
pub const CHECK_DELAYS_S: [f64; 2] = [2.0, 3.0];
/// Smallest predicted separation of the reversal that the check at the same index accepts [m]:
/// the NMAC radius at both (session 8; sessions 6–7: 1.5 NMAC radii at the first check and none at
/// the second — with the perspective-corrected decision's later C the first refused reversals
/// predicted to clear the cylinder by 20–60 m and the second took ones predicted to stay inside it,
/// 4 induced NMACs on Table I; docs/campaign-table1.md, "The checks' floor, session 8").
pub const CHECK_MIN_SEP_M: [f64; 2] = [NMAC_H, NMAC_H];
/// A check's floor ([`CHECK_MIN_SEP_M`]) applies only when the fitted range at the check is below
/// this [m]. Measured on Table I in session 7 (docs/campaign-table1.md, "The check's floor"; with
/// the paper variant and the first check's floor then at 1.5 NMAC radii): with the floor
/// dropped, the first check's reversal did worse than continuing on 13 of the 18 encounters whose
/// fitted range was ≤ 1023 m (intruders of 5–10 m at 10–64 m/s; 7 of them into an NMAC) and better
/// on all 10 at ≥ 1064 m (3 of them out of an NMAC: 20 m intruders at 256 m/s, fitted at
/// 1700–1975 m). Any value in (1023, 1700) m gives the same NMAC outcomes on the grid; 1250 m is
/// inside that gap.
pub const CHECK_FLOOR_RANGE_M: f64 = 1250.0;
/// Time constant of the course rate's response in the prediction (roll dynamics) [s].
pub const ROLL_TAU_S: f64 = 0.5;

/// A line-of-sight sample: time [s], unit vector of the compensated ray (NED), own position [m].
pub type BearingSample = (f64, [f64; 3], [f64; 3]);

/// The decision's state kept for the checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Decision time [s].
    pub t: f64,
    /// Geometry per unit size from the image parameters at the decision.
    pub g: LosGeometry,
    /// Own position and ground velocity (NED) at the decision.
    pub own_pos: [f64; 3],
    pub own_vel: [f64; 3],
    /// Focal length of the camera [px] (scales the line-of-sight residual to pixels).
    pub focal_px: f64,
}

impl Snapshot {
    /// Intruder position and velocity at time `t` under the size hypothesis `w` (straight line).
    pub fn intruder(&self, w: f64, t: f64) -> ([f64; 3], [f64; 3]) {
        let g = &self.g;
        let vi: [f64; 3] = std::array::from_fn(|i| {
            w * (g.rho_dot * g.u[i] + g.rho * g.u_dot[i]) + self.own_vel[i]
        });
        let q: [f64; 3] =
            std::array::from_fn(|i| self.own_pos[i] + w * g.rho * g.u[i] + vi[i] * (t - self.t));
        (q, vi)
    }
}

/// Mean squared line-of-sight error [px²] of the size hypothesis `w` over `samples`: |f (û − u)|²
/// averaged, û the predicted unit line of sight, f the snapshot's focal length.
pub fn los_residual(snap: &Snapshot, w: f64, samples: &[BearingSample]) -> f64 {
    let f = snap.focal_px;
    if samples.is_empty() {
        return f64::INFINITY;
    }
    let sum: f64 = samples
        .iter()
        .map(|&(t, u, o)| {
            let (q, _) = snap.intruder(w, t);
            let d: [f64; 3] = std::array::from_fn(|i| q[i] - o[i]);
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if !(n.is_finite() && n > 0.0) {
                return f64::INFINITY;
            }
            (0..3).map(|i| (f * (d[i] / n - u[i])).powi(2)).sum::<f64>()
        })
        .sum();
    sum / samples.len() as f64
}

/// The size hypothesis of the grid [m] whose line of sight fits `samples` best, with its residual
/// [px²]; `None` without samples or a finite residual.
pub fn fit_size(snap: &Snapshot, samples: &[BearingSample]) -> Option<(f64, f64)> {
    size_grid()
        .into_iter()
        .map(|w| (w, los_residual(snap, w, samples)))
        .filter(|(_, c)| c.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// The outcome of one check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOutcome {
    /// Reverse the turn.
    pub reverse: bool,
    /// Fitted intruder size [m] and the range it implies at the check [m].
    pub size_m: f64,
    pub range_m: f64,
    /// Predicted minimum separation of continuing and of reversing [m].
    pub sep_keep_m: f64,
    pub sep_reverse_m: f64,
}

/// Check the turn in direction `d` (+1 right, −1 left) at time `t`: `samples` are the line-of-sight
/// samples since the decision, `own_pos`/`own` the current own state, `min_sep` the check's
/// [`CHECK_MIN_SEP_M`] (applied when the fitted range is below [`CHECK_FLOOR_RANGE_M`]). `None` when
/// the size cannot be fitted.
pub fn check(
    snap: &Snapshot,
    samples: &[BearingSample],
    t: f64,
    own_pos: &[f64; 3],
    own: &OwnKinematics,
    d: f64,
    min_sep: f64,
) -> Option<CheckOutcome> {
    let (w, _) = fit_size(snap, samples)?;
    let (q, vi) = snap.intruder(w, t);
    let p: [f64; 3] = std::array::from_fn(|i| q[i] - own_pos[i]);
    let v: [f64; 3] = std::array::from_fn(|i| vi[i] - own.vel[i]);
    let g = geometry_from_state(&p, &v)?;
    let keep = predict(&g, 1.0, own, Option3::Turn(d));
    let flip = predict(&g, 1.0, own, Option3::Turn(-d));
    let better = (!flip.nmac() && keep.nmac())
        || (flip.nmac() == keep.nmac() && flip.min_sep > keep.min_sep);
    let floor = if g.rho < CHECK_FLOOR_RANGE_M {
        min_sep
    } else {
        0.0
    };
    Some(CheckOutcome {
        reverse: better && flip.min_sep >= floor,
        size_m: w,
        range_m: g.rho,
        sep_keep_m: keep.min_sep,
        sep_reverse_m: flip.min_sep,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const F: f64 = 600.0;
    const OMEGA: f64 = 9.81 / 20.0; // 45° bank at 20 m/s

    /// Size hypothesis `k` of the grid of [`size_grid`].
    fn grid(k: usize) -> f64 {
        size_grid()[k]
    }

    /// The decision's geometry per unit size for a true relative state and size.
    fn snapshot(p_rel: [f64; 3], v_rel: [f64; 3], w: f64) -> Snapshot {
        let g1 = geometry_from_state(&p_rel, &v_rel).unwrap();
        Snapshot {
            t: 0.0,
            g: LosGeometry {
                rho: g1.rho / w,
                rho_dot: g1.rho_dot / w,
                ..g1
            },
            own_pos: [0.0; 3],
            own_vel: [20.0, 0.0, 0.0],
            focal_px: F,
        }
    }

    /// Own craft in a constant-rate right turn from the origin (north at 20 m/s): position at t.
    fn own_at(t: f64) -> [f64; 3] {
        [
            20.0 / OMEGA * (OMEGA * t).sin(),
            20.0 / OMEGA * (1.0 - (OMEGA * t).cos()),
            0.0,
        ]
    }

    /// Exact lines of sight to the straight intruder `p_rel + v_i t` from the turning own craft.
    fn samples(p_rel: [f64; 3], v_i: [f64; 3], n: usize) -> Vec<BearingSample> {
        (1..=n)
            .map(|k| {
                let t = k as f64 * 0.07;
                let o = own_at(t);
                let d: [f64; 3] = std::array::from_fn(|i| p_rel[i] + v_i[i] * t - o[i]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                (t, std::array::from_fn(|i| d[i] / r), o)
            })
            .collect()
    }

    /// A 19 m intruder 2 km north closing head-on (130 m/s) seen from an own craft that starts a
    /// 1 g turn at the decision: the turn's parallax singles out the true size among hypotheses
    /// that the single image cannot tell apart.
    #[test]
    fn parallax_of_the_turn_recovers_the_size() {
        let w_true = grid(25);
        let (p_rel, v_i) = ([2000.0, 30.0, 0.0], [-130.0, 0.0, 0.0]);
        let snap = snapshot(p_rel, [-150.0, 0.0, 0.0], w_true);
        let s = samples(p_rel, v_i, 28);
        let (w, c) = fit_size(&snap, &s).unwrap();
        assert!(
            (w - w_true).abs() < 1e-9,
            "fitted {w} m, true {w_true} m (residual {c})"
        );
        assert!(c < 1e-9);
        // a 1 m intruder about 100 m away gives the same image at the decision but not during the turn
        assert!(los_residual(&snap, grid(5), &s) > 1.0);
        // without the turn (straight flight) every hypothesis fits: the image alone is ambiguous
        let straight: Vec<BearingSample> = (1..=28)
            .map(|k| {
                let t = k as f64 * 0.07;
                let o = [20.0 * t, 0.0, 0.0];
                let d: [f64; 3] = std::array::from_fn(|i| p_rel[i] + v_i[i] * t - o[i]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                (t, std::array::from_fn(|i| d[i] / r), o)
            })
            .collect();
        assert!(los_residual(&snap, grid(5), &straight) < 1e-9);
        assert!(fit_size(&snap, &[]).is_none());
    }

    /// A fast intruder passing 150 m to the right, head-on: the paper's turn towards it (right)
    /// crosses its track; after 2 s of that turn the check predicts that reversing keeps it farther
    /// away and reverses — whatever the check's floor, since the intruder is beyond
    /// [`CHECK_FLOOR_RANGE_M`].
    #[test]
    fn check_reverses_a_turn_into_the_intruders_track() {
        let (p_rel, v_i) = ([3000.0, 150.0, 0.0], [-180.0, 0.0, 0.0]);
        let (c, t, redo) = crossing_check(p_rel, v_i);
        // the range at the check, from the fitted size, against the true one
        let o = own_at(t);
        let r_true = (0..3)
            .map(|i| (p_rel[i] + v_i[i] * t - o[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            (c.range_m - r_true).abs() < 1e-6 * r_true,
            "{} vs {r_true}",
            c.range_m
        );
        assert!(c.sep_reverse_m > c.sep_keep_m, "{c:?}");
        assert!(c.reverse);
        assert!(c.range_m > CHECK_FLOOR_RANGE_M, "{c:?}");
        let floor = redo(1e6);
        assert!(
            floor.reverse,
            "beyond the floor's range the floor does not apply: {floor:?}"
        );
    }

    /// A slower crossing 1.1 km away: the fitted range at the check is inside [`CHECK_FLOOR_RANGE_M`],
    /// so the check reverses without a floor and keeps the turn under one the reversal's predicted
    /// separation does not reach.
    #[test]
    fn the_floor_holds_the_reversal_of_a_near_intruder() {
        let (c, _, redo) = crossing_check([1100.0, 150.0, 0.0], [-100.0, 0.0, 0.0]);
        assert!(c.range_m < CHECK_FLOOR_RANGE_M, "{c:?}");
        assert!(c.reverse, "{c:?}");
        let floor = redo(c.sep_reverse_m + 1.0);
        assert!(!floor.reverse, "{floor:?}");
        let at = redo(c.sep_reverse_m - 1.0);
        assert!(at.reverse, "{at:?}");
    }

    /// The fit searches every size of the grid, not only those the decision's size–speed prior
    /// finds plausible: a true size the prior excludes is still recovered.
    #[test]
    fn the_fit_is_not_bound_to_the_prior() {
        // 90 m intruder 3 km ahead closing at 60 m/s: the prior (a 90 m aircraft flies far faster)
        // excludes it at the decision
        let w_true = grid(36);
        let (p_rel, v_i) = ([3000.0, 100.0, 0.0], [-40.0, 0.0, 0.0]);
        let snap = snapshot(p_rel, [-60.0, 0.0, 0.0], w_true);
        assert!(
            !super::super::predict::plausible_sizes(&snap.g, &snap.own_vel)
                .iter()
                .any(|&w| (w - w_true).abs() < 1e-9)
        );
        let s = samples(p_rel, v_i, 28);
        let (w, _) = fit_size(&snap, &s).unwrap();
        assert!((w - w_true).abs() < 1e-9, "fitted {w}, true {w_true}");
    }

    /// A 19 m intruder at `p_rel` flying `v_i` (NED), seen from the own craft turning right from the
    /// decision (20 m/s north): the check of the right turn 1.96 s in without a floor (the fitted size
    /// asserted to be the true one), its time, and the same check under a given floor.
    fn crossing_check(
        p_rel: [f64; 3],
        v_i: [f64; 3],
    ) -> (CheckOutcome, f64, impl Fn(f64) -> CheckOutcome) {
        let w_true = grid(25);
        let snap = snapshot(p_rel, [v_i[0] - 20.0, v_i[1], v_i[2]], w_true);
        let s = samples(p_rel, v_i, 28);
        let t = s.last().unwrap().0;
        let redo =
            move |floor: f64| check(&snap, &s, t, &own_at(t), &turning_own(t), 1.0, floor).unwrap();
        let c = redo(0.0);
        assert!((c.size_m - w_true).abs() < 1e-9, "{c:?}");
        (c, t, redo)
    }

    fn turning_own(t: f64) -> OwnKinematics {
        OwnKinematics {
            vel: [20.0 * (OMEGA * t).cos(), 20.0 * (OMEGA * t).sin(), 0.0],
            phi_max: 45f64.to_radians(),
            tau_chi: 1.0,
            hold: 80f64.to_radians(),
            rate0: OMEGA,
            tau_rate: ROLL_TAU_S,
        }
    }
}
