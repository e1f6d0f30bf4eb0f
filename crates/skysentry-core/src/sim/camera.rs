//! Fixed onboard pinhole camera (seed 001, Section II eq. (1) and Section IV bullets).
//!
//! Frames: NED earth frame → body frame by the own attitude (φ, θ, ψ) → camera frame with
//! X_C = y_b (right), Y_C = z_b (down), Z_C = x_b (forward, the optical axis), the camera at the
//! own centre of gravity. Pixel coordinates are relative to the principal point: x = f X/Z, y = f Y/Z
//! (eq. 1).
//!
//! Measurement of one sample:
//! * centroid (x, y): the projection of the intruder's reference point; with pixelization it is
//!   rounded to the nearest pixel centre;
//! * sizes (S_x, S_y): "maximum horizontal / vertical sizes of the vertex set in image plane"
//!   (Section IV); with pixelization, the extent rounded to whole pixels, at least 1 px (a visible
//!   target covers a pixel). (Counting the pixel columns spanned, ⌊max⌋ − ⌊min⌋ + 1, was tried and
//!   rejected: it flickers by one pixel as a sub-pixel target drifts across pixel borders, and every
//!   flicker is a size-rate spike above S_LIM);
//! * ego-motion compensation (Section IV: "compensated in (x, y) centroid position but was not
//!   compensated in intruder size"): the pixel ray (x, y, f) is rotated with the known attitude from
//!   the actual camera frame into the *reference* camera frame — level, looking along the own path
//!   course — and re-projected. With `compensate_size` the vertices' pixel rays are also rotated and
//!   the sizes taken in the reference frame (the paper's proposed fix, Section VI);
//! * `fixed_attitude` (Section VI diagnostic, "own craft orientation is fixed"): the camera frame is
//!   the reference frame whatever the aircraft does;
//! * field of view: unlimited by default (Section IV: "unlimited field of view"); optionally finite
//!   (full angles, the centroid must lie inside). A point behind the camera (Z ≤ 0) is never seen.

use super::aircraft::{Mat3, mat_t_vec, mat_vec, rot_body_to_ned};
use super::sizemeasure::{SizeMeasure, max_feret_diameter};
use crate::error::{CoreError, CoreResult};

/// What is rounded to whole pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pixelization {
    /// Nothing (ideal sub-pixel measurement).
    None,
    /// The centroid only (sizes sub-pixel, e.g. from intensity-weighted blob extents).
    Centroid,
    /// Centroid and sizes (the sizes' 1-px steps are size-rate spikes: see docs/simulator.md).
    Full,
}

/// Camera options.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Focal length f [px] (600: derived in the decision module from S_LIM0 = 0.51, Section V).
    pub focal_px: f64,
    /// Sampling interval Δt [s] (0.07, Section IV).
    pub dt: f64,
    /// Pixelization (Section IV: "pixelization errors in IIC and IIS").
    pub pixelization: Pixelization,
    /// Also compensate the sizes for ego motion (Section VI proposed fix).
    pub compensate_size: bool,
    /// Camera fixed to the reference attitude (Section VI diagnostic).
    pub fixed_attitude: bool,
    /// Full horizontal field of view [deg]; `None` = unlimited (paper).
    pub fov_h_deg: Option<f64>,
    /// Full vertical field of view [deg]; `None` = unlimited.
    pub fov_v_deg: Option<f64>,
    /// Image size measure ([`SizeMeasure`]: the paper's bounding box, or the largest extent).
    pub size_measure: SizeMeasure,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            focal_px: 600.0,
            dt: 0.07,
            pixelization: Pixelization::Centroid,
            compensate_size: false,
            fixed_attitude: false,
            fov_h_deg: None,
            fov_v_deg: None,
            size_measure: SizeMeasure::BoundingBox,
        }
    }
}

impl CameraConfig {
    /// Validate (positive finite focal length and Δt, FOV in (0, 180)).
    pub fn validate(&self) -> CoreResult<()> {
        if !(self.focal_px.is_finite() && self.focal_px > 0.0) {
            return Err(CoreError::value(
                "camera.focal_px",
                format!("must be positive and finite, got {}", self.focal_px),
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(CoreError::value(
                "camera.dt",
                format!("must be positive and finite, got {}", self.dt),
            ));
        }
        for (name, v) in [
            ("camera.fov_h_deg", self.fov_h_deg),
            ("camera.fov_v_deg", self.fov_v_deg),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0 && v < 180.0)
            {
                return Err(CoreError::value(
                    name,
                    format!("must be inside (0, 180), got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Rotation NED → camera for attitude (φ, θ, ψ): rows are the camera axes X_C = y_b, Y_C = z_b,
/// Z_C = x_b expressed in NED.
pub fn ned_to_camera(phi: f64, theta: f64, psi: f64) -> Mat3 {
    let r = rot_body_to_ned(phi, theta, psi); // columns = body axes in NED
    let col = |j: usize| [r[0][j], r[1][j], r[2][j]];
    [col(1), col(2), col(0)]
}

/// Reference camera (level, looking along `course`): NED → reference camera.
pub fn ned_to_reference(course: f64) -> Mat3 {
    ned_to_camera(0.0, 0.0, course)
}

/// Pinhole projection eq. (1) of a camera-frame point; `None` if Z ≤ 0.
pub fn project(f: f64, q: &[f64; 3]) -> Option<(f64, f64)> {
    if q[2] <= 0.0 {
        None
    } else {
        Some((f * q[0] / q[2], f * q[1] / q[2]))
    }
}

/// One camera measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Ego-motion compensated centroid (reference frame) [px].
    pub x: f64,
    pub y: f64,
    /// Sizes [px] (uncompensated unless `compensate_size`).
    pub sx: f64,
    pub sy: f64,
    /// Raw centroid in the actual camera [px] (after pixelization, before compensation).
    pub raw_x: f64,
    pub raw_y: f64,
}

/// The camera model.
#[derive(Debug, Clone)]
pub struct Camera {
    pub cfg: CameraConfig,
    /// NED → reference camera.
    pub reference: Mat3,
}

impl Camera {
    /// Camera with reference course `course` [rad].
    pub fn new(cfg: CameraConfig, course: f64) -> CoreResult<Self> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            reference: ned_to_reference(course),
        })
    }

    /// NED → actual camera for the own attitude.
    pub fn actual(&self, phi: f64, theta: f64, psi: f64) -> Mat3 {
        if self.cfg.fixed_attitude {
            self.reference
        } else {
            ned_to_camera(phi, theta, psi)
        }
    }

    fn quantize(&self, v: f64) -> f64 {
        if self.cfg.pixelization == Pixelization::None {
            v
        } else {
            v.round()
        }
    }

    fn in_fov(&self, q: &[f64; 3]) -> bool {
        if q[2] <= 0.0 {
            return false;
        }
        if let Some(h) = self.cfg.fov_h_deg
            && q[0].atan2(q[2]).abs() > (h / 2.0).to_radians()
        {
            return false;
        }
        if let Some(v) = self.cfg.fov_v_deg
            && q[1].atan2(q[2]).abs() > (v / 2.0).to_radians()
        {
            return false;
        }
        true
    }

    /// Rotate an actual-camera pixel ray into the reference frame and project it there.
    pub fn compensate(&self, actual: &Mat3, x: f64, y: f64) -> Option<(f64, f64)> {
        let ray_c = [x, y, self.cfg.focal_px];
        let ned = mat_t_vec(actual, &ray_c);
        let q = mat_vec(&self.reference, &ned);
        project(self.cfg.focal_px, &q)
    }

    /// Ideal measurement of an intruder whose reference point is at `centre` with vertex offsets
    /// `vertices` (NED), seen from `own_pos` with attitude (φ, θ, ψ). `None` when not visible.
    pub fn measure(
        &self,
        own_pos: &[f64; 3],
        phi: f64,
        theta: f64,
        psi: f64,
        centre: &[f64; 3],
        vertices: &[[f64; 3]],
    ) -> Option<Measurement> {
        let f = self.cfg.focal_px;
        let r = self.actual(phi, theta, psi);
        let rel: [f64; 3] = std::array::from_fn(|i| centre[i] - own_pos[i]);
        let qc = mat_vec(&r, &rel);
        if !self.in_fov(&qc) {
            return None;
        }
        let (cx, cy) = project(f, &qc)?;
        let (raw_x, raw_y) = (self.quantize(cx), self.quantize(cy));
        let (x, y) = self.compensate(&r, raw_x, raw_y)?;
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let feret = self.cfg.size_measure == SizeMeasure::Feret;
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(if feret { vertices.len() } else { 0 });
        for v in vertices {
            let p: [f64; 3] = std::array::from_fn(|i| centre[i] + v[i] - own_pos[i]);
            let q = mat_vec(&r, &p);
            let (mut px, mut py) = project(f, &q)?;
            if self.cfg.compensate_size {
                if self.cfg.pixelization == Pixelization::Full {
                    px = px.round();
                    py = py.round();
                }
                let (ax, ay) = self.compensate(&r, px, py)?;
                px = ax;
                py = ay;
            }
            if feret {
                pts.push((px, py));
            }
            xmin = xmin.min(px);
            xmax = xmax.max(px);
            ymin = ymin.min(py);
            ymax = ymax.max(py);
        }
        if feret {
            let d = max_feret_diameter(&pts);
            (xmin, xmax, ymin, ymax) = (0.0, d, 0.0, d);
        }
        let (sx, sy) = if self.cfg.pixelization == Pixelization::Full {
            // pixelized extent: whole pixels, a visible target covers at least one
            (
                (xmax - xmin).round().max(1.0),
                (ymax - ymin).round().max(1.0),
            )
        } else {
            (xmax - xmin, ymax - ymin)
        };
        if !(sx > 0.0 && sy > 0.0 && x.is_finite() && y.is_finite()) {
            return None;
        }
        Some(Measurement {
            x,
            y,
            sx,
            sy,
            raw_x,
            raw_y,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn cam(pixelize: bool) -> Camera {
        Camera::new(
            CameraConfig {
                pixelization: if pixelize {
                    Pixelization::Full
                } else {
                    Pixelization::None
                },
                ..CameraConfig::default()
            },
            0.0,
        )
        .unwrap()
    }

    #[test]
    fn hand_worked_projection() {
        // own at origin heading north, level; point 100 m north, 10 m east, 5 m down
        let c = cam(false);
        let m = c
            .measure(
                &[0.0; 3],
                0.0,
                0.0,
                0.0,
                &[100.0, 10.0, 5.0],
                &[[0.0, -1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -0.5]],
            )
            .unwrap();
        assert!((m.x - 60.0).abs() < 1e-9); // 600 * 10/100
        assert!((m.y - 30.0).abs() < 1e-9); // 600 * 5/100
        assert!((m.sx - 12.0).abs() < 1e-9); // 600 * 2/100
        assert!((m.sy - 3.0).abs() < 1e-9); // 600 * 0.5/100
    }

    #[test]
    fn compensation_removes_attitude() {
        // rolled and pitched aircraft: compensated centroid equals the level projection
        let c = cam(false);
        let centre = [200.0, -30.0, 12.0];
        let vs = [[0.0, 1.0, 0.0], [0.0, -1.0, 0.5]];
        let level = c.measure(&[0.0; 3], 0.0, 0.0, 0.0, &centre, &vs).unwrap();
        let tilted = c.measure(&[0.0; 3], 0.3, 0.1, -0.05, &centre, &vs).unwrap();
        assert!((level.x - tilted.x).abs() < 1e-9 && (level.y - tilted.y).abs() < 1e-9);
        assert!((tilted.raw_x - level.raw_x).abs() > 1.0);
        // behind the camera: not visible
        assert!(
            c.measure(&[0.0; 3], 0.0, 0.0, 0.0, &[-10.0, 0.0, 0.0], &vs)
                .is_none()
        );
    }

    #[test]
    fn pixelization_and_fov() {
        let c = cam(true);
        let m = c
            .measure(
                &[0.0; 3],
                0.0,
                0.0,
                0.0,
                &[1000.0, 1.0, 0.0],
                &[[0.0, -0.1, 0.0], [0.0, 0.1, 0.0]],
            )
            .unwrap();
        assert_eq!(m.raw_x, 1.0); // 0.6 px rounds to 1
        assert_eq!(m.sx, 1.0); // 0.12 px extent: at least one pixel
        let c2 = Camera::new(
            CameraConfig {
                fov_h_deg: Some(20.0),
                ..CameraConfig::default()
            },
            0.0,
        )
        .unwrap();
        let vs = [[0.0, 1.0, 0.0], [0.0, -1.0, 0.5]];
        assert!(
            c2.measure(&[0.0; 3], 0.0, 0.0, 0.0, &[100.0, 30.0, 0.0], &vs)
                .is_none()
        );
        assert!(
            c2.measure(&[0.0; 3], 0.0, 0.0, 0.0, &[100.0, 10.0, 0.0], &vs)
                .is_some()
        );
        let bad = CameraConfig {
            focal_px: -1.0,
            ..CameraConfig::default()
        };
        assert!(Camera::new(bad, 0.0).is_err());
    }
}
