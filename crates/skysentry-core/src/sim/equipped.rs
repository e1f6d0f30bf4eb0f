//! Two equipped aircraft (seed 001's second future-work item): the intruder runs skysentry's decision
//! and avoidance too.
//!
//! The intruder keeps its constant-speed straight line until its own decision says C; it sees the own
//! craft with an ideal level camera of the same configuration (reference = its initial course) — the
//! own craft as the Fig. 4 vertex set of size [`OWN_SIZE`] oriented along its velocity — and runs the
//! same [`Decider`]. Its manoeuvre is the paper's (line of sight ± 80° tracking, then return to its
//! line), flown kinematically: constant speed and climb rate, course rate limited to g tan φ / V with
//! φ = [`INTRUDER_BANK_DEG`] and a 1 s first-order response; after the return it follows its original
//! line with the straight-line guidance of Beard & McLain 10.2 (χ∞ = 60°, k = 0.01 /m).
//!
//! **Right-of-way rule** ([`turn_direction`]): each aircraft turns so that the line of sight keeps
//! rotating the way it already rotates — it turns *away from the side the other is drifting to*, i.e.
//! left when the other's bearing drifts right (compensated image rate ẋ > 0) and right when it drifts
//! left. Within ±[`BEARING_RATE_DEADBAND`] px/s (a collision course) it turns right when the other is
//! within ±[`HEAD_ON_DEG`] of its nose, as ICAO Annex 2, 3.2.2 prescribes for aircraft approaching
//! head-on (both see each other there, so both turn right), and otherwise flies the paper's turn
//! towards the side the other is seen on (passing behind a crossing intruder). The inertial rotation rate of the line
//! of sight is the same seen from either aircraft, and each of the two turns adds to it with the same
//! sign, so the two manoeuvres never work against each other (each passes behind the other; head-on,
//! both right turns open the geometry from both ends). The compensated centroid is in a fixed NED
//! reference frame, so ẋ is the inertial line-of-sight rate times f even while the aircraft turns.
//!
//! Tried first and rejected on Table I (docs/campaign-table1.md): both always turn right (the later
//! right turn converged with the earlier one in β = ±50–75° crossings: 127 new NMACs against
//! single-equipped); the ICAO crossing rule with the own UAV standing on when the intruder is on its
//! left (it leaves the avoidance to a 250 m/s transport turning at 1.2°/s: 284 new NMACs); the paper's
//! rule for the own UAV with both turning right only head-on (each aircraft judges "head-on" from its
//! own bearing, and they disagree in fast crossings: 34 new NMACs).

use super::aircraft::mat_t_vec;
use super::autopilot::wrap_pi;
use super::avoidance::{Avoidance, AvoidanceConfig, Mode};
use super::camera::{Camera, CameraConfig};
use super::intruder::{Intruder, IntruderShape};
use crate::decide::{Decider, DecisionConfig, DecisionState};
use crate::error::CoreResult;

/// Characteristic size (b + L)/2 of the own Aerosonde as the intruder's camera sees it [m]
/// (wingspan 2.9 m, length ≈ 1.7 m).
pub const OWN_SIZE: f64 = 2.3;
/// Dead band of the bearing-rate sign of [`turn_direction`] [px/s].
pub const BEARING_RATE_DEADBAND: f64 = 0.5;

/// Half-width of the head-on cone of the tie rule [deg].
pub const HEAD_ON_DEG: f64 = 15.0;

/// The right-of-way rule: turn direction (+1 right, −1 left) from the compensated horizontal image
/// rate `dx` [px/s] of the other aircraft and its bearing `bearing` [rad] at the C decision. Outside
/// the dead band: away from the drift (−sign dx). Inside it (a collision course): right when the
/// other is within ±[`HEAD_ON_DEG`] of the nose, else the paper's turn towards the side it is seen on.
pub fn turn_direction(dx: f64, bearing: f64) -> f64 {
    let b = wrap_pi(bearing);
    if dx > BEARING_RATE_DEADBAND {
        -1.0
    } else if dx < -BEARING_RATE_DEADBAND || b.abs() <= HEAD_ON_DEG.to_radians() || b >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// Bank limit of the intruder's kinematic turn [deg].
pub const INTRUDER_BANK_DEG: f64 = 30.0;
const G: f64 = 9.81;

/// The intruder's own sensing, decision and avoidance state.
#[derive(Debug, Clone)]
pub struct EquippedIntruder {
    camera: Camera,
    decider: Decider,
    pub avoid: Avoidance,
    course0: f64,
    chi: f64,
    vh: f64,
    vd: f64,
    vel0: [f64; 3],
    /// Deviation of the position from the original straight line [m, NED].
    pub dev: [f64; 3],
    /// First decision (time, state).
    pub first: Option<(f64, DecisionState)>,
}

impl EquippedIntruder {
    /// Set up for an intruder with initial velocity `vel0`.
    pub fn new(
        camera: CameraConfig,
        decision: DecisionConfig,
        avoidance: AvoidanceConfig,
        vel0: [f64; 3],
    ) -> CoreResult<Self> {
        let course0 = vel0[1].atan2(vel0[0]);
        Ok(Self {
            camera: Camera::new(camera, course0)?,
            decider: Decider::new(decision)?,
            avoid: Avoidance::new(avoidance)?,
            course0,
            chi: course0,
            vh: vel0[0].hypot(vel0[1]),
            vd: vel0[2],
            vel0,
            dev: [0.0; 3],
            first: None,
        })
    }

    /// Current velocity (NED).
    pub fn velocity(&self) -> [f64; 3] {
        [self.vh * self.chi.cos(), self.vh * self.chi.sin(), self.vd]
    }

    fn cross_track(&self) -> f64 {
        -self.course0.sin() * self.dev[0] + self.course0.cos() * self.dev[1]
    }

    /// Advance the kinematics by `dt` (the deviation from the straight line stays exactly zero until
    /// the intruder manoeuvres).
    pub fn step(&mut self, dt: f64) {
        let cmd = match self.avoid.mode {
            Mode::Path => return,
            Mode::Turn | Mode::Hold => self.avoid.course_cmd,
            Mode::Returned => {
                let e = self.cross_track();
                self.course0 - 60f64.to_radians() * 2.0 / std::f64::consts::PI * (0.01 * e).atan()
            }
        };
        let omega = G * INTRUDER_BANK_DEG.to_radians().tan() / self.vh.max(1.0);
        let rate = wrap_pi(cmd - self.chi).clamp(-omega, omega);
        self.chi = wrap_pi(self.chi + rate * dt);
        let v = self.velocity();
        let v0 = self.vel0;
        for ((d, vi), v0i) in self.dev.iter_mut().zip(v).zip(v0) {
            *d += (vi - v0i) * dt;
        }
    }

    /// The intruder's camera sample at time `t`: it sees the own craft at `own_pos` flying `own_vel`
    /// from its position `pos`; decides, and on a first C starts its right turn.
    pub fn sense(
        &mut self,
        t: f64,
        pos: &[f64; 3],
        own_pos: &[f64; 3],
        own_vel: &[f64; 3],
    ) -> CoreResult<()> {
        let own = Intruder::new(*own_pos, *own_vel, OWN_SIZE, IntruderShape::Aircraft, 0.0)?;
        let m = self
            .camera
            .measure(pos, 0.0, 0.0, self.chi, own_pos, &own.vertices);
        let mut los = None;
        if let Some(m) = m {
            let ds = self.decider.step(t, m.x, m.y, m.sx, m.sy)?;
            let ray = mat_t_vec(
                &self.camera.reference,
                &[m.x, m.y, self.camera.cfg.focal_px],
            );
            let l = ray[1].atan2(ray[0]);
            los = Some(l);
            if self.first.is_none()
                && let Some(fd) = ds.first_decision
            {
                self.first = Some(fd);
                if fd.1 == DecisionState::Collision
                    && let Some(r) = ds.rates
                {
                    self.avoid
                        .start_with_direction(t, l, turn_direction(r[0], l - self.chi));
                }
            }
        }
        let e = self.cross_track();
        self.avoid
            .update(t, los, self.chi, self.chi, self.course0, e);
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::sim::run::DecisionParams;

    #[test]
    fn straight_until_it_decides_then_rate_limited_right_turn() {
        let dec = DecisionParams::default().to_config(600.0).unwrap();
        let mut e = EquippedIntruder::new(
            CameraConfig::default(),
            dec,
            AvoidanceConfig::default(),
            [-50.0, 0.0, 0.0],
        )
        .unwrap();
        for _ in 0..100 {
            e.step(0.01);
        }
        assert_eq!(e.dev, [0.0; 3]);
        // the own craft dead ahead (line of sight along the course): a right turn to put it at -80 deg,
        // rate limited to g tan(30 deg) / 50 m/s
        let chi0 = e.chi;
        e.avoid.start_with_direction(0.0, chi0, 1.0);
        e.step(1.0);
        let omega = G * 30f64.to_radians().tan() / 50.0;
        assert!(
            (wrap_pi(e.chi - chi0) - omega).abs() < 1e-12,
            "{}",
            e.chi - chi0
        );
        assert!(e.dev.iter().any(|d| d.abs() > 0.0));
    }

    #[test]
    fn direction_from_bearing_rate() {
        let deg = |d: f64| d.to_radians();
        assert_eq!(turn_direction(0.0, deg(-10.0)), 1.0); // head-on collision course: right
        assert_eq!(turn_direction(0.4, deg(5.0)), 1.0);
        assert_eq!(turn_direction(0.0, deg(-60.0)), -1.0); // collision course from the left: the paper's
        assert_eq!(turn_direction(0.0, deg(60.0)), 1.0); // turn towards the side it is seen on
        assert_eq!(turn_direction(-3.0, deg(-60.0)), 1.0); // drifting left: turn right (pass behind)
        assert_eq!(turn_direction(3.0, deg(60.0)), -1.0); // drifting right: turn left (pass behind)
    }
}
