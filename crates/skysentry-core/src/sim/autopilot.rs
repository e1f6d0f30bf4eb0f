//! Autopilot by successive loop closure and straight-line waypoint path following.
//!
//! B&M (Beard & McLain 2012):
//! * transfer-function coefficients a_φ1, a_φ2, a_θ1..3, a_V1, a_V2, a_β1, a_β2: Chapter 5,
//!   Section 5.4;
//! * loop design (roll attitude → course, sideslip, pitch attitude → altitude, airspeed with
//!   throttle) and its gain formulas from the saturation limits and bandwidth separation: Chapter 6,
//!   Sections 6.3.1–6.3.4 (lateral) and 6.4.1–6.4.4 (longitudinal);
//! * straight-line path following χ_c = χ_q − χ_∞ (2/π) atan(k_path e_py) and the altitude command
//!   along the line: Chapter 10, Section 10.2;
//! * waypoint switching on the half-plane through each waypoint: Chapter 11, Section 11.1.
//!
//! Trim values are fed forward (δe*, δt*, θ*) so the integrators only correct residuals. All gains
//! are designed at the trim airspeed; they are exposed in [`AutopilotConfig`].

use super::aircraft::{AircraftParams, Controls, GRAVITY, State, Trim, air_data};
use crate::error::{CoreError, CoreResult};
use std::f64::consts::{FRAC_PI_2, PI};

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let mut x = (a + PI).rem_euclid(2.0 * PI) - PI;
    if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

/// Design parameters of the successive-loop-closure autopilot (B&M Chapter 6 notation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    /// Bank-angle limit φ_max [deg]: sets the turn rate (Fig. 7 check: 90° in about 4 s).
    pub phi_max_deg: f64,
    /// Roll error that saturates the aileron, e_φ^max [deg] (B&M 6.3.1).
    pub e_phi_max_deg: f64,
    /// Roll-loop damping ζ_φ.
    pub zeta_phi: f64,
    /// Course/roll bandwidth separation W_χ (B&M 6.3.2, 5–10).
    pub w_chi: f64,
    /// Course-loop damping ζ_χ.
    pub zeta_chi: f64,
    /// Sideslip error that saturates the rudder e_β^max [deg] and damping ζ_β (B&M 6.3.3).
    pub e_beta_max_deg: f64,
    pub zeta_beta: f64,
    /// Pitch error that saturates the elevator e_θ^max [deg], damping ζ_θ (B&M 6.4.1).
    pub e_theta_max_deg: f64,
    pub zeta_theta: f64,
    /// Altitude/pitch bandwidth separation W_h and damping ζ_h (B&M 6.4.2).
    pub w_h: f64,
    pub zeta_h: f64,
    /// Pitch-command limit θ_max [deg].
    pub theta_max_deg: f64,
    /// Stall protection: the bank limit is also capped at acos(C_L* / C_L(f · α_0)) so that the
    /// load factor of a level turn never needs more than the fraction f of the stall angle α_0
    /// (our choice; at 17 m/s the 13.5 kg Aerosonde cannot hold 45° level).
    pub alpha_max_frac: f64,
    /// Airspeed-with-throttle natural frequency ω_nV [rad/s] and damping ζ_V (B&M 6.4.3).
    pub omega_v: f64,
    pub zeta_v: f64,
    /// Path-following gain k_path [1/m] and approach angle χ_∞ [deg] (B&M 10.2).
    pub k_path: f64,
    pub chi_inf_deg: f64,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self {
            phi_max_deg: 45.0,
            e_phi_max_deg: 15.0,
            zeta_phi: 0.9,
            w_chi: 7.0,
            zeta_chi: 1.0,
            e_beta_max_deg: 10.0,
            zeta_beta: 0.707,
            e_theta_max_deg: 10.0,
            zeta_theta: 0.707,
            w_h: 15.0,
            zeta_h: 0.9,
            theta_max_deg: 30.0,
            alpha_max_frac: 0.9,
            omega_v: 1.0,
            zeta_v: 0.9,
            k_path: 0.02,
            chi_inf_deg: 60.0,
        }
    }
}

impl AutopilotConfig {
    /// Validate every field (positive and finite where required).
    pub fn validate(&self) -> CoreResult<()> {
        let pos = [
            ("phi_max_deg", self.phi_max_deg),
            ("e_phi_max_deg", self.e_phi_max_deg),
            ("zeta_phi", self.zeta_phi),
            ("w_chi", self.w_chi),
            ("zeta_chi", self.zeta_chi),
            ("e_beta_max_deg", self.e_beta_max_deg),
            ("zeta_beta", self.zeta_beta),
            ("e_theta_max_deg", self.e_theta_max_deg),
            ("zeta_theta", self.zeta_theta),
            ("w_h", self.w_h),
            ("zeta_h", self.zeta_h),
            ("theta_max_deg", self.theta_max_deg),
            ("alpha_max_frac", self.alpha_max_frac),
            ("omega_v", self.omega_v),
            ("zeta_v", self.zeta_v),
            ("k_path", self.k_path),
            ("chi_inf_deg", self.chi_inf_deg),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(CoreError::value(
                    format!("autopilot.{name}"),
                    format!("must be positive and finite, got {v}"),
                ));
            }
        }
        if self.phi_max_deg >= 80.0 {
            return Err(CoreError::value(
                "autopilot.phi_max_deg",
                format!("must be below 80, got {}", self.phi_max_deg),
            ));
        }
        if self.alpha_max_frac > 1.0 {
            return Err(CoreError::value(
                "autopilot.alpha_max_frac",
                format!("must be at most 1, got {}", self.alpha_max_frac),
            ));
        }
        if self.chi_inf_deg > 90.0 {
            return Err(CoreError::value(
                "autopilot.chi_inf_deg",
                format!("must be at most 90, got {}", self.chi_inf_deg),
            ));
        }
        Ok(())
    }
}

/// Gains of the loops, derived at trim (B&M Chapter 6 formulas).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub kp_phi: f64,
    pub kd_phi: f64,
    pub kp_chi: f64,
    pub ki_chi: f64,
    pub kp_beta: f64,
    pub ki_beta: f64,
    pub kp_theta: f64,
    pub kd_theta: f64,
    pub kp_h: f64,
    pub ki_h: f64,
    pub kp_v: f64,
    pub ki_v: f64,
}

/// Design the gains at trim `trim` (B&M 5.4 coefficients; 6.3–6.4 gain formulas).
pub fn design_gains(p: &AircraftParams, trim: &Trim, cfg: &AutopilotConfig) -> Gains {
    let va = trim.va;
    let d2r = PI / 180.0;
    let gam = p.jx * p.jz - p.jxz * p.jxz;
    let g3 = p.jz / gam;
    let g4 = p.jxz / gam;
    // roll (B&M 5.4.1): a_φ1, a_φ2
    let c_pp = g3 * p.c_ell_p + g4 * p.c_n_p;
    let c_pda = g3 * p.c_ell_delta_a + g4 * p.c_n_delta_a;
    let qsb = 0.5 * p.rho * va * va * p.s_wing * p.b;
    let a_phi1 = -qsb * c_pp * p.b / (2.0 * va);
    let a_phi2 = qsb * c_pda;
    let e_phi = cfg.e_phi_max_deg * d2r;
    let kp_phi = p.delta_max / e_phi * a_phi2.signum();
    let wn_phi = (a_phi2.abs() * p.delta_max / e_phi).sqrt();
    let kd_phi = (2.0 * cfg.zeta_phi * wn_phi - a_phi1) / a_phi2;
    // course (B&M 6.3.2)
    let wn_chi = wn_phi / cfg.w_chi;
    let kp_chi = 2.0 * cfg.zeta_chi * wn_chi * va / GRAVITY;
    let ki_chi = wn_chi * wn_chi * va / GRAVITY;
    // sideslip (B&M 5.4.1 a_β; 6.3.3)
    let a_beta1 = -p.rho * va * p.s_wing / (2.0 * p.mass) * p.c_y_beta;
    let a_beta2 = p.rho * va * p.s_wing / (2.0 * p.mass) * p.c_y_delta_r;
    let e_beta = cfg.e_beta_max_deg * d2r;
    let kp_beta = p.delta_max / e_beta * a_beta2.signum();
    let ki_beta = ((a_beta1 + a_beta2 * kp_beta) / (2.0 * cfg.zeta_beta)).powi(2) / a_beta2;
    // pitch (B&M 5.4.2 a_θ; 6.4.1)
    let k = p.rho * va * va * p.c * p.s_wing / (2.0 * p.jy);
    let a_th1 = -k * p.c_m_q * p.c / (2.0 * va);
    let a_th2 = -k * p.c_m_alpha;
    let a_th3 = k * p.c_m_delta_e;
    let e_th = cfg.e_theta_max_deg * d2r;
    let kp_theta = p.delta_max / e_th * a_th3.signum();
    let wn_th = (a_th2 + kp_theta * a_th3).abs().sqrt();
    let kd_theta = (2.0 * cfg.zeta_theta * wn_th - a_th1) / a_th3;
    let k_th_dc = kp_theta * a_th3 / (a_th2 + kp_theta * a_th3);
    // altitude from pitch (6.4.2)
    let wn_h = wn_th / cfg.w_h;
    let ki_h = wn_h * wn_h / (k_th_dc * va);
    let kp_h = 2.0 * cfg.zeta_h * wn_h / (k_th_dc * va);
    // airspeed with throttle (5.4.3 a_V; 6.4.3)
    let a_v1 = p.rho * va * p.s_wing / p.mass
        * (p.c_d_0 + p.c_d_alpha * trim.alpha + p.c_d_delta_e * trim.delta_e)
        + p.rho * p.s_prop * p.c_prop * va / p.mass;
    let a_v2 = p.rho * p.s_prop * p.c_prop * p.k_motor * p.k_motor * trim.delta_t / p.mass;
    let kp_v = (2.0 * cfg.zeta_v * cfg.omega_v - a_v1) / a_v2;
    let ki_v = cfg.omega_v * cfg.omega_v / a_v2;
    Gains {
        kp_phi,
        kd_phi,
        kp_chi,
        ki_chi,
        kp_beta,
        ki_beta,
        kp_theta,
        kd_theta,
        kp_h,
        ki_h,
        kp_v,
        ki_v,
    }
}

/// Commands to the inner loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands {
    /// Course χ_c [rad].
    pub course: f64,
    /// Altitude h_c [m].
    pub altitude: f64,
    /// Airspeed V_a^c [m/s].
    pub airspeed: f64,
}

/// Successive-loop-closure autopilot with integrator states.
#[derive(Debug, Clone)]
pub struct Autopilot {
    pub gains: Gains,
    pub trim: Trim,
    cfg: AutopilotConfig,
    int_chi: f64,
    int_beta: f64,
    int_h: f64,
    int_v: f64,
    delta_max: f64,
    /// Effective bank limit [rad] (configured limit and stall protection).
    pub phi_max: f64,
}

fn sat(x: f64, lim: f64) -> f64 {
    x.clamp(-lim, lim)
}

impl Autopilot {
    /// Autopilot designed at `trim` for aircraft `p`.
    pub fn new(p: &AircraftParams, trim: Trim, cfg: AutopilotConfig) -> CoreResult<Self> {
        cfg.validate()?;
        let weight = p.mass * GRAVITY;
        let cl_trim = weight / (0.5 * p.rho * trim.va * trim.va * p.s_wing);
        let cl_max = super::aircraft::c_lift(p, cfg.alpha_max_frac * p.alpha0);
        let phi_stall = if cl_max > cl_trim {
            (cl_trim / cl_max).acos()
        } else {
            0.0
        };
        let phi_max = (cfg.phi_max_deg * PI / 180.0).min(phi_stall);
        if phi_max < 5f64.to_radians() {
            return Err(CoreError::value(
                "airspeed",
                format!("too close to stall at {} m/s to turn", trim.va),
            ));
        }
        Ok(Self {
            phi_max,
            gains: design_gains(p, &trim, &cfg),
            trim,
            cfg,
            int_chi: 0.0,
            int_beta: 0.0,
            int_h: 0.0,
            int_v: 0.0,
            delta_max: p.delta_max,
        })
    }

    /// One control update of period `dt` (B&M Chapter 6 loops, PI integrators with anti-windup by
    /// conditional integration).
    pub fn update(&mut self, s: &State, cmd: &Commands, wind_body: &[f64; 3], dt: f64) -> Controls {
        let g = self.gains;
        let d2r = PI / 180.0;
        let (va, _alpha, beta) = air_data(s, wind_body);
        // lateral: course -> roll -> aileron (B&M 6.3.1-6.3.2)
        let chi = s.course();
        let e_chi = wrap_pi(cmd.course - chi);
        let phi_max = self.phi_max;
        let phi_unsat = g.kp_chi * e_chi + g.ki_chi * self.int_chi;
        if phi_unsat.abs() < phi_max {
            self.int_chi += e_chi * dt;
        }
        let phi_c = sat(g.kp_chi * e_chi + g.ki_chi * self.int_chi, phi_max);
        let delta_a = sat(g.kp_phi * (phi_c - s.phi) - g.kd_phi * s.p, self.delta_max);
        // sideslip hold -> rudder (B&M 6.3.3)
        let dr_unsat = -g.kp_beta * beta - g.ki_beta * self.int_beta;
        if dr_unsat.abs() < self.delta_max {
            self.int_beta += beta * dt;
        }
        let delta_r = sat(
            -g.kp_beta * beta - g.ki_beta * self.int_beta,
            self.delta_max,
        );
        // longitudinal: altitude -> pitch -> elevator (B&M 6.4.1-6.4.2), trim fed forward
        let h = -s.pd;
        let e_h = cmd.altitude - h;
        let th_max = self.cfg.theta_max_deg * d2r;
        let th_unsat = self.trim.alpha + g.kp_h * e_h + g.ki_h * self.int_h;
        if th_unsat.abs() < th_max {
            self.int_h += e_h * dt;
        }
        let theta_c = sat(self.trim.alpha + g.kp_h * e_h + g.ki_h * self.int_h, th_max);
        let delta_e = sat(
            self.trim.delta_e + g.kp_theta * (theta_c - s.theta) - g.kd_theta * s.q,
            self.delta_max,
        );
        // airspeed -> throttle (B&M 6.4.3)
        let e_v = cmd.airspeed - va;
        let dt_unsat = self.trim.delta_t + g.kp_v * e_v + g.ki_v * self.int_v;
        if (0.0..=1.0).contains(&dt_unsat) {
            self.int_v += e_v * dt;
        }
        let delta_t = (self.trim.delta_t + g.kp_v * e_v + g.ki_v * self.int_v).clamp(0.0, 1.0);
        Controls {
            delta_e,
            delta_a,
            delta_r,
            delta_t,
        }
    }
}

/// Straight-line waypoint path (B&M Chapters 10–11): a polyline of NED waypoints followed at
/// constant altitude of each segment's end point.
#[derive(Debug, Clone)]
pub struct WaypointPath {
    pub waypoints: Vec<[f64; 3]>,
    segment: usize,
}

impl WaypointPath {
    /// Path through at least two distinct waypoints.
    pub fn new(waypoints: Vec<[f64; 3]>) -> CoreResult<Self> {
        if waypoints.len() < 2 {
            return Err(CoreError::value(
                "waypoints",
                format!("need at least 2 waypoints, got {}", waypoints.len()),
            ));
        }
        for (i, w) in waypoints.iter().enumerate() {
            if w.iter().any(|v| !v.is_finite()) {
                return Err(CoreError::value(
                    "waypoints",
                    format!("waypoint {i} is not finite"),
                ));
            }
        }
        for i in 1..waypoints.len() {
            let (a, b) = (waypoints[i - 1], waypoints[i]);
            if (b[0] - a[0]).hypot(b[1] - a[1]) < 1e-6 {
                return Err(CoreError::value(
                    "waypoints",
                    format!("waypoints {} and {i} coincide horizontally", i - 1),
                ));
            }
        }
        Ok(Self {
            waypoints,
            segment: 0,
        })
    }

    /// Current segment endpoints (r, end).
    pub fn current(&self) -> ([f64; 3], [f64; 3]) {
        let i = self.segment.min(self.waypoints.len() - 2);
        (self.waypoints[i], self.waypoints[i + 1])
    }

    /// Course of the current segment χ_q.
    pub fn course(&self) -> f64 {
        let (a, b) = self.current();
        (b[1] - a[1]).atan2(b[0] - a[0])
    }

    /// Signed cross-track error e_py (right of the path positive; B&M eq. 10.2).
    pub fn cross_track(&self, pn: f64, pe: f64) -> f64 {
        let (a, _) = self.current();
        let chi_q = self.course();
        -chi_q.sin() * (pn - a[0]) + chi_q.cos() * (pe - a[1])
    }

    /// Switch segments at the half-plane through the next waypoint (B&M 11.1), then return the
    /// course and altitude commands of straight-line following (B&M 10.2).
    pub fn follow(&mut self, pn: f64, pe: f64, cfg: &AutopilotConfig) -> (f64, f64) {
        while self.segment + 2 < self.waypoints.len() {
            let (a, b) = self.current();
            let q = [b[0] - a[0], b[1] - a[1]];
            if (pn - b[0]) * q[0] + (pe - b[1]) * q[1] >= 0.0 {
                self.segment += 1;
            } else {
                break;
            }
        }
        let chi_q = self.course();
        let e_py = self.cross_track(pn, pe);
        let chi_inf = cfg.chi_inf_deg * PI / 180.0;
        let chi_c = chi_q - chi_inf * 2.0 / PI * (cfg.k_path * e_py).atan();
        (chi_c, self.altitude_command(pn, pe))
    }

    /// Altitude command of straight-line following, h_c = −r_d − s_h · q_d / |q_h| with s_h the
    /// along-track distance from the segment start (B&M eq. 10.5).
    pub fn altitude_command(&self, pn: f64, pe: f64) -> f64 {
        let (a, b) = self.current();
        let q = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let qh = q[0].hypot(q[1]);
        let along = ((pn - a[0]) * q[0] + (pe - a[1]) * q[1]) / qh;
        -a[2] - along * q[2] / qh
    }
}

/// Angle (rad) by which a course differs from the path course; positive = right of path course.
pub fn course_offset(chi: f64, chi_q: f64) -> f64 {
    wrap_pi(chi - chi_q)
}

/// True when the course χ points back towards the path from cross-track error `e_py`
/// (e.g. right of the path, heading left of the path course). Used by the avoidance return.
pub fn heading_towards_path(chi: f64, chi_q: f64, e_py: f64) -> bool {
    let off = course_offset(chi, chi_q);
    // moving laterally towards the path: sin(off) has the opposite sign to e_py; also require
    // heading forward along the path (|off| < 90°)
    off.sin() * e_py < 0.0 && off.abs() < FRAC_PI_2
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn wrap() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-12);
        assert!((wrap_pi(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn path_rejects_bad() {
        assert!(WaypointPath::new(vec![[0.0; 3]]).is_err());
        assert!(WaypointPath::new(vec![[0.0; 3], [0.0, 0.0, -5.0]]).is_err());
        assert!(WaypointPath::new(vec![[0.0; 3], [f64::NAN, 0.0, 0.0]]).is_err());
    }

    #[test]
    fn cross_track_sign() {
        let p = WaypointPath::new(vec![[0.0, 0.0, -100.0], [1000.0, 0.0, -100.0]]).unwrap();
        assert!(p.cross_track(10.0, 5.0) > 0.0);
        assert!(p.cross_track(10.0, -5.0) < 0.0);
        assert!(heading_towards_path(-0.3, 0.0, 5.0));
        assert!(!heading_towards_path(0.3, 0.0, 5.0));
    }
}
