//! Intruder: a 3-D vertex set scaled to size R, flying a straight line at constant velocity
//! (seed 001, Section IV: "A 3D vertex set is applied to model the intruder (see Fig. 4) which is
//! scalable to different sizes"; "The intruder motion is simulated without orientation and velocity
//! changes").
//!
//! The base vertex set has wingspan b = 1.2 m and fuselage length L = 1.2 m, so its characteristic
//! size (b + L)/2 (Section III: "an average size ((b + L)/2) can well characterize the A/Cs") equals
//! R_0 = 1.2 m; it is scaled by scl = R / R_0. Fig. 4's exact vertices are not printed: ours is a
//! conventional high-wing aircraft outline (nose, tail, wing tips and roots, tailplane tips, fin top),
//! oriented with its nose along the velocity, wings level.
//!
//! The `Rectangle` shape is the paper's diagnostic (Section VI, observation 2): an R × R square in the
//! plane parallel to the image plane of the reference camera (normal to the own path), i.e. the
//! geometry under which eq. (1)–(2) hold exactly.

use crate::error::{CoreError, CoreResult};

/// Reference size R_0 of the base vertex set [m] (Section IV).
pub const R0: f64 = 1.2;

/// Base vertices (R = R_0) in intruder body axes (forward, right, down) [m].
pub const BASE_VERTICES: [[f64; 3]; 12] = [
    [0.60, 0.0, 0.0],     // nose
    [-0.60, 0.0, 0.0],    // tail cone
    [0.10, -0.60, -0.05], // left wing tip
    [0.10, 0.60, -0.05],  // right wing tip
    [0.20, 0.0, -0.08],   // wing root leading edge
    [-0.02, 0.0, -0.08],  // wing root trailing edge
    [-0.50, -0.20, 0.0],  // left tailplane tip
    [-0.50, 0.20, 0.0],   // right tailplane tip
    [-0.55, 0.0, -0.25],  // fin top
    [-0.45, 0.0, -0.02],  // fin root
    [0.30, 0.0, 0.08],    // belly
    [0.0, 0.0, 0.0],      // reference point (centroid)
];

/// Intruder shape option.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntruderShape {
    /// The scaled 3-D vertex set (paper, Fig. 4).
    Aircraft,
    /// R × R square parallel to the reference image plane (Section VI diagnostic).
    Rectangle,
}

/// A constant-velocity intruder.
#[derive(Debug, Clone)]
pub struct Intruder {
    /// Position at time 0 [m, NED].
    pub p0: [f64; 3],
    /// Velocity [m/s, NED].
    pub vel: [f64; 3],
    /// Size R [m].
    pub size: f64,
    /// Vertices relative to the intruder's reference point, NED axes [m].
    pub vertices: Vec<[f64; 3]>,
}

impl Intruder {
    /// Build an intruder of size `size` with `shape`; `path_course` is the own path course (the
    /// rectangle lies normal to it).
    pub fn new(
        p0: [f64; 3],
        vel: [f64; 3],
        size: f64,
        shape: IntruderShape,
        path_course: f64,
    ) -> CoreResult<Self> {
        if !(size.is_finite() && size > 0.0) {
            return Err(CoreError::value(
                "intruder_size",
                format!("must be positive and finite, got {size}"),
            ));
        }
        let speed = (vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2]).sqrt();
        if !(speed.is_finite() && speed > 0.0) {
            return Err(CoreError::value(
                "intruder_speed",
                format!("must be positive and finite, got {speed}"),
            ));
        }
        if p0.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::value("intruder_position", "must be finite"));
        }
        let scl = size / R0;
        let vertices = match shape {
            IntruderShape::Aircraft => {
                let psi = vel[1].atan2(vel[0]);
                let gamma = (-vel[2] / speed).clamp(-1.0, 1.0).asin();
                // body (fwd, right, down) -> NED for heading psi, pitch gamma, roll 0
                let r = super::aircraft::rot_body_to_ned(0.0, gamma, psi);
                BASE_VERTICES
                    .iter()
                    .map(|v| {
                        let b = [v[0] * scl, v[1] * scl, v[2] * scl];
                        super::aircraft::mat_vec(&r, &b)
                    })
                    .collect()
            }
            IntruderShape::Rectangle => {
                let h = size / 2.0;
                // right = (-sin chi, cos chi, 0), down = (0, 0, 1)
                let (s, c) = path_course.sin_cos();
                [[-h, -h], [h, -h], [h, h], [-h, h], [0.0, 0.0]]
                    .iter()
                    .map(|[a, d]| [-s * a, c * a, *d])
                    .collect()
            }
        };
        Ok(Self {
            p0,
            vel,
            size,
            vertices,
        })
    }

    /// Reference-point position at time t.
    pub fn position(&self, t: f64) -> [f64; 3] {
        [
            self.p0[0] + self.vel[0] * t,
            self.p0[1] + self.vel[1] * t,
            self.p0[2] + self.vel[2] * t,
        ]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn characteristic_size_is_r0() {
        let xs: Vec<f64> = BASE_VERTICES.iter().map(|v| v[0]).collect();
        let ys: Vec<f64> = BASE_VERTICES.iter().map(|v| v[1]).collect();
        let span = ys.iter().cloned().fold(f64::MIN, f64::max)
            - ys.iter().cloned().fold(f64::MAX, f64::min);
        let len = xs.iter().cloned().fold(f64::MIN, f64::max)
            - xs.iter().cloned().fold(f64::MAX, f64::min);
        assert!(((span + len) / 2.0 - R0).abs() < 1e-12);
    }

    #[test]
    fn scaled_and_rejects_bad() {
        let i = Intruder::new(
            [0.0; 3],
            [-10.0, 0.0, 0.0],
            12.0,
            IntruderShape::Aircraft,
            0.0,
        )
        .unwrap();
        // nose points along the velocity (south), 10x scale
        assert!((i.vertices[0][0] + 6.0).abs() < 1e-9);
        assert!(Intruder::new([0.0; 3], [0.0; 3], 1.0, IntruderShape::Aircraft, 0.0).is_err());
        assert!(
            Intruder::new(
                [0.0; 3],
                [1.0, 0.0, 0.0],
                -1.0,
                IntruderShape::Aircraft,
                0.0
            )
            .is_err()
        );
        assert!(
            Intruder::new(
                [0.0; 3],
                [1.0, 0.0, 0.0],
                f64::NAN,
                IntruderShape::Aircraft,
                0.0
            )
            .is_err()
        );
    }
}
