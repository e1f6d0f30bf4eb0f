//! Bindings of the sim stage.

use pyo3::prelude::*;

/// Register the sim classes and functions on the module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
