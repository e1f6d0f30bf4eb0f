//! Aerosonde 6-DoF rigid-body model (own craft of seed 001, Section III: "the Aerosonde UAV which
//! model was constructed based on [9]").
//!
//! Equations and parameters from R. W. Beard and T. W. McLain, *Small Unmanned Aircraft: Theory and
//! Practice*, Princeton University Press, 2012 ("B&M" below):
//! * kinematics and dynamics: B&M Chapter 3, eqs. (3.14)–(3.17), inertia constants Γ of eq. (3.13);
//! * aerodynamic and propulsion forces and moments: B&M Chapter 4, Section 4.2–4.3
//!   (lift blending σ(α), parabolic drag, the propeller model of Section 4.3);
//! * parameter values: B&M Appendix E, Section E.2 (Aerosonde UAV), Table E.2 (every value of
//!   [`AEROSONDE`] cites it; the field doc says which row).
//!
//! The state uses Euler angles (B&M Chapter 3), adequate here because no manoeuvre approaches
//! ±90° pitch; the integrator is classic RK4 (fixed step, chosen by the caller).

use crate::error::{CoreError, CoreResult};

/// Gravity acceleration [m/s²] (B&M Chapter 4, "g = 9.81").
pub const GRAVITY: f64 = 9.81;

/// Airframe, aerodynamic and propulsion parameters of a fixed-wing aircraft (B&M Chapter 4 names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AircraftParams {
    /// Mass m [kg].
    pub mass: f64,
    /// Moments and product of inertia J_x, J_y, J_z, J_xz [kg m²].
    pub jx: f64,
    pub jy: f64,
    pub jz: f64,
    pub jxz: f64,
    /// Wing area S [m²], span b [m], mean chord c [m].
    pub s_wing: f64,
    pub b: f64,
    pub c: f64,
    /// Propeller disc area S_prop [m²], air density ρ [kg/m³].
    pub s_prop: f64,
    pub rho: f64,
    /// Motor constant k_motor, propeller torque constants k_Tp, k_Ω, Oswald factor e.
    pub k_motor: f64,
    pub k_tp: f64,
    pub k_omega: f64,
    pub e: f64,
    /// Longitudinal coefficients.
    pub c_l_0: f64,
    pub c_l_alpha: f64,
    pub c_l_q: f64,
    pub c_l_delta_e: f64,
    pub c_d_0: f64,
    pub c_d_alpha: f64,
    pub c_d_p: f64,
    pub c_d_q: f64,
    pub c_d_delta_e: f64,
    pub c_m_0: f64,
    pub c_m_alpha: f64,
    pub c_m_q: f64,
    pub c_m_delta_e: f64,
    /// Lateral coefficients (side force Y, rolling moment ℓ, yawing moment n).
    pub c_y_0: f64,
    pub c_y_beta: f64,
    pub c_y_p: f64,
    pub c_y_r: f64,
    pub c_y_delta_a: f64,
    pub c_y_delta_r: f64,
    pub c_ell_0: f64,
    pub c_ell_beta: f64,
    pub c_ell_p: f64,
    pub c_ell_r: f64,
    pub c_ell_delta_a: f64,
    pub c_ell_delta_r: f64,
    pub c_n_0: f64,
    pub c_n_beta: f64,
    pub c_n_p: f64,
    pub c_n_r: f64,
    pub c_n_delta_a: f64,
    pub c_n_delta_r: f64,
    /// Propeller efficiency C_prop, stall blending rate M, stall angle α_0 [rad], ε.
    pub c_prop: f64,
    pub m_blend: f64,
    pub alpha0: f64,
    pub epsilon: f64,
    /// Control-surface deflection limit [rad] (not in Table E.2; B&M Chapter 6 uses ±45° for the
    /// gain design examples — our choice, exposed here).
    pub delta_max: f64,
}

/// The Aerosonde UAV: every value from B&M (2012) Appendix E.2, Table E.2 ("Aerosonde UAV
/// parameters"), physical parameters (top block) and aerodynamic coefficients (longitudinal and
/// lateral blocks); `delta_max` is our choice (see its field doc).
pub const AEROSONDE: AircraftParams = AircraftParams {
    mass: 13.5,                             // Table E.2, physical: m = 13.5 kg
    jx: 0.8244,                             // Table E.2, physical: J_x = 0.8244 kg m^2
    jy: 1.135,                              // Table E.2, physical: J_y = 1.135 kg m^2
    jz: 1.759,                              // Table E.2, physical: J_z = 1.759 kg m^2
    jxz: 0.1204,                            // Table E.2, physical: J_xz = 0.1204 kg m^2
    s_wing: 0.55,                           // Table E.2, physical: S = 0.55 m^2
    b: 2.8956,                              // Table E.2, physical: b = 2.8956 m
    c: 0.18994,                             // Table E.2, physical: c = 0.18994 m
    s_prop: 0.2027,                         // Table E.2, physical: S_prop = 0.2027 m^2
    rho: 1.2682,                            // Table E.2, physical: rho = 1.2682 kg/m^3
    k_motor: 80.0,                          // Table E.2, physical: k_motor = 80
    k_tp: 0.0,                              // Table E.2, physical: k_Tp = 0
    k_omega: 0.0,                           // Table E.2, physical: k_Omega = 0
    e: 0.9,                                 // Table E.2, physical: e = 0.9
    c_l_0: 0.28,                            // Table E.2, longitudinal: C_L0
    c_l_alpha: 3.45,                        // Table E.2, longitudinal: C_Lalpha
    c_l_q: 0.0,                             // Table E.2, longitudinal: C_Lq
    c_l_delta_e: -0.36,                     // Table E.2, longitudinal: C_Ldelta_e
    c_d_0: 0.03,                            // Table E.2, longitudinal: C_D0
    c_d_alpha: 0.30,                        // Table E.2, longitudinal: C_Dalpha
    c_d_p: 0.0437,                          // Table E.2, longitudinal: C_Dp
    c_d_q: 0.0,                             // Table E.2, longitudinal: C_Dq
    c_d_delta_e: 0.0,                       // Table E.2, longitudinal: C_Ddelta_e
    c_m_0: -0.02338,                        // Table E.2, longitudinal: C_m0
    c_m_alpha: -0.38,                       // Table E.2, longitudinal: C_malpha
    c_m_q: -3.6,                            // Table E.2, longitudinal: C_mq
    c_m_delta_e: -0.5,                      // Table E.2, longitudinal: C_mdelta_e
    c_y_0: 0.0,                             // Table E.2, lateral: C_Y0
    c_y_beta: -0.98,                        // Table E.2, lateral: C_Ybeta
    c_y_p: 0.0,                             // Table E.2, lateral: C_Yp
    c_y_r: 0.0,                             // Table E.2, lateral: C_Yr
    c_y_delta_a: 0.0,                       // Table E.2, lateral: C_Ydelta_a
    c_y_delta_r: -0.17,                     // Table E.2, lateral: C_Ydelta_r
    c_ell_0: 0.0,                           // Table E.2, lateral: C_l0
    c_ell_beta: -0.12,                      // Table E.2, lateral: C_lbeta
    c_ell_p: -0.26,                         // Table E.2, lateral: C_lp
    c_ell_r: 0.14,                          // Table E.2, lateral: C_lr
    c_ell_delta_a: 0.08,                    // Table E.2, lateral: C_ldelta_a
    c_ell_delta_r: 0.105,                   // Table E.2, lateral: C_ldelta_r
    c_n_0: 0.0,                             // Table E.2, lateral: C_n0
    c_n_beta: 0.25,                         // Table E.2, lateral: C_nbeta
    c_n_p: 0.022,                           // Table E.2, lateral: C_np
    c_n_r: -0.35,                           // Table E.2, lateral: C_nr
    c_n_delta_a: 0.06,                      // Table E.2, lateral: C_ndelta_a
    c_n_delta_r: -0.032,                    // Table E.2, lateral: C_ndelta_r
    c_prop: 1.0,                            // Table E.2, longitudinal: C_prop
    m_blend: 50.0,                          // Table E.2, longitudinal: M
    alpha0: 0.4712,                         // Table E.2, longitudinal: alpha_0
    epsilon: 0.1592,                        // Table E.2, longitudinal: epsilon
    delta_max: std::f64::consts::FRAC_PI_4, // our choice: +-45 deg surfaces (B&M Ch. 6 examples)
};

/// Names and values of [`AEROSONDE`] with their source, for documentation and the Python API.
pub fn aerosonde_table() -> Vec<(&'static str, f64, &'static str)> {
    let p = AEROSONDE;
    let t = "Beard & McLain 2012, App. E.2, Table E.2";
    vec![
        ("mass", p.mass, t),
        ("Jx", p.jx, t),
        ("Jy", p.jy, t),
        ("Jz", p.jz, t),
        ("Jxz", p.jxz, t),
        ("S_wing", p.s_wing, t),
        ("b", p.b, t),
        ("c", p.c, t),
        ("S_prop", p.s_prop, t),
        ("rho", p.rho, t),
        ("k_motor", p.k_motor, t),
        ("k_T_p", p.k_tp, t),
        ("k_Omega", p.k_omega, t),
        ("e", p.e, t),
        ("C_L_0", p.c_l_0, t),
        ("C_L_alpha", p.c_l_alpha, t),
        ("C_L_q", p.c_l_q, t),
        ("C_L_delta_e", p.c_l_delta_e, t),
        ("C_D_0", p.c_d_0, t),
        ("C_D_alpha", p.c_d_alpha, t),
        ("C_D_p", p.c_d_p, t),
        ("C_D_q", p.c_d_q, t),
        ("C_D_delta_e", p.c_d_delta_e, t),
        ("C_m_0", p.c_m_0, t),
        ("C_m_alpha", p.c_m_alpha, t),
        ("C_m_q", p.c_m_q, t),
        ("C_m_delta_e", p.c_m_delta_e, t),
        ("C_Y_0", p.c_y_0, t),
        ("C_Y_beta", p.c_y_beta, t),
        ("C_Y_p", p.c_y_p, t),
        ("C_Y_r", p.c_y_r, t),
        ("C_Y_delta_a", p.c_y_delta_a, t),
        ("C_Y_delta_r", p.c_y_delta_r, t),
        ("C_ell_0", p.c_ell_0, t),
        ("C_ell_beta", p.c_ell_beta, t),
        ("C_ell_p", p.c_ell_p, t),
        ("C_ell_r", p.c_ell_r, t),
        ("C_ell_delta_a", p.c_ell_delta_a, t),
        ("C_ell_delta_r", p.c_ell_delta_r, t),
        ("C_n_0", p.c_n_0, t),
        ("C_n_beta", p.c_n_beta, t),
        ("C_n_p", p.c_n_p, t),
        ("C_n_r", p.c_n_r, t),
        ("C_n_delta_a", p.c_n_delta_a, t),
        ("C_n_delta_r", p.c_n_delta_r, t),
        ("C_prop", p.c_prop, t),
        ("M", p.m_blend, t),
        ("alpha0", p.alpha0, t),
        ("epsilon", p.epsilon, t),
        (
            "delta_max",
            p.delta_max,
            "our choice (B&M Ch. 6 gain-design examples use 45 deg)",
        ),
    ]
}

/// Rigid-body state (B&M Chapter 3): NED position, body velocities, Euler angles, body rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    pub pn: f64,
    pub pe: f64,
    pub pd: f64,
    pub u: f64,
    pub v: f64,
    pub w: f64,
    pub phi: f64,
    pub theta: f64,
    pub psi: f64,
    pub p: f64,
    pub q: f64,
    pub r: f64,
}

impl State {
    fn to_array(self) -> [f64; 12] {
        [
            self.pn, self.pe, self.pd, self.u, self.v, self.w, self.phi, self.theta, self.psi,
            self.p, self.q, self.r,
        ]
    }
    fn from_array(a: [f64; 12]) -> Self {
        Self {
            pn: a[0],
            pe: a[1],
            pd: a[2],
            u: a[3],
            v: a[4],
            w: a[5],
            phi: a[6],
            theta: a[7],
            psi: a[8],
            p: a[9],
            q: a[10],
            r: a[11],
        }
    }
    /// NED position.
    pub fn position(&self) -> [f64; 3] {
        [self.pn, self.pe, self.pd]
    }
    /// Inertial (ground) velocity in NED, R_b^v · (u, v, w) (B&M eq. 3.14).
    pub fn velocity_ned(&self) -> [f64; 3] {
        let r = rot_body_to_ned(self.phi, self.theta, self.psi);
        mat_vec(&r, &[self.u, self.v, self.w])
    }
    /// Ground course χ = atan2(ṗe, ṗn) (B&M Chapter 2).
    pub fn course(&self) -> f64 {
        let v = self.velocity_ned();
        v[1].atan2(v[0])
    }
}

/// Control inputs: elevator, aileron, rudder [rad], throttle [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controls {
    pub delta_e: f64,
    pub delta_a: f64,
    pub delta_r: f64,
    pub delta_t: f64,
}

/// 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// Matrix–vector product.
pub fn mat_vec(m: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// Transpose-times-vector (Mᵀ v).
pub fn mat_t_vec(m: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// Rotation from body to vehicle/NED frame R_b^v(φ, θ, ψ) (B&M eq. 2.4 transposed; used in
/// eq. 3.14). Its transpose maps NED vectors into the body frame.
pub fn rot_body_to_ned(phi: f64, theta: f64, psi: f64) -> Mat3 {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    [
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ]
}

/// Air data: airspeed V_a, angle of attack α, sideslip β (B&M eq. 2.8 with wind in body axes).
pub fn air_data(s: &State, wind_body: &[f64; 3]) -> (f64, f64, f64) {
    let ur = s.u - wind_body[0];
    let vr = s.v - wind_body[1];
    let wr = s.w - wind_body[2];
    let va = (ur * ur + vr * vr + wr * wr).sqrt();
    let alpha = wr.atan2(ur);
    let beta = if va > 1e-9 {
        (vr / va).clamp(-1.0, 1.0).asin()
    } else {
        0.0
    };
    (va, alpha, beta)
}

/// Lift coefficient with stall blending σ(α) (B&M Section 4.2.1, eqs. 4.9–4.10).
pub fn c_lift(p: &AircraftParams, alpha: f64) -> f64 {
    let (sa, ca) = alpha.sin_cos();
    c_lift_sc(p, alpha, sa, ca)
}

/// [`c_lift`] with sin α and cos α given.
fn c_lift_sc(p: &AircraftParams, alpha: f64, sa: f64, ca: f64) -> f64 {
    let m = p.m_blend;
    let a0 = p.alpha0;
    // exponentials clamp to keep σ finite for extreme α
    let e1 = (-m * (alpha - a0)).clamp(-50.0, 50.0).exp();
    let e2 = (m * (alpha + a0)).clamp(-50.0, 50.0).exp();
    let sigma = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2));
    let flat = 2.0 * alpha.signum() * sa * sa * ca;
    (1.0 - sigma) * (p.c_l_0 + p.c_l_alpha * alpha) + sigma * flat
}

/// Drag coefficient, parabolic model C_D(α) = C_Dp + (C_L0 + C_Lα α)²/(π e AR) (B&M eq. 4.11).
pub fn c_drag(p: &AircraftParams, alpha: f64) -> f64 {
    let ar = p.b * p.b / p.s_wing;
    let cl = p.c_l_0 + p.c_l_alpha * alpha;
    p.c_d_p + cl * cl / (std::f64::consts::PI * p.e * ar)
}

/// Body forces and moments (B&M eqs. 4.18 and 4.20: gravity, aerodynamics, propeller).
/// Returns (fx, fy, fz, ℓ, m, n).
pub fn forces_moments(
    p: &AircraftParams,
    s: &State,
    c: &Controls,
    wind_body: &[f64; 3],
) -> [f64; 6] {
    forces_moments_trig(p, s, c, wind_body, s.phi.sin_cos(), s.theta.sin_cos())
}

/// [`forces_moments`] with (sin φ, cos φ) and (sin θ, cos θ) given (computed once per evaluation).
fn forces_moments_trig(
    p: &AircraftParams,
    s: &State,
    c: &Controls,
    wind_body: &[f64; 3],
    (sf, cf): (f64, f64),
    (st, ct): (f64, f64),
) -> [f64; 6] {
    let (va, alpha, beta) = air_data(s, wind_body);
    let va_safe = va.max(1e-3);
    let qbar_s = 0.5 * p.rho * va * va * p.s_wing;
    let (sa, ca) = alpha.sin_cos();
    let cl = c_lift_sc(p, alpha, sa, ca);
    let cd = c_drag(p, alpha);
    let cx = -cd * ca + cl * sa;
    let cxq = -p.c_d_q * ca + p.c_l_q * sa;
    let cxde = -p.c_d_delta_e * ca + p.c_l_delta_e * sa;
    let cz = -cd * sa - cl * ca;
    let czq = -p.c_d_q * sa - p.c_l_q * ca;
    let czde = -p.c_d_delta_e * sa - p.c_l_delta_e * ca;
    let mg = p.mass * GRAVITY;
    let cq = p.c / (2.0 * va_safe);
    let bq = p.b / (2.0 * va_safe);
    let thrust = 0.5 * p.rho * p.s_prop * p.c_prop * ((p.k_motor * c.delta_t).powi(2) - va * va);
    let fx = -mg * st + qbar_s * (cx + cxq * cq * s.q + cxde * c.delta_e) + thrust;
    let fy = mg * ct * sf
        + qbar_s
            * (p.c_y_0
                + p.c_y_beta * beta
                + p.c_y_p * bq * s.p
                + p.c_y_r * bq * s.r
                + p.c_y_delta_a * c.delta_a
                + p.c_y_delta_r * c.delta_r);
    let fz = mg * ct * cf + qbar_s * (cz + czq * cq * s.q + czde * c.delta_e);
    let ell = qbar_s
        * p.b
        * (p.c_ell_0
            + p.c_ell_beta * beta
            + p.c_ell_p * bq * s.p
            + p.c_ell_r * bq * s.r
            + p.c_ell_delta_a * c.delta_a
            + p.c_ell_delta_r * c.delta_r)
        - p.k_tp * (p.k_omega * c.delta_t).powi(2);
    let mm = qbar_s
        * p.c
        * (p.c_m_0 + p.c_m_alpha * alpha + p.c_m_q * cq * s.q + p.c_m_delta_e * c.delta_e);
    let nn = qbar_s
        * p.b
        * (p.c_n_0
            + p.c_n_beta * beta
            + p.c_n_p * bq * s.p
            + p.c_n_r * bq * s.r
            + p.c_n_delta_a * c.delta_a
            + p.c_n_delta_r * c.delta_r);
    [fx, fy, fz, ell, mm, nn]
}

/// Inertia constants Γ, Γ1…Γ8 (B&M eq. 3.13).
#[derive(Debug, Clone, Copy)]
pub struct Gammas {
    pub g1: f64,
    pub g2: f64,
    pub g3: f64,
    pub g4: f64,
    pub g5: f64,
    pub g6: f64,
    pub g7: f64,
    pub g8: f64,
}

impl Gammas {
    /// Γ constants of B&M eq. (3.13).
    pub fn new(p: &AircraftParams) -> Self {
        let g = p.jx * p.jz - p.jxz * p.jxz;
        Self {
            g1: p.jxz * (p.jx - p.jy + p.jz) / g,
            g2: (p.jz * (p.jz - p.jy) + p.jxz * p.jxz) / g,
            g3: p.jz / g,
            g4: p.jxz / g,
            g5: (p.jz - p.jx) / p.jy,
            g6: p.jxz / p.jy,
            g7: ((p.jx - p.jy) * p.jx + p.jxz * p.jxz) / g,
            g8: p.jx / g,
        }
    }
}

/// The aircraft: parameters, Γ constants, state.
#[derive(Debug, Clone)]
pub struct Aircraft {
    pub params: AircraftParams,
    gam: Gammas,
    pub state: State,
}

impl Aircraft {
    /// New aircraft at `state`, validating the parameters.
    pub fn new(params: AircraftParams, state: State) -> CoreResult<Self> {
        for (name, v) in [
            ("mass", params.mass),
            ("jx", params.jx),
            ("jy", params.jy),
            ("jz", params.jz),
            ("s_wing", params.s_wing),
            ("b", params.b),
            ("c", params.c),
            ("rho", params.rho),
            ("e", params.e),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CoreError::value(
                    format!("aircraft.{name}"),
                    format!("must be positive and finite, got {v}"),
                ));
            }
        }
        if params.jx * params.jz - params.jxz * params.jxz <= 0.0 {
            return Err(CoreError::value(
                "aircraft.jxz",
                "inertia matrix is not positive definite",
            ));
        }
        Ok(Self {
            params,
            gam: Gammas::new(&params),
            state,
        })
    }

    /// Time derivative of the 12-state (B&M eqs. 3.14–3.17).
    pub fn derivatives(&self, s: &State, c: &Controls, wind_body: &[f64; 3]) -> [f64; 12] {
        let p = &self.params;
        let g = &self.gam;
        let (sf, cf) = s.phi.sin_cos();
        let (st, ct) = s.theta.sin_cos();
        let (sp, cp) = s.psi.sin_cos();
        let [fx, fy, fz, ell, mm, nn] = forces_moments_trig(p, s, c, wind_body, (sf, cf), (st, ct));
        let r = [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ];
        let pos_dot = mat_vec(&r, &[s.u, s.v, s.w]);
        let u_dot = s.r * s.v - s.q * s.w + fx / p.mass;
        let v_dot = s.p * s.w - s.r * s.u + fy / p.mass;
        let w_dot = s.q * s.u - s.p * s.v + fz / p.mass;
        let ct_safe = if ct.abs() < 1e-6 {
            1e-6_f64.copysign(ct)
        } else {
            ct
        };
        let tt = st / ct_safe;
        let phi_dot = s.p + s.q * sf * tt + s.r * cf * tt;
        let theta_dot = s.q * cf - s.r * sf;
        let psi_dot = (s.q * sf + s.r * cf) / ct_safe;
        let p_dot = g.g1 * s.p * s.q - g.g2 * s.q * s.r + g.g3 * ell + g.g4 * nn;
        let q_dot = g.g5 * s.p * s.r - g.g6 * (s.p * s.p - s.r * s.r) + mm / p.jy;
        let r_dot = g.g7 * s.p * s.q - g.g1 * s.q * s.r + g.g4 * ell + g.g8 * nn;
        [
            pos_dot[0], pos_dot[1], pos_dot[2], u_dot, v_dot, w_dot, phi_dot, theta_dot, psi_dot,
            p_dot, q_dot, r_dot,
        ]
    }

    /// Advance the state by one classic fourth-order Runge–Kutta step of length `dt`, controls and
    /// wind held constant over the step (zero-order hold, as a digital autopilot).
    pub fn rk4_step(&mut self, c: &Controls, wind_body: &[f64; 3], dt: f64) {
        let x0 = self.state.to_array();
        let k1 = self.derivatives(&self.state, c, wind_body);
        let k2 = self.derivatives(&State::from_array(add(&x0, &k1, dt / 2.0)), c, wind_body);
        let k3 = self.derivatives(&State::from_array(add(&x0, &k2, dt / 2.0)), c, wind_body);
        let k4 = self.derivatives(&State::from_array(add(&x0, &k3, dt)), c, wind_body);
        let mut x = x0;
        for i in 0..12 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.state = State::from_array(x);
    }
}

fn add(x: &[f64; 12], k: &[f64; 12], h: f64) -> [f64; 12] {
    let mut out = *x;
    for i in 0..12 {
        out[i] += h * k[i];
    }
    out
}

/// Wings-level, constant-altitude trim at airspeed `va` (no wind): angle of attack α*, elevator
/// δe*, throttle δt* (B&M Chapter 5, Section 5.3, straight-and-level trim with γ = 0, R = ∞).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trim {
    pub va: f64,
    pub alpha: f64,
    pub delta_e: f64,
    pub delta_t: f64,
}

impl Trim {
    /// Body state of the trim with heading `psi` at position (pn, pe, pd).
    pub fn state(&self, pn: f64, pe: f64, pd: f64, psi: f64) -> State {
        State {
            pn,
            pe,
            pd,
            u: self.va * self.alpha.cos(),
            v: 0.0,
            w: self.va * self.alpha.sin(),
            phi: 0.0,
            theta: self.alpha,
            psi,
            p: 0.0,
            q: 0.0,
            r: 0.0,
        }
    }
    /// Trim controls.
    pub fn controls(&self) -> Controls {
        Controls {
            delta_e: self.delta_e,
            delta_a: 0.0,
            delta_r: 0.0,
            delta_t: self.delta_t,
        }
    }
}

/// Compute the straight-and-level trim at airspeed `va` (B&M Section 5.3): the pitching moment
/// zero gives δe(α); the body-z force zero (θ = α) is solved for α by bisection on the pre-stall
/// branch; the body-x force zero gives δt. Errors if no trim exists (too slow or throttle > 1).
pub fn trim_level(p: &AircraftParams, va: f64) -> CoreResult<Trim> {
    if !(va.is_finite() && va > 0.0) {
        return Err(CoreError::value(
            "airspeed",
            format!("must be positive and finite, got {va}"),
        ));
    }
    let qbar_s = 0.5 * p.rho * va * va * p.s_wing;
    let mg = p.mass * GRAVITY;
    let de_of = |alpha: f64| -(p.c_m_0 + p.c_m_alpha * alpha) / p.c_m_delta_e;
    let fz_of = |alpha: f64| {
        let (sa, ca) = alpha.sin_cos();
        let cl = c_lift(p, alpha);
        let cd = c_drag(p, alpha);
        let cz = -cd * sa - cl * ca;
        let czde = -p.c_d_delta_e * sa - p.c_l_delta_e * ca;
        mg * ca + qbar_s * (cz + czde * de_of(alpha))
    };
    // fz decreases with alpha on the pre-stall branch: search [-0.2, 0.9 alpha0]
    let (mut lo, mut hi) = (-0.2, 0.9 * p.alpha0);
    if fz_of(lo) < 0.0 || fz_of(hi) > 0.0 {
        return Err(CoreError::value(
            "airspeed",
            format!("no straight-and-level trim below stall at {va} m/s"),
        ));
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if fz_of(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let alpha = 0.5 * (lo + hi);
    let de = de_of(alpha);
    let (sa, ca) = alpha.sin_cos();
    let cx = -c_drag(p, alpha) * ca + c_lift(p, alpha) * sa;
    let cxde = -p.c_d_delta_e * ca + p.c_l_delta_e * sa;
    let aero_x = qbar_s * (cx + cxde * de) - mg * alpha.sin();
    let kdt2 = va * va - aero_x / (0.5 * p.rho * p.s_prop * p.c_prop);
    if kdt2 < 0.0 {
        return Err(CoreError::value(
            "airspeed",
            format!("trim at {va} m/s needs negative thrust"),
        ));
    }
    let dt = kdt2.sqrt() / p.k_motor;
    if dt > 1.0 {
        return Err(CoreError::value(
            "airspeed",
            format!("trim at {va} m/s needs throttle {dt:.2} > 1"),
        ));
    }
    Ok(Trim {
        va,
        alpha,
        delta_e: de,
        delta_t: dt,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn trim_is_equilibrium() {
        for va in [17.0, 20.0, 23.0] {
            let t = trim_level(&AEROSONDE, va).unwrap();
            let ac = Aircraft::new(AEROSONDE, t.state(0.0, 0.0, -100.0, 0.3)).unwrap();
            let d = ac.derivatives(&ac.state, &t.controls(), &[0.0; 3]);
            // velocity and rate derivatives vanish
            for (i, v) in d.iter().enumerate().skip(3) {
                assert!(v.abs() < 1e-9, "va={va} d[{i}]={v}");
            }
            // climb rate zero, ground speed = va along heading
            assert!(d[2].abs() < 1e-9);
            assert!((d[0].hypot(d[1]) - va).abs() < 1e-9);
            assert!(t.delta_t > 0.0 && t.delta_t < 1.0);
        }
    }

    #[test]
    fn trim_rejects_bad_airspeed() {
        assert!(trim_level(&AEROSONDE, f64::NAN).is_err());
        assert!(trim_level(&AEROSONDE, 0.0).is_err());
        assert!(trim_level(&AEROSONDE, 5.0).is_err()); // below stall
    }

    #[test]
    fn rotation_is_orthonormal() {
        let r = rot_body_to_ned(0.3, -0.2, 1.1);
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rk4_holds_trim() {
        let t = trim_level(&AEROSONDE, 20.0).unwrap();
        let mut ac = Aircraft::new(AEROSONDE, t.state(0.0, 0.0, -100.0, 0.0)).unwrap();
        for _ in 0..1000 {
            ac.rk4_step(&t.controls(), &[0.0; 3], 0.01);
        }
        assert!((ac.state.pn - 200.0).abs() < 1e-6);
        assert!((ac.state.pd + 100.0).abs() < 1e-6);
    }
}
