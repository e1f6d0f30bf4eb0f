//! Avoidance manoeuvre of seed 001, Section V: "In case of collision detection the own craft turns
//! towards intruder until it is at +80° or −80° in horizontal field of view. Then it tracks the
//! intruder with this ±80°. If own flight direction is again towards the original path the controller
//! switches to track the path again."
//!
//! Interpretation (documented in docs/simulator.md): "turn towards the intruder" ([5]'s strategy,
//! passing behind a non-cooperative intruder) means turning to the side where the intruder is seen
//! (right if its bearing b ≥ 0, a head-on b = 0 turns right as the rules of the air say). Turning
//! towards it swings its bearing to the other side, so the turn ends when the bearing reaches
//! −d · 80° (d = +1 right, −1 left) — for a head-on intruder this is the ≈ 90° turn of Fig. 7. The
//! course command that puts the intruder at that bearing is χ_c = λ + d · 80°, with λ the azimuth of
//! the line of sight; holding the command with the updated λ "tracks the intruder with ±80°". The
//! return to path follows when the course points back to the path (lateral motion towards it, course
//! within ±90° of the path course) once the turn has completed.
//!
//! The line of sight comes from the camera measurement (its raw pixel ray rotated to NED with the
//! known attitude); when the intruder is not visible the last course command is held.
//!
//! Profiles: `paper` is the manoeuvre above, unchanged. `checked` flies the same manoeuvre (the
//! same ±80° tracking and return to path) but first checks the turn direction against what the
//! image parameters predict ([`super::predict`]): it turns the other way when the mirror turn is
//! predicted to keep the intruder farther away, and does not turn when flying straight on is
//! predicted to be safer than either turn. `safe` flies the paper's turn and reverses it once,
//! when a check during the turn predicts that the reversal keeps the intruder farther away
//! ([`super::selfcheck`], [`Avoidance::reverse`]).

use super::autopilot::{heading_towards_path, wrap_pi};
use crate::error::{CoreError, CoreResult};

/// Avoidance profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Section V: turn towards the side where the intruder is seen.
    Paper,
    /// The paper's manoeuvre with the direction (or no turn) checked against the predicted miss.
    Checked,
    /// The paper's manoeuvre, turning away from the side the intruder's bearing drifts to (the sign
    /// of the compensated image rate ẋ; on a collision course the paper's side rule, right head-on):
    /// [`crate::sim::equipped::turn_direction`].
    BearingRate,
    /// The turn [`Profile::Checked`] chooses at the decision (never no turn), checked 2 s and 3 s
    /// after the decision against its mirror once the turn's own-motion parallax has made the range
    /// observable, and reversed when the reversal is predicted to keep the intruder farther away
    /// ([`crate::sim::selfcheck`]). The default: 0 induced NMACs on Table I (docs/campaign-table1.md).
    #[default]
    Safe,
}

/// Avoidance options.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AvoidanceConfig {
    /// Execute the manoeuvre on a C decision.
    pub enabled: bool,
    /// Manoeuvre profile ("paper", "checked", "bearing_rate" or "safe").
    pub profile: Profile,
    /// Bearing at which the intruder is held [deg] (80, Section V).
    pub hold_bearing_deg: f64,
    /// The turn counts as complete within this bearing tolerance [deg].
    pub tolerance_deg: f64,
}

impl Default for AvoidanceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            profile: Profile::Safe,
            hold_bearing_deg: 80.0,
            tolerance_deg: 2.0,
        }
    }
}

impl AvoidanceConfig {
    /// Validate.
    pub fn validate(&self) -> CoreResult<()> {
        if !(self.hold_bearing_deg.is_finite()
            && self.hold_bearing_deg > 0.0
            && self.hold_bearing_deg < 180.0)
        {
            return Err(CoreError::value(
                "avoidance.hold_bearing_deg",
                format!("must be inside (0, 180), got {}", self.hold_bearing_deg),
            ));
        }
        if !(self.tolerance_deg.is_finite() && self.tolerance_deg > 0.0) {
            return Err(CoreError::value(
                "avoidance.tolerance_deg",
                format!("must be positive, got {}", self.tolerance_deg),
            ));
        }
        Ok(())
    }
}

/// Guidance mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Following the waypoint path (before a C decision, and after the return).
    Path,
    /// Turning towards the intruder.
    Turn,
    /// Holding the intruder at ±80°.
    Hold,
    /// Back on the path after an avoidance.
    Returned,
}

impl Mode {
    /// Integer code for trajectories (0 path, 1 turn, 2 hold, 3 returned).
    pub fn code(&self) -> u8 {
        match self {
            Self::Path => 0,
            Self::Turn => 1,
            Self::Hold => 2,
            Self::Returned => 3,
        }
    }
}

/// Avoidance state machine.
#[derive(Debug, Clone)]
pub struct Avoidance {
    pub cfg: AvoidanceConfig,
    pub mode: Mode,
    /// Turn direction d (+1 right, −1 left).
    pub direction: f64,
    /// Current course command [rad] while avoiding.
    pub course_cmd: f64,
    pub started_at: Option<f64>,
    pub hold_at: Option<f64>,
    pub returned_at: Option<f64>,
}

impl Avoidance {
    /// Idle state machine.
    pub fn new(cfg: AvoidanceConfig) -> CoreResult<Self> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            mode: Mode::Path,
            direction: 1.0,
            course_cmd: 0.0,
            started_at: None,
            hold_at: None,
            returned_at: None,
        })
    }

    /// True while the avoidance guidance overrides the path.
    pub fn active(&self) -> bool {
        matches!(self.mode, Mode::Turn | Mode::Hold)
    }

    /// The paper's turn direction for line-of-sight azimuth `los` and own heading `psi`: towards the
    /// side where the intruder is seen (+1 right for a bearing ≥ 0, −1 left).
    pub fn paper_direction(los: f64, psi: f64) -> f64 {
        if wrap_pi(los - psi) >= 0.0 { 1.0 } else { -1.0 }
    }

    /// Start on a C decision at time `t` with line-of-sight azimuth `los` and own heading `psi`.
    pub fn start(&mut self, t: f64, los: f64, psi: f64) {
        self.start_with_direction(t, los, Self::paper_direction(los, psi));
    }

    /// Start turning in direction `d` (+1 right, −1 left) at time `t`, line-of-sight azimuth `los`.
    pub fn start_with_direction(&mut self, t: f64, los: f64, d: f64) {
        if !self.cfg.enabled || self.started_at.is_some() {
            return;
        }
        self.direction = if d >= 0.0 { 1.0 } else { -1.0 };
        self.course_cmd = wrap_pi(los + self.direction * self.cfg.hold_bearing_deg.to_radians());
        self.mode = Mode::Turn;
        self.started_at = Some(t);
    }

    /// Reverse the turn direction of an active avoidance (the `safe` profile's correction): the turn
    /// restarts towards the other side, with the same ±hold tracking and return to path.
    pub fn reverse(&mut self, los: f64) {
        if !self.active() {
            return;
        }
        self.direction = -self.direction;
        self.course_cmd = wrap_pi(los + self.direction * self.cfg.hold_bearing_deg.to_radians());
        self.mode = Mode::Turn;
        self.hold_at = None;
    }

    /// Update at a camera sample: `los` (None when not visible), own heading `psi`, course `chi`,
    /// path course `chi_q`, cross-track error `e_py`.
    pub fn update(&mut self, t: f64, los: Option<f64>, psi: f64, chi: f64, chi_q: f64, e_py: f64) {
        if !self.active() {
            return;
        }
        let hold = self.cfg.hold_bearing_deg.to_radians();
        if let Some(l) = los {
            self.course_cmd = wrap_pi(l + self.direction * hold);
            if self.mode == Mode::Turn {
                let bearing = wrap_pi(l - psi);
                if (bearing + self.direction * hold).abs() < self.cfg.tolerance_deg.to_radians() {
                    self.mode = Mode::Hold;
                    self.hold_at = Some(t);
                }
            }
        }
        if self.mode == Mode::Hold && e_py.abs() > 1.0 && heading_towards_path(chi, chi_q, e_py) {
            self.mode = Mode::Returned;
            self.returned_at = Some(t);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn head_on_turns_right_by_80_plus() {
        let mut a = Avoidance::new(AvoidanceConfig::default()).unwrap();
        a.start(1.0, 0.01, 0.0);
        assert_eq!(a.direction, 1.0);
        assert!((a.course_cmd - (0.01 + 80f64.to_radians())).abs() < 1e-12);
        let mut b = Avoidance::new(AvoidanceConfig::default()).unwrap();
        b.start(1.0, -0.2, 0.0);
        assert_eq!(b.direction, -1.0);
        // reached: intruder now at +80 deg relative to heading
        b.update(2.0, Some(-0.2), -0.2 - 80f64.to_radians(), 0.0, 0.0, 0.0);
        assert_eq!(b.mode, Mode::Hold);
        assert!(
            AvoidanceConfig {
                hold_bearing_deg: 0.0,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
    }
}
