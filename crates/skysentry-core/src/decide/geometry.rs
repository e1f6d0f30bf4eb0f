//! Pinhole geometry of Section II, eq. (1)–(3), (6) and (7).
//!
//! Camera frame: `Z` along the optical axis (forward), `X` right, `Y` down; image coordinates `x, y`
//! in pixels relative to the principal point; `f` the focal length in pixels.

use crate::CoreError;
use crate::error::{CoreResult, ensure_finite};

fn positive(arg: &str, v: f64) -> CoreResult<f64> {
    ensure_finite(arg, v)?;
    if v <= 0.0 {
        return Err(CoreError::value(arg, format!("must be > 0, got {v}")));
    }
    Ok(v)
}

/// Pinhole projection, eq. (1): `x = f X/Z`, `y = f Y/Z`, `S_x = f R_x/Z`, `S_y = f R_y/Z`.
///
/// Returns `[x, y, S_x, S_y]`. `Z` must be positive (intruder in front of the camera).
pub fn pinhole_eq1(f: f64, xyz: [f64; 3], size: [f64; 2]) -> CoreResult<[f64; 4]> {
    let f = positive("focal_px", f)?;
    ensure_finite("X", xyz[0])?;
    ensure_finite("Y", xyz[1])?;
    let z = positive("Z", xyz[2])?;
    let rx = positive("R_x", size[0])?;
    let ry = positive("R_y", size[1])?;
    Ok([f * xyz[0] / z, f * xyz[1] / z, f * rx / z, f * ry / z])
}

/// Image parameters and their real-time rates of a straight-line encounter, eq. (2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eq2Params {
    /// `x = -f (R/V_z · CPA/t_TC - V_x/V_z)` \[px\].
    pub x: f64,
    /// `S = -f R_V / t_TC` with `R_V = R/V_z` \[px\].
    pub s: f64,
    /// `dx/dt = -f R_V CPA / t_TC²` \[px/s\].
    pub dx: f64,
    /// `dS/dt = -f R_V / t_TC²` \[px/s\].
    pub ds: f64,
}

/// Eq. (2): image position, size and their rates for an intruder of size `r` with relative velocity
/// components `v_x`, `v_z` (camera frame, `v_z < 0` when closing), relative miss distance `cpa = X_a/R`
/// and time to collision `t_tc > 0`. Rates are with respect to real time (`ds/dt_real = -dS/dt_TC`).
pub fn eq2_params(
    f: f64,
    r: f64,
    v_x: f64,
    v_z: f64,
    cpa: f64,
    t_tc: f64,
) -> CoreResult<Eq2Params> {
    let f = positive("focal_px", f)?;
    let r = positive("R", r)?;
    ensure_finite("V_x", v_x)?;
    ensure_finite("V_z", v_z)?;
    if v_z >= 0.0 {
        return Err(CoreError::value(
            "V_z",
            format!("must be < 0 (closing), got {v_z}"),
        ));
    }
    ensure_finite("CPA", cpa)?;
    let t = positive("t_TC", t_tc)?;
    let r_v = r / v_z;
    Ok(Eq2Params {
        x: -f * (r_v * cpa / t - v_x / v_z),
        s: -f * r_v / t,
        dx: -f * r_v * cpa / (t * t),
        ds: -f * r_v / (t * t),
    })
}

/// Eq. (3): `CPA = (dx/dt) / (dS/dt) = X_a / R`. `ds` must be non-zero and finite.
pub fn cpa_eq3(dx: f64, ds: f64) -> CoreResult<f64> {
    ensure_finite("dx", dx)?;
    ensure_finite("dS", ds)?;
    if ds == 0.0 {
        return Err(CoreError::value("dS", "size rate is zero: CPA undefined"));
    }
    Ok(dx / ds)
}

/// Time to collision from the image size, `t_TC = S / (dS/dt)` (from eq. (2)). Requires `dS/dt > 0`.
pub fn time_to_collision(s: f64, ds: f64) -> CoreResult<f64> {
    positive("S", s)?;
    ensure_finite("dS", ds)?;
    if ds <= 0.0 {
        return Err(CoreError::value(
            "dS",
            format!("size rate must be > 0 (closing), got {ds}"),
        ));
    }
    Ok(s / ds)
}

/// Closing speed component `V_z = V_o + V_i cos(β) cos(α)` of eq. (6) (a positive magnitude).
pub fn closing_speed_eq6(v_o: f64, v_i: f64, alpha: f64, beta: f64) -> f64 {
    v_o + v_i * beta.cos() * alpha.cos()
}

/// `R_V0 = R / (V_o + V_i)`, eq. (6) (magnitude, s·m/m = s).
pub fn r_v0_eq6(r: f64, v_o: f64, v_i: f64) -> CoreResult<f64> {
    let r = positive("R", r)?;
    let v = positive("V_o + V_i", v_o + v_i)?;
    Ok(r / v)
}

/// `k = (V_o + V_i) / (V_o + V_i cos β cos α)` so that `R_V = k R_V0`, eq. (6). Angles in radians.
pub fn k_eq6(v_o: f64, v_i: f64, alpha: f64, beta: f64) -> CoreResult<f64> {
    let vz = closing_speed_eq6(v_o, v_i, alpha, beta);
    let vz = positive("V_z", vz)?;
    positive("V_o + V_i", v_o + v_i)?;
    Ok((v_o + v_i) / vz)
}

/// `cos(β') cos(α') = f/√(f²+x²) · f/√(f²+y²)` of the measured image angles, eq. (7).
pub fn cos_measured_eq7(f: f64, x: f64, y: f64) -> CoreResult<f64> {
    let f = positive("focal_px", f)?;
    ensure_finite("x", x)?;
    ensure_finite("y", y)?;
    Ok(f / f.hypot(x) * (f / f.hypot(y)))
}

/// Lower bound `k_b = 1 / (cos β' cos α')^p ≤ k` of eq. (7), with the paper's exponent `p = 0.8`.
pub fn k_b_eq7(f: f64, x: f64, y: f64, exponent: f64) -> CoreResult<f64> {
    ensure_finite("kb_exponent", exponent)?;
    if exponent < 0.0 {
        return Err(CoreError::value(
            "kb_exponent",
            format!("must be >= 0, got {exponent}"),
        ));
    }
    Ok(cos_measured_eq7(f, x, y)?.powf(-exponent))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn eq2_matches_eq1_of_straight_line() {
        // Intruder at X = X_a - V_x t, Z = -V_z t (t = time to collision); eq. (1) then eq. (2).
        let (f, r, vx, vz, cpa) = (600.0, 2.0, 5.0, -60.0, 3.0);
        for t in [1.0, 2.5, 4.0] {
            let xa = cpa * r;
            let p1 = pinhole_eq1(f, [xa - vx * t, 0.0, -vz * t], [r, r]).unwrap();
            let p2 = eq2_params(f, r, vx, vz, cpa, t).unwrap();
            assert!((p1[0] - p2.x).abs() < 1e-9);
            assert!((p1[2] - p2.s).abs() < 1e-9);
            // numerical real-time derivative (real time s = -t)
            let h = 1e-5;
            let a = pinhole_eq1(f, [xa - vx * (t - h), 0.0, -vz * (t - h)], [r, r]).unwrap();
            let b = pinhole_eq1(f, [xa - vx * (t + h), 0.0, -vz * (t + h)], [r, r]).unwrap();
            assert!(((a[0] - b[0]) / (2.0 * h) - p2.dx).abs() < 1e-5);
            assert!(((a[2] - b[2]) / (2.0 * h) - p2.ds).abs() < 1e-5);
            assert!((cpa_eq3(p2.dx, p2.ds).unwrap() - cpa).abs() < 1e-12);
            assert!((time_to_collision(p2.s, p2.ds).unwrap() - t).abs() < 1e-12);
        }
    }

    #[test]
    fn kb_is_one_on_axis_and_below_k() {
        assert!((k_b_eq7(600.0, 0.0, 0.0, 0.8).unwrap() - 1.0).abs() < 1e-15);
        let c = cos_measured_eq7(600.0, 600.0, 0.0).unwrap();
        assert!((c - 0.5f64.sqrt()).abs() < 1e-15);
        assert!((k_eq6(20.0, 40.0, 0.0, 0.0).unwrap() - 1.0).abs() < 1e-15);
        assert!(k_eq6(20.0, 40.0, 0.0, std::f64::consts::PI).is_err());
    }

    #[test]
    fn bad_inputs() {
        assert!(pinhole_eq1(600.0, [0.0, 0.0, -1.0], [1.0, 1.0]).is_err());
        assert!(pinhole_eq1(f64::NAN, [0.0, 0.0, 1.0], [1.0, 1.0]).is_err());
        assert!(eq2_params(600.0, 1.0, 0.0, 10.0, 0.0, 1.0).is_err());
        assert!(cpa_eq3(1.0, 0.0).is_err());
        assert!(time_to_collision(1.0, -1.0).is_err());
    }
}
