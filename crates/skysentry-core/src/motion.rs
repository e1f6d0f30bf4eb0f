//! Camera-motion compensation of the HMM state: a mass-conserving sub-pixel shift.
//!
//! The camera of a real sequence pans, tilts and jerks (a pan/tilt platform that follows the target,
//! or the own aircraft's attitude changes). Seed 000's transition model (Fig. 3) assumes a still
//! camera; with the image moving by `(dy, dx)` pixels between two frames the posterior must be moved
//! with it **before** the prediction step of eq. (1), or it stays behind the scene.
//!
//! [`shift_bilinear`] moves a non-negative mass image by `(dy, dx)` (rows down, columns right) with
//! bilinear *splatting*: every source pixel hands its mass to the four destination pixels around
//! `(r + dy, c + dx)` with the bilinear weights `(1−fy)(1−fx), (1−fy)fx, fy(1−fx), fy·fx`, which sum
//! to 1, so mass is conserved exactly up to rounding; the mass that lands outside the image is
//! returned (the HMM gives it to the out-of-image state, as eq. (1) does with the transitions that
//! leave the image). A zero shift is the identity bit for bit; an integer shift is an exact copy.

use crate::error::{CoreError, CoreResult};

/// Largest accepted shift magnitude (pixels) of [`shift_bilinear`]; beyond the image every pixel
/// leaves anyway, so the bound only guards against absurd values.
pub const MAX_SHIFT: f64 = 1.0e6;

/// Split a shift into its integer part `i = floor(d)` and fraction `f = d − i ∈ [0, 1)`.
fn split(d: f64) -> (i64, f32) {
    let i = d.floor();
    (i as i64, (d - i) as f32)
}

/// Value of row `r` of `src` (`h × w`, row-major) at column `c`, 0 outside.
#[inline]
fn at(src: &[f32], h: usize, w: usize, r: i64, c: i64) -> f32 {
    if r < 0 || c < 0 || r >= h as i64 || c >= w as i64 {
        return 0.0;
    }
    src.get(r as usize * w + c as usize).copied().unwrap_or(0.0)
}

/// Check a shift: both components finite and at most [`MAX_SHIFT`] in magnitude.
pub fn check_shift(dy: f64, dx: f64) -> CoreResult<()> {
    for (name, d) in [("dy", dy), ("dx", dx)] {
        if !d.is_finite() || d.abs() > MAX_SHIFT {
            return Err(CoreError::value(
                name,
                format!("shift must be finite and at most {MAX_SHIFT} pixels, got {d}"),
            ));
        }
    }
    Ok(())
}

/// Move the mass image `src` (`h × w`, row-major, values ≥ 0) by `dy` rows and `dx` columns into
/// `out` (same size) with bilinear splatting; returns the mass that left the image
/// (`Σ src − Σ out`, computed in f64 and clamped at 0).
///
/// Gather form of the splat, with `iy = ⌊dy⌋`, `fy = dy − iy` (the same for columns) and source
/// pixels outside the image being 0:
/// `out[R][C] = (1−fy)(1−fx)·src[R−iy][C−ix] + (1−fy)fx·src[R−iy][C−ix−1]
/// + fy(1−fx)·src[R−iy−1][C−ix] + fy·fx·src[R−iy−1][C−ix−1]`.
pub fn shift_bilinear(
    src: &[f32],
    h: usize,
    w: usize,
    dy: f64,
    dx: f64,
    out: &mut [f32],
) -> CoreResult<f64> {
    let n = h
        .checked_mul(w)
        .ok_or_else(|| CoreError::shape("shape", "too large"))?;
    if n == 0 {
        return Err(CoreError::shape("shape", "must be non-empty"));
    }
    if src.len() != n || out.len() != n {
        return Err(CoreError::shape(
            "src",
            format!(
                "expected {h}x{w} = {n} values, got {} and {}",
                src.len(),
                out.len()
            ),
        ));
    }
    check_shift(dy, dx)?;
    let before: f64 = src.iter().map(|&v| v as f64).sum();
    if dy == 0.0 && dx == 0.0 {
        out.copy_from_slice(src);
        return Ok(0.0);
    }
    let (iy, fy) = split(dy);
    let (ix, fx) = split(dx);
    let w00 = (1.0 - fy) * (1.0 - fx);
    let w01 = (1.0 - fy) * fx;
    let w10 = fy * (1.0 - fx);
    let w11 = fy * fx;
    for (r, row) in out.chunks_exact_mut(w).enumerate() {
        let sr = r as i64 - iy;
        for (c, o) in row.iter_mut().enumerate() {
            let sc = c as i64 - ix;
            let mut v = 0.0f32;
            if w00 != 0.0 {
                v += w00 * at(src, h, w, sr, sc);
            }
            if w01 != 0.0 {
                v += w01 * at(src, h, w, sr, sc - 1);
            }
            if w10 != 0.0 {
                v += w10 * at(src, h, w, sr - 1, sc);
            }
            if w11 != 0.0 {
                v += w11 * at(src, h, w, sr - 1, sc - 1);
            }
            *o = v;
        }
    }
    let after: f64 = out.iter().map(|&v| v as f64).sum();
    Ok((before - after).max(0.0))
}

/// Integer pixel types of [`area_reduce`] (their block sums are exact in `u32` and in `f32`).
pub trait AreaPixel: Copy + Send + Sync {
    /// The pixel value.
    fn value(self) -> u32;
}
impl AreaPixel for u8 {
    #[inline(always)]
    fn value(self) -> u32 {
        self as u32
    }
}
impl AreaPixel for u16 {
    #[inline(always)]
    fn value(self) -> u32 {
        self as u32
    }
}

/// The `r × r` block means of an integer image (`h × w`, row-major, `h` and `w` multiples of `r`)
/// into `out` (`(h/r) × (w/r)`, f32): the reduced frame of the phase correlation
/// (`skysentry.detect.motion`). `r` is a power of two ≤ 16, so the mean `Σ·(1/r²)` is exact in f32
/// (a block sum of u8/u16 pixels is an integer below 2²⁴) and equal, bit for bit, to OpenCV's
/// `cv2.resize(frame.astype(float32), (w/r, h/r), interpolation=INTER_AREA)` whatever order that
/// adds in; without the float copy of the whole frame. Rows of the output in parallel.
pub fn area_reduce<T: AreaPixel>(
    src: &[T],
    h: usize,
    w: usize,
    r: usize,
    out: &mut [f32],
) -> CoreResult<()> {
    if !(r.is_power_of_two() && (2..=16).contains(&r)) {
        return Err(CoreError::value(
            "reduce",
            "must be a power of two in [2, 16]",
        ));
    }
    if h == 0 || w == 0 || !h.is_multiple_of(r) || !w.is_multiple_of(r) {
        return Err(CoreError::shape(
            "frame",
            format!("{h}x{w} is not a non-empty multiple of the reduction {r}"),
        ));
    }
    if src.len() != h * w {
        return Err(CoreError::shape("frame", "length differs from its shape"));
    }
    let (oh, ow) = (h / r, w / r);
    if out.len() != oh * ow {
        return Err(CoreError::shape("out", format!("expected {oh}x{ow}")));
    }
    let inv = 1.0f32 / (r * r) as f32;
    let level = crate::simd::active();
    use rayon::prelude::*;
    out.par_chunks_mut(ow).enumerate().for_each_init(
        || vec![0u32; w],
        |col, (i, orow)| {
            crate::simd::dispatch_at(
                level,
                #[inline(always)]
                || {
                    col.fill(0);
                    for q in i * r..(i + 1) * r {
                        for (c, &v) in col.iter_mut().zip(&src[q * w..(q + 1) * w]) {
                            *c += v.value();
                        }
                    }
                    for (o, blk) in orow.iter_mut().zip(col.chunks_exact(r)) {
                        *o = blk.iter().sum::<u32>() as f32 * inv;
                    }
                },
            )
        },
    );
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn img(h: usize, w: usize) -> Vec<f32> {
        (0..h * w)
            .map(|i| ((i * 37 + 11) % 17) as f32 + 0.5)
            .collect()
    }

    #[test]
    fn zero_shift_is_identity() {
        let s = img(5, 7);
        let mut o = vec![0.0; 35];
        let lost = shift_bilinear(&s, 5, 7, 0.0, 0.0, &mut o).unwrap();
        assert_eq!(o, s);
        assert_eq!(lost, 0.0);
    }

    #[test]
    fn integer_shift_copies_and_reports_lost_mass() {
        let (h, w) = (4, 6);
        let s = img(h, w);
        let mut o = vec![0.0; h * w];
        let lost = shift_bilinear(&s, h, w, 1.0, -2.0, &mut o).unwrap();
        let mut expect_lost = 0.0f64;
        for r in 0..h {
            for c in 0..w {
                let (rr, cc) = (r as i64 + 1, c as i64 - 2);
                if rr >= h as i64 || cc < 0 {
                    expect_lost += s[r * w + c] as f64;
                } else {
                    assert_eq!(o[rr as usize * w + cc as usize], s[r * w + c]);
                }
            }
        }
        assert!((lost - expect_lost).abs() < 1e-9);
        assert_eq!(o[0], 0.0); // row 0 came from outside
    }

    #[test]
    fn fractional_shift_conserves_mass_inside() {
        // a point far from the border splits into four with the bilinear weights
        let (h, w) = (9, 9);
        let mut s = vec![0.0f32; h * w];
        s[4 * w + 4] = 1.0;
        let mut o = vec![0.0; h * w];
        let lost = shift_bilinear(&s, h, w, 0.25, 0.5, &mut o).unwrap();
        assert!(lost.abs() < 1e-7);
        let expect = [
            (4, 4, 0.75 * 0.5),
            (4, 5, 0.75 * 0.5),
            (5, 4, 0.25 * 0.5),
            (5, 5, 0.25 * 0.5),
        ];
        for (r, c, v) in expect {
            assert!((o[r * w + c] - v).abs() < 1e-7, "({r},{c})");
        }
        let total: f32 = o.iter().sum();
        assert!((total - 1.0).abs() < 1e-6);
    }

    #[test]
    fn negative_fractional_shift_moves_up_left() {
        let (h, w) = (5, 5);
        let mut s = vec![0.0f32; h * w];
        s[2 * w + 2] = 1.0;
        let mut o = vec![0.0; h * w];
        shift_bilinear(&s, h, w, -0.5, -1.25, &mut o).unwrap();
        // dy = -0.5 → iy = -1, fy = 0.5: rows 1 and 2; dx = -1.25 → ix = -2, fx = 0.75: cols 0 and 1
        assert!((o[w] - 0.5 * 0.25).abs() < 1e-7);
        assert!((o[w + 1] - 0.5 * 0.75).abs() < 1e-7);
        assert!((o[2 * w] - 0.5 * 0.25).abs() < 1e-7);
        assert!((o[2 * w + 1] - 0.5 * 0.75).abs() < 1e-7);
    }

    #[test]
    fn shift_beyond_the_image_loses_everything() {
        let s = img(3, 3);
        let mut o = vec![1.0; 9];
        let lost = shift_bilinear(&s, 3, 3, 10.5, 0.0, &mut o).unwrap();
        let total: f64 = s.iter().map(|&v| v as f64).sum();
        assert!((lost - total).abs() < 1e-9);
        assert!(o.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn bad_input_is_an_error() {
        let s = img(3, 3);
        let mut o = vec![0.0; 9];
        assert!(shift_bilinear(&s, 3, 3, f64::NAN, 0.0, &mut o).is_err());
        assert!(shift_bilinear(&s, 3, 3, 0.0, f64::INFINITY, &mut o).is_err());
        assert!(shift_bilinear(&s, 3, 3, 0.0, 2e6, &mut o).is_err());
        assert!(shift_bilinear(&s, 3, 4, 0.0, 0.0, &mut o).is_err());
        assert!(shift_bilinear(&s[..0], 0, 3, 0.0, 0.0, &mut o[..0]).is_err());
    }

    #[test]
    fn area_reduce_is_the_exact_block_mean() {
        let (h, w) = (12usize, 20usize);
        let src: Vec<u8> = (0..h * w).map(|i| ((i * 37 + i / 7) % 256) as u8).collect();
        for r in [2usize, 4] {
            let mut out = vec![0.0f32; (h / r) * (w / r)];
            area_reduce(&src, h, w, r, &mut out).unwrap();
            for (k, &o) in out.iter().enumerate() {
                let (i, j) = (k / (w / r), k % (w / r));
                let mut s = 0u32;
                for a in 0..r {
                    for b in 0..r {
                        s += src[(i * r + a) * w + j * r + b] as u32;
                    }
                }
                assert_eq!(o, s as f32 / (r * r) as f32);
            }
        }
        let mut out = vec![0.0f32; 15];
        assert!(area_reduce(&src, h, w, 3, &mut out).is_err());
        assert!(area_reduce(&src, h, w - 1, 4, &mut out).is_err());
        assert!(area_reduce(&src, h, w, 4, &mut out[..14]).is_err());
    }
}
