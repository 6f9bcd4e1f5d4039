//! The Python extension `afdsc._core`: the only place that knows about pyo3 and numpy. Each core error
//! type is mapped to a Python exception here, once.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::error::ParameterError;

mod arrays;
mod control;
mod plant;

impl From<ParameterError> for PyErr {
    fn from(error: ParameterError) -> Self {
        PyValueError::new_err(error.to_string())
    }
}

#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    control::register(m)?;
    plant::register(m)?;
    Ok(())
}
