//! Bindings of the decide stage.

use pyo3::prelude::*;

/// Register the decide classes and functions on the module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
