//! Non-heuristic threshold selection, Sections II (steps 1–6) and V, eq. (8)–(12).
//!
//! Notation: `K = f k |R_V0|` (px·s) so that `S = K/t` and `dS/dt = K/t²` for a collision course
//! (eq. (2) with `CPA = 0`; `t` is the time to collision). `S_LIM0` is the size-rate limit for
//! `k = 1`, `S_LIM = k_b S_LIM0` (Section V).
//!
//! The printed eq. (10) is garbled; the numbers printed with it (`1.1129 = 2.1822·0.51`,
//! `1.5584 = 2.1822·√0.51`) rule. Re-deriving it from `t_Cdec - (1 + max r) ΔT > t^C_NCdec` with
//! `t_Cdec = √K / a`, `a = √(k_b S_LIM0)` and `ΔT = t_Cdec² / (K + t_Cdec)` gives
//! `√x_LIM > √CPA_C · (a² √K + a) / (a √K − max r)` ([`x_lim_eq10`]); with `√K = 2.1822` and
//! `S_LIM0 = 0.51` this is exactly the printed `(1.1129 k_b + √(0.51 k_b)) / (1.5584 √k_b − 0.766)`.

use crate::CoreError;
use crate::error::{CoreResult, ensure_finite};

use super::geometry::{k_b_eq7, k_eq6, r_v0_eq6};
use super::rates::quadratic_fit_at_last;
use super::sizespeed::speed_bounds;

fn positive(arg: &str, v: f64) -> CoreResult<f64> {
    ensure_finite(arg, v)?;
    if v <= 0.0 {
        return Err(CoreError::value(arg, format!("must be > 0, got {v}")));
    }
    Ok(v)
}

/// Round `v` to the nearest multiple of `step` (`step <= 0` leaves it unchanged).
pub fn round_to(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        (v / step).round() * step
    } else {
        v
    }
}

/// Round `v` down to a multiple of `step` (`step <= 0` leaves it unchanged); a small relative
/// tolerance keeps exact multiples (0.51 stays 0.51).
pub fn floor_to(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        ((v / step) * (1.0 + 1e-12)).floor() * step
    } else {
        v
    }
}

/// Eq. (8): collision decision time `t_Cdec = √(K / S_LIM)` with `K = f k |R_V0|`.
pub fn t_cdec_eq8(k_fr: f64, s_lim: f64) -> CoreResult<f64> {
    Ok((positive("K", k_fr)? / positive("S_LIM", s_lim)?).sqrt())
}

/// Eq. (8): non-collision decision time `t_NCdec = √(K · CPA / x_LIM)`.
pub fn t_ncdec_eq8(k_fr: f64, cpa: f64, x_lim: f64) -> CoreResult<f64> {
    Ok((positive("K", k_fr)? * positive("CPA", cpa)? / positive("x_LIM", x_lim)?).sqrt())
}

/// Section V, step 2: `S_LIM0 = f · min(R_V0) / t_Cdec²` (eq. (8) solved for the limit with `k = 1`).
pub fn s_lim0_from_tcdec(focal_px: f64, r_v0_min: f64, t_cdec: f64) -> CoreResult<f64> {
    let t = positive("t_Cdec", t_cdec)?;
    Ok(positive("focal_px", focal_px)? * positive("R_V0", r_v0_min)? / (t * t))
}

/// Eq. (9)/(10): time `ΔT = t_Cdec² / (K + t_Cdec)` for the image size to grow by one pixel after `t_Cdec`
/// (`K/(t_Cdec − ΔT) − K/t_Cdec = 1`).
pub fn delta_t_pixel_eq9(k_fr: f64, t_cdec: f64) -> CoreResult<f64> {
    let k = positive("K", k_fr)?;
    let t = positive("t_Cdec", t_cdec)?;
    Ok(t * t / (k + t))
}

/// Eq. (9), `r` of the worst-case size-rate delay `t_Sdel ≤ (max(r) + 1) ΔT`.
///
/// The printed radicand `t2² + t2ΔT + (Δt/ΔT)t2² + t2ΔT` is garbled; we read it as
/// `(t2² + t2 ΔT)(1 + Δt/ΔT)` — the pixel-step interval `ΔT` at `t2 = t_Cdec + ΔT` lengthened by one
/// sampling interval `Δt` — so `r = (−t2 + √((t2² + t2ΔT)(1 + Δt/ΔT))) / ΔT`: a one-pixel step over
/// `[t2, t2 + ΔT]` means `K = t2 (t2 + ΔT)/ΔT`, its slowest observed secant slope is `1/(ΔT + Δt)`, and the
/// true rate `K/T²` equals that at `T = t2 + r ΔT`. With the paper's sweep this
/// gives `max r = 0.736` instead of the printed 0.766 (see docs/reproduction-seed001.md).
pub fn r_eq9(k_fr: f64, t_cdec: f64, dt: f64) -> CoreResult<f64> {
    let big_dt = delta_t_pixel_eq9(k_fr, t_cdec)?;
    let dt = positive("dt", dt)?;
    let t2 = t_cdec + big_dt;
    let inside = (t2 * t2 + t2 * big_dt) * (1.0 + dt / big_dt);
    Ok((-t2 + inside.sqrt()) / big_dt)
}

/// Corrected eq. (10): `x_LIM = CPA_C · ((a²√K + a) / (a√K − max r))²` with `a = √(k_b S_LIM0)` and
/// `√K = min √(k f R_V0)` (the paper uses the global minimum for every `k_b`).
///
/// Printed with its numbers: `√x_LIM > √CPA_C (1.1129 k_b + √(0.51 k_b)) / (1.5584 √k_b − 0.766)`.
pub fn x_lim_eq10(
    cpa_c: f64,
    k_b: f64,
    s_lim0: f64,
    sqrt_k_min: f64,
    r_max: f64,
) -> CoreResult<f64> {
    let cpa_c = positive("CPA_C", cpa_c)?;
    let a = (positive("k_b", k_b)? * positive("S_LIM0", s_lim0)?).sqrt();
    let sk = positive("sqrt_kfrv0_min", sqrt_k_min)?;
    ensure_finite("r_max", r_max)?;
    let den = a * sk - r_max;
    if den <= 0.0 {
        return Err(CoreError::value(
            "r_max",
            format!(
                "eq. (10) has no solution: √(k f R_V0 k_b S_LIM0) = {} ≤ max r = {r_max}",
                a * sk
            ),
        ));
    }
    let c = (a * a * sk + a) / den;
    Ok(cpa_c * c * c)
}

/// Eq. (10) solved for `CPA_C` at a given `x_LIM` (used for "CPA_C = 5.2 … 8.8", Section V).
pub fn cpa_c_eq10(
    x_lim: f64,
    k_b: f64,
    s_lim0: f64,
    sqrt_k_min: f64,
    r_max: f64,
) -> CoreResult<f64> {
    let unit = x_lim_eq10(1.0, k_b, s_lim0, sqrt_k_min, r_max)?;
    Ok(positive("x_LIM", x_lim)? / unit)
}

/// Modified rule of Section V (`t_Sdel = ΔT`): `√x_LIM > √CPA_C (√(k_b S_LIM0) + 1/√(k f R_V0))`,
/// worst case `k = k_b`: `x_LIM = CPA_C (√(k_b S_LIM0) + 1/(√k_b · min √(f R_V0)))²`
/// (printed: `√CPA_C (√(0.51 k_b) + 0.4593/√k_b)`).
pub fn x_lim_modified(cpa_c: f64, k_b: f64, s_lim0: f64, sqrt_frv0_min: f64) -> CoreResult<f64> {
    let cpa_c = positive("CPA_C", cpa_c)?;
    let k_b = positive("k_b", k_b)?;
    let a = (k_b * positive("S_LIM0", s_lim0)?).sqrt();
    let c = a + 1.0 / (k_b.sqrt() * positive("sqrt_kfrv0_min", sqrt_frv0_min)?);
    Ok(cpa_c * c * c)
}

/// Coefficient of √CPA_NC in eq. (12): `√K √S_LIM / (√K + t_xdel √S_LIM)`; the minimum (worst case) is
/// at `S_LIM = S_LIM0`, `√K = min √(k f R_V0)` (printed 0.68286).
pub fn cpa_nc_coefficient_eq12(s_lim: f64, sqrt_k_min: f64, t_xdel: f64) -> CoreResult<f64> {
    let a = positive("S_LIM", s_lim)?.sqrt();
    let sk = positive("sqrt_kfrv0_min", sqrt_k_min)?;
    ensure_finite("t_xdel", t_xdel)?;
    if t_xdel < 0.0 {
        return Err(CoreError::value(
            "t_xdel",
            format!("must be >= 0, got {t_xdel}"),
        ));
    }
    Ok(sk * a / (sk + t_xdel * a))
}

/// Eq. (11)/(12): `CPA_NC = x_LIM / c²` with `c` from [`cpa_nc_coefficient_eq12`].
pub fn cpa_nc_eq12(x_lim: f64, s_lim: f64, sqrt_k_min: f64, t_xdel: f64) -> CoreResult<f64> {
    let c = cpa_nc_coefficient_eq12(s_lim, sqrt_k_min, t_xdel)?;
    Ok(positive("x_LIM", x_lim)? / (c * c))
}

/// Section V: number of steps `M_max` by which the quadratic-fit rate of `x = 1/t` lags the true rate.
///
/// The fit `x_f = a2 s² + a1 s + a0` over a horizon of `horizon` samples spaced `dt` is evaluated at
/// windows ending at `t_i = t0, t0 − Δt, t0 − 2Δt, …` (the horizon shifted by Δt in real time each step)
/// until `2 a2 s_i + a1 > 1/t0²`, the true rate `dx/dt` at `t0` (eq. (2) with `f R_V CPA = 1`). The
/// number of shifts is `M_max`, and `t_xdel = M_max Δt`. The printed text ("t_i should be increased by Δt
/// steps … until 2 a2 s_i + a1 > 1/t_i²") is ambiguous about which `t_i` the true rate is taken at; with
/// the rate at the moving `t_i` the fit never catches up (its lag grows towards the collision), so the
/// target is the rate at the starting `t0`. Errors if it has not caught up after `max_steps`.
pub fn m_max_txdel(t0: f64, dt: f64, horizon: usize, max_steps: usize) -> CoreResult<usize> {
    let t0 = positive("t0", t0)?;
    let dt = positive("dt", dt)?;
    if horizon < 3 {
        return Err(CoreError::value(
            "horizon",
            format!("must be >= 3, got {horizon}"),
        ));
    }
    let span = dt * (horizon as f64 - 1.0);
    let target = 1.0 / (t0 * t0);
    for m in 0..=max_steps {
        let ti = t0 - m as f64 * dt;
        if ti <= 0.0 {
            break;
        }
        // real time s = -t (the fit is invariant to the time origin)
        let s: Vec<f64> = (0..horizon).map(|j| -(ti + span) + j as f64 * dt).collect();
        let v: Vec<f64> = s.iter().map(|&sj| 1.0 / (-sj)).collect();
        let fit = quadratic_fit_at_last(&s, &v)?;
        if fit.rate > target {
            return Ok(m);
        }
    }
    Err(CoreError::value(
        "horizon",
        format!("the fitted rate never reached 1/t0² within {max_steps} steps from t0 = {t0}"),
    ))
}

/// A speed range of one intruder class used for `t_Cdec` and `min R_V0` (Section V, step 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntruderClass {
    /// Minimum (design) intruder size `R` \[m\].
    pub size_min: f64,
    /// Maximum intruder speed \[m/s\]; `None` = from the size–speed curves at `size_min` (eq. (4)).
    pub speed_max: Option<f64>,
    /// Required minimum separation after the avoidance turn \[m\].
    pub separation: f64,
}

/// Inputs of the threshold selection; [`Default`] holds the paper's values (Sections III and V).
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdInputs {
    /// Focal length \[px\] (600, see docs: follows from the printed numbers).
    pub focal_px: f64,
    /// Sampling interval Δt \[s\] (0.07).
    pub dt: f64,
    /// Own-craft speed range \[m/s\] (17, 23).
    pub own_speed: (f64, f64),
    /// Intruder size sweep `R = start : step : stop` \[m\] (0.5 : 0.5 : 80).
    pub size_sweep: (f64, f64, f64),
    /// UAV intruder class (R = 1 m, speed from the curves = 40 m/s, 20 m).
    pub uav: IntruderClass,
    /// GA intruder class (R = 7.5 m, 72 m/s as printed, 150 m).
    pub ga: IntruderClass,
    /// Time for the 90° avoidance turn \[s\] (4).
    pub turn_time: f64,
    /// Rounding step of the `t_Cdec` increments (0.1 s as printed; 0 = none).
    pub t_cdec_round: f64,
    /// `S_LIM0` is rounded down to a multiple of this (0.01: printed 0.51 from 0.5151; 0 = none).
    pub s_lim0_round: f64,
    /// CPA_C of the original rule, eq. (10) (10).
    pub cpa_c: f64,
    /// CPA_C of the modified rule (20).
    pub cpa_c_modified: f64,
    /// Fit horizon N (20).
    pub horizon: usize,
    /// `t_TC` around which `t_xdel` is computed \[s\] (4).
    pub t_xdel_t0: f64,
    /// α grid for min √(k f R_V0) \[deg\] (−30 : 10 : 30).
    pub alpha_grid: (f64, f64, f64),
    /// β grid for min √(k f R_V0) \[deg\] (−90 : 10 : 90).
    pub beta_grid: (f64, f64, f64),
    /// α range for the `k_b` range \[deg\] (−30 : 1 : 30).
    pub kb_alpha_grid: (f64, f64, f64),
    /// β range for the `k_b` range \[deg\] (−75 : 1 : 75).
    pub kb_beta_grid: (f64, f64, f64),
    /// Own speed(s) for the `k_b` range \[m/s\] (20, the Section VI campaign speed: the printed
    /// `k_b = 4.064` is attained at V_o = 20 m/s; with 17 m/s it would be 4.274). Empty = `own_speed`.
    pub kb_own_speeds: Vec<f64>,
    /// Exponent of eq. (7) (0.8).
    pub kb_exponent: f64,
    /// Override of `max(r)` of eq. (9) (`None` = derived by the sweep).
    pub r_max: Option<f64>,
    /// Override of the upper end of the `k_b` range (`None` = derived by the sweep).
    pub kb_max: Option<f64>,
}

impl Default for ThresholdInputs {
    fn default() -> Self {
        Self {
            focal_px: 600.0,
            dt: 0.07,
            own_speed: (17.0, 23.0),
            size_sweep: (0.5, 0.5, 80.0),
            uav: IntruderClass {
                size_min: 1.0,
                speed_max: None,
                separation: 20.0,
            },
            ga: IntruderClass {
                size_min: 7.5,
                speed_max: Some(72.0),
                separation: 150.0,
            },
            turn_time: 4.0,
            t_cdec_round: 0.1,
            s_lim0_round: 0.01,
            cpa_c: 10.0,
            cpa_c_modified: 20.0,
            horizon: 20,
            t_xdel_t0: 4.0,
            alpha_grid: (-30.0, 10.0, 30.0),
            beta_grid: (-90.0, 10.0, 90.0),
            kb_alpha_grid: (-30.0, 1.0, 30.0),
            kb_beta_grid: (-75.0, 1.0, 75.0),
            kb_own_speeds: vec![20.0],
            kb_exponent: 0.8,
            r_max: None,
            kb_max: None,
        }
    }
}

/// Every derived quantity of the threshold selection (Section V), with its equation in [`Thresholds::items`].
#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    pub v_i_max_uav: f64,
    pub v_i_max_ga: f64,
    pub t_cdec_uav: f64,
    pub t_cdec_ga: f64,
    pub r_v0_min_uav: f64,
    pub r_v0_min_ga: f64,
    pub s_lim0_uav: f64,
    pub s_lim0_ga: f64,
    /// The selected (smaller) S_LIM0, rounded.
    pub s_lim0: f64,
    /// min √(k f R_V0) over the sweep.
    pub sqrt_kfrv0_min: f64,
    /// Size R and speeds at which that minimum is attained.
    pub sqrt_kfrv0_min_at: (f64, f64, f64),
    /// max(r) of eq. (9) (derived or override).
    pub r_max: f64,
    /// max(r) derived by the sweep (even when overridden).
    pub r_max_derived: f64,
    pub kb_min: f64,
    pub kb_max: f64,
    pub kb_max_derived: f64,
    /// `(V_o, V_i, α, β, k)` at the derived `k_b` maximum (`k` of eq. (6) there, to check `k_b ≤ k`).
    pub kb_max_at: (f64, f64, f64, f64, f64),
    /// eq. (10) coefficients printed as 1.1129, 1.5584.
    pub coef_1_1129: f64,
    pub coef_1_5584: f64,
    pub x_lim_orig: (f64, f64),
    pub m_max: usize,
    pub t_xdel: f64,
    pub cpa_nc_coef: f64,
    pub cpa_nc_orig: (f64, f64),
    /// 1/min √(f R_V0), printed 0.4593.
    pub coef_0_4593: f64,
    pub x_lim_mod: (f64, f64),
    pub cpa_nc_mod: (f64, f64),
    pub cpa_c_recomputed: (f64, f64),
}

fn grid(arg: &str, g: (f64, f64, f64)) -> CoreResult<Vec<f64>> {
    let (a, step, b) = g;
    ensure_finite(arg, a)?;
    ensure_finite(arg, b)?;
    positive(arg, step)?;
    if b < a {
        return Err(CoreError::value(arg, format!("stop {b} < start {a}")));
    }
    let n = ((b - a) / step + 1e-9).floor() as usize + 1;
    if n > 1_000_000 {
        return Err(CoreError::value(arg, format!("grid too fine ({n} points)")));
    }
    Ok((0..n).map(|i| a + i as f64 * step).collect())
}

fn class_speed(arg: &str, c: &IntruderClass) -> CoreResult<f64> {
    positive(arg, c.size_min)?;
    positive(arg, c.separation)?;
    match c.speed_max {
        Some(v) => positive(arg, v),
        None => speed_bounds(c.size_min).map(|b| b.2),
    }
}

/// Collision-course image angles of an intruder flying at `v_i` in direction (α, β) (Fig. 3) towards
/// an own craft flying at `v_o`: the line of sight is along the relative velocity, so
/// `x/f = V_x/V_z`, `y/f = V_y/V_z` with `V_x = V_i sin β cos α`, `V_y = V_i sin α`,
/// `V_z = V_o + V_i cos β cos α`. Returns `(x/f, y/f)` or `None` if `V_z <= 0`.
pub fn collision_course_image_angles(
    v_o: f64,
    v_i: f64,
    alpha: f64,
    beta: f64,
) -> Option<(f64, f64)> {
    let vz = v_o + v_i * beta.cos() * alpha.cos();
    if vz <= 0.0 {
        return None;
    }
    Some((v_i * beta.sin() * alpha.cos() / vz, v_i * alpha.sin() / vz))
}

/// Steps 1–6 of Section II as worked in Section V.
pub fn derive_thresholds(inp: &ThresholdInputs) -> CoreResult<Thresholds> {
    let f = positive("focal_px", inp.focal_px)?;
    let dt = positive("dt", inp.dt)?;
    let (vo_min, vo_max) = inp.own_speed;
    positive("own_speed", vo_min)?;
    positive("own_speed", vo_max)?;
    if vo_max < vo_min {
        return Err(CoreError::value(
            "own_speed",
            format!("max {vo_max} < min {vo_min}"),
        ));
    }
    let turn = positive("turn_time", inp.turn_time)?;
    if inp.horizon < 3 {
        return Err(CoreError::value(
            "horizon",
            format!("must be >= 3, got {}", inp.horizon),
        ));
    }
    ensure_finite("t_cdec_round", inp.t_cdec_round)?;
    ensure_finite("s_lim0_round", inp.s_lim0_round)?;
    let sizes = grid("size_sweep", inp.size_sweep)?;
    if sizes.first().is_some_and(|&r| r <= 0.0) {
        return Err(CoreError::value("size_sweep", "sizes must be > 0"));
    }

    // Step 1: t_Cdec = turn time + separation / (V_o,max + V_i,max), increments rounded as printed.
    let v_uav = class_speed("uav", &inp.uav)?;
    let v_ga = class_speed("ga", &inp.ga)?;
    let t_cdec_uav = turn + round_to(inp.uav.separation / (vo_max + v_uav), inp.t_cdec_round);
    let t_cdec_ga = turn + round_to(inp.ga.separation / (vo_max + v_ga), inp.t_cdec_round);
    // Step 2: S_LIM0 = f min(R_V0) / t_Cdec².
    let r_v0_uav = r_v0_eq6(inp.uav.size_min, vo_max, v_uav)?;
    let r_v0_ga = r_v0_eq6(inp.ga.size_min, vo_max, v_ga)?;
    let s_lim0_uav = s_lim0_from_tcdec(f, r_v0_uav, t_cdec_uav)?;
    let s_lim0_ga = s_lim0_from_tcdec(f, r_v0_ga, t_cdec_ga)?;
    let s_lim0_raw = s_lim0_uav.min(s_lim0_ga);
    let s_lim0 = floor_to(s_lim0_raw, inp.s_lim0_round);
    if !(s_lim0 > 0.0 && s_lim0.is_finite()) {
        // the rounded value, not the step, is what is not positive: say which and why
        return Err(CoreError::value(
            "s_lim0_round",
            format!(
                "S_LIM0 = f·min(R_V0)/t_Cdec² = {s_lim0_raw} px/s rounds down to {s_lim0} at a step of {}; \
                 use a smaller step (0 = no rounding)",
                inp.s_lim0_round
            ),
        ));
    }

    // min √(k f R_V0) over R, V_o ∈ {min, max}, V_i ∈ {min, max}(R), α, β grids (eq. (6), (10)).
    let alphas = grid("alpha_grid", inp.alpha_grid)?;
    let betas = grid("beta_grid", inp.beta_grid)?;
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    for &r in &sizes {
        let (vmin, _, vmax) = speed_bounds(r)?;
        for vo in [vo_min, vo_max] {
            for vi in [vmin, vmax] {
                if vo + vi <= 0.0 {
                    continue;
                }
                for &a in &alphas {
                    for &b in &betas {
                        let vz = vo + vi * b.to_radians().cos() * a.to_radians().cos();
                        if vz <= 0.0 {
                            continue;
                        }
                        let v = (f * r / vz).sqrt();
                        if v < best.0 {
                            best = (v, r, vo, vi);
                        }
                    }
                }
            }
        }
    }
    let sqrt_k_min = positive("size_sweep", best.0)?;

    // Step 3: max(r) of eq. (9) over the R_V0 sweep with k = k_b = 1 (r grows with K).
    let mut r_max_derived = f64::NEG_INFINITY;
    for &r in &sizes {
        let (vmin, _, vmax) = speed_bounds(r)?;
        for vo in [vo_min, vo_max] {
            for vi in [vmin, vmax] {
                if vo + vi <= 0.0 {
                    continue;
                }
                let k_fr = f * r / (vo + vi);
                let tc = t_cdec_eq8(k_fr, s_lim0)?;
                r_max_derived = r_max_derived.max(r_eq9(k_fr, tc, dt)?);
            }
        }
    }
    let r_max = match inp.r_max {
        Some(v) => {
            ensure_finite("r_max", v)?;
            v
        }
        None => r_max_derived,
    };

    // k_b range (eq. (7)) over collision-course directions and all speeds.
    let ka = grid("kb_alpha_grid", inp.kb_alpha_grid)?;
    let kbeta = grid("kb_beta_grid", inp.kb_beta_grid)?;
    let kb_speeds: Vec<f64> = if inp.kb_own_speeds.is_empty() {
        vec![vo_min, vo_max]
    } else {
        inp.kb_own_speeds.clone()
    };
    for &v in &kb_speeds {
        positive("kb_own_speeds", v)?;
    }
    let mut vi_all: Vec<f64> = Vec::new();
    for &r in &sizes {
        let (vmin, _, vmax) = speed_bounds(r)?;
        vi_all.push(vmin);
        vi_all.push(vmax);
    }
    let trig: Vec<(f64, f64)> = ka
        .iter()
        .flat_map(|&a| kbeta.iter().map(move |&b| (a.to_radians(), b.to_radians())))
        .collect();
    let mut kb_max_derived = 1.0f64;
    let mut kb_max_at = (0.0, 0.0, 0.0, 0.0, 1.0);
    for &vo in &kb_speeds {
        for &vi in &vi_all {
            for &(a, b) in &trig {
                if let Some((xf, yf)) = collision_course_image_angles(vo, vi, a, b) {
                    let kb = k_b_eq7(1.0, xf, yf, inp.kb_exponent)?;
                    if kb > kb_max_derived {
                        kb_max_derived = kb;
                        let k = k_eq6(vo, vi, a, b).unwrap_or(f64::NAN);
                        kb_max_at = (vo, vi, a.to_degrees(), b.to_degrees(), k);
                    }
                }
            }
        }
    }
    let kb_max = match inp.kb_max {
        Some(v) => positive("kb_max", v)?,
        None => kb_max_derived,
    };
    let kb_min = 1.0;

    // Step 5: x_LIM by the corrected eq. (10).
    let x_lim_orig = (
        x_lim_eq10(inp.cpa_c, kb_min, s_lim0, sqrt_k_min, r_max)?,
        x_lim_eq10(inp.cpa_c, kb_max, s_lim0, sqrt_k_min, r_max)?,
    );
    // Step 6: t_xdel and CPA_NC, eq. (11)–(12).
    let m_max = m_max_txdel(inp.t_xdel_t0, dt, inp.horizon, 10_000)?;
    let t_xdel = m_max as f64 * dt;
    let cpa_nc_coef = cpa_nc_coefficient_eq12(s_lim0, sqrt_k_min, t_xdel)?;
    let cpa_nc_orig = (
        x_lim_orig.0 / (cpa_nc_coef * cpa_nc_coef),
        x_lim_orig.1 / (cpa_nc_coef * cpa_nc_coef),
    );
    // Modified rule (t_Sdel = ΔT): min √(f R_V0) = min √(k f R_V0) at k = 1.
    let sqrt_frv0_min = sqrt_k_min;
    let x_lim_mod = (
        x_lim_modified(inp.cpa_c_modified, kb_min, s_lim0, sqrt_frv0_min)?,
        x_lim_modified(inp.cpa_c_modified, kb_max, s_lim0, sqrt_frv0_min)?,
    );
    let cpa_nc_mod = (
        x_lim_mod.0 / (cpa_nc_coef * cpa_nc_coef),
        x_lim_mod.1 / (cpa_nc_coef * cpa_nc_coef),
    );
    let cpa_c_recomputed = (
        cpa_c_eq10(x_lim_mod.0, kb_min, s_lim0, sqrt_k_min, r_max)?,
        cpa_c_eq10(x_lim_mod.1, kb_max, s_lim0, sqrt_k_min, r_max)?,
    );
    Ok(Thresholds {
        v_i_max_uav: v_uav,
        v_i_max_ga: v_ga,
        t_cdec_uav,
        t_cdec_ga,
        r_v0_min_uav: r_v0_uav,
        r_v0_min_ga: r_v0_ga,
        s_lim0_uav,
        s_lim0_ga,
        s_lim0,
        sqrt_kfrv0_min: sqrt_k_min,
        sqrt_kfrv0_min_at: (best.1, best.2, best.3),
        r_max,
        r_max_derived,
        kb_min,
        kb_max,
        kb_max_derived,
        kb_max_at,
        coef_1_1129: sqrt_k_min * s_lim0,
        coef_1_5584: sqrt_k_min * s_lim0.sqrt(),
        x_lim_orig,
        m_max,
        t_xdel,
        cpa_nc_coef,
        cpa_nc_orig,
        coef_0_4593: 1.0 / sqrt_frv0_min,
        x_lim_mod,
        cpa_nc_mod,
        cpa_c_recomputed,
    })
}

/// One entry of [`Thresholds::items`]: paper symbol, value, equation, description.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdItem {
    pub key: &'static str,
    pub value: f64,
    pub equation: &'static str,
    pub description: &'static str,
}

impl Thresholds {
    /// Every quantity keyed by the paper's symbol with the equation it comes from.
    pub fn items(&self) -> Vec<ThresholdItem> {
        let it = |key, value, equation, description| ThresholdItem {
            key,
            value,
            equation,
            description,
        };
        vec![
            it(
                "V_i_max_UAV",
                self.v_i_max_uav,
                "Sec. III",
                "max UAV intruder speed at its design size [m/s]",
            ),
            it(
                "V_i_max_GA",
                self.v_i_max_ga,
                "Sec. V",
                "max GA intruder speed [m/s]",
            ),
            it(
                "t_Cdec_UAV",
                self.t_cdec_uav,
                "Sec. V step 1",
                "turn time + d_UAV/(V_o+V_i), UAV [s]",
            ),
            it(
                "t_Cdec_GA",
                self.t_cdec_ga,
                "Sec. V step 1",
                "turn time + d_GA/(V_o+V_i), GA [s]",
            ),
            it(
                "R_V0_min_UAV",
                self.r_v0_min_uav,
                "eq. (6)",
                "R/(V_o+V_i), UAV [s]",
            ),
            it(
                "R_V0_min_GA",
                self.r_v0_min_ga,
                "eq. (6)",
                "R/(V_o+V_i), GA [s]",
            ),
            it(
                "S_LIM0_UAV",
                self.s_lim0_uav,
                "eq. (8)",
                "f min(R_V0)/t_Cdec², UAV [px/s]",
            ),
            it(
                "S_LIM0_GA",
                self.s_lim0_ga,
                "eq. (8)",
                "f min(R_V0)/t_Cdec², GA [px/s]",
            ),
            it(
                "S_LIM0",
                self.s_lim0,
                "eq. (8)",
                "selected (smaller, rounded) size-rate limit [px/s]",
            ),
            it(
                "min_sqrt_kfRV0",
                self.sqrt_kfrv0_min,
                "eq. (6), (10)",
                "min √(k f R_V0) over the sweep [√(px·s)]",
            ),
            it(
                "min_sqrt_kfRV0_R",
                self.sqrt_kfrv0_min_at.0,
                "eq. (10)",
                "R of that minimum [m]",
            ),
            it(
                "min_sqrt_kfRV0_Vo",
                self.sqrt_kfrv0_min_at.1,
                "eq. (10)",
                "V_o of that minimum [m/s]",
            ),
            it(
                "min_sqrt_kfRV0_Vi",
                self.sqrt_kfrv0_min_at.2,
                "eq. (10)",
                "V_i of that minimum [m/s]",
            ),
            it(
                "max_r",
                self.r_max,
                "eq. (9)",
                "max(r) used, t_Sdel ≤ (max r + 1) ΔT",
            ),
            it(
                "max_r_derived",
                self.r_max_derived,
                "eq. (9)",
                "max(r) of our reading of eq. (9)",
            ),
            it(
                "k_b_min",
                self.kb_min,
                "eq. (7)",
                "lower end of the k_b range",
            ),
            it(
                "k_b_max",
                self.kb_max,
                "eq. (7)",
                "upper end of the k_b range used",
            ),
            it(
                "k_b_max_derived",
                self.kb_max_derived,
                "eq. (7)",
                "upper end of k_b from the direction sweep",
            ),
            it(
                "coef_1.1129",
                self.coef_1_1129,
                "eq. (10)",
                "min √(kfR_V0) · S_LIM0",
            ),
            it(
                "coef_1.5584",
                self.coef_1_5584,
                "eq. (10)",
                "min √(kfR_V0) · √S_LIM0",
            ),
            it(
                "x_LIM_orig_min",
                self.x_lim_orig.0,
                "eq. (10)",
                "x_LIM at k_b = 1, CPA_C (original) [px/s]",
            ),
            it(
                "x_LIM_orig_max",
                self.x_lim_orig.1,
                "eq. (10)",
                "x_LIM at k_b max, CPA_C (original) [px/s]",
            ),
            it(
                "M_max",
                self.m_max as f64,
                "Sec. V",
                "steps until the fitted rate of 1/t catches up",
            ),
            it("t_xdel", self.t_xdel, "Sec. V", "M_max Δt [s]"),
            it(
                "coef_0.68286",
                self.cpa_nc_coef,
                "eq. (12)",
                "min coefficient of √CPA_NC",
            ),
            it(
                "CPA_NC_orig_min",
                self.cpa_nc_orig.0,
                "eq. (12)",
                "CPA_NC for x_LIM_orig_min",
            ),
            it(
                "CPA_NC_orig_max",
                self.cpa_nc_orig.1,
                "eq. (12)",
                "CPA_NC for x_LIM_orig_max",
            ),
            it(
                "coef_0.4593",
                self.coef_0_4593,
                "Sec. V modified",
                "1/min √(f R_V0)",
            ),
            it(
                "x_LIM_min",
                self.x_lim_mod.0,
                "Sec. V modified",
                "x_LIM at k_b = 1 (modified rule) [px/s]",
            ),
            it(
                "x_LIM_max",
                self.x_lim_mod.1,
                "Sec. V modified",
                "x_LIM at k_b max (modified rule) [px/s]",
            ),
            it(
                "CPA_NC_min",
                self.cpa_nc_mod.0,
                "eq. (12)",
                "CPA_NC for x_LIM_min",
            ),
            it(
                "CPA_NC_max",
                self.cpa_nc_mod.1,
                "eq. (12)",
                "CPA_NC for x_LIM_max",
            ),
            it(
                "CPA_C_recomputed_min",
                self.cpa_c_recomputed.0,
                "eq. (10)",
                "CPA_C of eq. (10) at x_LIM_min",
            ),
            it(
                "CPA_C_recomputed_max",
                self.cpa_c_recomputed.1,
                "eq. (10)",
                "CPA_C of eq. (10) at x_LIM_max",
            ),
        ]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn paper_numbers() {
        let t = derive_thresholds(&ThresholdInputs::default()).unwrap();
        assert!((t.t_cdec_uav - 4.3).abs() < 1e-9);
        assert!((t.t_cdec_ga - 5.6).abs() < 1e-9);
        // printed 0.51 and 1.51: truncated to two decimals (0.5151, 1.5105)
        assert!((floor_to(t.s_lim0_uav, 0.01) - 0.51).abs() < 1e-12);
        assert!((floor_to(t.s_lim0_ga, 0.01) - 1.51).abs() < 1e-12);
        assert!((t.s_lim0 - 0.51).abs() < 1e-12);
        assert!((t.sqrt_kfrv0_min - 2.1822).abs() < 5e-5);
        assert!((t.coef_1_1129 - 1.1129).abs() < 5e-5);
        assert!((t.coef_1_5584 - 1.5584).abs() < 5e-5);
        assert_eq!(t.m_max, 2);
        assert!((t.t_xdel - 0.14).abs() < 1e-12);
        assert!((t.cpa_nc_coef - 0.68286).abs() < 5e-6);
        // printed 4.064 (truncated): 4.06459
        assert!(
            (floor_to(t.kb_max, 0.001) - 4.064).abs() < 1e-12,
            "{}",
            t.kb_max
        );
        assert!((t.coef_0_4593 - 0.4583).abs() < 5e-5);
    }

    #[test]
    fn eq10_with_printed_inputs() {
        // printed: x_LIM = 53.18 ... 63 for k_b = 1 ... 4.064 with max r = 0.766
        let lo = x_lim_eq10(10.0, 1.0, 0.51, 2.1822, 0.766).unwrap();
        let hi = x_lim_eq10(10.0, 4.064, 0.51, 2.1822, 0.766).unwrap();
        assert!((lo - 53.18).abs() < 0.03, "{lo}");
        assert!((hi - 63.0).abs() < 0.5, "{hi}");
        let m = x_lim_modified(20.0, 1.0, 0.51, 1.0 / 0.4593).unwrap();
        assert!((m - 28.0).abs() < 0.5);
        assert!(x_lim_eq10(10.0, 1.0, 0.51, 2.1822, 5.0).is_err());
    }
}
