//! Morphological pre-processing (paper Section II-A): bottom-hat `[I ⊕ S] ⊖ S − I` for dark targets,
//! top-hat `I − [I ⊖ S] ⊕ S` for bright targets, and `both` (the larger of the two per pixel).
//!
//! Border rule: pixels outside the image are ignored (the dilation takes the max, the erosion the min,
//! over the part of the structuring element that lies inside the image). This is OpenCV's default for
//! `morphologyEx` (border value `morphologyDefaultBorderValue()`), so results equal
//! `cv2.morphologyEx(I, MORPH_BLACKHAT / MORPH_TOPHAT, S)` exactly.
//!
//! Algorithm: a structuring element is decomposed into one horizontal segment per row offset
//! (a rectangle: equal segments; a disk: segments of half-width `⌊√(r² − dr²)⌋`). Each erosion/dilation
//! is a horizontal running extremum per distinct half-width followed by a vertical extremum over the
//! row offsets. Both passes are shifted-slice loops (vectorised, `O(h + w)` per pixel for a `h × w`
//! rectangle). The work is done in row bands so that the detector can fuse it with the HMM step
//! while the band is still in cache ([`MorphPlan::band`]).

use crate::error::{CoreError, CoreResult};
use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;

/// Which targets the pre-processing emphasises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polarity {
    /// Bottom-hat `[I ⊕ S] ⊖ S − I` (dark targets on a brighter sky; the paper's choice).
    Dark,
    /// Top-hat `I − [I ⊖ S] ⊕ S` (bright targets, e.g. thermal cameras).
    Bright,
    /// Per-pixel maximum of bottom-hat and top-hat.
    Both,
}

impl Polarity {
    /// Parse `"dark" | "bright" | "both"`.
    pub fn parse(s: &str) -> CoreResult<Self> {
        match s {
            "dark" => Ok(Self::Dark),
            "bright" => Ok(Self::Bright),
            "both" => Ok(Self::Both),
            _ => Err(CoreError::choice(
                "polarity",
                s,
                &["dark", "bright", "both"],
            )),
        }
    }
}

/// A flat, symmetric structuring element centred on its anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StructuringElement {
    /// Rectangle of `rows × cols` pixels, both odd.
    Rect { rows: usize, cols: usize },
    /// Disk of radius `r`: offsets with `dr² + dc² ≤ r²`.
    Disk { radius: usize },
}

/// Largest accepted structuring-element extent (rows or columns).
pub const MAX_SE_SIZE: usize = 255;

impl StructuringElement {
    /// Parse a spec: `rect:K` (K×K), `rect:RxC` (R rows × C columns), `disk:R` (radius R).
    pub fn parse(spec: &str) -> CoreResult<Self> {
        let bad = |msg: &str| {
            CoreError::value(
                "se",
                format!("{msg} (got '{spec}'; expected e.g. 'rect:5', 'rect:3x5' or 'disk:2')"),
            )
        };
        let (kind, size) = spec.split_once(':').ok_or_else(|| bad("missing ':'"))?;
        let num = |s: &str| -> CoreResult<usize> {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad("size is not a whole number"))
        };
        let se = match kind.trim() {
            "rect" => {
                let (r, c) = match size.split_once(['x', 'X']) {
                    Some((r, c)) => (num(r)?, num(c)?),
                    None => {
                        let k = num(size)?;
                        (k, k)
                    }
                };
                if r % 2 == 0 || c % 2 == 0 {
                    return Err(bad("rectangle sides must be odd"));
                }
                Self::Rect { rows: r, cols: c }
            }
            "disk" => Self::Disk { radius: num(size)? },
            other => return Err(CoreError::choice("se", other, &["rect", "disk"])),
        };
        let (h, w) = se.shape();
        if h == 0 || w == 0 || h > MAX_SE_SIZE || w > MAX_SE_SIZE {
            return Err(bad(&format!("size must be between 1 and {MAX_SE_SIZE}")));
        }
        Ok(se)
    }

    /// Extent `(rows, cols)` of the element (always odd).
    pub fn shape(&self) -> (usize, usize) {
        match *self {
            Self::Rect { rows, cols } => (rows, cols),
            Self::Disk { radius } => (2 * radius + 1, 2 * radius + 1),
        }
    }

    /// Half-width of the horizontal segment at row offset `dr` (`|dr| ≤ rows/2`).
    fn half_width(&self, dr: isize) -> usize {
        match *self {
            Self::Rect { cols, .. } => cols / 2,
            Self::Disk { radius } => {
                let r2 = (radius * radius) as isize - dr * dr;
                // integer square root of r2 >= 0
                let mut k = (r2 as f64).sqrt() as isize;
                while k * k > r2 {
                    k -= 1;
                }
                while (k + 1) * (k + 1) <= r2 {
                    k += 1;
                }
                k.max(0) as usize
            }
        }
    }

    /// The element as a boolean mask (`true` = member), as passed to OpenCV.
    pub fn mask(&self) -> Array2<bool> {
        let (h, w) = self.shape();
        let (a, b) = ((h / 2) as isize, (w / 2) as isize);
        Array2::from_shape_fn((h, w), |(i, j)| {
            let dr = i as isize - a;
            let dc = j as isize - b;
            dc.unsigned_abs() <= self.half_width(dr)
        })
    }
}

/// Pixel types accepted as input frames. Erosion and dilation run in the pixel's own type (u8 gives
/// 16 lanes per SSE2 vector); only the final hat is converted to f32 grey levels.
pub trait Pixel: Copy + Send + Sync + PartialOrd + Default + 'static {
    /// Exact conversion to f32 (u8, u16 and f32 are all exact).
    fn to_f32(self) -> f32;
    /// Whether the value is finite (always for integers).
    fn is_finite_px(self) -> bool;
    /// `a - b` for `a ≥ b` (exact; 0 if `a < b`, which the hats never produce).
    fn diff(a: Self, b: Self) -> Self;
    /// This type's scratch buffers.
    fn scratch(s: &mut MorphScratch) -> &mut TypedScratch<Self>;
    /// This type's full-frame hat buffer.
    fn hat_buf(h: &mut HatStore) -> &mut Vec<Self>;
    /// Which buffer of a [`HatStore`] this type uses.
    const KIND: PixelKind;
}

/// The pixel type of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelKind {
    U8,
    U16,
    F32,
}

/// The last frame's hat (morphology output) in the frame's own type: one buffer per pixel type,
/// all allocated up front so that memory is fixed after construction (7 bytes per pixel).
#[derive(Debug, Clone, Default)]
pub struct HatStore {
    u8: Vec<u8>,
    u16: Vec<u16>,
    f32: Vec<f32>,
    last: Option<PixelKind>,
}

impl HatStore {
    /// Buffers for `n` pixels.
    pub fn new(n: usize) -> Self {
        Self {
            u8: vec![0; n],
            u16: vec![0; n],
            f32: vec![0.0; n],
            last: None,
        }
    }
    /// Mark which buffer holds the last frame's hat (`None`: none yet, or the last step failed).
    pub fn set_last(&mut self, kind: Option<PixelKind>) {
        self.last = kind;
    }
    /// The last hat as f32 grey levels (zeros if there is none).
    pub fn to_f32_into(&self, out: &mut [f32]) {
        match self.last {
            Some(PixelKind::U8) => out
                .iter_mut()
                .zip(&self.u8)
                .for_each(|(o, &v)| *o = v as f32),
            Some(PixelKind::U16) => out
                .iter_mut()
                .zip(&self.u16)
                .for_each(|(o, &v)| *o = v as f32),
            Some(PixelKind::F32) => out.iter_mut().zip(&self.f32).for_each(|(o, &v)| *o = v),
            None => out.fill(0.0),
        }
    }
}

/// The unsigned grey levels: exact in f32, always finite, a hat that cannot go below zero.
macro_rules! unsigned_pixel {
    ($t:ty, $field:ident, $kind:ident) => {
        impl Pixel for $t {
            #[inline(always)]
            fn to_f32(self) -> f32 {
                self as f32
            }
            #[inline(always)]
            fn is_finite_px(self) -> bool {
                true
            }
            #[inline(always)]
            fn diff(a: Self, b: Self) -> Self {
                a.saturating_sub(b)
            }
            fn scratch(s: &mut MorphScratch) -> &mut TypedScratch<Self> {
                &mut s.$field
            }
            fn hat_buf(h: &mut HatStore) -> &mut Vec<Self> {
                &mut h.$field
            }
            const KIND: PixelKind = PixelKind::$kind;
        }
    };
}
unsigned_pixel!(u8, u8, U8);
unsigned_pixel!(u16, u16, U16);
impl Pixel for f32 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn is_finite_px(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn diff(a: Self, b: Self) -> Self {
        a - b
    }
    fn scratch(s: &mut MorphScratch) -> &mut TypedScratch<Self> {
        &mut s.f32
    }
    fn hat_buf(h: &mut HatStore) -> &mut Vec<Self> {
        &mut h.f32
    }
    const KIND: PixelKind = PixelKind::F32;
}

/// The hat rows into `dst` (its length) from the closing (`close`) and/or opening (`open`) rows and
/// the input rows: `close − I`, `I − open`, or the larger of the two.
#[inline(always)]
fn hat_rows<P: Pixel>(pol: Polarity, dst: &mut [P], close: &[P], open: &[P], input: &[P]) {
    match pol {
        Polarity::Dark => {
            for ((d, &c), &i) in dst.iter_mut().zip(close).zip(input) {
                *d = P::diff(c, i);
            }
        }
        Polarity::Bright => {
            for ((d, &op), &i) in dst.iter_mut().zip(open).zip(input) {
                *d = P::diff(i, op);
            }
        }
        Polarity::Both => {
            for (((d, &c), &op), &i) in dst.iter_mut().zip(close).zip(open).zip(input) {
                *d = pmax(P::diff(c, i), P::diff(i, op));
            }
        }
    }
}

/// Interior columns `hw + b ..` of a horizontal extremum (`hw` = 1 or 2), `o.len()` of them, over
/// named shifted slices of `row` (vectorises).
#[inline(always)]
fn hseg<P: Pixel, const MAX: bool>(hw: usize, row: &[P], o: &mut [P], b: usize) {
    let len = o.len();
    if hw == 1 {
        let (a, bb, c) = (
            &row[b..b + len],
            &row[b + 1..b + 1 + len],
            &row[b + 2..b + 2 + len],
        );
        for (i, o) in o.iter_mut().enumerate() {
            *o = ext::<P, MAX>(ext::<P, MAX>(a[i], bb[i]), c[i]);
        }
    } else {
        let (a, bb, c, d, e) = (
            &row[b..b + len],
            &row[b + 1..b + 1 + len],
            &row[b + 2..b + 2 + len],
            &row[b + 3..b + 3 + len],
            &row[b + 4..b + 4 + len],
        );
        for (i, o) in o.iter_mut().enumerate() {
            *o = ext::<P, MAX>(
                ext::<P, MAX>(ext::<P, MAX>(a[i], bb[i]), ext::<P, MAX>(c[i], d[i])),
                e[i],
            );
        }
    }
}

#[inline(always)]
fn pmax<P: Pixel>(a: P, b: P) -> P {
    if a > b { a } else { b }
}
#[inline(always)]
fn pmin<P: Pixel>(a: P, b: P) -> P {
    if a < b { a } else { b }
}
#[inline(always)]
fn ext<P: Pixel, const MAX: bool>(a: P, b: P) -> P {
    if MAX { pmax(a, b) } else { pmin(a, b) }
}

/// `acc = init`, then `acc = ext(acc, v)` for every `v` of `s` in order (fixed length: unrolled).
#[inline(always)]
fn fold_fixed<P: Pixel, const MAX: bool, const N: usize>(init: P, s: &[P; N]) -> P {
    s.iter().fold(init, |acc, &v| ext::<P, MAX>(acc, v))
}

/// The edge columns of the horizontal running extremum of one row (half-width `hw` ∈ {1, 2},
/// `row.len() > 2·hw`): column `c` is `row[c]` folded with the clipped window
/// `row[c − hw ..= c + hw]` in order — the reference's expression (`horizontal_reference`), written
/// for the four (or two) windows' fixed lengths so that they compile to straight-line code instead
/// of a per-column loop over a slice of run-time length (≈ 6 % of the paper profile's samples at
/// 640×512, perf, session 10).
#[inline(always)]
fn edge_columns<P: Pixel, const MAX: bool>(row: &[P], out: &mut [P], hw: usize) {
    let w = row.len();
    debug_assert!(w > 2 * hw && (hw == 1 || hw == 2) && out.len() == w);
    let win = |lo: usize| &row[lo..];
    if hw == 2 {
        // c = 0: row[0..3]; c = 1: row[0..4]; c = w − 2: row[w − 4..w]; c = w − 1: row[w − 3..w]
        if let (Some(a), Some(b), Some(c), Some(d)) = (
            win(0).first_chunk::<3>(),
            win(0).first_chunk::<4>(),
            win(w - 4).first_chunk::<4>(),
            win(w - 3).first_chunk::<3>(),
        ) {
            out[0] = fold_fixed::<P, MAX, 3>(row[0], a);
            out[1] = fold_fixed::<P, MAX, 4>(row[1], b);
            out[w - 2] = fold_fixed::<P, MAX, 4>(row[w - 2], c);
            out[w - 1] = fold_fixed::<P, MAX, 3>(row[w - 1], d);
            return;
        }
    } else if let (Some(a), Some(d)) = (win(0).first_chunk::<2>(), win(w - 2).first_chunk::<2>()) {
        // hw = 1, c = 0: row[0..2]; c = w − 1: row[w − 2..w]
        out[0] = fold_fixed::<P, MAX, 2>(row[0], a);
        out[w - 1] = fold_fixed::<P, MAX, 2>(row[w - 1], d);
        return;
    }
    // (not reached for the callers' widths; the general form, same values)
    for c in (0..hw).chain(w - hw..w) {
        let lo = c.saturating_sub(hw);
        let hi = (c + hw + 1).min(w);
        out[c] = row[lo..hi].iter().copied().fold(row[c], ext::<P, MAX>);
    }
}

/// A planned morphology: structuring element decomposition plus polarity, for one image width.
#[derive(Debug, Clone)]
pub struct MorphPlan {
    se: StructuringElement,
    polarity: Polarity,
    /// Half-height `a` of the element: row offsets are `-a..=a`.
    a: usize,
    /// The distinct half-widths, ascending.
    hws: Vec<usize>,
    /// For each row offset index (`dr + a`), the index into `hws`.
    hw_index: Vec<usize>,
    width: usize,
    height: usize,
    /// Instruction-set level of the kernels (None: [`crate::simd::active`] at each call).
    level: Option<crate::simd::Level>,
}

/// Scratch buffers of one pixel type.
#[derive(Debug, Clone, Default)]
pub struct TypedScratch<P> {
    /// Horizontal extrema, one block of `rows_cap × width` per distinct half-width.
    horiz: Vec<P>,
    /// The intermediate (dilated or eroded) rows.
    mid: Vec<P>,
    /// Closing rows of the band.
    close: Vec<P>,
    /// Opening rows of the band.
    open: Vec<P>,
}

/// Scratch buffers for one band worker (allocated once, for every pixel type).
#[derive(Debug, Clone, Default)]
pub struct MorphScratch {
    u8: TypedScratch<u8>,
    u16: TypedScratch<u16>,
    f32: TypedScratch<f32>,
}

impl MorphPlan {
    /// Plan the morphology of `height × width` frames. Errors if the frame is smaller than the element.
    pub fn new(
        height: usize,
        width: usize,
        se: StructuringElement,
        polarity: Polarity,
    ) -> CoreResult<Self> {
        if height == 0 || width == 0 {
            return Err(CoreError::shape(
                "frame",
                format!("must be non-empty, got {height}x{width}"),
            ));
        }
        let (h, w) = se.shape();
        if height < h || width < w {
            return Err(CoreError::shape(
                "frame",
                format!("{height}x{width} is smaller than the structuring element ({h}x{w})"),
            ));
        }
        let a = h / 2;
        let hw_of_row: Vec<usize> = (0..h)
            .map(|i| se.half_width(i as isize - a as isize))
            .collect();
        let mut hws = hw_of_row.clone();
        hws.sort_unstable();
        hws.dedup();
        let hw_index = hw_of_row
            .iter()
            .map(|hw| hws.iter().position(|x| x == hw).unwrap_or(0))
            .collect();
        Ok(Self {
            se,
            polarity,
            a,
            hws,
            hw_index,
            width,
            height,
            level: None,
        })
    }

    /// Pin the kernels to an instruction-set level (`None`: [`crate::simd::active`] at each call);
    /// every level gives the same result bit for bit.
    pub fn with_level(mut self, level: Option<crate::simd::Level>) -> Self {
        self.level = level;
        self
    }

    /// The structuring element.
    pub fn se(&self) -> StructuringElement {
        self.se
    }
    /// The polarity.
    pub fn polarity(&self) -> Polarity {
        self.polarity
    }

    fn typed<P: Pixel>(&self, band_rows: usize) -> TypedScratch<P> {
        let cap = band_rows + 4 * self.a;
        let n = band_rows * self.width;
        TypedScratch {
            horiz: vec![P::default(); cap * self.width * self.hws.len()],
            mid: vec![P::default(); (band_rows + 2 * self.a) * self.width],
            close: if self.polarity != Polarity::Bright {
                vec![P::default(); n]
            } else {
                Vec::new()
            },
            open: if self.polarity != Polarity::Dark {
                vec![P::default(); n]
            } else {
                Vec::new()
            },
        }
    }

    /// Allocate scratch for bands of at most `band_rows` rows of one pixel type `P` only (the
    /// others left empty): what a one-off call on a frame of known type needs — a third of
    /// [`MorphPlan::scratch`]'s memory, and fewer fresh pages to fault in on every call.
    pub fn scratch_for<P: Pixel>(&self, band_rows: usize) -> MorphScratch {
        let mut s = MorphScratch::default();
        *P::scratch(&mut s) = self.typed(band_rows);
        s
    }

    /// Allocate scratch for bands of at most `band_rows` rows (for every pixel type).
    pub fn scratch(&self, band_rows: usize) -> MorphScratch {
        MorphScratch {
            u8: self.typed(band_rows),
            u16: self.typed(band_rows),
            f32: self.typed(band_rows),
        }
    }

    /// Compute rows `r0..r1` of the morphology output of `frame` into `out` (`(r1-r0) × width`,
    /// f32 grey levels) and, if given, into `hat` in the frame's own type. Returns `false` if a
    /// non-finite pixel was met in the band (the output is then garbage).
    pub fn band<P: Pixel>(
        &self,
        frame: &[P],
        r0: usize,
        r1: usize,
        s: &mut MorphScratch,
        out: &mut [f32],
        hat: Option<&mut [P]>,
    ) -> bool {
        let level = self.level.unwrap_or_else(crate::simd::active);
        // `#[inline(always)]` on the closure: without it the body keeps the baseline (SSE2) code
        crate::simd::dispatch_at(
            level,
            #[inline(always)]
            || self.band_impl(frame, r0, r1, s, Some(out), hat),
        )
    }

    /// Rows `r0..r1` of the morphology output into `hat` only (`(r1-r0) × width`, the frame's own
    /// type): the same values as [`Self::band`]'s `hat`, without its f32 copy (the detector's HMM
    /// pass reads the hat itself). Returns `false` if a non-finite pixel was met in the band.
    pub fn band_hat<P: Pixel>(
        &self,
        frame: &[P],
        r0: usize,
        r1: usize,
        s: &mut MorphScratch,
        hat: &mut [P],
    ) -> bool {
        let level = self.level.unwrap_or_else(crate::simd::active);
        crate::simd::dispatch_at(
            level,
            #[inline(always)]
            || self.band_impl(frame, r0, r1, s, None, Some(hat)),
        )
    }

    #[inline(always)]
    fn band_impl<P: Pixel>(
        &self,
        frame: &[P],
        r0: usize,
        r1: usize,
        s: &mut MorphScratch,
        out: Option<&mut [f32]>,
        hat: Option<&mut [P]>,
    ) -> bool {
        let w = self.width;
        let n = (r1 - r0) * w;
        let input = &frame[r0 * w..r1 * w];
        let finite = input.iter().fold(true, |acc, &v| acc & v.is_finite_px());
        let ts = P::scratch(s);
        let mut close = std::mem::take(&mut ts.close);
        let mut open = std::mem::take(&mut ts.open);
        if self.polarity != Polarity::Bright {
            self.closing_like::<P, true, false>(frame, r0, r1, ts, &mut close);
        }
        if self.polarity != Polarity::Dark {
            self.closing_like::<P, false, true>(frame, r0, r1, ts, &mut open);
        }
        // the hat: written straight into `hat` when given, else in place in the closing (opening)
        // rows; the same values either way
        let pol = self.polarity;
        match hat {
            Some(hat) => {
                let hat = &mut hat[..n];
                hat_rows(pol, hat, &close, &open, input);
                if let Some(out) = out {
                    for (o, &v) in out[..n].iter_mut().zip(&*hat) {
                        *o = v.to_f32();
                    }
                }
            }
            None => {
                // in place, as `hat_rows` (the same operations)
                match pol {
                    Polarity::Dark => {
                        for (c, &i) in close[..n].iter_mut().zip(input) {
                            *c = P::diff(*c, i);
                        }
                    }
                    Polarity::Bright => {
                        for (op, &i) in open[..n].iter_mut().zip(input) {
                            *op = P::diff(i, *op);
                        }
                    }
                    Polarity::Both => {
                        for ((c, &op), &i) in close[..n].iter_mut().zip(&open[..n]).zip(input) {
                            *c = pmax(P::diff(*c, i), P::diff(i, op));
                        }
                    }
                }
                let res = if pol == Polarity::Bright {
                    &open[..n]
                } else {
                    &close[..n]
                };
                if let Some(out) = out {
                    for (o, &v) in out[..n].iter_mut().zip(res) {
                        *o = v.to_f32();
                    }
                }
            }
        }
        ts.close = close;
        ts.open = open;
        finite
    }

    /// `FIRST = true, SECOND = false`: closing `(I ⊕ S) ⊖ S`; the reverse: opening `(I ⊖ S) ⊕ S`.
    /// Rows `r0..r1` into `res`.
    #[inline(always)]
    fn closing_like<P: Pixel, const FIRST: bool, const SECOND: bool>(
        &self,
        frame: &[P],
        r0: usize,
        r1: usize,
        ts: &mut TypedScratch<P>,
        res: &mut [P],
    ) {
        let a = self.a;
        let h = self.height;
        let w = self.width;
        let cap = (r1 - r0) + 4 * a;
        // rows of the first operation's output that the second needs: [m0, m1)
        let m0 = r0.saturating_sub(a);
        let m1 = (r1 + a).min(h);
        // input rows for those: [i0, i1)
        let i0 = m0.saturating_sub(a);
        let i1 = (m1 + a).min(h);
        self.horizontal::<P, FIRST>(&frame[i0 * w..i1 * w], &mut ts.horiz, cap);
        self.vertical::<P, FIRST>(&ts.horiz, i0, i1, cap, m0, m1, &mut ts.mid);
        self.horizontal::<P, SECOND>(&ts.mid[..(m1 - m0) * w], &mut ts.horiz, cap);
        self.vertical::<P, SECOND>(&ts.horiz, m0, m1, cap, r0, r1, res);
    }

    /// Horizontal running extremum (max if `MAX`) of every row of `src` into `horiz`, one block of
    /// `rows_cap` rows per distinct half-width (window clipped to the row: outside ignored).
    #[inline(always)]
    fn horizontal<P: Pixel, const MAX: bool>(&self, src: &[P], horiz: &mut [P], rows_cap: usize) {
        let w = self.width;
        let block = rows_cap * w;
        let nrows = src.len() / w;
        for (k, &hw) in self.hws.iter().enumerate() {
            if hw > 0 && w > 2 * hw && hw <= 2 && nrows > 0 {
                // every row's interior in one pass over the band as one long array (named shifted
                // slices: vectorises, one remainder per band instead of one per row); the columns
                // this computes across a row boundary are the edge columns, set right below
                let start = k * block;
                let n = nrows * w - 2 * hw;
                hseg::<P, MAX>(hw, src, &mut horiz[start + hw..start + hw + n], 0);
                for (ri, row) in src.chunks_exact(w).enumerate() {
                    let out = &mut horiz[start + ri * w..start + (ri + 1) * w];
                    edge_columns::<P, MAX>(row, out, hw);
                }
                continue;
            }
            for (ri, row) in src.chunks_exact(w).enumerate() {
                let start = k * block + ri * w;
                let out = &mut horiz[start..start + w];
                out.copy_from_slice(row);
                for d in 1..=hw.min(w - 1) {
                    // out[c] = ext(out[c], row[c + d]) and out[c] = ext(out[c], row[c − d])
                    for (o, &v) in out[..w - d].iter_mut().zip(&row[d..]) {
                        *o = ext::<P, MAX>(*o, v);
                    }
                    for (o, &v) in out[d..].iter_mut().zip(&row[..w - d]) {
                        *o = ext::<P, MAX>(*o, v);
                    }
                }
            }
        }
    }

    /// Vertical extremum over row offsets: `out[r − o0] = ext_{dr} horiz_{hw(dr)}[r + dr]` for rows
    /// `o0..o1`, with source rows `s0..s1` available (rows outside the image are skipped).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn vertical<P: Pixel, const MAX: bool>(
        &self,
        horiz: &[P],
        s0: usize,
        s1: usize,
        cap: usize,
        o0: usize,
        o1: usize,
        out: &mut [P],
    ) {
        let w = self.width;
        let a = self.a as isize;
        let block = cap * w;
        // rows with all five source rows present (e.g. rect:5, disk:2): one pass over them all
        // (each source a contiguous run of rows of its block)
        let (f0, f1) = if self.hw_index.len() == 5 {
            let lo = o0.max(s0 + self.a);
            let hi = o1.min(s1.saturating_sub(self.a));
            if lo < hi { (lo, hi) } else { (o0, o0) }
        } else {
            (o0, o0)
        };
        if f0 < f1 {
            let n = (f1 - f0) * w;
            let src = |di: usize| {
                let k = self.hw_index[di];
                let start = k * block + (f0 + di - self.a - s0) * w;
                &horiz[start..start + n]
            };
            let (r0, r1, r2, r3, r4) = (src(0), src(1), src(2), src(3), src(4));
            let dst = &mut out[(f0 - o0) * w..(f1 - o0) * w];
            for (i, d) in dst.iter_mut().enumerate() {
                *d = ext::<P, MAX>(
                    ext::<P, MAX>(ext::<P, MAX>(r0[i], r1[i]), ext::<P, MAX>(r2[i], r3[i])),
                    r4[i],
                );
            }
        }
        for (oi, r) in (o0..o1).enumerate() {
            if (f0..f1).contains(&r) {
                continue;
            }
            let dst = &mut out[oi * w..(oi + 1) * w];
            let all_rows = r as isize - a >= s0 as isize && r as isize + a < s1 as isize;
            if all_rows && self.hw_index.len() == 5 {
                // all five source rows present (e.g. rect:5, disk:2): one pass
                let row = |di: usize| {
                    let k = self.hw_index[di];
                    let start = k * block + (r + di - self.a - s0) * w;
                    &horiz[start..start + w]
                };
                let (r0, r1, r2, r3, r4) = (row(0), row(1), row(2), row(3), row(4));
                for (i, d) in dst.iter_mut().enumerate() {
                    *d = ext::<P, MAX>(
                        ext::<P, MAX>(ext::<P, MAX>(r0[i], r1[i]), ext::<P, MAX>(r2[i], r3[i])),
                        r4[i],
                    );
                }
                continue;
            }
            let mut first = true;
            for (di, &k) in self.hw_index.iter().enumerate() {
                let sr = r as isize + di as isize - a;
                if sr < s0 as isize || sr >= s1 as isize {
                    continue;
                }
                let start = k * block + (sr as usize - s0) * w;
                let src = &horiz[start..start + w];
                if first {
                    dst.copy_from_slice(src);
                    first = false;
                } else {
                    for (d, &v) in dst.iter_mut().zip(src) {
                        *d = ext::<P, MAX>(*d, v);
                    }
                }
            }
        }
    }
}

/// Morphology of a whole frame (bottom-hat / top-hat / both), f32 grey levels, rows in parallel.
pub fn morphology<P: Pixel>(
    frame: ArrayView2<'_, P>,
    se: StructuringElement,
    polarity: Polarity,
) -> CoreResult<Array2<f32>> {
    let (h, w) = frame.dim();
    let plan = MorphPlan::new(h, w, se, polarity)?;
    let owned;
    let data: &[P] = match frame.as_slice() {
        Some(s) => s,
        None => {
            owned = frame.iter().copied().collect::<Vec<P>>();
            &owned
        }
    };
    let band_rows = band_rows_for(w, h);
    let mut out = vec![0.0f32; h * w];
    let ok: bool = out
        .par_chunks_mut(band_rows * w)
        .enumerate()
        .map_init(
            || plan.scratch_for::<P>(band_rows),
            |scratch, (bi, chunk)| {
                let r0 = bi * band_rows;
                let r1 = (r0 + band_rows).min(h);
                plan.band(data, r0, r1, scratch, chunk, None)
            },
        )
        .reduce(|| true, |x, y| x && y);
    if !ok {
        return Err(CoreError::value("frame", "contains NaN or infinite pixels"));
    }
    Array2::from_shape_vec((h, w), out).map_err(|e| CoreError::shape("frame", e.to_string()))
}

/// Rows per band so that a band's f32 rows stay in a core's cache (~256 KiB), at least 16.
pub fn band_rows_for(width: usize, height: usize) -> usize {
    let rows = (512 * 1024) / (4 * width.max(1));
    rows.clamp(16, 256).min(height.max(1))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn naive(img: &Array2<f32>, se: StructuringElement, pol: Polarity) -> Array2<f32> {
        let (h, w) = img.dim();
        let m = se.mask();
        let (sh, sw) = se.shape();
        let (a, b) = ((sh / 2) as isize, (sw / 2) as isize);
        let op = |src: &Array2<f32>, max: bool| {
            Array2::from_shape_fn((h, w), |(r, c)| {
                let mut v = if max {
                    f32::NEG_INFINITY
                } else {
                    f32::INFINITY
                };
                for i in 0..sh {
                    for j in 0..sw {
                        if !m[[i, j]] {
                            continue;
                        }
                        let rr = r as isize + i as isize - a;
                        let cc = c as isize + j as isize - b;
                        if rr < 0 || cc < 0 || rr >= h as isize || cc >= w as isize {
                            continue;
                        }
                        let x = src[[rr as usize, cc as usize]];
                        v = if max { v.max(x) } else { v.min(x) };
                    }
                }
                v
            })
        };
        let close = op(&op(img, true), false);
        let open = op(&op(img, false), true);
        match pol {
            Polarity::Dark => &close - img,
            Polarity::Bright => img - &open,
            Polarity::Both => Array2::from_shape_fn((h, w), |(r, c)| {
                (close[[r, c]] - img[[r, c]]).max(img[[r, c]] - open[[r, c]])
            }),
        }
    }

    fn lcg_image(h: usize, w: usize, seed: u64) -> Array2<f32> {
        let mut s = seed;
        Array2::from_shape_fn((h, w), |_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) % 256) as f32
        })
    }

    /// Every instruction-set level (crate::simd, forced per plan) gives the baseline kernels'
    /// result bit for bit, for u8 / u16 / f32 frames of odd sizes and every polarity.
    #[test]
    fn simd_levels_equal_the_baseline_bit_for_bit() {
        use crate::simd::Level;
        let levels = [Level::Baseline, Level::Avx2, Level::Avx512];
        for (spec, h, w) in [
            ("rect:5", 37, 53),
            ("rect:3", 19, 131),
            ("disk:2", 29, 67),
            ("rect:7x3", 41, 9),
        ] {
            let se = StructuringElement::parse(spec).unwrap();
            let img = lcg_image(h, w, (h * w) as u64);
            let u8img: Vec<u8> = img.iter().map(|&v| v as u8).collect();
            let u16img: Vec<u16> = img.iter().map(|&v| (v as u16) * 251 + 3).collect();
            let f32img: Vec<f32> = img.iter().map(|&v| v * 0.37 - 11.0).collect();
            for pol in [Polarity::Dark, Polarity::Bright, Polarity::Both] {
                let run = |level: Level| -> (Vec<f32>, Vec<f32>, Vec<f32>) {
                    let plan = MorphPlan::new(h, w, se, pol)
                        .unwrap()
                        .with_level(Some(level));
                    let mut s = plan.scratch(h);
                    let mut outs = (
                        vec![0.0f32; h * w],
                        vec![0.0f32; h * w],
                        vec![0.0f32; h * w],
                    );
                    assert!(plan.band(&u8img, 0, h, &mut s, &mut outs.0, None));
                    assert!(plan.band(&u16img, 0, h, &mut s, &mut outs.1, None));
                    assert!(plan.band(&f32img, 0, h, &mut s, &mut outs.2, None));
                    outs
                };
                let base = run(Level::Baseline);
                for &level in &levels[1..] {
                    let got = run(level);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&got.0), bits(&base.0), "u8 {spec} {pol:?} {level:?}");
                    assert_eq!(bits(&got.1), bits(&base.1), "u16 {spec} {pol:?} {level:?}");
                    assert_eq!(bits(&got.2), bits(&base.2), "f32 {spec} {pol:?} {level:?}");
                }
                // and the baseline is right (independent naive reference)
                let want = naive(&img, se, pol);
                let got: Vec<f32> = base.0.clone();
                assert_eq!(
                    got,
                    want.iter().copied().collect::<Vec<_>>(),
                    "{spec} {pol:?}"
                );
            }
        }
    }

    /// The horizontal pass as it was, row by row (one loop over each row's interior, edges
    /// clipped, or shifted passes for wider segments).
    fn horizontal_reference<P: Pixel, const MAX: bool>(row: &[P], hw: usize, out: &mut [P]) {
        let w = row.len();
        if hw > 0 && w > 2 * hw && hw <= 2 {
            let n = w - 2 * hw;
            for i in 0..n {
                out[hw + i] = if hw == 1 {
                    ext::<P, MAX>(ext::<P, MAX>(row[i], row[i + 1]), row[i + 2])
                } else {
                    ext::<P, MAX>(
                        ext::<P, MAX>(
                            ext::<P, MAX>(row[i], row[i + 1]),
                            ext::<P, MAX>(row[i + 2], row[i + 3]),
                        ),
                        row[i + 4],
                    )
                };
            }
            for c in (0..hw).chain(w - hw..w) {
                let lo = c.saturating_sub(hw);
                let hi = (c + hw + 1).min(w);
                out[c] = row[lo..hi].iter().copied().fold(row[c], ext::<P, MAX>);
            }
            return;
        }
        out.copy_from_slice(row);
        for d in 1..=hw.min(w - 1) {
            for (o, &v) in out[..w - d].iter_mut().zip(&row[d..]) {
                *o = ext::<P, MAX>(*o, v);
            }
            for (o, &v) in out[d..].iter_mut().zip(&row[..w - d]) {
                *o = ext::<P, MAX>(*o, v);
            }
        }
    }

    /// The vertical pass as it was before the rows with all five sources ran as one pass.
    #[allow(clippy::too_many_arguments)]
    fn vertical_reference<P: Pixel, const MAX: bool>(
        plan: &MorphPlan,
        horiz: &[P],
        s0: usize,
        s1: usize,
        cap: usize,
        o0: usize,
        o1: usize,
        out: &mut [P],
    ) {
        let w = plan.width;
        let a = plan.a as isize;
        let block = cap * w;
        for (oi, r) in (o0..o1).enumerate() {
            let dst = &mut out[oi * w..(oi + 1) * w];
            let mut first = true;
            let all_rows = r as isize - a >= s0 as isize && r as isize + a < s1 as isize;
            if all_rows && plan.hw_index.len() == 5 {
                let row = |di: usize| {
                    let k = plan.hw_index[di];
                    let start = k * block + (r + di - plan.a - s0) * w;
                    &horiz[start..start + w]
                };
                for (i, d) in dst.iter_mut().enumerate() {
                    *d = ext::<P, MAX>(
                        ext::<P, MAX>(
                            ext::<P, MAX>(row(0)[i], row(1)[i]),
                            ext::<P, MAX>(row(2)[i], row(3)[i]),
                        ),
                        row(4)[i],
                    );
                }
                continue;
            }
            for (di, &k) in plan.hw_index.iter().enumerate() {
                let sr = r as isize + di as isize - a;
                if sr < s0 as isize || sr >= s1 as isize {
                    continue;
                }
                let start = k * block + (sr as usize - s0) * w;
                let src = &horiz[start..start + w];
                if first {
                    dst.copy_from_slice(src);
                    first = false;
                } else {
                    for (d, &v) in dst.iter_mut().zip(src) {
                        *d = ext::<P, MAX>(*d, v);
                    }
                }
            }
        }
    }

    /// The one-pass vertical extremum equals the row-by-row form bit for bit (f32 with ±0 and
    /// ties, u8), for every window of output rows against every window of source rows.
    #[test]
    fn one_pass_vertical_equals_the_row_by_row_form_bit_for_bit() {
        fn check<P: Pixel + std::fmt::Debug>(plan: &MorphPlan, horiz: &[P], h: usize, cap: usize) {
            let w = plan.width;
            for s0 in 0..4.min(h) {
                for s1 in (s0 + 1..=h).rev().take(4) {
                    for o0 in s0..s1 {
                        for o1 in (o0 + 1..=s1).rev().take(3) {
                            let mut got = vec![P::default(); (o1 - o0) * w];
                            let mut want = got.clone();
                            plan.vertical::<P, true>(horiz, s0, s1, cap, o0, o1, &mut got);
                            vertical_reference::<P, true>(
                                plan, horiz, s0, s1, cap, o0, o1, &mut want,
                            );
                            assert_eq!(format!("{got:?}"), format!("{want:?}"));
                            plan.vertical::<P, false>(horiz, s0, s1, cap, o0, o1, &mut got);
                            vertical_reference::<P, false>(
                                plan, horiz, s0, s1, cap, o0, o1, &mut want,
                            );
                            assert_eq!(format!("{got:?}"), format!("{want:?}"));
                        }
                    }
                }
            }
        }
        for (spec, h, w) in [
            ("rect:5", 14, 7),
            ("disk:2", 12, 67),
            ("rect:3", 9, 5),
            ("rect:5", 11, 640),
        ] {
            let se = StructuringElement::parse(spec).unwrap();
            let plan = MorphPlan::new(h, w, se, Polarity::Dark).unwrap();
            let cap = h;
            let horiz = tie_values(cap * w * plan.hws.len(), (h * w) as u64);
            check(&plan, &horiz, h, cap);
            let h8: Vec<u8> = horiz.iter().map(|&v| (v * 4.0 + 40.0) as u8).collect();
            check(&plan, &h8, h, cap);
        }
    }

    /// The same tie-rich values as u8 and u16 grey levels.
    fn as_grey_levels(f: &[f32]) -> (Vec<u8>, Vec<u16>) {
        (
            f.iter().map(|&v| (v * 4.0 + 40.0) as u8).collect(),
            f.iter().map(|&v| (v * 900.0 + 9000.0) as u16).collect(),
        )
    }

    /// f32 values with many ties and both signed zeros (the order of `max`/`min` decides the sign).
    fn tie_values(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                match (s >> 33) % 7 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => 3.0,
                    3 => -2.5,
                    _ => ((s >> 41) % 64) as f32 * 0.25 - 8.0,
                }
            })
            .collect()
    }

    /// The horizontal pass (the band as one long array) equals the row-by-row form bit for bit (u8, u16, f32 with ±0
    /// and ties; every width 1…200 and long rows; half-widths 0…3; every level).
    #[test]
    fn one_pass_horizontal_equals_the_row_by_row_form_bit_for_bit() {
        fn check<P: Pixel + std::fmt::Debug>(plan: &MorphPlan, rows: &[P], w: usize, what: &str) {
            let nr = rows.len() / w;
            let mut horiz = vec![P::default(); nr * w * plan.hws.len()];
            for level in [Level::Baseline, Level::Avx2, Level::Avx512] {
                let bits = |v: &[P]| format!("{v:?}");
                crate::simd::dispatch_at(level, || {
                    plan.horizontal::<P, true>(rows, &mut horiz, nr)
                });
                let max_got = horiz.clone();
                crate::simd::dispatch_at(level, || {
                    plan.horizontal::<P, false>(rows, &mut horiz, nr)
                });
                for (k, &hw) in plan.hws.iter().enumerate() {
                    for (ri, row) in rows.chunks_exact(w).enumerate() {
                        let at = k * nr * w + ri * w;
                        let mut want = vec![P::default(); w];
                        horizontal_reference::<P, true>(row, hw, &mut want);
                        assert_eq!(
                            bits(&max_got[at..at + w]),
                            bits(&want),
                            "max {what} w={w} hw={hw}"
                        );
                        horizontal_reference::<P, false>(row, hw, &mut want);
                        assert_eq!(
                            bits(&horiz[at..at + w]),
                            bits(&want),
                            "min {what} w={w} hw={hw}"
                        );
                    }
                }
            }
        }
        use crate::simd::Level;
        let widths: Vec<usize> = (1..=200).chain([255, 638, 640, 1000, 1920, 2000]).collect();
        for spec in ["rect:3", "rect:5", "disk:2", "rect:1x7", "disk:3"] {
            let se = StructuringElement::parse(spec).unwrap();
            let (sh, sw) = se.shape();
            for &w in &widths {
                if w < sw {
                    continue;
                }
                let nr = 3.max(sh);
                let plan = MorphPlan::new(nr, w, se, Polarity::Dark).unwrap();
                let f = tie_values(nr * w, (w * 31 + sh) as u64);
                let (u8s, u16s) = as_grey_levels(&f);
                check(&plan, &u8s, w, spec);
                check(&plan, &u16s, w, spec);
                check(&plan, &f, w, spec);
            }
        }
    }

    /// `band_hat` (the hat written straight into the caller's rows) gives `band`'s values bit for
    /// bit: its `hat` and, converted, its f32 output (the in-place form), for every polarity, pixel
    /// type, band split and width.
    #[test]
    fn band_hat_equals_band_bit_for_bit() {
        for (spec, h, w) in [
            ("rect:5", 23, 5),
            ("rect:5", 37, 69),
            ("rect:3", 19, 131),
            ("disk:2", 29, 67),
            ("rect:7x3", 41, 9),
            ("rect:5", 12, 2000),
        ] {
            let se = StructuringElement::parse(spec).unwrap();
            let f = tie_values(h * w, (h * w) as u64);
            let (u8s, u16s) = as_grey_levels(&f);
            fn one<P: Pixel + std::fmt::Debug>(plan: &MorphPlan, img: &[P], h: usize, w: usize) {
                for bands in [1usize, 2, 5] {
                    let br = h.div_ceil(bands);
                    let mut s = plan.scratch(br);
                    let mut out = vec![0.0f32; h * w];
                    let mut hat_a = vec![P::default(); h * w];
                    let mut hat_b = vec![P::default(); h * w];
                    let mut r0 = 0;
                    while r0 < h {
                        let r1 = (r0 + br).min(h);
                        let (a, b) = (r0 * w, r1 * w);
                        assert!(plan.band(img, r0, r1, &mut s, &mut out[a..b], None));
                        let mut tmp = vec![0.0f32; b - a];
                        assert!(plan.band(img, r0, r1, &mut s, &mut tmp, Some(&mut hat_a[a..b])));
                        assert_eq!(
                            tmp.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                            out[a..b].iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                        );
                        assert!(plan.band_hat(img, r0, r1, &mut s, &mut hat_b[a..b]));
                        r0 = r1;
                    }
                    assert_eq!(format!("{hat_a:?}"), format!("{hat_b:?}"));
                    let conv: Vec<u32> = hat_b.iter().map(|v| v.to_f32().to_bits()).collect();
                    let want: Vec<u32> = out.iter().map(|v| v.to_bits()).collect();
                    assert_eq!(conv, want);
                }
            }
            for pol in [Polarity::Dark, Polarity::Bright, Polarity::Both] {
                let plan = MorphPlan::new(h, w, se, pol).unwrap();
                one(&plan, &u8s, h, w);
                one(&plan, &u16s, h, w);
                one(&plan, &f, h, w);
            }
        }
    }

    #[test]
    fn matches_naive_for_several_elements() {
        for (spec, h, w) in [
            ("rect:5", 23, 17),
            ("rect:3x7", 9, 40),
            ("disk:2", 30, 11),
            ("disk:3", 7, 7),
            ("rect:1", 3, 4),
            ("rect:7x1", 50, 9),
        ] {
            let se = StructuringElement::parse(spec).unwrap();
            let img = lcg_image(h, w, 7);
            for pol in [Polarity::Dark, Polarity::Bright, Polarity::Both] {
                let got = morphology(img.view(), se, pol).unwrap();
                let want = naive(&img, se, pol);
                assert_eq!(got, want, "{spec} {pol:?}");
            }
        }
    }

    /// The one-off [`morphology`] allocates scratch for the frame's pixel type only
    /// ([`MorphPlan::scratch_for`]): u8 and u16 frames (integer grey levels, exact in f32) give
    /// the naive reference of the same frame as f32, over several bands and every polarity.
    #[test]
    fn one_off_morphology_of_integer_frames_matches_naive() {
        let se = StructuringElement::parse("rect:5").unwrap();
        for (h, w) in [(300, 7), (41, 640), (9, 5)] {
            let img = lcg_image(h, w, 11);
            let img8 = img.mapv(|v| v as u8);
            let img16 = img.mapv(|v| (v as u16) * 257);
            let img16f = img16.mapv(|v| v as f32);
            for pol in [Polarity::Dark, Polarity::Bright, Polarity::Both] {
                let want8 = naive(&img, se, pol);
                assert_eq!(
                    morphology(img8.view(), se, pol).unwrap(),
                    want8,
                    "u8 {h}x{w} {pol:?}"
                );
                let want16 = naive(&img16f, se, pol);
                assert_eq!(
                    morphology(img16.view(), se, pol).unwrap(),
                    want16,
                    "u16 {h}x{w} {pol:?}"
                );
            }
        }
    }

    #[test]
    fn bands_match_whole_frame() {
        // a tall image crosses several bands
        let img = lcg_image(300, 5, 3);
        let se = StructuringElement::parse("rect:5").unwrap();
        let got = morphology(img.view(), se, Polarity::Both).unwrap();
        assert_eq!(got, naive(&img, se, Polarity::Both));
    }

    #[test]
    fn disk_mask_shape() {
        let m = StructuringElement::parse("disk:2").unwrap().mask();
        let count = m.iter().filter(|&&x| x).count();
        assert_eq!(count, 13); // |dr|<=2: widths 1,3,5,3,1
    }

    #[test]
    fn bad_specs_and_small_frames() {
        for bad in [
            "rect", "rect:4", "rect:3x4", "box:3", "disk:x", "rect:0", "rect:999",
        ] {
            assert!(StructuringElement::parse(bad).is_err(), "{bad}");
        }
        let img = Array2::<f32>::zeros((3, 3));
        let e = morphology(
            img.view(),
            StructuringElement::parse("rect:5").unwrap(),
            Polarity::Dark,
        )
        .unwrap_err();
        assert!(matches!(e, CoreError::Shape { .. }));
        assert!(Polarity::parse("grey").is_err());
    }

    #[test]
    fn nan_is_an_error() {
        let mut img = Array2::<f32>::zeros((8, 8));
        img[[3, 3]] = f32::NAN;
        assert!(
            morphology(
                img.view(),
                StructuringElement::parse("rect:3").unwrap(),
                Polarity::Dark
            )
            .is_err()
        );
    }
}
