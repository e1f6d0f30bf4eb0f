//! Encounter geometry of seed 001, Section IV, and the closed-form closest point of approach.
//!
//! **Angles (α/β resolution).** The paper names the angles inconsistently: the field-of-view bullet of
//! Section IV says "±75° horizontal (α), ±30° vertical (β)", but the direction list of the same section
//! gives "β = −75:25:75°, α = −30:15:30°", Section V sweeps "α = −30:10:30°, β = −90:10:90°" and
//! "α = −30:30°, β = −75:75°", and Table I's percentages are multiples of 1/35 = 7 × 5 cases per cell.
//! So in every list the wide (±75°) angle is β and the narrow (±30°) one is α; with V_z = V_o +
//! V_i cos β cos α (eq. 6) both readings give the same closing speed. We therefore use
//! **β = horizontal (azimuth) direction angle, α = vertical (elevation) direction angle**; the
//! field-of-view bullet's labels are taken as the misprint. Fields are named `beta_h_deg` and
//! `alpha_v_deg` so the meaning is explicit.
//!
//! **Directions.** In the reference frame of the own path (forward f̂ along the path course, right r̂,
//! down d̂) the intruder comes from the direction u = cos α cos β f̂ + cos α sin β r̂ − sin α d̂
//! (β > 0 from the right, α > 0 from above) and flies towards the own craft with velocity −V_i u, so the
//! closing speed along the camera axis is V_z = V_o + V_i cos β cos α, eq. (6).
//!
//! **Miss distance.** D_a = R_0 · scl · CPA = R · CPA (Section IV) in the direction τ of Fig. 5,
//! measured in the reference image plane: τ = 0° right (+X_C), 90° down (+Y_C), 180° left, −90° up.
//! With `MissPlane::Image` (default) the miss vector is the relative position when the relative
//! camera-axis distance Z reaches 0, exactly the paper's X_a, Y_a of Section II (CPA = X_a / R_x,
//! eq. 3), which is what the image-parameter estimator measures. `MissPlane::Perpendicular` instead
//! makes it the true 3-D closest approach (miss vector normal to the relative velocity).
//!
//! **Placement.** The own craft flies the path at V_o; at the crossing time t_c its nominal position is
//! p_o(t_c); the intruder is placed at p_o(t_c) + D_a and projected back in time along its velocity:
//! p_i(t) = p_o(t_c) + D_a + v_i (t − t_c).

use super::intruder::R0;
use crate::error::{CoreError, CoreResult};

/// Which plane the miss distance D_a is measured in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissPlane {
    /// Paper's X_a, Y_a: relative position when Z (along the own path) is 0 (Section II).
    Image,
    /// True 3-D closest approach: miss vector normal to the relative velocity.
    Perpendicular,
}

/// Inputs of one Section IV encounter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryInputs {
    pub own_speed: f64,
    pub intruder_speed: f64,
    pub intruder_size: f64,
    pub cpa: f64,
    pub beta_h_deg: f64,
    pub alpha_v_deg: f64,
    pub tau_deg: f64,
    pub r0: f64,
    pub miss_plane: MissPlane,
    /// Crossing time t_c after the start [s].
    pub t_c: f64,
    /// Own start position (NED) and path course [rad].
    pub own_start: [f64; 3],
    pub path_course: f64,
}

/// Straight-line encounter: own and intruder start positions and velocities (NED).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub own_p0: [f64; 3],
    pub own_vel: [f64; 3],
    pub intr_p0: [f64; 3],
    pub intr_vel: [f64; 3],
    /// Miss vector at t_c (intruder minus own) [m].
    pub miss: [f64; 3],
    pub t_c: f64,
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn check(arg: &str, v: f64, positive: bool) -> CoreResult<f64> {
    if !v.is_finite() {
        return Err(CoreError::value(arg, format!("must be finite, got {v}")));
    }
    if positive && v <= 0.0 {
        return Err(CoreError::value(arg, format!("must be positive, got {v}")));
    }
    Ok(v)
}

/// Build the Section IV encounter (see the module documentation).
pub fn build_geometry(g: &GeometryInputs) -> CoreResult<Geometry> {
    check("own_speed", g.own_speed, true)?;
    check("intruder_speed", g.intruder_speed, true)?;
    check("intruder_size", g.intruder_size, true)?;
    check("cpa", g.cpa, false)?;
    if g.cpa < 0.0 {
        return Err(CoreError::value(
            "cpa",
            format!("must be >= 0, got {}", g.cpa),
        ));
    }
    check("r0", g.r0, true)?;
    check("t_before", g.t_c, true)?;
    check("tau_deg", g.tau_deg, false)?;
    check("path_course", g.path_course, false)?;
    if !(g.beta_h_deg.is_finite() && g.beta_h_deg.abs() < 90.0) {
        return Err(CoreError::value(
            "beta_h_deg",
            format!("must be finite and inside (-90, 90), got {}", g.beta_h_deg),
        ));
    }
    if !(g.alpha_v_deg.is_finite() && g.alpha_v_deg.abs() < 90.0) {
        return Err(CoreError::value(
            "alpha_v_deg",
            format!("must be finite and inside (-90, 90), got {}", g.alpha_v_deg),
        ));
    }
    if g.own_start.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::value("own_start", "must be finite"));
    }
    let (sc, cc) = g.path_course.sin_cos();
    let fwd = [cc, sc, 0.0];
    let right = [-sc, cc, 0.0];
    let down = [0.0, 0.0, 1.0];
    let (b, a) = (g.beta_h_deg.to_radians(), g.alpha_v_deg.to_radians());
    let u: [f64; 3] = std::array::from_fn(|i| {
        a.cos() * b.cos() * fwd[i] + a.cos() * b.sin() * right[i] - a.sin() * down[i]
    });
    let intr_vel = u.map(|c| -g.intruder_speed * c);
    let own_vel = fwd.map(|c| g.own_speed * c);
    // D_a = R_0 * scl * CPA with scl = R / R_0 (Section IV)
    let scl = g.intruder_size / g.r0;
    let d_a = g.r0 * scl * g.cpa;
    let (st, ct) = g.tau_deg.to_radians().sin_cos();
    let mut miss: [f64; 3] = std::array::from_fn(|i| d_a * (ct * right[i] + st * down[i]));
    if g.miss_plane == MissPlane::Perpendicular && d_a > 0.0 {
        let w: [f64; 3] = std::array::from_fn(|i| intr_vel[i] - own_vel[i]);
        let ww = dot(&w, &w);
        let k = dot(&miss, &w) / ww;
        let m2: [f64; 3] = std::array::from_fn(|i| miss[i] - k * w[i]);
        let n = dot(&m2, &m2).sqrt();
        if n < 1e-9 * d_a {
            return Err(CoreError::value(
                "tau_deg",
                "miss direction is parallel to the relative velocity",
            ));
        }
        miss = m2.map(|c| c * d_a / n);
    }
    let own_tc: [f64; 3] = std::array::from_fn(|i| g.own_start[i] + own_vel[i] * g.t_c);
    let intr_p0: [f64; 3] = std::array::from_fn(|i| own_tc[i] + miss[i] - intr_vel[i] * g.t_c);
    Ok(Geometry {
        own_p0: g.own_start,
        own_vel,
        intr_p0,
        intr_vel,
        miss,
        t_c: g.t_c,
    })
}

/// Default reference size (Section IV).
pub const DEFAULT_R0: f64 = R0;

/// Closed-form closest point of approach of two constant-velocity points: with relative position
/// r(t) = r_0 + w t, t* = −(r_0·w)/|w|² and d* = |r(t*)| (t* unclamped; 0 if w = 0).
/// Returns (t*, d*).
pub fn closest_approach(p1: [f64; 3], v1: [f64; 3], p2: [f64; 3], v2: [f64; 3]) -> (f64, f64) {
    let r0: [f64; 3] = std::array::from_fn(|i| p2[i] - p1[i]);
    let w: [f64; 3] = std::array::from_fn(|i| v2[i] - v1[i]);
    let ww = dot(&w, &w);
    let t = if ww > 0.0 { -dot(&r0, &w) / ww } else { 0.0 };
    let r: [f64; 3] = std::array::from_fn(|i| r0[i] + w[i] * t);
    (t, dot(&r, &r).sqrt())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn inputs() -> GeometryInputs {
        GeometryInputs {
            own_speed: 20.0,
            intruder_speed: 40.0,
            intruder_size: 5.0,
            cpa: 10.0,
            beta_h_deg: 50.0,
            alpha_v_deg: -15.0,
            tau_deg: 90.0,
            r0: 1.2,
            miss_plane: MissPlane::Image,
            t_c: 30.0,
            own_start: [0.0, 0.0, -200.0],
            path_course: 0.0,
        }
    }

    #[test]
    fn miss_at_crossing_and_closing_speed() {
        let g = build_geometry(&inputs()).unwrap();
        let t = g.t_c;
        let own: [f64; 3] = std::array::from_fn(|i| g.own_p0[i] + g.own_vel[i] * t);
        let intr: [f64; 3] = std::array::from_fn(|i| g.intr_p0[i] + g.intr_vel[i] * t);
        // D_a = R * CPA = 50 m straight down (tau = 90)
        assert!((intr[0] - own[0]).abs() < 1e-9);
        assert!((intr[1] - own[1]).abs() < 1e-9);
        assert!((intr[2] - own[2] - 50.0).abs() < 1e-9);
        // eq. (6): V_z = V_o + V_i cos(beta) cos(alpha)
        let vz = g.own_vel[0] - g.intr_vel[0];
        let want = 20.0 + 40.0 * 50f64.to_radians().cos() * 15f64.to_radians().cos();
        assert!((vz - want).abs() < 1e-9);
    }

    #[test]
    fn perpendicular_miss_is_true_cpa() {
        let mut i = inputs();
        i.miss_plane = MissPlane::Perpendicular;
        let g = build_geometry(&i).unwrap();
        let (_, d) = closest_approach(g.own_p0, g.own_vel, g.intr_p0, g.intr_vel);
        assert!((d - 50.0).abs() < 1e-9);
    }

    #[test]
    fn rejects_bad() {
        for f in [
            |i: &mut GeometryInputs| i.own_speed = 0.0,
            |i: &mut GeometryInputs| i.intruder_speed = f64::NAN,
            |i: &mut GeometryInputs| i.intruder_size = -1.0,
            |i: &mut GeometryInputs| i.cpa = -1.0,
            |i: &mut GeometryInputs| i.beta_h_deg = 95.0,
        ] {
            let mut i = inputs();
            f(&mut i);
            assert!(build_geometry(&i).is_err());
        }
    }
}
