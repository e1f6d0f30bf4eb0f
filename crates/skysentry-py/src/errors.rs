//! The single mapping from [`CoreError`] to typed Python exceptions.
//!
//! The exception classes live in pure Python (`skysentry/errors.py`) so that they can inherit from
//! both `SkysentryError` and the matching builtin (`ShapeError(SkysentryError, ValueError)`, ...);
//! this module looks them up once and raises them.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyModule;
use skysentry_core::CoreError;

static ERRORS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn class_name(e: &CoreError) -> &'static str {
    match e {
        CoreError::Shape { .. } => "ShapeError",
        CoreError::Value { .. } | CoreError::Choice { .. } => "InvalidValueError",
        CoreError::State { .. } => "StateError",
    }
}

/// Map a core error to its typed Python exception (`skysentry.errors.<Class>`).
pub fn to_pyerr(e: CoreError) -> PyErr {
    let msg = e.to_string();
    let name = class_name(&e);
    Python::attach(|py| {
        let module =
            ERRORS.get_or_try_init(py, || py.import("skysentry.errors").map(|m| m.unbind()));
        let built = module
            .and_then(|m| m.bind(py).getattr(name))
            .and_then(|cls| cls.call1((msg.clone(),)));
        match built {
            Ok(instance) => PyErr::from_value(instance),
            // The package is broken if this fails; still raise something readable.
            Err(_) => pyo3::exceptions::PyValueError::new_err(msg),
        }
    })
}

/// Raise `skysentry.errors.DtypeError` with `msg`.
pub fn dtype_error(msg: String) -> PyErr {
    Python::attach(|py| {
        let built = py
            .import("skysentry.errors")
            .and_then(|m| m.getattr("DtypeError"))
            .and_then(|cls| cls.call1((msg.clone(),)));
        match built {
            Ok(instance) => PyErr::from_value(instance),
            Err(_) => pyo3::exceptions::PyTypeError::new_err(msg),
        }
    })
}

/// `.py()` on a core result converts its error.
pub trait CoreResultExt<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> CoreResultExt<T> for Result<T, CoreError> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}
