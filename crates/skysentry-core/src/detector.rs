//! The streaming detection front end (paper Fig. 2): morphology (Section II-A) → bank of HMM filters
//! (eqs. (1)–(2)) → detection rules (eqs. (8), (9) and the ISD baseline).
//!
//! One fused, parallel pass per frame: each worker takes a group of rows and, band by band, computes
//! the morphology rows into the measurement buffer while they are in cache, then the HMM prediction
//! and measurement update of every filter for those rows, then eq. (9) on the completed rows. All
//! buffers are allocated at construction; `step` allocates nothing.
//!
//! Filter bank semantics: each statistic is the maximum over the filters; its peak is the peak of the
//! filter that attains it (ties: the lowest filter index). The ISD statistic is that of the filter with
//! the smallest `X̂^{N+1}`, and `isd_peak` is that filter's MAP pixel (its Greedy 1 peak).
//!
//! Sky mask: evidence only on the sky (`b = 1` elsewhere), and the maxima of eqs. (8)–(9), their
//! peaks, the declarations and `isd_peak` range over the sky pixels only (see [`crate::hmm`]).

use crate::error::{CoreError, CoreResult};
use crate::hmm::{HmmBank, HmmParams, Patch, YSource};
use crate::morphology::{
    HatStore, MorphPlan, MorphScratch, Pixel, PixelKind, Polarity, StructuringElement,
};
use crate::rules::{Declaration, FrameStats, Thresholds, declare};
use rayon::prelude::*;

/// The whole front end over `H × W` frames.
#[derive(Debug, Clone)]
pub struct Detector {
    plan: MorphPlan,
    bank: HmmBank,
    hats: HatStore,
    thresholds: Thresholds,
    frame: u64,
    stats: FrameStats,
    decls: Vec<Declaration>,
}

impl Detector {
    /// Build a detector; fails if the shape is empty or smaller than the structuring element, or on any
    /// invalid parameter (each error names its argument).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        height: usize,
        width: usize,
        se: StructuringElement,
        polarity: Polarity,
        patches: Vec<Patch>,
        params: HmmParams,
        thresholds: Thresholds,
        mask: Option<&[bool]>,
    ) -> CoreResult<Self> {
        let plan = MorphPlan::new(height, width, se, polarity)?;
        let mut bank = HmmBank::new(height, width, patches, params, mask)?;
        bank.attach_morph(&plan);
        let mut d = Self {
            plan,
            bank,
            hats: HatStore::new(height * width),
            thresholds,
            frame: 0,
            stats: FrameStats {
                frame: 0,
                greedy1: 0.0,
                greedy1_peak: (0, 0),
                greedy2: 0.0,
                greedy2_peak: (0, 0),
                isd: 0.0,
                isd_log10: 0.0,
                isd_peak: (0, 0),
            },
            decls: Vec::with_capacity(4),
        };
        d.reset();
        Ok(d)
    }

    /// The detector with its rule maxima (and so its declarations) restricted to `search`, a region
    /// separate from the evidence mask (see [`HmmBank::with_search_mask`]); reset to frame 0.
    pub fn with_search_mask(mut self, search: Option<&[bool]>) -> CoreResult<Self> {
        self.bank = self.bank.with_search_mask(search)?;
        self.reset();
        Ok(self)
    }

    /// Back to the initial condition (π, frame 0); the configuration is kept.
    pub fn reset(&mut self) {
        self.bank.reset();
        self.hats.set_last(None);
        self.frame = 0;
        self.decls.clear();
        self.stats = self.combine();
    }

    /// Frame shape `(H, W)`.
    pub fn shape(&self) -> (usize, usize) {
        self.bank.shape()
    }
    /// The HMM bank.
    pub fn bank(&self) -> &HmmBank {
        &self.bank
    }
    /// Index of the last frame stepped (0 before the first).
    pub fn frame_index(&self) -> u64 {
        self.frame
    }
    /// The last frame's statistics.
    pub fn stats(&self) -> &FrameStats {
        &self.stats
    }
    /// The last frame's declarations.
    pub fn declarations(&self) -> &[Declaration] {
        &self.decls
    }
    /// The last frame's morphology output (f32 grey levels, row-major) written into `out`; zeros
    /// before the first frame or after a failed step.
    pub fn morphology_output_into(&self, out: &mut [f32]) -> CoreResult<()> {
        let (h, w) = self.shape();
        if out.len() != h * w {
            return Err(CoreError::shape(
                "out",
                format!("has {} pixels, expected {}", out.len(), h * w),
            ));
        }
        self.hats.to_f32_into(out);
        Ok(())
    }

    /// The last frame's morphology output as a new vector (see [`Self::morphology_output_into`]).
    pub fn morphology_output(&self) -> Vec<f32> {
        let (h, w) = self.shape();
        let mut out = vec![0.0; h * w];
        self.hats.to_f32_into(&mut out);
        out
    }
    /// The thresholds.
    pub fn thresholds(&self) -> Thresholds {
        self.thresholds
    }

    /// Process one frame (row-major `H × W`). On error the detector state is unchanged.
    pub fn step<P: Pixel>(
        &mut self,
        frame: &[P],
        height: usize,
        width: usize,
    ) -> CoreResult<&FrameStats> {
        let (h, w) = self.shape();
        if (height, width) != (h, w) {
            return Err(CoreError::shape(
                "frame",
                format!("shape changed from {h}x{w} to {height}x{width}"),
            ));
        }
        if frame.len() != h * w {
            return Err(CoreError::shape(
                "frame",
                format!("has {} pixels, expected {}", frame.len(), h * w),
            ));
        }
        // the state is updated in place: reject non-finite frames before touching it
        let finite = P::KIND != PixelKind::F32
            || frame
                .par_chunks(1 << 16)
                .all(|c| c.iter().fold(true, |acc, &v| acc & v.is_finite_px()));
        if !finite {
            return Err(CoreError::value("frame", "contains NaN or infinite pixels"));
        }
        let plan = &self.plan;
        let fill = |r0: usize, r1: usize, s: &mut MorphScratch, hat: &mut [P]| {
            plan.band_hat(frame, r0, r1, s, hat)
        };
        // the hat buffer is overwritten by the pass: after a failed step there is no morphology output
        self.hats.set_last(None);
        self.bank.step_with(YSource::Fill {
            hat: P::hat_buf(&mut self.hats),
            fill: &fill,
        })?;
        self.hats.set_last(Some(P::KIND));
        self.frame += 1;
        self.stats = self.combine();
        declare(&self.stats, &self.thresholds, &mut self.decls);
        Ok(&self.stats)
    }

    /// Combine the bank's per-filter statistics (max over filters, see the module docs).
    fn combine(&self) -> FrameStats {
        let st = self.bank.stats();
        let mut g1 = 0usize;
        let mut g2 = 0usize;
        let mut isd = 0usize;
        for (f, s) in st.iter().enumerate() {
            if s.greedy1 > st[g1].greedy1 {
                g1 = f;
            }
            if s.greedy2 > st[g2].greedy2 {
                g2 = f;
            }
            if s.log_out < st[isd].log_out {
                isd = f;
            }
        }
        let lo = st.get(isd).map(|s| s.log_out).unwrap_or(0.0);
        FrameStats {
            frame: self.frame,
            greedy1: st.get(g1).map(|s| s.greedy1).unwrap_or(0.0),
            greedy1_peak: st.get(g1).map(|s| s.greedy1_peak).unwrap_or((0, 0)),
            greedy2: st.get(g2).map(|s| s.greedy2).unwrap_or(0.0),
            greedy2_peak: st.get(g2).map(|s| s.greedy2_peak).unwrap_or((0, 0)),
            isd: -lo.exp_m1(),
            isd_log10: -lo / std::f64::consts::LN_10,
            isd_peak: st.get(isd).map(|s| s.greedy1_peak).unwrap_or((0, 0)),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::rules::Rule;

    fn det(h: usize, w: usize, th: Thresholds) -> Detector {
        Detector::new(
            h,
            w,
            StructuringElement::parse("rect:5").unwrap(),
            Polarity::Dark,
            vec![Patch::paper(), Patch::full()],
            HmmParams {
                p_enter: 0.01,
                p_exit: 0.01,
                scale: 1.0,
            },
            th,
            None,
        )
        .unwrap()
    }

    #[test]
    fn dark_target_is_declared_at_its_pixel() {
        let (h, w) = (40, 50);
        let mut th = Thresholds::default();
        th.set(Rule::Greedy1, 0.5).unwrap();
        let mut d = det(h, w, th);
        let mut frame = vec![100u8; h * w];
        frame[20 * w + 25] = 60;
        let mut declared = None;
        for _ in 0..30 {
            d.step(&frame, h, w).unwrap();
            if let Some(x) = d.declarations().first() {
                declared = Some((x.row, x.col));
                break;
            }
        }
        assert_eq!(declared, Some((20, 25)));
        assert_eq!(d.morphology_output()[20 * w + 25], 40.0);
        let mut out = vec![0.0; h * w];
        d.morphology_output_into(&mut out).unwrap();
        assert_eq!(out, d.morphology_output());
    }

    /// The fused pass reads the hat in the frame's own type (u8 / u16 / f32) as its measurement:
    /// bit for bit the bank stepped on the f32 morphology output (the form before, which converted
    /// each band to f32 first) — statistics, every posterior bit and the out-of-image state — for
    /// widths 5…2000, both patches, with and without masks, and the declarations' frames equal.
    #[test]
    fn hat_read_in_its_own_type_equals_the_f32_measurement_bit_for_bit() {
        fn lcg(s: &mut u64) -> u64 {
            *s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *s >> 33
        }
        fn run<P: Pixel>(
            h: usize,
            w: usize,
            frames: &[Vec<P>],
            mask: Option<&[bool]>,
            patches: Vec<Patch>,
            search: Option<&[bool]>,
        ) {
            let params = HmmParams {
                p_enter: 0.01,
                p_exit: 0.01,
                scale: 0.7,
            };
            let se = StructuringElement::parse("rect:5").unwrap();
            let mut d = Detector::new(
                h,
                w,
                se,
                Polarity::Dark,
                patches.clone(),
                params,
                Thresholds::default(),
                mask,
            )
            .unwrap()
            .with_search_mask(search)
            .unwrap();
            let mut bank = HmmBank::new(h, w, patches, params, mask)
                .unwrap()
                .with_search_mask(search)
                .unwrap();
            let plan = MorphPlan::new(h, w, se, Polarity::Dark).unwrap();
            let mut s = plan.scratch(h);
            let mut y = vec![0.0f32; h * w];
            let (mut pa, mut pb) = (vec![0.0f32; h * w], vec![0.0f32; h * w]);
            for f in frames {
                d.step(f, h, w).unwrap();
                assert!(plan.band(f, 0, h, &mut s, &mut y, None));
                bank.step(&y).unwrap();
                for k in 0..bank.n_filters() {
                    let (a, b) = (&d.bank().stats()[k], &bank.stats()[k]);
                    assert_eq!(a.greedy1.to_bits(), b.greedy1.to_bits(), "h={h} w={w}");
                    assert_eq!(a.greedy2.to_bits(), b.greedy2.to_bits(), "h={h} w={w}");
                    assert_eq!(
                        (a.greedy1_peak, a.greedy2_peak),
                        (b.greedy1_peak, b.greedy2_peak)
                    );
                    assert_eq!(a.log_out.to_bits(), b.log_out.to_bits());
                    d.bank().posterior_into(k, &mut pa).unwrap();
                    bank.posterior_into(k, &mut pb).unwrap();
                    assert!(
                        pa.iter().zip(&pb).all(|(x, y)| x.to_bits() == y.to_bits()),
                        "h={h} w={w}"
                    );
                }
                let mut m = vec![0.0f32; h * w];
                d.morphology_output_into(&mut m).unwrap();
                assert!(m.iter().zip(&y).all(|(x, y)| x.to_bits() == y.to_bits()));
            }
        }
        let mut seed = 11u64;
        for &(h, w) in &[
            (5, 5),
            (9, 6),
            (13, 17),
            (11, 63),
            (10, 64),
            (12, 65),
            (9, 69),
            (8, 130),
            (7, 641),
            (6, 2000),
        ] {
            let frames8: Vec<Vec<u8>> = (0..4)
                .map(|_| {
                    (0..h * w)
                        .map(|_| (100 + lcg(&mut seed) % 9 * 7) as u8)
                        .collect()
                })
                .collect();
            let frames16: Vec<Vec<u16>> = frames8
                .iter()
                .map(|f| f.iter().map(|&v| v as u16 * 211).collect())
                .collect();
            let framesf: Vec<Vec<f32>> = frames8
                .iter()
                .map(|f| f.iter().map(|&v| v as f32 * 0.25 - 3.0).collect())
                .collect();
            let mask: Vec<bool> = (0..h * w)
                .map(|_| !lcg(&mut seed).is_multiple_of(5))
                .collect();
            let search: Vec<bool> = (0..h * w)
                .map(|_| !lcg(&mut seed).is_multiple_of(3))
                .collect();
            let unequal = Patch::new(
                vec![(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (1, 1)],
                vec![0.5, 0.125, 0.125, 0.0625, 0.125, 0.0625],
            )
            .unwrap();
            for patches in [
                vec![Patch::paper()],
                vec![Patch::paper(), Patch::full()],
                vec![unequal, Patch::full()],
            ] {
                run(h, w, &frames8, None, patches.clone(), None);
                run(h, w, &frames8, Some(&mask), patches.clone(), Some(&search));
                run(h, w, &frames16, None, patches.clone(), Some(&search));
                run(h, w, &framesf, Some(&mask), patches.clone(), None);
            }
        }
    }

    #[test]
    fn errors_leave_state_unchanged() {
        let mut d = det(10, 10, Thresholds::default());
        let mut f = vec![1.0f32; 100];
        d.step(&f, 10, 10).unwrap();
        let before = d.bank().log_out(0);
        f[5] = f32::INFINITY;
        assert!(d.step(&f, 10, 10).is_err());
        assert_eq!(d.frame_index(), 1);
        assert_eq!(d.bank().log_out(0), before);
        assert!(d.step(&[0u8; 90], 9, 10).is_err());
        assert!(
            Detector::new(
                3,
                3,
                StructuringElement::parse("rect:5").unwrap(),
                Polarity::Dark,
                vec![Patch::paper()],
                HmmParams {
                    p_enter: 0.01,
                    p_exit: 0.01,
                    scale: 1.0
                },
                Thresholds::default(),
                None
            )
            .is_err()
        );
    }
}
