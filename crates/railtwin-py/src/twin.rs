//! Python face of `surrogate_core`: `TwinKernel`, a fitted LS-SVM / SVR surrogate handed over
//! once, then evaluated in one call per LTD run (`assess`: the feature kernel of `post.rs`, the
//! prediction, the range and distance flags, the EN 14363 utilisation and exceedance
//! probability), or on given inputs (`predict`); `assess_into` makes the twin's `Assessment`
//! itself from an `AssessPlan` (what a track and a train fix).

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use ltd_core::post::FeatureSettings;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};
use surrogate_core::{
    IsoOutput, IsoRbfSurrogate, Limits, Prediction, Scaling, SurrogateError, Transform, Workspace,
};

use crate::error::{guard, invalid_input};

thread_local! {
    /// Scratch buffers of the prediction, reused by every call on this thread.
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::default());
}

pub(crate) fn surrogate_error(e: SurrogateError) -> PyErr {
    match e {
        SurrogateError::InvalidInput(m) => invalid_input(m),
    }
}

pub(crate) fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// A (rows, cols) array as one row-major vector.
pub(crate) fn rows2(a: &PyReadonlyArray2<'_, f64>) -> (Vec<f64>, usize, usize) {
    let v = a.as_array();
    let (r, c) = v.dim();
    (v.iter().copied().collect(), r, c)
}

pub(crate) fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let a = Array2::from_shape_vec((rows, cols), v).map_err(|e| invalid_input(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// A fitted isotropic-RBF surrogate (LS-SVM or SVR) and the EN 14363 processing settings of
/// the features it was trained on (the model's FeatureSpec). Immutable.
#[pyclass(name = "TwinKernel", module = "railtwin._core", frozen)]
pub struct PyTwinKernel {
    model: IsoRbfSurrogate,
    parts: TwinParts,
}

/// What both twin kernels keep beside their model: the processing settings of the features
/// (the window and the curve come with each call) and how long the parts of the last `assess`
/// took.
#[derive(Debug)]
pub(crate) struct TwinParts {
    pub(crate) processing: FeatureSettings,
    pub(crate) timings: CallTimings,
}

impl TwinParts {
    /// From the kernels' constructor arguments of the same names.
    pub(crate) fn new(
        cutoff_hz: f64,
        order: usize,
        sliding_window_m: f64,
        grid_step_m: f64,
        settle_s: f64,
        percentiles: (f64, f64),
    ) -> Self {
        Self {
            processing: FeatureSettings {
                cutoff_hz,
                order,
                sliding_window_m,
                grid_step_m,
                settle_s,
                percentiles: [percentiles.0, percentiles.1],
                ..FeatureSettings::en14363(0.0, 0.0, 0.0, 0.0)
            },
            timings: CallTimings::new(),
        }
    }
}

/// The wall time of the two compiled parts of the last `assess` call (on any thread: the
/// last one to finish), s, as f64 bits: the features and the prediction with its verdict.
/// What `DigitalTwin.last_timings` reports for the native engines.
#[derive(Debug)]
pub(crate) struct CallTimings {
    features_s: AtomicU64,
    predict_s: AtomicU64,
}

impl CallTimings {
    pub(crate) fn record(&self, features: Duration, predict: Duration) {
        let bits = |d: Duration| d.as_secs_f64().to_bits();
        self.features_s.store(bits(features), Ordering::Relaxed);
        self.predict_s.store(bits(predict), Ordering::Relaxed);
    }

    /// (features, prediction and verdict), s; NaN before the first call.
    pub(crate) fn get(&self) -> (f64, f64) {
        let f = |a: &AtomicU64| f64::from_bits(a.load(Ordering::Relaxed));
        (f(&self.features_s), f(&self.predict_s))
    }

    pub(crate) fn new() -> Self {
        let nan = f64::NAN.to_bits();
        Self {
            features_s: AtomicU64::new(nan),
            predict_s: AtomicU64::new(nan),
        }
    }
}

#[pymethods]
impl PyTwinKernel {
    /// From the fitted arrays of `railtwin.surrogate.MultiOutputSurrogate` (standardised units):
    /// `transform` "paper" or "physics" (then `physics_columns` = the raw columns of radius,
    /// superelevation and mean speed); the raw inputs' training range; the feature and output
    /// standardisation; the standardised training features (L, d); per output its width, support
    /// rows, dual coefficients, intercept and residual std; and the feature processing settings.
    #[new]
    #[pyo3(signature = (*, transform, raw_min, raw_max, feature_mean, feature_scale, output_mean,
        output_scale, train, sigma, support, dual_coef, intercept, residual_std, cutoff_hz,
        order, sliding_window_m, grid_step_m, settle_s, percentiles, physics_columns=None,
        gravity_mps2=ltd_core::resistance::G_MPS2,
        contact_point_distance_m=ltd_core::track::CONTACT_POINT_DISTANCE_M))]
    fn new(
        transform: &str,
        raw_min: PyReadonlyArray1<'_, f64>,
        raw_max: PyReadonlyArray1<'_, f64>,
        feature_mean: PyReadonlyArray1<'_, f64>,
        feature_scale: PyReadonlyArray1<'_, f64>,
        output_mean: PyReadonlyArray1<'_, f64>,
        output_scale: PyReadonlyArray1<'_, f64>,
        train: PyReadonlyArray2<'_, f64>,
        sigma: Vec<f64>,
        support: Vec<Vec<usize>>,
        dual_coef: Vec<Vec<f64>>,
        intercept: Vec<f64>,
        residual_std: Vec<f64>,
        cutoff_hz: f64,
        order: usize,
        sliding_window_m: f64,
        grid_step_m: f64,
        settle_s: f64,
        percentiles: (f64, f64),
        physics_columns: Option<(usize, usize, usize)>,
        gravity_mps2: f64,
        contact_point_distance_m: f64,
    ) -> PyResult<Self> {
        guard(|| {
            let transform = transform_of(
                transform,
                physics_columns,
                gravity_mps2,
                contact_point_distance_m,
            )?;
            let m = sigma.len();
            if support.len() != m
                || dual_coef.len() != m
                || intercept.len() != m
                || residual_std.len() != m
            {
                return Err(invalid_input(format!(
                    "per-output arrays must all have {m} entries"
                )));
            }
            let outputs: Vec<IsoOutput> = (0..m)
                .map(|j| IsoOutput {
                    sigma: sigma[j],
                    support: support[j].clone(),
                    dual_coef: dual_coef[j].clone(),
                    intercept: intercept[j],
                    residual_std: residual_std[j],
                })
                .collect();
            let (train, l, _) = rows2(&train);
            let scaling = scaling_of([
                &raw_min,
                &raw_max,
                &feature_mean,
                &feature_scale,
                &output_mean,
                &output_scale,
            ]);
            let model = IsoRbfSurrogate::new(transform, scaling, &train, l, &outputs)
                .map_err(surrogate_error)?;
            Ok(Self {
                model,
                parts: TwinParts::new(
                    cutoff_hz,
                    order,
                    sliding_window_m,
                    grid_step_m,
                    settle_s,
                    percentiles,
                ),
            })
        })
    }

    /// Number of raw inputs per point.
    #[getter]
    fn n_inputs(&self) -> usize {
        self.model.n_inputs()
    }

    /// Number of outputs per point.
    #[getter]
    fn n_outputs(&self) -> usize {
        self.model.n_outputs()
    }

    /// Number of distinct kernel widths (kernel rows per point).
    #[getter]
    fn n_widths(&self) -> usize {
        self.model.n_widths()
    }

    /// (mean (n, m), std (n, m), outside (n, d) bool, distance (n,)) for raw inputs `x` (n, d)
    /// in physical units.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let raw = inputs_of(&x, self.model.n_inputs())?;
            PyTuple::new(py, prediction_items(py, self.run(py, &raw)?)?)
        })
    }

    /// The twin's whole verdict on one LTD run in one call: the 9 surrogate inputs of every
    /// wagon (the 4 curve values `curve_row` of the track, then the feature kernel's 5 over the
    /// window with the model's processing settings), the prediction, and its verdict against
    /// `limits` (m,). Returns (features (n_w, 9), mean, std, utilisation, p_exceed, exceeded
    /// (n_w, m), in_range (n_w, 9), distance (n_w,), extrapolated (n_w,)): the arrays of
    /// `railtwin.twin.Assessment` as they are, so that nothing is left to compute in Python
    /// (right after an LTD run every numpy call there meets cold caches).
    #[pyo3(signature = (time, position, coupler_force, *, window, curve, curve_row, limits,
        distance_threshold, sample_rate_hz=None, check=true))]
    fn assess<'py>(
        &self,
        py: Python<'py>,
        time: PyReadonlyArray1<'py, f64>,
        position: PyReadonlyArray2<'py, f64>,
        coupler_force: PyReadonlyArray2<'py, f64>,
        window: (f64, f64),
        curve: (f64, f64),
        curve_row: [f64; 4],
        limits: PyReadonlyArray1<'py, f64>,
        distance_threshold: f64,
        sample_rate_hz: Option<f64>,
        check: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let geometry = Geometry {
                window,
                curve,
                curve_row,
                distance_threshold,
            };
            let call = AssessCall {
                parts: &self.parts,
                n_inputs: self.model.n_inputs(),
                record: (&time, &position, &coupler_force),
                geometry,
                limits: &limits,
                sample_rate_hz,
                check,
            };
            call.run(py, |features| Ok((self.run(py, features)?, None)))
        })
    }

    /// `assess` with the arguments that a track and a train fix taken from `plan`, returning
    /// the `railtwin.twin.Assessment` itself: the object of the plan's class with the plan's
    /// fields, the 9 arrays of `assess` in their places. Why: right after an LTD run each
    /// Python statement around the call costs microseconds (its code and objects are out of
    /// the caches), some 45 us for the argument look-ups, the tuple's unpacking and the
    /// dataclass's construction; here they are a few C calls.
    #[pyo3(signature = (plan, time, position, coupler_force, check=true))]
    fn assess_into<'py>(
        &self,
        py: Python<'py>,
        plan: &Bound<'py, PyAssessPlan>,
        time: PyReadonlyArray1<'py, f64>,
        position: PyReadonlyArray2<'py, f64>,
        coupler_force: PyReadonlyArray2<'py, f64>,
        check: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let record = (&time, &position, &coupler_force);
            let (out, _) = plan.get().assess(
                py,
                &self.parts,
                self.model.n_inputs(),
                record,
                check,
                |features| Ok((self.run(py, features)?, None)),
            )?;
            Ok(out)
        })
    }

    /// (features, prediction and verdict) wall time of the last `assess`, s (NaN before one).
    #[getter]
    fn last_timings(&self) -> (f64, f64) {
        self.parts.timings.get()
    }

    fn __repr__(&self) -> String {
        format!(
            "TwinKernel({} inputs, {} outputs, {} training points, {} kernel widths)",
            self.model.n_inputs(),
            self.model.n_outputs(),
            self.model.n_train(),
            self.model.n_widths()
        )
    }
}

/// What a track fixes for `assess`: the assessment window of the vehicle centre (start, end),
/// m; the full curve (start, length), m; the curve row (the 4 curve values of every wagon's
/// inputs); and the training distance beyond which a wagon's inputs are extrapolated.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geometry {
    pub(crate) window: (f64, f64),
    pub(crate) curve: (f64, f64),
    pub(crate) curve_row: [f64; 4],
    pub(crate) distance_threshold: f64,
}

/// An LTD record as `assess` takes it: time (n_t,), position (n_t, n_v), coupler_force
/// (n_t, n_v - 1).
pub(crate) type LtdArrays<'a, 'py> = (
    &'a PyReadonlyArray1<'py, f64>,
    &'a PyReadonlyArray2<'py, f64>,
    &'a PyReadonlyArray2<'py, f64>,
);

/// One `assess` call of either twin kernel: what comes from Python (the LTD record, the
/// track's geometry, the limits) and what the kernel holds (its feature settings and timings,
/// the model's input count).
pub(crate) struct AssessCall<'a, 'py> {
    pub(crate) parts: &'a TwinParts,
    pub(crate) n_inputs: usize,
    pub(crate) record: LtdArrays<'a, 'py>,
    pub(crate) geometry: Geometry,
    pub(crate) limits: &'a PyReadonlyArray1<'py, f64>,
    pub(crate) sample_rate_hz: Option<f64>,
    pub(crate) check: bool,
}

impl<'py> AssessCall<'_, 'py> {
    /// The features, `predict` on them (the prediction, and an extra object for the tuple's
    /// end, if any), the verdict against the limits; the two parts timed. Returns the tuple of
    /// `TwinKernel.assess` (with the extra appended).
    pub(crate) fn run(
        &self,
        py: Python<'py>,
        predict: impl FnOnce(&[f64]) -> PyResult<(Prediction, Option<Bound<'py, PyAny>>)>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let (items, extra) = self.arrays(py, predict)?;
        let mut items = Vec::from(items);
        items.extend(extra);
        PyTuple::new(py, items)
    }

    /// [`Self::run`]'s 9 arrays in the tuple's order, and the extra object.
    pub(crate) fn arrays(
        &self,
        py: Python<'py>,
        predict: impl FnOnce(&[f64]) -> PyResult<(Prediction, Option<Bound<'py, PyAny>>)>,
    ) -> PyResult<(AssessArrays<'py>, Option<Bound<'py, PyAny>>)> {
        if self.n_inputs != 9 {
            return Err(invalid_input(format!(
                "the twin's features are 9 inputs, the model takes {}",
                self.n_inputs
            )));
        }
        let start = Instant::now();
        let (features, n) = twin_features(
            py,
            &self.parts.processing,
            self.record,
            &self.geometry,
            self.sample_rate_hz,
            self.check,
        )?;
        let featured = Instant::now();
        let (p, extra) = predict(&features)?;
        let lim = Limits {
            // (a numpy array read as a sequence would make a Python float of each value)
            limit: self.limits.as_array().to_vec(),
            distance_threshold: self.geometry.distance_threshold,
        };
        let v = p.verdict(&lim).map_err(surrogate_error)?;
        self.parts
            .timings
            .record(featured - start, featured.elapsed());
        let m = p.m;
        let items = [
            array2(py, features, n, 9)?.into_any(),
            array2(py, p.mean, n, m)?.into_any(),
            array2(py, p.std, n, m)?.into_any(),
            array2(py, v.utilisation, n, m)?.into_any(),
            array2(py, v.p_exceed, n, m)?.into_any(),
            array2(py, v.exceeded, n, m)?.into_any(),
            array2(py, p.outside.iter().map(|&o| !o).collect(), n, 9)?.into_any(),
            p.distance.into_pyarray(py).into_any(),
            v.extrapolated.into_pyarray(py).into_any(),
        ];
        Ok((items, extra))
    }
}

/// `TwinKernel.assess`'s 9 arrays (features, mean, std, utilisation, p_exceed, exceeded,
/// in_range, distance, extrapolated).
pub(crate) type AssessArrays<'py> = [Bound<'py, PyAny>; 9];

/// The fields of `railtwin.twin.Assessment` that `TwinKernel.assess` returns, in its tuple's
/// order.
const ASSESS_FIELDS: [&str; 9] = [
    "features",
    "prediction",
    "std",
    "utilisation",
    "p_exceed",
    "exceeded",
    "in_range",
    "training_distance",
    "extrapolated",
];

/// What `TwinKernel.assess_into` (and `ArdTwinKernel.assess_into`) takes from the twin for a
/// track and a train: `assess`'s window, curve, curve row, limits (m,) and distance threshold,
/// and the assessment to make: its class `assessment` (a frozen dataclass) and `fields`, a
/// dict of all its fields in their order (the 9 of `assess`'s arrays with any placeholder,
/// `vehicles` of the plan's wagons); for the GP, `exact_std(assessment, needs_exact)`, which
/// puts the exact std (and its exceedance probability) in the assessment's arrays where the
/// low-rank bound is loose (`needs_exact` (n_w, m) bool). Immutable.
#[pyclass(name = "AssessPlan", module = "railtwin._core", frozen)]
pub struct PyAssessPlan {
    geometry: Geometry,
    limits: Py<numpy::PyArray1<f64>>,
    pub(crate) exact_std: Option<Py<PyAny>>,
    cls: Py<PyType>,
    fields: Py<PyDict>,
    /// Rows of the `vehicles` field: the wagons the plan is for.
    wagons: usize,
}

#[pymethods]
impl PyAssessPlan {
    #[new]
    #[pyo3(signature = (*, window, curve, curve_row, limits, distance_threshold, assessment,
        fields, exact_std=None))]
    fn new(
        window: (f64, f64),
        curve: (f64, f64),
        curve_row: [f64; 4],
        limits: Bound<'_, numpy::PyArray1<f64>>,
        distance_threshold: f64,
        assessment: Bound<'_, PyType>,
        fields: Bound<'_, PyDict>,
        exact_std: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        for name in ASSESS_FIELDS.iter().chain(&["vehicles"]) {
            if !fields.contains(name)? {
                return Err(invalid_input(format!("the plan's fields lack {name:?}")));
            }
        }
        let wagons = fields.as_any().get_item("vehicles")?.len()?;
        Ok(Self {
            geometry: Geometry {
                window,
                curve,
                curve_row,
                distance_threshold,
            },
            limits: limits.unbind(),
            exact_std: exact_std.map(Bound::unbind),
            cls: assessment.unbind(),
            fields: fields.unbind(),
            wagons,
        })
    }
}

impl PyAssessPlan {
    /// `assess_into` of either kernel (its feature settings and timings `parts`, its model's
    /// input count and `predict`, as [`AssessCall::arrays`] takes it) on `record` with the
    /// plan's geometry and limits: the plan's assessment, and `predict`'s extra object.
    pub(crate) fn assess<'py>(
        &self,
        py: Python<'py>,
        parts: &TwinParts,
        n_inputs: usize,
        record: LtdArrays<'_, 'py>,
        check: bool,
        predict: impl FnOnce(&[f64]) -> PyResult<(Prediction, Option<Bound<'py, PyAny>>)>,
    ) -> PyResult<(Bound<'py, PyAny>, Option<Bound<'py, PyAny>>)> {
        // read per call, as `assess` reads its argument (the twin's kept limits, which every
        // Assessment of the plan shares, read-only)
        let limits: PyReadonlyArray1<'py, f64> = self.limits.bind(py).readonly();
        let call = AssessCall {
            parts,
            n_inputs,
            record,
            geometry: self.geometry,
            limits: &limits,
            sample_rate_hz: None,
            check,
        };
        let (items, extra) = call.arrays(py, predict)?;
        Ok((self.assessment(py, items)?, extra))
    }

    /// The plan's assessment with `items` (`assess`'s arrays): a new object of its class
    /// (`cls.__new__(cls)`: a frozen dataclass is set up through its instance dict, as
    /// `dataclasses` itself does) whose dict is the plan's fields, the items in their places.
    fn assessment<'py>(
        &self,
        py: Python<'py>,
        items: AssessArrays<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let wagons = items[0].len()?;
        if wagons != self.wagons {
            return Err(invalid_input(format!(
                "the plan is for {} wagons, the run has {wagons}",
                self.wagons
            )));
        }
        let cls = self.cls.bind(py);
        let obj = cls.call_method1(intern!(py, "__new__"), (cls,))?;
        let dict = obj
            .getattr(intern!(py, "__dict__"))?
            .cast_into::<PyDict>()?;
        dict.update(self.fields.bind(py).as_mapping())?;
        for (name, item) in ASSESS_FIELDS.iter().zip(items) {
            dict.set_item(name, item)?;
        }
        Ok(obj)
    }
}

/// The twin's 9 surrogate inputs of every wagon of one LTD run, row-major: the 4 curve
/// values `curve_row`, then the feature kernel's 5 over the window with the model's
/// `processing` settings. Returns (features, wagons).
pub(crate) fn twin_features(
    py: Python<'_>,
    processing: &FeatureSettings,
    (time, position, coupler_force): LtdArrays<'_, '_>,
    geometry: &Geometry,
    sample_rate_hz: Option<f64>,
    check: bool,
) -> PyResult<(Vec<f64>, usize)> {
    let Geometry {
        window,
        curve,
        curve_row,
        ..
    } = *geometry;
    let set = FeatureSettings {
        window_start_m: window.0,
        window_end_m: window.1,
        curve_start_m: curve.0,
        curve_length_m: curve.1,
        ..processing.clone()
    };
    let t = crate::post::slice1(time); // borrowed unless strided
    let rows = crate::post::kernel_rows(
        py,
        &t,
        &position.as_array(),
        &coupler_force.as_array(),
        &set,
        sample_rate_hz,
        check,
    )?;
    let n = rows.len();
    let mut features = Vec::with_capacity(n * 9);
    for r in &rows {
        features.extend_from_slice(&curve_row);
        features.extend_from_slice(r);
    }
    Ok((features, n))
}

/// The raw inputs `x` (n, d) of `predict` as one row-major vector, d checked against the
/// model's `n_inputs`.
pub(crate) fn inputs_of(x: &PyReadonlyArray2<'_, f64>, n_inputs: usize) -> PyResult<Vec<f64>> {
    let (raw, n, d) = rows2(x);
    if d != n_inputs {
        return Err(invalid_input(format!(
            "expected inputs of shape (n, {n_inputs}), got ({n}, {d})"
        )));
    }
    Ok(raw)
}

/// `predict`'s arrays of both twin kernels: mean (n, m), std (n, m), outside (n, d) bool,
/// distance (n,).
pub(crate) fn prediction_items<'py>(
    py: Python<'py>,
    p: Prediction,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let (n, m, d) = (p.n, p.m, p.d_raw);
    Ok(vec![
        array2(py, p.mean, n, m)?.into_any(),
        array2(py, p.std, n, m)?.into_any(),
        array2(py, p.outside, n, d)?.into_any(),
        p.distance.into_pyarray(py).into_any(),
    ])
}

/// The inputs' training range and the standardisation from the constructor arguments of both
/// twin kernels: raw_min, raw_max, feature_mean, feature_scale, output_mean, output_scale.
pub(crate) fn scaling_of(a: [&PyReadonlyArray1<'_, f64>; 6]) -> Scaling {
    let [raw_min, raw_max, feature_mean, feature_scale, output_mean, output_scale] = a.map(vec1);
    Scaling {
        raw_min,
        raw_max,
        feature_mean,
        feature_scale,
        output_mean,
        output_scale,
    }
}

/// The model transform from the constructor arguments of both twin kernels.
pub(crate) fn transform_of(
    transform: &str,
    physics_columns: Option<(usize, usize, usize)>,
    gravity_mps2: f64,
    contact_point_distance_m: f64,
) -> PyResult<Transform> {
    match (transform, physics_columns) {
        ("paper", _) => Ok(Transform::Paper),
        ("physics", Some((radius, superelevation, speed))) => Ok(Transform::Physics {
            radius,
            superelevation,
            speed,
            gravity_mps2,
            contact_point_distance_m,
        }),
        ("physics", None) => Err(invalid_input("the physics transform needs physics_columns")),
        (other, _) => Err(invalid_input(format!(
            "transform must be 'paper' or 'physics', got {other:?}"
        ))),
    }
}

impl PyTwinKernel {
    fn run(&self, py: Python<'_>, raw: &[f64]) -> PyResult<Prediction> {
        py.detach(|| WORKSPACE.with(|ws| self.model.predict_in(&mut ws.borrow_mut(), raw)))
            .map_err(surrogate_error)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTwinKernel>()?;
    m.add_class::<PyAssessPlan>()?;
    Ok(())
}
