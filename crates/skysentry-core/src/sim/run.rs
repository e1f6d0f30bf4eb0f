//! One encounter end to end: Aerosonde + autopilot on its path, constant-velocity intruder, camera
//! samples every Δt, the image-parameter decision of [`crate::decide`], the Section V avoidance, and
//! the metrics. [`simulate_encounter`] runs it in one call; [`Simulation`] exposes the same loop step
//! by step so a caller can replace the ideal camera measurement (e.g. with detections on rendered
//! frames — "vision in the loop").
//!
//! Timing: the 6-DoF and the autopilot run at `dt` (default 0.01 s, RK4, controls held over a step);
//! camera samples fall at t = φ + jΔt (Δt = 0.07 s; the phase φ ∈ [0, Δt) is drawn from the seed unless
//! given) and the aircraft state at a sample is integrated exactly to the sample instant. The run
//! starts `t_before` seconds before the nominal crossing t_c and ends `t_after` seconds after the later of t_c and the closed-form CPA time.
//! By default the start is adaptive ([`adaptive_t_before`]): the size rate of eq. (2) must be a
//! quarter of S_LIM0 at the start, so that no decision is made on the first full fit window (a
//! fixed 30 s start left 195 of 3150 C decisions on the first window, for large intruders).

use super::aircraft::{AEROSONDE, Aircraft, Controls, Trim, mat_t_vec, trim_level};
use super::autopilot::{Autopilot, AutopilotConfig, Commands, WaypointPath, wrap_pi};
use super::avoidance::{Avoidance, AvoidanceConfig, Mode, Profile};
use super::camera::{Camera, CameraConfig, Measurement};
use super::encounter::{GeometryInputs, MissPlane, build_geometry, closest_approach};
use super::equipped::{EquippedIntruder, turn_direction};
use super::intruder::{Intruder, IntruderShape, R0};
use super::metrics::SeparationTracker;
use super::predict::{Choice, OwnKinematics, choose, los_geometry};
use super::selfcheck::{
    self, BearingSample, CHECK_DELAYS_S, CHECK_MIN_SEP_M, CheckOutcome, ROLL_TAU_S, Snapshot,
};
use super::wind::{Dryden, SplitMix64, Turbulence};
use crate::decide::{
    Decider, DecisionConfig, DecisionState, DecisionStep, SizeRates, SizeRule, XLimRule,
};
use crate::error::{CoreError, CoreResult};

/// Decision parameters (mirror of [`DecisionConfig`], serialisable; defaults = the paper's
/// campaign values; the focal length is the camera's).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecisionParams {
    /// Fit horizon N [samples].
    pub horizon: usize,
    /// S_LIM0 [px/s].
    pub s_lim0: f64,
    /// min √(k f R_V0); `None`: √(f · 0.5 / 63) as Section V (2.1822 for f = 600).
    pub sqrt_kfrv0_min: Option<f64>,
    /// "modified" (Section V final rule), "original" (eq. 10) or "fixed".
    pub x_lim_rule: String,
    /// CPA_C of the x_LIM rule.
    pub cpa_c: f64,
    /// max(r) of eq. (9)/(10) for the "original" rule.
    pub r_max: f64,
    /// x_LIM for the "fixed" rule [px/s].
    pub x_lim: f64,
    /// Exponent of eq. (7).
    pub kb_exponent: f64,
    /// Use k_b (eq. 7).
    pub use_kb: bool,
    /// Fixed S_LIM [px/s] overriding k_b S_LIM0.
    pub fixed_s_lim: Option<f64>,
    /// "either" or "both" size rates.
    pub size_rule: String,
    /// Reset the rate windows after a gap longer than this [s].
    pub max_gap: Option<f64>,
    /// "image" (the paper, default), "perspective" or "min" size rates of the size rule
    /// ([`crate::decide::perspective`]).
    pub size_rates: String,
}

impl Default for DecisionParams {
    fn default() -> Self {
        let d = DecisionConfig::default();
        let cpa_c = match d.x_lim_rule {
            XLimRule::Modified { cpa_c } | XLimRule::Original { cpa_c, .. } => cpa_c,
            XLimRule::Fixed { .. } => 20.0,
        };
        Self {
            horizon: d.horizon,
            s_lim0: d.s_lim0,
            sqrt_kfrv0_min: None,
            x_lim_rule: "modified".into(),
            cpa_c,
            r_max: 0.766,
            x_lim: 56.0,
            kb_exponent: d.kb_exponent,
            use_kb: d.use_kb,
            fixed_s_lim: d.fixed_s_lim,
            size_rule: d.size_rule.as_str().into(),
            max_gap: d.max_gap,
            size_rates: d.size_rates.as_str().into(),
        }
    }
}

impl DecisionParams {
    /// The decide module's configuration for focal length `focal_px`.
    pub fn to_config(&self, focal_px: f64) -> CoreResult<DecisionConfig> {
        let x_lim_rule = match self.x_lim_rule.as_str() {
            "modified" => XLimRule::Modified { cpa_c: self.cpa_c },
            "original" => XLimRule::Original {
                cpa_c: self.cpa_c,
                r_max: self.r_max,
            },
            "fixed" => XLimRule::Fixed { x_lim: self.x_lim },
            other => {
                return Err(CoreError::choice(
                    "decision.x_lim_rule",
                    other,
                    &["modified", "original", "fixed"],
                ));
            }
        };
        let size_rule = SizeRule::parse(&self.size_rule).map_err(|_| {
            CoreError::choice("decision.size_rule", &self.size_rule, &["either", "both"])
        })?;
        let size_rates = SizeRates::parse(&self.size_rates).map_err(|_| {
            CoreError::choice(
                "decision.size_rates",
                &self.size_rates,
                &["image", "perspective", "min"],
            )
        })?;
        let cfg = DecisionConfig {
            focal_px,
            horizon: self.horizon,
            s_lim0: self.s_lim0,
            sqrt_kfrv0_min: self
                .sqrt_kfrv0_min
                .unwrap_or_else(|| (focal_px * 0.5 / 63.0).sqrt()),
            x_lim_rule,
            kb_exponent: self.kb_exponent,
            use_kb: self.use_kb,
            fixed_s_lim: self.fixed_s_lim,
            size_rule,
            max_gap: self.max_gap,
            size_rates,
        };
        cfg.validate().map_err(|e| match e {
            CoreError::Value { arg, msg } => CoreError::value(format!("decision.{arg}"), msg),
            other => other,
        })?;
        Ok(cfg)
    }
}

/// Explicit straight-line states (NED position [m] and velocity [m/s]) instead of the Section IV
/// geometry, e.g. from a DAIDALUS `.daa` file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitStates {
    pub own_pos: [f64; 3],
    pub own_vel: [f64; 3],
    pub intruder_pos: [f64; 3],
    pub intruder_vel: [f64; 3],
}

/// Configuration of one encounter (JSON-serialisable; unknown fields are rejected).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncounterConfig {
    /// Own airspeed V_o [m/s] (20 in the campaign; 17–23 cruise).
    pub own_speed: f64,
    /// Intruder size R [m].
    pub intruder_size: f64,
    /// Intruder speed V_i [m/s].
    pub intruder_speed: f64,
    /// Relative miss distance CPA (D_a = R_0 · scl · CPA).
    pub cpa: f64,
    /// Horizontal direction angle β [deg] (see `encounter` for the α/β resolution).
    pub beta_h_deg: f64,
    /// Vertical direction angle α [deg].
    pub alpha_v_deg: f64,
    /// Miss direction τ [deg] (0 right, 90 down, 180 left, −90 up).
    pub tau_deg: f64,
    /// Reference size R_0 [m].
    pub r0: f64,
    pub miss_plane: MissPlane,
    pub intruder_shape: IntruderShape,
    /// Seconds from the start to the nominal crossing t_c; `None`: adaptive (see
    /// [`adaptive_t_before`]).
    pub t_before: Option<f64>,
    /// ρ of the adaptive start: start where the eq. (2) size rate is ρ · S_LIM0.
    pub start_rate_fraction: f64,
    /// Seconds simulated after the later of t_c and the CPA time.
    pub t_after: f64,
    /// Own path altitude [m] (Section IV mode).
    pub altitude: f64,
    /// Integration step [s].
    pub dt: f64,
    /// Seed of the sampling phase and the gusts.
    pub seed: u64,
    /// Camera sampling phase [s] in [0, Δt); `None`: drawn from the seed.
    pub sample_phase: Option<f64>,
    pub turbulence: Turbulence,
    pub camera: CameraConfig,
    pub decision: DecisionParams,
    pub avoidance: AvoidanceConfig,
    pub autopilot: AutopilotConfig,
    /// Explicit states (DAIDALUS scenario) instead of the Section IV geometry.
    pub states: Option<ExplicitStates>,
    /// Keep trajectories and samples in the result.
    pub record: bool,
    /// Both aircraft equipped: the intruder runs the same decision and avoidance, and both turn
    /// right on their C decision (right-of-way rule, [`crate::sim::equipped`]).
    pub both_equipped: bool,
}

impl Default for EncounterConfig {
    fn default() -> Self {
        Self {
            own_speed: 20.0,
            intruder_size: 1.2,
            intruder_speed: 20.0,
            cpa: 0.0,
            beta_h_deg: 0.0,
            alpha_v_deg: 0.0,
            tau_deg: 0.0,
            r0: R0,
            miss_plane: MissPlane::Image,
            intruder_shape: IntruderShape::Aircraft,
            t_before: None,
            start_rate_fraction: 0.25,
            t_after: 10.0,
            altitude: 300.0,
            dt: 0.01,
            seed: 0,
            sample_phase: None,
            turbulence: Turbulence::None,
            camera: CameraConfig::default(),
            decision: DecisionParams::default(),
            avoidance: AvoidanceConfig::default(),
            autopilot: AutopilotConfig::default(),
            states: None,
            record: false,
            both_equipped: false,
        }
    }
}

impl EncounterConfig {
    /// Parse from JSON (unknown fields and bad types are errors naming the field).
    pub fn from_json(s: &str) -> CoreResult<Self> {
        serde_json::from_str(s).map_err(|e| CoreError::value("config", e.to_string()))
    }
}

/// Recorded trajectories (struct of arrays), every integration step.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub own: Vec<[f64; 3]>,
    /// Own craft without avoidance (equal to `own` before the manoeuvre).
    pub own_no_avoid: Vec<[f64; 3]>,
    pub intruder: Vec<[f64; 3]>,
    pub course: Vec<f64>,
    pub roll: Vec<f64>,
    pub mode: Vec<u8>,
}

/// Recorded camera samples.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SampleLog {
    pub t: Vec<f64>,
    pub visible: Vec<bool>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub sx: Vec<f64>,
    pub sy: Vec<f64>,
    /// Rates [dx, dy, dSx, dSy] (NaN before N samples).
    pub rates: Vec<[f64; 4]>,
    pub s_lim: Vec<f64>,
    pub x_lim: Vec<f64>,
    /// 0 undecided, 1 C, 2 NC.
    pub state: Vec<u8>,
}

/// Result of one encounter.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EncounterResult {
    /// "C", "NC" or "undecided" (first decision, latched).
    pub decision: String,
    pub decision_time: Option<f64>,
    /// True time to the Z = 0 crossing at the decision, t_c − t_dec [s] (paper's t_TC).
    pub t_tc_true_at_decision: Option<f64>,
    /// True time to the closed-form CPA at the decision [s].
    pub t_cpa_at_decision: Option<f64>,
    pub t_tc_est_at_decision: Option<f64>,
    pub cpa_est_at_decision: Option<[f64; 2]>,
    /// Standard errors of the CPA estimate at the decision (quadratic-fit residuals, delta method).
    pub cpa_se_at_decision: Option<[f64; 2]>,
    pub rates_at_decision: Option<[f64; 4]>,
    pub k_b_at_decision: Option<f64>,
    pub s_lim_at_decision: Option<f64>,
    pub x_lim_at_decision: Option<f64>,
    /// Classification at the last sample.
    pub final_state: String,
    /// Nominal crossing time t_c [s] and miss distance D_a [m].
    pub t_c: f64,
    pub miss_distance_m: f64,
    /// Closed-form CPA of the nominal straight lines: distance [m], time [s], and distance / R.
    pub cpa_true_m: f64,
    pub t_cpa: f64,
    pub cpa_true_rel: f64,
    pub min_sep_avoid_m: f64,
    pub t_min_sep_avoid: f64,
    pub min_sep_no_avoid_m: f64,
    pub t_min_sep_no_avoid: f64,
    pub min_hsep_avoid_m: f64,
    pub min_hsep_no_avoid_m: f64,
    pub nmac_avoid: bool,
    pub nmac_no_avoid: bool,
    pub lowc_avoid: bool,
    pub lowc_no_avoid: bool,
    pub avoidance_started: bool,
    pub avoidance_time: Option<f64>,
    pub hold_time: Option<f64>,
    pub return_time: Option<f64>,
    /// +1 right, −1 left, 0 none.
    pub turn_direction: i8,
    /// `checked` profile: a C decision on which the check chose not to turn.
    pub avoidance_declined: bool,
    /// `checked` profile: worst-case predicted miss (in units of the size hypothesis) of the paper's
    /// turn, the mirror turn and no turn at the decision (see [`crate::sim::predict`]).
    pub predicted_rel_miss_paper: Option<f64>,
    pub predicted_rel_miss_mirror: Option<f64>,
    pub predicted_rel_miss_straight: Option<f64>,
    /// The intruder's bearing from the own heading at the C decision [deg] (compensated line of
    /// sight; every profile).
    pub bearing_at_decision_deg: Option<f64>,
    /// `safe` profile ([`crate::sim::selfcheck`]): the check reversed the turn, and when; the last
    /// check's fitted intruder size and range [m] and the predicted separations of continuing and of
    /// reversing the turn [m].
    pub turn_reversed: bool,
    pub reversal_time: Option<f64>,
    pub check_size_m: Option<f64>,
    pub check_range_m: Option<f64>,
    pub check_sep_keep_m: Option<f64>,
    pub check_sep_reverse_m: Option<f64>,
    /// With `both_equipped`: the intruder's first decision ("C", "NC", "undecided", or "" when not
    /// equipped), its time and the start of its avoidance.
    pub intruder_decision: String,
    pub intruder_decision_time: Option<f64>,
    pub intruder_avoidance_time: Option<f64>,
    /// The intruder's turn direction (+1 right, −1 left, 0 none).
    pub intruder_turn_direction: i8,
    pub n_samples: usize,
    pub n_visible: usize,
    pub sample_phase: f64,
    pub duration: f64,
    pub trajectory: Option<Trajectory>,
    pub samples: Option<SampleLog>,
}

/// Truth and ideal measurement at one camera sample (for step-wise use).
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t: f64,
    /// Own position (NED) and attitude (φ, θ, ψ) at the sample.
    pub own_pos: [f64; 3],
    pub attitude: [f64; 3],
    /// Intruder reference point (NED).
    pub intruder_pos: [f64; 3],
    /// Ideal camera measurement (compensated centroid, sizes) or `None` when not visible.
    pub ideal: Option<Measurement>,
}

#[derive(Debug, Clone)]
struct Shadow {
    ac: Aircraft,
    ap: Autopilot,
    path: WaypointPath,
    controls: Controls,
}

/// Step-wise encounter simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    cfg: EncounterConfig,
    own: Aircraft,
    ap: Autopilot,
    path: WaypointPath,
    camera: Camera,
    intruder: Intruder,
    decider: Decider,
    avoid: Avoidance,
    gusts: Dryden,
    gust: [f64; 3],
    controls: Option<Controls>,
    shadow: Option<Shadow>,
    k: u64,
    j: u64,
    phase: f64,
    t_end: f64,
    t_c: f64,
    t_cpa: f64,
    cpa_m: f64,
    d_a: f64,
    sep: SeparationTracker,
    sep_no: SeparationTracker,
    awaiting_feed: Option<Sample>,
    finished: bool,
    last: Option<DecisionStep>,
    first: Option<DecisionStep>,
    choice: Option<Choice>,
    bearing_at_decision: Option<f64>,
    /// `safe` profile: the decision's snapshot while checks are pending, the line-of-sight samples
    /// since the decision, the checks done, the last outcome and the reversal time.
    snapshot: Option<Snapshot>,
    bearings: Vec<BearingSample>,
    checks_done: usize,
    check: Option<CheckOutcome>,
    reversal_time: Option<f64>,
    equipped: Option<EquippedIntruder>,
    n_samples: usize,
    n_visible: usize,
    traj: Option<Trajectory>,
    log: Option<SampleLog>,
}

fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Smallest integration step \[s\]: 0.1 ms (the paper's autopilot runs at 0.01 s; below this a run's
/// step count, not its physics, is what changes).
pub const MIN_DT: f64 = 1e-4;
/// Longest `level_turn` \[s\]: an hour of flight (a 90° turn takes ≈ 10 s).
pub const MAX_TURN_S: f64 = 3600.0;

impl Simulation {
    /// Validate the configuration and set the encounter up (trimmed own craft on its path).
    pub fn new(cfg: EncounterConfig) -> CoreResult<Self> {
        if !(cfg.dt.is_finite() && cfg.dt >= MIN_DT && cfg.dt <= 0.05) {
            // (the run's steps grow as 1/dt: 1e-7 ran for minutes, 1e-300 never ended)
            return Err(CoreError::value(
                "dt",
                format!("must be in [{MIN_DT}, 0.05] s, got {}", cfg.dt),
            ));
        }
        cfg.camera.validate()?;
        if cfg.camera.dt < cfg.dt {
            return Err(CoreError::value(
                "camera.dt",
                format!("must be at least the integration step dt = {}", cfg.dt),
            ));
        }
        if !(cfg.start_rate_fraction.is_finite() && cfg.start_rate_fraction > 0.0) {
            return Err(CoreError::value(
                "start_rate_fraction",
                format!("must be positive, got {}", cfg.start_rate_fraction),
            ));
        }
        let lines = straight_lines(&cfg)?;
        let (own_p0, own_vel, intr_p0, intr_vel, t_c, d_a) = (
            lines.own_pos,
            lines.own_vel,
            lines.intruder_pos,
            lines.intruder_vel,
            lines.t_c,
            lines.miss_distance,
        );
        let t_before = lines.t_before;
        let mut rng = SplitMix64::new(cfg.seed);
        let phase = match cfg.sample_phase {
            Some(p) if p.is_finite() && (0.0..cfg.camera.dt).contains(&p) => p,
            Some(p) => {
                return Err(CoreError::value(
                    "sample_phase",
                    format!("must be in [0, camera.dt), got {p}"),
                ));
            }
            None => rng.uniform() * cfg.camera.dt,
        };
        let own_speed = norm3(&own_vel);
        let course = own_vel[1].atan2(own_vel[0]);
        let trim: Trim = trim_level(&AEROSONDE, own_speed)
            .map_err(|e| CoreError::value("own_speed", e.to_string()))?;
        let own = Aircraft::new(
            AEROSONDE,
            trim.state(own_p0[0], own_p0[1], own_p0[2], course),
        )?;
        let ap = Autopilot::new(&AEROSONDE, trim, cfg.autopilot)?;
        // the path: from the start along the own velocity, far beyond the end of the run
        let far = 10.0 * (t_before + cfg.t_after + 60.0).max(t_c + cfg.t_after + 60.0);
        let path = WaypointPath::new(vec![
            own_p0,
            std::array::from_fn(|i| own_p0[i] + own_vel[i] * far),
        ])?;
        let camera = Camera::new(cfg.camera, course)?;
        let intruder = Intruder::new(
            intr_p0,
            intr_vel,
            cfg.intruder_size,
            cfg.intruder_shape,
            course,
        )?;
        let decider = Decider::new(cfg.decision.to_config(cfg.camera.focal_px)?)?;
        let equipped = if cfg.both_equipped {
            Some(EquippedIntruder::new(
                cfg.camera,
                cfg.decision.to_config(cfg.camera.focal_px)?,
                cfg.avoidance,
                intr_vel,
            )?)
        } else {
            None
        };
        let avoid = Avoidance::new(cfg.avoidance)?;
        let gusts = Dryden::new(cfg.turbulence, own_speed, rng.next_u64())?;
        let (t_cpa, cpa_m) = closest_approach(own_p0, own_vel, intr_p0, intr_vel);
        let d_a = if d_a.is_nan() { cpa_m } else { d_a };
        let t_end = t_c.max(t_cpa) + cfg.t_after;
        if t_end > 3600.0 {
            return Err(CoreError::value(
                "states",
                format!("closest approach at {t_cpa:.0} s is too far in the future (max 3600 s)"),
            ));
        }
        let record = cfg.record;
        let mut sim = Self {
            cfg,
            own,
            ap,
            path,
            camera,
            intruder,
            decider,
            avoid,
            gusts,
            gust: [0.0; 3],
            controls: None,
            shadow: None,
            k: 0,
            j: 0,
            phase,
            t_end,
            t_c,
            t_cpa,
            cpa_m,
            d_a,
            sep: SeparationTracker::default(),
            sep_no: SeparationTracker::default(),
            awaiting_feed: None,
            finished: false,
            last: None,
            first: None,
            choice: None,
            bearing_at_decision: None,
            snapshot: None,
            bearings: Vec::new(),
            checks_done: 0,
            check: None,
            reversal_time: None,
            equipped,
            n_samples: 0,
            n_visible: 0,
            traj: record.then(Trajectory::default),
            log: record.then(SampleLog::default),
        };
        sim.push_separation(0.0);
        Ok(sim)
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.cfg.dt
    }

    /// End time [s].
    pub fn end_time(&self) -> f64 {
        self.t_end
    }

    /// Nominal crossing time t_c [s].
    pub fn crossing_time(&self) -> f64 {
        self.t_c
    }

    /// Whether the run has reached its end.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The camera (for compensating external measurements).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Intruder reference point at `t` (its straight line, plus its manoeuvre when equipped).
    fn intruder_pos(&self, t: f64) -> [f64; 3] {
        let p = self.intruder.position(t);
        match &self.equipped {
            Some(e) => std::array::from_fn(|i| p[i] + e.dev[i]),
            None => p,
        }
    }

    fn push_separation(&mut self, t: f64) {
        let pi = self.intruder_pos(t);
        let po = self.own.state.position();
        self.sep.push(t, std::array::from_fn(|i| pi[i] - po[i]));
        // without avoidance: neither aircraft manoeuvres
        let pi0 = self.intruder.position(t);
        let pn = self.shadow.as_ref().map_or(po, |s| s.ac.state.position());
        self.sep_no.push(t, std::array::from_fn(|i| pi0[i] - pn[i]));
        if let Some(tr) = self.traj.as_mut() {
            tr.t.push(t);
            tr.own.push(po);
            tr.own_no_avoid.push(pn);
            tr.intruder.push(pi);
            tr.course.push(self.own.state.course());
            tr.roll.push(self.own.state.phi);
            tr.mode.push(self.avoid.mode.code());
        }
    }

    fn compute_controls(&mut self) -> Controls {
        let s = self.own.state;
        let (chi_path, h_c) = self.path.follow(s.pn, s.pe, &self.ap_cfg());
        let course = if self.avoid.active() {
            self.avoid.course_cmd
        } else {
            chi_path
        };
        let cmd = Commands {
            course,
            altitude: h_c,
            airspeed: self.ap.trim.va,
        };
        self.ap.update(&s, &cmd, &self.gust, self.cfg.dt)
    }

    fn ap_cfg(&self) -> AutopilotConfig {
        self.cfg.autopilot
    }

    /// Advance to the next camera sample and return the truth and the ideal measurement there, or
    /// `None` when the run has ended. Each sample must be answered with [`Simulation::feed`] before
    /// advancing again (a second call without `feed` feeds the ideal measurement).
    pub fn next_sample(&mut self) -> CoreResult<Option<Sample>> {
        if let Some(s) = self.awaiting_feed {
            self.feed(s.ideal.map(|m| [m.x, m.y, m.sx, m.sy]))?;
        }
        let dt = self.cfg.dt;
        loop {
            if self.finished {
                return Ok(None);
            }
            if self.controls.is_none() {
                self.gust = self.gusts.step(dt);
                let c = self.compute_controls();
                self.controls = Some(c);
                if let Some(sh) = self.shadow.as_mut() {
                    let s = sh.ac.state;
                    let (chi, h) = sh.path.follow(s.pn, s.pe, &self.cfg.autopilot);
                    let cmd = Commands {
                        course: chi,
                        altitude: h,
                        airspeed: sh.ap.trim.va,
                    };
                    sh.controls = sh.ap.update(&s, &cmd, &self.gust, dt);
                }
            }
            let controls = self.controls.unwrap_or_default();
            let t = self.time();
            let ts = self.phase + self.j as f64 * self.cfg.camera.dt;
            if ts < t + dt - 1e-9 && ts <= self.t_end {
                self.j += 1;
                let h = (ts - t).max(0.0);
                let mut probe = self.own.clone();
                if h > 0.0 {
                    probe.rk4_step(&controls, &self.gust, h);
                }
                let st = probe.state;
                let ip = self.intruder_pos(ts);
                let ideal = self.camera.measure(
                    &st.position(),
                    st.phi,
                    st.theta,
                    st.psi,
                    &ip,
                    &self.intruder.vertices,
                );
                let sample = Sample {
                    t: ts,
                    own_pos: st.position(),
                    attitude: [st.phi, st.theta, st.psi],
                    intruder_pos: ip,
                    ideal,
                };
                self.awaiting_feed = Some(sample);
                return Ok(Some(sample));
            }
            // one full integration step
            self.own.rk4_step(&controls, &self.gust, dt);
            if let Some(sh) = self.shadow.as_mut() {
                let c = sh.controls;
                sh.ac.rk4_step(&c, &self.gust, dt);
            }
            if let Some(e) = self.equipped.as_mut() {
                e.step(dt);
            }
            self.k += 1;
            self.controls = None;
            let tn = self.time();
            self.push_separation(tn);
            if tn >= self.t_end - 1e-9 {
                self.finished = true;
            }
        }
    }

    /// Supply the measurement of the pending sample: `[x, y, sx, sy]` (ego-motion compensated
    /// centroid and sizes, as the decision expects) or `None` (not detected). Runs the decision and
    /// the avoidance logic; returns the decision step (None when no measurement).
    pub fn feed(&mut self, meas: Option<[f64; 4]>) -> CoreResult<Option<DecisionStep>> {
        let Some(sample) = self.awaiting_feed.take() else {
            return Err(CoreError::state(
                "feed",
                "no pending camera sample: call next_sample() first",
            ));
        };
        self.n_samples += 1;
        let t = sample.t;
        let mut step = None;
        let mut los = None;
        if let Some([x, y, sx, sy]) = meas {
            for (name, v) in [("x", x), ("y", y), ("sx", sx), ("sy", sy)] {
                if !v.is_finite() {
                    self.awaiting_feed = Some(sample);
                    self.n_samples -= 1;
                    return Err(CoreError::value(name, format!("must be finite, got {v}")));
                }
            }
            let ds = match self.decider.step(t, x, y, sx, sy) {
                Ok(d) => d,
                Err(e) => {
                    self.awaiting_feed = Some(sample);
                    self.n_samples -= 1;
                    return Err(e);
                }
            };
            self.n_visible += 1;
            // line of sight azimuth from the compensated ray (reference camera -> NED)
            let ray = mat_t_vec(&self.camera.reference, &[x, y, self.camera.cfg.focal_px]);
            los = Some(ray[1].atan2(ray[0]));
            if self.snapshot.is_some() {
                let n = norm3(&ray);
                self.bearings
                    .push((t, std::array::from_fn(|i| ray[i] / n), sample.own_pos));
            }
            if self.first.is_none() && ds.first_decision.is_some() {
                self.first = Some(ds);
                if ds.state == DecisionState::Collision
                    && let Some(l) = los
                {
                    self.start_avoidance(t, l, [x, y, sx], ds.rates);
                }
            }
            self.last = Some(ds);
            step = Some(ds);
        }
        if let (Some(snap), Some(l)) = (self.snapshot, los)
            && t >= snap.t + CHECK_DELAYS_S[self.checks_done] - 1e-9
        {
            self.check_turn(t, l, snap);
        }
        let s = self.own.state;
        let chi_q = self.path.course();
        let e_py = self.path.cross_track(s.pn, s.pe);
        self.avoid.update(t, los, s.psi, s.course(), chi_q, e_py);
        if let Some(e) = self.equipped.as_mut() {
            e.sense(t, &sample.intruder_pos, &sample.own_pos, &s.velocity_ned())?;
        }
        if let Some(log) = self.log.as_mut() {
            let m = meas.unwrap_or([f64::NAN; 4]);
            log.t.push(t);
            log.visible.push(meas.is_some());
            log.x.push(m[0]);
            log.y.push(m[1]);
            log.sx.push(m[2]);
            log.sy.push(m[3]);
            log.rates
                .push(step.and_then(|d| d.rates).unwrap_or([f64::NAN; 4]));
            log.s_lim.push(step.map_or(f64::NAN, |d| d.s_lim));
            log.x_lim.push(step.map_or(f64::NAN, |d| d.x_lim));
            log.state.push(match step.map(|d| d.state) {
                Some(DecisionState::Collision) => 1,
                Some(DecisionState::NonCollision) => 2,
                _ => 0,
            });
        }
        Ok(step)
    }

    /// The own craft's kinematics for `checked`'s prediction at the decision (wings level).
    fn own_kinematics_at_decision(&self) -> OwnKinematics {
        OwnKinematics {
            vel: self.own.state.velocity_ned(),
            phi_max: self.cfg.autopilot.phi_max_deg.to_radians(),
            tau_chi: 1.0,
            hold: self.cfg.avoidance.hold_bearing_deg.to_radians(),
            rate0: 0.0,
            tau_rate: 0.0,
        }
    }

    fn start_avoidance(&mut self, t: f64, los: f64, meas: [f64; 3], rates: Option<[f64; 4]>) {
        if !self.cfg.avoidance.enabled {
            return;
        }
        let psi = self.own.state.psi;
        self.bearing_at_decision = Some(wrap_pi(los - psi));
        let mut direction = Avoidance::paper_direction(los, psi);
        if self.cfg.avoidance.profile == Profile::Safe
            && !self.cfg.both_equipped
            && let Some([dx, dy, dsx, _]) = rates
        {
            // a turn now; checked against its mirror once the turn's parallax gives the range
            let reference = self.camera.reference;
            let to_ned = |v: &[f64; 3]| mat_t_vec(&reference, v);
            if let Some(g) = los_geometry(&to_ned, self.camera.cfg.focal_px, meas, [dx, dy, dsx]) {
                // the turn's side as `checked` chooses it at the decision (the paper's unless the
                // mirror is predicted safer for every plausible size); never no turn here: the
                // checks need the turn's parallax
                let c = choose(&g, &self.own_kinematics_at_decision(), direction);
                if c.direction != 0.0 {
                    direction = c.direction;
                }
                self.snapshot = Some(Snapshot {
                    t,
                    g,
                    own_pos: self.own.state.position(),
                    own_vel: self.own.state.velocity_ned(),
                    focal_px: self.camera.cfg.focal_px,
                });
            }
        } else if self.cfg.both_equipped || self.cfg.avoidance.profile == Profile::BearingRate {
            // right-of-way rule: turn away from the side the other drifts to (head-on: right)
            if let Some(r) = rates {
                direction = turn_direction(r[0], los - psi);
            }
        } else if self.cfg.avoidance.profile == Profile::Checked
            && let Some([dx, dy, dsx, _]) = rates
        {
            let reference = self.camera.reference;
            let to_ned = |v: &[f64; 3]| mat_t_vec(&reference, v);
            if let Some(g) = los_geometry(&to_ned, self.camera.cfg.focal_px, meas, [dx, dy, dsx]) {
                let c = choose(&g, &self.own_kinematics_at_decision(), direction);
                self.choice = Some(c);
                if c.direction == 0.0 {
                    return;
                }
                direction = c.direction;
            }
        }
        self.shadow = Some(Shadow {
            ac: self.own.clone(),
            ap: self.ap.clone(),
            path: self.path.clone(),
            controls: self.controls.unwrap_or_default(),
        });
        self.avoid.start_with_direction(t, los, direction);
    }

    /// `safe` profile: the check at index `checks_done` ([`crate::sim::selfcheck`]); `los` is the
    /// current line-of-sight azimuth.
    fn check_turn(&mut self, t: f64, los: f64, snap: Snapshot) {
        let k = self.checks_done;
        self.checks_done += 1;
        if self.checks_done >= CHECK_DELAYS_S.len() || !self.avoid.active() {
            self.snapshot = None;
        }
        if !self.avoid.active() {
            return;
        }
        let s = self.own.state;
        let vel = s.velocity_ned();
        let own = OwnKinematics {
            vel,
            phi_max: self.cfg.autopilot.phi_max_deg.to_radians(),
            tau_chi: 1.0,
            hold: self.cfg.avoidance.hold_bearing_deg.to_radians(),
            rate0: 9.81 * s.phi.tan() / vel[0].hypot(vel[1]).max(1.0),
            tau_rate: ROLL_TAU_S,
        };
        let d = self.avoid.direction;
        let Some(c) = selfcheck::check(
            &snap,
            &self.bearings,
            t,
            &s.position(),
            &own,
            d,
            CHECK_MIN_SEP_M[k],
        ) else {
            return;
        };
        self.check = Some(c);
        if c.reverse {
            self.avoid.reverse(los);
            self.reversal_time = Some(t);
            self.snapshot = None;
        }
    }

    /// Run to the end with the ideal measurement and return the result.
    pub fn run_to_end(&mut self) -> CoreResult<EncounterResult> {
        while let Some(s) = self.next_sample()? {
            self.feed(s.ideal.map(|m| [m.x, m.y, m.sx, m.sy]))?;
        }
        Ok(self.result())
    }

    /// The result so far (complete once [`Simulation::finished`]).
    pub fn result(&self) -> EncounterResult {
        let f = self.first;
        let decision = match f.and_then(|d| d.first_decision).map(|(_, s)| s) {
            Some(DecisionState::Collision) => "C",
            Some(DecisionState::NonCollision) => "NC",
            _ => "undecided",
        };
        let td = f.and_then(|d| d.first_decision).map(|(t, _)| t);
        let turn = if self.avoid.started_at.is_some() {
            self.avoid.direction as i8
        } else {
            0
        };
        EncounterResult {
            decision: decision.into(),
            decision_time: td,
            t_tc_true_at_decision: td.map(|t| self.t_c - t),
            t_cpa_at_decision: td.map(|t| self.t_cpa - t),
            t_tc_est_at_decision: f.and_then(|d| d.t_tc),
            cpa_est_at_decision: f.and_then(|d| d.cpa),
            cpa_se_at_decision: f.and_then(|d| d.cpa_se),
            rates_at_decision: f.and_then(|d| d.rates),
            k_b_at_decision: f.map(|d| d.k_b),
            s_lim_at_decision: f.map(|d| d.s_lim),
            x_lim_at_decision: f.map(|d| d.x_lim),
            final_state: self.last.map_or("undecided", |d| d.state.as_str()).into(),
            t_c: self.t_c,
            miss_distance_m: self.d_a,
            cpa_true_m: self.cpa_m,
            t_cpa: self.t_cpa,
            cpa_true_rel: self.cpa_m / self.cfg.intruder_size,
            min_sep_avoid_m: self.sep.min_sep,
            t_min_sep_avoid: self.sep.t_min,
            min_sep_no_avoid_m: self.sep_no.min_sep,
            t_min_sep_no_avoid: self.sep_no.t_min,
            min_hsep_avoid_m: self.sep.min_h,
            min_hsep_no_avoid_m: self.sep_no.min_h,
            nmac_avoid: self.sep.nmac,
            nmac_no_avoid: self.sep_no.nmac,
            lowc_avoid: self.sep.lowc,
            lowc_no_avoid: self.sep_no.lowc,
            avoidance_started: self.avoid.started_at.is_some(),
            avoidance_time: self.avoid.started_at,
            hold_time: self.avoid.hold_at,
            return_time: self.avoid.returned_at,
            turn_direction: turn,
            avoidance_declined: self.choice.is_some_and(|c| c.direction == 0.0),
            predicted_rel_miss_paper: self.choice.map(|c| c.score_paper),
            predicted_rel_miss_mirror: self.choice.map(|c| c.score_mirror),
            predicted_rel_miss_straight: self.choice.map(|c| c.score_straight),
            bearing_at_decision_deg: self.bearing_at_decision.map(f64::to_degrees),
            turn_reversed: self.reversal_time.is_some(),
            reversal_time: self.reversal_time,
            check_size_m: self.check.map(|c| c.size_m),
            check_range_m: self.check.map(|c| c.range_m),
            check_sep_keep_m: self.check.map(|c| c.sep_keep_m),
            check_sep_reverse_m: self.check.map(|c| c.sep_reverse_m),
            intruder_decision: match self.equipped.as_ref() {
                None => String::new(),
                Some(e) => match e.first.map(|f| f.1) {
                    Some(DecisionState::Collision) => "C".into(),
                    Some(DecisionState::NonCollision) => "NC".into(),
                    _ => "undecided".into(),
                },
            },
            intruder_decision_time: self.equipped.as_ref().and_then(|e| e.first.map(|f| f.0)),
            intruder_avoidance_time: self.equipped.as_ref().and_then(|e| e.avoid.started_at),
            intruder_turn_direction: self.equipped.as_ref().map_or(0, |e| {
                if e.avoid.started_at.is_some() {
                    e.avoid.direction as i8
                } else {
                    0
                }
            }),
            n_samples: self.n_samples,
            n_visible: self.n_visible,
            sample_phase: self.phase,
            duration: self.t_end,
            trajectory: self.traj.clone(),
            samples: self.log.clone(),
        }
    }

    /// Mode of the avoidance state machine.
    pub fn mode(&self) -> Mode {
        self.avoid.mode
    }

    /// Compensate a raw actual-camera pixel position with the attitude of `sample`.
    pub fn compensate(&self, sample: &Sample, raw_x: f64, raw_y: f64) -> Option<(f64, f64)> {
        let [phi, theta, psi] = sample.attitude;
        let r = self.camera.actual(phi, theta, psi);
        self.camera.compensate(&r, raw_x, raw_y)
    }
}

/// Straight lines of an encounter before any avoidance (NED start positions and velocities), the
/// crossing time t_c, the miss distance D_a and the start lead `t_before`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StraightLines {
    pub own_pos: [f64; 3],
    pub own_vel: [f64; 3],
    pub intruder_pos: [f64; 3],
    pub intruder_vel: [f64; 3],
    pub t_c: f64,
    pub miss_distance: f64,
    pub t_before: f64,
}

/// The encounter's straight lines: the Section IV geometry (see [`crate::sim::encounter`]) or the
/// explicit states, validated.
pub fn straight_lines(cfg: &EncounterConfig) -> CoreResult<StraightLines> {
    let t_before = match cfg.t_before {
        Some(t) => t,
        None => adaptive_t_before(cfg),
    };
    for (name, v) in [("t_before", t_before), ("t_after", cfg.t_after)] {
        if !(v.is_finite() && v > 0.0 && v <= 600.0) {
            return Err(CoreError::value(
                name,
                format!("must be in (0, 600] s, got {v}"),
            ));
        }
    }
    if !(cfg.altitude.is_finite() && cfg.altitude > 0.0) {
        return Err(CoreError::value(
            "altitude",
            format!("must be positive, got {}", cfg.altitude),
        ));
    }
    if !(cfg.intruder_size.is_finite() && cfg.intruder_size > 0.0) {
        return Err(CoreError::value(
            "intruder_size",
            format!("must be positive and finite, got {}", cfg.intruder_size),
        ));
    }
    // straight-line geometry: Section IV or explicit
    let (own_p0, own_vel, intr_p0, intr_vel, t_c, d_a) = match cfg.states {
        None => {
            let g = build_geometry(&GeometryInputs {
                own_speed: cfg.own_speed,
                intruder_speed: cfg.intruder_speed,
                intruder_size: cfg.intruder_size,
                cpa: cfg.cpa,
                beta_h_deg: cfg.beta_h_deg,
                alpha_v_deg: cfg.alpha_v_deg,
                tau_deg: cfg.tau_deg,
                r0: cfg.r0,
                miss_plane: cfg.miss_plane,
                t_c: t_before,
                own_start: [0.0, 0.0, -cfg.altitude],
                path_course: 0.0,
            })?;
            (
                g.own_p0,
                g.own_vel,
                g.intr_p0,
                g.intr_vel,
                g.t_c,
                norm3(&g.miss),
            )
        }
        Some(s) => {
            for (name, v) in [
                ("states.own_pos", s.own_pos),
                ("states.own_vel", s.own_vel),
                ("states.intruder_pos", s.intruder_pos),
                ("states.intruder_vel", s.intruder_vel),
            ] {
                if v.iter().any(|c| !c.is_finite()) {
                    return Err(CoreError::value(name, "must be finite"));
                }
            }
            if s.own_vel[0].hypot(s.own_vel[1]) < 1.0 {
                return Err(CoreError::value(
                    "states.own_vel",
                    "own horizontal speed must be at least 1 m/s",
                ));
            }
            if norm3(&s.intruder_vel) <= 0.0 {
                return Err(CoreError::value(
                    "states.intruder_vel",
                    "intruder speed must be positive",
                ));
            }
            if s.own_pos[2] >= 0.0 {
                return Err(CoreError::value(
                    "states.own_pos",
                    "own craft must be above ground (NED down < 0)",
                ));
            }
            let (t, _) = closest_approach(s.own_pos, s.own_vel, s.intruder_pos, s.intruder_vel);
            (
                s.own_pos,
                s.own_vel,
                s.intruder_pos,
                s.intruder_vel,
                t.max(0.0),
                f64::NAN,
            )
        }
    };
    Ok(StraightLines {
        own_pos: own_p0,
        own_vel,
        intruder_pos: intr_p0,
        intruder_vel: intr_vel,
        t_c,
        miss_distance: d_a,
        t_before,
    })
}

/// Adaptive start of a Section IV encounter: the time before t_c at which the continuous size rate
/// of eq. (2), dS/dt = f R / (V_z t²) with V_z = V_o + V_i cos β cos α (eq. 6), equals
/// ρ · S_LIM0 — so no decision is possible at the start — clamped to [20, 90] s, plus the fit
/// horizon N Δt. (Large intruders from the side have the smallest V_z and need the longest lead:
/// ≈ 65 s for R = 60 m, V_i = 205 m/s, β = 75°, α = 30°; a 1.2 m UAV needs ≈ 15 s → 20 s.)
pub fn adaptive_t_before(cfg: &EncounterConfig) -> f64 {
    let vz = cfg.own_speed
        + cfg.intruder_speed
            * cfg.beta_h_deg.to_radians().cos()
            * cfg.alpha_v_deg.to_radians().cos();
    let rate = cfg.start_rate_fraction * cfg.decision.s_lim0;
    let t = (cfg.camera.focal_px * cfg.intruder_size / (vz.max(1e-6) * rate)).sqrt();
    let t = if t.is_finite() {
        t.clamp(20.0, 90.0)
    } else {
        90.0
    };
    t + cfg.decision.horizon as f64 * cfg.camera.dt
}

/// Run one encounter end to end (the campaign's unit of work).
pub fn simulate_encounter(cfg: EncounterConfig) -> CoreResult<EncounterResult> {
    Simulation::new(cfg)?.run_to_end()
}

/// The straight lines of a configuration as JSON (for writing scenario files).
pub fn straight_lines_json(cfg: &str) -> CoreResult<String> {
    let cfg = EncounterConfig::from_json(cfg)?;
    let l = straight_lines(&cfg)?;
    serde_json::to_string(&l).map_err(|e| CoreError::state("result", e.to_string()))
}

/// JSON in, JSON out (the binding's entry point).
pub fn simulate_encounter_json(cfg: &str) -> CoreResult<String> {
    let cfg = EncounterConfig::from_json(cfg)?;
    let r = simulate_encounter(cfg)?;
    serde_json::to_string(&r).map_err(|e| CoreError::state("result", e.to_string()))
}

/// A level turn at airspeed `va`: the autopilot is commanded a course change of `delta_deg` from
/// trimmed straight flight; returns the time [s] until the course first reaches the new course
/// (Fig. 7 check), the altitude loss [m] and the path (t, north, east) every step.
pub fn level_turn(
    va: f64,
    delta_deg: f64,
    autopilot: AutopilotConfig,
    dt: f64,
    t_max: f64,
) -> CoreResult<(f64, f64, Vec<[f64; 3]>)> {
    if !(delta_deg.is_finite() && delta_deg > 0.0 && delta_deg < 180.0) {
        return Err(CoreError::value(
            "delta_deg",
            format!("must be inside (0, 180), got {delta_deg}"),
        ));
    }
    if !(dt.is_finite() && (MIN_DT..=0.05).contains(&dt)) {
        return Err(CoreError::value(
            "dt",
            format!("must be in [{MIN_DT}, 0.05] s, got {dt}"),
        ));
    }
    if !(t_max.is_finite() && t_max > 0.0 && t_max <= MAX_TURN_S) {
        // (the path is kept: 1e6 s ran out of memory, 1e308 never ended)
        return Err(CoreError::value(
            "t_max",
            format!("must be in (0, {MAX_TURN_S}] s, got {t_max}"),
        ));
    }
    let trim = trim_level(&AEROSONDE, va)?;
    let mut ac = Aircraft::new(AEROSONDE, trim.state(0.0, 0.0, -300.0, 0.0))?;
    let mut ap = Autopilot::new(&AEROSONDE, trim, autopilot)?;
    let target = delta_deg.to_radians();
    let cmd = Commands {
        course: target,
        altitude: 300.0,
        airspeed: va,
    };
    let mut path = vec![[0.0, 0.0, 0.0]];
    let mut reached = None;
    let mut min_alt: f64 = 300.0;
    let steps = (t_max / dt).ceil() as usize;
    for k in 1..=steps {
        let c = ap.update(&ac.state, &cmd, &[0.0; 3], dt);
        ac.rk4_step(&c, &[0.0; 3], dt);
        let t = k as f64 * dt;
        path.push([t, ac.state.pn, ac.state.pe]);
        min_alt = min_alt.min(-ac.state.pd);
        if reached.is_none() && wrap_pi(ac.state.course() - target) >= 0.0 {
            reached = Some(t);
        }
    }
    let t = reached.ok_or_else(|| {
        CoreError::state("level_turn", format!("course not reached within {t_max} s"))
    })?;
    Ok((t, 300.0 - min_alt, path))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn config_rejects_unknown_and_bad() {
        assert!(EncounterConfig::from_json(r#"{"bogus": 1}"#).is_err());
        assert!(EncounterConfig::from_json(r#"{"cpa": "x"}"#).is_err());
        let ok = EncounterConfig::from_json(r#"{"cpa": 10, "camera": {"focal_px": 500}}"#).unwrap();
        assert_eq!(ok.cpa, 10.0);
        assert_eq!(ok.camera.focal_px, 500.0);
        let bad = EncounterConfig {
            intruder_size: -1.0,
            ..EncounterConfig::default()
        };
        assert!(Simulation::new(bad).is_err());
        let bad = EncounterConfig {
            own_speed: 0.0,
            ..EncounterConfig::default()
        };
        assert!(Simulation::new(bad).is_err());
        let bad = EncounterConfig {
            cpa: f64::NAN,
            ..EncounterConfig::default()
        };
        assert!(Simulation::new(bad).is_err());
    }

    #[test]
    fn fig7_turn_about_four_seconds() {
        for va in [17.0, 20.0, 23.0] {
            let (t, dh, _) = level_turn(va, 90.0, AutopilotConfig::default(), 0.01, 20.0).unwrap();
            assert!(t > 2.5 && t < 5.0, "va={va} t={t}");
            assert!(dh < 5.0, "va={va} dh={dh}");
        }
    }

    #[test]
    fn head_on_collision_is_decided_and_avoided() {
        let cfg = EncounterConfig {
            intruder_size: 1.2,
            intruder_speed: 20.0,
            cpa: 0.0,
            ..EncounterConfig::default()
        };
        let r = simulate_encounter(cfg).unwrap();
        assert_eq!(r.decision, "C");
        assert!(r.avoidance_started);
        assert!(r.min_sep_no_avoid_m < 2.0, "{}", r.min_sep_no_avoid_m);
        assert!(r.min_sep_avoid_m > 20.0, "{}", r.min_sep_avoid_m);
        let ttc = r.t_tc_true_at_decision.unwrap();
        assert!(ttc > 3.0 && ttc < 12.0, "{ttc}");
    }

    #[test]
    fn large_miss_is_not_collision() {
        let cfg = EncounterConfig {
            intruder_size: 1.2,
            intruder_speed: 20.0,
            cpa: 200.0,
            beta_h_deg: 25.0,
            ..EncounterConfig::default()
        };
        let r = simulate_encounter(cfg).unwrap();
        assert_ne!(r.decision, "C");
    }

    #[test]
    fn stepwise_equals_one_call() {
        let cfg = EncounterConfig {
            intruder_size: 5.0,
            intruder_speed: 25.0,
            cpa: 10.0,
            beta_h_deg: -25.0,
            alpha_v_deg: 15.0,
            tau_deg: 90.0,
            seed: 9,
            turbulence: Turbulence::Light,
            ..EncounterConfig::default()
        };
        let a = simulate_encounter(cfg.clone()).unwrap();
        let mut s = Simulation::new(cfg).unwrap();
        while let Some(x) = s.next_sample().unwrap() {
            s.feed(x.ideal.map(|m| [m.x, m.y, m.sx, m.sy])).unwrap();
        }
        let b = s.result();
        assert_eq!(a.decision, b.decision);
        assert_eq!(a.decision_time, b.decision_time);
        assert_eq!(a.min_sep_avoid_m, b.min_sep_avoid_m);
        assert!(s.feed(None).is_err());
    }
}
