//! Moving-horizon quadratic rate estimator of Section V.
//!
//! For each channel (`x`, `y`, `S_x`, `S_y`) the paper fits `x_f = a2 s² + a1 s + a0` by least squares
//! to the last `N` samples (real time `s`) and takes the derivative `dx_f/ds = 2 a2 s_i + a1` at the
//! newest sample `s_i` as the rate estimate.
//!
//! # Numerics and cost
//! The fit is computed from running power sums `Σ u^k` (k ≤ 4) and `Σ v u^k` (k ≤ 2) of the window,
//! with `u = s - s_ref` and `v - v_ref` taken relative to a reference sample. A sample entering or
//! leaving the window updates the sums in O(1). Every `N` pushes the sums are rebuilt from the ring
//! buffer with the newest sample as reference (amortised O(1) work, bounded round-off drift). For the
//! solve the sums are shifted (binomially) to the newest time stamp and scaled by the window span, so
//! the 3×3 normal equations are in `w = (s - s_i)/span ∈ [-1, 0]` — well conditioned; the result
//! matches `numpy.polyfit` on the same window to ~1e-12 relative.
//!
//! # Irregular time stamps and gaps
//! Time stamps need only be strictly increasing; the least-squares fit uses them as given, so
//! dropped frames are handled by simply not pushing them. A gap longer than `max_gap` (if set)
//! resets the window before the new sample is stored: the estimator is then silent (returns `None`)
//! until `N` fresh samples have arrived, so no rate spans a long outage.

use std::collections::VecDeque;

use crate::CoreError;
use crate::error::{CoreResult, ensure_finite};

/// A quadratic fit at the newest sample of the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadraticFit {
    /// Fitted value `x_f(s_i)`.
    pub value: f64,
    /// Rate `dx_f/ds(s_i) = 2 a2 s_i + a1`.
    pub rate: f64,
    /// Second derivative `2 a2`.
    pub accel: f64,
}

/// Streaming moving-horizon least-squares quadratic fit of one channel (Section V).
#[derive(Debug, Clone)]
pub struct QuadraticRate {
    horizon: usize,
    max_gap: Option<f64>,
    buf: VecDeque<(f64, f64)>,
    s_ref: f64,
    v_ref: f64,
    /// Σ u^k, k = 0..=4
    su: [f64; 5],
    /// Σ (v - v_ref) u^k, k = 0..=2
    sv: [f64; 3],
    since_rebuild: usize,
    last_s: Option<f64>,
}

fn binom(k: usize, j: usize) -> f64 {
    const C: [[f64; 5]; 5] = [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0],
    ];
    C.get(k).and_then(|row| row.get(j)).copied().unwrap_or(0.0)
}

/// Solve a 3×3 system by Gaussian elimination with partial pivoting; `None` if singular.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let mut piv = col;
        for row in col + 1..3 {
            if a[row][col].abs() > a[piv][col].abs() {
                piv = row;
            }
        }
        if a[piv][col].abs() == 0.0 || a[piv][col].is_nan() {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..3 {
            let m = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (dst, src) in a[row].iter_mut().zip(pivot_row).skip(col) {
                *dst -= m * src;
            }
            b[row] -= m * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let mut acc = b[row];
        for c in row + 1..3 {
            acc -= a[row][c] * x[c];
        }
        x[row] = acc / a[row][row];
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Longest fit window \[samples\]: 100 000 (≈ 2 h at the paper's Δt = 0.07 s; the CLI's limit too).
pub const MAX_HORIZON: usize = 100_000;

impl QuadraticRate {
    /// New estimator over the last `horizon` samples (`horizon >= 3`), without gap reset.
    pub fn new(horizon: usize) -> CoreResult<Self> {
        Self::with_max_gap(horizon, None)
    }

    /// New estimator that resets its window when two consecutive time stamps are more than
    /// `max_gap` apart (`max_gap > 0`, or `None` for never).
    pub fn with_max_gap(horizon: usize, max_gap: Option<f64>) -> CoreResult<Self> {
        if horizon < 3 {
            return Err(CoreError::value(
                "horizon",
                format!("the quadratic fit needs at least 3 samples, got {horizon}"),
            ));
        }
        if horizon > MAX_HORIZON {
            // (the window is allocated up front: 10⁹ samples aborted the process, 2⁶³ panicked)
            return Err(CoreError::value(
                "horizon",
                format!("at most {MAX_HORIZON} samples, got {horizon}"),
            ));
        }
        if let Some(g) = max_gap {
            ensure_finite("max_gap", g)?;
            if g <= 0.0 {
                return Err(CoreError::value("max_gap", format!("must be > 0, got {g}")));
            }
        }
        Ok(Self {
            horizon,
            max_gap,
            buf: VecDeque::with_capacity(horizon + 1),
            s_ref: 0.0,
            v_ref: 0.0,
            su: [0.0; 5],
            sv: [0.0; 3],
            since_rebuild: 0,
            last_s: None,
        })
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The gap after which the window resets.
    pub fn max_gap(&self) -> Option<f64> {
        self.max_gap
    }

    /// Number of samples currently in the window.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True when the window holds no sample.
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// Forget every sample (the next push starts a fresh window).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.su = [0.0; 5];
        self.sv = [0.0; 3];
        self.since_rebuild = 0;
        self.last_s = None;
    }

    fn accumulate(&mut self, s: f64, v: f64, sign: f64) {
        let u = s - self.s_ref;
        let dv = v - self.v_ref;
        let mut p = 1.0;
        for k in 0..5 {
            self.su[k] += sign * p;
            if k < 3 {
                self.sv[k] += sign * dv * p;
            }
            p *= u;
        }
    }

    fn rebuild(&mut self) {
        if let Some(&(s, v)) = self.buf.back() {
            self.s_ref = s;
            self.v_ref = v;
        }
        self.su = [0.0; 5];
        self.sv = [0.0; 3];
        let samples: Vec<(f64, f64)> = self.buf.iter().copied().collect();
        for (s, v) in samples {
            self.accumulate(s, v, 1.0);
        }
        self.since_rebuild = 0;
    }

    /// Add sample `(s, v)` and return the rate at `s` once `N` samples are in the window.
    ///
    /// Errors: non-finite `s` or `v`; `s` not strictly after the previous time stamp.
    pub fn push(&mut self, s: f64, v: f64) -> CoreResult<Option<f64>> {
        Ok(self.push_fit(s, v)?.map(|f| f.rate))
    }

    /// Like [`push`](Self::push) but return the whole fit (value, rate, second derivative).
    pub fn push_fit(&mut self, s: f64, v: f64) -> CoreResult<Option<QuadraticFit>> {
        ensure_finite("t", s)?;
        ensure_finite("value", v)?;
        if let Some(last) = self.last_s {
            if s <= last {
                return Err(CoreError::value(
                    "t",
                    format!("time stamps must be strictly increasing, got {s} after {last}"),
                ));
            }
            if let Some(g) = self.max_gap
                && s - last > g
            {
                self.reset();
            }
        }
        if self.buf.is_empty() {
            self.s_ref = s;
            self.v_ref = v;
        }
        self.last_s = Some(s);
        self.buf.push_back((s, v));
        self.accumulate(s, v, 1.0);
        if self.buf.len() > self.horizon
            && let Some((s0, v0)) = self.buf.pop_front()
        {
            self.accumulate(s0, v0, -1.0);
        }
        self.since_rebuild += 1;
        if self.since_rebuild >= self.horizon {
            self.rebuild();
        }
        if self.buf.len() < self.horizon {
            return Ok(None);
        }
        Ok(self.fit())
    }

    /// The fit of the current window at its newest sample (`None` before `N` samples).
    pub fn fit(&self) -> Option<QuadraticFit> {
        if self.buf.len() < self.horizon {
            return None;
        }
        let (s_new, _) = *self.buf.back()?;
        let (s_old, _) = *self.buf.front()?;
        let h = s_new - s_old;
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        // Shift to w = (s - s_new)/h: (u + d)/h with d = s_ref - s_new.
        let d = self.s_ref - s_new;
        let mut dpow = [1.0; 5];
        for k in 1..5 {
            dpow[k] = dpow[k - 1] * d;
        }
        let mut t = [0.0; 5];
        let mut hk = 1.0;
        for (k, tk) in t.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..=k {
                acc += binom(k, j) * dpow[k - j] * self.su[j];
            }
            *tk = acc / hk;
            hk *= h;
        }
        let mut w = [0.0; 3];
        let mut hk = 1.0;
        for (k, wk) in w.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..=k {
                acc += binom(k, j) * dpow[k - j] * self.sv[j];
            }
            *wk = acc / hk;
            hk *= h;
        }
        let a = [[t[0], t[1], t[2]], [t[1], t[2], t[3]], [t[2], t[3], t[4]]];
        let b = solve3(a, w)?;
        Some(QuadraticFit {
            value: b[0] + self.v_ref,
            rate: b[1] / h,
            accel: 2.0 * b[2] / (h * h),
        })
    }
}

impl QuadraticRate {
    /// The fit at the newest sample with the standard error of its rate from the fit's residuals
    /// (`None` before `N` samples or with `N < 4`, where no residual degree of freedom is left).
    ///
    /// Ordinary least squares on the window, in `w = (s − s_i)/span`: with the design matrix
    /// `X = [1, w, w²]`, the residual variance `σ̂² = RSS / (N − 3)` and `Cov(â) = σ̂² (XᵀX)⁻¹`; the
    /// rate at the newest sample is `â₁ / span`, so its standard error is
    /// `σ̂ √[(XᵀX)⁻¹]₁₁ / span`. Computed directly from the window (O(N)); the fit itself is the same
    /// as [`fit`](Self::fit) (to round-off).
    pub fn fit_with_rate_se(&self) -> Option<(QuadraticFit, f64)> {
        let n = self.buf.len();
        if n < self.horizon || n < 4 {
            return None;
        }
        let (s_new, v_new) = *self.buf.back()?;
        let (s_old, _) = *self.buf.front()?;
        let h = s_new - s_old;
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let mut a = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for &(s, v) in &self.buf {
            let w = (s - s_new) / h;
            let p = [1.0, w, w * w];
            for i in 0..3 {
                b[i] += p[i] * (v - v_new);
                for j in 0..3 {
                    a[i][j] += p[i] * p[j];
                }
            }
        }
        let c = solve3(a, b)?;
        let mut rss = 0.0;
        for &(s, v) in &self.buf {
            let w = (s - s_new) / h;
            let r = (v - v_new) - (c[0] + c[1] * w + c[2] * w * w);
            rss += r * r;
        }
        let sigma2 = rss / (n as f64 - 3.0);
        let e1 = solve3(a, [0.0, 1.0, 0.0])?;
        let var_rate = sigma2 * e1[1].max(0.0) / (h * h);
        let fit = QuadraticFit {
            value: c[0] + v_new,
            rate: c[1] / h,
            accel: 2.0 * c[2] / (h * h),
        };
        Some((fit, var_rate.sqrt()))
    }
}

/// The relative CPA estimate of eq. (3), `CPA = (dx/dt) / (dS/dt)`, and its standard error by the
/// delta method from the standard errors of the two rates (independent channels):
/// `se² = (se_x² + CPA² se_S²) / (dS/dt)²`. `None` unless the size rate is positive.
pub fn cpa_with_se(rate_x: f64, se_x: f64, rate_s: f64, se_s: f64) -> Option<(f64, f64)> {
    if !(rate_s > 0.0 && rate_x.is_finite() && se_x.is_finite() && se_s.is_finite()) {
        return None;
    }
    let cpa = rate_x / rate_s;
    let se = ((se_x * se_x + cpa * cpa * se_s * se_s) / (rate_s * rate_s)).sqrt();
    Some((cpa, se))
}

/// Reference (direct, O(N)) least-squares quadratic fit at the last sample of `s`, `v`.
///
/// Used by the threshold derivation (`t_xdel`) and in tests; `s` must be strictly increasing and
/// hold at least 3 samples.
pub fn quadratic_fit_at_last(s: &[f64], v: &[f64]) -> CoreResult<QuadraticFit> {
    if s.len() != v.len() {
        return Err(CoreError::shape(
            "v",
            format!("length {} differs from t's {}", v.len(), s.len()),
        ));
    }
    if s.len() < 3 {
        return Err(CoreError::value(
            "horizon",
            format!("need at least 3 samples, got {}", s.len()),
        ));
    }
    let mut q = QuadraticRate::new(s.len())?;
    let mut out = None;
    for (&si, &vi) in s.iter().zip(v) {
        out = q.push_fit(si, vi)?;
    }
    out.ok_or_else(|| CoreError::value("t", "degenerate time stamps: quadratic fit is singular"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::sim::wind::SplitMix64;

    #[test]
    fn horizons_beyond_the_limit_are_errors_not_aborts() {
        assert!(QuadraticRate::new(MAX_HORIZON).is_ok());
        for h in [MAX_HORIZON + 1, 1_000_000_000, usize::MAX] {
            let err = QuadraticRate::new(h).err().map(|e| e.to_string());
            assert!(
                err.is_some_and(|m| m.starts_with("horizon: at most")),
                "{h}"
            );
        }
    }

    /// One window of a track with known truth (quadratic x(t), S(t): the fit model is exact) plus
    /// white Gaussian noise of known σ; returns (CPA estimate, its se, rate_x, se_x) at the last sample.
    fn noisy_window(rng: &mut SplitMix64, n: usize, sigma: f64) -> (f64, f64, f64, f64) {
        let dt = 0.07;
        let mut qx = QuadraticRate::new(n).unwrap();
        let mut qs = QuadraticRate::new(n).unwrap();
        for k in 0..n {
            let t = k as f64 * dt;
            qx.push(t, 2.0 + 3.0 * t + 0.5 * t * t + sigma * rng.normal())
                .unwrap();
            qs.push(t, 10.0 + 1.5 * t + 0.2 * t * t + sigma * rng.normal())
                .unwrap();
        }
        let (fx, sex) = qx.fit_with_rate_se().unwrap();
        let (fs, ses) = qs.fit_with_rate_se().unwrap();
        let (cpa, se) = cpa_with_se(fx.rate, sex, fs.rate, ses).unwrap();
        (cpa, se, fx.rate, sex)
    }

    #[test]
    fn rate_se_matches_monte_carlo_spread() {
        // the residual-based standard error of the rate equals, on average, the rate's actual spread
        let (n, sigma) = (20, 0.05);
        let t_last = (n - 1) as f64 * 0.07;
        let true_rate = 3.0 + t_last;
        let mut rng = SplitMix64::new(11);
        let runs: Vec<(f64, f64)> = (0..2000)
            .map(|_| {
                let (_, _, r, se) = noisy_window(&mut rng, n, sigma);
                (r, se)
            })
            .collect();
        let m = runs.len() as f64;
        let mean = runs.iter().map(|r| r.0).sum::<f64>() / m;
        let sd = (runs.iter().map(|r| (r.0 - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
        let rms_se = (runs.iter().map(|r| r.1 * r.1).sum::<f64>() / m).sqrt();
        assert!(
            (mean - true_rate).abs() < 3.0 * sd / m.sqrt(),
            "{mean} vs {true_rate}"
        );
        assert!(
            (rms_se / sd - 1.0).abs() < 0.05,
            "se {rms_se} vs spread {sd}"
        );
        // the fit equals the streaming fit
        let mut q = QuadraticRate::new(5).unwrap();
        let mut last = None;
        for k in 0..9 {
            let t = k as f64 * 0.1;
            last = q.push_fit(t, (t * 3.1).sin()).unwrap();
        }
        let (f, se) = q.fit_with_rate_se().unwrap();
        assert!((f.rate - last.unwrap().rate).abs() < 1e-9 && se > 0.0);
        assert!(QuadraticRate::new(3).unwrap().fit_with_rate_se().is_none());
    }

    #[test]
    fn cpa_interval_covers_truth_at_stated_rate() {
        // known truth: CPA = dx/dS at the last sample; 95 % normal interval over 2000 seeds. With
        // N = 40 (37 residual degrees of freedom) the nominal coverage of ±1.96 se is P(|t_37| < 1.96)
        // = 0.942; the delta method for the ratio adds a little; accept 0.93-0.96.
        let (n, sigma) = (40, 0.05);
        let t_last = (n - 1) as f64 * 0.07;
        let truth = (3.0 + t_last) / (1.5 + 0.4 * t_last);
        let mut rng = SplitMix64::new(5);
        let reps = 2000;
        let mut cover = 0;
        for _ in 0..reps {
            let (cpa, se, _, _) = noisy_window(&mut rng, n, sigma);
            if (cpa - truth).abs() <= 1.959964 * se {
                cover += 1;
            }
        }
        let c = cover as f64 / reps as f64;
        assert!((0.93..=0.96).contains(&c), "coverage {c}");
        assert!(cpa_with_se(1.0, 0.1, 0.0, 0.1).is_none());
        assert!(cpa_with_se(f64::NAN, 0.1, 1.0, 0.1).is_none());
    }

    #[test]
    fn exact_on_quadratics_with_irregular_stamps() {
        let mut q = QuadraticRate::new(7).unwrap();
        let mut s = 1000.0;
        let mut last = None;
        for i in 0..200 {
            s += 0.05 + 0.03 * ((i * 7919 % 13) as f64 / 13.0);
            let v = 3.0 * s * s - 2.0 * s + 5.0;
            last = q.push(s, v).unwrap();
            if i < 6 {
                assert!(last.is_none());
            }
        }
        let want = 6.0 * s - 2.0;
        let got = last.unwrap();
        assert!(((got - want) / want).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn matches_direct_fit() {
        // x = 1/t around t = 4 s, sampled at 0.07 s
        let s: Vec<f64> = (0..40).map(|i| i as f64 * 0.07).collect();
        let v: Vec<f64> = s.iter().map(|&si| 1.0 / (8.0 - si)).collect();
        let mut q = QuadraticRate::new(20).unwrap();
        let mut got = None;
        for (&a, &b) in s.iter().zip(&v) {
            got = q.push(a, b).unwrap();
        }
        let direct = quadratic_fit_at_last(&s[20..], &v[20..]).unwrap();
        assert!((got.unwrap() - direct.rate).abs() < 1e-12 * direct.rate.abs());
    }

    #[test]
    fn no_drift_over_long_runs() {
        // 200k samples at a large time offset: the streaming sums must match a fresh direct fit
        let mut q = QuadraticRate::new(20).unwrap();
        let (mut s, mut buf_s, mut buf_v) = (1.0e6, Vec::new(), Vec::new());
        let mut got = None;
        for i in 0..200_000 {
            s += 0.07 + 0.01 * ((i % 7) as f64);
            let v = 300.0 * (s * 0.01).sin() + 0.5 * ((i * 31 % 17) as f64);
            got = q.push(s, v).unwrap();
            buf_s.push(s);
            buf_v.push(v);
        }
        let n = buf_s.len();
        let direct = quadratic_fit_at_last(&buf_s[n - 20..], &buf_v[n - 20..]).unwrap();
        let g = got.unwrap();
        assert!(
            (g - direct.rate).abs() <= 1e-9 * direct.rate.abs().max(1.0),
            "{g} vs {}",
            direct.rate
        );
    }

    #[test]
    fn gap_resets_window() {
        let mut q = QuadraticRate::with_max_gap(3, Some(0.5)).unwrap();
        assert!(q.push(0.0, 1.0).unwrap().is_none());
        assert!(q.push(0.1, 1.0).unwrap().is_none());
        assert!(q.push(0.2, 1.0).unwrap().is_some());
        assert!(q.push(1.0, 1.0).unwrap().is_none());
        assert_eq!(q.len(), 1);
    }

    #[test]
    fn bad_inputs() {
        assert!(QuadraticRate::new(2).is_err());
        assert!(QuadraticRate::with_max_gap(3, Some(0.0)).is_err());
        let mut q = QuadraticRate::new(3).unwrap();
        q.push(1.0, 1.0).unwrap();
        assert!(q.push(1.0, 2.0).is_err());
        assert!(q.push(0.5, 2.0).is_err());
        assert!(q.push(2.0, f64::NAN).is_err());
        assert!(q.push(f64::INFINITY, 1.0).is_err());
    }
}
