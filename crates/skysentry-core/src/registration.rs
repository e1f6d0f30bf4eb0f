//! Frame-to-background registration of the real-video clutter background.
//!
//! The clutter background `B` (python `skysentry.detect.clutter`) is moved frame after frame by the
//! *integrated* frame-to-frame camera motion. Each estimate carries an error of a few tenths of a
//! pixel, and their sum is a random walk: after the background's memory (`1/α` = 20 frames) it is off
//! by about a pixel, and a mast or a wire one pixel wide is then no longer cancelled by the dilated
//! background (measured on real pan/tilt footage: docs/evaluation.md, "frame-to-background
//! registration"). Image mosaicking and video stabilisation remove such drift by registering each
//! frame against the model rather than against the previous frame alone; [`align_search`] does that
//! as a local refinement of the predicted whole-pixel shift: among the offsets `(oy, ox)` within
//! `±radius` of the prediction `(dy, dx)` it picks the one that minimises the mean absolute
//! difference between the frame's evidence `z` and the background moved by `(dy + oy, dx + ox)`,
//!
//! `C(oy, ox) = mean_{(r,c) ∈ Ω} |z(r, c) − B(r − dy − oy, c − dx − ox)|`,
//!
//! over the rows from `first_row` down (the ground band, where the scene is rigid) inside a `border`
//! and where every candidate's source pixel lies inside the image (`Ω` is the same set for every
//! candidate, so the costs compare). The L1 cost on the evidence is dominated by the sharp static
//! structure the background exists to cancel; the sky's noise and a small moving target barely move
//! it. The zero offset wins ties (within a relative 1e-9), then the smaller `|oy| + |ox|`.

use rayon::prelude::*;

use crate::error::{CoreError, CoreResult};

/// The largest search radius accepted (whole pixels).
pub const MAX_RADIUS: usize = 8;

/// Result of [`align_search`]: the chosen offset and the cost of every candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// Offset added to the predicted shift (rows down).
    pub oy: i64,
    /// Offset added to the predicted shift (columns right).
    pub ox: i64,
    /// `C(oy, ox)` row-major over `oy, ox ∈ −radius..=radius`; empty when `Ω` is empty (no
    /// correction is then made).
    pub costs: Vec<f64>,
}

/// Mean absolute difference of two rows, in eight f32 lanes (vectorisable), summed in f64.
#[inline]
fn l1_row(a: &[f32], b: &[f32]) -> f64 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += (x[k] - y[k]).abs();
        }
    }
    let mut s: f64 = acc.iter().map(|&v| f64::from(v)).sum();
    for (x, y) in ra.iter().zip(rb) {
        s += f64::from((x - y).abs());
    }
    s
}

/// Search the offset of the background against the frame (module docs). `z` and `bg` are `h × w`
/// row-major; `(dy, dx)` the predicted whole-pixel shift of the background.
#[allow(clippy::too_many_arguments)]
pub fn align_search(
    z: &[f32],
    bg: &[f32],
    h: usize,
    w: usize,
    dy: i64,
    dx: i64,
    radius: usize,
    first_row: usize,
    border: usize,
) -> CoreResult<Alignment> {
    let n = h
        .checked_mul(w)
        .ok_or_else(|| CoreError::shape("evidence", "frame too large"))?;
    if z.len() != n {
        return Err(CoreError::shape(
            "evidence",
            format!("{} values for {h}×{w}", z.len()),
        ));
    }
    if bg.len() != n {
        return Err(CoreError::shape(
            "background",
            format!("{} values for {h}×{w}", bg.len()),
        ));
    }
    if radius > MAX_RADIUS {
        return Err(CoreError::value(
            "clutter_register",
            format!("must be in [0, {MAX_RADIUS}], got {radius}"),
        ));
    }
    let none = Alignment {
        oy: 0,
        ox: 0,
        costs: Vec::new(),
    };
    // a shift of the whole frame or more leaves no common region (and keeps the arithmetic below
    // far from overflow for any i64 the caller passes)
    if radius == 0 || n == 0 || dy.unsigned_abs() >= h as u64 || dx.unsigned_abs() >= w as u64 {
        return Ok(none);
    }
    let (hi, wi, r) = (h as i64, w as i64, radius as i64);
    // Ω: rows/cols whose source r − dy − oy lies in [0, h) for every |oy| ≤ radius
    let r_lo = (first_row as i64).max(border as i64).max(dy + r).max(0);
    let r_hi = (hi - border as i64).min(hi + dy - r);
    let c_lo = (border as i64).max(dx + r).max(0);
    let c_hi = (wi - border as i64).min(wi + dx - r);
    if r_lo >= r_hi || c_lo >= c_hi {
        return Ok(none);
    }
    let k = 2 * radius + 1;
    let (c_lo, c_hi) = (c_lo as usize, c_hi as usize);
    let rows: Vec<usize> = (r_lo as usize..r_hi as usize).collect();
    let sums = rows
        .par_chunks(16)
        .map(|band| {
            let mut s = vec![0.0f64; k * k];
            for &row in band {
                let zr = &z[row * w + c_lo..row * w + c_hi];
                for (i, oy) in (-r..=r).enumerate() {
                    // the source row lies in [0, h) by the choice of Ω
                    let src = (row as i64 - dy - oy) as usize;
                    for (j, ox) in (-r..=r).enumerate() {
                        let c0 = (c_lo as i64 - dx - ox) as usize;
                        let br = &bg[src * w + c0..src * w + c0 + (c_hi - c_lo)];
                        s[i * k + j] += l1_row(zr, br);
                    }
                }
            }
            s
        })
        .collect::<Vec<_>>();
    // fixed reduction order: deterministic at any thread count
    let mut costs = vec![0.0f64; k * k];
    for s in &sums {
        for (c, v) in costs.iter_mut().zip(s) {
            *c += v;
        }
    }
    let count = ((r_hi - r_lo) as f64) * ((c_hi - c_lo) as f64);
    for c in &mut costs {
        *c /= count;
    }
    let (oy, ox) = choose(&costs, radius);
    Ok(Alignment { oy, ox, costs })
}

/// The offset of least cost; ties (relative 1e-9) go to the zero offset, then to the smaller
/// `|oy| + |ox|`, then to the first in row-major order.
pub fn choose(costs: &[f64], radius: usize) -> (i64, i64) {
    let k = 2 * radius + 1;
    let r = radius as i64;
    let mut order: Vec<(i64, i64)> = (-r..=r)
        .flat_map(|oy| (-r..=r).map(move |ox| (oy, ox)))
        .collect();
    order.sort_by_key(|&(oy, ox)| oy.abs() + ox.abs()); // stable: row-major within a norm
    let at = |(oy, ox): (i64, i64)| costs[((oy + r) as usize) * k + (ox + r) as usize];
    let mut best = (0i64, 0i64);
    let mut best_c = at(best);
    for &o in &order {
        let c = at(o);
        if c < best_c - 1e-9 * best_c.abs() {
            best = o;
            best_c = c;
        }
    }
    best
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn shifted(src: &[f32], h: usize, w: usize, dy: i64, dx: i64) -> Vec<f32> {
        // out(r, c) = src(r − dy, c − dx), 0 outside
        let mut out = vec![0.0f32; h * w];
        for r in 0..h as i64 {
            for c in 0..w as i64 {
                let (sr, sc) = (r - dy, c - dx);
                if sr >= 0 && sr < h as i64 && sc >= 0 && sc < w as i64 {
                    out[(r as usize) * w + c as usize] = src[(sr as usize) * w + sc as usize];
                }
            }
        }
        out
    }

    fn scene(h: usize, w: usize) -> Vec<f32> {
        // sparse sharp structure: a lattice of point features and a thin vertical line
        let mut s = vec![0.0f32; h * w];
        for r in 0..h {
            for c in 0..w {
                if (r * 7 + c * 13) % 29 == 0 {
                    s[r * w + c] = 10.0 + ((r * 31 + c * 17) % 11) as f32;
                }
                if c == w / 3 {
                    s[r * w + c] += 20.0;
                }
            }
        }
        s
    }

    #[test]
    fn finds_the_residual_offset() {
        let (h, w) = (60, 80);
        let bg = scene(h, w);
        // the frame is the background moved by (3, -2); the prediction says (2, -1)
        let z = shifted(&bg, h, w, 3, -2);
        let a = align_search(&z, &bg, h, w, 2, -1, 1, 0, 2).unwrap();
        assert_eq!((a.oy, a.ox), (1, -1));
        assert_eq!(a.costs.len(), 9);
        assert!(a.costs[2 * 3] < 1e-12); // (oy, ox) = (1, −1) is exact
        // a correct prediction keeps the zero offset
        let a = align_search(&z, &bg, h, w, 3, -2, 2, 0, 2).unwrap();
        assert_eq!((a.oy, a.ox), (0, 0));
    }

    #[test]
    fn ties_keep_the_prediction() {
        let (h, w) = (20, 24);
        let flat = vec![1.0f32; h * w];
        let a = align_search(&flat, &flat, h, w, 0, 0, 1, 0, 0).unwrap();
        assert_eq!((a.oy, a.ox), (0, 0));
    }

    #[test]
    fn empty_region_and_bad_input() {
        let (h, w) = (10, 10);
        let z = vec![0.0f32; h * w];
        // a shift as large as the frame leaves no common region: no correction
        let a = align_search(&z, &z, h, w, 10, 0, 1, 0, 0).unwrap();
        assert!(a.costs.is_empty() && (a.oy, a.ox) == (0, 0));
        assert!(
            align_search(&z, &z, h, w, 0, 0, 0, 0, 0)
                .unwrap()
                .costs
                .is_empty()
        );
        for big in [i64::MAX, i64::MIN, 1 << 40] {
            assert!(
                align_search(&z, &z, h, w, big, 0, 1, 0, 0)
                    .unwrap()
                    .costs
                    .is_empty()
            );
            assert!(
                align_search(&z, &z, h, w, 0, big, 1, 0, 0)
                    .unwrap()
                    .costs
                    .is_empty()
            );
        }
        assert!(align_search(&z[..5], &z, h, w, 0, 0, 1, 0, 0).is_err());
        assert!(align_search(&z, &z[..5], h, w, 0, 0, 1, 0, 0).is_err());
        assert!(align_search(&z, &z, h, w, 0, 0, MAX_RADIUS + 1, 0, 0).is_err());
    }

    #[test]
    fn first_row_restricts_the_region() {
        let (h, w) = (40, 40);
        let mut bg = scene(h, w);
        let z = shifted(&bg, h, w, 1, 0);
        // corrupt the upper half of the background: with first_row = 20 it is not looked at
        for v in bg.iter_mut().take(18 * w) {
            *v = 50.0;
        }
        let a = align_search(&z, &bg, h, w, 0, 0, 1, 20, 1).unwrap();
        assert_eq!((a.oy, a.ox), (1, 0));
    }
}
