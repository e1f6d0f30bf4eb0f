//! Bindings of the sim stage: one encounter per call (JSON configuration in, JSON result out, GIL
//! released), the step-wise `Simulation`, the Fig. 7 level-turn check and the Aerosonde table.

use crate::errors::CoreResultExt;
use pyo3::prelude::*;
use skysentry_core::sim::autopilot::AutopilotConfig;
use skysentry_core::sim::{EncounterConfig, Sample, Simulation};
use skysentry_core::{CoreError, sim};

/// Run one encounter; `config_json` is an `EncounterConfig` as JSON; returns the result as JSON.
#[pyfunction]
#[pyo3(signature = (config_json))]
fn simulate_encounter_json(py: Python<'_>, config_json: String) -> PyResult<String> {
    py.detach(|| sim::simulate_encounter_json(&config_json))
        .py()
}

/// Straight lines (start positions, velocities, t_c, D_a, t_before) of a configuration, as JSON.
#[pyfunction]
#[pyo3(signature = (config_json))]
fn straight_lines_json(config_json: String) -> PyResult<String> {
    sim::run::straight_lines_json(&config_json).py()
}

/// Run many encounters in this thread, one after another (GIL released); returns one JSON result
/// or the error message per configuration, in order: `(ok, text)`.
#[pyfunction]
#[pyo3(signature = (configs_json))]
fn simulate_batch_json(py: Python<'_>, configs_json: Vec<String>) -> Vec<(bool, String)> {
    py.detach(|| {
        configs_json
            .iter()
            .map(|c| match sim::simulate_encounter_json(c) {
                Ok(r) => (true, r),
                Err(e) => (false, e.to_string()),
            })
            .collect()
    })
}

/// Fig. 7 check: time [s] to a `delta_deg` level course change at airspeed `va`, altitude loss
/// [m], and the path as a list of (t, north, east).
#[pyfunction]
#[pyo3(signature = (va, delta_deg=90.0, *, autopilot_json=None, dt=0.01, t_max=20.0))]
fn level_turn(
    py: Python<'_>,
    va: f64,
    delta_deg: f64,
    autopilot_json: Option<String>,
    dt: f64,
    t_max: f64,
) -> PyResult<(f64, f64, Vec<[f64; 3]>)> {
    let ap: AutopilotConfig = match autopilot_json {
        None => AutopilotConfig::default(),
        Some(s) => serde_json::from_str(&s)
            .map_err(|e| CoreError::value("autopilot", e.to_string()))
            .py()?,
    };
    py.detach(|| sim::level_turn(va, delta_deg, ap, dt, t_max))
        .py()
}

/// The Aerosonde parameter table: (name, value, source).
#[pyfunction]
fn aerosonde_parameters() -> Vec<(String, f64, String)> {
    sim::aircraft::aerosonde_table()
        .into_iter()
        .map(|(n, v, s)| (n.to_string(), v, s.to_string()))
        .collect()
}

/// Defaults of `EncounterConfig` as JSON.
#[pyfunction]
fn default_encounter_config_json() -> PyResult<String> {
    serde_json::to_string(&EncounterConfig::default())
        .map_err(|e| CoreError::state("config", e.to_string()))
        .py()
}

type SampleTuple = (f64, [f64; 3], [f64; 3], [f64; 3], Option<[f64; 4]>);

fn sample_tuple(s: &Sample) -> SampleTuple {
    (
        s.t,
        s.own_pos,
        s.attitude,
        s.intruder_pos,
        s.ideal.map(|m| [m.x, m.y, m.sx, m.sy]),
    )
}

/// Step-wise encounter simulation (vision in the loop).
#[pyclass(module = "skysentry._core", name = "Simulation")]
pub struct PySimulation {
    inner: Simulation,
    pending: Option<Sample>,
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (config_json))]
    fn new(config_json: String) -> PyResult<Self> {
        let cfg = EncounterConfig::from_json(&config_json).py()?;
        Ok(Self {
            inner: Simulation::new(cfg).py()?,
            pending: None,
        })
    }

    /// Advance to the next camera sample: `(t, own_pos, attitude, intruder_pos, ideal)` with
    /// `ideal = [x, y, sx, sy]` or None; None at the end.
    fn next_sample(&mut self, py: Python<'_>) -> PyResult<Option<SampleTuple>> {
        let inner = &mut self.inner;
        let s = py.detach(|| inner.next_sample()).py()?;
        self.pending = s;
        Ok(s.as_ref().map(sample_tuple))
    }

    /// Supply `[x, y, sx, sy]` (compensated) or None for the pending sample; returns the decision
    /// state string or None when no measurement was given.
    #[pyo3(signature = (measurement=None))]
    fn feed(&mut self, measurement: Option<[f64; 4]>) -> PyResult<Option<String>> {
        let step = self.inner.feed(measurement).py()?;
        Ok(step.map(|d| d.state.as_str().to_string()))
    }

    /// Compensate a raw actual-camera pixel position with the pending sample's attitude.
    #[pyo3(signature = (raw_x, raw_y))]
    fn compensate(&self, raw_x: f64, raw_y: f64) -> PyResult<Option<(f64, f64)>> {
        let Some(s) = self.pending.as_ref() else {
            return Err(CoreError::state("compensate", "no pending sample")).py();
        };
        Ok(self.inner.compensate(s, raw_x, raw_y))
    }

    /// Current time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// End time [s].
    #[getter]
    fn end_time(&self) -> f64 {
        self.inner.end_time()
    }

    /// True once the run has ended.
    #[getter]
    fn finished(&self) -> bool {
        self.inner.finished()
    }

    /// The result so far, as JSON.
    fn result_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner.result())
            .map_err(|e| CoreError::state("result", e.to_string()))
            .py()
    }
}

/// Register the sim classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_encounter_json, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch_json, m)?)?;
    m.add_function(wrap_pyfunction!(straight_lines_json, m)?)?;
    m.add_function(wrap_pyfunction!(level_turn, m)?)?;
    m.add_function(wrap_pyfunction!(aerosonde_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(default_encounter_config_json, m)?)?;
    m.add_class::<PySimulation>()?;
    Ok(())
}
