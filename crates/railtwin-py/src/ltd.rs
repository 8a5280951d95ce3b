//! Python face of the LTD core: `railtwin.Consist` and `ltd_simulate` (wrapped by
//! `railtwin.ltd.simulate`, which builds the `LtdResult`).

use std::sync::Arc;

use ltd_core::brake::{BlockMaterial, BrakePosition};
use ltd_core::consist::Consist;
use ltd_core::integrator::default_dt_s;
use ltd_core::{
    simulate, BrakeCommand, BrakeEvent, BrakeSchedule, ControllerGains, Method, SimOptions,
    SpeedReference,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::error::{
    guard, invalid_input, ltd_error, memory_budget_bytes, py_error, signal_interrupt,
    take_signal_error, Kind,
};
use crate::track::PyTrack;

/// A train: vehicles front to rear (0 = the leading locomotive, the only powered vehicle), the
/// buffer-and-hook couplers between them and the locomotive's tractive-effort envelope.
#[pyclass(name = "Consist", module = "railtwin._core", frozen)]
#[derive(Clone)]
pub struct PyConsist {
    pub inner: Arc<Consist>,
}

#[pymethods]
impl PyConsist {
    /// The paper's train: a four-axle electric freight locomotive (Siemens ES64F4 / DB class
    /// 189: 87 t, 19.58 m over buffers, 300 kN, 6.4 MW) and 18 four-axle wagons of 90 t (22.5 t
    /// per axle; Eanos-type open wagon, 15.74 m over buffers).
    #[staticmethod]
    fn paper_default() -> PyResult<Self> {
        guard(|| {
            Ok(Self {
                inner: Arc::new(Consist::paper_default()),
            })
        })
    }

    /// A freight train of the class 189 locomotive and `n_wagons` identical wagons of
    /// `wagon_mass` kg and `wagon_length` m over buffers.
    #[staticmethod]
    #[pyo3(signature = (n_wagons=18, wagon_mass=90000.0, wagon_length=15.74))]
    fn freight(n_wagons: i64, wagon_mass: f64, wagon_length: f64) -> PyResult<Self> {
        guard(|| {
            if n_wagons < 1 {
                return Err(invalid_input(format!(
                    "n_wagons must be >= 1, got {n_wagons}"
                )));
            }
            let c =
                Consist::freight(n_wagons as usize, wagon_mass, wagon_length).map_err(ltd_error)?;
            Ok(Self { inner: Arc::new(c) })
        })
    }

    /// Reads a consist TOML file (schema_version = 1; see the docs of `railtwin.ltd`).
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        guard(|| {
            let text = std::fs::read_to_string(&path).map_err(|e| {
                py_error(
                    Kind::Profile,
                    format!("cannot read {}: {e}", path.display()),
                )
            })?;
            let base = path.parent().map(|p| p.to_path_buf()).unwrap_or_default();
            let c =
                Consist::from_toml(&text, &path.display().to_string(), &base).map_err(ltd_error)?;
            Ok(Self { inner: Arc::new(c) })
        })
    }

    /// A copy with other coupler slack (m) and/or eq. 8 threshold v_th (m/s).
    #[pyo3(signature = (*, slack=None, v_th=None))]
    fn with_coupler(&self, slack: Option<f64>, v_th: Option<f64>) -> PyResult<Self> {
        guard(|| {
            let mut c = (*self.inner).clone();
            if let Some(s) = slack {
                c.coupler.slack_m = s;
            }
            if let Some(v) = v_th {
                c.coupler.v_th_mps = v;
            }
            c.validate().map_err(ltd_error)?;
            Ok(Self { inner: Arc::new(c) })
        })
    }

    /// A copy with other air-brake settings on the vehicles `vehicles` (indices; default: all):
    /// `position` "G" or "P", `block` "cast_iron" or "composite", braked weights (kg) in the empty
    /// and loaded positions, the mass (kg) from which the loaded position is used, and `active`
    /// (False isolates the brake: an unbraked vehicle; True restores the default equipment first
    /// where a vehicle had none). Checked at once (e.g. a braked weight above the mass).
    #[pyo3(signature = (*, position=None, block=None, braked_weight_empty=None,
        braked_weight_loaded=None, changeover_mass=None, active=None, vehicles=None))]
    fn with_brakes(
        &self,
        position: Option<&str>,
        block: Option<&str>,
        braked_weight_empty: Option<f64>,
        braked_weight_loaded: Option<f64>,
        changeover_mass: Option<f64>,
        active: Option<bool>,
        vehicles: Option<Vec<i64>>,
    ) -> PyResult<Self> {
        guard(|| {
            let mut c = (*self.inner).clone();
            let n = c.n_vehicles();
            let position = match position {
                None => None,
                Some("G") | Some("g") => Some(BrakePosition::G),
                Some("P") | Some("p") => Some(BrakePosition::P),
                Some(o) => {
                    return Err(invalid_input(format!(
                        "position must be 'G' or 'P', got {o:?}"
                    )))
                }
            };
            let block = match block {
                None => None,
                Some("cast_iron") => Some(BlockMaterial::CastIron),
                Some("composite") => Some(BlockMaterial::Composite),
                Some(o) => {
                    return Err(invalid_input(format!(
                        "block must be 'cast_iron' or 'composite', got {o:?}"
                    )))
                }
            };
            let idx: Vec<usize> = match vehicles {
                None => (0..n).collect(),
                Some(v) => v
                    .into_iter()
                    .map(|i| {
                        if i < 0 || i as usize >= n {
                            Err(invalid_input(format!(
                                "vehicle index {i} is outside 0..{}",
                                n - 1
                            )))
                        } else {
                            Ok(i as usize)
                        }
                    })
                    .collect::<PyResult<_>>()?,
            };
            for i in idx {
                let v = &mut c.vehicles[i];
                if active == Some(false) {
                    v.brake = None;
                    continue;
                }
                if v.brake.is_none() && active == Some(true) {
                    v.brake = Some(match v.kind {
                        ltd_core::VehicleKind::Locomotive => {
                            ltd_core::VehicleBrake::locomotive(v.mass_kg)
                        }
                        ltd_core::VehicleKind::Wagon => {
                            ltd_core::VehicleBrake::freight_wagon(v.mass_kg)
                        }
                    });
                }
                let Some(b) = v.brake.as_mut() else {
                    return Err(invalid_input(format!(
                        "vehicle {i} has no air brake (give active=True to fit the default one)"
                    )));
                };
                if let Some(p) = position {
                    b.position = p;
                }
                if let Some(m) = block {
                    b.block = m;
                }
                if let Some(w) = braked_weight_empty {
                    b.braked_weight_empty_kg = w;
                }
                if let Some(w) = braked_weight_loaded {
                    b.braked_weight_loaded_kg = w;
                }
                if let Some(w) = changeover_mass {
                    b.changeover_mass_kg = w;
                }
            }
            c.validate().map_err(ltd_error)?;
            Ok(Self { inner: Arc::new(c) })
        })
    }

    /// Brake position of each vehicle: "G", "P", or None for an unbraked vehicle.
    #[getter]
    fn brake_positions(&self) -> Vec<Option<&'static str>> {
        self.inner
            .vehicles
            .iter()
            .map(|v| {
                v.brake.as_ref().map(|b| match b.position {
                    BrakePosition::G => "G",
                    BrakePosition::P => "P",
                })
            })
            .collect()
    }

    /// Brake-block material of each vehicle: "cast_iron", "composite", or None.
    #[getter]
    fn brake_blocks(&self) -> Vec<Option<&'static str>> {
        self.inner
            .vehicles
            .iter()
            .map(|v| {
                v.brake.as_ref().map(|b| match b.block {
                    BlockMaterial::CastIron => "cast_iron",
                    BlockMaterial::Composite => "composite",
                })
            })
            .collect()
    }

    /// Braked weight in use of each vehicle (empty or loaded by its mass), kg; 0 if unbraked.
    #[getter]
    fn braked_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .vehicles
            .iter()
            .map(|v| {
                v.brake
                    .as_ref()
                    .map_or(0.0, |b| b.braked_weight_kg(v.mass_kg))
            })
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Brake-pipe pressure in running position, Pa gauge (5 bar by default).
    #[getter]
    fn brake_pipe_running_pressure(&self) -> f64 {
        self.inner.air_brake.running_pressure_pa
    }

    /// Brake percentage of the train, %: 100 x total braked weight / total mass.
    #[getter]
    fn brake_percentage(&self) -> f64 {
        self.inner.brake_percentage()
    }

    /// Vehicle masses, kg (locomotive first).
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .vehicles
            .iter()
            .map(|v| v.mass_kg)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Vehicle lengths over buffers, m.
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .vehicles
            .iter()
            .map(|v| v.length_m)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// "locomotive" or "wagon" for each vehicle.
    #[getter]
    fn kinds(&self) -> Vec<&'static str> {
        self.inner
            .vehicles
            .iter()
            .map(|v| match v.kind {
                ltd_core::VehicleKind::Locomotive => "locomotive",
                ltd_core::VehicleKind::Wagon => "wagon",
            })
            .collect()
    }

    /// Number of vehicles.
    #[getter]
    fn n_vehicles(&self) -> usize {
        self.inner.n_vehicles()
    }

    /// Number of couplers (n_vehicles - 1).
    #[getter]
    fn n_couplers(&self) -> usize {
        self.inner.n_vehicles() - 1
    }

    /// Total mass, kg.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass_kg()
    }

    /// Train length over buffers, m.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length_m()
    }

    /// Coupler slack, m.
    #[getter]
    fn slack(&self) -> f64 {
        self.inner.coupler.slack_m
    }

    /// Eq. 8 threshold, m/s.
    #[getter]
    fn v_th(&self) -> f64 {
        self.inner.coupler.v_th_mps
    }

    /// Loading and unloading force (N, + tension) of one coupling at deflections `d` (m, +
    /// extension): the characteristic of paper Fig. 2b.
    fn coupler_curves<'py>(
        &self,
        py: Python<'py>,
        d: PyReadonlyArray1<'py, f64>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (l, u): (Vec<f64>, Vec<f64>) = d
            .as_array()
            .iter()
            .map(|&x| self.inner.coupler.curves(x))
            .unzip();
        (l.into_pyarray(py), u.into_pyarray(py))
    }

    /// Energy dissipated by one full cycle of a single buffer and of a single hook over their
    /// strokes (area between their LUT curves), J.
    fn element_hysteresis_energy(&self) -> (f64, f64) {
        (
            self.inner.coupler.buffer.hysteresis_energy_j(),
            self.inner.coupler.hook.hysteresis_energy_j(),
        )
    }

    /// Buffer stroke and hook stroke of the LUTs, m.
    fn strokes(&self) -> (f64, f64) {
        (
            self.inner.coupler.buffer.stroke_m(),
            self.inner.coupler.hook.stroke_m(),
        )
    }

    /// Pickling (a process pool, a Dask worker): the consist as the TOML of all its fields
    /// (`Consist._from_state`), not the consist-file schema: every value is kept exactly
    /// (shortest round-trip decimals).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = toml::to_string(&*self.inner)
            .map_err(|e| invalid_input(format!("the consist cannot be written: {e}")))?;
        let make = py.get_type::<PyConsist>().getattr("_from_state")?;
        Ok((make, (state,)))
    }

    /// The consist of `__reduce__`'s state, checked as any consist.
    #[staticmethod]
    fn _from_state(state: &str) -> PyResult<Self> {
        guard(|| {
            let c: Consist = toml::from_str(state)
                .map_err(|e| invalid_input(format!("malformed consist state: {e}")))?;
            c.validate().map_err(ltd_error)?;
            Ok(Self { inner: Arc::new(c) })
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Consist(n_vehicles={}, total_mass={:.0} t, length={:.1} m)",
            self.inner.n_vehicles(),
            self.inner.total_mass_kg() / 1000.0,
            self.inner.length_m()
        )
    }
}

fn to_2d<'py>(
    py: Python<'py>,
    v: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let a = Array2::from_shape_vec((rows, cols), v).map_err(|e| invalid_input(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

// The signature spells the default run-out past the curve as a literal so that Python sees it.
const _: () = assert!(ltd_core::simulate::DEFAULT_AFTER_CURVE_M == 60.0);

/// Runs the LTD (see `railtwin.ltd.simulate`) and returns a dict of numpy arrays and counters.
#[pyfunction]
#[pyo3(signature = (consist, track, speed=None, *, integrator="rkc", dt=None, rtol=None, atol=None,
    h_max=None, output_rate=100.0, t_end=None, start_rear=0.0, stop_after_curve=true, after_curve=60.0,
    speed_profile_s=None, speed_profile_v=None, k_pos=None, k_velo=None, brake_times=None,
    brake_commands=None, brake_drops=None, electric_brake=0.0))]
pub fn ltd_simulate<'py>(
    py: Python<'py>,
    consist: &PyConsist,
    track: &PyTrack,
    speed: Option<f64>,
    integrator: &str,
    dt: Option<f64>,
    rtol: Option<f64>,
    atol: Option<f64>,
    h_max: Option<f64>,
    output_rate: f64,
    t_end: Option<f64>,
    start_rear: f64,
    stop_after_curve: bool,
    after_curve: f64,
    speed_profile_s: Option<Vec<f64>>,
    speed_profile_v: Option<Vec<f64>>,
    k_pos: Option<f64>,
    k_velo: Option<f64>,
    brake_times: Option<Vec<f64>>,
    brake_commands: Option<Vec<String>>,
    brake_drops: Option<Vec<f64>>,
    electric_brake: f64,
) -> PyResult<PyLtdRun> {
    guard(|| {
        let method = match integrator {
            "rkc" => Method::Rkc {
                dt_s: match dt {
                    Some(d) => d,
                    None => default_dt_s(&consist.inner, false).map_err(ltd_error)?,
                },
            },
            "rk4" => Method::Rk4 {
                dt_s: match dt {
                    Some(d) => d,
                    None => default_dt_s(&consist.inner, true).map_err(ltd_error)?,
                },
            },
            "ros2" => Method::Ros2 { dt_s: dt.unwrap_or(ltd_core::integrator::DEFAULT_ROS2_DT_S) },
            "dopri5" => Method::Dopri5 {
                rtol: rtol.unwrap_or(1e-7),
                atol: atol.unwrap_or(1e-8),
                h_max_s: h_max.unwrap_or(0.01),
            },
            "ros2_adaptive" => Method::Ros2Adaptive {
                rtol: rtol.unwrap_or(1e-7),
                atol: atol.unwrap_or(1e-7),
                h_max_s: h_max.unwrap_or(0.05),
            },
            other => {
                return Err(invalid_input(format!(
                    "integrator must be 'rkc', 'rk4', 'ros2', 'ros2_adaptive' or 'dopri5', got {other:?}"
                )))
            }
        };
        let reference = match (speed_profile_s, speed_profile_v, speed) {
            (Some(s), Some(v), _) => SpeedReference::Profile { s_m: s, v_mps: v },
            (None, None, Some(v)) => SpeedReference::Constant(v),
            (None, None, None) => return Err(invalid_input("give a speed or a speed_profile")),
            _ => return Err(invalid_input("speed_profile needs both s and v arrays")),
        };
        let gains = match (k_pos, k_velo) {
            (None, None) => None,
            (p, v) => {
                let d = ControllerGains::for_mass(consist.inner.total_mass_kg());
                Some(ControllerGains {
                    k_pos_n_per_m: p.unwrap_or(d.k_pos_n_per_m),
                    k_velo_n_s_per_m: v.unwrap_or(d.k_velo_n_s_per_m),
                })
            }
        };
        if !(electric_brake.is_finite() && electric_brake >= 0.0) {
            return Err(invalid_input(format!(
                "electric_brake must be finite and >= 0 (N), got {electric_brake}"
            )));
        }
        let brake_schedule = match (brake_times, brake_commands, brake_drops) {
            (None, None, None) if electric_brake > 0.0 => {
                return Err(invalid_input(
                    "electric_brake acts while the air brake is applied: give a brake_schedule",
                ))
            }
            (None, None, None) => None,
            (Some(t), Some(c), Some(d)) => {
                if t.len() != c.len() || t.len() != d.len() {
                    return Err(invalid_input(
                        "brake_times, brake_commands and brake_drops must be equally long",
                    ));
                }
                let mut events = Vec::with_capacity(t.len());
                for ((time_s, cmd), drop) in t.into_iter().zip(c).zip(d) {
                    let command = match cmd.as_str() {
                        "emergency" => BrakeCommand::Emergency,
                        "release" => BrakeCommand::Release,
                        "service" => BrakeCommand::Service { pipe_drop_pa: drop },
                        o => {
                            return Err(invalid_input(format!(
                                "a brake command must be 'emergency', 'release' or ('service',                                  bar), got {o:?}"
                            )))
                        }
                    };
                    events.push(BrakeEvent { time_s, command });
                }
                Some(BrakeSchedule {
                    events,
                    electric_brake_n: electric_brake,
                })
            }
            _ => {
                return Err(invalid_input(
                    "brake_times, brake_commands and brake_drops go together",
                ))
            }
        };
        let has_brakes = brake_schedule.is_some();
        let (interrupt, signal) = signal_interrupt();
        let opts = SimOptions {
            method,
            output_rate_hz: output_rate,
            t_end_s: t_end,
            start_rear_m: start_rear,
            stop_after_curve,
            after_curve_m: after_curve,
            gains,
            memory_budget_bytes: memory_budget_bytes()?,
            interrupt: Some(interrupt),
            brake_schedule,
        };
        let c = consist.inner.clone();
        let t = track.inner.clone();
        let gains_used = gains.unwrap_or_else(|| ControllerGains::for_mass(c.total_mass_kg()));
        let (res, wall) = py.detach(move || {
            let start = std::time::Instant::now();
            let r = simulate(&c, &t, reference, &opts);
            (r, start.elapsed().as_secs_f64())
        });
        let out = match res {
            Err(ltd_core::LtdError::Interrupted { .. }) => return Err(take_signal_error(&signal)),
            r => r.map_err(ltd_error)?,
        };
        let n = out.n_vehicles;
        let nt = out.n_t();
        let (brake_pipe_pressure, brake_cylinder_pressure, brake_force) = if has_brakes {
            (
                Some(to_2d(py, out.brake_pipe_pa, nt, n)?.unbind()),
                Some(to_2d(py, out.brake_cylinder_pa, nt, n)?.unbind()),
                Some(to_2d(py, out.brake_force_n, nt, n)?.unbind()),
            )
        } else {
            (None, None, None)
        };
        Ok(PyLtdRun {
            time: out.time_s.into_pyarray(py).into_any().unbind(),
            position: to_2d(py, out.position_m, nt, n)?.unbind(),
            speed: to_2d(py, out.speed_mps, nt, n)?.unbind(),
            coupler_force: to_2d(py, out.coupler_force_n, nt, n - 1)?.unbind(),
            coupler_deflection: to_2d(py, out.coupler_deflection_m, nt, n - 1)?.unbind(),
            traction_force: out.traction_n.into_pyarray(py).into_any().unbind(),
            reference_position: out
                .reference_position_m
                .into_pyarray(py)
                .into_any()
                .unbind(),
            traction_limited: out.traction_limited.into_pyarray(py).into_any().unbind(),
            brake_pipe_pressure,
            brake_cylinder_pressure,
            brake_force,
            stop_reason: out.stop_reason.as_str().to_string(),
            positions_monotone: out.positions_monotone,
            n_steps: out.stats.steps,
            n_rejected: out.stats.rejected,
            n_rhs_evals: out.stats.rhs_evals,
            wall_time: wall,
            k_pos: gains_used.k_pos_n_per_m,
            k_velo: gains_used.k_velo_n_s_per_m,
        })
    })
}

/// The record of one LTD run (`railtwin.ltd.LtdResult` documents the fields): numpy arrays made
/// once from the run's vectors, the stop reason, the step counters and the controller gains.
/// Read-only.
#[pyclass(name = "LtdRun", module = "railtwin._core", frozen, get_all)]
pub struct PyLtdRun {
    /// (n_t,) s.
    time: Py<PyAny>,
    /// (n_t, n_vehicles) position of each vehicle's centre along the track, m.
    position: Py<PyAny>,
    /// (n_t, n_vehicles) speed, m/s.
    speed: Py<PyAny>,
    /// (n_t, n_vehicles - 1) coupler forces, N (+ tension).
    coupler_force: Py<PyAny>,
    /// (n_t, n_vehicles - 1) coupler deflections, m.
    coupler_deflection: Py<PyAny>,
    /// (n_t,) locomotive traction (or electric braking) force, N.
    traction_force: Py<PyAny>,
    /// (n_t,) position of the controller's reference point, m.
    reference_position: Py<PyAny>,
    /// (n_t,) whether the locomotive's envelope clipped the controller's demand.
    traction_limited: Py<PyAny>,
    /// (n_t, n_vehicles) brake-pipe pressure, Pa (None without a brake schedule).
    brake_pipe_pressure: Option<Py<PyAny>>,
    /// (n_t, n_vehicles) brake-cylinder pressure, Pa (None without a brake schedule).
    brake_cylinder_pressure: Option<Py<PyAny>>,
    /// (n_t, n_vehicles) air-brake force, N (None without a brake schedule).
    brake_force: Option<Py<PyAny>>,
    /// Why the run ended ("end_of_track", "after_curve", "stalled", "stopped", ...).
    stop_reason: String,
    /// Every recorded position finite and no vehicle moving back (checked while recording).
    positions_monotone: bool,
    /// Accepted steps.
    n_steps: u64,
    /// Rejected steps (adaptive integrators).
    n_rejected: u64,
    /// Right-hand-side evaluations.
    n_rhs_evals: u64,
    /// Wall time of the run, s.
    wall_time: f64,
    /// Position gain of the speed controller used, N/m.
    k_pos: f64,
    /// Velocity gain of the speed controller used, N s/m.
    k_velo: f64,
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConsist>()?;
    m.add_class::<PyLtdRun>()?;
    m.add_function(wrap_pyfunction!(ltd_simulate, m)?)?;
    Ok(())
}
