//! The Python extension `afdsc._core`: the only place that knows about pyo3 and numpy. Each core error
//! type is mapped to a Python exception here, once.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::error::{ParameterError, PlanError};

mod arrays;
mod control;
mod navigation;
mod planning;
mod plant;
mod simulation;

pyo3::create_exception!(
    afdsc,
    NoPathError,
    PyRuntimeError,
    "No path joins the start to the goal on this grid."
);
pyo3::create_exception!(
    afdsc,
    ExpansionLimitError,
    NoPathError,
    "The search gave up after max_expansions expansions (a NoPathError: no path was found in that budget)."
);

impl From<ParameterError> for PyErr {
    fn from(error: ParameterError) -> Self {
        PyValueError::new_err(error.to_string())
    }
}

impl From<PlanError> for PyErr {
    fn from(error: PlanError) -> Self {
        let message = error.to_string();
        match error {
            PlanError::NoPath { .. } | PlanError::Infeasible(_) => NoPathError::new_err(message),
            PlanError::ExpansionLimit { .. } => ExpansionLimitError::new_err(message),
            PlanError::InvalidArgument(_) | PlanError::OutsideMap { .. } | PlanError::Blocked { .. } => {
                PyValueError::new_err(message)
            }
        }
    }
}

#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // the source the extension was built from (build.rs)
    m.add("__commit__", env!("AFDSC_BUILD_COMMIT"))?;
    control::register(m)?;
    plant::register(m)?;
    planning::register(m)?;
    navigation::register(m)?;
    simulation::register(m)?;
    m.add("NoPathError", m.py().get_type::<NoPathError>())?;
    m.add("ExpansionLimitError", m.py().get_type::<ExpansionLimitError>())?;
    Ok(())
}
