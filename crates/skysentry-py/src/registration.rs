//! Binding of the clutter background's frame-to-background registration
//! (`skysentry_core::registration`).

use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{CoreResultExt, dtype_error};

/// `(oy, ox, costs)`: the whole-pixel offset within `±radius` of the predicted background shift
/// `(dy, dx)` that minimises the mean absolute difference between `z` and the moved background over
/// the rows from `first_row` down inside `border`; `costs` row-major over the offsets (empty when
/// no region is common to every candidate: no correction). Ties keep the prediction.
#[pyfunction]
#[pyo3(signature = (z, bg, dy, dx, radius = 1, first_row = 0, border = 4))]
#[allow(clippy::too_many_arguments)]
fn align_search(
    py: Python<'_>,
    z: PyReadonlyArray2<'_, f32>,
    bg: PyReadonlyArray2<'_, f32>,
    dy: i64,
    dx: i64,
    radius: usize,
    first_row: usize,
    border: usize,
) -> PyResult<(i64, i64, Vec<f64>)> {
    let (h, w) = (z.shape()[0], z.shape()[1]);
    if bg.shape() != [h, w] {
        return Err(skysentry_core::CoreError::shape(
            "background",
            format!(
                "shape {:?} differs from the evidence's ({h}, {w})",
                bg.shape()
            ),
        ))
        .py();
    }
    let zs = z
        .as_slice()
        .map_err(|_| dtype_error("evidence: must be C-contiguous".to_string()))?;
    let bs = bg
        .as_slice()
        .map_err(|_| dtype_error("background: must be C-contiguous".to_string()))?;
    let a = py
        .detach(|| {
            skysentry_core::registration::align_search(
                zs, bs, h, w, dy, dx, radius, first_row, border,
            )
        })
        .py()?;
    Ok((a.oy, a.ox, a.costs))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(align_search, m)?)?;
    Ok(())
}
