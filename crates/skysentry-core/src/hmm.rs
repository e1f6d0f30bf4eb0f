//! The HMM filter of paper Section II-B, eqs. (1)–(2), as a bank of filters run side by side.
//!
//! States: the N pixels (row-major, `i = r·W + c`) plus the out-of-image state N+1.
//!
//! Transition matrix `A^{i,j} = P(X_{k+1} = e_i | X_k = e_j)` (column-stochastic):
//! * from pixel j: with probability `p_exit` to the out-of-image state; with `1 − p_exit` over the
//!   patch: to pixel `j + o_m` with weight `w_m` (`Σ w_m = 1`), and the weight of every cell that falls
//!   outside the image goes to the out-of-image state;
//! * from the out-of-image state: with `p_enter` to the pixels, uniformly (`p_enter / N` each), and
//!   with `1 − p_enter` it stays.
//!
//! So the prediction at pixel i gathers from `j = i − o_m`:
//! `(A X̂)^i = (1 − p_exit) Σ_m w_m X̂^{i−o_m} + (p_enter / N) X̂^{N+1}` and
//! `(A X̂)^{N+1} = (1 − p_enter) X̂^{N+1} + p_exit (1 − X̂^{N+1}) + (1 − p_exit) Σ_j L_j X̂^j`, with
//! `L_j = Σ_m w_m [j + o_m outside]` the leak of border pixel j.
//!
//! Measurement (Section II-B.3): `b^i = s·y^i + 1` (pixel i, y the morphology output in grey levels,
//! `s` the scale; `s = 1` is the paper), `b^{N+1} = 1`; masked pixels get `b = 1`.
//! eq. (1): `X̂_k = N_k B(y_k) A X̂_{k−1}`, eq. (2): `N_k^{-1} = ⟨1, B(y_k) A X̂_{k−1}⟩`.
//!
//! Sky mask: a masked (non-sky) pixel keeps its state and its transitions (eq. (1) is unchanged,
//! the posterior sums to 1 over all N + 1 states) and only loses its evidence (`b = 1`). The rule
//! maxima of the pass — eq. (8) `max_i X̂^i` and eq. (9) `max_i ζ^i` — and their peaks range over
//! the **sky pixels only**: "search only the sky". ζ at a sky pixel still reads its masked
//! neighbours' posterior (zero padding only at the image border). Rows are classified once
//! (`RowSky`): rows without masked pixels take the unmasked kernels unchanged, fully masked rows
//! skip the maxima, and only rows mixing both take a masked maximum.
//!
//! Search mask ([`HmmBank::with_search_mask`]): optionally the maxima range over a second, smaller
//! region than the evidence. Where the evidence stops, a feature cut by the mask edge looks compact
//! to eq. (9); keeping evidence a few pixels beyond the searched region lets ζ see it whole.
//!
//! Representation (chosen for speed and range, see docs/detection.md):
//! * pixel states are stored **unnormalised** in f32, `X̂^i = n_k · u^i` with the normaliser `n_k = N_k`
//!   kept in f64; eq. (2)'s normalisation is folded into the next step's prediction, so one pass over
//!   memory per frame does prediction, measurement update, the normalising sum and the rule statistics;
//! * the state is updated **in place**: each worker keeps the old values of its last `up + 1` rows in a
//!   ring (`up` = the largest downward move of the patches) and the rows around worker boundaries are
//!   snapshotted before the pass; inputs are validated first, so a failed step changes nothing;
//! * the out-of-image state is carried as `ℓ_k = ln X̂_k^{N+1}` in f64 and updated by log-sum-exp, so
//!   `−log10 X̂^{N+1}` keeps its resolution far below 1e−300 (no underflow, no drift: `Σ_i pred^i +
//!   pred^{N+1} = 1` exactly and `S_k ≥ 1` because every `b ≥ 1`).

use crate::error::{CoreError, CoreResult, ensure_probability};
use crate::morphology::Pixel;
use crate::reduce::LANES;
pub use crate::reduce::{first_masked, row_max, row_max_masked};
use crate::rules::greedy2_row;
use rayon::prelude::*;

/// Fills rows `r0..r1` of the measurement (the hat, in the frame's own type `T`) into `hat` using
/// worker scratch; returns whether the input rows were finite. The HMM pass reads these rows as its
/// measurement (`T → f32` is exact) and they stay as the frame's `morphology_output`.
pub(crate) type BandFill<'a, T> =
    dyn Fn(usize, usize, &mut crate::morphology::MorphScratch, &mut [T]) -> bool + Sync + 'a;

/// Largest accepted number of pixel states (pixels × filters): 2^28, i.e. 1 GiB of float32 state —
/// an 8K frame (7680 × 4320) with a bank of eight filters. Beyond it the allocations of a step
/// (state, rings, measurement buffers) outgrow a machine's memory, and a failed allocation aborts the
/// process instead of returning an error (2^31 let 40000 × 40000 through to that abort).
pub const MAX_STATES: usize = 1 << 28;

/// Largest accepted patch offset (rows or columns).
pub const MAX_PATCH_OFFSET: i64 = 64;

/// A transition patch: offsets `(dr, dc)` a target can move by in one frame (row −1 = up) with
/// their probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    offsets: Vec<(isize, isize)>,
    weights: Vec<f64>,
}

impl Patch {
    /// A patch from offsets and weights. Errors: empty, length mismatch, duplicate or too large
    /// offsets, negative/non-finite weights, weights not summing to 1 (tolerance 1e−9).
    pub fn new(offsets: Vec<(i64, i64)>, weights: Vec<f64>) -> CoreResult<Self> {
        if offsets.is_empty() {
            return Err(CoreError::value("patch", "must have at least one offset"));
        }
        if offsets.len() != weights.len() {
            return Err(CoreError::value(
                "patch",
                format!("{} offsets but {} weights", offsets.len(), weights.len()),
            ));
        }
        for (k, &(dr, dc)) in offsets.iter().enumerate() {
            // unsigned_abs: i64::MIN.abs() wraps to i64::MIN (negative) in release builds and passed
            if dr.unsigned_abs() > MAX_PATCH_OFFSET.unsigned_abs()
                || dc.unsigned_abs() > MAX_PATCH_OFFSET.unsigned_abs()
            {
                return Err(CoreError::value(
                    "patch",
                    format!("offset ({dr}, {dc}) exceeds ±{MAX_PATCH_OFFSET}"),
                ));
            }
            if offsets[..k].contains(&(dr, dc)) {
                return Err(CoreError::value(
                    "patch",
                    format!("duplicate offset ({dr}, {dc})"),
                ));
            }
        }
        for &w in &weights {
            if !w.is_finite() || w < 0.0 {
                return Err(CoreError::value(
                    "patch",
                    format!("weights must be finite and ≥ 0, got {w}"),
                ));
            }
        }
        let sum: f64 = weights.iter().sum();
        if (sum - 1.0).abs() > 1e-9 {
            return Err(CoreError::value(
                "patch",
                format!("weights must sum to 1, got {sum}"),
            ));
        }
        Ok(Self {
            offsets: offsets
                .into_iter()
                .map(|(a, b)| (a as isize, b as isize))
                .collect(),
            weights,
        })
    }

    fn equal(offsets: &[(i64, i64)]) -> Self {
        let w = 1.0 / offsets.len() as f64;
        Self {
            offsets: offsets
                .iter()
                .map(|&(a, b)| (a as isize, b as isize))
                .collect(),
            weights: vec![w; offsets.len()],
        }
    }

    /// The paper's Fig. 3 patch: stay, left, right and the three pixels above, equal weights.
    pub fn paper() -> Self {
        Self::equal(&[(0, 0), (0, -1), (0, 1), (-1, -1), (-1, 0), (-1, 1)])
    }

    /// The full 3×3 neighbourhood, equal weights.
    pub fn full() -> Self {
        let mut o = Vec::new();
        for dr in -1..=1 {
            for dc in -1..=1 {
                o.push((dr, dc));
            }
        }
        Self::equal(&o)
    }

    /// The offsets.
    pub fn offsets(&self) -> &[(isize, isize)] {
        &self.offsets
    }
    /// The weights.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
}

/// Parameters of eqs. (1)–(2) shared by the filters of a bank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HmmParams {
    /// Probability per frame that the out-of-image state enters the image (spread over N pixels).
    pub p_enter: f64,
    /// Probability per frame that a pixel state leaves to the out-of-image state.
    pub p_exit: f64,
    /// Measurement scale `s` in `b = s·y + 1`.
    pub scale: f64,
}

impl HmmParams {
    /// Validate: probabilities in [0, 1], scale finite and ≥ 0.
    pub fn validate(&self) -> CoreResult<()> {
        ensure_probability("p_enter", self.p_enter)?;
        ensure_probability("p_exit", self.p_exit)?;
        if !self.scale.is_finite() || self.scale < 0.0 {
            return Err(CoreError::value(
                "scale",
                format!("must be finite and ≥ 0, got {}", self.scale),
            ));
        }
        Ok(())
    }
}

/// Statistics of one filter of the bank after a step. With a sky mask, `i` ranges over the sky
/// pixels only (the first maximum in row-major order among them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterStats {
    /// eq. (8) statistic `max_i X̂^i` and its pixel.
    pub greedy1: f64,
    pub greedy1_peak: (usize, usize),
    /// eq. (9) statistic `max_i ζ^i` and its pixel.
    pub greedy2: f64,
    pub greedy2_peak: (usize, usize),
    /// `ln X̂^{N+1}`.
    pub log_out: f64,
}

#[derive(Debug, Clone, Copy)]
struct Partial {
    sum: f64,
    g1: f32,
    g1_idx: usize,
    g2: f32,
    g2_idx: usize,
    ok: bool,
}

impl Partial {
    const EMPTY: Partial = Partial {
        sum: 0.0,
        g1: f32::NEG_INFINITY,
        g1_idx: 0,
        g2: f32::NEG_INFINITY,
        g2_idx: 0,
        ok: true,
    };
}

/// What the sky mask leaves of a row for the rule maxima of eqs. (8)–(9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RowSky {
    /// No masked pixel (always, without a mask): the unmasked fast path.
    All,
    /// Some pixels masked: masked maxima over the sky pixels of the row.
    Part,
    /// Every pixel masked: the row takes no part in the maxima.
    NoSky,
}

/// The mask row to restrict the maxima of row `r` to: `None` = skip the row (no sky pixel),
/// `Some(None)` = the whole row is sky, `Some(Some(m))` = the sky pixels are those with `m > 0`.
#[inline]
fn rule_mask<'a>(
    mask: Option<&'a [f32]>,
    sky_rows: &[RowSky],
    r: usize,
    w: usize,
) -> Option<Option<&'a [f32]>> {
    match (sky_rows.get(r).copied().unwrap_or(RowSky::All), mask) {
        (RowSky::NoSky, _) => None,
        (RowSky::Part, Some(m)) => Some(m.get(r * w..(r + 1) * w)),
        _ => Some(None),
    }
}

/// Per-worker scratch (allocated once, reused every frame).
#[derive(Debug, Clone)]
struct GroupScratch {
    partial: Vec<Partial>,
    /// The old values of the last `up + 1` rows of this worker (all filters).
    ring: Vec<f32>,
    tmp: Vec<f32>,
    morph: Option<crate::morphology::MorphScratch>,
}

/// Where the measurement rows come from in a step.
pub(crate) enum YSource<'a, T> {
    /// A measurement image given by the caller (`H × W`, row-major).
    Given(&'a [f32]),
    /// Filled band by band by `fill(r0, r1, scratch, hat_band) -> finite`; `hat` (`H × W`)
    /// receives the hat in the frame's type, which the pass then reads as its measurement.
    Fill {
        hat: &'a mut [T],
        fill: &'a BandFill<'a, T>,
    },
}

/// A bank of HMM filters (one per patch) over `H × W` images, with fixed memory.
#[derive(Debug, Clone)]
pub struct HmmBank {
    h: usize,
    w: usize,
    patches: Vec<Patch>,
    params: HmmParams,
    /// State buffers, layout `[row][filter][col]` so a band of rows of every filter is contiguous.
    /// Updated in place, row by row; the old rows still needed are kept in per-worker ring
    /// buffers and, at the worker boundaries, in `snap`.
    state: Vec<f32>,
    /// Old rows around each worker boundary, taken before the pass: `(up + down)` rows per boundary.
    snap: Vec<f32>,
    /// Rows above (`up`) and below (`down`) a target row that its prediction reads.
    up: usize,
    down: usize,
    norm: Vec<f64>,
    log_out: Vec<f64>,
    /// Border pixels with a leak: (pixel index, L_j), per filter.
    leak: Vec<Vec<(usize, f64)>>,
    mask: Option<Vec<f32>>,
    /// Per row: whether it has sky pixels / masked pixels (empty without a mask).
    sky_rows: Vec<RowSky>,
    /// The region of the rule maxima when it differs from `mask` (None: the maxima use `mask`).
    search: Option<(Vec<f32>, Vec<RowSky>)>,
    /// `(1 − p_exit)·n_k·w_m` per filter and cell (recomputed each step, preallocated).
    coef: Vec<Vec<f32>>,
    beta: Vec<f32>,
    band_rows: usize,
    group_rows: usize,
    scratch: Vec<GroupScratch>,
    stats: Vec<FilterStats>,
    rules: bool,
    /// Instruction-set level of the kernels (None: [`crate::simd::active`] at each step).
    level: Option<crate::simd::Level>,
    /// The second state buffer of [`HmmBank::shift`] (kept between calls: no allocation per shift).
    shift_src: Vec<f32>,
}

/// Sum of a slice in f64, computed as f32 lanes over blocks of 64 (error ~8 ulp per block).
///
/// Bit for bit [`sum_f64_blocks`] (the first form, kept as the reference): eight blocks at a time,
/// each block's lanes and its f64 sum in the very same order, but the eight blocks' chains of
/// dependent adds side by side instead of one after the other; the blocks' sums are then added to
/// the total in block order.
#[inline(always)]
fn sum_f64(x: &[f32]) -> f64 {
    let mut total = 0.0f64;
    let groups = x.chunks_exact(8 * 64);
    let rest = groups.remainder();
    for g in groups {
        let mut lanes = [[0.0f32; 8]; 8];
        for (b, lb) in lanes.iter_mut().enumerate() {
            let block = &g[b * 64..(b + 1) * 64];
            for ch in block.chunks_exact(8) {
                for (l, &v) in lb.iter_mut().zip(ch) {
                    *l += v;
                }
            }
        }
        let mut s = [0.0f64; 8];
        for j in 0..8 {
            for (sb, lb) in s.iter_mut().zip(&lanes) {
                *sb += lb[j] as f64;
            }
        }
        for sb in s {
            total += sb;
        }
    }
    // the last blocks (fewer than eight, the last one possibly short) one after the other
    sum_f64_blocks_from(rest, total)
}

/// The first form of [`sum_f64`]: blocks of 64 one after the other.
#[cfg_attr(not(test), allow(dead_code))]
#[inline(always)]
fn sum_f64_blocks(x: &[f32]) -> f64 {
    sum_f64_blocks_from(x, 0.0)
}

/// [`sum_f64_blocks`] added block by block to `total`.
#[inline(always)]
fn sum_f64_blocks_from(x: &[f32], mut total: f64) -> f64 {
    for block in x.chunks(64) {
        let mut lanes = [0.0f32; 8];
        let chunks = block.chunks_exact(8);
        let rest = chunks.remainder();
        for ch in chunks {
            for (l, &v) in lanes.iter_mut().zip(ch) {
                *l += v;
            }
        }
        let mut s = 0.0f64;
        for &l in &lanes {
            s += l as f64;
        }
        for &v in rest {
            s += v as f64;
        }
        total += s;
    }
    total
}

/// Sum of a slice in f64 over 8 lanes (vectorises; the serial sum is a chain of dependent adds).
#[inline(always)]
fn lane_sum_f64(x: &[f32]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let rest = chunks.remainder();
    for ch in chunks {
        for (l, &v) in lanes.iter_mut().zip(ch) {
            *l += v as f64;
        }
    }
    lanes.iter().sum::<f64>() + rest.iter().map(|&v| v as f64).sum::<f64>()
}

/// Row `r` of the bilinear shift in one pass: the result of [`shift_row`] bit for bit (source row
/// `q` is `src[q·stride + first..][..w]`: one filter of the bank's interleaved state). The two
/// source rows `r − iy` and `r − iy − 1`, moved by `ix` with zeros outside the image, are laid out
/// in `pad` (`2·(w + 1)` entries: `A[c + 1] = src[r − iy][c − ix]` for `c ∈ −1..w`, then `B` the same
/// for row `r − iy − 1`), and `out[c] = ((w₀·A[c+1] + w₁·A[c]) + w₂·B[c+1]) + w₃·B[c]`: the terms of
/// [`shift_row`] in its order, where a term it skips (zero weight, source outside the image) is an
/// exact `+ 0` (the state is finite and ≥ 0), and its first `0 + w₀·v` is `w₀·v`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shift_row_fused(
    src: &[f32],
    (stride, first): (usize, usize),
    h: usize,
    w: usize,
    r: usize,
    iy: i64,
    ix: i64,
    terms: &[(f32, i64, i64); 4],
    pad: &mut [f32],
    out: &mut [f32],
) {
    let (pa, pb) = pad.split_at_mut(w + 1);
    for (p, dr) in [(&mut *pa, 0i64), (&mut *pb, 1)] {
        // p[j] = src[sr][j − 1 − ix] for j in 0..=w (c = j − 1), zero outside
        p.fill(0.0);
        let sr = r as i64 - iy - dr;
        if sr < 0 || sr >= h as i64 {
            continue;
        }
        let off = ix + 1; // p[j] reads source column j − off
        let j_lo = off.max(0);
        let j_hi = (w as i64 + off).min(w as i64 + 1);
        if j_lo >= j_hi {
            continue;
        }
        let (j_lo, j_hi) = (j_lo as usize, j_hi as usize);
        let s_lo = (j_lo as i64 - off) as usize;
        let q0 = sr as usize * stride + first;
        let srow = &src[q0..q0 + w];
        p[j_lo..j_hi].copy_from_slice(&srow[s_lo..s_lo + (j_hi - j_lo)]);
    }
    let (w0, w1, w2, w3) = (terms[0].0, terms[1].0, terms[2].0, terms[3].0);
    for ((((o, &a1), &a0), &b1), &b0) in out
        .iter_mut()
        .zip(&pa[1..])
        .zip(&pa[..w])
        .zip(&pb[1..])
        .zip(&pb[..w])
    {
        *o = ((w0 * a1 + w1 * a0) + w2 * b1) + w3 * b0;
    }
}

/// Row `r` of the bilinear shift (gather form of [`crate::motion::shift_bilinear`]): `out[c] =
/// Σ_k w_k·src[r − iy − dr_k][c − ix − dc_k]`, terms in order, zero weights and sources outside the
/// image skipped (they add exactly 0). The reference of [`shift_row_fused`].
#[allow(clippy::too_many_arguments)]
#[cfg(test)]
fn shift_row(
    src: &[f32],
    h: usize,
    w: usize,
    r: usize,
    iy: i64,
    ix: i64,
    terms: &[(f32, i64, i64); 4],
    out: &mut [f32],
) {
    out.fill(0.0);
    for &(wk, dr, dc) in terms {
        if wk == 0.0 {
            continue;
        }
        let sr = r as i64 - iy - dr;
        if sr < 0 || sr >= h as i64 {
            continue;
        }
        let off = ix + dc; // out column c reads source column c − off
        let c_lo = off.max(0);
        let c_hi = (w as i64 + off).min(w as i64);
        if c_lo >= c_hi {
            continue;
        }
        let (c_lo, c_hi) = (c_lo as usize, c_hi as usize);
        let s_lo = (c_lo as i64 - off) as usize;
        let srow = &src[sr as usize * w + s_lo..sr as usize * w + s_lo + (c_hi - c_lo)];
        for (o, &v) in out[c_lo..c_hi].iter_mut().zip(srow) {
            *o += wk * v;
        }
    }
}

fn log_sum_exp(terms: &[f64]) -> f64 {
    let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + terms.iter().map(|&t| (t - m).exp()).sum::<f64>().ln()
}

/// A boolean region (row-major, `true` = in) as f32 0/1 with its row classification; `what` names
/// the argument in errors (wrong length, no pixel selected).
fn region(
    what: &str,
    m: &[bool],
    height: usize,
    width: usize,
) -> CoreResult<(Vec<f32>, Vec<RowSky>)> {
    if m.len() != height * width {
        return Err(CoreError::shape(
            what,
            format!("has {} pixels, the frame has {height}x{width}", m.len()),
        ));
    }
    if !m.iter().any(|&b| b) {
        return Err(CoreError::value(what, "selects no pixel"));
    }
    let v: Vec<f32> = m.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect();
    let rows = v
        .chunks(width)
        .map(|row: &[f32]| {
            let sky = row.iter().filter(|&&x| x > 0.0).count();
            if sky == width {
                RowSky::All
            } else if sky == 0 {
                RowSky::NoSky
            } else {
                RowSky::Part
            }
        })
        .collect();
    Ok((v, rows))
}

impl HmmBank {
    /// A bank of filters, one per patch, over `height × width` images, initialised to π = 1/(N+1).
    /// `mask` (row-major, `true` = sky) gives `b = 1` outside the sky and restricts the maxima of
    /// eq. (8) and eq. (9) (and their peaks) to the sky pixels; the recursion eqs. (1)–(2) still runs
    /// over all N + 1 states. Errors: a mask of the wrong length, or one that selects no pixel.
    pub fn new(
        height: usize,
        width: usize,
        patches: Vec<Patch>,
        params: HmmParams,
        mask: Option<&[bool]>,
    ) -> CoreResult<Self> {
        if height == 0 || width == 0 {
            return Err(CoreError::shape(
                "shape",
                format!("must be non-empty, got {height}x{width}"),
            ));
        }
        let n = height
            .checked_mul(width)
            .ok_or_else(|| CoreError::shape("shape", "too large"))?;
        if patches.is_empty() {
            return Err(CoreError::value(
                "patch",
                "a filter bank needs at least one patch",
            ));
        }
        if n.checked_mul(patches.len()).is_none_or(|t| t > MAX_STATES) {
            return Err(CoreError::shape(
                "shape",
                format!(
                    "{height}x{width} with {} filters exceeds {MAX_STATES} states",
                    patches.len()
                ),
            ));
        }
        params.validate()?;
        let (mask, sky_rows) = match mask {
            None => (None, Vec::new()),
            Some(m) => {
                let (m, rows) = region("mask", m, height, width)?;
                (Some(m), rows)
            }
        };
        let f = patches.len();
        let leak = patches
            .iter()
            .map(|p| {
                let mut v = Vec::new();
                for r in 0..height {
                    for c in 0..width {
                        let mut l = 0.0;
                        for (&(dr, dc), &wt) in p.offsets.iter().zip(&p.weights) {
                            let rr = r as isize + dr;
                            let cc = c as isize + dc;
                            if rr < 0 || cc < 0 || rr >= height as isize || cc >= width as isize {
                                l += wt;
                            }
                        }
                        if l > 0.0 {
                            v.push((r * width + c, l));
                        }
                    }
                }
                v
            })
            .collect();
        let band_rows = crate::morphology::band_rows_for(width * f, height)
            .clamp(8, 64)
            .min(height);
        // target row r reads old rows r − dr: `up` rows above (dr > 0), `down` below (dr < 0)
        let up = patches
            .iter()
            .flat_map(|p| p.offsets.iter().map(|o| o.0))
            .max()
            .unwrap_or(0)
            .max(0) as usize;
        let down = patches
            .iter()
            .flat_map(|p| p.offsets.iter().map(|o| -o.0))
            .max()
            .unwrap_or(0)
            .max(0) as usize;
        let threads = rayon::current_num_threads().max(1);
        // a worker's rows must cover the rows its neighbours read (else one group only)
        let n_groups_target = (2 * threads).min(height / up.max(down).max(1)).max(1);
        let group_rows = height.div_ceil(n_groups_target);
        let n_groups = height.div_ceil(group_rows);
        let scratch = (0..n_groups)
            .map(|_| GroupScratch {
                partial: vec![Partial::EMPTY; f],
                ring: vec![0.0; (up + 1) * f * width],
                tmp: vec![0.0; 2 * width],
                morph: None,
            })
            .collect();
        let mut bank = Self {
            h: height,
            w: width,
            coef: patches.iter().map(|p| vec![0.0; p.offsets.len()]).collect(),
            beta: vec![0.0; f],
            patches,
            params,
            state: vec![0.0; n * f],
            snap: vec![0.0; n_groups * (up + down) * f * width],
            up,
            down,
            norm: vec![0.0; f],
            log_out: vec![0.0; f],
            leak,
            mask,
            sky_rows,
            search: None,
            band_rows,
            group_rows,
            scratch,
            stats: vec![
                FilterStats {
                    greedy1: 0.0,
                    greedy1_peak: (0, 0),
                    greedy2: 0.0,
                    greedy2_peak: (0, 0),
                    log_out: 0.0
                };
                f
            ],
            rules: true,
            level: None,
            shift_src: Vec::new(),
        };
        bank.reset();
        Ok(bank)
    }

    /// The bank with its rule maxima of eqs. (8)–(9) (and their peaks) restricted to `search`
    /// (row-major, `true` = searched) instead of the evidence mask; `None` = the evidence mask (or
    /// the whole image without one). The evidence (`b`) and the recursion are unchanged; the bank is
    /// reset to π. Errors: wrong length, or a region that selects no pixel.
    pub fn with_search_mask(mut self, search: Option<&[bool]>) -> CoreResult<Self> {
        self.search = match search {
            None => None,
            Some(m) => Some(region("search_mask", m, self.h, self.w)?),
        };
        self.reset();
        Ok(self)
    }

    /// The region of the rule maxima: the search mask if set, else the evidence mask.
    fn rule_region(&self) -> (Option<&[f32]>, &[RowSky]) {
        match &self.search {
            Some((m, rows)) => (Some(m.as_slice()), rows.as_slice()),
            None => (self.mask.as_deref(), &self.sky_rows),
        }
    }

    /// Back to the initial condition π^i = 1/(N+1).
    pub fn reset(&mut self) {
        let n = (self.h * self.w) as f64;
        self.state.fill(1.0);
        self.norm.fill(1.0 / (n + 1.0));
        self.log_out.fill(-(n + 1.0).ln());
        let pi = 1.0 / (n + 1.0);
        let ((g1r, g1c), (g2r, g2c), g2_cells) = self.initial_peaks();
        for s in &mut self.stats {
            *s = FilterStats {
                greedy1: pi,
                greedy1_peak: (g1r, g1c),
                greedy2: pi * (2.0 - g2_cells as f64),
                greedy2_peak: (g2r, g2c),
                log_out: -(n + 1.0).ln(),
            };
        }
    }

    /// The eq. (8) and eq. (9) peaks of the uniform initial condition π over the sky pixels: the
    /// first sky pixel, and the first sky pixel with the fewest in-image 3×3 cells (ζ = π·(2 − cells)
    /// under zero padding), returned with that cell count.
    fn initial_peaks(&self) -> ((usize, usize), (usize, usize), usize) {
        let (h, w) = (self.h, self.w);
        let span = |i: usize, len: usize| 1 + usize::from(i > 0) + usize::from(i + 1 < len);
        let mut g1 = None;
        let mut g2 = ((0, 0), usize::MAX);
        for r in 0..h {
            let (sm, srows) = self.rule_region();
            let m = rule_mask(sm, srows, r, w);
            let Some(m) = m else { continue };
            for c in 0..w {
                if m.is_some_and(|m| m.get(c).is_none_or(|&v| v <= 0.0)) {
                    continue;
                }
                g1.get_or_insert((r, c));
                let cells = span(r, h) * span(c, w);
                if cells < g2.1 {
                    g2 = ((r, c), cells);
                }
            }
        }
        (g1.unwrap_or((0, 0)), g2.0, g2.1.min(9))
    }

    /// Image shape `(H, W)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.h, self.w)
    }
    /// Number of filters.
    pub fn n_filters(&self) -> usize {
        self.patches.len()
    }
    /// The patches.
    pub fn patches(&self) -> &[Patch] {
        &self.patches
    }
    /// The parameters.
    pub fn params(&self) -> HmmParams {
        self.params
    }
    /// Whether the rule statistics are computed in the pass (default true).
    /// Pin the kernels to an instruction-set level (`None`: [`crate::simd::active`] at each step);
    /// every level gives the same result bit for bit.
    pub fn set_simd_level(&mut self, level: Option<crate::simd::Level>) {
        self.level = level;
    }

    pub fn set_rules(&mut self, on: bool) {
        self.rules = on;
    }
    /// Attach per-worker morphology scratch (used by the detector).
    pub(crate) fn attach_morph(&mut self, plan: &crate::morphology::MorphPlan) {
        for g in &mut self.scratch {
            g.morph = Some(plan.scratch(self.band_rows));
        }
    }

    /// `ln X̂^{N+1}` of filter `f`.
    pub fn log_out(&self, f: usize) -> f64 {
        self.log_out.get(f).copied().unwrap_or(f64::NAN)
    }
    /// The statistics of the last step of each filter.
    pub fn stats(&self) -> &[FilterStats] {
        &self.stats
    }

    /// The normalised pixel posterior `X̂^i` of filter `f` (row-major, length N), written into `out`.
    pub fn posterior_into(&self, f: usize, out: &mut [f32]) -> CoreResult<()> {
        if f >= self.n_filters() {
            return Err(CoreError::value(
                "filter",
                format!("index {f} out of range (bank of {})", self.n_filters()),
            ));
        }
        if out.len() != self.h * self.w {
            return Err(CoreError::shape("out", "wrong length"));
        }
        let (nf, w) = (self.n_filters(), self.w);
        let norm = self.norm[f];
        let level = self.level.unwrap_or_else(crate::simd::active);
        let state = &self.state;
        // rows in parallel, element-wise: the same values whatever the split
        out.par_chunks_mut(w).enumerate().for_each(|(r, orow)| {
            let src = &state[(r * nf + f) * w..(r * nf + f + 1) * w];
            crate::simd::dispatch_at(
                level,
                #[inline(always)]
                || {
                    for (o, &u) in orow.iter_mut().zip(src) {
                        *o = (u as f64 * norm) as f32;
                    }
                },
            )
        });
        Ok(())
    }

    /// Move every filter's pixel posterior by `(dy, dx)` pixels (rows down, columns right) with the
    /// mass-conserving bilinear shift of [`crate::motion::shift_bilinear`]; the mass carried out of
    /// the image goes to the out-of-image state, so `Σ_i X̂^i + X̂^{N+1} = 1` still holds. Called
    /// between two steps to compensate camera motion before the prediction of eq. (1). A zero shift
    /// changes nothing; on error (non-finite or absurd shift) the state is unchanged.
    pub fn shift(&mut self, dy: f64, dx: f64) -> CoreResult<()> {
        let (h, w, nf) = (self.h, self.w, self.n_filters());
        crate::motion::check_shift(dy, dx)?;
        if dy == 0.0 && dx == 0.0 {
            return Ok(());
        }
        // the gather form of crate::motion::shift_bilinear, row slice by row slice (same
        // arithmetic in the same order: the same result bit for bit, tested), rows in parallel
        let split = |d: f64| {
            let i = d.floor();
            (i as i64, (d - i) as f32)
        };
        let (iy, fy) = split(dy);
        let (ix, fx) = split(dx);
        let terms = [
            ((1.0 - fy) * (1.0 - fx), 0i64, 0i64),
            ((1.0 - fy) * fx, 0, 1),
            (fy * (1.0 - fx), 1, 0),
            (fy * fx, 1, 1),
        ];
        let level = self.level.unwrap_or_else(crate::simd::active);
        // the shifted state goes into a second buffer, swapped in at the end (no copy of the old
        // state); per row, the source row's mass and the new row's mass, added in row order
        // (deterministic whatever the split of the work)
        let mut next = std::mem::take(&mut self.shift_src);
        next.resize(self.state.len(), 0.0);
        let mut row_sums: Vec<(f64, f64)> = Vec::with_capacity(h);
        for f in 0..nf {
            let state = &self.state;
            next.par_chunks_mut(nf * w)
                .enumerate()
                .map_init(
                    || vec![0.0f32; 2 * (w + 1)],
                    |pad, (r, block)| {
                        let out = &mut block[f * w..(f + 1) * w];
                        let own = &state[(r * nf + f) * w..(r * nf + f + 1) * w];
                        crate::simd::dispatch_at(
                            level,
                            #[inline(always)]
                            || {
                                let before = lane_sum_f64(own);
                                shift_row_fused(
                                    state,
                                    (nf * w, f * w),
                                    h,
                                    w,
                                    r,
                                    iy,
                                    ix,
                                    &terms,
                                    pad,
                                    out,
                                );
                                (before, lane_sum_f64(out))
                            },
                        )
                    },
                )
                .collect_into_vec(&mut row_sums);
            let before: f64 = row_sums.iter().map(|s| s.0).sum();
            let after: f64 = row_sums.iter().map(|s| s.1).sum();
            let lost = (before - after).max(0.0) * self.norm[f];
            if lost > 0.0 {
                let p_out = (self.log_out[f].exp() + lost).min(1.0);
                self.log_out[f] = p_out.ln();
            }
        }
        std::mem::swap(&mut self.state, &mut next);
        self.shift_src = next;
        Ok(())
    }

    /// The shift as it was first written (per filter through [`crate::motion::shift_bilinear`]):
    /// the reference of the tests of [`HmmBank::shift`].
    #[cfg(test)]
    fn shift_reference(&mut self, dy: f64, dx: f64) -> CoreResult<()> {
        let (h, w, nf) = (self.h, self.w, self.n_filters());
        crate::motion::check_shift(dy, dx)?;
        if dy == 0.0 && dx == 0.0 {
            return Ok(());
        }
        let mut src = vec![0.0f32; h * w];
        let mut dst = vec![0.0f32; h * w];
        for f in 0..nf {
            for r in 0..h {
                let row = (r * nf + f) * w;
                src[r * w..(r + 1) * w].copy_from_slice(&self.state[row..row + w]);
            }
            let lost = crate::motion::shift_bilinear(&src, h, w, dy, dx, &mut dst)? * self.norm[f];
            for r in 0..h {
                let row = (r * nf + f) * w;
                self.state[row..row + w].copy_from_slice(&dst[r * w..(r + 1) * w]);
            }
            if lost > 0.0 {
                let p_out = (self.log_out[f].exp() + lost).min(1.0);
                self.log_out[f] = p_out.ln();
            }
        }
        Ok(())
    }

    /// One step of eqs. (1)–(2) on a measurement image `y` (`H × W`, row-major, grey levels ≥ 0).
    pub fn step(&mut self, y: &[f32]) -> CoreResult<&[FilterStats]> {
        if y.len() != self.h * self.w {
            return Err(CoreError::shape(
                "y",
                format!("has {} pixels, expected {}x{}", y.len(), self.h, self.w),
            ));
        }
        self.step_with(YSource::<f32>::Given(y))?;
        Ok(&self.stats)
    }

    /// The fused pass. Inputs are validated before the state is touched (the caller checks frames
    /// for NaN; given measurements are checked here), so on error the state is left unchanged.
    pub(crate) fn step_with<T: Pixel>(&mut self, src: YSource<'_, T>) -> CoreResult<()> {
        if let YSource::Given(y) = &src {
            // parallel, branch-free (vectorises): NaN fails `v >= 0`, +inf fails `v <= MAX`
            #[allow(clippy::manual_range_contains)]
            let good = y.par_chunks(1 << 16).all(|c| {
                c.iter()
                    .fold(true, |acc, &v| acc & (v >= 0.0) & (v <= f32::MAX))
            });
            if !good {
                return Err(CoreError::value("y", "measurements must be finite and ≥ 0"));
            }
        }
        let n = (self.h * self.w) as f64;
        let p = self.params;
        let nf = self.n_filters();
        for f in 0..nf {
            let alpha = (1.0 - p.p_exit) * self.norm[f];
            for (c, &w) in self.coef[f].iter_mut().zip(&self.patches[f].weights) {
                *c = (alpha * w) as f32;
            }
            self.beta[f] = (p.p_enter / n * self.log_out[f].exp()) as f32;
        }
        // out-of-image inflow from the border (eq. (1), row N+1) needs the old state: before the pass
        let w = self.w;
        for f in 0..nf {
            let mut leak = 0.0f64;
            for &(j, l) in &self.leak[f] {
                let (r, c) = (j / w, j % w);
                leak += self.state[(r * nf + f) * w + c] as f64 * l;
            }
            self.stats[f].log_out = leak; // scratch: read back below
        }
        // old rows around every worker boundary
        let gr = self.group_rows;
        let (up, down) = (self.up, self.down);
        let row_len = nf * w;
        for g in 1..self.scratch.len() {
            let g0 = g * gr;
            let base = g * (up + down) * row_len;
            for q in g0.saturating_sub(up)..(g0 + down).min(self.h) {
                let slot = base + (q + up - g0) * row_len;
                self.snap[slot..slot + row_len]
                    .copy_from_slice(&self.state[q * row_len..(q + 1) * row_len]);
            }
        }
        // field-wise borrows: `state` and `scratch` are borrowed mutably below
        let (search, search_rows) = match &self.search {
            Some((m, rows)) => (Some(m.as_slice()), rows.as_slice()),
            None => (self.mask.as_deref(), self.sky_rows.as_slice()),
        };
        let ctx = Ctx {
            up,
            snap: &self.snap,
            n_groups: self.scratch.len(),
            h: self.h,
            w: self.w,
            nf,
            patches: &self.patches,
            coef: &self.coef,
            beta: &self.beta,
            scale: p.scale as f32,
            mask: self.mask.as_deref(),
            sky_rows: &self.sky_rows,
            search,
            search_rows,
            band_rows: self.band_rows,
            rules: self.rules,
            check_y: matches!(src, YSource::Given(_)),
            level: self.level.unwrap_or_else(crate::simd::active),
        };
        let chunk = gr * nf * self.w;
        match src {
            YSource::Given(y) => {
                self.state
                    .par_chunks_mut(chunk)
                    .zip(self.scratch.par_iter_mut())
                    .enumerate()
                    .for_each(|(g, (next, gs))| {
                        let g0 = g * gr;
                        let g1 = (g0 + gr).min(ctx.h);
                        group_pass(&ctx, next, &y[g0 * w..g1 * w], g, g0, g1, gs);
                    });
            }
            YSource::Fill { hat, fill } => {
                if hat.len() != self.h * self.w {
                    return Err(CoreError::shape(
                        "y",
                        "measurement buffer has the wrong size",
                    ));
                }
                self.state
                    .par_chunks_mut(chunk)
                    .zip(self.scratch.par_iter_mut())
                    .zip(hat.par_chunks_mut(gr * w))
                    .enumerate()
                    .for_each(|(g, ((next, gs), hat))| {
                        let g0 = g * gr;
                        let g1 = (g0 + gr).min(ctx.h);
                        group_pass_fill(&ctx, next, hat, fill, g, g0, g1, gs);
                    });
            }
        }
        // merge partials
        let ok = self.scratch.iter().all(|g| g.partial.iter().all(|p| p.ok));
        if !ok {
            return Err(if ctx.check_y {
                CoreError::value("y", "measurements must be finite and ≥ 0")
            } else {
                CoreError::value("frame", "contains NaN or infinite pixels")
            });
        }
        let mut tmp = std::mem::take(&mut self.scratch[0].tmp);
        for f in 0..nf {
            let mut sum = 0.0;
            let mut g1 = (f32::NEG_INFINITY, 0usize);
            let mut g2 = (f32::NEG_INFINITY, 0usize);
            for gs in &self.scratch {
                let pt = gs.partial[f];
                sum += pt.sum;
                better(&mut g1, (pt.g1, pt.g1_idx));
                better(&mut g2, (pt.g2, pt.g2_idx));
            }
            if self.rules {
                // eq. (9) on the rows at group boundaries (their neighbours lie in other groups)
                for g in 0..self.scratch.len() {
                    let g0 = g * gr;
                    let g1r = (g0 + gr).min(self.h);
                    let mut rows = [usize::MAX; 2];
                    if g0 != 0 {
                        rows[0] = g0;
                    }
                    if g1r != self.h && g1r - 1 != rows[0] {
                        rows[1] = g1r - 1;
                    }
                    for r in rows.into_iter().filter(|&r| r != usize::MAX) {
                        // eq. (9)'s maximum over the row's sky pixels (none: skip the row)
                        let (sm, srows) = self.rule_region();
                        let Some(sky) = rule_mask(sm, srows, r, w) else {
                            continue;
                        };
                        let row = |rr: usize| &self.state[(rr * nf + f) * w..(rr * nf + f + 1) * w];
                        let above = if r > 0 { Some(row(r - 1)) } else { None };
                        let below = if r + 1 < self.h {
                            Some(row(r + 1))
                        } else {
                            None
                        };
                        if let Some((v, c)) =
                            greedy2_row(above, row(r), below, &mut tmp, f32::NEG_INFINITY, sky)
                        {
                            better(&mut g2, (v, r * w + c));
                        }
                    }
                }
            }
            // out-of-image state, eq. (1) row N+1, in log form
            let lo = self.log_out[f];
            let leak = self.stats[f].log_out; // computed before the pass
            let terms = [
                (1.0 - p.p_enter).ln() + lo,
                (p.p_exit * (-lo.exp_m1()).max(0.0)).ln(),
                ((1.0 - p.p_exit) * self.norm[f] * leak).ln(),
            ];
            let log_pred_out = log_sum_exp(&terms);
            let s_total = sum + log_pred_out.exp();
            let norm = 1.0 / s_total;
            self.norm[f] = norm;
            // ≤ 0 in exact arithmetic; clamp the rounding so that 1 − X̂^{N+1} = −expm1(ℓ) stays ≥ 0
            self.log_out[f] = (log_pred_out - s_total.ln()).min(0.0);
            let to_rc = |i: usize| (i / w, i % w);
            self.stats[f] = FilterStats {
                greedy1: g1.0 as f64 * norm,
                greedy1_peak: to_rc(g1.1),
                greedy2: g2.0 as f64 * norm,
                greedy2_peak: to_rc(g2.1),
                log_out: self.log_out[f],
            };
        }
        self.scratch[0].tmp = tmp;
        Ok(())
    }
}

/// Patches with at most this many cells use the fused, unrolled kernel.
const MAX_FAST_CELLS: usize = 9;

struct KernelArgs<'a, Y> {
    srcs: &'a [&'a [f32]],
    coef: &'a [f32],
    beta: f32,
    scale: f32,
    /// The measurement in the frame's type (u8 / u16 / f32; the conversion to f32 is exact).
    y: &'a [Y],
    mask: Option<&'a [f32]>,
}

/// eq. (1) for a run of interior pixels: `out[c] = (β + Σ_m coef_m·src_m[c]) · (s·y[c]·mask[c] + 1)`,
/// with the number of cells a compile-time constant so the loop is unrolled and vectorised.
/// Single-loop kernel for a fixed number of cells with named, equal-length source slices (so the
/// bounds checks vanish and the loop vectorises), followed by the lane-wise sum/max pass.
macro_rules! fixed_kernel {
    ($name:ident, $s0:ident 0, $s1:ident 1, $($s:ident $k:literal),+) => {
        #[inline(always)]
        fn $name<Y: Pixel>(a: &KernelArgs<'_, Y>, out: &mut [f32]) -> (f64, f32) {
            let n = out.len();
            let y = &a.y[..n];
            let $s0 = &a.srcs[0][..n];
            let $s1 = &a.srcs[1][..n];
            $(let $s = &a.srcs[$k][..n];)+
            let cf: [f32; 9] = std::array::from_fn(|k| a.coef.get(k).copied().unwrap_or(0.0));
            let (beta, sc) = (a.beta, a.scale);
            let equal = a.coef.iter().all(|&c| c == cf[0]);
            // (the sums start from the first source, not from 0.0: the same bits, since the state
            // is never −0 — every stored value is (β + Σ c·x)·b with β > 0, or a shift's +0 fill)
            // the first cell weighted apart, the others equal: the paper profile's Fig. 3 patch
            // with p_stay (stay first, the five moves sharing 1 − p_stay) — add the five, multiply
            // once (two products a pixel instead of six)
            let stay = !equal && a.coef[1..].iter().all(|&c| c == cf[1]);
            match a.mask {
                // equal weights (the paper's and the full patch): add the sources, multiply once
                None if equal => {
                    let c0 = cf[0];
                    for c in 0..n {
                        let acc = beta + c0 * ($s0[c] + $s1[c] $(+ $s[c])+);
                        out[c] = acc * (sc * y[c].to_f32() + 1.0);
                    }
                }
                None if stay => {
                    let (c0, c1) = (cf[0], cf[1]);
                    for c in 0..n {
                        let acc = beta + c0 * $s0[c] + c1 * ($s1[c] $(+ $s[c])+);
                        out[c] = acc * (sc * y[c].to_f32() + 1.0);
                    }
                }
                None => {
                    for c in 0..n {
                        let acc = beta + cf[0] * $s0[c] + cf[1] * $s1[c] $(+ cf[$k] * $s[c])+;
                        out[c] = acc * (sc * y[c].to_f32() + 1.0);
                    }
                }
                Some(m) if equal => {
                    let (m, c0) = (&m[..n], cf[0]);
                    for c in 0..n {
                        let acc = beta + c0 * ($s0[c] + $s1[c] $(+ $s[c])+);
                        out[c] = acc * (sc * y[c].to_f32() * m[c] + 1.0);
                    }
                }
                Some(m) if stay => {
                    let (m, c0, c1) = (&m[..n], cf[0], cf[1]);
                    for c in 0..n {
                        let acc = beta + c0 * $s0[c] + c1 * ($s1[c] $(+ $s[c])+);
                        out[c] = acc * (sc * y[c].to_f32() * m[c] + 1.0);
                    }
                }
                Some(m) => {
                    let m = &m[..n];
                    for c in 0..n {
                        let acc = beta + cf[0] * $s0[c] + cf[1] * $s1[c] $(+ cf[$k] * $s[c])+;
                        out[c] = acc * (sc * y[c].to_f32() * m[c] + 1.0);
                    }
                }
            }
            (sum_f64(out), row_max(out))
        }
    };
}
fixed_kernel!(kernel6, s0 0, s1 1, s2 2, s3 3, s4 4, s5 5);
fixed_kernel!(kernel9, s0 0, s1 1, s2 2, s3 3, s4 4, s5 5, s6 6, s7 7, s8 8);

/// Returns the run's sum (f64) and maximum.
#[inline(always)]
fn fused_kernel<Y: Pixel>(a: &KernelArgs<'_, Y>, out: &mut [f32]) -> (f64, f32) {
    match a.srcs.len() {
        6 => return kernel6(a, out),
        9 => return kernel9(a, out),
        _ => {}
    }
    macro_rules! dispatch {
        ($($k:literal)*) => {
            match (a.srcs.len(), a.mask) {
                $(
                    ($k, None) => kernel_k::<Y, $k, false>(a, out),
                    ($k, Some(_)) => kernel_k::<Y, $k, true>(a, out),
                )*
                _ => (0.0, f32::NEG_INFINITY),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9)
}

/// Columns per block of the fused kernel (the block's accumulators stay in L1).
const BLOCK: usize = 64;

#[inline(always)]
fn kernel_k<Y: Pixel, const K: usize, const MASK: bool>(
    a: &KernelArgs<'_, Y>,
    out: &mut [f32],
) -> (f64, f32) {
    let n = out.len();
    let (beta, s) = (a.beta, a.scale);
    let equal = a.coef.iter().all(|&c| c == a.coef[0]);
    let mut total = 0.0f64;
    let mut maxl = [f32::NEG_INFINITY; LANES];
    let mut acc = [0.0f32; BLOCK];
    let mut c0 = 0;
    while c0 < n {
        let len = BLOCK.min(n - c0);
        let acc = &mut acc[..len];
        // Σ_m coef_m · src_m over the block (shifted-slice passes: each one vectorises)
        if equal {
            // equal weights (the paper's patch): sum the sources, multiply once
            acc.copy_from_slice(&a.srcs[0][c0..c0 + len]);
            for src in &a.srcs[1..K] {
                for (o, &v) in acc.iter_mut().zip(&src[c0..c0 + len]) {
                    *o += v;
                }
            }
            let cf = a.coef[0];
            for o in acc.iter_mut() {
                *o = beta + cf * *o;
            }
        } else {
            acc.fill(beta);
            for (src, &cf) in a.srcs[..K].iter().zip(a.coef) {
                for (o, &v) in acc.iter_mut().zip(&src[c0..c0 + len]) {
                    *o += cf * v;
                }
            }
        }
        // × b = s·y·mask + 1, store, and the block's sum and max in lanes
        let y = &a.y[c0..c0 + len];
        let dst = &mut out[c0..c0 + len];
        match a.mask {
            Some(m) if MASK => {
                for ((o, &yv), &mv) in acc.iter_mut().zip(y).zip(&m[c0..c0 + len]) {
                    *o *= s * yv.to_f32() * mv + 1.0;
                }
            }
            _ => {
                for (o, &yv) in acc.iter_mut().zip(y) {
                    *o *= s * yv.to_f32() + 1.0;
                }
            }
        }
        dst.copy_from_slice(acc);
        let mut suml = [0.0f32; LANES];
        let chunks = acc.chunks_exact(LANES);
        let rest = chunks.remainder();
        for ch in chunks {
            for ((sl, ml), &v) in suml.iter_mut().zip(maxl.iter_mut()).zip(ch) {
                *sl += v;
                *ml = if v > *ml { v } else { *ml };
            }
        }
        let mut bs: f64 = suml.iter().map(|&x| x as f64).sum();
        for &v in rest {
            bs += v as f64;
            maxl[0] = if v > maxl[0] { v } else { maxl[0] };
        }
        total += bs;
        c0 += len;
    }
    let mx = maxl
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, |x, v| if v > x { v } else { x });
    (total, mx)
}

/// Keep the larger value; on ties the lower index (first in row-major order).
fn better(best: &mut (f32, usize), cand: (f32, usize)) {
    if cand.0 > best.0 || (cand.0 == best.0 && cand.1 < best.1) {
        *best = cand;
    }
}

struct Ctx<'a> {
    /// Rows above a target row that its prediction reads (see [`HmmBank::up`]).
    up: usize,
    /// Old rows around the worker boundaries.
    snap: &'a [f32],
    n_groups: usize,
    h: usize,
    w: usize,
    nf: usize,
    patches: &'a [Patch],
    coef: &'a [Vec<f32>],
    beta: &'a [f32],
    scale: f32,
    mask: Option<&'a [f32]>,
    /// Per row: sky / masked pixels (empty without a mask), see [`rule_mask`].
    sky_rows: &'a [RowSky],
    /// The region of the rule maxima and its rows (the evidence mask unless a search mask is set).
    search: Option<&'a [f32]>,
    search_rows: &'a [RowSky],
    band_rows: usize,
    rules: bool,
    check_y: bool,
    level: crate::simd::Level,
}

#[allow(clippy::too_many_arguments)]
fn group_pass_fill<T: Pixel>(
    ctx: &Ctx<'_>,
    next: &mut [f32],
    hat: &mut [T],
    fill: &BandFill<'_, T>,
    g: usize,
    g0: usize,
    g1: usize,
    gs: &mut GroupScratch,
) {
    let w = ctx.w;
    let mut morph = gs.morph.take().unwrap_or_default();
    let mut ok = true;
    let mut b0 = g0;
    for p in gs.partial.iter_mut() {
        *p = Partial::EMPTY;
    }
    while b0 < g1 {
        let b1 = (b0 + ctx.band_rows).min(g1);
        let hb = &mut hat[(b0 - g0) * w..(b1 - g0) * w];
        ok &= fill(b0, b1, &mut morph, hb);
        // the band's hat rows are still in cache: the measurement of rows b0..b1
        band_pass(ctx, next, &*hb, b0, g, g0, g1, b0, b1, gs);
        b0 = b1;
    }
    if !ok {
        for p in gs.partial.iter_mut() {
            p.ok = false;
        }
    }
    gs.morph = Some(morph);
}

#[allow(clippy::too_many_arguments)]
fn group_pass(
    ctx: &Ctx<'_>,
    next: &mut [f32],
    y: &[f32],
    g: usize,
    g0: usize,
    g1: usize,
    gs: &mut GroupScratch,
) {
    for p in gs.partial.iter_mut() {
        *p = Partial::EMPTY;
    }
    let mut b0 = g0;
    while b0 < g1 {
        let b1 = (b0 + ctx.band_rows).min(g1);
        band_pass(ctx, next, y, g0, g, g0, g1, b0, b1, gs);
        b0 = b1;
    }
}

/// Rows `b0..b1` of group `g0..g1`: prediction + measurement update for every filter (`next` is the
/// group's chunk, `y` starts at row `y0`), then eq. (9) on the rows whose neighbours are complete.
#[allow(clippy::too_many_arguments)]
fn band_pass<Y: Pixel>(
    ctx: &Ctx<'_>,
    next: &mut [f32],
    y: &[Y],
    y0: usize,
    g: usize,
    g0: usize,
    g1: usize,
    b0: usize,
    b1: usize,
    gs: &mut GroupScratch,
) {
    // the same source compiled for AVX-512 / AVX2 / baseline (crate::simd), same result bit for bit
    crate::simd::dispatch_at(
        ctx.level,
        #[inline(always)]
        || band_pass_impl(ctx, next, y, y0, g, g0, g1, b0, b1, gs),
    )
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn band_pass_impl<Y: Pixel>(
    ctx: &Ctx<'_>,
    next: &mut [f32],
    y: &[Y],
    y0: usize,
    g: usize,
    g0: usize,
    g1: usize,
    b0: usize,
    b1: usize,
    gs: &mut GroupScratch,
) {
    let (h, w, nf) = (ctx.h, ctx.w, ctx.nf);
    for r in b0..b1 {
        let yrow = &y[(r - y0) * w..(r - y0 + 1) * w];
        // `sky`: the row's restriction of the maxima (None: no searched pixel); rows without
        // masked pixels take the unmasked kernels (b = s·y·1 + 1 = s·y + 1 exactly)
        let sky = rule_mask(ctx.search, ctx.search_rows, r, w);
        let mrow = match rule_mask(ctx.mask, ctx.sky_rows, r, w) {
            Some(None) => None,
            _ => ctx.mask.map(|m| &m[r * w..(r + 1) * w]),
        };
        // in-place update: keep the old row r, then split the worker's rows at r
        let row_len = nf * w;
        let ring_rows = ctx.up + 1;
        let off = (r - g0) * row_len;
        let slot = (r % ring_rows) * row_len;
        gs.ring[slot..slot + row_len].copy_from_slice(&next[off..off + row_len]);
        let (head, tail) = next.split_at_mut(off + row_len);
        let cur = &mut head[off..];
        let ring = &gs.ring;
        let per_boundary = ctx.snap.len() / ctx.n_groups.max(1);
        // the old row q (all filters) a prediction of row r reads
        let old = |q: usize| -> &[f32] {
            if q < g0 {
                let s = g * per_boundary + (q + ctx.up - g0) * row_len;
                &ctx.snap[s..s + row_len]
            } else if q <= r {
                let s = (q % ring_rows) * row_len;
                &ring[s..s + row_len]
            } else if q < g1 {
                let s = (q - r - 1) * row_len;
                &tail[s..s + row_len]
            } else {
                let s = (g + 1) * per_boundary + (q + ctx.up - g1) * row_len;
                &ctx.snap[s..s + row_len]
            }
        };
        for f in 0..nf {
            let out = &mut cur[f * w..(f + 1) * w];
            let offsets = &ctx.patches[f].offsets;
            let coef = &ctx.coef[f];
            let s = ctx.scale;
            let rows_ok = offsets.iter().all(|&(dr, _)| {
                let rs = r as isize - dr;
                rs >= 0 && rs < h as isize
            });
            let c_lo = offsets.iter().map(|&(_, dc)| dc.max(0)).max().unwrap_or(0) as usize;
            let c_hi = (w as isize + offsets.iter().map(|&(_, dc)| dc.min(0)).min().unwrap_or(0))
                .max(0) as usize;
            let fast = rows_ok && c_lo < c_hi && offsets.len() <= MAX_FAST_CELLS;
            let mut row_sum;
            let mut row_mx;
            if fast {
                // interior columns: every cell's source is inside the image — one fused pass
                let mut srcs: [&[f32]; MAX_FAST_CELLS] = [&[]; MAX_FAST_CELLS];
                for (k, &(dr, dc)) in offsets.iter().enumerate() {
                    let rs = (r as isize - dr) as usize;
                    let s_lo = (c_lo as isize - dc) as usize;
                    srcs[k] = &old(rs)[f * w + s_lo..f * w + s_lo + (c_hi - c_lo)];
                }
                let args = KernelArgs {
                    srcs: &srcs[..offsets.len()],
                    coef,
                    beta: ctx.beta[f],
                    scale: s,
                    y: &yrow[c_lo..c_hi],
                    mask: mrow.map(|m| &m[c_lo..c_hi]),
                };
                let (sm, mx) = fused_kernel(&args, &mut out[c_lo..c_hi]);
                row_sum = sm;
                row_mx = mx;
                // edge columns: cells whose source falls outside contribute nothing
                for c in (0..c_lo).chain(c_hi..w) {
                    let mut acc = ctx.beta[f];
                    for (&(dr, dc), &a) in offsets.iter().zip(coef) {
                        let rs = (r as isize - dr) as usize;
                        let cs = c as isize - dc;
                        if cs >= 0 && cs < w as isize {
                            acc += a * old(rs)[f * w + cs as usize];
                        }
                    }
                    let m = mrow.map_or(1.0, |m| m[c]);
                    let v = acc * (s * yrow[c].to_f32() * m + 1.0);
                    out[c] = v;
                    row_sum += v as f64;
                    row_mx = if v > row_mx { v } else { row_mx };
                }
            } else {
                out.fill(ctx.beta[f]);
                for (&(dr, dc), &a) in offsets.iter().zip(coef) {
                    // prediction at (r, c) gathers from (r − dr, c − dc)
                    let rs = r as isize - dr;
                    if rs < 0 || rs >= h as isize {
                        continue;
                    }
                    let rs = rs as usize;
                    let c_lo = dc.max(0) as usize;
                    let c_hi = (w as isize + dc.min(0)).max(0) as usize;
                    if c_lo >= c_hi {
                        continue;
                    }
                    let s_lo = (c_lo as isize - dc) as usize;
                    let src = &old(rs)[f * w + s_lo..f * w + s_lo + (c_hi - c_lo)];
                    for (o, &v) in out[c_lo..c_hi].iter_mut().zip(src) {
                        *o += a * v;
                    }
                }
                match mrow {
                    None => {
                        for (o, &yv) in out.iter_mut().zip(yrow) {
                            *o *= s * yv.to_f32() + 1.0;
                        }
                    }
                    Some(m) => {
                        for ((o, &yv), &mv) in out.iter_mut().zip(yrow).zip(m) {
                            *o *= s * yv.to_f32() * mv + 1.0;
                        }
                    }
                }
                row_sum = sum_f64(out);
                row_mx = row_max(out);
            }
            let pt = &mut gs.partial[f];
            pt.sum += row_sum;
            if ctx.rules {
                match sky {
                    Some(None) if row_mx > pt.g1 => {
                        pt.g1 = row_mx;
                        pt.g1_idx = r * w + crate::reduce::first_eq(out, row_mx);
                    }
                    // eq. (8) over the row's sky pixels only
                    Some(Some(m)) => {
                        let mx = row_max_masked(out, m);
                        if mx > pt.g1 {
                            pt.g1 = mx;
                            pt.g1_idx = r * w + first_masked(out, m, mx);
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    if !ctx.rules {
        return;
    }
    // eq. (9) on rows whose three rows are now complete within the group
    let mut lo = if b0 == g0 { g0 } else { b0 - 1 };
    if g0 != 0 {
        // row g0 needs row g0 − 1 of another group: done after the parallel pass
        lo = lo.max(g0 + 1);
    }
    let hi = if b1 == g1 {
        if g1 == h { h } else { g1.saturating_sub(1) }
    } else {
        b1 - 1
    };
    for r in lo..hi {
        // eq. (9)'s maximum over the row's sky pixels (none: skip the row)
        let Some(sky) = rule_mask(ctx.search, ctx.search_rows, r, w) else {
            continue;
        };
        for f in 0..nf {
            let row = |rr: usize| &next[((rr - g0) * nf + f) * w..((rr - g0) * nf + f + 1) * w];
            let above = if r > g0 { Some(row(r - 1)) } else { None };
            let below = if r + 1 < h && r + 1 < g1 {
                Some(row(r + 1))
            } else {
                None
            };
            let pt = &mut gs.partial[f];
            if let Some((v, c)) = greedy2_row(above, row(r), below, &mut gs.tmp, pt.g2, sky) {
                pt.g2 = v;
                pt.g2_idx = r * w + c;
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// Dense (N+1)×(N+1) transition matrix of the module docs, f64.
    #[allow(clippy::needless_range_loop)]
    fn dense_a(h: usize, w: usize, p: &Patch, pe: f64, px: f64) -> Vec<Vec<f64>> {
        let n = h * w;
        let mut a = vec![vec![0.0; n + 1]; n + 1];
        for j in 0..n {
            let (r, c) = ((j / w) as isize, (j % w) as isize);
            a[n][j] += px;
            for (&(dr, dc), &wt) in p.offsets().iter().zip(p.weights()) {
                let (rr, cc) = (r + dr, c + dc);
                if rr < 0 || cc < 0 || rr >= h as isize || cc >= w as isize {
                    a[n][j] += (1.0 - px) * wt;
                } else {
                    a[(rr as usize) * w + cc as usize][j] += (1.0 - px) * wt;
                }
            }
        }
        for i in 0..n {
            a[i][n] = pe / n as f64;
        }
        a[n][n] = 1.0 - pe;
        a
    }

    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The fused pass at every instruction-set level (crate::simd, forced per bank) gives the
    /// baseline's state, statistics and peaks bit for bit: odd sizes, the paper's, the full and an
    /// unequal patch, with and without a sky mask, over many steps.
    #[test]
    fn simd_levels_equal_the_baseline_bit_for_bit() {
        use crate::simd::Level;
        let params = HmmParams {
            p_enter: 0.03,
            p_exit: 0.02,
            scale: 0.7,
        };
        let odd = Patch::new(
            vec![(0, 0), (-1, 1), (1, -2), (2, 0)],
            vec![0.4, 0.3, 0.2, 0.1],
        )
        .unwrap();
        for (h, w, masked) in [(37usize, 131usize, false), (23, 67, true), (5, 9, false)] {
            let n = h * w;
            let mut seed = (h * 1000 + w) as u64;
            let sky: Vec<bool> = (0..n).map(|_| lcg(&mut seed) > 0.2).collect();
            let patches = vec![Patch::paper(), Patch::full(), odd.clone()];
            let frames: Vec<Vec<f32>> = (0..25)
                .map(|_| (0..n).map(|_| (lcg(&mut seed) * 30.0) as f32).collect())
                .collect();
            let run = |level: Level| {
                let mask = if masked { Some(sky.as_slice()) } else { None };
                let mut bank = HmmBank::new(h, w, patches.clone(), params, mask).unwrap();
                bank.set_simd_level(Some(level));
                let mut stats = Vec::new();
                for y in &frames {
                    stats.extend(bank.step(y).unwrap().iter().map(|s| {
                        (
                            s.greedy1.to_bits(),
                            s.greedy1_peak,
                            s.greedy2.to_bits(),
                            s.greedy2_peak,
                            s.log_out.to_bits(),
                        )
                    }));
                }
                let post: Vec<u32> = (0..patches.len())
                    .flat_map(|f| {
                        let mut p = vec![0.0f32; n];
                        bank.posterior_into(f, &mut p).unwrap();
                        p.into_iter().map(f32::to_bits)
                    })
                    .collect();
                (stats, post)
            };
            let base = run(Level::Baseline);
            for level in [Level::Avx2, Level::Avx512] {
                assert!(run(level) == base, "{h}x{w} masked={masked} {level:?}");
            }
        }
    }

    /// The row-sliced, parallel shift equals the first (per-pixel) implementation: the state bit
    /// for bit, the out-of-image mass to 1e-12 (its sums are taken in another order).
    #[test]
    fn fused_shift_row_equals_the_term_by_term_row_bit_for_bit() {
        let (h, w) = (9usize, 13usize);
        let mut seed = 17u64;
        let src: Vec<f32> = (0..h * w).map(|_| lcg(&mut seed) as f32).collect();
        for (dy, dx) in [
            (0.3, -1.7),
            (2.0, 0.0),
            (-0.5, 0.25),
            (0.0, 12.5),
            (-8.6, -12.9),
            (1e-3, 7.9),
            (20.0, 1.0),
        ] {
            let (iy, ix) = (f64::floor(dy) as i64, f64::floor(dx) as i64);
            let (fy, fx) = ((dy - dy.floor()) as f32, (dx - dx.floor()) as f32);
            let terms = [
                ((1.0 - fy) * (1.0 - fx), 0i64, 0i64),
                ((1.0 - fy) * fx, 0, 1),
                (fy * (1.0 - fx), 1, 0),
                (fy * fx, 1, 1),
            ];
            let mut pad = vec![0.0f32; 2 * (w + 1)];
            for r in 0..h {
                let (mut a, mut b) = (vec![0.0f32; w], vec![0.0f32; w]);
                shift_row_fused(&src, (w, 0), h, w, r, iy, ix, &terms, &mut pad, &mut a);
                shift_row(&src, h, w, r, iy, ix, &terms, &mut b);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "({dy}, {dx}) row {r}");
            }
        }
    }

    #[test]
    fn fast_shift_equals_the_reference() {
        let params = HmmParams {
            p_enter: 0.02,
            p_exit: 0.01,
            scale: 0.9,
        };
        for (h, w) in [(37usize, 61usize), (6, 5), (64, 3)] {
            let n = h * w;
            let mut seed = (h + 3 * w) as u64;
            let mut a =
                HmmBank::new(h, w, vec![Patch::paper(), Patch::full()], params, None).unwrap();
            let mut b = a.clone();
            for (k, (dy, dx)) in [
                (0.3, -1.7),
                (2.0, 0.0),
                (-0.5, 0.25),
                (0.0, 3.0),
                (-40.0, 0.1),
                (1e-3, 7.9),
            ]
            .into_iter()
            .enumerate()
            {
                let y: Vec<f32> = (0..n).map(|_| (lcg(&mut seed) * 9.0) as f32).collect();
                a.step(&y).unwrap();
                b.step(&y).unwrap();
                a.shift(dy, dx).unwrap();
                b.shift_reference(dy, dx).unwrap();
                assert!(a.state == b.state, "{h}x{w} step {k} ({dy}, {dx})");
                for f in 0..2 {
                    let (la, lb) = (a.log_out(f), b.log_out(f));
                    assert!(
                        (la - lb).abs() <= 1e-12 * lb.abs().max(1e-300),
                        "{la} vs {lb}"
                    );
                }
                b.log_out = a.log_out.clone(); // keep the two in lock step
            }
        }
    }

    #[test]
    fn matches_dense_reference() {
        let (h, w) = (6, 5);
        let patch = Patch::new(vec![(0, 0), (-1, 1), (1, -2)], vec![0.5, 0.3, 0.2]).unwrap();
        let params = HmmParams {
            p_enter: 0.05,
            p_exit: 0.02,
            scale: 0.5,
        };
        let mut bank =
            HmmBank::new(h, w, vec![patch.clone(), Patch::paper()], params, None).unwrap();
        let n = h * w;
        let a0 = dense_a(h, w, &patch, 0.05, 0.02);
        let mut x = vec![1.0 / (n as f64 + 1.0); n + 1];
        let mut seed = 1;
        for _ in 0..60 {
            let y: Vec<f32> = (0..n)
                .map(|_| (lcg(&mut seed) * 20.0).floor() as f32)
                .collect();
            bank.step(&y).unwrap();
            let mut u: Vec<f64> = (0..=n)
                .map(|i| (0..=n).map(|j| a0[i][j] * x[j]).sum())
                .collect();
            for i in 0..n {
                u[i] *= 0.5 * y[i] as f64 + 1.0;
            }
            let s: f64 = u.iter().sum();
            x = u.iter().map(|v| v / s).collect();
        }
        let mut post = vec![0.0f32; n];
        bank.posterior_into(0, &mut post).unwrap();
        for i in 0..n {
            assert!(
                ((post[i] as f64) - x[i]).abs() <= 1e-6 * x[i],
                "{i}: {} vs {}",
                post[i],
                x[i]
            );
        }
        let lo = bank.log_out(0).exp();
        assert!((lo - x[n]).abs() <= 1e-6 * x[n]);
    }

    #[test]
    fn shift_moves_mass_and_conserves_the_total() {
        let (h, w) = (7, 8);
        let n = h * w;
        let params = HmmParams {
            p_enter: 0.01,
            p_exit: 0.01,
            scale: 1.0,
        };
        let mut bank =
            HmmBank::new(h, w, vec![Patch::full(), Patch::paper()], params, None).unwrap();
        let mut seed = 7;
        for _ in 0..5 {
            let y: Vec<f32> = (0..n).map(|_| (lcg(&mut seed) * 9.0) as f32).collect();
            bank.step(&y).unwrap();
        }
        for f in 0..2 {
            let mut before = vec![0.0f32; n];
            bank.posterior_into(f, &mut before).unwrap();
            let out0 = bank.log_out(f).exp();
            let mut bank2 = bank.clone();
            bank2.shift(1.0, -2.0).unwrap();
            let mut after = vec![0.0f32; n];
            bank2.posterior_into(f, &mut after).unwrap();
            let mut lost = 0.0f64;
            for r in 0..h {
                for c in 0..w {
                    let (rr, cc) = (r as i64 + 1, c as i64 - 2);
                    if rr >= h as i64 || cc < 0 {
                        lost += before[r * w + c] as f64;
                    } else {
                        let got = after[rr as usize * w + cc as usize];
                        assert!(
                            (got - before[r * w + c]).abs() <= 1e-7 * before[r * w + c].max(1e-30)
                        );
                    }
                }
            }
            let out1 = bank2.log_out(f).exp();
            assert!(
                (out1 - (out0 + lost)).abs() < 1e-9,
                "{out1} vs {}",
                out0 + lost
            );
            let total: f64 = after.iter().map(|&v| v as f64).sum::<f64>() + out1;
            assert!((total - 1.0).abs() < 1e-6, "{total}");
        }
        // zero shift: bit-for-bit unchanged; bad shift: error, state unchanged
        let mut b3 = bank.clone();
        b3.shift(0.0, 0.0).unwrap();
        assert!(b3.shift(f64::NAN, 0.0).is_err());
        let (mut p0, mut p3) = (vec![0.0f32; n], vec![0.0f32; n]);
        bank.posterior_into(0, &mut p0).unwrap();
        b3.posterior_into(0, &mut p3).unwrap();
        assert_eq!(p0, p3);
        assert_eq!(bank.log_out(0), b3.log_out(0));
    }

    #[test]
    fn out_state_keeps_resolution_far_below_1e300() {
        // stay-only patch, no exit, no entry, uniform evidence b = 2: X^{N+1}_k = 1/(1 + N 2^k)
        let patch = Patch::new(vec![(0, 0)], vec![1.0]).unwrap();
        let params = HmmParams {
            p_enter: 0.0,
            p_exit: 0.0,
            scale: 1.0,
        };
        let mut bank = HmmBank::new(3, 4, vec![patch], params, None).unwrap();
        let y = vec![1.0f32; 12];
        let k = 5000;
        for _ in 0..k {
            bank.step(&y).unwrap();
        }
        // ln X^{N+1} = −ln(1 + N·2^k); f32 pixel states give a relative error ~4e−8 per step here
        // (rounding errors of identical pixels are correlated and p_exit = 0 never forgets them)
        let want = -((12.0f64).ln() + k as f64 * 2.0f64.ln());
        let got = bank.log_out(0);
        assert!(
            got < -3000.0 && (got - want).abs() < 1e-6 * want.abs(),
            "{got} vs {want}"
        );
        let mut post = vec![0.0; 12];
        bank.posterior_into(0, &mut post).unwrap();
        for v in post {
            assert!((v - 1.0 / 12.0).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Patch::new(vec![], vec![]).is_err());
        assert!(Patch::new(vec![(0, 0)], vec![0.5]).is_err());
        assert!(Patch::new(vec![(0, 0), (0, 0)], vec![0.5, 0.5]).is_err());
        assert!(Patch::new(vec![(0, 0), (0, 1)], vec![1.5, -0.5]).is_err());
        assert!(Patch::new(vec![(0, 0)], vec![1.0, 0.0]).is_err());
        // offsets beyond ±MAX_PATCH_OFFSET, i64::MIN included (its abs() wraps to itself)
        for off in [
            MAX_PATCH_OFFSET + 1,
            -MAX_PATCH_OFFSET - 1,
            i64::MIN,
            i64::MAX,
        ] {
            assert!(Patch::new(vec![(off, 0)], vec![1.0]).is_err(), "{off}");
            assert!(Patch::new(vec![(0, off)], vec![1.0]).is_err(), "{off}");
        }
        assert!(Patch::new(vec![(-MAX_PATCH_OFFSET, MAX_PATCH_OFFSET)], vec![1.0]).is_ok());
        let bad = HmmParams {
            p_enter: 1.5,
            p_exit: 0.0,
            scale: 1.0,
        };
        assert!(HmmBank::new(2, 2, vec![Patch::paper()], bad, None).is_err());
        let ok = HmmParams {
            p_enter: 0.1,
            p_exit: 0.1,
            scale: 1.0,
        };
        assert!(HmmBank::new(0, 2, vec![Patch::paper()], ok, None).is_err());
        assert!(HmmBank::new(1 << 20, 1 << 12, vec![Patch::paper()], ok, None).is_err());
        assert!(HmmBank::new(2, 2, vec![Patch::paper()], ok, Some(&[true; 3])).is_err());
        let mut bank = HmmBank::new(2, 2, vec![Patch::paper()], ok, None).unwrap();
        assert!(bank.step(&[1.0, 2.0, f32::NAN, 0.0]).is_err());
        assert!(bank.step(&[1.0, -2.0, 0.0, 0.0]).is_err());
        assert!(bank.step(&[1.0, 2.0]).is_err());
        // the failed steps left the state at π
        let mut post = vec![0.0; 4];
        bank.posterior_into(0, &mut post).unwrap();
        assert!(post.iter().all(|&v| (v - 0.2).abs() < 1e-7));
    }

    #[test]
    fn degenerate_chain_stays_finite() {
        // 1×1 image, most of the patch leaves, nothing enters: pixel mass underflows, no NaN
        let params = HmmParams {
            p_enter: 0.0,
            p_exit: 0.984375,
            scale: 0.0,
        };
        let mut bank = HmmBank::new(1, 1, vec![Patch::paper()], params, None).unwrap();
        for _ in 0..200 {
            bank.step(&[3.0]).unwrap();
            let lo = bank.log_out(0);
            assert!(lo <= 0.0 && !lo.is_nan());
            let mut post = [0.0f32];
            bank.posterior_into(0, &mut post).unwrap();
            assert!(post[0].is_finite() && post[0] >= 0.0);
        }
    }

    /// eq. (9) on a dense f64 posterior, zero padding: ζ = 2·x − Σ_{3×3} x.
    fn zeta(x: &[f64], h: usize, w: usize) -> Vec<f64> {
        let mut z = vec![0.0; h * w];
        for r in 0..h {
            for c in 0..w {
                let mut s = 0.0;
                for rr in r.saturating_sub(1)..(r + 2).min(h) {
                    for cc in c.saturating_sub(1)..(c + 2).min(w) {
                        s += x[rr * w + cc];
                    }
                }
                z[r * w + c] = 2.0 * x[r * w + c] - s;
            }
        }
        z
    }

    /// First maximum of `v` over the sky pixels (row-major) and the best value elsewhere.
    fn sky_max(v: &[f64], sky: &[bool]) -> (f64, usize, f64) {
        let mut best = (f64::NEG_INFINITY, 0);
        let mut other = f64::NEG_INFINITY;
        for (i, (&x, &m)) in v.iter().zip(sky).enumerate() {
            if m && x > best.0 {
                best = (x, i);
            }
            if !m {
                other = other.max(x);
            }
        }
        (best.0, best.1, other)
    }

    #[test]
    fn masked_maxima_range_over_sky_only() {
        let params = HmmParams {
            p_enter: 0.05,
            p_exit: 0.02,
            scale: 0.8,
        };
        // a strong upward move: mass leaves the evidence pixels into the masked ones above them
        let up = Patch::new(vec![(0, 0), (-1, 0), (0, 1)], vec![0.2, 0.7, 0.1]).unwrap();
        let mut masked_won = [0usize; 2];
        for (h, w) in [(7usize, 9usize), (12, 5)] {
            let n = h * w;
            let mut seed = (h * 31 + w) as u64;
            // random mask, one row fully masked, one row fully sky
            let mut sky: Vec<bool> = (0..n).map(|_| lcg(&mut seed) > 0.35).collect();
            sky[w..2 * w].fill(false);
            sky[3 * w..4 * w].fill(true);
            let patches = vec![Patch::paper(), up.clone()];
            let mut bank = HmmBank::new(h, w, patches.clone(), params, Some(&sky)).unwrap();
            let a: Vec<_> = patches
                .iter()
                .map(|p| dense_a(h, w, p, 0.05, 0.02))
                .collect();
            let mut xs = vec![vec![1.0 / (n as f64 + 1.0); n + 1]; patches.len()];
            for k in 0..40 {
                // every fourth frame without evidence, so the masked pixels can hold the maximum
                let y: Vec<f32> = (0..n)
                    .map(|_| {
                        if k % 4 == 3 {
                            0.0
                        } else {
                            (lcg(&mut seed) * 20.0) as f32
                        }
                    })
                    .collect();
                let stats = bank.step(&y).unwrap().to_vec();
                for (f, x) in xs.iter_mut().enumerate() {
                    let mut u: Vec<f64> = (0..=n)
                        .map(|i| (0..=n).map(|j| a[f][i][j] * x[j]).sum())
                        .collect();
                    for i in 0..n {
                        let b = if sky[i] { 0.8 * y[i] as f64 + 1.0 } else { 1.0 };
                        u[i] *= b;
                    }
                    let s: f64 = u.iter().sum();
                    *x = u.iter().map(|v| v / s).collect();
                    let st = stats[f];
                    let (g1, i1, o1) = sky_max(&x[..n], &sky);
                    let z = zeta(&x[..n], h, w);
                    let (g2, i2, o2) = sky_max(&z, &sky);
                    masked_won[0] += usize::from(o1 > g1);
                    masked_won[1] += usize::from(o2 > g2);
                    assert!((st.greedy1 - g1).abs() <= 1e-6 * g1, "{k} {f}: {st:?} {g1}");
                    assert!((st.greedy2 - g2).abs() <= 1e-6 * g1, "{k} {f}: {st:?} {g2}");
                    let (p1, p2) = (st.greedy1_peak, st.greedy2_peak);
                    assert!(sky[p1.0 * w + p1.1] && sky[p2.0 * w + p2.1]);
                    assert_eq!(p1, (i1 / w, i1 % w), "{k} {f}");
                    assert_eq!(p2, (i2 / w, i2 % w), "{k} {f}");
                }
            }
        }
        // the test is meaningful: the unrestricted maxima often lay on masked pixels
        assert!(masked_won[0] > 10 && masked_won[1] > 10, "{masked_won:?}");
    }

    #[test]
    fn mask_selecting_nothing_is_an_error() {
        let ok = HmmParams {
            p_enter: 0.1,
            p_exit: 0.1,
            scale: 1.0,
        };
        let err = HmmBank::new(2, 3, vec![Patch::paper()], ok, Some(&[false; 6])).unwrap_err();
        assert_eq!(err.to_string(), "mask: selects no pixel");
    }

    #[test]
    fn bad_search_masks_are_errors() {
        let ok = HmmParams {
            p_enter: 0.1,
            p_exit: 0.1,
            scale: 1.0,
        };
        let bank = || HmmBank::new(2, 3, vec![Patch::paper()], ok, None).unwrap();
        let err = bank().with_search_mask(Some(&[false; 6])).unwrap_err();
        assert_eq!(err.to_string(), "search_mask: selects no pixel");
        let err = bank().with_search_mask(Some(&[true; 5])).unwrap_err();
        assert!(
            err.to_string().starts_with("search_mask: has 5 pixels"),
            "{err}"
        );
        // the initial peaks follow the search region: only (1, 2) is searched
        let mut m = [false; 6];
        m[5] = true;
        let b = bank().with_search_mask(Some(&m)).unwrap();
        assert_eq!(b.stats()[0].greedy1_peak, (1, 2));
        assert_eq!(b.stats()[0].greedy2_peak, (1, 2));
    }

    #[test]
    fn initial_peaks_follow_the_mask() {
        let ok = HmmParams {
            p_enter: 0.1,
            p_exit: 0.1,
            scale: 1.0,
        };
        let pi = 1.0 / 13.0;
        let bank = HmmBank::new(3, 4, vec![Patch::paper()], ok, None).unwrap();
        let st = bank.stats()[0];
        assert_eq!((st.greedy1, st.greedy1_peak), (pi, (0, 0)));
        assert_eq!((st.greedy2, st.greedy2_peak), (-2.0 * pi, (0, 0)));
        // corners masked: the best sky ζ is on an edge (6 cells), the first sky pixel is (0, 1)
        let mut sky = [true; 12];
        for i in [0, 3, 8, 11] {
            sky[i] = false;
        }
        let bank = HmmBank::new(3, 4, vec![Patch::paper()], ok, Some(&sky)).unwrap();
        let st = bank.stats()[0];
        assert_eq!((st.greedy1, st.greedy1_peak), (pi, (0, 1)));
        assert!((st.greedy2 + 4.0 * pi).abs() < 1e-15 && st.greedy2_peak == (0, 1));
    }

    #[test]
    fn posterior_normalised_with_mask() {
        let ok = HmmParams {
            p_enter: 0.1,
            p_exit: 0.05,
            scale: 1.0,
        };
        let mask: Vec<bool> = (0..40).map(|i| i % 3 != 0).collect();
        let mut bank = HmmBank::new(5, 8, vec![Patch::full()], ok, Some(&mask)).unwrap();
        let mut seed = 9;
        for _ in 0..30 {
            let y: Vec<f32> = (0..40).map(|_| (lcg(&mut seed) * 50.0) as f32).collect();
            bank.step(&y).unwrap();
        }
        let mut post = vec![0.0; 40];
        bank.posterior_into(0, &mut post).unwrap();
        let total: f64 = post.iter().map(|&v| v as f64).sum::<f64>() + bank.log_out(0).exp();
        assert!((total - 1.0).abs() < 1e-5);
        assert!(post.iter().all(|&v| v >= 0.0));
    }

    #[test]
    fn eight_blocks_side_by_side_sum_equals_the_block_by_block_sum_bit_for_bit() {
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // wide dynamic range, so the f32 lanes round differently in another order
            let m = (seed >> 40) as f32 / (1u64 << 24) as f32;
            let e = ((seed >> 20) % 40) as i32 - 20;
            m * 2f32.powi(e)
        };
        for n in [
            0usize, 1, 7, 63, 64, 65, 511, 512, 513, 638, 640, 1023, 1024, 1918, 1920, 4099,
        ] {
            for _ in 0..20 {
                let x: Vec<f32> = (0..n).map(|_| rnd()).collect();
                assert_eq!(
                    sum_f64(&x).to_bits(),
                    sum_f64_blocks(&x).to_bits(),
                    "n = {n}"
                );
            }
        }
        // a sum that another association would change: the reference's order is the one kept
        let mut x = vec![1.0f32; 1024];
        x[0] = 1e8;
        x[600] = -1e8;
        assert_eq!(sum_f64(&x).to_bits(), sum_f64_blocks(&x).to_bits());
    }

    /// Every pixel of the fixed kernels is the term-by-term formula of eq. (1)–(2) in the kernel's
    /// order, and the sum and maximum they return are [`sum_f64`] and [`row_max`] of the run they
    /// write, bit for bit: 6 and 9 cells, equal, stay-first and unequal weights, with and without a mask, u8 and
    /// f32 measurements, runs of every length around the block (64), lane (8) and wide (16) sizes,
    /// and a wide dynamic range (so another summation order would round differently).
    #[test]
    fn fixed_kernels_equal_the_term_by_term_formula_bit_for_bit() {
        let mut seed = 5u64;
        let mut rnd = move || {
            let u = lcg(&mut seed);
            let e = (lcg(&mut seed) * 30.0) as i32 - 15;
            (u as f32) * 2f32.powi(e)
        };
        for cells in [6usize, 9] {
            for weights in 0..3 {
                let coef: Vec<f32> = (0..cells)
                    .map(|k| match weights {
                        0 => 0.11,
                        1 => {
                            if k == 0 {
                                0.5
                            } else {
                                0.07
                            }
                        }
                        _ => 0.03 + 0.01 * k as f32,
                    })
                    .collect();
                for masked in [false, true] {
                    for n in [
                        1usize, 7, 8, 15, 16, 17, 63, 64, 65, 127, 128, 129, 300, 636, 638,
                    ] {
                        let srcs: Vec<Vec<f32>> = (0..cells)
                            .map(|_| (0..n).map(|_| rnd()).collect())
                            .collect();
                        let refs: Vec<&[f32]> = srcs.iter().map(|v| v.as_slice()).collect();
                        let yu: Vec<u8> =
                            (0..n).map(|_| (rnd() * 255.0).min(255.0) as u8).collect();
                        let yf: Vec<f32> = (0..n).map(|_| rnd() * 10.0).collect();
                        let m: Vec<f32> =
                            (0..n).map(|c| if c % 3 == 0 { 0.0 } else { 1.0 }).collect();
                        let mask = masked.then_some(m.as_slice());
                        let (beta, scale) = (1.5e-7f32, 0.7f32);
                        let check = |out: &[f32], got: (f64, f32), y: &dyn Fn(usize) -> f32| {
                            for c in 0..n {
                                let v = |k: usize| refs[k][c];
                                let acc = match weights {
                                    0 => beta + coef[0] * (1..cells).fold(v(0), |a, k| a + v(k)),
                                    1 => {
                                        beta + coef[0] * v(0)
                                            + coef[1] * (2..cells).fold(v(1), |a, k| a + v(k))
                                    }
                                    _ => (1..cells)
                                        .fold(beta + coef[0] * v(0), |a, k| a + coef[k] * v(k)),
                                };
                                let b = match mask {
                                    Some(m) => scale * y(c) * m[c] + 1.0,
                                    None => scale * y(c) + 1.0,
                                };
                                assert_eq!(
                                    out[c].to_bits(),
                                    (acc * b).to_bits(),
                                    "pixel {c} n {n}"
                                );
                            }
                            assert_eq!(got.0.to_bits(), sum_f64(out).to_bits(), "sum, n {n}");
                            assert_eq!(got.1.to_bits(), row_max(out).to_bits(), "max, n {n}");
                        };
                        let run = |out: &mut [f32], a_u8: Option<&[u8]>| match a_u8 {
                            Some(yu) => {
                                let a = KernelArgs {
                                    srcs: &refs,
                                    coef: &coef,
                                    beta,
                                    scale,
                                    y: yu,
                                    mask,
                                };
                                fused_kernel(&a, out)
                            }
                            None => {
                                let a = KernelArgs {
                                    srcs: &refs,
                                    coef: &coef,
                                    beta,
                                    scale,
                                    y: &yf[..],
                                    mask,
                                };
                                fused_kernel(&a, out)
                            }
                        };
                        let mut out = vec![0.0f32; n];
                        let got = run(&mut out, Some(&yu));
                        check(&out, got, &|c| yu[c] as f32);
                        let got = run(&mut out, None);
                        check(&out, got, &|c| yf[c]);
                    }
                }
            }
        }
    }
}
