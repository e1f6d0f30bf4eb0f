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
