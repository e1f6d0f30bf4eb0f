//! Intruder size–speed characteristics, Section III, eq. (4)–(5) and Fig. 2.
//!
//! `R` is the average size `(b + L) / 2` of an aircraft in metres (wingspan `b`, fuselage length `L`),
//! speeds are cruise speeds in m/s.

use crate::CoreError;
use crate::error::{CoreResult, ensure_finite};

/// Below this size only UAVs are assumed (Section III), flying [`UAV_MIN_SPEED`]–[`UAV_MAX_SPEED`].
pub const UAV_SIZE_LIMIT: f64 = 7.0;
/// Minimum UAV speed below [`UAV_SIZE_LIMIT`] (Section III).
pub const UAV_MIN_SPEED: f64 = 10.0;
/// Maximum UAV speed below [`UAV_SIZE_LIMIT`] (Section III).
pub const UAV_MAX_SPEED: f64 = 40.0;

fn check_size(r: f64) -> CoreResult<f64> {
    ensure_finite("R", r)?;
    if r <= 0.0 {
        return Err(CoreError::value(
            "R",
            format!("intruder size must be > 0, got {r}"),
        ));
    }
    Ok(r)
}

/// Average speed of an aircraft of size `r` (middle curve of Fig. 2, Section III):
/// `V_i0 = 8.75e-4 R^3 - 0.177 R^2 + 12 R - 30.7`.
pub fn vi0(r: f64) -> f64 {
    8.75e-4 * r.powi(3) - 0.177 * r * r + 12.0 * r - 30.7
}

/// Positive maximum deviation `ΔV⁺(R)` from [`vi0`], eq. (4).
pub fn dv_plus(r: f64) -> f64 {
    if r <= 5.0 {
        15.0
    } else if r <= 13.0 {
        15.0 + 12.0 * (r - 5.0)
    } else if r < 21.0 {
        111.0
    } else {
        111.0 * (-(r - 21.0) * 0.05).exp()
    }
}

/// Negative maximum deviation `ΔV⁻(R)` from [`vi0`], eq. (5) (a negative number).
pub fn dv_minus(r: f64) -> f64 {
    if r <= 7.0 {
        -15.0
    } else if r <= 23.0 {
        -15.0 - 6.0 * (r - 7.0)
    } else if r < 35.0 {
        -111.0
    } else {
        -111.0 * (-(r - 35.0) * 0.045).exp()
    }
}

/// Speed bounds `(V_min, V_mid, V_max)` of an intruder of size `r`.
///
/// For `r >= 7` m: `V_i0 + ΔV⁻`, `V_i0`, `V_i0 + ΔV⁺` (eq. (4)–(5)). Below 7 m only UAVs are assumed
/// with 10–40 m/s (Section III); the middle value there is the midpoint 25 m/s (Table I's R = 5 row).
pub fn speed_bounds(r: f64) -> CoreResult<(f64, f64, f64)> {
    let r = check_size(r)?;
    if r < UAV_SIZE_LIMIT {
        Ok((
            UAV_MIN_SPEED,
            0.5 * (UAV_MIN_SPEED + UAV_MAX_SPEED),
            UAV_MAX_SPEED,
        ))
    } else {
        let v = vi0(r);
        Ok((v + dv_minus(r), v, v + dv_plus(r)))
    }
}

/// Minimum intruder speed of size `r` (see [`speed_bounds`]).
pub fn speed_min(r: f64) -> CoreResult<f64> {
    speed_bounds(r).map(|b| b.0)
}

/// Maximum intruder speed of size `r` (see [`speed_bounds`]).
pub fn speed_max(r: f64) -> CoreResult<f64> {
    speed_bounds(r).map(|b| b.2)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn table1_rows_from_curves() {
        // Table I: R = 5 -> 10/25/40, 20 -> 52/145/256, 40 -> 133/222/265, 60 -> 205/241/257;
        // the R = 10 row (37/64/127) matches the curves at R = 9.
        let rows = [
            (5.0, [10.0, 25.0, 40.0]),
            (9.0, [37.0, 64.0, 127.0]),
            (20.0, [52.0, 145.0, 256.0]),
            (40.0, [133.0, 222.0, 265.0]),
            (60.0, [205.0, 241.0, 257.0]),
        ];
        for (r, want) in rows {
            let (a, b, c) = speed_bounds(r).unwrap();
            for (got, w) in [a, b, c].into_iter().zip(want) {
                assert!((got - w).abs() <= 0.5 + 1e-9, "R={r}: {got} vs {w}");
            }
        }
    }

    #[test]
    fn piecewise_continuity_and_values() {
        assert_eq!(dv_plus(5.0), 15.0);
        assert_eq!(dv_plus(13.0), 111.0);
        assert!((dv_plus(21.0) - 111.0).abs() < 1e-12);
        assert_eq!(dv_minus(23.0), -111.0);
        assert!((dv_minus(35.0) + 111.0).abs() < 1e-12);
        assert!((vi0(10.0) - (0.875 - 17.7 + 120.0 - 30.7)).abs() < 1e-12);
    }

    #[test]
    fn bad_size() {
        assert!(speed_bounds(0.0).is_err());
        assert!(speed_bounds(f64::NAN).is_err());
        assert!(speed_bounds(-1.0).is_err());
    }
}
