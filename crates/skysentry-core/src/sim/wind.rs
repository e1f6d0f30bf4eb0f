//! Dryden gust model (B&M 2012, Chapter 4, Section 4.4, transfer functions H_u, H_v, H_w and the
//! low-altitude parameter sets of Table 4.1) and a small seeded random generator.
//!
//! The paper does not mention wind; gusts are an option (default off in the `paper` campaign variant
//! unless chosen) that gives the own attitude the small random motion a real airframe has, which is
//! what the ego-motion diagnostics of Section VI are about.

use crate::error::{CoreError, CoreResult};

/// SplitMix64 generator (Steele, Lea & Flood 2014): tiny, seedable, good enough for gusts and
/// sampling phases.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// Seeded generator.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = (1.0 - self.uniform()).max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Gust intensity (B&M Table 4.1, low altitude 50 m).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Turbulence {
    None,
    /// L_u = L_v = 200 m, L_w = 50 m, σ_u = σ_v = 1.06 m/s, σ_w = 0.7 m/s.
    Light,
    /// L_u = L_v = 200 m, L_w = 50 m, σ_u = σ_v = 2.12 m/s, σ_w = 1.4 m/s.
    Moderate,
}

impl Turbulence {
    /// (L_u, L_v, L_w, σ_u, σ_v, σ_w) of B&M Table 4.1.
    pub fn params(&self) -> Option<[f64; 6]> {
        match self {
            Self::None => None,
            Self::Light => Some([200.0, 200.0, 50.0, 1.06, 1.06, 0.7]),
            Self::Moderate => Some([200.0, 200.0, 50.0, 2.12, 2.12, 1.4]),
        }
    }
}

/// Dryden filters driven by white noise, discretised at a fixed step.
#[derive(Debug, Clone)]
pub struct Dryden {
    p: Option<[f64; 6]>,
    va: f64,
    xu: f64,
    xv: [f64; 2],
    xw: [f64; 2],
    rng: SplitMix64,
}

impl Dryden {
    /// Gusts of `kind` at nominal airspeed `va`, seeded.
    pub fn new(kind: Turbulence, va: f64, seed: u64) -> CoreResult<Self> {
        if !(va.is_finite() && va > 0.0) {
            return Err(CoreError::value(
                "airspeed",
                format!("must be positive, got {va}"),
            ));
        }
        Ok(Self {
            p: kind.params(),
            va,
            xu: 0.0,
            xv: [0.0; 2],
            xw: [0.0; 2],
            rng: SplitMix64::new(seed ^ 0xD1B5_4A32_D192_ED03),
        })
    }

    /// Gust velocity in body axes (u_wg, v_wg, w_wg) after advancing by `dt`.
    ///
    /// H_u(s) = σ_u √(2V_a/L_u) / (s + V_a/L_u) is discretised exactly (stationary variance σ_u²);
    /// H_v, H_w(s) = σ √(3V_a/L) (s + V_a/(√3 L)) / (s + V_a/L)² in controllable canonical form with
    /// an Euler–Maruyama step (white noise of unit spectral density: N(0, 1/dt) per step).
    pub fn step(&mut self, dt: f64) -> [f64; 3] {
        let Some([lu, lv, lw, su, sv, sw]) = self.p else {
            return [0.0; 3];
        };
        let va = self.va;
        let a = va / lu;
        let phi = (-a * dt).exp();
        self.xu = phi * self.xu + su * (1.0 - phi * phi).sqrt() * self.rng.normal();
        let n_v = self.rng.normal() / dt.sqrt();
        let n_w = self.rng.normal() / dt.sqrt();
        let second = |x: &mut [f64; 2], l: f64, s: f64, n: f64| {
            let a = va / l;
            let b = va / (3f64.sqrt() * l);
            let k = s * (3.0 * va / l).sqrt();
            let x1 = x[0] + dt * x[1];
            let x2 = x[1] + dt * (-a * a * x[0] - 2.0 * a * x[1] + n);
            x[0] = x1;
            x[1] = x2;
            k * (b * x[0] + x[1])
        };
        let v = second(&mut self.xv, lv, sv, n_v);
        let w = second(&mut self.xw, lw, sw, n_w);
        [self.xu, v, w]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn rng_deterministic_and_uniform() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        let xs: Vec<f64> = (0..10000).map(|_| a.uniform()).collect();
        let ys: Vec<f64> = (0..10000).map(|_| b.uniform()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.02);
    }

    #[test]
    fn gust_variance_close_to_sigma() {
        let mut d = Dryden::new(Turbulence::Light, 20.0, 3).unwrap();
        let n = 400_000;
        let mut s = [0.0; 3];
        for _ in 0..n {
            let g = d.step(0.01);
            for i in 0..3 {
                s[i] += g[i] * g[i];
            }
        }
        let sd: Vec<f64> = s.iter().map(|v| (v / n as f64).sqrt()).collect();
        assert!((sd[0] - 1.06).abs() < 0.25, "{sd:?}");
        assert!((sd[1] - 1.06).abs() < 0.3, "{sd:?}");
        assert!((sd[2] - 0.7).abs() < 0.2, "{sd:?}");
        let mut z = Dryden::new(Turbulence::None, 20.0, 3).unwrap();
        assert_eq!(z.step(0.01), [0.0; 3]);
    }
}
