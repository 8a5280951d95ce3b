//! Python face of `ltd_core::post`, the EN 14363 feature kernel: `post_wagon_features` (used by
//! `railtwin.features.features_all`) and the pieces it is built of (`post_butter_sos`,
//! `post_lowpass`, `post_percentiles`), exposed so the tests can hold each against scipy/numpy.

use std::borrow::Cow;
use std::cell::RefCell;

use ltd_core::post::{self, FeatureSettings, FeatureWorkspace, Layout, PostError, Record};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error::{guard, invalid_input};

thread_local! {
    /// Buffers of the feature kernel, reused by every call on this thread.
    static WORKSPACE: RefCell<FeatureWorkspace> = RefCell::new(FeatureWorkspace::default());
}

fn post_error(e: PostError) -> PyErr {
    match e {
        PostError::InvalidInput(m) => invalid_input(m),
    }
}

/// The values of a 2-D array in one slice with their layout: C or Fortran order without a copy,
/// anything else (a strided view) copied to C order.
fn flat<'a>(a: &'a ArrayView2<'a, f64>) -> (Cow<'a, [f64]>, Layout) {
    if let Some(s) = a.as_slice() {
        (Cow::Borrowed(s), Layout::RowMajor)
    } else if let (true, Some(s)) = (a.t().is_standard_layout(), a.as_slice_memory_order()) {
        (Cow::Borrowed(s), Layout::ColMajor)
    } else {
        (Cow::Owned(a.iter().copied().collect()), Layout::RowMajor)
    }
}

pub(crate) fn slice1<'a>(a: &'a PyReadonlyArray1<'_, f64>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// The kernel's rows for an LTD record, with the GIL released: shapes and `settle_s` checked,
/// the record checked unless `check` is false, the sample rate found unless given, then
/// `ltd_core::post::wagon_features_in` with this thread's buffers. Shared by
/// `post_wagon_features` and the twin's one-call assessment (`twin.rs`).
pub(crate) fn kernel_rows(
    py: Python<'_>,
    t: &[f64],
    pv: &ArrayView2<'_, f64>,
    fv: &ArrayView2<'_, f64>,
    set: &FeatureSettings,
    sample_rate_hz: Option<f64>,
    check: bool,
) -> PyResult<Vec<[f64; 5]>> {
    let ((n_t, n_v), (f_t, f_c)) = (pv.dim(), fv.dim());
    if t.len() != n_t || f_t != n_t || n_v < 2 || f_c + 1 != n_v {
        return Err(invalid_input(format!(
            "LTD result: time ({n_t},), position ({n_t}, n_v) with n_v >= 2 and coupler_force \
             ({n_t}, n_v - 1) expected, got ({},), ({n_t}, {n_v}) and ({f_t}, {f_c})",
            t.len()
        )));
    }
    if !(set.settle_s.is_finite() && set.settle_s >= 0.0) {
        return Err(invalid_input(format!(
            "settle_s must be >= 0, got {}",
            set.settle_s
        )));
    }
    let (pd, pl) = flat(pv);
    let (fd, fl) = flat(fv);
    py.detach(|| -> Result<Vec<[f64; 5]>, PostError> {
        let p = Record::new(&pd, n_t, n_v, pl)?;
        let f = Record::new(&fd, n_t, n_v - 1, fl)?;
        if check {
            post::check_ltd_record(t, &p, &f)?;
        }
        let fs = match sample_rate_hz {
            Some(fs) => fs,
            None => post::sample_rate_hz(t)?,
        };
        WORKSPACE.with(|ws| post::wagon_features_in(&mut ws.borrow_mut(), t, &p, &f, fs, set))
    })
    .map_err(post_error)
}

/// The five LTD-side features of every wagon (rows: vehicles 1..n_v; columns
/// `ltd_core::post::WAGON_FEATURES`). Checks the record (finite, monotonic positions,
/// uniform time) unless `check=False`; `sample_rate_hz` defaults to 1 / median time step.
#[pyfunction]
#[pyo3(signature = (time, position, coupler_force, *, window_start, window_end, curve_start,
    curve_length, cutoff_hz, order, sliding_window_m, grid_step_m, settle_s, percentiles,
    sample_rate_hz=None, check=true))]
#[allow(clippy::too_many_arguments)]
pub fn post_wagon_features<'py>(
    py: Python<'py>,
    time: PyReadonlyArray1<'py, f64>,
    position: PyReadonlyArray2<'py, f64>,
    coupler_force: PyReadonlyArray2<'py, f64>,
    window_start: f64,
    window_end: f64,
    curve_start: f64,
    curve_length: f64,
    cutoff_hz: f64,
    order: usize,
    sliding_window_m: f64,
    grid_step_m: f64,
    settle_s: f64,
    percentiles: (f64, f64),
    sample_rate_hz: Option<f64>,
    check: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let t = slice1(&time);
        let pv = position.as_array();
        let fv = coupler_force.as_array();
        let set = FeatureSettings {
            window_start_m: window_start,
            window_end_m: window_end,
            curve_start_m: curve_start,
            curve_length_m: curve_length,
            cutoff_hz,
            order,
            sliding_window_m,
            grid_step_m,
            settle_s,
            percentiles: [percentiles.0, percentiles.1],
        };
        let rows = kernel_rows(py, &t, &pv, &fv, &set, sample_rate_hz, check)?;
        let n_w = rows.len();
        let a = Array2::from_shape_vec((n_w, 5), rows.into_iter().flatten().collect())
            .map_err(|e| invalid_input(e.to_string()))?;
        Ok(a.into_pyarray(py))
    })
}

/// The project's EN 14363 processing settings of the kernel (`FeatureSettings::en14363`):
/// `cutoff_hz`, `order`, `sliding_window_m`, `grid_step_m`, `settle_s`, `percentiles`; the tests
/// hold `railtwin.en14363`'s constants equal to them.
#[pyfunction]
pub fn post_en14363_settings(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let s = FeatureSettings::en14363(0.0, 0.0, 0.0, 0.0);
    let d = PyDict::new(py);
    d.set_item("cutoff_hz", s.cutoff_hz)?;
    d.set_item("order", s.order)?;
    d.set_item("sliding_window_m", s.sliding_window_m)?;
    d.set_item("grid_step_m", s.grid_step_m)?;
    d.set_item("settle_s", s.settle_s)?;
    d.set_item("percentiles", (s.percentiles[0], s.percentiles[1]))?;
    Ok(d)
}

/// Second-order sections (n_sections, 6) of the Butterworth low-pass (scipy's `butter` design).
#[pyfunction]
pub fn post_butter_sos<'py>(
    py: Python<'py>,
    order: usize,
    cutoff_hz: f64,
    fs_hz: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let sos = post::butter_lowpass_sos(order, cutoff_hz, fs_hz).map_err(post_error)?;
        let n = sos.len();
        let a = Array2::from_shape_vec((n, 6), sos.into_iter().flatten().collect())
            .map_err(|e| invalid_input(e.to_string()))?;
        Ok(a.into_pyarray(py))
    })
}

/// Zero-phase Butterworth low-pass of each column of `x` (n, k) (scipy's `sosfiltfilt` of the
/// `butter` design).
#[pyfunction]
#[pyo3(signature = (x, fs_hz, cutoff_hz, order))]
pub fn post_lowpass<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    fs_hz: f64,
    cutoff_hz: f64,
    order: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let v = x.as_array();
        let (n, k) = v.dim();
        let cols: Vec<Vec<f64>> = (0..k).map(|j| v.column(j).to_vec()).collect();
        let out = py
            .detach(|| -> Result<Vec<f64>, PostError> {
                let mut f =
                    post::ZeroPhaseFilter::new(post::butter_lowpass_sos(order, cutoff_hz, fs_hz)?);
                let mut out = vec![0.0; n * k];
                let mut y = vec![0.0; n];
                for (j, c) in cols.iter().enumerate() {
                    f.filter(c, &mut y)?;
                    for (i, v) in y.iter().enumerate() {
                        out[i * k + j] = *v;
                    }
                }
                Ok(out)
            })
            .map_err(post_error)?;
        let a = Array2::from_shape_vec((n, k), out).map_err(|e| invalid_input(e.to_string()))?;
        Ok(a.into_pyarray(py))
    })
}

/// Percentiles `q` (%, ascending) of `x` (n,) by numpy's default linear interpolation.
#[pyfunction]
pub fn post_percentiles<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    q: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let mut v = x.as_array().to_vec();
        if v.is_empty() {
            return Err(invalid_input("cannot take a percentile of an empty signal"));
        }
        if v.iter().any(|a| !a.is_finite()) {
            return Err(invalid_input(
                "processed signal contains NaN or infinite value(s)",
            ));
        }
        if q.iter().any(|p| !(0.0..=100.0).contains(p)) || q.windows(2).any(|w| w[1] < w[0]) {
            return Err(invalid_input(format!(
                "percentiles must be ascending in [0, 100], got {q:?}"
            )));
        }
        let mut out = vec![0.0; q.len()];
        post::percentiles_linear(&mut v, &q, &mut out);
        Ok(out.into_pyarray(py))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(post_wagon_features, m)?)?;
    m.add_function(wrap_pyfunction!(post_en14363_settings, m)?)?;
    m.add_function(wrap_pyfunction!(post_butter_sos, m)?)?;
    m.add_function(wrap_pyfunction!(post_lowpass, m)?)?;
    m.add_function(wrap_pyfunction!(post_percentiles, m)?)?;
    Ok(())
}
