//! Self-checking avoidance: predict the closest approach of each manoeuvre option from the image
//! parameters at the C decision, and pick the option that keeps the intruder farthest away.
//!
//! The camera gives the line of sight and its rate, and the intruder's angular size and its rate;
//! the relative geometry follows up to the unknown intruder size W (pinhole eq. (1): an extent W at
//! depth Z spans S = f W / Z pixels, and the ray c = (x, y, f) has Z = r f / |c|, so the range is
//! r = W |c| / S; the line-of-sight unit vector u = c / |c| turns at u̇ from the centroid rates):
//!
//! * relative position p = W ρ u with ρ = |c| / S_x, relative velocity v = W (ρ̇ u + ρ u̇);
//! * intruder velocity v_i = v + v_own (the own ground velocity is known).
//!
//! The size is unknown, so every hypothesis W on a logarithmic grid over [`W_MIN`, `W_MAX`] whose
//! intruder speed |v_i(W)| is plausible for an aircraft of size W (the size–speed curves of
//! Section III, eq. (4)–(5), widened by [`SPEED_TOLERANCE`]) is kept (all of them if none is).
//! For each option — the paper's turn towards the intruder, the mirror turn away from it, and no
//! turn — the own craft is flown kinematically (speed constant, course rate limited to the
//! autopilot's bank limit, g tan φ_max / V, with a first-order course response; while turning, the
//! course command is the paper's line of sight ± 80°) against the straight intruder, and the
//! minimum 3-D separation over the next [`horizon`] seconds is recorded. An option's score is its
//! worst (smallest) predicted miss over the plausible sizes, in units of the size (the paper's
//! relative CPA), reported in the result. The profile turns the other way only when the paper's turn
//! is predicted to bring the intruder within [`SWITCH_REL`] sizes under some plausible size and the
//! mirror turn's worst case is larger ("turn away where turning toward closes the geometry"), and it
//! does not turn at all only when flying straight on is predicted to keep more separation than the
//! chosen turn under *every* plausible size (dominance: not turning is never a gamble on the size).

use super::autopilot::wrap_pi;

/// Smallest / largest size hypothesis W [m].
pub const W_MIN: f64 = 0.5;
pub const W_MAX: f64 = 150.0;
/// Number of size hypotheses (logarithmic grid).
pub const N_W: usize = 40;
/// The projected extent S_x of an aircraft of size R spans W ∈ [R / `EXTENT_RATIO`, R] depending on
/// its aspect: a hypothesis W is plausible when the speed fits some R in [W, `EXTENT_RATIO` W].
pub const EXTENT_RATIO: f64 = 2.0;
/// The mirror turn replaces the paper's when the paper's turn is predicted to pass within this many
/// intruder sizes (worst case over the plausible sizes) and the mirror turn's worst case is larger.
pub const SWITCH_REL: f64 = 1.0;
/// Relative widening of the size–speed band when testing a hypothesis.
pub const SPEED_TOLERANCE: f64 = 0.3;
const G: f64 = 9.81;

/// The relative geometry per unit size, from the image parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosGeometry {
    /// Line-of-sight unit vector (NED) and its rate [1/s].
    pub u: [f64; 3],
    pub u_dot: [f64; 3],
    /// Range per unit size ρ = f / S_x and its rate [1/s].
    pub rho: f64,
    pub rho_dot: f64,
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The line-of-sight geometry from the compensated centroid `(x, y)`, its rates `(dx, dy)`, the size
/// `sx` and its rate `dsx` [px, px/s], for a reference camera `to_ned` (camera → NED rotation,
/// columns = camera axes in NED) and focal length `f` [px]. `None` when the size or a value is not
/// usable (not finite, size ≤ 0).
pub fn los_geometry(
    to_ned: &dyn Fn(&[f64; 3]) -> [f64; 3],
    f: f64,
    meas: [f64; 3],
    rates: [f64; 3],
) -> Option<LosGeometry> {
    let [x, y, sx] = meas;
    let [dx, dy, dsx] = rates;
    if !([x, y, sx, dx, dy, dsx, f].iter().all(|v| v.is_finite()) && sx > 0.0 && f > 0.0) {
        return None;
    }
    let c = [x, y, f];
    let n = norm(&c);
    // d/dt (c / |c|) = ċ / |c| − c (c · ċ) / |c|³, ċ = (dx, dy, 0)
    let cd = [dx, dy, 0.0];
    let dot = c[0] * cd[0] + c[1] * cd[1];
    let uc: [f64; 3] = std::array::from_fn(|i| c[i] / n);
    let ucd: [f64; 3] = std::array::from_fn(|i| cd[i] / n - c[i] * dot / (n * n * n));
    Some(LosGeometry {
        u: to_ned(&uc),
        u_dot: to_ned(&ucd),
        rho: n / sx,
        rho_dot: dot / (n * sx) - n * dsx / (sx * sx),
    })
}

/// Own-craft kinematics for the prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnKinematics {
    /// Ground velocity (NED) [m/s] at the decision.
    pub vel: [f64; 3],
    /// Bank limit φ_max [rad] (sets the course-rate limit).
    pub phi_max: f64,
    /// First-order course response time constant [s].
    pub tau_chi: f64,
    /// The paper's hold bearing [rad] (80°).
    pub hold: f64,
    /// Course rate at the start of the prediction [rad/s] (0 in level straight flight).
    pub rate0: f64,
    /// Time constant of the course rate's first-order response [s] (the roll dynamics: reversing
    /// a turn from full bank takes about this long); 0: the rate follows its command at once (the
    /// `checked` profile's model at the decision, from straight flight).
    pub tau_rate: f64,
}

/// A manoeuvre option: turn with direction d (+1 right, −1 left), or none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Option3 {
    Turn(f64),
    Straight,
}

/// Prediction horizon [s]: twice the time to the closest approach of the straight lines (at least
/// 10 s, at most 120 s).
pub fn horizon(g: &LosGeometry) -> f64 {
    let tt = if g.rho_dot < 0.0 {
        -g.rho / g.rho_dot
    } else {
        60.0
    };
    (2.0 * tt + 5.0).clamp(10.0, 120.0)
}

/// NMAC volume: 500 ft horizontal, 100 ft vertical [m].
pub const NMAC_H: f64 = 152.4;
pub const NMAC_V: f64 = 30.48;

/// Predicted closest approach of one option for one size hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Predicted {
    /// Minimum 3-D separation [m].
    pub min_sep: f64,
    /// Minimum horizontal separation [m] while the vertical separation is below 100 ft.
    pub min_hsep_nmac_layer: f64,
}

impl Predicted {
    /// Near mid-air collision predicted (500 ft horizontal and 100 ft vertical at the same time).
    pub fn nmac(&self) -> bool {
        self.min_hsep_nmac_layer < NMAC_H
    }
}

/// Predicted minimum 3-D separation [m] of `option` for the size hypothesis `w` [m].
pub fn predicted_min_sep(g: &LosGeometry, w: f64, own: &OwnKinematics, option: Option3) -> f64 {
    predict(g, w, own, option).min_sep
}

/// Predicted closest approach of `option` for the size hypothesis `w` [m] (module documentation:
/// the own craft flown kinematically against the straight intruder; every 0.05 s step refined by
/// the closest point of the linearly interpolated relative motion).
pub fn predict(g: &LosGeometry, w: f64, own: &OwnKinematics, option: Option3) -> Predicted {
    let p0: [f64; 3] = std::array::from_fn(|i| w * g.rho * g.u[i]);
    let vrel: [f64; 3] = std::array::from_fn(|i| w * (g.rho_dot * g.u[i] + g.rho * g.u_dot[i]));
    let vi: [f64; 3] = std::array::from_fn(|i| vrel[i] + own.vel[i]);
    let vh = own.vel[0].hypot(own.vel[1]).max(1.0);
    let omega = G * own.phi_max.tan() / vh;
    let mut chi = own.vel[1].atan2(own.vel[0]);
    let (mut qn, mut qe, qd_rate) = (0.0, 0.0, own.vel[2]);
    let dt = 0.05;
    let t_end = horizon(g);
    let steps = (t_end / dt).ceil() as usize;
    let layer = |r: &[f64; 3]| {
        if r[2].abs() < NMAC_V {
            r[0].hypot(r[1])
        } else {
            f64::INFINITY
        }
    };
    let mut out = Predicted {
        min_sep: norm(&p0),
        min_hsep_nmac_layer: layer(&p0),
    };
    let mut last = p0;
    let mut rate = own.rate0;
    for k in 1..=steps {
        let t = k as f64 * dt;
        let rel_prev = last;
        let want = match option {
            Option3::Turn(d) => {
                let lam = rel_prev[1].atan2(rel_prev[0]);
                let cmd = wrap_pi(lam + d * own.hold);
                (wrap_pi(cmd - chi) / own.tau_chi).clamp(-omega, omega)
            }
            Option3::Straight => 0.0,
        };
        rate = if own.tau_rate > 0.0 {
            rate + (want - rate) * (dt / own.tau_rate).min(1.0)
        } else {
            want
        };
        chi = wrap_pi(chi + rate * dt);
        qn += vh * chi.cos() * dt;
        qe += vh * chi.sin() * dt;
        let qd = qd_rate * t;
        let rel = [
            p0[0] + vi[0] * t - qn,
            p0[1] + vi[1] * t - qe,
            p0[2] + vi[2] * t - qd,
        ];
        // closest point of the linearly interpolated relative motion over the step
        let w3: [f64; 3] = std::array::from_fn(|i| (rel[i] - rel_prev[i]) / dt);
        let ww = w3[0] * w3[0] + w3[1] * w3[1] + w3[2] * w3[2];
        let mut probe = |r: &[f64; 3]| {
            out.min_sep = out.min_sep.min(norm(r));
            out.min_hsep_nmac_layer = out.min_hsep_nmac_layer.min(layer(r));
        };
        if ww > 0.0 {
            let s = (-(rel_prev[0] * w3[0] + rel_prev[1] * w3[1] + rel_prev[2] * w3[2]) / ww)
                .clamp(0.0, dt);
            let r: [f64; 3] = std::array::from_fn(|i| rel_prev[i] + w3[i] * s);
            probe(&r);
        }
        probe(&rel);
        last = rel;
    }
    out
}

/// The line-of-sight geometry of a known relative state (relative position `p` [m] and velocity
/// `v` [m/s], NED) as a unit-size hypothesis: [`predict`] with `w = 1` then works in metres.
/// `None` for a zero or non-finite state.
pub fn geometry_from_state(p: &[f64; 3], v: &[f64; 3]) -> Option<LosGeometry> {
    let n = norm(p);
    if !(n.is_finite() && n > 0.0 && v.iter().all(|x| x.is_finite())) {
        return None;
    }
    let pv = p[0] * v[0] + p[1] * v[1] + p[2] * v[2];
    Some(LosGeometry {
        u: std::array::from_fn(|i| p[i] / n),
        u_dot: std::array::from_fn(|i| v[i] / n - p[i] * pv / (n * n * n)),
        rho: n,
        rho_dot: pv / n,
    })
}

/// The outcome of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// +1 right, −1 left, 0 no turn.
    pub direction: f64,
    /// Worst-case predicted miss in units of the size hypothesis W (relative CPA) of the paper's
    /// turn, the mirror turn and no turn.
    pub score_paper: f64,
    pub score_mirror: f64,
    pub score_straight: f64,
    /// Plausible size hypotheses used.
    pub n_sizes: usize,
}

/// Whether `speed` fits the size–speed band (Section III, widened by [`SPEED_TOLERANCE`]) of some
/// size R ∈ [w, [`EXTENT_RATIO`] · w] (R ≤ 70 m, the largest aircraft of Fig. 2).
fn plausible_speed(w: f64, speed: f64) -> bool {
    (0..=8).any(|k| {
        let r = w * (1.0 + (EXTENT_RATIO - 1.0) * k as f64 / 8.0);
        r <= 70.0
            && match crate::decide::sizespeed::speed_bounds(r) {
                Ok((lo, _, hi)) => {
                    speed >= lo.max(0.0) * (1.0 - SPEED_TOLERANCE)
                        && speed <= hi * (1.0 + SPEED_TOLERANCE)
                }
                Err(_) => false,
            }
    })
}

/// Every size hypothesis W [m]: [`N_W`] points on a logarithmic grid over [`W_MIN`, `W_MAX`].
pub fn size_grid() -> Vec<f64> {
    (0..N_W)
        .map(|k| W_MIN * (W_MAX / W_MIN).powf(k as f64 / (N_W - 1) as f64))
        .collect()
}

/// The size hypotheses W [m] whose implied intruder speed is plausible (all when none is).
pub fn plausible_sizes(g: &LosGeometry, own_vel: &[f64; 3]) -> Vec<f64> {
    let grid = size_grid();
    let keep: Vec<f64> = grid
        .iter()
        .copied()
        .filter(|&w| {
            let vi: [f64; 3] =
                std::array::from_fn(|i| w * (g.rho_dot * g.u[i] + g.rho * g.u_dot[i]) + own_vel[i]);
            plausible_speed(w, norm(&vi))
        })
        .collect();
    if keep.is_empty() { grid } else { keep }
}

/// Check the paper's turn (direction `paper_dir`) against the mirror turn and no turn.
pub fn choose(g: &LosGeometry, own: &OwnKinematics, paper_dir: f64) -> Choice {
    let sizes = plausible_sizes(g, &own.vel);
    let preds: Vec<[f64; 3]> = sizes
        .iter()
        .map(|&w| {
            [
                predicted_min_sep(g, w, own, Option3::Turn(paper_dir)),
                predicted_min_sep(g, w, own, Option3::Turn(-paper_dir)),
                predicted_min_sep(g, w, own, Option3::Straight),
            ]
        })
        .collect();
    // worst predicted miss in units of the hypothesised size (the paper's relative CPA)
    let worst = |k: usize| {
        sizes
            .iter()
            .zip(&preds)
            .map(|(&w, p)| p[k] / w)
            .fold(f64::INFINITY, f64::min)
    };
    let (sp, sm, ss) = (worst(0), worst(1), worst(2));
    // switch when the paper's turn is predicted to bring the intruder within SWITCH_REL sizes under
    // some plausible size while the mirror turn keeps it farther under all of them
    let mirror = sp < SWITCH_REL && sm > sp;
    let turn = if mirror { 1 } else { 0 };
    let straight = preds.iter().all(|p| p[2] > p[turn]);
    let direction = if straight {
        0.0
    } else if mirror {
        -paper_dir
    } else {
        paper_dir
    };
    Choice {
        direction,
        score_paper: sp,
        score_mirror: sm,
        score_straight: ss,
        n_sizes: sizes.len(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn ident(v: &[f64; 3]) -> [f64; 3] {
        // reference camera looking north: X_C = east, Y_C = down, Z_C = north
        [v[2], v[0], v[1]]
    }

    #[test]
    fn geometry_from_pinhole_is_exact() {
        // intruder 10 m wide, 500 m north, 30 m east, moving -40 m/s north, +3 m/s east (relative)
        let f = 600.0;
        let (w, n0, e0, vn, ve) = (10.0, 500.0, 30.0, -40.0, 3.0);
        let proj = |t: f64| {
            let (n, e) = (n0 + vn * t, e0 + ve * t);
            (f * e / n, 0.0, f * w / n)
        };
        let h = 1e-4;
        let (x0, y0, s0) = proj(0.0);
        let (x1, _, s1) = proj(h);
        let (xm, _, sm) = proj(-h);
        let g = los_geometry(
            &ident,
            f,
            [x0, y0, s0],
            [(x1 - xm) / (2.0 * h), 0.0, (s1 - sm) / (2.0 * h)],
        )
        .unwrap();
        // p = W rho u equals the true position (pinhole: the size is f W over the depth)
        let p: [f64; 3] = std::array::from_fn(|i| w * g.rho * g.u[i]);
        assert!(
            (p[0] - n0).abs() < 1e-6 && (p[1] - e0).abs() < 1e-6,
            "{p:?}"
        );
        let v: [f64; 3] = std::array::from_fn(|i| w * (g.rho_dot * g.u[i] + g.rho * g.u_dot[i]));
        assert!(
            (v[0] - vn).abs() < 1e-5 && (v[1] - ve).abs() < 1e-5,
            "{v:?}"
        );
        assert!(los_geometry(&ident, f, [0.0, 0.0, 0.0], [0.0; 3]).is_none());
        assert!(los_geometry(&ident, f, [f64::NAN, 0.0, 1.0], [0.0; 3]).is_none());
    }

    #[test]
    fn straight_prediction_is_closed_form_cpa() {
        let g = LosGeometry {
            u: [1.0, 0.0, 0.0],
            u_dot: [0.0, 0.01, 0.0],
            rho: 50.0,
            rho_dot: -4.0,
        };
        let own = OwnKinematics {
            vel: [20.0, 0.0, 0.0],
            phi_max: 45f64.to_radians(),
            tau_chi: 1.0,
            hold: 80f64.to_radians(),
            rate0: 0.0,
            tau_rate: 0.0,
        };
        // W = 10: p = (500, 0, 0), v_rel = (-40, 5, 0): CPA = |p x v| / |v| = 500*5 / sqrt(1625)
        let d = predicted_min_sep(&g, 10.0, &own, Option3::Straight);
        let want = 500.0 * 5.0 / (40f64 * 40.0 + 25.0).sqrt();
        assert!((d - want).abs() < 0.05, "{d} vs {want}");
    }
}
