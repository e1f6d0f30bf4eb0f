//! PyO3 bindings of skysentry-core, importable as `skysentry._core`.
//!
//! Thin by design: each topic file converts arguments, releases the GIL (`py.detach`), calls the
//! core, and maps [`skysentry_core::CoreError`] through [`errors::to_pyerr`]. Users import
//! `skysentry`, never `_core`.

use pyo3::prelude::*;

mod decide;
mod detect;
mod errors;
mod registration;
mod sim;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    detect::register(m)?;
    registration::register(m)?;
    decide::register(m)?;
    sim::register(m)?;
    Ok(())
}
