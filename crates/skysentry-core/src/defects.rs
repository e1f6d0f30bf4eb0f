//! The candidate search of the real profile's defective-pixel stage (`skysentry.detect.defects`):
//! the interior pixels of an evidence image that are *isolated spikes*, above each of their 8
//! neighbours by `contrast` and by a factor of two. One pass over the image, row bands in parallel;
//! the Python stage keeps the (sparse) bookkeeping of which spikes persist.

use crate::error::{CoreError, CoreResult};
use rayon::prelude::*;

#[inline(always)]
fn max2(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// Flat indices (row-major, increasing) of the pixels `(r, c)`, `1 ≤ r ≤ h − 2`, `1 ≤ c ≤ w − 2`,
/// with `x > max(m + contrast, 2·m)`, `m` the largest of their 8 neighbours, in f32 arithmetic (the
/// numpy expression `np.maximum(m + c, m * 2)` bit for bit). Images narrower or lower than 3 pixels
/// have no interior: empty. Errors: a length that is not `h·w`, a non-finite or negative contrast.
pub fn isolated_spikes(x: &[f32], h: usize, w: usize, contrast: f32) -> CoreResult<Vec<usize>> {
    if x.len() != h * w {
        return Err(CoreError::shape(
            "x",
            format!("has {} pixels, expected {h}x{w}", x.len()),
        ));
    }
    if !contrast.is_finite() || contrast < 0.0 {
        return Err(CoreError::value(
            "contrast",
            format!("must be finite and >= 0, got {contrast}"),
        ));
    }
    if h < 3 || w < 3 {
        return Ok(Vec::new());
    }
    let rows: Vec<usize> = (1..h - 1).collect();
    let band = (rows.len() / (4 * rayon::current_num_threads().max(1))).max(8);
    let parts: Vec<Vec<usize>> = rows
        .par_chunks(band)
        .map(|rs| {
            let mut out = Vec::new();
            let mut thr = vec![0.0f32; w - 2];
            for &r in rs {
                let (a, m, b) = (
                    &x[(r - 1) * w..r * w],
                    &x[r * w..(r + 1) * w],
                    &x[(r + 1) * w..(r + 2) * w],
                );
                let n = w - 2;
                // named equal-length slices: the loop vectorises
                let (al, ac, ar) = (&a[..n], &a[1..n + 1], &a[2..n + 2]);
                let (ml, mr) = (&m[..n], &m[2..n + 2]);
                let (bl, bc, br) = (&b[..n], &b[1..n + 1], &b[2..n + 2]);
                for c in 0..n {
                    let top = max2(max2(al[c], ac[c]), ar[c]);
                    let mid = max2(ml[c], mr[c]);
                    let bot = max2(max2(bl[c], bc[c]), br[c]);
                    let ring = max2(max2(top, mid), bot);
                    thr[c] = max2(ring + contrast, ring * 2.0);
                }
                let centre = &m[1..n + 1];
                for c in 0..n {
                    if centre[c] > thr[c] {
                        out.push(r * w + c + 1);
                    }
                }
            }
            out
        })
        .collect();
    Ok(parts.concat())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn naive(x: &[f32], h: usize, w: usize, c: f32) -> Vec<usize> {
        let mut out = Vec::new();
        for r in 1..h.saturating_sub(1) {
            for col in 1..w.saturating_sub(1) {
                let mut m = f32::NEG_INFINITY;
                for dr in [-1isize, 0, 1] {
                    for dc in [-1isize, 0, 1] {
                        if dr == 0 && dc == 0 {
                            continue;
                        }
                        let v = x[(r as isize + dr) as usize * w + (col as isize + dc) as usize];
                        m = if v > m { v } else { m };
                    }
                }
                let thr = if m + c > m * 2.0 { m + c } else { m * 2.0 };
                if x[r * w + col] > thr {
                    out.push(r * w + col);
                }
            }
        }
        out
    }

    #[test]
    fn equals_the_naive_definition_on_random_images() {
        let mut s = 7u64;
        for &(h, w) in &[(3, 3), (5, 9), (40, 33), (200, 17), (3, 100)] {
            let x: Vec<f32> = (0..h * w)
                .map(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (s >> 40) as f32 / (1u64 << 24) as f32;
                    // mostly small, a few large spikes
                    if u > 0.97 { 20.0 * u } else { u }
                })
                .collect();
            for c in [0.0f32, 0.5, 3.0] {
                assert_eq!(isolated_spikes(&x, h, w, c).unwrap(), naive(&x, h, w, c));
            }
        }
    }

    #[test]
    fn border_and_tiny_images_and_bad_inputs() {
        let mut x = vec![0.0f32; 5 * 5];
        x[0] = 100.0; // a corner is never a spike (its neighbourhood is cut)
        x[12] = 100.0; // the centre is
        assert_eq!(isolated_spikes(&x, 5, 5, 3.0).unwrap(), vec![12]);
        assert!(isolated_spikes(&[1.0, 2.0], 1, 2, 3.0).unwrap().is_empty());
        assert!(isolated_spikes(&x, 4, 5, 3.0).is_err());
        assert!(isolated_spikes(&x, 5, 5, f32::NAN).is_err());
        assert!(isolated_spikes(&x, 5, 5, -1.0).is_err());
    }
}
