//! Streaming collision / non-collision decision, Sections II, V and VII.
//!
//! Per sample the [`Decider`] estimates the rates `dx/dt, dy/dt, dS_x/dt, dS_y/dt` with four
//! [`QuadraticRate`] estimators, computes `k_b` from the measured image angles (eq. (7)), the limits
//! `S_LIM = k_b S_LIM0` and `x_LIM(k_b)` (eq. (10) or the modified rule), and classifies:
//!
//! * **NC** if a position rate leaves the band, `|dx/dt| > x_LIM` or `|dy/dt| > x_LIM` — even when the
//!   size rates exceed their limit as well ("all thresholds violated ⇒ NC", Section VII, raid 1);
//! * **C** if both position rates stay within `±x_LIM` and the size rate exceeds `S_LIM`
//!   ([`SizeRule::Either`]: `dS_x/dt > S_LIM` or `dS_y/dt > S_LIM`, default; [`SizeRule::Both`]: both);
//! * **undecided** otherwise (and before `N` samples).
//!
//! The size test is one-sided (a growing image); a shrinking intruder is never C.
//! The first C or NC is latched in [`DecisionStep::first_decision`] (the paper acts on the first
//! decision: an avoidance manoeuvre starts there); `state` keeps reporting the current classification.
//!
//! Hysteresis: with these limits CPA < CPA_C is guaranteed to be decided C and CPA > CPA_NC to be
//! decided NC (Section V); between CPA_C and CPA_NC either may happen.

use crate::CoreError;
use crate::error::{CoreResult, ensure_finite};

use super::geometry::k_b_eq7;
use super::perspective::perspective_size_rates;
use super::rates::{QuadraticRate, cpa_with_se};
use super::thresholds::{ThresholdInputs, Thresholds, x_lim_eq10, x_lim_modified};

/// Which rule gives `x_LIM(k_b)` (Section V).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum XLimRule {
    /// Corrected eq. (10) with `t_Sdel = (1 + max r) ΔT`.
    Original { cpa_c: f64, r_max: f64 },
    /// The modified rule with `t_Sdel = ΔT` (used in the Section VI campaign with CPA_C = 20).
    Modified { cpa_c: f64 },
    /// A fixed limit \[px/s\], independent of `k_b`.
    Fixed { x_lim: f64 },
}

/// Whether one or both size rates must exceed `S_LIM` for a collision decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SizeRule {
    /// `dS_x/dt > S_LIM` or `dS_y/dt > S_LIM` (default: no missed collision, the paper's priority).
    Either,
    /// Both size rates must exceed.
    Both,
}

impl SizeRule {
    /// Parse `"either"` / `"both"`.
    pub fn parse(s: &str) -> CoreResult<Self> {
        match s {
            "either" => Ok(Self::Either),
            "both" => Ok(Self::Both),
            other => Err(CoreError::choice("size_rule", other, &["either", "both"])),
        }
    }
    /// The option string.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Either => "either",
            Self::Both => "both",
        }
    }
}

/// Which size rates the size rule compares with `S_LIM`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SizeRates {
    /// The rates of the image sizes, as the paper (eq. (1)'s plate facing the camera axis; default).
    Image,
    /// The image rates corrected for perspective ([`perspective_size_rates`]): the rates of the
    /// intruder's angular extent, in pixels at its present image position (alone it leaves 5.7 %
    /// false alarms at CPA 120 in the worst Table I cell, docs/campaign-table1.md).
    Perspective,
    /// The smaller of the two per axis: the growth must exceed `S_LIM` under both models of the
    /// intruder's extent — eq. (1)'s plate facing the camera ([`SizeRates::Image`]) and its bounding
    /// sphere ([`SizeRates::Perspective`]); a real body's box lies between them, and growth one of
    /// them explains by the drift across the image is not evidence of closing. Both equal the image
    /// rate on a fixed line of sight (a collision course). The campaign variant `perspective`, the
    /// campaigns' default (0 % false alarms at CPA 120 on Table I).
    Min,
}

impl SizeRates {
    /// Parse `"image"` / `"perspective"` / `"min"`.
    pub fn parse(s: &str) -> CoreResult<Self> {
        match s {
            "image" => Ok(Self::Image),
            "perspective" => Ok(Self::Perspective),
            "min" => Ok(Self::Min),
            other => Err(CoreError::choice(
                "size_rates",
                other,
                &["image", "perspective", "min"],
            )),
        }
    }
    /// The option string.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Image => "image",
            Self::Perspective => "perspective",
            Self::Min => "min",
        }
    }
}

/// Configuration of the [`Decider`]. [`Default`]: the paper's Section VI campaign values.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionConfig {
    /// Focal length \[px\] (600).
    pub focal_px: f64,
    /// Fit horizon N \[samples\] (20).
    pub horizon: usize,
    /// Size-rate limit for `k_b = 1` \[px/s\] (0.51, Section V).
    pub s_lim0: f64,
    /// `min √(k f R_V0)` \[√(px·s)\] (2.1822 = √(600 · 0.5/63), Section V).
    pub sqrt_kfrv0_min: f64,
    /// Rule for `x_LIM(k_b)` (modified rule, CPA_C = 20).
    pub x_lim_rule: XLimRule,
    /// Exponent of eq. (7) (0.8).
    pub kb_exponent: f64,
    /// Use `k_b` from the measured angles (true); false = `k_b = 1` always.
    pub use_kb: bool,
    /// Fixed size-rate limit \[px/s\] overriding `k_b S_LIM0`.
    pub fixed_s_lim: Option<f64>,
    /// One or both size rates ([`SizeRule::Either`]).
    pub size_rule: SizeRule,
    /// Reset the rate windows after a gap longer than this \[s\] (`None`: never).
    pub max_gap: Option<f64>,
    /// Size rates of the size rule ([`SizeRates::Image`], the paper).
    pub size_rates: SizeRates,
}

/// The paper's Section VI campaign configuration: the **modified** rule (`t_Sdel = ΔT`) with
/// CPA_C = 20, `S_LIM0 = 0.51`, N = 20, f = 600 px, k_b with exponent 0.8.
///
/// Why the modified rule and not the original eq. (10) with CPA_C = 10: the paper ends Section V with
/// it (the original gives CPA_NC = 114 … 135, "too large"), and the campaign's "selected
/// non-conservative CPA_C limit" is 20. `S_LIM0` and `min √(k f R_V0)` equal
/// [`derive_thresholds`](super::thresholds::derive_thresholds) of the default inputs (unit-tested);
/// [`DecisionConfig::from_thresholds`] builds a configuration from any derivation.
impl Default for DecisionConfig {
    fn default() -> Self {
        // Derived as in Section V: min √(k f R_V0) at R = 0.5 m, V_o + V_i = 23 + 40 m/s, k = 1.
        let focal_px: f64 = 600.0;
        let sqrt_kfrv0_min = (focal_px * 0.5 / (23.0 + 40.0)).sqrt();
        Self {
            focal_px,
            horizon: 20,
            s_lim0: 0.51,
            sqrt_kfrv0_min,
            x_lim_rule: XLimRule::Modified { cpa_c: 20.0 },
            kb_exponent: 0.8,
            use_kb: true,
            fixed_s_lim: None,
            size_rule: SizeRule::Either,
            max_gap: None,
            size_rates: SizeRates::Image,
        }
    }
}

fn positive(arg: &str, v: f64) -> CoreResult<f64> {
    ensure_finite(arg, v)?;
    if v <= 0.0 {
        return Err(CoreError::value(arg, format!("must be > 0, got {v}")));
    }
    Ok(v)
}

impl DecisionConfig {
    /// Configuration from a threshold derivation (Section V): `S_LIM0`, `min √(k f R_V0)`, `f`, `N`,
    /// and the modified rule with its CPA_C (`original = false`, the Section VI campaign) or the corrected
    /// eq. (10) with CPA_C and `max r` (`original = true`).
    pub fn from_thresholds(th: &Thresholds, inputs: &ThresholdInputs, original: bool) -> Self {
        let x_lim_rule = if original {
            XLimRule::Original {
                cpa_c: inputs.cpa_c,
                r_max: th.r_max,
            }
        } else {
            XLimRule::Modified {
                cpa_c: inputs.cpa_c_modified,
            }
        };
        Self {
            focal_px: inputs.focal_px,
            horizon: inputs.horizon,
            s_lim0: th.s_lim0,
            sqrt_kfrv0_min: th.sqrt_kfrv0_min,
            x_lim_rule,
            kb_exponent: inputs.kb_exponent,
            ..Self::default()
        }
    }

    /// Check every field; errors name the field.
    pub fn validate(&self) -> CoreResult<()> {
        positive("focal_px", self.focal_px)?;
        if self.horizon < 3 {
            return Err(CoreError::value(
                "horizon",
                format!(
                    "the quadratic fit needs at least 3 samples, got {}",
                    self.horizon
                ),
            ));
        }
        if self.horizon > crate::decide::rates::MAX_HORIZON {
            return Err(CoreError::value(
                "horizon",
                format!(
                    "at most {} samples, got {}",
                    crate::decide::rates::MAX_HORIZON,
                    self.horizon
                ),
            ));
        }
        positive("s_lim0", self.s_lim0)?;
        positive("sqrt_kfrv0_min", self.sqrt_kfrv0_min)?;
        ensure_finite("kb_exponent", self.kb_exponent)?;
        if self.kb_exponent < 0.0 {
            return Err(CoreError::value(
                "kb_exponent",
                format!("must be >= 0, got {}", self.kb_exponent),
            ));
        }
        if let Some(s) = self.fixed_s_lim {
            positive("fixed_s_lim", s)?;
        }
        if let Some(g) = self.max_gap {
            positive("max_gap", g)?;
        }
        match self.x_lim_rule {
            XLimRule::Original { cpa_c, r_max } => {
                positive("cpa_c", cpa_c)?;
                ensure_finite("r_max", r_max)?;
                // the denominator must be positive for k_b = 1 (it grows with k_b)
                x_lim_eq10(cpa_c, 1.0, self.s_lim0, self.sqrt_kfrv0_min, r_max)?;
            }
            XLimRule::Modified { cpa_c } => {
                positive("cpa_c", cpa_c)?;
            }
            XLimRule::Fixed { x_lim } => {
                positive("x_lim", x_lim)?;
            }
        }
        Ok(())
    }

    /// `k_b` of eq. (7) at image position `(x, y)` (1 when `use_kb` is false).
    pub fn k_b(&self, x: f64, y: f64) -> CoreResult<f64> {
        if self.use_kb {
            k_b_eq7(self.focal_px, x, y, self.kb_exponent)
        } else {
            Ok(1.0)
        }
    }

    /// Size-rate limit `S_LIM = k_b S_LIM0` (or the fixed one).
    pub fn s_lim(&self, k_b: f64) -> f64 {
        self.fixed_s_lim.unwrap_or(k_b * self.s_lim0)
    }

    /// Position-rate limit `x_LIM(k_b)`.
    pub fn x_lim(&self, k_b: f64) -> CoreResult<f64> {
        match self.x_lim_rule {
            XLimRule::Original { cpa_c, r_max } => {
                x_lim_eq10(cpa_c, k_b, self.s_lim0, self.sqrt_kfrv0_min, r_max)
            }
            XLimRule::Modified { cpa_c } => {
                x_lim_modified(cpa_c, k_b, self.s_lim0, self.sqrt_kfrv0_min)
            }
            XLimRule::Fixed { x_lim } => Ok(x_lim),
        }
    }
}

/// Decision state of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DecisionState {
    Undecided,
    Collision,
    NonCollision,
}

impl DecisionState {
    /// `"undecided"`, `"collision"`, `"non-collision"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Undecided => "undecided",
            Self::Collision => "collision",
            Self::NonCollision => "non-collision",
        }
    }
}

/// Everything the decider knows after one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionStep {
    /// Time stamp \[s\].
    pub t: f64,
    /// `[dx/dt, dy/dt, dS_x/dt, dS_y/dt]` \[px/s\] once `N` samples are in the window.
    pub rates: Option<[f64; 4]>,
    /// The size rates the size rule compared with `S_LIM` \[px/s\]: `rates[2..4]` under
    /// [`SizeRates::Image`], [`perspective_size_rates`] of the fits under [`SizeRates::Perspective`],
    /// the smaller of the two per axis under [`SizeRates::Min`].
    pub decision_size_rates: Option<[f64; 2]>,
    /// `k_b` of eq. (7) at this sample.
    pub k_b: f64,
    /// `S_LIM` in force \[px/s\].
    pub s_lim: f64,
    /// `x_LIM` in force \[px/s\].
    pub x_lim: f64,
    /// Estimated time to collision `S_x / (dS_x/dt)` \[s\] (fitted `S_x`; only when `dS_x/dt > 0`).
    pub t_tc: Option<f64>,
    /// Estimated `[CPA_x, CPA_y] = [(dx/dt)/(dS_x/dt), (dy/dt)/(dS_y/dt)]`, eq. (3) (when both size rates > 0).
    pub cpa: Option<[f64; 2]>,
    /// Standard errors `[se(CPA_x), se(CPA_y)]` of [`cpa`](Self::cpa) from the quadratic fits'
    /// residuals (delta method, [`super::rates::cpa_with_se`]); the CPA's 95 % interval is
    /// `cpa ± 1.96 se` (coverage checked on tracks with known noise in the rates tests).
    pub cpa_se: Option<[f64; 2]>,
    /// Classification of this step.
    pub state: DecisionState,
    /// First C / NC decision so far (time, state), latched.
    pub first_decision: Option<(f64, DecisionState)>,
}

/// Streaming decider; feed one sample per camera frame with [`Decider::step`].
#[derive(Debug, Clone)]
pub struct Decider {
    cfg: DecisionConfig,
    est: [QuadraticRate; 4],
    first: Option<(f64, DecisionState)>,
}

impl Decider {
    /// Validate `cfg` and build the decider.
    pub fn new(cfg: DecisionConfig) -> CoreResult<Self> {
        cfg.validate()?;
        let mk = || QuadraticRate::with_max_gap(cfg.horizon, cfg.max_gap);
        let est = [mk()?, mk()?, mk()?, mk()?];
        Ok(Self {
            cfg,
            est,
            first: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DecisionConfig {
        &self.cfg
    }

    /// First decision so far.
    pub fn first_decision(&self) -> Option<(f64, DecisionState)> {
        self.first
    }

    /// Forget all samples and the latched decision.
    pub fn reset(&mut self) {
        for e in &mut self.est {
            e.reset();
        }
        self.first = None;
    }

    /// Process one sample: time `t` \[s\], centroid `(x, y)` [px, relative to the principal point,
    /// ego-motion compensated], image sizes `(sx, sy)` \[px, > 0\].
    ///
    /// Errors (state unchanged): non-finite values, sizes ≤ 0, `t` not after the previous sample.
    /// (The perspective correction of [`SizeRates::Perspective`] / [`SizeRates::Min`] can only fail
    /// when the fits overflow — inputs beyond ~1e150 — and then leaves the windows advanced.)
    pub fn step(&mut self, t: f64, x: f64, y: f64, sx: f64, sy: f64) -> CoreResult<DecisionStep> {
        ensure_finite("t", t)?;
        ensure_finite("x", x)?;
        ensure_finite("y", y)?;
        positive("sx", sx)?;
        positive("sy", sy)?;
        // time check once, on the first estimator (all four share their time stamps)
        let k_b = self.cfg.k_b(x, y)?;
        let s_lim = self.cfg.s_lim(k_b);
        let x_lim = self.cfg.x_lim(k_b)?;
        let [ex, ey, esx, esy] = &mut self.est;
        let rx = ex.push_fit(t, x)?;
        // after the first push succeeded, the others accept the same stamp
        let ry = ey.push_fit(t, y)?;
        let rsx = esx.push_fit(t, sx)?;
        let rsy = esy.push_fit(t, sy)?;
        let cpa_se = match (
            ex.fit_with_rate_se(),
            ey.fit_with_rate_se(),
            esx.fit_with_rate_se(),
            esy.fit_with_rate_se(),
        ) {
            (Some((a, sa)), Some((b, sb)), Some((c, sc)), Some((d, sd))) => {
                match (
                    cpa_with_se(a.rate, sa, c.rate, sc),
                    cpa_with_se(b.rate, sb, d.rate, sd),
                ) {
                    (Some((_, u)), Some((_, v))) => Some([u, v]),
                    _ => None,
                }
            }
            _ => None,
        };
        let (rates, used, t_tc, cpa, state) = match (rx, ry, rsx, rsy) {
            (Some(a), Some(b), Some(c), Some(d)) => {
                let rates = [a.rate, b.rate, c.rate, d.rate];
                let [us_x, us_y] = match self.cfg.size_rates {
                    SizeRates::Image => [c.rate, d.rate],
                    SizeRates::Perspective | SizeRates::Min => {
                        let p = perspective_size_rates(
                            self.cfg.focal_px,
                            a.value,
                            b.value,
                            a.rate,
                            b.rate,
                            c.value,
                            d.value,
                            c.rate,
                            d.rate,
                        )?;
                        if self.cfg.size_rates == SizeRates::Min {
                            [p[0].min(c.rate), p[1].min(d.rate)]
                        } else {
                            p
                        }
                    }
                };
                let t_tc = (c.rate > 0.0 && c.value > 0.0).then(|| c.value / c.rate);
                let cpa =
                    (c.rate > 0.0 && d.rate > 0.0).then(|| [a.rate / c.rate, b.rate / d.rate]);
                let pos_out = a.rate.abs() > x_lim || b.rate.abs() > x_lim;
                let size_hit = match self.cfg.size_rule {
                    SizeRule::Either => us_x > s_lim || us_y > s_lim,
                    SizeRule::Both => us_x > s_lim && us_y > s_lim,
                };
                let state = if pos_out {
                    DecisionState::NonCollision
                } else if size_hit {
                    DecisionState::Collision
                } else {
                    DecisionState::Undecided
                };
                (Some(rates), Some([us_x, us_y]), t_tc, cpa, state)
            }
            _ => (None, None, None, None, DecisionState::Undecided),
        };
        if self.first.is_none() && state != DecisionState::Undecided {
            self.first = Some((t, state));
        }
        Ok(DecisionStep {
            t,
            rates,
            decision_size_rates: used,
            k_b,
            s_lim,
            x_lim,
            t_tc,
            cpa,
            cpa_se,
            state,
            first_decision: self.first,
        })
    }

    /// Run [`step`](Self::step) over a whole track (equal-length slices); errors name the sample index.
    pub fn run(
        &mut self,
        t: &[f64],
        x: &[f64],
        y: &[f64],
        sx: &[f64],
        sy: &[f64],
    ) -> CoreResult<Vec<DecisionStep>> {
        let n = t.len();
        for (name, len) in [
            ("x", x.len()),
            ("y", y.len()),
            ("sx", sx.len()),
            ("sy", sy.len()),
        ] {
            if len != n {
                return Err(CoreError::shape(
                    name,
                    format!("length {len} differs from t's length {n}"),
                ));
            }
        }
        let mut out = Vec::with_capacity(n);
        for (i, ((((&ti, &xi), &yi), &sxi), &syi)) in
            t.iter().zip(x).zip(y).zip(sx).zip(sy).enumerate()
        {
            let step = self
                .step(ti, xi, yi, sxi, syi)
                .map_err(|e| at_sample(e, i))?;
            out.push(step);
        }
        Ok(out)
    }
}

/// Append "(sample i)" to an error message.
fn at_sample(e: CoreError, i: usize) -> CoreError {
    match e {
        CoreError::Shape { arg, msg } => CoreError::Shape {
            arg,
            msg: format!("{msg} (sample {i})"),
        },
        CoreError::Value { arg, msg } => CoreError::Value {
            arg,
            msg: format!("{msg} (sample {i})"),
        },
        CoreError::State { arg, msg } => CoreError::State {
            arg,
            msg: format!("{msg} (sample {i})"),
        },
        other => other,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Straight-line head-on encounter sampled at 0.07 s, exact (unpixelised) image parameters.
    fn run(cpa: f64, r: f64, v: f64) -> (Vec<DecisionStep>, f64) {
        let f = 600.0;
        let mut d = Decider::new(DecisionConfig::default()).unwrap();
        let t_end = 20.0;
        let mut out = Vec::new();
        let mut s = 0.0;
        while s < t_end - 0.3 {
            let ttc = t_end - s;
            let z = v * ttc;
            let x = f * cpa * r / z;
            let size = f * r / z;
            out.push(d.step(s, x, 0.0, size, size).unwrap());
            s += 0.07;
        }
        (out, t_end)
    }

    #[test]
    fn collision_for_cpa0_and_nc_for_cpa200() {
        let (steps, t_end) = run(0.0, 1.0, 63.0);
        let (t, st) = steps.last().unwrap().first_decision.unwrap();
        assert_eq!(st, DecisionState::Collision);
        // dS/dt = f R/(V t²) = 0.51 at t_TC = √(600/63/0.51) = 4.32 s; fit lag is small
        let ttc = t_end - t;
        assert!(ttc < 4.33 && ttc > 3.9, "{ttc}");
        let (steps, _) = run(200.0, 1.0, 63.0);
        assert_eq!(
            steps.last().unwrap().first_decision.unwrap().1,
            DecisionState::NonCollision
        );
    }

    #[test]
    fn default_is_the_derived_campaign_configuration() {
        let inp = ThresholdInputs::default();
        let th = super::super::thresholds::derive_thresholds(&inp).unwrap();
        let cfg = DecisionConfig::from_thresholds(&th, &inp, false);
        let d = DecisionConfig::default();
        assert!((cfg.s_lim0 - d.s_lim0).abs() < 1e-12);
        assert!((cfg.sqrt_kfrv0_min - d.sqrt_kfrv0_min).abs() < 1e-12);
        assert_eq!(cfg.x_lim_rule, d.x_lim_rule);
        assert_eq!(cfg.horizon, d.horizon);
        let orig = DecisionConfig::from_thresholds(&th, &inp, true);
        let x = orig.x_lim(1.0).unwrap();
        assert!((x - th.x_lim_orig.0).abs() < 1e-9);
    }

    #[test]
    fn size_rule_both_needs_both() {
        let cfg = DecisionConfig {
            size_rule: SizeRule::Both,
            ..DecisionConfig::default()
        };
        let mut d = Decider::new(cfg).unwrap();
        let mut last = None;
        for i in 0..40 {
            let s = i as f64 * 0.07;
            // S_x grows at 2 px/s (> S_LIM), S_y constant
            last = Some(d.step(s, 0.0, 0.0, 1.0 + 2.0 * s, 1.0).unwrap());
        }
        assert_eq!(last.unwrap().state, DecisionState::Undecided);
        let mut d = Decider::new(DecisionConfig::default()).unwrap();
        for i in 0..40 {
            let s = i as f64 * 0.07;
            last = Some(d.step(s, 0.0, 0.0, 1.0 + 2.0 * s, 1.0).unwrap());
        }
        assert_eq!(last.unwrap().state, DecisionState::Collision);
    }

    /// A sphere of angular radius ρ at constant range whose line of sight swings outwards in azimuth
    /// at `w` rad/s: its pixel width f (tan(az + ρ) − tan(az − ρ)) grows, its range does not.
    fn drift_track(cfg: DecisionConfig) -> DecisionStep {
        let (f, rho, w) = (600.0_f64, 0.01, 0.02);
        let mut d = Decider::new(cfg).unwrap();
        let mut last = None;
        for i in 0..300 {
            let s = i as f64 * 0.07;
            let az = 0.6 + w * s;
            let x = f * az.tan();
            let sx = f * ((az + rho).tan() - (az - rho).tan());
            last = Some(d.step(s, x, 0.0, sx, 2.0 * f * rho / az.cos()).unwrap());
        }
        last.unwrap()
    }

    #[test]
    fn perspective_size_rates_do_not_read_a_drift_as_closing() {
        let fixed = |sr| DecisionConfig {
            size_rates: sr,
            x_lim_rule: XLimRule::Fixed { x_lim: 1e6 },
            ..DecisionConfig::default()
        };
        // the image rates exceed S_LIM (a false C), the perspective-corrected ones stay ~0
        let img = drift_track(fixed(SizeRates::Image));
        assert_eq!(
            img.first_decision.map(|d| d.1),
            Some(DecisionState::Collision)
        );
        let per = drift_track(fixed(SizeRates::Perspective));
        assert_eq!(per.first_decision, None);
        let [ux, uy] = per.decision_size_rates.unwrap();
        assert!(ux.abs() < 0.02 && uy.abs() < 0.02, "{ux} {uy}");
        let r = img.rates.unwrap();
        assert_eq!(img.decision_size_rates.unwrap(), [r[2], r[3]]);
    }

    fn decider_with(size_rates: SizeRates) -> Decider {
        Decider::new(DecisionConfig {
            size_rates,
            ..DecisionConfig::default()
        })
        .unwrap()
    }

    #[test]
    fn min_size_rates_are_the_smaller_of_image_and_perspective() {
        // an inward drift (the perspective rates exceed the image rates) and an outward one (the reverse)
        for w in [-0.02, 0.02] {
            let run = |sr| {
                let (f, rho) = (600.0_f64, 0.01);
                let mut d = decider_with(sr);
                let mut last = None;
                for i in 0..60 {
                    let s = i as f64 * 0.07;
                    let az = 0.7 + w * s;
                    let sx = f * ((az + rho).tan() - (az - rho).tan()) * (1.0 + 0.02 * s);
                    last = Some(d.step(s, f * az.tan(), 40.0, sx, 3.0 + 0.1 * s).unwrap());
                }
                last.unwrap().decision_size_rates.unwrap()
            };
            let (img, per, min) = (
                run(SizeRates::Image),
                run(SizeRates::Perspective),
                run(SizeRates::Min),
            );
            assert!((img[0] - per[0]).abs() > 0.05, "{img:?} {per:?}");
            for k in 0..2 {
                assert_eq!(min[k], img[k].min(per[k]));
            }
        }
    }

    #[test]
    fn perspective_size_rates_keep_collision_courses() {
        // a fixed line of sight off the axis: the corrected rates equal the image rates
        for sr in [SizeRates::Image, SizeRates::Perspective, SizeRates::Min] {
            let mut d = decider_with(sr);
            let mut first = None;
            for i in 0..280 {
                let s = i as f64 * 0.07;
                let z = 63.0 * (20.0 - s);
                let st = d.step(s, 300.0, -120.0, 600.0 / z, 600.0 / z).unwrap();
                if let (Some(r), Some(u)) = (st.rates, st.decision_size_rates) {
                    assert!((u[0] - r[2]).abs() < 1e-6 * r[2].abs().max(1.0));
                    assert!((u[1] - r[3]).abs() < 1e-6 * r[3].abs().max(1.0));
                }
                first = st.first_decision;
            }
            assert_eq!(first.map(|d| d.1), Some(DecisionState::Collision));
        }
        assert_eq!(
            SizeRates::parse("perspective").unwrap().as_str(),
            "perspective"
        );
        assert_eq!(SizeRates::parse("min").unwrap().as_str(), "min");
        assert!(SizeRates::parse("plate").is_err());
    }

    #[test]
    fn run_names_the_sample() {
        let mut d = Decider::new(DecisionConfig::default()).unwrap();
        let e = d
            .run(&[0.0, 0.0], &[0.0; 2], &[0.0; 2], &[1.0; 2], &[1.0; 2])
            .unwrap_err();
        assert!(e.to_string().contains("sample 1"), "{e}");
        assert!(d.run(&[0.0], &[0.0; 2], &[0.0], &[1.0], &[1.0]).is_err());
    }

    #[test]
    fn bad_inputs_leave_state() {
        let mut d = Decider::new(DecisionConfig::default()).unwrap();
        d.step(0.0, 0.0, 0.0, 1.0, 1.0).unwrap();
        assert!(d.step(0.0, 0.0, 0.0, 1.0, 1.0).is_err());
        assert!(d.step(0.1, f64::NAN, 0.0, 1.0, 1.0).is_err());
        assert!(d.step(0.1, 0.0, 0.0, 0.0, 1.0).is_err());
        assert!(d.step(0.1, 0.0, 0.0, 1.0, -1.0).is_err());
        assert!(d.step(0.1, 0.0, 0.0, 1.0, 1.0).is_ok());
        let cfg = DecisionConfig {
            horizon: 2,
            ..DecisionConfig::default()
        };
        assert!(Decider::new(cfg).is_err());
        assert!(SizeRule::parse("some").is_err());
    }
}
