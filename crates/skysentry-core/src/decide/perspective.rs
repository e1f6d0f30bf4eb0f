//! Perspective-corrected size rates (issue 13, item 3; the paper's "make the related formulae more
//! accurate", Section VIII).
//!
//! Eq. (1) models the intruder as a plate facing the camera axis, `S = f R / Z`; a 3-D body is
//! better described by its *angular* extent, which its range sets on any course. Away from the image
//! centre the pinhole stretches an angular extent into more pixels: a pixel step in `x` turns the ray
//! through `(x, y, f)` by `√(y² + f²) / n²` and a step in `y` by `√(x² + f²) / n²`, with
//! `n² = x² + y² + f²`. So the angular extents are
//!
//! ```text
//! A_x = S_x √(y² + f²) / n²,        A_y = S_y √(x² + f²) / n²
//! ```
//!
//! and an intruder that only drifts towards the edge of the image grows in pixels while its angular
//! extent does not — a growth the paper's size rule reads as closing. [`perspective_size_rates`]
//! returns `S · d ln A / dt`: the size rate the intruder would show if it stayed at its present
//! image position, in pixels, so the paper's `S_LIM` applies unchanged. On the image centre and
//! whenever the line of sight is fixed (`ẋ = ẏ = 0`, a collision course after ego-motion
//! compensation) it equals the image rate, so the guarantees of the threshold selection for
//! collision courses carry over.

use crate::error::{CoreResult, ensure_finite};

/// Perspective-corrected size rates `[S_x d ln A_x/dt, S_y d ln A_y/dt]` \[px/s\] from the
/// centroid `(x, y)` [px from the principal point, ego-motion compensated], its rates `(ẋ, ẏ)`,
/// the image sizes `(S_x, S_y)` and their rates, at focal length `f` \[px\]:
///
/// ```text
/// c_x = y ẏ / (y² + f²) − 2 (x ẋ + y ẏ) / n²,   c_y = x ẋ / (x² + f²) − 2 (x ẋ + y ẏ) / n²
/// Ṡ_x⊥ = Ṡ_x + S_x c_x,                         Ṡ_y⊥ = Ṡ_y + S_y c_y
/// ```
///
/// (`c` = d/dt of the log of the pixel-to-angle factor above). Errors: non-finite inputs, `f ≤ 0`.
#[allow(clippy::too_many_arguments)]
pub fn perspective_size_rates(
    f: f64,
    x: f64,
    y: f64,
    dx: f64,
    dy: f64,
    sx: f64,
    sy: f64,
    dsx: f64,
    dsy: f64,
) -> CoreResult<[f64; 2]> {
    for (name, v) in [
        ("f", f),
        ("x", x),
        ("y", y),
        ("dx", dx),
        ("dy", dy),
        ("sx", sx),
        ("sy", sy),
        ("dsx", dsx),
        ("dsy", dsy),
    ] {
        ensure_finite(name, v)?;
    }
    if f <= 0.0 {
        return Err(crate::CoreError::value(
            "f",
            format!("must be > 0, got {f}"),
        ));
    }
    let n2 = x * x + y * y + f * f;
    let common = 2.0 * (x * dx + y * dy) / n2;
    let cx = y * dy / (y * y + f * f) - common;
    let cy = x * dx / (x * x + f * f) - common;
    Ok([dsx + sx * cx, dsy + sy * cy])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Angle between the rays through two image points.
    fn ray_angle(f: f64, a: (f64, f64), b: (f64, f64)) -> f64 {
        let na = (a.0 * a.0 + a.1 * a.1 + f * f).sqrt();
        let nb = (b.0 * b.0 + b.1 * b.1 + f * f).sqrt();
        ((a.0 * b.0 + a.1 * b.1 + f * f) / (na * nb))
            .clamp(-1.0, 1.0)
            .acos()
    }

    #[test]
    fn matches_the_derivative_of_the_exact_angular_extent() {
        // a 20 × 8 px box drifting across the image, growing; central differences of the exact angles
        let f = 600.0;
        let (x0, y0, dx, dy) = (900.0, -300.0, -40.0, 25.0);
        let (s0x, s0y, dsx, dsy) = (20.0, 8.0, 1.5, 0.4);
        let at = |t: f64| {
            let (x, y, sx, sy) = (x0 + dx * t, y0 + dy * t, s0x + dsx * t, s0y + dsy * t);
            (
                ray_angle(f, (x - sx / 2.0, y), (x + sx / 2.0, y)),
                ray_angle(f, (x, y - sy / 2.0), (x, y + sy / 2.0)),
            )
        };
        let h = 1e-4;
        let (a1, a2) = (at(h), at(-h));
        let (ax, ay) = at(0.0);
        let want = [
            s0x * (a1.0.ln() - a2.0.ln()) / (2.0 * h),
            s0y * (a1.1.ln() - a2.1.ln()) / (2.0 * h),
        ];
        let got = perspective_size_rates(f, x0, y0, dx, dy, s0x, s0y, dsx, dsy).unwrap();
        assert!(ax > 0.0 && ay > 0.0);
        for k in 0..2 {
            assert!(
                (got[k] - want[k]).abs() < 2e-3 * want[k].abs().max(0.1),
                "{got:?} {want:?}"
            );
        }
    }

    #[test]
    fn identity_on_axis_and_for_a_fixed_line_of_sight() {
        let r = perspective_size_rates(600.0, 0.0, 0.0, 30.0, -20.0, 10.0, 4.0, 0.7, 0.3).unwrap();
        assert!((r[0] - 0.7).abs() < 1e-12 && (r[1] - 0.3).abs() < 1e-12);
        let r =
            perspective_size_rates(600.0, 800.0, -200.0, 0.0, 0.0, 10.0, 4.0, 0.7, 0.3).unwrap();
        assert_eq!(r, [0.7, 0.3]);
    }

    #[test]
    fn a_drift_towards_the_edge_is_not_closing() {
        // a sphere of radius 10 m at constant range 2000 m swinging from 30° to 60° azimuth: its
        // pixel width grows, its corrected rate is ~0
        let (f, rad, range) = (600.0, 10.0, 2000.0_f64);
        let width = |az: f64| {
            let (l, r) = (az - rad / range, az + rad / range);
            f * (r.tan() - l.tan())
        };
        let (az, daz) = (0.8_f64, 0.05);
        let h = 1e-5;
        let x = |a: f64| f * a.tan();
        let dx = (x(az + h) - x(az - h)) / (2.0 * h) * daz;
        let dsx = (width(az + h) - width(az - h)) / (2.0 * h) * daz;
        assert!(dsx > 0.05 * width(az) * daz);
        let r =
            perspective_size_rates(f, x(az), 0.0, dx, 0.0, width(az), width(az), dsx, 0.0).unwrap();
        assert!(r[0].abs() < 1e-3 * dsx, "{r:?} vs image rate {dsx}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(perspective_size_rates(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0).is_err());
        assert!(
            perspective_size_rates(600.0, f64::NAN, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0).is_err()
        );
    }
}
