//! Fused per-pixel kernels of the real-video profile's front end (the Python stages
//! `skysentry.detect.evidence` and `skysentry.detect.clutter` call them; their numpy versions stay
//! as the reference the tests compare against).
//!
//! * [`normalised_evidence`]: `z = y / max(box_mean(y), max(f·mean(y), y_min))`, the box mean with
//!   reflected borders (OpenCV's `BORDER_REFLECT`, `fedcba|abcdef|fedcba`) as running sums in f64
//!   (as `cv2.blur` does for float input), one pass per row band;
//! * [`clutter_update`]: the whole-pixel shift of the background `B` (uncovered pixels take `z`),
//!   its grey dilation `D_r` (max over the `(2r+1)²` window clipped to the image, which is
//!   `cv2.dilate` with replicated borders), `e = max(z − g·ref, 0)` and `B ← (1 − α)·B + α·z`
//!   (and, in the `relative` mode, `ref = max(D_r(B) − D_r(I), 0)`, `I ← (1 − α)·I + α·z`), fused
//!   in one pass that writes the new backgrounds into second buffers;
//! * [`bounded_likelihood`]: `expm1(κ·clip(e − floor, 0, cap))`.
//!
//! The element-wise arithmetic is in f32 in numpy's order (`bg·(1 − α) + α·z`, `z − g·ref`, …), so
//! the clutter and likelihood kernels give numpy's result bit for bit (`expm1` up to the libm's last
//! bit); the box mean differs from OpenCV's only by the rounding of its f64 sums (≤ 1e-6 relative).
//! Rows are split into bands processed in parallel (rayon) and compiled for the best instruction
//! set at run time ([`crate::simd`]).

use crate::error::{CoreError, CoreResult};
use rayon::prelude::*;

/// Row bands per rayon thread (load balance on a shared machine vs the per-band start-up cost).
const BANDS_PER_THREAD: usize = 2;

fn band_rows(h: usize, min_rows: usize) -> usize {
    let bands = rayon::current_num_threads().max(1) * BANDS_PER_THREAD;
    h.div_ceil(bands).max(min_rows).max(1)
}

fn check_len(what: &str, got: usize, h: usize, w: usize) -> CoreResult<()> {
    if got != h * w {
        return Err(CoreError::shape(
            what,
            format!("has {got} pixels, expected {h}x{w}"),
        ));
    }
    Ok(())
}

/// OpenCV's `BORDER_REFLECT` index (`fedcba|abcdefgh|hgfedcb`), repeated for windows wider than
/// the image.
#[inline(always)]
fn reflect(p: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut p = p;
    while p < 0 || p >= n {
        p = if p < 0 { -p - 1 } else { 2 * n - p - 1 };
    }
    p as usize
}

/// Largest box of the local noise level (`norm_box`; the configuration's limit too).
pub const MAX_BOX: usize = 1001;
/// Largest pooling radius of the window-mass rules (`pool`: a (2·64+1)² window; the configuration's
/// limit too).
pub const MAX_POOL: usize = 64;

fn check_pool(pool: usize) -> CoreResult<()> {
    if pool > MAX_POOL {
        // (the window's buffers are sized by it: 2⁶² panicked on capacity overflow, 10⁹ aborted)
        return Err(CoreError::value(
            "pool",
            format!("must be in 0 ..= {MAX_POOL}, got {pool}"),
        ));
    }
    Ok(())
}

/// `out = y / max(box_mean(y), max(floor_fraction·mean(y), floor_min))` (f32), `box_size` odd ≥ 1.
/// `y` is `h × w`, row-major, finite.
pub fn normalised_evidence(
    y: &[f32],
    h: usize,
    w: usize,
    box_size: usize,
    floor_fraction: f64,
    floor_min: f64,
    out: &mut [f32],
) -> CoreResult<()> {
    check_len("hat", y.len(), h, w)?;
    check_len("out", out.len(), h, w)?;
    if box_size == 0 || box_size.is_multiple_of(2) || box_size > MAX_BOX {
        // (a box of 10⁹ allocated its running sums and aborted the process)
        return Err(CoreError::value(
            "norm_box",
            format!("must be odd, in 1 ..= {MAX_BOX}, got {box_size}"),
        ));
    }
    if !(floor_fraction.is_finite() && floor_fraction >= 0.0) {
        return Err(CoreError::value("floor_fraction", "must be finite and ≥ 0"));
    }
    if !(floor_min.is_finite() && floor_min > 0.0) {
        return Err(CoreError::value("floor_min", "must be finite and > 0"));
    }
    if h == 0 || w == 0 {
        return Ok(());
    }
    // the blocks' sums in block order, added in that order (a parallel `sum()` would add them in
    // the order the work happened to be split: a last-bit difference from run to run)
    let mut block_sums: Vec<f64> = Vec::new();
    y.par_chunks(w * 64)
        .map(|c| {
            // 8 lanes: a plain f64 sum is one chain of dependent adds (4 cycles a pixel)
            let mut lanes = [0.0f64; 8];
            let chunks = c.chunks_exact(8);
            let rest: f64 = chunks.remainder().iter().map(|&v| v as f64).sum();
            for ch in chunks {
                for (l, &v) in lanes.iter_mut().zip(ch) {
                    *l += v as f64;
                }
            }
            lanes.iter().sum::<f64>() + rest
        })
        .collect_into_vec(&mut block_sums);
    let total: f64 = block_sums.iter().sum();
    let floor = (floor_fraction * (total / (h * w) as f64)).max(floor_min) as f32;
    let rad = box_size / 2;
    let inv_area = 1.0 / (box_size * box_size) as f64;
    let level = crate::simd::active();
    let rows = band_rows(h, 16);
    out.par_chunks_mut(rows * w).enumerate().for_each_init(
        // pad: the reflected column sums, +1 entry read (never used) after the last column
        || (vec![0.0f64; w], vec![0.0f64; w + 2 * rad + 1]),
        |(col, pad), (b, band)| {
            crate::simd::dispatch_at(
                level,
                #[inline(always)]
                || box_band(y, h, w, rad, inv_area, floor, b * rows, band, col, pad),
            )
        },
    );
    Ok(())
}

/// Independent running sums per row of the box mean (see [`box_band`]).
const SEGS: usize = 4;

/// The `k`-wide running sums of `pad` (`out.len() + k` entries read) into `out` through `val`:
/// `out[c] = val(Σ pad[c..c + k])`, the serial chain of adds (`a += pad[c + k] − pad[c]`) split
/// into [`SEGS`] independent chains over the row's segments, each started by a direct sum
/// (instruction-level parallelism). The columns where every chain is inside the row run without a
/// test; the arithmetic of each chain is the same whatever the split of the loop.
#[inline(always)]
fn running_sums(pad: &[f64], k: usize, val: impl Fn(f64) -> f32, out: &mut [f32]) {
    let w = out.len();
    let seg = w.div_ceil(SEGS);
    let mut acc = [0.0f64; SEGS];
    for (j, a) in acc.iter_mut().enumerate() {
        let s0 = (j * seg).min(w);
        *a = pad[s0..s0 + k].iter().sum();
    }
    // the last chain is the shortest: w − (SEGS − 1)·seg columns (0 for a tiny row)
    let full = w.saturating_sub((SEGS - 1) * seg).min(seg);
    if full > 0 {
        let (o0, rest) = out.split_at_mut(seg);
        let (o1, rest) = rest.split_at_mut(seg);
        let (o2, o3) = rest.split_at_mut(seg);
        let [a0, a1, a2, a3] = &mut acc;
        let (p0, p1, p2, p3) = (pad, &pad[seg..], &pad[2 * seg..], &pad[3 * seg..]);
        for c in 0..full {
            o0[c] = val(*a0);
            *a0 += p0[c + k] - p0[c];
            o1[c] = val(*a1);
            *a1 += p1[c + k] - p1[c];
            o2[c] = val(*a2);
            *a2 += p2[c + k] - p2[c];
            o3[c] = val(*a3);
            *a3 += p3[c + k] - p3[c];
        }
    }
    for c in full..seg {
        for (j, a) in acc.iter_mut().enumerate() {
            let cc = j * seg + c;
            if cc < w {
                out[cc] = val(*a);
                *a += pad[cc + k] - pad[cc];
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn box_band(
    y: &[f32],
    h: usize,
    w: usize,
    rad: usize,
    inv_area: f64,
    floor: f32,
    r0: usize,
    band: &mut [f32],
    col: &mut [f64],
    pad: &mut [f64],
) {
    let row = |r: isize| {
        let q = reflect(r, h);
        &y[q * w..(q + 1) * w]
    };
    // column sums of the window of row r0
    col.fill(0.0);
    for d in -(rad as isize)..=(rad as isize) {
        for (s, &v) in col.iter_mut().zip(row(r0 as isize + d)) {
            *s += v as f64;
        }
    }
    let k = 2 * rad + 1;
    let n_rows = band.len() / w;
    for (i, orow) in band.chunks_exact_mut(w).enumerate() {
        let r = r0 + i;
        // horizontal window sums of the column sums, reflected at both ends
        if w > rad {
            pad[rad..rad + w].copy_from_slice(col);
            for j in 0..rad {
                pad[rad - 1 - j] = col[reflect(-1 - j as isize, w)];
                pad[rad + w + j] = col[reflect((w + j) as isize, w)];
            }
        } else {
            for (j, p) in pad.iter_mut().enumerate() {
                *p = col[reflect(j as isize - rad as isize, w)];
            }
        }
        // the running sum, a serial chain of adds, as SEGS independent chains over the row's
        // segments (instruction-level parallelism), into `orow` as the level
        running_sums(pad, k, |a| (a * inv_area) as f32, orow);
        let yrow = &y[r * w..(r + 1) * w];
        for (o, &yv) in orow.iter_mut().zip(yrow) {
            let lvl = if *o > floor { *o } else { floor };
            *o = yv / lvl;
        }
        if i + 1 < n_rows {
            let add = row(r as isize + rad as isize + 1);
            let sub = row(r as isize - rad as isize);
            for ((s, &a), &b) in col.iter_mut().zip(add).zip(sub) {
                *s += a as f64 - b as f64;
            }
        }
    }
}

/// Parameters of one [`clutter_update`] step.
#[derive(Debug, Clone, Copy)]
pub struct ClutterStep {
    /// Whole-pixel scene shift of the background since the previous frame (rows down, cols right).
    pub dy: i64,
    pub dx: i64,
    /// Learning rate α in (0, 1].
    pub alpha: f32,
    /// Gain g ≥ 0 of `e = max(z − g·ref, 0)`.
    pub gain: f32,
    /// Radius r of the dilation (0 = none).
    pub radius: usize,
}

/// One update of the clutter background (see the module docs): reads `bg` (the previous `B`),
/// writes the suppressed evidence into `e` and the new background into `bg_out`; with
/// `bg_image = Some((I, I_out))` (the `relative` mode) also the new image background into `I_out`.
#[allow(clippy::too_many_arguments)]
pub fn clutter_update(
    z: &[f32],
    h: usize,
    w: usize,
    bg: &[f32],
    bg_image: Option<(&[f32], &mut [f32])>,
    p: ClutterStep,
    e: &mut [f32],
    bg_out: &mut [f32],
) -> CoreResult<()> {
    clutter_pass(z, h, w, bg, bg_image, p, e, bg_out, None).map(|_| ())
}

/// The stages after the clutter background, fused into [`clutter_evidence`].
#[derive(Debug, Clone, Copy)]
pub struct EvidenceStep<'a> {
    /// The evidence mask (`true` = evidence kept; `e` is 0 elsewhere), None = everywhere.
    pub mask: Option<&'a [bool]>,
    /// The searched pixels of the baseline's maximum, None = every pixel.
    pub search: Option<&'a [bool]>,
    /// κ, cap and floor of [`bounded_likelihood`].
    pub kappa: f32,
    pub cap: f32,
    pub floor: f32,
}

/// The real-video profile's per-pixel stages after the normalisation, in one pass over row bands:
/// the clutter update of [`clutter_update`] (`e = max(z − g·D_r(B'), 0)`, the new backgrounds), the
/// evidence mask (`e·mask`, as the Python front end multiplied by the mask's 0/1 image), the bounded
/// likelihood of [`bounded_likelihood`] into `y`, and the single-frame baseline: the maximum of `e`
/// over the searched pixels and its first index (row-major, as `numpy.argmax`). Every value is the
/// one the separate kernels give, bit for bit (same operations in the same order). Returns
/// `(max e, index)`.
#[allow(clippy::too_many_arguments)]
pub fn clutter_evidence(
    z: &[f32],
    h: usize,
    w: usize,
    bg: &[f32],
    bg_image: Option<(&[f32], &mut [f32])>,
    p: ClutterStep,
    q: EvidenceStep<'_>,
    e: &mut [f32],
    y: &mut [f32],
    bg_out: &mut [f32],
) -> CoreResult<(f32, usize)> {
    check_len("y", y.len(), h, w)?;
    check_likelihood(q.kappa, q.cap, q.floor)?;
    if let Some(m) = q.mask {
        check_len("mask", m.len(), h, w)?;
    }
    if let Some(m) = q.search {
        check_len("search_mask", m.len(), h, w)?;
        if !m.iter().any(|&b| b) {
            return Err(CoreError::value("search_mask", "selects no pixel"));
        }
    }
    if h == 0 || w == 0 {
        return Err(CoreError::shape("evidence", "must be non-empty"));
    }
    let best = clutter_pass(z, h, w, bg, bg_image, p, e, bg_out, Some((q, y)))?;
    Ok((best.0, if best.1 == usize::MAX { 0 } else { best.1 }))
}

/// Rows `r0..` of the stages after the clutter update (see [`clutter_evidence`]) on the band `eb`
/// of `e` (updated in place by the mask), `yb` of `y`; the band's baseline maximum.
#[inline(always)]
fn evidence_band(
    q: &EvidenceStep<'_>,
    w: usize,
    r0: usize,
    eb: &mut [f32],
    yb: &mut [f32],
) -> (f32, usize) {
    let mut best = (f32::NEG_INFINITY, usize::MAX);
    for (i, (erow, yrow)) in eb
        .chunks_exact_mut(w)
        .zip(yb.chunks_exact_mut(w))
        .enumerate()
    {
        let r = r0 + i;
        if let Some(m) = q.mask {
            for (v, &keep) in erow.iter_mut().zip(&m[r * w..(r + 1) * w]) {
                // e·1 = e and e·0 = 0 for the finite e ≥ 0 of the clutter step
                *v = if keep { *v } else { 0.0 };
            }
        }
        likelihood_row(erow, q.kappa, q.cap, q.floor, yrow);
        let mx = match q.search {
            None => crate::reduce::row_max(erow),
            Some(m) => row_max_bool(erow, &m[r * w..(r + 1) * w]),
        };
        if mx > best.0 {
            let c = match q.search {
                None => erow.iter().position(|&v| v == mx),
                Some(m) => erow
                    .iter()
                    .zip(&m[r * w..(r + 1) * w])
                    .position(|(&v, &keep)| keep && v == mx),
            };
            best = (mx, r * w + c.unwrap_or(0));
        }
    }
    best
}

/// Maximum of `x` over the entries with `m` true (lane-wise, vectorises); `-inf` if none.
#[inline(always)]
fn row_max_bool(x: &[f32], m: &[bool]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; crate::reduce::LANES];
    let xc = x.chunks_exact(crate::reduce::LANES);
    let mc = m.chunks_exact(crate::reduce::LANES);
    let (xr, mr) = (xc.remainder(), mc.remainder());
    for (ch, mch) in xc.zip(mc) {
        for ((l, &v), &keep) in lanes.iter_mut().zip(ch).zip(mch) {
            let v = if keep { v } else { f32::NEG_INFINITY };
            *l = if v > *l { v } else { *l };
        }
    }
    let mut best = lanes
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, |a, v| if v > a { v } else { a });
    for (&v, &keep) in xr.iter().zip(mr) {
        if keep && v > best {
            best = v;
        }
    }
    best
}

/// The first maximum (row-major, as `numpy.argmax`) of `x` (`h × w`, no NaN) over the pixels of
/// `search` (every pixel if None): `(max, index)`. Rows in parallel.
pub fn argmax_masked(
    x: &[f32],
    h: usize,
    w: usize,
    search: Option<&[bool]>,
) -> CoreResult<(f32, usize)> {
    check_len("x", x.len(), h, w)?;
    if let Some(m) = search {
        check_len("search_mask", m.len(), h, w)?;
        if !m.iter().any(|&b| b) {
            return Err(CoreError::value("search_mask", "selects no pixel"));
        }
    }
    if h == 0 || w == 0 {
        return Err(CoreError::shape("x", "must be non-empty"));
    }
    let level = crate::simd::active();
    let rows = band_rows(h, 8);
    let best = x
        .par_chunks(rows * w)
        .enumerate()
        .map(|(b, band)| {
            crate::simd::dispatch_at(
                level,
                #[inline(always)]
                || {
                    let mut best = (f32::NEG_INFINITY, usize::MAX);
                    for (i, row) in band.chunks_exact(w).enumerate() {
                        let r = b * rows + i;
                        let mr = search.map(|m| &m[r * w..(r + 1) * w]);
                        let mx = match mr {
                            None => crate::reduce::row_max(row),
                            Some(m) => row_max_bool(row, m),
                        };
                        if mx > best.0 {
                            let c = match mr {
                                None => row.iter().position(|&v| v == mx),
                                Some(m) => {
                                    row.iter().zip(m).position(|(&v, &keep)| keep && v == mx)
                                }
                            };
                            best = (mx, r * w + c.unwrap_or(0));
                        }
                    }
                    best
                },
            )
        })
        .reduce(|| (f32::NEG_INFINITY, usize::MAX), first_max);
    Ok((best.0, if best.1 == usize::MAX { 0 } else { best.1 }))
}

/// The larger of two `(value, index)` maxima, the first index on a tie.
fn first_max(a: (f32, usize), b: (f32, usize)) -> (f32, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

#[allow(clippy::too_many_arguments)]
fn clutter_pass(
    z: &[f32],
    h: usize,
    w: usize,
    bg: &[f32],
    bg_image: Option<(&[f32], &mut [f32])>,
    p: ClutterStep,
    e: &mut [f32],
    bg_out: &mut [f32],
    fused: Option<(EvidenceStep<'_>, &mut [f32])>,
) -> CoreResult<(f32, usize)> {
    check_len("evidence", z.len(), h, w)?;
    check_len("background", bg.len(), h, w)?;
    check_len("e", e.len(), h, w)?;
    check_len("bg_out", bg_out.len(), h, w)?;
    if let Some((i, io)) = &bg_image {
        check_len("image background", i.len(), h, w)?;
        check_len("image background out", io.len(), h, w)?;
    }
    if !(p.alpha > 0.0 && p.alpha <= 1.0) {
        return Err(CoreError::value("clutter_alpha", "must be in (0, 1]"));
    }
    if !(p.gain.is_finite() && p.gain >= 0.0) {
        return Err(CoreError::value("clutter_gain", "must be finite and ≥ 0"));
    }
    if p.radius > 16 {
        return Err(CoreError::value("clutter_radius", "must be in [0, 16]"));
    }
    let none = (f32::NEG_INFINITY, usize::MAX);
    if h == 0 || w == 0 {
        return Ok(none);
    }
    // a shift of the whole frame or more uncovers everything: B' = z
    let (dy, dx) = if p.dy.unsigned_abs() as usize >= h || p.dx.unsigned_abs() as usize >= w {
        (h as isize, 0isize)
    } else {
        (p.dy as isize, p.dx as isize)
    };
    // bands of at most 32 rows: the band's dilated rows (`hmax`) stay in L1/L2 at any width
    let rows = band_rows(h, 8).min(32);
    let level = crate::simd::active();
    let rad = p.radius;
    let n_bands = h.div_ceil(rows);
    let (img, mut img_out): (Option<&[f32]>, Vec<Option<&mut [f32]>>) = match bg_image {
        Some((i, io)) => (Some(i), io.chunks_mut(rows * w).map(Some).collect()),
        None => (None, Vec::new()),
    };
    img_out.resize_with(n_bands, || None);
    let (q, mut y_out): (Option<EvidenceStep<'_>>, Vec<Option<&mut [f32]>>) = match fused {
        Some((q, y)) => (Some(q), y.chunks_mut(rows * w).map(Some).collect()),
        None => (None, Vec::new()),
    };
    y_out.resize_with(n_bands, || None);
    let cap = (rows + 2 * rad) * w;
    let best = e
        .par_chunks_mut(rows * w)
        .zip(bg_out.par_chunks_mut(rows * w))
        .zip(img_out.into_par_iter())
        .zip(y_out.into_par_iter())
        .enumerate()
        .map_init(
            || {
                let icap = if img.is_some() { cap } else { 0 };
                (
                    vec![0.0f32; cap],
                    vec![0.0f32; icap],
                    vec![0.0f32; w],
                    vec![0.0f32; cap],
                )
            },
            |(hmax, imax, srow, sband), (b, (((eb, bb), ib), yb))| {
                crate::simd::dispatch_at(
                    level,
                    #[inline(always)]
                    || {
                        let shift = Shift {
                            bg,
                            z,
                            h,
                            w,
                            dy,
                            dx,
                        };
                        let image = img.zip(ib);
                        clutter_band(&shift, p, b * rows, eb, bb, image, hmax, imax, srow, sband);
                        match (q.as_ref(), yb) {
                            (Some(q), Some(yb)) => evidence_band(q, w, b * rows, eb, yb),
                            _ => none,
                        }
                    },
                )
            },
        )
        .reduce(|| none, first_max);
    Ok(best)
}

/// Horizontal running maximum over `±rad` of `row` into `out` (window clipped to the row).
#[inline(always)]
fn hmax_row(row: &[f32], rad: usize, out: &mut [f32]) {
    let w = row.len();
    let mx = |o: f32, v: f32| if v > o { v } else { o };
    if rad == 1 && w >= 3 {
        // the passes below in one, the same comparisons in the same order: max(max(x, right), left)
        out[0] = mx(row[0], row[1]);
        for (((o, &l), &c), &r) in out[1..w - 1]
            .iter_mut()
            .zip(&row[..w - 2])
            .zip(&row[1..w - 1])
            .zip(&row[2..])
        {
            *o = mx(mx(c, r), l);
        }
        out[w - 1] = mx(row[w - 1], row[w - 2]);
        return;
    }
    out.copy_from_slice(row);
    for d in 1..=rad.min(w.saturating_sub(1)) {
        for (o, &v) in out[..w - d].iter_mut().zip(&row[d..]) {
            *o = if v > *o { v } else { *o };
        }
        for (o, &v) in out[d..].iter_mut().zip(&row[..w - d]) {
            *o = if v > *o { v } else { *o };
        }
    }
}

/// Vertical maximum of rows `lo..hi` of the horizontal maxima (`hmax` starts at row `q0`).
#[inline(always)]
fn vmax_rows(hmax: &[f32], q0: usize, lo: usize, hi: usize, out: &mut [f32]) {
    let w = out.len();
    let row = |q: usize| &hmax[(q - q0) * w..(q - q0 + 1) * w];
    if hi == lo + 3 {
        // three rows (radius 1) in one pass, the same comparisons in the same order
        for (((o, &x), &y), &z) in out
            .iter_mut()
            .zip(row(lo))
            .zip(row(lo + 1))
            .zip(row(lo + 2))
        {
            let m = if y > x { y } else { x };
            *o = if z > m { z } else { m };
        }
        return;
    }
    out.copy_from_slice(row(lo));
    for q in lo + 1..hi {
        for (o, &v) in out.iter_mut().zip(&hmax[(q - q0) * w..(q - q0 + 1) * w]) {
            *o = if v > *o { v } else { *o };
        }
    }
}

/// The background moved by whole pixels: `B'(r, c) = B(r − dy, c − dx)` inside, `z(r, c)` where
/// uncovered.
struct Shift<'a> {
    bg: &'a [f32],
    z: &'a [f32],
    h: usize,
    w: usize,
    dy: isize,
    dx: isize,
}

impl Shift<'_> {
    /// Row `r` of `B'` into `out`.
    #[inline(always)]
    fn row_into(&self, r: usize, out: &mut [f32]) {
        let w = self.w;
        let zr = &self.z[r * w..(r + 1) * w];
        let sr = r as isize - self.dy;
        if sr < 0 || sr >= self.h as isize {
            out.copy_from_slice(zr);
            return;
        }
        let br = &self.bg[sr as usize * w..(sr as usize + 1) * w];
        if self.dx >= 0 {
            let d = self.dx as usize;
            out[..d].copy_from_slice(&zr[..d]);
            out[d..].copy_from_slice(&br[..w - d]);
        } else {
            let d = (-self.dx) as usize;
            out[..w - d].copy_from_slice(&br[d..]);
            out[w - d..].copy_from_slice(&zr[w - d..]);
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn clutter_band(
    s: &Shift<'_>,
    p: ClutterStep,
    r0: usize,
    eb: &mut [f32],
    bb: &mut [f32],
    mut image: Option<(&[f32], &mut [f32])>,
    hmax: &mut [f32],
    imax: &mut [f32],
    srow: &mut [f32],
    sband: &mut [f32],
) {
    let (h, w, rad) = (s.h, s.w, p.radius);
    let n_rows = eb.len() / w;
    let r1 = r0 + n_rows;
    let (a, oma, g) = (p.alpha, 1.0f32 - p.alpha, p.gain);
    // horizontal maxima of B' (and of I) for rows q0..q1: the band and its vertical window
    let q0 = r0.saturating_sub(rad);
    let q1 = (r1 + rad).min(h);
    for q in q0..q1 {
        // B' row q, kept for the running average below
        let sq = &mut sband[(q - q0) * w..(q - q0 + 1) * w];
        s.row_into(q, sq);
        hmax_row(sq, rad, &mut hmax[(q - q0) * w..(q - q0 + 1) * w]);
        if let Some((img, _)) = &image {
            hmax_row(
                &img[q * w..(q + 1) * w],
                rad,
                &mut imax[(q - q0) * w..(q - q0 + 1) * w],
            );
        }
    }
    for (i, (erow, brow)) in eb
        .chunks_exact_mut(w)
        .zip(bb.chunks_exact_mut(w))
        .enumerate()
    {
        let r = r0 + i;
        let zr = &s.z[r * w..(r + 1) * w];
        let (lo, hi) = (r.saturating_sub(rad), (r + rad + 1).min(h));
        // ref = D_r(B') in erow (as scratch), rows clipped to the image
        vmax_rows(hmax, q0, lo, hi, erow);
        if let Some((img, iout)) = image.as_mut() {
            // relative mode: ref = max(D_r(B') − D_r(I), 0), then I ← (1 − α)·I + α·z
            vmax_rows(imax, q0, lo, hi, srow);
            for (o, &iv) in erow.iter_mut().zip(srow.iter()) {
                let d = *o - iv;
                *o = if d > 0.0 { d } else { 0.0 };
            }
            let irow = &img[r * w..(r + 1) * w];
            for ((io, &iv), &zv) in iout[i * w..(i + 1) * w].iter_mut().zip(irow).zip(zr) {
                *io = iv * oma + a * zv;
            }
        }
        // the shifted background itself (its running average is the new B)
        let sr = &sband[(r - q0) * w..(r - q0 + 1) * w];
        for (((o, bo), &sv), &zv) in erow.iter_mut().zip(brow.iter_mut()).zip(sr.iter()).zip(zr) {
            let ev = zv - g * *o;
            *o = if ev > 0.0 { ev } else { 0.0 };
            *bo = sv * oma + a * zv;
        }
    }
}

/// `out = expm1(κ·min(max(e − floor, 0), cap))` (f32) — the bounded likelihood `b − 1` with the
/// evidence floor (dead zone) `floor ≥ 0`.
pub fn bounded_likelihood(
    e: &[f32],
    kappa: f32,
    cap: f32,
    floor: f32,
    out: &mut [f32],
) -> CoreResult<()> {
    if out.len() != e.len() {
        return Err(CoreError::shape("out", "length differs from the evidence"));
    }
    check_likelihood(kappa, cap, floor)?;
    let level = crate::simd::active();
    out.par_chunks_mut(1 << 15)
        .zip(e.par_chunks(1 << 15))
        .for_each(|(o, e)| {
            crate::simd::dispatch_at(
                level,
                #[inline(always)]
                || likelihood_row(e, kappa, cap, floor, o),
            )
        });
    Ok(())
}

/// `out = expm1(κ·min(max(e − floor, 0), cap))` element-wise (the loop of [`bounded_likelihood`]).
#[inline(always)]
fn likelihood_row(e: &[f32], kappa: f32, cap: f32, floor: f32, out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(e) {
        let v = v - floor;
        let c = if v > 0.0 { v } else { 0.0 };
        let c = if c < cap { c } else { cap };
        *o = expm1_pos(c * kappa);
    }
}

fn check_likelihood(kappa: f32, cap: f32, floor: f32) -> CoreResult<()> {
    if !(kappa.is_finite() && kappa > 0.0) {
        return Err(CoreError::value("kappa", "must be finite and > 0"));
    }
    if !(cap.is_finite() && cap > 0.0) {
        return Err(CoreError::value("cap", "must be finite and > 0"));
    }
    if !(floor.is_finite() && floor >= 0.0) {
        return Err(CoreError::value("evidence_floor", "must be finite and ≥ 0"));
    }
    if kappa * cap > 80.0 {
        return Err(CoreError::value(
            "cap",
            "κ·cap must be ≤ 80 (float32 range)",
        ));
    }
    Ok(())
}

/// `expm1(x)` for `0 ≤ x ≤ 88` in f32, branch-free so that it vectorises (libm's `expm1f` is a
/// scalar call, 20× slower than the rest of the pass): `x = n·ln2 + r`, `|r| ≤ ln2/2`,
/// `expm1(x) = 2ⁿ·expm1(r) + (2ⁿ − 1)` with `expm1(r)` by its Taylor series to degree 8
/// (truncation < 3e-10 relative). Within 3e-7 relative of the exact value (tested against f64).
#[inline(always)]
pub fn expm1_pos(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75; // ln 2 split (Cody–Waite): hi has 16 significant bits
    const LN2_LO: f32 = 1.428_606_8e-6;
    // n = round(x·log2 e) by the 1.5·2²³ trick (plain float adds: vectorises, unlike `as i32`)
    const MAGIC: f32 = 12_582_912.0;
    let t = x * LOG2E + MAGIC;
    let nf = t - MAGIC;
    let n = t.to_bits().wrapping_sub(MAGIC.to_bits()) as i32;
    let r = (x - nf * LN2_HI) - nf * LN2_LO;
    let p = r
        * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0
                            + r * (1.0 / 720.0 + r * (1.0 / 5040.0 + r * (1.0 / 40320.0))))))));
    let scale = f32::from_bits(((n + 127) as u32) << 23); // 2ⁿ, n ≤ 127
    scale * p + (scale - 1.0)
}

/// The checks [`pooled_max`] and [`pooled_rules`] share: `post` is `h × w` and non-empty, the
/// pooling radius within [`MAX_POOL`], `search` (if any) of the same size and selecting a pixel.
fn check_pooled_inputs(
    post: &[f32],
    h: usize,
    w: usize,
    rad: usize,
    search: Option<&[bool]>,
) -> CoreResult<()> {
    check_len("posterior", post.len(), h, w)?;
    check_pool(rad)?;
    if let Some(m) = search {
        check_len("search_mask", m.len(), h, w)?;
        if !m.iter().any(|&b| b) {
            return Err(CoreError::value("search_mask", "selects no pixel"));
        }
    }
    if h == 0 || w == 0 {
        return Err(CoreError::shape("posterior", "must be non-empty"));
    }
    Ok(())
}

/// Greedy 1 on the pooled posterior: the maximum over the searched pixels of the `(2·rad+1)²` box
/// sum of `post` (zero outside the image, as `cv2.boxFilter(normalize=False, BORDER_CONSTANT)`),
/// and its first pixel in row-major order. Sums in f64, compared as f32 (the type OpenCV returns).
/// `search` (`true` = searched) must select at least one pixel. Returns `(max, index)`.
pub fn pooled_max(
    post: &[f32],
    h: usize,
    w: usize,
    rad: usize,
    search: Option<&[bool]>,
) -> CoreResult<(f32, usize)> {
    check_pooled_inputs(post, h, w, rad, search)?;
    let rows = band_rows(h, 8);
    let level = crate::simd::active();
    let k = 2 * rad + 1;
    let best = (0..h.div_ceil(rows))
        .into_par_iter()
        .map_init(
            || {
                (
                    vec![0.0f32; rows * w],
                    vec![0.0f64; w],
                    vec![0.0f64; w + k],
                    vec![0.0f32; w],
                )
            },
            |(band, col, pad, masked), b| {
                let r0 = b * rows;
                let n = (r0 + rows).min(h) - r0;
                crate::simd::dispatch_at(
                    level,
                    #[inline(always)]
                    || {
                        box_sum_band(
                            post,
                            h,
                            w,
                            rad,
                            r0,
                            &mut band[..n * w],
                            col,
                            pad,
                            masked,
                            search,
                        )
                    },
                )
            },
        )
        .reduce(|| (f32::NEG_INFINITY, usize::MAX), first_max);
    Ok((best.0, if best.1 == usize::MAX { 0 } else { best.1 }))
}

/// The two rules of the lead's `RealVideoFrontEnd._pooled_rules` at the scale of the pooling
/// window `W` (`k = 2·rad + 1`, zero outside the image): eq. (8) on the pooled posterior
/// `P(i) = Σ_{j∈W(i)} X̂^j` and eq. (9) on the same blocks, `ζ(i) = 2·P(i) − Σ_{a,b∈{−k,0,k}} P(i + (a, b))`
/// (`P(i)` minus its 8 neighbouring windows one window width away). Returns `((max P, index),
/// (max ζ, index))` over the searched pixels, first maximum in row-major order. `P` in f32 from f64
/// box sums; `ζ` from the f32 `P` in f64.
pub fn pooled_rules(
    post: &[f32],
    h: usize,
    w: usize,
    rad: usize,
    search: Option<&[bool]>,
) -> CoreResult<((f32, usize), (f32, usize))> {
    check_pooled_inputs(post, h, w, rad, search)?;
    let rows = band_rows(h, 8);
    let level = crate::simd::active();
    let k = 2 * rad + 1;
    let mut pooled = vec![0.0f32; h * w];
    let none = (f32::NEG_INFINITY, usize::MAX);
    // pass 1: P (box sums, as in `pooled_max`) and its maximum
    let g1 = pooled
        .par_chunks_mut(rows * w)
        .enumerate()
        .map_init(
            || {
                (
                    vec![0.0f64; w],
                    vec![0.0f64; w + 2 * rad + 1],
                    vec![0.0f32; w],
                )
            },
            |(col, pad, masked), (b, band)| {
                crate::simd::dispatch_at(
                    level,
                    #[inline(always)]
                    || box_sum_band(post, h, w, rad, b * rows, band, col, pad, masked, search),
                )
            },
        )
        .reduce(|| none, first_max);
    // pass 2: ζ from P and its maximum
    let pooled = &pooled;
    let g2 = (0..h.div_ceil(rows))
        .into_par_iter()
        .map_init(
            || (vec![0.0f64; w], vec![0.0f32; w]),
            |(vs, zeta), b| {
                crate::simd::dispatch_at(
                    level,
                    #[inline(always)]
                    || {
                        let mut best = none;
                        let (r0, r1) = (b * rows, (b * rows + rows).min(h));
                        let prow = |r: usize| &pooled[r * w..(r + 1) * w];
                        for r in r0..r1 {
                            for (v, &x) in vs.iter_mut().zip(prow(r)) {
                                *v = x as f64;
                            }
                            if r >= k {
                                for (v, &x) in vs.iter_mut().zip(prow(r - k)) {
                                    *v += x as f64;
                                }
                            }
                            if r + k < h {
                                for (v, &x) in vs.iter_mut().zip(prow(r + k)) {
                                    *v += x as f64;
                                }
                            }
                            let pr = prow(r);
                            zeta_row(vs, pr, k, zeta);
                            if let Some(m) = search {
                                for (z, &keep) in zeta.iter_mut().zip(&m[r * w..(r + 1) * w]) {
                                    *z = if keep { *z } else { f32::NEG_INFINITY };
                                }
                            }
                            let mx = crate::reduce::row_max(zeta);
                            if mx > best.0 {
                                let c = zeta.iter().position(|&v| v == mx).unwrap_or(0);
                                best = (mx, r * w + c);
                            }
                        }
                        best
                    },
                )
            },
        )
        .reduce(|| none, first_max);
    let fix = |g: (f32, usize)| (g.0, if g.1 == usize::MAX { 0 } else { g.1 });
    Ok((fix(g1), fix(g2)))
}

/// One row of eq. (9) at the pooling window's scale, `ζ = 2·P − ring`, from the row's vertical sums
/// `vs` (f64) of the three window rows and the row `pr` of `P`: `ring(c) = vs[c] (+ vs[c − k])
/// (+ vs[c + k])`, the terms outside the row left out, added in that order; the interior columns
/// (both neighbours inside) in one loop without tests, which vectorises.
#[inline(always)]
fn zeta_row(vs: &[f64], pr: &[f32], k: usize, zeta: &mut [f32]) {
    let w = zeta.len();
    let edge = |c: usize| {
        let mut ring = vs[c];
        if c >= k {
            ring += vs[c - k];
        }
        if c + k < w {
            ring += vs[c + k];
        }
        (2.0 * pr[c] as f64 - ring) as f32
    };
    if w <= 2 * k {
        for (c, z) in zeta.iter_mut().enumerate() {
            *z = edge(c);
        }
        return;
    }
    for c in (0..k).chain(w - k..w) {
        zeta[c] = edge(c);
    }
    let n = w - 2 * k;
    let (mid, lo, hi) = (&vs[k..k + n], &vs[..n], &vs[2 * k..2 * k + n]);
    for ((((z, &m), &l), &u), &p) in zeta[k..k + n]
        .iter_mut()
        .zip(mid)
        .zip(lo)
        .zip(hi)
        .zip(&pr[k..k + n])
    {
        *z = (2.0 * p as f64 - ((m + l) + u)) as f32;
    }
}

/// Rows `r0..` (as many as `band` holds) of the `(2·rad+1)²` box sum of `post` (zero border) into
/// `band`; returns the band's maximum over the searched pixels and its first index.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn box_sum_band(
    post: &[f32],
    h: usize,
    w: usize,
    rad: usize,
    r0: usize,
    band: &mut [f32],
    col: &mut [f64],
    pad: &mut [f64],
    masked: &mut [f32],
    search: Option<&[bool]>,
) -> (f32, usize) {
    let k = 2 * rad + 1;
    let r1 = r0 + band.len() / w;
    let row = |q: usize| &post[q * w..(q + 1) * w];
    col.fill(0.0);
    for q in r0.saturating_sub(rad)..(r0 + rad + 1).min(h) {
        for (s, &v) in col.iter_mut().zip(row(q)) {
            *s += v as f64;
        }
    }
    let mut best = (f32::NEG_INFINITY, usize::MAX);
    for (r, sums) in (r0..r1).zip(band.chunks_exact_mut(w)) {
        pad[rad..rad + w].copy_from_slice(col);
        // running sums as SEGS independent chains (instruction-level parallelism)
        running_sums(pad, k, |a| a as f32, sums);
        // the row's maximum over the searched pixels, lane-wise; its first pixel when it improves
        let cand: &[f32] = match search {
            None => sums,
            Some(m) => {
                // the searched sums, −∞ elsewhere (branch-free, vectorises); `sums` stays whole for ζ
                let mr = &m[r * w..(r + 1) * w];
                for ((o, &v), &keep) in masked.iter_mut().zip(sums.iter()).zip(mr) {
                    *o = if keep { v } else { f32::NEG_INFINITY };
                }
                masked
            }
        };
        let mx = crate::reduce::row_max(cand);
        if mx > best.0 {
            let c = cand.iter().position(|&v| v == mx).unwrap_or(0);
            best = (mx, r * w + c);
        }
        if r + 1 < r1 {
            if r + rad + 1 < h {
                for (s, &v) in col.iter_mut().zip(row(r + rad + 1)) {
                    *s += v as f64;
                }
            }
            if r >= rad {
                for (s, &v) in col.iter_mut().zip(row(r - rad)) {
                    *s -= v as f64;
                }
            }
        }
    }
    best
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn pools_and_boxes_beyond_the_limit_are_errors_not_aborts() {
        let x = vec![1.0f32; 100];
        assert!(pooled_max(&x, 10, 10, MAX_POOL, None).is_ok());
        for pool in [MAX_POOL + 1, 1 << 40, usize::MAX] {
            assert!(pooled_max(&x, 10, 10, pool, None).is_err(), "{pool}");
            assert!(pooled_rules(&x, 10, 10, pool, None).is_err(), "{pool}");
        }
        let mut out = vec![0.0f32; 100];
        for b in [MAX_BOX + 2, 1_000_000_001] {
            assert!(
                normalised_evidence(&x, 10, 10, b, 0.5, 0.1, &mut out).is_err(),
                "{b}"
            );
        }
    }

    fn lcg(s: &mut u64) -> f32 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 40) as f32) / (1u64 << 24) as f32
    }

    /// Naive reference of the box mean with reflected borders (f64 window sums).
    fn naive_z(y: &[f32], h: usize, w: usize, k: usize, ff: f64, fm: f64) -> Vec<f32> {
        let r = (k / 2) as isize;
        let mean = y.iter().map(|&v| v as f64).sum::<f64>() / (h * w) as f64;
        let floor = (ff * mean).max(fm) as f32;
        let mut out = vec![0.0; h * w];
        for i in 0..h {
            for j in 0..w {
                let mut s = 0.0f64;
                for di in -r..=r {
                    for dj in -r..=r {
                        s +=
                            y[reflect(i as isize + di, h) * w + reflect(j as isize + dj, w)] as f64;
                    }
                }
                let lvl = ((s / (k * k) as f64) as f32).max(floor);
                out[i * w + j] = y[i * w + j] / lvl;
            }
        }
        out
    }

    /// The running sums as first written (one loop, a test per column): the reference of
    /// [`running_sums`], which must give the same bits.
    fn running_sums_reference(pad: &[f64], k: usize, out: &mut [f32]) {
        let w = out.len();
        let seg = w.div_ceil(SEGS);
        let mut acc = [0.0f64; SEGS];
        for (j, a) in acc.iter_mut().enumerate() {
            let s0 = (j * seg).min(w);
            *a = pad[s0..s0 + k].iter().sum();
        }
        for c in 0..seg {
            for (j, a) in acc.iter_mut().enumerate() {
                let cc = j * seg + c;
                if cc < w {
                    out[cc] = *a as f32;
                    *a += pad[cc + k] - pad[cc];
                }
            }
        }
    }

    #[test]
    fn running_sums_equal_the_first_loop_bit_for_bit() {
        for w in [1usize, 2, 3, 4, 5, 7, 8, 9, 13, 64, 97, 1920] {
            for k in [1usize, 3, 7, 47] {
                let mut seed = (w * 31 + k) as u64;
                let pad: Vec<f64> = (0..w + k).map(|_| lcg(&mut seed) as f64 * 1e-3).collect();
                let (mut a, mut b) = (vec![0.0f32; w], vec![0.0f32; w]);
                running_sums(&pad, k, |v| v as f32, &mut a);
                running_sums_reference(&pad, k, &mut b);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "w {w} k {k}");
            }
        }
    }

    #[test]
    fn zeta_row_equals_the_tested_edge_form_bit_for_bit() {
        for w in [1usize, 5, 14, 15, 16, 100, 333] {
            for k in [1usize, 7, 15] {
                let mut seed = (w + 7 * k) as u64;
                let vs: Vec<f64> = (0..w).map(|_| lcg(&mut seed) as f64).collect();
                let pr: Vec<f32> = (0..w).map(|_| lcg(&mut seed)).collect();
                let mut z = vec![0.0f32; w];
                zeta_row(&vs, &pr, k, &mut z);
                for c in 0..w {
                    let mut ring = vs[c];
                    if c >= k {
                        ring += vs[c - k];
                    }
                    if c + k < w {
                        ring += vs[c + k];
                    }
                    let want = (2.0 * pr[c] as f64 - ring) as f32;
                    assert_eq!(z[c].to_bits(), want.to_bits(), "w {w} k {k} c {c}");
                }
            }
        }
    }

    #[test]
    fn clutter_evidence_equals_the_separate_kernels_bit_for_bit() {
        let (h, w) = (41, 67);
        let mut seed = 5u64;
        let z: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 6.0).collect();
        let bg: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 6.0).collect();
        let mask: Vec<bool> = (0..h * w).map(|i| (i / w) < 30 && (i % w) > 3).collect();
        let search: Vec<bool> = (0..h * w).map(|i| (i / w) < 25 && (i % w) > 6).collect();
        let p = ClutterStep {
            dy: 2,
            dx: -3,
            alpha: 0.05,
            gain: 1.0,
            radius: 1,
        };
        for (m, sm) in [(None, None), (Some(&mask[..]), Some(&search[..]))] {
            let q = EvidenceStep {
                mask: m,
                search: sm,
                kappa: 0.5,
                cap: 16.0,
                floor: 1.0,
            };
            let (mut e1, mut y1, mut b1) = (vec![0.0; h * w], vec![0.0; h * w], vec![0.0; h * w]);
            let best =
                clutter_evidence(&z, h, w, &bg, None, p, q, &mut e1, &mut y1, &mut b1).unwrap();
            let (mut e2, mut b2, mut y2) = (vec![0.0; h * w], vec![0.0; h * w], vec![0.0; h * w]);
            clutter_update(&z, h, w, &bg, None, p, &mut e2, &mut b2).unwrap();
            if let Some(m) = m {
                for (v, &keep) in e2.iter_mut().zip(m) {
                    *v *= if keep { 1.0 } else { 0.0 };
                }
            }
            bounded_likelihood(&e2, 0.5, 16.0, 1.0, &mut y2).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&e1), bits(&e2));
            assert_eq!(bits(&y1), bits(&y2));
            assert_eq!(bits(&b1), bits(&b2));
            let mut want = (f32::NEG_INFINITY, 0usize);
            for (i, &v) in e2.iter().enumerate() {
                if sm.is_none_or(|s| s[i]) && v > want.0 {
                    want = (v, i);
                }
            }
            assert_eq!(best, want);
            assert_eq!(argmax_masked(&e2, h, w, sm).unwrap(), want);
        }
        let q = EvidenceStep {
            mask: None,
            search: Some(&[false; 41 * 67]),
            kappa: 0.5,
            cap: 16.0,
            floor: 1.0,
        };
        let (mut e, mut y, mut b) = (vec![0.0; h * w], vec![0.0; h * w], vec![0.0; h * w]);
        assert!(clutter_evidence(&z, h, w, &bg, None, p, q, &mut e, &mut y, &mut b).is_err());
        assert!(argmax_masked(&z, h, w + 1, None).is_err());
    }

    #[test]
    fn box_mean_matches_the_naive_reference() {
        for (h, w, k) in [(37, 53, 7), (11, 5, 9), (64, 97, 47), (1, 13, 3), (9, 1, 5)] {
            let mut seed = (h * w + k) as u64;
            let y: Vec<f32> = (0..h * w)
                .map(|_| (lcg(&mut seed) * 30.0).floor())
                .collect();
            let mut out = vec![0.0; h * w];
            normalised_evidence(&y, h, w, k, 0.5, 1.0, &mut out).unwrap();
            let want = naive_z(&y, h, w, k, 0.5, 1.0);
            for (i, (&a, &b)) in out.iter().zip(&want).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                    "{h}x{w} k={k} {i}: {a} vs {b}"
                );
            }
        }
    }

    /// Naive reference of one clutter step (numpy's operations, one pixel at a time).
    #[allow(clippy::too_many_arguments)]
    fn naive_clutter(
        z: &[f32],
        h: usize,
        w: usize,
        bg: &[f32],
        img: Option<&mut Vec<f32>>,
        p: ClutterStep,
    ) -> (Vec<f32>, Vec<f32>) {
        let shifted: Vec<f32> = (0..h * w)
            .map(|i| {
                let (r, c) = ((i / w) as i64, (i % w) as i64);
                let (sr, sc) = (r - p.dy, c - p.dx);
                if sr >= 0 && sr < h as i64 && sc >= 0 && sc < w as i64 {
                    bg[sr as usize * w + sc as usize]
                } else {
                    z[i]
                }
            })
            .collect();
        let rad = p.radius as i64;
        let dilate = |src: &[f32]| -> Vec<f32> {
            (0..h * w)
                .map(|i| {
                    let (r, c) = ((i / w) as i64, (i % w) as i64);
                    let mut m = f32::NEG_INFINITY;
                    for rr in (r - rad).max(0)..=(r + rad).min(h as i64 - 1) {
                        for cc in (c - rad).max(0)..=(c + rad).min(w as i64 - 1) {
                            m = m.max(src[rr as usize * w + cc as usize]);
                        }
                    }
                    m
                })
                .collect()
        };
        let mut rf = dilate(&shifted);
        let (a, oma) = (p.alpha, 1.0 - p.alpha);
        if let Some(img) = img {
            let di = dilate(img);
            for i in 0..h * w {
                rf[i] = (rf[i] - di[i]).max(0.0);
                img[i] = img[i] * oma + a * z[i];
            }
        }
        let e = (0..h * w)
            .map(|i| (z[i] - p.gain * rf[i]).max(0.0))
            .collect();
        let b = (0..h * w).map(|i| shifted[i] * oma + a * z[i]).collect();
        (e, b)
    }

    #[test]
    fn clutter_step_matches_the_naive_reference_exactly() {
        for (h, w) in [(37usize, 53usize), (5, 3), (61, 17)] {
            for (dy, dx) in [(0i64, 0i64), (2, -3), (-1, 4), (100, 0), (0, -100)] {
                for radius in [0usize, 1, 2] {
                    for relative in [false, true] {
                        let mut seed = (h * 7 + w) as u64;
                        let z: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 9.0).collect();
                        let bg: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 9.0).collect();
                        let img0: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 3.0).collect();
                        let p = ClutterStep {
                            dy,
                            dx,
                            alpha: 0.05,
                            gain: 1.0,
                            radius,
                        };
                        let mut img = vec![0.0f32; h * w];
                        let mut img_ref = img0.clone();
                        let (mut e, mut b) = (vec![0.0; h * w], vec![0.0; h * w]);
                        clutter_update(
                            &z,
                            h,
                            w,
                            &bg,
                            relative.then_some((img0.as_slice(), img.as_mut_slice())),
                            p,
                            &mut e,
                            &mut b,
                        )
                        .unwrap();
                        let (we, wb) =
                            naive_clutter(&z, h, w, &bg, relative.then_some(&mut img_ref), p);
                        if !relative {
                            img_ref = img.clone();
                        }
                        let what = format!("{h}x{w} ({dy},{dx}) r={radius} rel={relative}");
                        assert_eq!(e, we, "{what}");
                        assert_eq!(b, wb, "{what}");
                        assert_eq!(img, img_ref, "{what}");
                    }
                }
            }
        }
    }

    #[test]
    fn expm1_is_within_3e7_of_f64() {
        let mut worst = 0.0f64;
        for i in 0..=400_000 {
            let x = i as f32 * 2e-4; // 0 … 80
            let want = (x as f64).exp_m1();
            let got = expm1_pos(x) as f64;
            let rel = if want == 0.0 {
                got.abs()
            } else {
                ((got - want) / want).abs()
            };
            worst = worst.max(rel);
        }
        for x in [1e-30f32, 1e-7, 1e-3, 0.3465, 0.3466, 0.5, 1.0, 88.0] {
            let want = (x as f64).exp_m1();
            assert!(((expm1_pos(x) as f64 - want) / want).abs() < 3e-7, "{x}");
        }
        assert_eq!(expm1_pos(0.0), 0.0);
        assert!(worst < 3e-7, "{worst}");
    }

    #[test]
    fn likelihood_is_bounded_and_matches_expm1() {
        let e = [-3.0f32, 0.0, 0.5, 7.9, 8.0, 1e30];
        let mut out = [0.0f32; 6];
        for floor in [0.0f32, 0.7] {
            bounded_likelihood(&e, 0.5, 8.0, floor, &mut out).unwrap();
            for (&v, &o) in e.iter().zip(&out) {
                let want = ((v - floor).clamp(0.0, 8.0) as f64 * 0.5).exp_m1();
                assert!((o as f64 - want).abs() <= 3e-7 * want, "{v}: {o} vs {want}");
            }
            assert_eq!(out[0], 0.0);
        }
        assert!(bounded_likelihood(&e, 0.5, 8.0, -1.0, &mut out).is_err());
        assert!(bounded_likelihood(&e, 0.0, 8.0, 0.0, &mut out).is_err());
        assert!(bounded_likelihood(&e, 0.5, f32::NAN, 0.0, &mut out).is_err());
    }

    #[test]
    fn pooled_max_matches_the_naive_box_sum() {
        for (h, w, rad) in [
            (37usize, 53usize, 3usize),
            (9, 5, 2),
            (64, 31, 0),
            (4, 4, 6),
        ] {
            let mut seed = (h * w + rad) as u64;
            let post: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 1e-3).collect();
            let mask: Vec<bool> = (0..h * w).map(|_| lcg(&mut seed) > 0.3).collect();
            for search in [None, Some(mask.as_slice())] {
                let naive = (0..h * w)
                    .filter(|&i| search.is_none_or(|m| m[i]))
                    .map(|i| {
                        let (r, c) = ((i / w) as isize, (i % w) as isize);
                        let mut s = 0.0f64;
                        for rr in (r - rad as isize).max(0)..=(r + rad as isize).min(h as isize - 1)
                        {
                            for cc in
                                (c - rad as isize).max(0)..=(c + rad as isize).min(w as isize - 1)
                            {
                                s += post[rr as usize * w + cc as usize] as f64;
                            }
                        }
                        (s as f32, i)
                    })
                    .fold((f32::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
                let got = pooled_max(&post, h, w, rad, search).unwrap();
                assert!(
                    (got.0 - naive.0).abs() <= 1e-6 * naive.0,
                    "{h}x{w} r={rad}: {got:?} {naive:?}"
                );
                assert_eq!(got.1, naive.1, "{h}x{w} r={rad}");
            }
        }
        assert!(pooled_max(&[1.0; 4], 2, 2, 1, Some(&[false; 4])).is_err());
    }

    #[test]
    fn pooled_rules_match_the_naive_blocks() {
        for (h, w, rad) in [
            (41usize, 57usize, 3usize),
            (9, 5, 1),
            (30, 31, 0),
            (6, 6, 4),
        ] {
            let mut seed = (h * w + rad) as u64 + 5;
            let post: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) * 1e-3).collect();
            let mask: Vec<bool> = (0..h * w).map(|_| lcg(&mut seed) > 0.3).collect();
            let k = (2 * rad + 1) as isize;
            let p_at = |r: isize, c: isize| -> f64 {
                if r < 0 || c < 0 || r >= h as isize || c >= w as isize {
                    return 0.0;
                }
                let mut s = 0.0f64;
                for rr in (r - rad as isize).max(0)..=(r + rad as isize).min(h as isize - 1) {
                    for cc in (c - rad as isize).max(0)..=(c + rad as isize).min(w as isize - 1) {
                        s += post[rr as usize * w + cc as usize] as f64;
                    }
                }
                s
            };
            for search in [None, Some(mask.as_slice())] {
                let mut g1 = (f64::NEG_INFINITY, 0usize);
                let mut g2 = (f64::NEG_INFINITY, 0usize);
                for i in (0..h * w).filter(|&i| search.is_none_or(|m| m[i])) {
                    let (r, c) = ((i / w) as isize, (i % w) as isize);
                    let p = p_at(r, c);
                    let mut ring = 0.0;
                    for a in [-k, 0, k] {
                        for b in [-k, 0, k] {
                            ring += p_at(r + a, c + b);
                        }
                    }
                    let z = 2.0 * p - ring;
                    if p > g1.0 {
                        g1 = (p, i);
                    }
                    if z > g2.0 {
                        g2 = (z, i);
                    }
                }
                let ((v1, i1), (v2, i2)) = pooled_rules(&post, h, w, rad, search).unwrap();
                assert!(
                    (v1 as f64 - g1.0).abs() <= 1e-6 * g1.0.abs(),
                    "{h}x{w} r={rad}"
                );
                assert!(
                    (v2 as f64 - g2.0).abs() <= 1e-6 * g1.0.abs(),
                    "{h}x{w} r={rad}: {v2} {}",
                    g2.0
                );
                assert_eq!((i1, i2), (g1.1, g2.1), "{h}x{w} r={rad}");
                let (pv, pi) = pooled_max(&post, h, w, rad, search).unwrap();
                assert_eq!((pv, pi), (v1, i1));
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let y = vec![0.0f32; 12];
        let mut out = vec![0.0f32; 12];
        assert!(normalised_evidence(&y, 3, 4, 4, 0.5, 1.0, &mut out).is_err());
        assert!(normalised_evidence(&y, 3, 5, 3, 0.5, 1.0, &mut out).is_err());
        assert!(normalised_evidence(&y, 3, 4, 3, 0.5, 0.0, &mut out).is_err());
        let p = ClutterStep {
            dy: 0,
            dx: 0,
            alpha: 0.0,
            gain: 1.0,
            radius: 1,
        };
        let mut b = vec![0.0f32; 12];
        assert!(clutter_update(&y, 3, 4, &y, None, p, &mut out, &mut b).is_err());
    }
}
