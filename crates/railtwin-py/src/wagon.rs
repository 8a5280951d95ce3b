//! Python face of the wagon model: `railtwin._core.Wagon` (parameters) and
//! `railtwin._core.simulate_wagon` (a run, GIL released). `railtwin.wagon` wraps both.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use toml::Value;
use wagon_mb::contact::{ContactParams, WheelRailContact};
use wagon_mb::vehicle::{
    simulate, wagon_contact, CouplerLoads, PiecewiseLinear, RunOptions, SimplifiedContact,
    WagonParams, WagonRun, DEFAULT_PARAMETER_FILE,
};

use crate::contact::PyContactModel;
use crate::convert::{py_to_table, value_to_py};
use crate::error::{
    guard, invalid_input, memory_budget_bytes, signal_interrupt, take_signal_error, wagon_error,
};
use crate::track::PyTrack;

/// Parameters of the 16-body Y25 wagon (read-only; build variants with `with_parameters`).
#[pyclass(name = "Wagon", module = "railtwin._core", frozen)]
#[derive(Clone)]
pub struct PyWagon {
    pub inner: Arc<WagonParams>,
}

#[pymethods]
impl PyWagon {
    /// The paper's wagon: 90 t on two Y25 bogies (the documented file `wagon_y25.toml`).
    #[staticmethod]
    fn paper_default() -> PyResult<Self> {
        guard(|| {
            Ok(Self {
                inner: Arc::new(WagonParams::default()),
            })
        })
    }

    /// Reads a TOML parameter file (see `default_parameter_file()` for the documented layout).
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        guard(|| {
            let p = WagonParams::from_file(&path).map_err(wagon_error)?;
            Ok(Self { inner: Arc::new(p) })
        })
    }

    /// Parses TOML parameter text.
    #[staticmethod]
    #[pyo3(signature = (text, name="<string>"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Self> {
        guard(|| {
            let p = WagonParams::from_toml_str(text, name).map_err(wagon_error)?;
            Ok(Self { inner: Arc::new(p) })
        })
    }

    /// The documented default parameter file (TOML text with the sources of every value).
    #[staticmethod]
    fn default_parameter_file() -> &'static str {
        DEFAULT_PARAMETER_FILE
    }

    /// The parameters as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml_string().map_err(wagon_error)
    }

    /// The parameters as a nested dict (sections -> name -> value, SI units), in the order of
    /// the parameter file; built from the in-memory tree, no text in between.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let tree = self.inner.to_table().map_err(wagon_error)?;
            value_to_py(py, &Value::Table(tree))
        })
    }

    /// A copy built from a complete nested dict of parameters (the layout of `parameters()`),
    /// validated in Rust: unknown names, wrong types, NaN, infinities and out-of-range values
    /// are `InvalidInputError`s naming the parameter.
    #[staticmethod]
    fn from_parameters(parameters: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let tree = py_to_table(parameters, "")?;
            let p = WagonParams::from_table(tree).map_err(wagon_error)?;
            Ok(Self { inner: Arc::new(p) })
        })
    }

    /// A validated copy with some values replaced: `overrides` is `{section: {name: value}}`
    /// (any subset); all other values are kept exactly. Applied to the in-memory tree in one
    /// call, with the same validation as `from_parameters`.
    fn with_parameters(&self, overrides: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let tree = py_to_table(overrides, "")?;
            let p = self.inner.with_overrides(tree).map_err(wagon_error)?;
            Ok(Self { inner: Arc::new(p) })
        })
    }

    /// Total mass, kg.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass_kg()
    }

    fn __repr__(&self) -> String {
        format!(
            "Wagon(total_mass={:.0} kg, carbody half mass={:.0} kg)",
            self.inner.total_mass_kg(),
            self.inner.carbody.half_mass_kg
        )
    }
}

fn vec_of(a: Option<PyReadonlyArray1<'_, f64>>) -> Option<Vec<f64>> {
    a.map(|x| x.as_array().to_vec())
}

fn array2<'py>(py: Python<'py>, v: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = v.len().checked_div(cols).unwrap_or(0);
    let a = v.into_pyarray(py);
    Ok(a.reshape([n, cols])?.into_any())
}

fn array3<'py>(py: Python<'py>, v: Vec<f64>, b: usize, c: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = v.len() / (b * c);
    let a = v.into_pyarray(py);
    Ok(a.reshape([n, b, c])?.into_any())
}

/// The record of one wagon run (`railtwin.wagon.WagonResult` documents the fields): numpy
/// arrays made once from the run's vectors, the status and the step counters. Read-only.
#[pyclass(name = "WagonRun", module = "railtwin._core", frozen, get_all)]
pub struct PyWagonRun {
    /// (n_t,) s.
    time: Py<PyAny>,
    /// (n_t,) position of the wagon centre, m.
    s: Py<PyAny>,
    /// (n_t,) forward speed, m/s.
    speed: Py<PyAny>,
    /// (n_t, 8) vertical wheel forces, N.
    #[pyo3(name = "Q")]
    q: Py<PyAny>,
    /// (n_t, 8) lateral wheel forces, N.
    #[pyo3(name = "Y")]
    y: Py<PyAny>,
    /// (n_t, 4) lateral wheelset forces on the track, N.
    #[pyo3(name = "sum_Y")]
    sum_y: Py<PyAny>,
    /// (8,) static wheel loads, N.
    #[pyo3(name = "static_Q")]
    static_q: Py<PyAny>,
    /// (n_t, 6) carbody states.
    carbody: Py<PyAny>,
    /// (n_t, 2, 5) bogie states.
    bogies: Py<PyAny>,
    /// (n_t, 4, 5) wheelset states.
    wheelsets: Py<PyAny>,
    /// (n_t, 8, 2) axle-box displacements, m.
    axle_boxes: Py<PyAny>,
    /// (n_t, 8) primary spring-nest compressions, m.
    primary_compression: Py<PyAny>,
    /// "ok", "derailed", "wheel_lift", "diverged", ...
    status: String,
    /// Why a run ended early ("" when ok).
    status_reason: String,
    /// Largest step used, s.
    dt: f64,
    /// Steps taken.
    steps: usize,
}

/// Runs the wagon (see `railtwin.wagon.simulate`, which validates and documents the arguments).
/// Returns the typed record (`WagonRun`).
#[pyfunction]
#[pyo3(signature = (wagon, track, speed, front_s, front_f, rear_s, rear_f, *, s_start=None, s_end=None,
    record_from=None, output_rate=200.0, dt=4.0e-4, speed_s=None, speed_v=None, contact=None,
    couplers_aligned_at="ends", lift_time=0.1, contact_friction=None, initial_wheelset_shift=0.0))]
#[allow(clippy::too_many_arguments)]
fn simulate_wagon<'py>(
    py: Python<'py>,
    wagon: &PyWagon,
    track: &PyTrack,
    speed: f64,
    front_s: PyReadonlyArray1<'py, f64>,
    front_f: PyReadonlyArray1<'py, f64>,
    rear_s: PyReadonlyArray1<'py, f64>,
    rear_f: PyReadonlyArray1<'py, f64>,
    s_start: Option<f64>,
    s_end: Option<f64>,
    record_from: Option<f64>,
    output_rate: f64,
    dt: f64,
    speed_s: Option<PyReadonlyArray1<'py, f64>>,
    speed_v: Option<PyReadonlyArray1<'py, f64>>,
    contact: Option<&Bound<'py, PyAny>>,
    couplers_aligned_at: &str,
    lift_time: f64,
    contact_friction: Option<f64>,
    initial_wheelset_shift: f64,
) -> PyResult<PyWagonRun> {
    guard(|| {
        let params = wagon.inner.clone();
        let track = track.inner.clone();
        let front = PiecewiseLinear::new(
            "front_force",
            front_s.as_array().to_vec(),
            front_f.as_array().to_vec(),
        )
        .map_err(wagon_error)?;
        let rear = PiecewiseLinear::new(
            "rear_force",
            rear_s.as_array().to_vec(),
            rear_f.as_array().to_vec(),
        )
        .map_err(wagon_error)?;
        let speed_profile = match (vec_of(speed_s), vec_of(speed_v)) {
            (Some(s), Some(v)) => {
                if v.iter().any(|x| x.is_nan() || *x <= 0.0) {
                    return Err(invalid_input("speed history values must be > 0 m/s"));
                }
                Some(PiecewiseLinear::new("speed", s, v).map_err(wagon_error)?)
            }
            (None, None) => None,
            _ => {
                return Err(invalid_input(
                    "give both positions and speeds of the speed history",
                ))
            }
        };
        let align = match couplers_aligned_at {
            "ends" => true,
            "centre" | "center" => false,
            other => {
                return Err(invalid_input(format!(
                    "couplers_aligned_at must be 'ends' or 'centre', got {other:?}"
                )))
            }
        };
        // a ContactModel built in Python is used as it is; a name picks one of the two built in
        // (None: the profile contact)
        let contact = match contact {
            Some(c) => c.clone(),
            None => pyo3::types::PyString::new(py, "profile").into_any(),
        };
        let contact_model: Arc<dyn WheelRailContact> =
            if let Ok(model) = contact.cast::<PyContactModel>() {
                if contact_friction.is_some() {
                    return Err(invalid_input(
                        "contact_friction applies to the built-in profile contact; give the \
                     ContactModel its friction when building it",
                    ));
                }
                model.get().inner.clone()
            } else {
                let Ok(contact) = contact.extract::<String>() else {
                    return Err(invalid_input(format!(
                    "contact must be 'profile', 'simplified' or a railtwin.contact.ContactModel, \
                     got {}",
                    contact.repr()?
                )));
                };
                match (contact.as_str(), contact_friction) {
                    ("profile", mu) => {
                        let cp = ContactParams {
                            friction: mu.unwrap_or(ContactParams::default().friction),
                            ..Default::default()
                        };
                        py.detach(|| wagon_contact(&params, &cp))
                            .map_err(wagon_error)?
                    }
                    ("simplified", Some(_)) => {
                        return Err(invalid_input(
                            "contact_friction applies to the profile contact; set the simplified \
                         model's friction in the parameter file",
                        ))
                    }
                    ("simplified", None) => Arc::new(SimplifiedContact::from_params(&params)),
                    (other, _) => {
                        return Err(invalid_input(format!(
                            "contact must be 'profile' or 'simplified', got {other:?}"
                        )))
                    }
                }
            };
        run_wagon(
            py,
            &params,
            contact_model,
            &track,
            speed,
            front,
            rear,
            speed_profile,
            RunSettings {
                s_start,
                s_end,
                record_from,
                output_rate,
                dt,
                align,
                lift_time,
                initial_wheelset_shift,
            },
        )
    })
}

/// The run options of `simulate_wagon` other than the loads and the contact.
struct RunSettings {
    s_start: Option<f64>,
    s_end: Option<f64>,
    record_from: Option<f64>,
    output_rate: f64,
    dt: f64,
    align: bool,
    lift_time: f64,
    initial_wheelset_shift: f64,
}

/// Runs the wagon with the GIL released and returns the record as a dict of numpy arrays.
#[allow(clippy::too_many_arguments)]
fn run_wagon<'py>(
    py: Python<'py>,
    params: &Arc<WagonParams>,
    contact_model: Arc<dyn WheelRailContact>,
    track: &Arc<ltd_core::track::Track>,
    speed: f64,
    front: PiecewiseLinear,
    rear: PiecewiseLinear,
    speed_profile: Option<PiecewiseLinear>,
    set: RunSettings,
) -> PyResult<PyWagonRun> {
    let RunSettings {
        s_start,
        s_end,
        record_from,
        output_rate,
        dt,
        align,
        lift_time,
        initial_wheelset_shift,
    } = set;
    {
        if !(lift_time.is_finite() && lift_time > 0.0) {
            return Err(invalid_input("lift_time must be > 0 s"));
        }
        let (interrupt, signal) = signal_interrupt();
        let opts = RunOptions {
            dt_max_s: dt,
            output_rate_hz: output_rate,
            s_start_m: s_start,
            s_end_m: s_end,
            record_from_m: record_from,
            speed_profile,
            lift_time_s: lift_time,
            align_couplers_at_ends: align,
            initial_wheelset_shift_m: initial_wheelset_shift,
            memory_budget_bytes: memory_budget_bytes()?,
            interrupt: Some(interrupt),
            ..Default::default()
        };
        let loads = CouplerLoads { front, rear };
        let run: WagonRun =
            match py.detach(|| simulate(params, contact_model, track, speed, &loads, &opts)) {
                Err(wagon_mb::WagonError::Interrupted { .. }) => {
                    return Err(take_signal_error(&signal))
                }
                r => r.map_err(wagon_error)?,
            };
        let sq: Bound<'py, PyArray1<f64>> = run.static_q_n.to_vec().into_pyarray(py);
        Ok(PyWagonRun {
            time: run.time_s.into_pyarray(py).into_any().unbind(),
            s: run.s_m.into_pyarray(py).into_any().unbind(),
            speed: run.speed_mps.into_pyarray(py).into_any().unbind(),
            q: array2(py, run.q_n, 8)?.unbind(),
            y: array2(py, run.y_n, 8)?.unbind(),
            sum_y: array2(py, run.sum_y_n, 4)?.unbind(),
            static_q: sq.into_any().unbind(),
            carbody: array2(py, run.carbody, 6)?.unbind(),
            bogies: array3(py, run.bogies, 2, 5)?.unbind(),
            wheelsets: array3(py, run.wheelsets, 4, 5)?.unbind(),
            axle_boxes: array3(py, run.axle_boxes, 8, 2)?.unbind(),
            primary_compression: array2(py, run.primary_compression_m, 8)?.unbind(),
            status: run.status.as_str().to_string(),
            status_reason: run.status_reason,
            dt: run.dt_s,
            steps: run.steps,
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyWagon>()?;
    m.add_class::<PyWagonRun>()?;
    m.add_function(wrap_pyfunction!(simulate_wagon, m)?)?;
    Ok(())
}
