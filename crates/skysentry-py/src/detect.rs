//! Bindings of the detect stage.

use pyo3::prelude::*;

/// Register the detect classes and functions on the module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
