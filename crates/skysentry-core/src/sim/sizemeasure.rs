//! Image size measures of a projected 3-D body (issue 13, item 3: the false alarms' size cause).
//!
//! The paper's sizes S_x, S_y are the horizontal and vertical extents of the intruder's vertex set in
//! the image (Section IV), i.e. its bounding box. For a flat R × R square facing the camera (the
//! `rectangle` variant) they scale exactly as 1 / range, so their rate is the expansion rate that the
//! decision's eq. (2)–(3) assume; the variant gives 0 % C at CPA = 120. For the 3-D aircraft of Fig. 4
//! they do not: as an intruder that misses by 120 sizes approaches, the line of sight swings from
//! nearly head-on towards abeam and the projected wingspan b·|cos| shrinks while the projected
//! fuselage length grows, so each box side has an aspect rate of its own on top of the expansion —
//! and the paper's "either" rule takes the larger of the two rates. The measured cause (docs/
//! campaign-table1.md): 37.1 % C in the worst CPA = 120 cell with the box, 0 % with the square.
//!
//! [`max_feret_diameter`] is the largest distance between two projected vertices (the silhouette's
//! largest extent in any direction). For a body whose largest dimensions are comparable (span and
//! length of an aircraft), the largest extent changes much less with the aspect than either box
//! side: while one dimension foreshortens the other grows into the diagonal. It is a single size, so
//! the decision gets it as both S_x and S_y.

/// Which image size the camera reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SizeMeasure {
    /// The paper's horizontal and vertical extents of the vertex set (its bounding box).
    #[default]
    BoundingBox,
    /// The largest distance between two projected vertices ([`max_feret_diameter`]), as both sizes.
    Feret,
}

/// Largest distance between two of the image points `pts` [px] (maximum Feret diameter of their
/// convex hull; O(n²), the vertex sets have tens of points). 0 for fewer than two points.
pub fn max_feret_diameter(pts: &[(f64, f64)]) -> f64 {
    let mut d2 = 0.0f64;
    for (i, a) in pts.iter().enumerate() {
        for b in &pts[i + 1..] {
            d2 = d2.max((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2));
        }
    }
    d2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feret_of_known_shapes() {
        // a 3 x 4 rectangle: its diagonal, 5
        let rect = [(0.0, 0.0), (3.0, 0.0), (3.0, 4.0), (0.0, 4.0)];
        assert!((max_feret_diameter(&rect) - 5.0).abs() < 1e-12);
        // a regular 12-gon of circumradius 2: its diameter 4, whatever its rotation
        for rot in [0.0, 0.1, 0.7] {
            let poly: Vec<(f64, f64)> = (0..12)
                .map(|k| {
                    let a = rot + k as f64 * std::f64::consts::PI / 6.0;
                    (2.0 * a.cos(), 2.0 * a.sin())
                })
                .collect();
            assert!((max_feret_diameter(&poly) - 4.0).abs() < 1e-12);
        }
        assert_eq!(max_feret_diameter(&[(1.0, 1.0)]), 0.0);
        assert_eq!(max_feret_diameter(&[]), 0.0);
    }

    /// Bounds that hold for any point set: the largest extent is at least the larger box side and at
    /// most the box diagonal.
    #[test]
    fn feret_between_box_side_and_diagonal() {
        let mut rng = crate::sim::wind::SplitMix64::new(7);
        for n in 2..40 {
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|_| (100.0 * rng.uniform() - 50.0, 30.0 * rng.uniform()))
                .collect();
            let w = pts.iter().map(|p| p.0).fold(f64::MIN, f64::max)
                - pts.iter().map(|p| p.0).fold(f64::MAX, f64::min);
            let h = pts.iter().map(|p| p.1).fold(f64::MIN, f64::max)
                - pts.iter().map(|p| p.1).fold(f64::MAX, f64::min);
            let d = max_feret_diameter(&pts);
            assert!(
                d >= w.max(h) - 1e-9 && d <= w.hypot(h) + 1e-9,
                "{d} {w} {h}"
            );
        }
    }
}
