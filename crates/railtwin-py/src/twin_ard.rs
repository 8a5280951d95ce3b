//! Python face of `surrogate_core::ArdRbfSurrogate`: `ArdTwinKernel`, a fitted ARD-RBF
//! surrogate (the GP with its predictive std, or the LS-SVM-ARD) handed over once, then
//! evaluated in one call per LTD run (`assess` and `assess_into`, as `TwinKernel`'s) or on
//! given inputs (`predict`). The entries whose low-rank std bound is too loose come back
//! flagged, for Python to fill with the exact variance (`ARDPredictor`'s Cholesky factors live
//! there): by the caller after `assess`, by the plan's `exact_std` within `assess_into`.

use std::cell::RefCell;

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use surrogate_core::{ArdOutput, ArdPrediction, ArdRbfSurrogate, ArdStdBasis, ArdWorkspace};

use crate::error::{guard, invalid_input};
use crate::twin::{
    array2, inputs_of, prediction_items, rows2, scaling_of, surrogate_error, transform_of, vec1,
    AssessCall, Geometry, PyAssessPlan, TwinParts,
};

thread_local! {
    /// Scratch buffers of the prediction, reused by every call on this thread.
    static WORKSPACE: RefCell<ArdWorkspace> = RefCell::new(ArdWorkspace::default());
}

/// A fitted ARD-RBF surrogate (GP or LS-SVM-ARD) and the EN 14363 processing settings of the
/// features it was trained on. Immutable.
#[pyclass(name = "ArdTwinKernel", module = "railtwin._core", frozen)]
pub struct PyArdTwinKernel {
    model: ArdRbfSurrogate,
    parts: TwinParts,
}

/// The (n, m) needs-exact mask, or None when no entry needs the exact variance (the common
/// case: the caller tests for None instead of scanning an array).
fn needs_exact_of<'py>(py: Python<'py>, p: &mut ArdPrediction) -> PyResult<Bound<'py, PyAny>> {
    if p.n_needs_exact == 0 {
        return Ok(py.None().into_bound(py));
    }
    let (n, m) = (p.prediction.n, p.prediction.m);
    Ok(array2(py, std::mem::take(&mut p.needs_exact), n, m)?.into_any())
}

#[pymethods]
impl PyArdTwinKernel {
    /// From the fitted arrays of `railtwin.surrogate.MultiOutputSurrogate` (standardised
    /// units), as `TwinKernel` but per output: `length_scale` (m, d), `amplitude` (m,),
    /// `dual_coef` (m, L), `intercept` (m,), `residual_std` (m,); for the GP also `noise`
    /// (m,), `std_basis` (m arrays (L, r_j)), `std_eigenvalues` (m arrays (r_j + 1,)) and
    /// `std_rtol`.
    #[new]
    #[pyo3(signature = (*, transform, raw_min, raw_max, feature_mean, feature_scale, output_mean,
        output_scale, train, length_scale, amplitude, dual_coef, intercept, residual_std,
        cutoff_hz, order, sliding_window_m, grid_step_m, settle_s, percentiles, noise=None,
        std_basis=None, std_eigenvalues=None, std_rtol=1e-3, physics_columns=None,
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
        length_scale: PyReadonlyArray2<'_, f64>,
        amplitude: PyReadonlyArray1<'_, f64>,
        dual_coef: PyReadonlyArray2<'_, f64>,
        intercept: PyReadonlyArray1<'_, f64>,
        residual_std: PyReadonlyArray1<'_, f64>,
        cutoff_hz: f64,
        order: usize,
        sliding_window_m: f64,
        grid_step_m: f64,
        settle_s: f64,
        percentiles: (f64, f64),
        noise: Option<PyReadonlyArray1<'_, f64>>,
        std_basis: Option<Vec<PyReadonlyArray2<'_, f64>>>,
        std_eigenvalues: Option<Vec<PyReadonlyArray1<'_, f64>>>,
        std_rtol: f64,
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
            let (train, l, _) = rows2(&train);
            let (length_scale, m, d) = rows2(&length_scale);
            let (dual_coef, m_dual, l_dual) = rows2(&dual_coef);
            let (amplitude, intercept) = (vec1(&amplitude), vec1(&intercept));
            let residual_std = vec1(&residual_std);
            if m_dual != m
                || l_dual != l
                || amplitude.len() != m
                || intercept.len() != m
                || residual_std.len() != m
            {
                return Err(invalid_input(format!(
                    "per-output arrays must all have {m} rows (dual_coef ({m}, {l}))"
                )));
            }
            let bases: Option<Vec<ArdStdBasis>> =
                match (noise, std_basis, std_eigenvalues) {
                    (None, None, None) => None,
                    (Some(noise), Some(basis), Some(eig)) => {
                        let noise = vec1(&noise);
                        if noise.len() != m || basis.len() != m || eig.len() != m {
                            return Err(invalid_input(format!(
                                "noise, std_basis and std_eigenvalues must all have {m} entries"
                            )));
                        }
                        let mut out = Vec::with_capacity(m);
                        for (j, (b, e)) in basis.iter().zip(&eig).enumerate() {
                            let (values, rows, rank) = rows2(b);
                            if rows != l {
                                return Err(invalid_input(format!(
                                "output {j}: a std basis of {rows} rows for {l} training points"
                            )));
                            }
                            out.push(ArdStdBasis {
                                noise: noise[j],
                                rank,
                                basis: values,
                                eigenvalues: vec1(e),
                            });
                        }
                        Some(out)
                    }
                    _ => return Err(invalid_input(
                        "noise, std_basis and std_eigenvalues go together (the GP) or not at all",
                    )),
                };
            let mut bases = bases.map(Vec::into_iter);
            let outputs: Vec<ArdOutput> = (0..m)
                .map(|j| ArdOutput {
                    length_scale: length_scale[j * d..(j + 1) * d].to_vec(),
                    amplitude: amplitude[j],
                    dual_coef: dual_coef[j * l..(j + 1) * l].to_vec(),
                    intercept: intercept[j],
                    residual_std: residual_std[j],
                    std_basis: bases.as_mut().and_then(Iterator::next),
                })
                .collect();
            let scaling = scaling_of([
                &raw_min,
                &raw_max,
                &feature_mean,
                &feature_scale,
                &output_mean,
                &output_scale,
            ]);
            let model = ArdRbfSurrogate::new(transform, scaling, &train, l, &outputs, std_rtol)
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

    /// Number of training points.
    #[getter]
    fn n_train(&self) -> usize {
        self.model.n_train()
    }

    /// True for the GP (a predictive std), false for the LS-SVM-ARD (its residual std).
    #[getter]
    fn has_std(&self) -> bool {
        self.model.has_std()
    }

    /// (mean (n, m), std (n, m), outside (n, d) bool, distance (n,), needs_exact (n, m) bool
    /// or None) for raw inputs `x` (n, d) in physical units; the std of a needs-exact entry is
    /// the low-rank value, for the caller to replace with the exact one.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let raw = inputs_of(&x, self.model.n_inputs())?;
            let mut r = self.run(py, &raw)?;
            let exact = needs_exact_of(py, &mut r)?;
            let mut items = prediction_items(py, r.prediction)?;
            items.push(exact);
            PyTuple::new(py, items)
        })
    }

    /// The twin's whole verdict on one LTD run in one call, as `TwinKernel.assess`: returns
    /// (features (n_w, 9), mean, std, utilisation, p_exceed, exceeded (n_w, m), in_range
    /// (n_w, 9), distance (n_w,), extrapolated (n_w,), needs_exact (n_w, m) bool or None). The
    /// std and p_exceed of a needs-exact entry are those of the low-rank std (an upper bound
    /// of the exact std), for the caller to replace.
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
            call.run(py, |features| {
                let mut r = self.run(py, features)?;
                let exact = needs_exact_of(py, &mut r)?;
                Ok((r.prediction, Some(exact)))
            })
        })
    }

    /// `assess` with the arguments that a track and a train fix taken from `plan`, returning
    /// the `railtwin.twin.Assessment` itself, as `TwinKernel.assess_into`; where the low-rank
    /// std bound is loose, the plan's `exact_std(assessment, needs_exact)` then puts the exact
    /// std in place (a plan without one is refused there: the bound is not the GP's std).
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
            let plan = plan.get();
            let record = (&time, &position, &coupler_force);
            let (out, exact) = plan.assess(
                py,
                &self.parts,
                self.model.n_inputs(),
                record,
                check,
                |features| {
                    let mut r = self.run(py, features)?;
                    let exact = needs_exact_of(py, &mut r)?;
                    Ok((r.prediction, Some(exact)))
                },
            )?;
            if let Some(exact) = exact.filter(|e| !e.is_none()) {
                let fill = plan.exact_std.as_ref().ok_or_else(|| {
                    invalid_input(
                        "the plan has no exact_std for the entries whose low-rank std bound \
                         is loose",
                    )
                })?;
                fill.bind(py).call1((&out, exact))?;
            }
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
            "ArdTwinKernel({} inputs, {} outputs, {} training points, {})",
            self.model.n_inputs(),
            self.model.n_outputs(),
            self.model.n_train(),
            if self.model.has_std() {
                format!("std bases of total rank {}", self.model.total_rank())
            } else {
                "residual std".to_string()
            }
        )
    }
}

impl PyArdTwinKernel {
    fn run(&self, py: Python<'_>, raw: &[f64]) -> PyResult<ArdPrediction> {
        py.detach(|| WORKSPACE.with(|ws| self.model.predict_in(&mut ws.borrow_mut(), raw)))
            .map_err(surrogate_error)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyArdTwinKernel>()?;
    Ok(())
}
