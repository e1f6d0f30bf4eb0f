//! Bindings of the detect stage: morphology, the HMM filter bank and the streaming detector.
//!
//! Thin: convert arguments, borrow numpy frames without copying, release the GIL for the work,
//! map [`skysentry_core::CoreError`] to the typed exceptions of `skysentry.errors`.

use std::collections::HashMap;

use numpy::{
    IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadwriteArray2,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use skysentry_core::detector::Detector as CoreDetector;
use skysentry_core::hmm::{HmmBank, HmmParams, Patch};
use skysentry_core::morphology::{self as core_morph, Polarity, StructuringElement};
use skysentry_core::rules::{Rule, Thresholds};

use crate::errors::{CoreResultExt, dtype_error};

type PatchSpec = (Vec<(i64, i64)>, Vec<f64>);
type Peak = (usize, usize);

fn patches_from(specs: Vec<PatchSpec>) -> PyResult<Vec<Patch>> {
    specs
        .into_iter()
        .map(|(o, w)| Patch::new(o, w).py())
        .collect()
}

fn thresholds_from(th: Option<HashMap<String, f64>>) -> PyResult<Thresholds> {
    let mut t = Thresholds::default();
    for (k, v) in th.unwrap_or_default() {
        t.set(Rule::parse(&k).py()?, v).py()?;
    }
    Ok(t)
}

fn mask_from(
    what: &str,
    mask: &Option<PyReadonlyArray2<'_, bool>>,
    h: usize,
    w: usize,
) -> PyResult<Option<Vec<bool>>> {
    match mask {
        None => Ok(None),
        Some(m) => {
            let v = m.as_array();
            if v.dim() != (h, w) {
                return Err(skysentry_core::CoreError::shape(
                    what,
                    format!(
                        "shape {:?} does not match the frame shape ({h}, {w})",
                        v.dim()
                    ),
                ))
                .py();
            }
            Ok(Some(v.iter().copied().collect()))
        }
    }
}

/// A borrowed 2-D frame of one of the accepted dtypes.
enum Frame<'py> {
    U8(PyReadonlyArray2<'py, u8>),
    U16(PyReadonlyArray2<'py, u16>),
    F32(PyReadonlyArray2<'py, f32>),
}

fn frame_from<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<Frame<'py>> {
    let f = if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, u8>>() {
        Frame::U8(a)
    } else if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, u16>>() {
        Frame::U16(a)
    } else if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, f32>>() {
        Frame::F32(a)
    } else {
        let ndim: Option<usize> = obj.getattr("ndim").ok().and_then(|n| n.extract().ok());
        return match ndim {
            Some(n) if n != 2 => Err(skysentry_core::CoreError::shape(
                arg,
                format!("expected a 2-D array, got {n}-D"),
            ))
            .py(),
            _ => {
                let dt = obj
                    .getattr("dtype")
                    .map(|d| d.to_string())
                    .unwrap_or_else(|_| "a non-array".into());
                Err(dtype_error(format!(
                    "{arg}: expected dtype uint8, uint16 or float32, got {dt}"
                )))
            }
        };
    };
    let c_contig = match &f {
        Frame::U8(a) => a.is_c_contiguous(),
        Frame::U16(a) => a.is_c_contiguous(),
        Frame::F32(a) => a.is_c_contiguous(),
    };
    if !c_contig {
        return Err(dtype_error(format!(
            "{arg}: must be C-contiguous (use numpy.ascontiguousarray)"
        )));
    }
    Ok(f)
}

fn slice_of<'a, T: numpy::Element>(a: &'a PyReadonlyArray2<'_, T>) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| dtype_error("frame: must be C-contiguous".into()))
}

/// Morphological pre-processing of one frame (Section II-A): f32 grey levels.
#[pyfunction]
#[pyo3(signature = (image, *, se = "rect:5", polarity = "dark"))]
fn morphology<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    se: &str,
    polarity: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let se = StructuringElement::parse(se).py()?;
    let pol = Polarity::parse(polarity).py()?;
    let out = match frame_from("image", image)? {
        Frame::U8(a) => {
            let v = a.as_array();
            py.detach(|| core_morph::morphology(v, se, pol))
        }
        Frame::U16(a) => {
            let v = a.as_array();
            py.detach(|| core_morph::morphology(v, se, pol))
        }
        Frame::F32(a) => {
            let v = a.as_array();
            py.detach(|| core_morph::morphology(v, se, pol))
        }
    }
    .map_err(|e| match e {
        skysentry_core::CoreError::Value { msg, .. } => {
            skysentry_core::CoreError::value("image", msg)
        }
        skysentry_core::CoreError::Shape { msg, .. } => {
            skysentry_core::CoreError::shape("image", msg)
        }
        other => other,
    })
    .py()?;
    Ok(out.into_pyarray(py))
}

/// The structuring element as a boolean mask (what is passed to OpenCV in the tests).
#[pyfunction]
#[pyo3(signature = (se))]
fn structuring_element<'py>(py: Python<'py>, se: &str) -> PyResult<Bound<'py, PyArray2<bool>>> {
    Ok(StructuringElement::parse(se).py()?.mask().into_pyarray(py))
}

type FilterStatsTuple = (f64, Peak, f64, Peak, f64);

/// A bank of HMM filters, eqs. (1)–(2), stepped on measurement images.
#[pyclass(module = "skysentry._core")]
struct HmmFilter {
    inner: HmmBank,
}

#[pymethods]
impl HmmFilter {
    #[new]
    #[pyo3(signature = (height, width, *, patches, p_enter, p_exit, scale = 1.0, mask = None, search_mask = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        height: usize,
        width: usize,
        patches: Vec<PatchSpec>,
        p_enter: f64,
        p_exit: f64,
        scale: f64,
        mask: Option<PyReadonlyArray2<'_, bool>>,
        search_mask: Option<PyReadonlyArray2<'_, bool>>,
    ) -> PyResult<Self> {
        let m = mask_from("mask", &mask, height, width)?;
        let sm = mask_from("search_mask", &search_mask, height, width)?;
        let inner = HmmBank::new(
            height,
            width,
            patches_from(patches)?,
            HmmParams {
                p_enter,
                p_exit,
                scale,
            },
            m.as_deref(),
        )
        .and_then(|b| b.with_search_mask(sm.as_deref()))
        .py()?;
        Ok(Self { inner })
    }

    /// One step on `y` (2-D float32, C-contiguous, ≥ 0). Returns per filter
    /// `(greedy1, greedy1_peak, greedy2, greedy2_peak, ln_out)`.
    #[pyo3(signature = (y))]
    fn step(
        &mut self,
        py: Python<'_>,
        y: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Vec<FilterStatsTuple>> {
        let (h, w) = self.inner.shape();
        if y.shape() != [h, w] {
            return Err(skysentry_core::CoreError::shape(
                "y",
                format!("shape {:?} does not match ({h}, {w})", y.shape()),
            ))
            .py();
        }
        if !y.is_c_contiguous() {
            return Err(dtype_error("y: must be C-contiguous".into()));
        }
        let ys = slice_of(&y)?;
        let inner = &mut self.inner;
        let stats = py.detach(|| inner.step(ys).map(|s| s.to_vec())).py()?;
        Ok(stats
            .into_iter()
            .map(|s| {
                (
                    s.greedy1,
                    s.greedy1_peak,
                    s.greedy2,
                    s.greedy2_peak,
                    s.log_out,
                )
            })
            .collect())
    }

    /// Move every filter's posterior by `(dy, dx)` pixels (camera-motion compensation; mass that
    /// leaves the image goes to the out-of-image state).
    #[pyo3(signature = (dy, dx))]
    fn shift(&mut self, py: Python<'_>, dy: f64, dx: f64) -> PyResult<()> {
        let inner = &mut self.inner;
        py.detach(|| inner.shift(dy, dx)).py()
    }

    /// Back to π.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Normalised pixel posterior of filter `index` (float32 copy; into `out`, a C-contiguous
    /// float32 array of the frame's shape, and returned, when given: no allocation per frame).
    #[pyo3(signature = (index = 0, out = None))]
    fn posterior<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        out: Option<Bound<'py, PyArray2<f32>>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let Some(out) = out else {
            return posterior_of(py, &self.inner, index);
        };
        check_index(&self.inner, index)?;
        let (h, w) = self.inner.shape();
        {
            let mut rw = out_image("out", &out, h, w)?;
            let o = rw
                .as_slice_mut()
                .map_err(|_| dtype_error("out: must be C-contiguous".into()))?;
            let inner = &self.inner;
            py.detach(|| inner.posterior_into(index, o)).py()?;
        }
        Ok(out)
    }

    /// `ln X̂^{N+1}` of filter `index`.
    #[pyo3(signature = (index = 0))]
    fn log_out(&self, index: usize) -> PyResult<f64> {
        check_index(&self.inner, index)?;
        Ok(self.inner.log_out(index))
    }

    #[getter]
    fn n_filters(&self) -> usize {
        self.inner.n_filters()
    }
}

/// An output array given by the caller: float32, `h × w`, C-contiguous, not borrowed elsewhere
/// (e.g. not also passed as an input of the same call).
fn out_image<'py>(
    what: &str,
    out: &Bound<'py, PyArray2<f32>>,
    h: usize,
    w: usize,
) -> PyResult<PyReadwriteArray2<'py, f32>> {
    same_shape(what, out.shape(), h, w)?;
    if !out.is_c_contiguous() {
        return Err(dtype_error(format!("{what}: must be C-contiguous")));
    }
    out.try_readwrite().map_err(|_| {
        crate::errors::to_pyerr(skysentry_core::CoreError::value(
            what,
            "is not writeable or is also an input of this call",
        ))
    })
}

fn check_index(bank: &HmmBank, index: usize) -> PyResult<()> {
    if index >= bank.n_filters() {
        return Err(skysentry_core::CoreError::value(
            "index",
            format!("filter {index} out of range (bank of {})", bank.n_filters()),
        ))
        .py();
    }
    Ok(())
}

fn posterior_of<'py>(
    py: Python<'py>,
    bank: &HmmBank,
    index: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    check_index(bank, index)?;
    let (h, w) = bank.shape();
    let mut out = vec![0.0f32; h * w];
    bank.posterior_into(index, &mut out).py()?;
    let arr = ndarray::Array2::from_shape_vec((h, w), out)
        .map_err(|e| skysentry_core::CoreError::shape("posterior", e.to_string()))
        .py()?;
    Ok(arr.into_pyarray(py))
}

type DeclTuple = (String, usize, usize, f64);
type StepTuple = (u64, f64, Peak, f64, Peak, f64, f64, Peak, Vec<DeclTuple>);

/// The streaming detection front end (morphology → HMM bank → rules).
#[pyclass(module = "skysentry._core")]
struct Detector {
    inner: CoreDetector,
    /// dtype code of the first frame (0 u8, 1 u16, 2 f32).
    dtype: Option<u8>,
}

#[pymethods]
impl Detector {
    #[new]
    #[pyo3(signature = (height, width, *, polarity, se, patches, p_enter, p_exit, scale = 1.0, thresholds = None, mask = None, search_mask = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        height: usize,
        width: usize,
        polarity: &str,
        se: &str,
        patches: Vec<PatchSpec>,
        p_enter: f64,
        p_exit: f64,
        scale: f64,
        thresholds: Option<HashMap<String, f64>>,
        mask: Option<PyReadonlyArray2<'_, bool>>,
        search_mask: Option<PyReadonlyArray2<'_, bool>>,
    ) -> PyResult<Self> {
        let m = mask_from("mask", &mask, height, width)?;
        let sm = mask_from("search_mask", &search_mask, height, width)?;
        let inner = CoreDetector::new(
            height,
            width,
            StructuringElement::parse(se).py()?,
            Polarity::parse(polarity).py()?,
            patches_from(patches)?,
            HmmParams {
                p_enter,
                p_exit,
                scale,
            },
            thresholds_from(thresholds)?,
            m.as_deref(),
        )
        .and_then(|d| d.with_search_mask(sm.as_deref()))
        .py()?;
        Ok(Self { inner, dtype: None })
    }

    /// Process one frame (2-D uint8/uint16/float32, C-contiguous; borrowed, not copied; GIL released).
    /// Returns `(frame, greedy1, peak, greedy2, peak, isd, isd_log10, isd_peak, declarations)`.
    #[pyo3(signature = (frame))]
    fn step(&mut self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<StepTuple> {
        let f = frame_from("frame", frame)?;
        let (code, shape) = match &f {
            Frame::U8(a) => (0u8, a.shape().to_vec()),
            Frame::U16(a) => (1, a.shape().to_vec()),
            Frame::F32(a) => (2, a.shape().to_vec()),
        };
        let names = ["uint8", "uint16", "float32"];
        if let Some(d) = self.dtype
            && d != code
        {
            return Err(dtype_error(format!(
                "frame: dtype changed mid-stream from {} to {}",
                names[d as usize], names[code as usize]
            )));
        }
        let (h, w) = (shape[0], shape[1]);
        let inner = &mut self.inner;
        let res = match &f {
            Frame::U8(a) => {
                let s = slice_of(a)?;
                py.detach(|| inner.step(s, h, w).map(|_| ()))
            }
            Frame::U16(a) => {
                let s = slice_of(a)?;
                py.detach(|| inner.step(s, h, w).map(|_| ()))
            }
            Frame::F32(a) => {
                let s = slice_of(a)?;
                py.detach(|| inner.step(s, h, w).map(|_| ()))
            }
        };
        res.py()?;
        self.dtype = Some(code);
        let s = *self.inner.stats();
        let decls = self
            .inner
            .declarations()
            .iter()
            .map(|d| (d.rule.name().to_string(), d.row, d.col, d.statistic))
            .collect();
        Ok((
            s.frame,
            s.greedy1,
            s.greedy1_peak,
            s.greedy2,
            s.greedy2_peak,
            s.isd,
            s.isd_log10,
            s.isd_peak,
            decls,
        ))
    }

    /// Back to the initial condition (frame 0, π); the accepted dtype is forgotten too.
    fn reset(&mut self) {
        self.inner.reset();
        self.dtype = None;
    }

    /// Normalised pixel posterior of filter `index` (float32 copy).
    #[pyo3(signature = (index = 0))]
    fn posterior<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
        posterior_of(py, self.inner.bank(), index)
    }

    /// `ln X̂^{N+1}` of filter `index`.
    #[pyo3(signature = (index = 0))]
    fn log_out(&self, index: usize) -> PyResult<f64> {
        check_index(self.inner.bank(), index)?;
        Ok(self.inner.bank().log_out(index))
    }

    /// The last frame's morphology output (float32 copy, grey levels).
    fn morphology_output<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (h, w) = self.inner.shape();
        let arr = ndarray::Array2::from_shape_vec((h, w), self.inner.morphology_output())
            .map_err(|e| skysentry_core::CoreError::shape("morphology", e.to_string()))
            .py()?;
        Ok(arr.into_pyarray(py))
    }

    #[getter]
    fn frame_index(&self) -> u64 {
        self.inner.frame_index()
    }

    #[getter]
    fn n_filters(&self) -> usize {
        self.inner.bank().n_filters()
    }
}

/// Register the detect classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(morphology, m)?)?;
    m.add_function(wrap_pyfunction!(structuring_element, m)?)?;
    m.add_class::<HmmFilter>()?;
    m.add_class::<Detector>()?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(set_simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(join_pool, m)?)?;
    m.add_function(wrap_pyfunction!(pool_info, m)?)?;
    m.add_function(wrap_pyfunction!(normalised_evidence, m)?)?;
    m.add_function(wrap_pyfunction!(clutter_update, m)?)?;
    m.add_function(wrap_pyfunction!(bounded_likelihood, m)?)?;
    m.add_function(wrap_pyfunction!(pooled_max, m)?)?;
    m.add_function(wrap_pyfunction!(pooled_rules, m)?)?;
    m.add_function(wrap_pyfunction!(clutter_evidence, m)?)?;
    m.add_function(wrap_pyfunction!(argmax_masked, m)?)?;
    m.add_function(wrap_pyfunction!(isolated_spikes, m)?)?;
    m.add_function(wrap_pyfunction!(area_reduce, m)?)?;
    Ok(())
}

// --- run-time SIMD level (skysentry_core::simd) ---

/// The instruction-set level the kernels run at now: `'avx512'`, `'avx2'` or `'baseline'`.
#[pyfunction]
fn simd_level() -> &'static str {
    skysentry_core::simd::active().name()
}

/// Force the kernels' level (`None`: the best the CPU has); a level the CPU lacks gives the best
/// one below it. Every level gives the same results bit for bit (benchmarks and tests use this).
#[pyfunction]
#[pyo3(signature = (level))]
fn set_simd_level(level: Option<&str>) -> PyResult<()> {
    let lv = match level {
        None => None,
        Some(s) => Some(skysentry_core::simd::Level::parse(s).ok_or_else(|| {
            crate::errors::to_pyerr(skysentry_core::CoreError::value(
                "level",
                format!("unknown SIMD level '{s}' (expected 'baseline', 'avx2' or 'avx512')"),
            ))
        })?),
    };
    skysentry_core::simd::force(lv);
    Ok(())
}

// --- the worker pool (skysentry_core::parallel) ---

/// Build the global worker pool with the calling thread as one of its `threads` workers (0 = the
/// default count); `False` when the pool already existed. See `skysentry_core::parallel`.
#[pyfunction]
#[pyo3(signature = (threads = 0))]
fn join_pool(py: Python<'_>, threads: usize) -> bool {
    py.detach(|| skysentry_core::parallel::join_from_current_thread(threads))
}

/// `(workers, calling thread is one of them)`.
#[pyfunction]
fn pool_info() -> (usize, bool) {
    (
        skysentry_core::parallel::threads(),
        skysentry_core::parallel::in_pool(),
    )
}

// --- real-video per-pixel stages (skysentry_core::realvideo) ---

fn f32_image<'a>(
    what: &str,
    a: &'a PyReadonlyArray2<'_, f32>,
) -> PyResult<(&'a [f32], usize, usize)> {
    let (h, w) = (a.shape()[0], a.shape()[1]);
    // (`as_slice` also accepts a Fortran-ordered array, whose pixels it would read transposed)
    if !a.is_c_contiguous() {
        return Err(dtype_error(format!("{what}: must be C-contiguous")));
    }
    let s = a
        .as_slice()
        .map_err(|_| dtype_error(format!("{what}: must be C-contiguous")))?;
    Ok((s, h, w))
}

fn to_array2(
    py: Python<'_>,
    v: Vec<f32>,
    h: usize,
    w: usize,
) -> PyResult<Bound<'_, PyArray2<f32>>> {
    let a = ndarray::Array2::from_shape_vec((h, w), v)
        .map_err(|e| skysentry_core::CoreError::shape("out", e.to_string()))
        .py()?;
    Ok(a.into_pyarray(py))
}

fn same_shape(what: &str, a: &[usize], h: usize, w: usize) -> PyResult<()> {
    if a != [h, w] {
        return Err(skysentry_core::CoreError::shape(
            what,
            format!("shape {a:?} differs from ({h}, {w})"),
        ))
        .py();
    }
    Ok(())
}

/// `hat / max(box_mean(hat), max(floor_fraction·mean(hat), floor_min))` (float32; box mean with
/// reflected borders). The fused kernel behind `skysentry.detect.evidence.normalised_evidence`.
#[pyfunction]
#[pyo3(signature = (hat, *, box_size, floor_fraction, floor_min, out = None))]
fn normalised_evidence<'py>(
    py: Python<'py>,
    hat: PyReadonlyArray2<'py, f32>,
    box_size: usize,
    floor_fraction: f64,
    floor_min: f64,
    out: Option<Bound<'py, PyArray2<f32>>>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (y, h, w) = f32_image("hat", &hat)?;
    if let Some(out) = out {
        {
            let mut rw = out_image("out", &out, h, w)?;
            let o = rw
                .as_slice_mut()
                .map_err(|_| dtype_error("out: must be C-contiguous".into()))?;
            py.detach(|| {
                skysentry_core::realvideo::normalised_evidence(
                    y,
                    h,
                    w,
                    box_size,
                    floor_fraction,
                    floor_min,
                    o,
                )
            })
            .py()?;
        }
        return Ok(out);
    }
    let out = py
        .detach(|| {
            let mut out = vec![0.0f32; h * w];
            skysentry_core::realvideo::normalised_evidence(
                y,
                h,
                w,
                box_size,
                floor_fraction,
                floor_min,
                &mut out,
            )
            .map(|()| out)
        })
        .py()?;
    to_array2(py, out, h, w)
}

/// One step of the clutter background: `(e, new_bg, new_bg_image)` from the evidence `z`, the
/// previous background `bg`, its whole-pixel shift `(dy, dx)` and (the `relative` mode) the image
/// background `bg_image` (`new_bg_image` is None without it). The fused kernel behind
/// `skysentry.detect.clutter.ClutterBackground.update`.
#[pyfunction]
#[pyo3(signature = (z, bg, bg_image, dy, dx, *, alpha, gain, radius))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn clutter_update<'py>(
    py: Python<'py>,
    z: PyReadonlyArray2<'py, f32>,
    bg: PyReadonlyArray2<'py, f32>,
    bg_image: Option<PyReadonlyArray2<'py, f32>>,
    dy: i64,
    dx: i64,
    alpha: f32,
    gain: f32,
    radius: usize,
) -> PyResult<(
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Option<Bound<'py, PyArray2<f32>>>,
)> {
    let (zs, h, w) = f32_image("evidence", &z)?;
    same_shape("background", bg.shape(), h, w)?;
    let (bs, _, _) = f32_image("background", &bg)?;
    let img: Option<&[f32]> = match bg_image.as_ref() {
        Some(a) => {
            same_shape("bg_image", a.shape(), h, w)?;
            Some(f32_image("bg_image", a)?.0)
        }
        None => None,
    };
    let p = skysentry_core::realvideo::ClutterStep {
        dy,
        dx,
        alpha,
        gain,
        radius,
    };
    let (e, b, io) = py
        .detach(|| {
            let mut e = vec![0.0f32; h * w];
            let mut b = vec![0.0f32; h * w];
            let mut io = img.map(|_| vec![0.0f32; h * w]);
            let pair = img.zip(io.as_deref_mut());
            skysentry_core::realvideo::clutter_update(zs, h, w, bs, pair, p, &mut e, &mut b)
                .map(|()| (e, b, io))
        })
        .py()?;
    let io = match io {
        Some(v) => Some(to_array2(py, v, h, w)?),
        None => None,
    };
    Ok((to_array2(py, e, h, w)?, to_array2(py, b, h, w)?, io))
}

/// `expm1(kappa·clip(e − floor, 0, cap))` (float32): the bounded likelihood `b − 1`. The kernel
/// behind `skysentry.detect.evidence.bounded_likelihood`.
#[pyfunction]
#[pyo3(signature = (evidence, *, kappa, cap, floor = 0.0))]
fn bounded_likelihood<'py>(
    py: Python<'py>,
    evidence: PyReadonlyArray2<'py, f32>,
    kappa: f32,
    cap: f32,
    floor: f32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (e, h, w) = f32_image("evidence", &evidence)?;
    let out = py
        .detach(|| {
            let mut out = vec![0.0f32; h * w];
            skysentry_core::realvideo::bounded_likelihood(e, kappa, cap, floor, &mut out)
                .map(|()| out)
        })
        .py()?;
    to_array2(py, out, h, w)
}

/// Greedy 1 on the pooled posterior: `(max, (row, col))` of the `(2·pool+1)²` box sum of `post`
/// (zero border, as `cv2.boxFilter(normalize=False, borderType=BORDER_CONSTANT)`) over the pixels
/// of `search_mask` (all if None), first maximum in row-major order (as `numpy.argmax`).
#[pyfunction]
#[pyo3(signature = (post, pool, search_mask = None))]
fn pooled_max(
    py: Python<'_>,
    post: PyReadonlyArray2<'_, f32>,
    pool: usize,
    search_mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<(f64, Peak)> {
    let (p, h, w) = f32_image("post", &post)?;
    let m = bool_image("search_mask", search_mask.as_ref(), h, w)?;
    let (v, i) = py
        .detach(|| skysentry_core::realvideo::pooled_max(p, h, w, pool, m))
        .py()?;
    Ok((v as f64, (i / w, i % w)))
}

/// Greedy 1 and Greedy 2 at the scale of the `(2·pool+1)²` pooling window (the lead's
/// `RealVideoFrontEnd._pooled_rules`): `((max P, peak), (max ζ, peak))` with `P` the box sum of
/// `post` (zero border) and `ζ = 2P − Σ_{a,b ∈ {−k, 0, k}} P(· + (a, b))`, over the pixels of
/// `search_mask` (all if None), first maximum in row-major order.
#[pyfunction]
#[pyo3(signature = (post, pool, search_mask = None))]
fn pooled_rules(
    py: Python<'_>,
    post: PyReadonlyArray2<'_, f32>,
    pool: usize,
    search_mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<((f64, Peak), (f64, Peak))> {
    let (p, h, w) = f32_image("post", &post)?;
    let m = bool_image("search_mask", search_mask.as_ref(), h, w)?;
    let ((v1, i1), (v2, i2)) = py
        .detach(|| skysentry_core::realvideo::pooled_rules(p, h, w, pool, m))
        .py()?;
    Ok(((v1 as f64, (i1 / w, i1 % w)), (v2 as f64, (i2 / w, i2 % w))))
}

fn bool_image<'a>(
    what: &str,
    a: Option<&'a PyReadonlyArray2<'_, bool>>,
    h: usize,
    w: usize,
) -> PyResult<Option<&'a [bool]>> {
    match a {
        Some(a) => {
            same_shape(what, a.shape(), h, w)?;
            if !a.is_c_contiguous() {
                return Err(dtype_error(format!("{what}: must be C-contiguous")));
            }
            Ok(Some(a.as_slice().map_err(|_| {
                dtype_error(format!("{what}: must be C-contiguous"))
            })?))
        }
        None => Ok(None),
    }
}

type ClutterEvidence<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Option<Bound<'py, PyArray2<f32>>>,
    (f64, Peak),
);

/// The real-video per-pixel stages after the normalisation in one pass: the clutter step of
/// `clutter_update`, the evidence mask (`e = 0` outside `mask`), the bounded likelihood
/// `y = expm1(kappa·clip(e − floor, 0, cap))` and the baseline `(max e, (row, col))` over
/// `search_mask` (first maximum). Returns `(e, y, new_bg, new_bg_image, baseline)`, each value the
/// one the separate kernels give, bit for bit.
#[pyfunction]
#[pyo3(signature = (z, bg, bg_image, dy, dx, *, alpha, gain, radius, kappa, cap, floor, mask = None, search_mask = None, y_out = None, bg_out = None))]
#[allow(clippy::too_many_arguments)]
fn clutter_evidence<'py>(
    py: Python<'py>,
    z: PyReadonlyArray2<'py, f32>,
    bg: PyReadonlyArray2<'py, f32>,
    bg_image: Option<PyReadonlyArray2<'py, f32>>,
    dy: i64,
    dx: i64,
    alpha: f32,
    gain: f32,
    radius: usize,
    kappa: f32,
    cap: f32,
    floor: f32,
    mask: Option<PyReadonlyArray2<'py, bool>>,
    search_mask: Option<PyReadonlyArray2<'py, bool>>,
    y_out: Option<Bound<'py, PyArray2<f32>>>,
    bg_out: Option<Bound<'py, PyArray2<f32>>>,
) -> PyResult<ClutterEvidence<'py>> {
    let (zs, h, w) = f32_image("evidence", &z)?;
    same_shape("background", bg.shape(), h, w)?;
    let (bs, _, _) = f32_image("background", &bg)?;
    let img: Option<&[f32]> = match bg_image.as_ref() {
        Some(a) => {
            same_shape("bg_image", a.shape(), h, w)?;
            Some(f32_image("bg_image", a)?.0)
        }
        None => None,
    };
    let m = bool_image("mask", mask.as_ref(), h, w)?;
    let sm = bool_image("search_mask", search_mask.as_ref(), h, w)?;
    let p = skysentry_core::realvideo::ClutterStep {
        dy,
        dx,
        alpha,
        gain,
        radius,
    };
    let q = skysentry_core::realvideo::EvidenceStep {
        mask: m,
        search: sm,
        kappa,
        cap,
        floor,
    };
    // the caller's buffers for y and the new background, when given (no allocation per frame)
    let mut y_rw = match y_out.as_ref() {
        Some(a) => Some(out_image("y_out", a, h, w)?),
        None => None,
    };
    let mut b_rw = match bg_out.as_ref() {
        Some(a) => Some(out_image("bg_out", a, h, w)?),
        None => None,
    };
    let y_given = match y_rw.as_mut() {
        Some(a) => Some(
            a.as_slice_mut()
                .map_err(|_| dtype_error("y_out: must be C-contiguous".into()))?,
        ),
        None => None,
    };
    let b_given = match b_rw.as_mut() {
        Some(a) => Some(
            a.as_slice_mut()
                .map_err(|_| dtype_error("bg_out: must be C-contiguous".into()))?,
        ),
        None => None,
    };
    let (e, y, b, io, best) = py
        .detach(|| {
            let mut e = vec![0.0f32; h * w];
            let mut y = if y_given.is_some() {
                Vec::new()
            } else {
                vec![0.0f32; h * w]
            };
            let mut b = if b_given.is_some() {
                Vec::new()
            } else {
                vec![0.0f32; h * w]
            };
            let mut io = img.map(|_| vec![0.0f32; h * w]);
            let pair = img.zip(io.as_deref_mut());
            let ys: &mut [f32] = match y_given {
                Some(s) => s,
                None => &mut y,
            };
            let bs_out: &mut [f32] = match b_given {
                Some(s) => s,
                None => &mut b,
            };
            skysentry_core::realvideo::clutter_evidence(
                zs, h, w, bs, pair, p, q, &mut e, ys, bs_out,
            )
            .map(|best| (e, y, b, io, best))
        })
        .py()?;
    drop(y_rw);
    drop(b_rw);
    let io = match io {
        Some(v) => Some(to_array2(py, v, h, w)?),
        None => None,
    };
    let y = match y_out {
        Some(a) => a,
        None => to_array2(py, y, h, w)?,
    };
    let b = match bg_out {
        Some(a) => a,
        None => to_array2(py, b, h, w)?,
    };
    let (v, i) = best;
    Ok((
        to_array2(py, e, h, w)?,
        y,
        b,
        io,
        (v as f64, (i / w, i % w)),
    ))
}

/// `(max, (row, col))` of `x` over the pixels of `search_mask` (all if None), the first maximum in
/// row-major order: `numpy.argmax` of `numpy.where(search_mask, x, -inf)` without the copy.
#[pyfunction]
#[pyo3(signature = (x, search_mask = None))]
fn argmax_masked(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f32>,
    search_mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<(f64, Peak)> {
    let (xs, h, w) = f32_image("x", &x)?;
    let m = bool_image("search_mask", search_mask.as_ref(), h, w)?;
    let (v, i) = py
        .detach(|| skysentry_core::realvideo::argmax_masked(xs, h, w, m))
        .py()?;
    Ok((v as f64, (i / w, i % w)))
}

/// Flat indices (int64, increasing) of the interior pixels of `x` above each of their 8 neighbours by
/// `contrast` and by a factor of two: the candidates of `skysentry.detect.defects`.
#[pyfunction]
#[pyo3(signature = (x, contrast))]
fn isolated_spikes<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f32>,
    contrast: f32,
) -> PyResult<Bound<'py, numpy::PyArray1<i64>>> {
    let (xs, h, w) = f32_image("x", &x)?;
    let idx = py
        .detach(|| skysentry_core::defects::isolated_spikes(xs, h, w, contrast))
        .py()?;
    Ok(idx
        .into_iter()
        .map(|i| i as i64)
        .collect::<Vec<i64>>()
        .into_pyarray(py))
}

/// The `reduce × reduce` block means (float32) of a uint8 or uint16 frame whose sides are multiples
/// of `reduce` (a power of two in [2, 16]): `cv2.resize(frame.astype(np.float32), …, INTER_AREA)`
/// bit for bit, without the float copy (the reduced frame of `skysentry.detect.motion`).
#[pyfunction]
#[pyo3(signature = (frame, reduce))]
fn area_reduce<'py>(
    py: Python<'py>,
    frame: &Bound<'py, PyAny>,
    reduce: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let f = frame_from("frame", frame)?;
    let (h, w) = match &f {
        Frame::U8(a) => (a.shape()[0], a.shape()[1]),
        Frame::U16(a) => (a.shape()[0], a.shape()[1]),
        Frame::F32(_) => {
            return Err(dtype_error(
                "frame: expected dtype uint8 or uint16 (float frames: cv2.resize)".into(),
            ));
        }
    };
    let (oh, ow) = (
        h.checked_div(reduce).unwrap_or(0),
        w.checked_div(reduce).unwrap_or(0),
    );
    let mut out = vec![0.0f32; oh * ow];
    match &f {
        Frame::U8(a) => {
            let s = slice_of(a)?;
            py.detach(|| skysentry_core::motion::area_reduce(s, h, w, reduce, &mut out))
                .py()?
        }
        Frame::U16(a) => {
            let s = slice_of(a)?;
            py.detach(|| skysentry_core::motion::area_reduce(s, h, w, reduce, &mut out))
                .py()?
        }
        Frame::F32(_) => {}
    }
    to_array2(py, out, oh, ow)
}
