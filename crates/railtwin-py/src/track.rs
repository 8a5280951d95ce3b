//! `railtwin.Track`: the shared track description (ltd_core::track) seen from Python.

use std::sync::Arc;

use ltd_core::track::{Section, SingleCurve, Track, DEFAULT_TANGENT_LENGTH_M};

// The signature below spells the default (800 m) as a literal so that Python sees it; this
// check keeps the two equal.
const _: () = assert!(DEFAULT_TANGENT_LENGTH_M == 800.0);
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use pyo3::types::{PyList, PyTuple};
use serde::Deserialize;

use crate::convert::{py_to_value, value_to_py};
use crate::error::{invalid_input, ltd_error};

/// A railway line: curvature, cant and grade along the distance s (m).
///
/// Conventions: x forward, y left, z up. Curvature (1/m) is positive for a left-hand curve, so the
/// paper's right-hand curves have negative curvature; superelevation (cant, m) is the height of the
/// right rail above the left one, with the same sign as the curvature of a banked curve; grade
/// (m/m) is positive uphill.
#[pyclass(name = "Track", module = "railtwin._core", frozen)]
#[derive(Clone)]
pub struct PyTrack {
    pub inner: Arc<Track>,
}

/// Applies `f` to a float or element-wise to anything numpy can turn into a float array.
fn vectorise<'py>(
    py: Python<'py>,
    s: &Bound<'py, PyAny>,
    f: impl Fn(f64) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(x) = s.extract::<f64>() {
        return Ok(f(x).into_pyobject(py)?.into_any());
    }
    let arr = py
        .import("numpy")?
        .call_method1("asarray", (s, "float64"))?;
    let arr: PyReadonlyArrayDyn<f64> = arr.extract()?;
    let out = arr.as_array().mapv(f);
    let out: Bound<'py, PyArrayDyn<f64>> = out.into_pyarray(py);
    Ok(out.into_any())
}

#[pymethods]
impl PyTrack {
    /// The paper's layout (Fig. 3, eq. 9): tangent, entry clothoid of length E / t_r, full curve,
    /// exit clothoid, tangent, constant grade.
    ///
    /// radius: R_c in m; superelevation: E in m (magnitude); twist: t_r in m/m (1 per mille =
    /// 0.001); curve_length: L_fc in m; grade: i_g in m/m (+ uphill); direction: "right" (the
    /// paper's) or "left"; tangent_length: lead-in and lead-out tangents in m (default 800 m, long
    /// enough for the paper's train to reach steady state before the curve).
    #[staticmethod]
    #[pyo3(signature = (radius, superelevation, twist, curve_length, grade=0.0, *, direction="right", tangent_length=800.0))]
    fn single_curve(
        radius: f64,
        superelevation: f64,
        twist: f64,
        curve_length: f64,
        grade: f64,
        direction: &str,
        tangent_length: f64,
    ) -> PyResult<Self> {
        let right_hand = match direction {
            "right" => true,
            "left" => false,
            other => {
                return Err(invalid_input(format!(
                    "direction must be 'right' or 'left', got {other:?}"
                )))
            }
        };
        let t = Track::single_curve(&SingleCurve {
            radius_m: radius,
            superelevation_m: superelevation,
            twist,
            curve_length_m: curve_length,
            grade,
            right_hand,
            tangent_length_m: tangent_length,
        })
        .map_err(ltd_error)?;
        Ok(Self { inner: Arc::new(t) })
    }

    /// A general line from a list of sections (dicts with keys `kind` ("tangent", "clothoid",
    /// "circular"), `length_m`, `curvature_start_per_m`, `curvature_end_per_m`, `cant_start_m`,
    /// `cant_end_m`, `grade`; missing values are 0).
    #[staticmethod]
    fn from_sections(sections: &Bound<'_, PyAny>) -> PyResult<Self> {
        if !(sections.is_instance_of::<PyList>() || sections.is_instance_of::<PyTuple>()) {
            return Err(invalid_input(format!(
                "sections must be a list of dicts, got {}",
                sections.get_type().name()?
            )));
        }
        // one section at a time, so that the message names the bad one
        let secs = sections
            .try_iter()?
            .enumerate()
            .map(|(i, item)| {
                let value = py_to_value(&item?, &format!("sections[{i}]"))?;
                Section::deserialize(value).map_err(|e| {
                    invalid_input(format!(
                        "malformed track section {i}: {}",
                        e.to_string().trim_end().replace('\n', " ")
                    ))
                })
            })
            .collect::<PyResult<Vec<Section>>>()?;
        let t = Track::from_sections(secs).map_err(ltd_error)?;
        Ok(Self { inner: Arc::new(t) })
    }

    /// The sections as a list of dicts (the input of `from_sections`).
    fn sections<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = toml::Value::try_from(self.inner.sections())
            .map_err(|e| invalid_input(e.to_string()))?;
        value_to_py(py, &value)
    }

    /// Start of each section along the track, m.
    fn section_starts<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.inner.section_starts_m().to_vec().into_pyarray(py)
    }

    /// Total length, m.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length_m()
    }

    /// (start, end) of the curved part in m, or None on straight track.
    #[getter]
    fn curved_extent(&self) -> Option<(f64, f64)> {
        self.inner.curved_extent()
    }

    /// Curvature at s, 1/m (signed, + = left-hand curve). Vectorised.
    fn curvature<'py>(
        &self,
        py: Python<'py>,
        s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        vectorise(py, s, |x| t.curvature(x))
    }

    /// Superelevation (cant) at s, m (right rail above left; same sign as curvature). Vectorised.
    fn superelevation<'py>(
        &self,
        py: Python<'py>,
        s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        vectorise(py, s, |x| t.cant(x))
    }

    /// Twist (rate of change of cant) at s, m/m. Vectorised.
    fn twist<'py>(&self, py: Python<'py>, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        vectorise(py, s, |x| t.twist(x))
    }

    /// Grade at s, m/m (+ uphill). Vectorised.
    fn grade<'py>(&self, py: Python<'py>, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        vectorise(py, s, |x| t.grade(x))
    }

    /// Heading of the track tangent at s relative to s = 0, rad (+ = left). Vectorised.
    fn heading<'py>(&self, py: Python<'py>, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        vectorise(py, s, |x| t.heading(x))
    }

    /// Pickling (a process pool, a Dask worker): the track is made again there from its
    /// sections, `Track.from_sections(track.sections())`, which gives the same line.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let make = py.get_type::<PyTrack>().getattr("from_sections")?;
        Ok((make, (self.sections(py)?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Track(length={:.1} m, sections={})",
            self.inner.length_m(),
            self.inner.sections().len()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTrack>()
}
