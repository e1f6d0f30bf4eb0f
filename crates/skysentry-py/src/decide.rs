//! Bindings of the decide stage (seed 001, issue 3): equations, threshold derivation, rate
//! estimator and streaming decider. Thin: convert, release the GIL for array work, map errors.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skysentry_core::CoreError;
use skysentry_core::decide::decision::{
    Decider, DecisionConfig, DecisionState, DecisionStep, SizeRates, SizeRule, XLimRule,
};
use skysentry_core::decide::geometry;
use skysentry_core::decide::rates::QuadraticRate;
use skysentry_core::decide::sizespeed;
use skysentry_core::decide::thresholds::{self, IntruderClass, ThresholdInputs};

use crate::errors::{CoreResultExt, dtype_error};

/// Copy a 1-D float64 array argument; any other dtype or dimension is a `DtypeError` naming it.
fn vec1(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let arr: PyReadonlyArray1<'_, f64> = obj
        .extract()
        .map_err(|_| dtype_error(format!("{name}: expected a 1-D float64 array")))?;
    Ok(arr.as_array().to_vec())
}

fn state_code(s: DecisionState) -> i8 {
    match s {
        DecisionState::Undecided => 0,
        DecisionState::Collision => 1,
        DecisionState::NonCollision => 2,
    }
}

/// Streaming moving-horizon least-squares quadratic rate estimator (Section V).
#[pyclass(module = "skysentry._core", name = "QuadraticRate")]
pub struct PyQuadraticRate {
    inner: QuadraticRate,
}

#[pymethods]
impl PyQuadraticRate {
    #[new]
    #[pyo3(signature = (horizon, max_gap=None))]
    fn new(horizon: usize, max_gap: Option<f64>) -> PyResult<Self> {
        Ok(Self {
            inner: QuadraticRate::with_max_gap(horizon, max_gap).py()?,
        })
    }

    /// Push one sample; the rate at `t` once the window is full, else None.
    fn push(&mut self, t: f64, value: f64) -> PyResult<Option<f64>> {
        self.inner.push(t, value).py()
    }

    /// Push one sample; `(value, rate, accel)` of the fit at `t`, else None.
    fn push_fit(&mut self, t: f64, value: f64) -> PyResult<Option<(f64, f64, f64)>> {
        Ok(self
            .inner
            .push_fit(t, value)
            .py()?
            .map(|f| (f.value, f.rate, f.accel)))
    }

    /// Push many samples; rates (NaN while the window is not full).
    fn push_many<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        value: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (t, v) = (vec1("t", t)?, vec1("value", value)?);
        if t.len() != v.len() {
            return Err(CoreError::shape(
                "value",
                format!("length {} differs from t's {}", v.len(), t.len()),
            ))
            .py();
        }
        let inner = &mut self.inner;
        let out = py
            .detach(|| {
                let mut out = Vec::with_capacity(t.len());
                for (&a, &b) in t.iter().zip(&v) {
                    out.push(inner.push(a, b)?.unwrap_or(f64::NAN));
                }
                Ok::<_, CoreError>(out)
            })
            .py()?;
        Ok(out.into_pyarray(py))
    }

    /// Forget all samples.
    fn reset(&mut self) {
        self.inner.reset();
    }

    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }

    #[getter]
    fn max_gap(&self) -> Option<f64> {
        self.inner.max_gap()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

#[allow(clippy::too_many_arguments)]
fn build_config(
    focal_px: f64,
    horizon: usize,
    s_lim0: f64,
    sqrt_kfrv0_min: Option<f64>,
    x_lim_rule: &str,
    cpa_c: f64,
    r_max: Option<f64>,
    x_lim: Option<f64>,
    kb_exponent: f64,
    use_kb: bool,
    fixed_s_lim: Option<f64>,
    size_rule: &str,
    max_gap: Option<f64>,
    size_rates: &str,
) -> Result<DecisionConfig, CoreError> {
    let rule = match x_lim_rule {
        "modified" => XLimRule::Modified { cpa_c },
        "original" => XLimRule::Original {
            cpa_c,
            r_max: r_max
                .ok_or_else(|| CoreError::value("r_max", "required by x_lim_rule='original'"))?,
        },
        "fixed" => XLimRule::Fixed {
            x_lim: x_lim
                .ok_or_else(|| CoreError::value("x_lim", "required by x_lim_rule='fixed'"))?,
        },
        other => {
            return Err(CoreError::choice(
                "x_lim_rule",
                other,
                &["modified", "original", "fixed"],
            ));
        }
    };
    let default = DecisionConfig::default();
    let cfg = DecisionConfig {
        focal_px,
        horizon,
        s_lim0,
        sqrt_kfrv0_min: sqrt_kfrv0_min.unwrap_or(default.sqrt_kfrv0_min),
        x_lim_rule: rule,
        kb_exponent,
        use_kb,
        fixed_s_lim,
        size_rule: SizeRule::parse(size_rule)?,
        max_gap,
        size_rates: SizeRates::parse(size_rates)?,
    };
    cfg.validate()?;
    Ok(cfg)
}

fn step_dict<'py>(py: Python<'py>, s: &DecisionStep) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", s.t)?;
    d.set_item("rates", s.rates.map(|r| (r[0], r[1], r[2], r[3])))?;
    d.set_item(
        "decision_size_rates",
        s.decision_size_rates.map(|r| (r[0], r[1])),
    )?;
    d.set_item("k_b", s.k_b)?;
    d.set_item("s_lim", s.s_lim)?;
    d.set_item("x_lim", s.x_lim)?;
    d.set_item("t_tc", s.t_tc)?;
    d.set_item("cpa", s.cpa.map(|c| (c[0], c[1])))?;
    d.set_item("state", s.state.as_str())?;
    d.set_item(
        "first_decision",
        s.first_decision.map(|(t, st)| (t, st.as_str())),
    )?;
    Ok(d)
}

/// Streaming C / NC decider (Sections II, V, VII).
#[pyclass(module = "skysentry._core", name = "Decider")]
pub struct PyDecider {
    inner: Decider,
}

#[pymethods]
impl PyDecider {
    #[new]
    #[pyo3(signature = (*, focal_px=600.0, horizon=20, s_lim0=0.51, sqrt_kfrv0_min=None, x_lim_rule="modified", cpa_c=20.0, r_max=None, x_lim=None, kb_exponent=0.8, use_kb=true, fixed_s_lim=None, size_rule="either", max_gap=None, size_rates="image"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        focal_px: f64,
        horizon: usize,
        s_lim0: f64,
        sqrt_kfrv0_min: Option<f64>,
        x_lim_rule: &str,
        cpa_c: f64,
        r_max: Option<f64>,
        x_lim: Option<f64>,
        kb_exponent: f64,
        use_kb: bool,
        fixed_s_lim: Option<f64>,
        size_rule: &str,
        max_gap: Option<f64>,
        size_rates: &str,
    ) -> PyResult<Self> {
        let cfg = build_config(
            focal_px,
            horizon,
            s_lim0,
            sqrt_kfrv0_min,
            x_lim_rule,
            cpa_c,
            r_max,
            x_lim,
            kb_exponent,
            use_kb,
            fixed_s_lim,
            size_rule,
            max_gap,
            size_rates,
        )
        .py()?;
        Ok(Self {
            inner: Decider::new(cfg).py()?,
        })
    }

    /// One sample; a dict with t, rates, k_b, s_lim, x_lim, t_tc, cpa, state, first_decision.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        x: f64,
        y: f64,
        sx: f64,
        sy: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.step(t, x, y, sx, sy).py()?;
        step_dict(py, &s)
    }

    /// A whole track; a dict of 1-D arrays (NaN where undefined; state 0/1/2 = U/C/NC).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        sx: &Bound<'py, PyAny>,
        sy: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (t, x, y, sx, sy) = (
            vec1("t", t)?,
            vec1("x", x)?,
            vec1("y", y)?,
            vec1("sx", sx)?,
            vec1("sy", sy)?,
        );
        let inner = &mut self.inner;
        let steps = py.detach(|| inner.run(&t, &x, &y, &sx, &sy)).py()?;
        let col = |f: &dyn Fn(&DecisionStep) -> f64| steps.iter().map(f).collect::<Vec<f64>>();
        let nan = f64::NAN;
        let d = PyDict::new(py);
        d.set_item("t", col(&|s| s.t).into_pyarray(py))?;
        for (i, name) in ["dx", "dy", "dsx", "dsy"].iter().enumerate() {
            d.set_item(
                *name,
                col(&|s| s.rates.map_or(nan, |r| r[i])).into_pyarray(py),
            )?;
        }
        for (i, name) in ["dsx_decision", "dsy_decision"].iter().enumerate() {
            d.set_item(
                *name,
                col(&|s| s.decision_size_rates.map_or(nan, |r| r[i])).into_pyarray(py),
            )?;
        }
        d.set_item("k_b", col(&|s| s.k_b).into_pyarray(py))?;
        d.set_item("s_lim", col(&|s| s.s_lim).into_pyarray(py))?;
        d.set_item("x_lim", col(&|s| s.x_lim).into_pyarray(py))?;
        d.set_item("t_tc", col(&|s| s.t_tc.unwrap_or(nan)).into_pyarray(py))?;
        d.set_item(
            "cpa_x",
            col(&|s| s.cpa.map_or(nan, |c| c[0])).into_pyarray(py),
        )?;
        d.set_item(
            "cpa_y",
            col(&|s| s.cpa.map_or(nan, |c| c[1])).into_pyarray(py),
        )?;
        let states: Vec<i8> = steps.iter().map(|s| state_code(s.state)).collect();
        d.set_item("state", states.into_pyarray(py))?;
        d.set_item(
            "first_decision",
            self.inner.first_decision().map(|(t, s)| (t, s.as_str())),
        )?;
        Ok(d)
    }

    /// Forget all samples and the latched decision.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The first (latched) decision `(t, state)` or None.
    #[getter]
    fn first_decision(&self) -> Option<(f64, &'static str)> {
        self.inner.first_decision().map(|(t, s)| (t, s.as_str()))
    }

    /// `x_LIM(k_b)` of this configuration.
    fn x_lim(&self, k_b: f64) -> PyResult<f64> {
        self.inner.config().x_lim(k_b).py()
    }

    /// `S_LIM(k_b)` of this configuration.
    fn s_lim(&self, k_b: f64) -> f64 {
        self.inner.config().s_lim(k_b)
    }

    /// `k_b` (eq. (7)) at `(x, y)`.
    fn k_b(&self, x: f64, y: f64) -> PyResult<f64> {
        self.inner.config().k_b(x, y).py()
    }
}

/// Threshold selection of Section V; a list of (symbol, value, equation, description).
#[pyfunction]
#[pyo3(signature = (*, focal_px=600.0, dt=0.07, own_speed=(17.0, 23.0), size_sweep=(0.5, 0.5, 80.0), uav=(1.0, None, 20.0), ga=(7.5, Some(72.0), 150.0), turn_time=4.0, t_cdec_round=0.1, s_lim0_round=0.01, cpa_c=10.0, cpa_c_modified=20.0, horizon=20, t_xdel_t0=4.0, alpha_grid=(-30.0, 10.0, 30.0), beta_grid=(-90.0, 10.0, 90.0), kb_alpha_grid=(-30.0, 1.0, 30.0), kb_beta_grid=(-75.0, 1.0, 75.0), kb_own_speeds=vec![20.0], kb_exponent=0.8, r_max=None, kb_max=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn derive_thresholds(
    py: Python<'_>,
    focal_px: f64,
    dt: f64,
    own_speed: (f64, f64),
    size_sweep: (f64, f64, f64),
    uav: (f64, Option<f64>, f64),
    ga: (f64, Option<f64>, f64),
    turn_time: f64,
    t_cdec_round: f64,
    s_lim0_round: f64,
    cpa_c: f64,
    cpa_c_modified: f64,
    horizon: usize,
    t_xdel_t0: f64,
    alpha_grid: (f64, f64, f64),
    beta_grid: (f64, f64, f64),
    kb_alpha_grid: (f64, f64, f64),
    kb_beta_grid: (f64, f64, f64),
    kb_own_speeds: Vec<f64>,
    kb_exponent: f64,
    r_max: Option<f64>,
    kb_max: Option<f64>,
) -> PyResult<Vec<(String, f64, String, String)>> {
    let inp = ThresholdInputs {
        focal_px,
        dt,
        own_speed,
        size_sweep,
        uav: IntruderClass {
            size_min: uav.0,
            speed_max: uav.1,
            separation: uav.2,
        },
        ga: IntruderClass {
            size_min: ga.0,
            speed_max: ga.1,
            separation: ga.2,
        },
        turn_time,
        t_cdec_round,
        s_lim0_round,
        cpa_c,
        cpa_c_modified,
        horizon,
        t_xdel_t0,
        alpha_grid,
        beta_grid,
        kb_alpha_grid,
        kb_beta_grid,
        kb_own_speeds,
        kb_exponent,
        r_max,
        kb_max,
    };
    let th = py.detach(|| thresholds::derive_thresholds(&inp)).py()?;
    Ok(th
        .items()
        .into_iter()
        .map(|i| {
            (
                i.key.to_string(),
                i.value,
                i.equation.to_string(),
                i.description.to_string(),
            )
        })
        .collect())
}

/// Speed bounds `(V_min, V_mid, V_max)` of an intruder of size `r` (eq. (4)–(5), Section III).
#[pyfunction]
fn speed_bounds(r: f64) -> PyResult<(f64, f64, f64)> {
    sizespeed::speed_bounds(r).py()
}

/// `V_i0(R)`, the middle size–speed curve (Section III).
#[pyfunction]
fn vi0(r: f64) -> f64 {
    sizespeed::vi0(r)
}

/// `ΔV⁺(R)`, eq. (4).
#[pyfunction]
fn dv_plus(r: f64) -> f64 {
    sizespeed::dv_plus(r)
}

/// `ΔV⁻(R)`, eq. (5).
#[pyfunction]
fn dv_minus(r: f64) -> f64 {
    sizespeed::dv_minus(r)
}

/// Eq. (1): `(x, y, S_x, S_y)` of a point `(X, Y, Z)` with sizes `(R_x, R_y)`.
#[pyfunction]
fn pinhole_eq1(
    focal_px: f64,
    xyz: (f64, f64, f64),
    size: (f64, f64),
) -> PyResult<(f64, f64, f64, f64)> {
    let p = geometry::pinhole_eq1(focal_px, [xyz.0, xyz.1, xyz.2], [size.0, size.1]).py()?;
    Ok((p[0], p[1], p[2], p[3]))
}

/// Eq. (2): `(x, S, dx/dt, dS/dt)`.
#[pyfunction]
fn eq2_params(
    focal_px: f64,
    r: f64,
    v_x: f64,
    v_z: f64,
    cpa: f64,
    t_tc: f64,
) -> PyResult<(f64, f64, f64, f64)> {
    let p = geometry::eq2_params(focal_px, r, v_x, v_z, cpa, t_tc).py()?;
    Ok((p.x, p.s, p.dx, p.ds))
}

/// Eq. (3): `CPA = (dx/dt)/(dS/dt)`.
#[pyfunction]
fn cpa_eq3(dx: f64, ds: f64) -> PyResult<f64> {
    geometry::cpa_eq3(dx, ds).py()
}

/// `t_TC = S/(dS/dt)`.
#[pyfunction]
fn time_to_collision(s: f64, ds: f64) -> PyResult<f64> {
    geometry::time_to_collision(s, ds).py()
}

/// Eq. (6): `R_V0 = R/(V_o + V_i)`.
#[pyfunction]
fn r_v0_eq6(r: f64, v_o: f64, v_i: f64) -> PyResult<f64> {
    geometry::r_v0_eq6(r, v_o, v_i).py()
}

/// Eq. (6): `k = (V_o + V_i)/(V_o + V_i cos β cos α)` (radians).
#[pyfunction]
fn k_eq6(v_o: f64, v_i: f64, alpha: f64, beta: f64) -> PyResult<f64> {
    geometry::k_eq6(v_o, v_i, alpha, beta).py()
}

/// Eq. (7): `k_b = (cos β' cos α')^(-exponent)`.
#[pyfunction]
#[pyo3(signature = (focal_px, x, y, exponent=0.8))]
fn k_b_eq7(focal_px: f64, x: f64, y: f64, exponent: f64) -> PyResult<f64> {
    geometry::k_b_eq7(focal_px, x, y, exponent).py()
}

/// Eq. (8): `t_Cdec = √(K/S_LIM)`.
#[pyfunction]
fn t_cdec_eq8(k_fr: f64, s_lim: f64) -> PyResult<f64> {
    thresholds::t_cdec_eq8(k_fr, s_lim).py()
}

/// Eq. (9): `ΔT = t_Cdec²/(K + t_Cdec)`.
#[pyfunction]
fn delta_t_pixel_eq9(k_fr: f64, t_cdec: f64) -> PyResult<f64> {
    thresholds::delta_t_pixel_eq9(k_fr, t_cdec).py()
}

/// Eq. (9): `r` (our reading of the garbled radicand).
#[pyfunction]
fn r_eq9(k_fr: f64, t_cdec: f64, dt: f64) -> PyResult<f64> {
    thresholds::r_eq9(k_fr, t_cdec, dt).py()
}

/// Corrected eq. (10): `x_LIM(k_b)`.
#[pyfunction]
fn x_lim_eq10(cpa_c: f64, k_b: f64, s_lim0: f64, sqrt_k_min: f64, r_max: f64) -> PyResult<f64> {
    thresholds::x_lim_eq10(cpa_c, k_b, s_lim0, sqrt_k_min, r_max).py()
}

/// Eq. (10) solved for `CPA_C`.
#[pyfunction]
fn cpa_c_eq10(x_lim: f64, k_b: f64, s_lim0: f64, sqrt_k_min: f64, r_max: f64) -> PyResult<f64> {
    thresholds::cpa_c_eq10(x_lim, k_b, s_lim0, sqrt_k_min, r_max).py()
}

/// The modified rule (`t_Sdel = ΔT`): `x_LIM(k_b)`.
#[pyfunction]
fn x_lim_modified(cpa_c: f64, k_b: f64, s_lim0: f64, sqrt_frv0_min: f64) -> PyResult<f64> {
    thresholds::x_lim_modified(cpa_c, k_b, s_lim0, sqrt_frv0_min).py()
}

/// Eq. (12): coefficient of `√CPA_NC`.
#[pyfunction]
fn cpa_nc_coefficient_eq12(s_lim: f64, sqrt_k_min: f64, t_xdel: f64) -> PyResult<f64> {
    thresholds::cpa_nc_coefficient_eq12(s_lim, sqrt_k_min, t_xdel).py()
}

/// Eq. (12): `CPA_NC` for `x_LIM`.
#[pyfunction]
fn cpa_nc_eq12(x_lim: f64, s_lim: f64, sqrt_k_min: f64, t_xdel: f64) -> PyResult<f64> {
    thresholds::cpa_nc_eq12(x_lim, s_lim, sqrt_k_min, t_xdel).py()
}

/// Section V: `M_max` of the `t_xdel` computation.
#[pyfunction]
#[pyo3(signature = (t0, dt, horizon, max_steps=10000))]
fn m_max_txdel(t0: f64, dt: f64, horizon: usize, max_steps: usize) -> PyResult<usize> {
    thresholds::m_max_txdel(t0, dt, horizon, max_steps).py()
}

/// Register the decide classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyQuadraticRate>()?;
    m.add_class::<PyDecider>()?;
    m.add_function(wrap_pyfunction!(derive_thresholds, m)?)?;
    m.add_function(wrap_pyfunction!(speed_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(vi0, m)?)?;
    m.add_function(wrap_pyfunction!(dv_plus, m)?)?;
    m.add_function(wrap_pyfunction!(dv_minus, m)?)?;
    m.add_function(wrap_pyfunction!(pinhole_eq1, m)?)?;
    m.add_function(wrap_pyfunction!(eq2_params, m)?)?;
    m.add_function(wrap_pyfunction!(cpa_eq3, m)?)?;
    m.add_function(wrap_pyfunction!(time_to_collision, m)?)?;
    m.add_function(wrap_pyfunction!(r_v0_eq6, m)?)?;
    m.add_function(wrap_pyfunction!(k_eq6, m)?)?;
    m.add_function(wrap_pyfunction!(k_b_eq7, m)?)?;
    m.add_function(wrap_pyfunction!(t_cdec_eq8, m)?)?;
    m.add_function(wrap_pyfunction!(delta_t_pixel_eq9, m)?)?;
    m.add_function(wrap_pyfunction!(r_eq9, m)?)?;
    m.add_function(wrap_pyfunction!(x_lim_eq10, m)?)?;
    m.add_function(wrap_pyfunction!(cpa_c_eq10, m)?)?;
    m.add_function(wrap_pyfunction!(x_lim_modified, m)?)?;
    m.add_function(wrap_pyfunction!(cpa_nc_coefficient_eq12, m)?)?;
    m.add_function(wrap_pyfunction!(cpa_nc_eq12, m)?)?;
    m.add_function(wrap_pyfunction!(m_max_txdel, m)?)?;
    Ok(())
}
