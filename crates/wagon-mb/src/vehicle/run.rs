//! The run: initial static state, the integrator, status checks and the recorded output.
//!
//! # Integrator
//! [`Integrator::SemiImplicitEuler`] (default): symplectic Euler (velocities from the forces at
//! the start of the step, then positions from the new velocities) with the wheel-rail creep
//! forces treated linearly implicitly: per wheelset, the 3×3 block over lateral velocity, yaw
//! rate and spin is solved as (M − h D) Δv = h F, D the creep damping (Kalker coefficients at the
//! current patch sizes, reduced by the saturation). Why: the creep forces are the stiff part
//! (time constant m V / (2 f22) of a fraction of a millisecond at low speed, the spin even less)
//! and would need steps of tens of microseconds explicitly; with them implicit, the step is set
//! by the Hertz contact frequency (≈ 250 Hz) and the suspension stops, and 0.4 ms is stable and
//! accurate (see the convergence test). Friction elements are elasto-plastic (see `elements`),
//! so they need no iteration. One contact evaluation per wheelset and step.

// Index loops over wheelsets and DOFs read like the equations.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use crate::contact::{WheelRailContact, WheelsetKinematics, LEFT, RIGHT};
use crate::error::{Result, WagonError};
use crate::vehicle::elements::tare_load_compression;
use crate::vehicle::geometry::TrackFrames;
use crate::vehicle::model::{
    bogie_dof, wheelset_dof, CreepBlock, Evaluation, Loads, State, WagonSystem, CB, G_MPS2, N_DOF,
    X,
};
use crate::vehicle::params::WagonParams;
use ltd_core::interrupt::{Interrupt, Poll};
use ltd_core::memory::{check_estimate, max_samples, DEFAULT_MEMORY_BUDGET_BYTES};
use ltd_core::track::{Track, MAX_TRACK_LENGTH_M};
use ltd_core::LtdError;

/// Integrator choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Symplectic Euler with linearly implicit creep (see module docs).
    #[default]
    SemiImplicitEuler,
}

/// A function of the wagon position given by points (s, value), linear in between, constant
/// beyond the ends.
#[derive(Clone, Debug, PartialEq)]
pub struct PiecewiseLinear {
    s_m: Vec<f64>,
    value: Vec<f64>,
}

impl PiecewiseLinear {
    /// Validated: same non-zero length, finite, s non-decreasing.
    pub fn new(name: &str, s_m: Vec<f64>, value: Vec<f64>) -> Result<Self> {
        if s_m.len() != value.len() || s_m.is_empty() {
            return Err(WagonError::InvalidInput(format!(
                "{name}: positions and values must have the same non-zero length (got {} and {})",
                s_m.len(),
                value.len()
            )));
        }
        if s_m.iter().chain(value.iter()).any(|x| !x.is_finite()) {
            return Err(WagonError::InvalidInput(format!(
                "{name}: non-finite value"
            )));
        }
        if s_m.windows(2).any(|w| w[1] < w[0]) {
            return Err(WagonError::InvalidInput(format!(
                "{name}: positions must be non-decreasing"
            )));
        }
        Ok(Self { s_m, value })
    }

    /// A constant.
    pub fn constant(v: f64) -> Self {
        Self {
            s_m: vec![0.0],
            value: vec![v],
        }
    }

    /// Value at `s`.
    pub fn at(&self, s: f64) -> f64 {
        let n = self.s_m.len();
        if s <= self.s_m[0] {
            return self.value[0];
        }
        if s >= self.s_m[n - 1] {
            return self.value[n - 1];
        }
        let i = self.s_m.partition_point(|&x| x <= s).min(n - 1);
        let (s0, s1) = (self.s_m[i - 1], self.s_m[i]);
        let (v0, v1) = (self.value[i - 1], self.value[i]);
        if s1 > s0 {
            v0 + (v1 - v0) * (s - s0) / (s1 - s0)
        } else {
            v1
        }
    }
}

/// Coupler forces given as functions of the wagon position.
#[derive(Clone, Debug)]
pub struct CouplerLoads {
    /// Front coupler force, N (+ tension).
    pub front: PiecewiseLinear,
    /// Rear coupler force, N (+ tension).
    pub rear: PiecewiseLinear,
}

impl Loads for CouplerLoads {
    fn front_n(&self, s_m: f64) -> f64 {
        self.front.at(s_m)
    }
    fn rear_n(&self, s_m: f64) -> f64 {
        self.rear.at(s_m)
    }
}

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Largest time step, s (the step is set so that it divides the output interval).
    pub dt_max_s: f64,
    /// Output rate, Hz (values are means over each output interval, states are samples).
    pub output_rate_hz: f64,
    /// Start position of the wagon centre, m (None: the first position with the whole wagon on
    /// the track).
    pub s_start_m: Option<f64>,
    /// End position, m (None: the last position with the whole wagon on the track).
    pub s_end_m: Option<f64>,
    /// Record from this position on, m (None: from the start).
    pub record_from_m: Option<f64>,
    /// Prescribed speed along the track (s, v); None: free running (or the nominal speed if the
    /// parameters say the speed is prescribed).
    pub speed_profile: Option<PiecewiseLinear>,
    /// A wheel out of contact this long is a wheel lift, s.
    pub lift_time_s: f64,
    /// Couplers along the track tangent at the coupler points (true) or at the wagon centre.
    pub align_couplers_at_ends: bool,
    /// Integrator.
    pub integrator: Integrator,
    /// Lateral offset given to every wheelset at the start, m (0: the static, centred state). A
    /// kick for stability checks on ideal track, which has no irregularity to excite the motion.
    pub initial_wheelset_shift_m: f64,
    /// Largest memory the recorded output may take, bytes (default
    /// `ltd_core::memory::DEFAULT_MEMORY_BUDGET_BYTES`): checked against an estimate before the
    /// run and enforced while recording.
    pub memory_budget_bytes: usize,
    /// Asked every ~0.1 s of wall-clock time; true stops the run with
    /// [`WagonError::Interrupted`] (default: none).
    pub interrupt: Option<Interrupt>,
}

/// Smallest accepted time step, s (a microsecond: 400 times below the default).
pub const MIN_DT_S: f64 = 1e-6;
/// Smallest accepted output rate, Hz (one sample every 100 s).
pub const MIN_OUTPUT_RATE_HZ: f64 = 0.01;

/// Bytes of one output sample of [`WagonRun`]: time, s, speed and 80 force and state columns.
const BYTES_PER_SAMPLE: usize = 8 * (3 + 8 + 8 + 4 + 6 + 2 * 5 + 4 * 5 + 16 + 8);

/// The budget checks of `ltd_core::memory` as wagon errors (same message, no second prefix).
fn budget_error(e: LtdError) -> WagonError {
    match e {
        LtdError::InvalidInput(m) => WagonError::InvalidInput(m),
        other => other.into(),
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            dt_max_s: 4.0e-4,
            output_rate_hz: 200.0,
            s_start_m: None,
            s_end_m: None,
            record_from_m: None,
            speed_profile: None,
            // Estimate: longer than the contact bounce of a wheel at the ~100 Hz P2 resonance.
            lift_time_s: 0.1,
            align_couplers_at_ends: true,
            integrator: Integrator::SemiImplicitEuler,
            initial_wheelset_shift_m: 0.0,
            memory_budget_bytes: DEFAULT_MEMORY_BUDGET_BYTES,
            interrupt: None,
        }
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Status {
    /// Ran to the end.
    #[default]
    Ok,
    /// A flange climbed over the rail (lateral shift beyond the contact tables).
    Derailed,
    /// A wheel stayed out of contact.
    WheelLift,
    /// Non-finite state or forces.
    Diverged,
    /// The bogies cannot turn far enough for the curve.
    CannotPass,
    /// The motion left the validity of the model (small relative angles, contact tables).
    Invalid,
    /// The wagon stopped or the run exceeded its time budget.
    Stopped,
}

impl Status {
    /// The status string of the Python API.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Derailed => "derailed",
            Status::WheelLift => "wheel_lift",
            Status::Diverged => "diverged",
            Status::CannotPass => "cannot_pass",
            Status::Invalid => "invalid",
            Status::Stopped => "stopped",
        }
    }
}

/// Recorded output. Wheel columns in the paper's order: wheelset 1 right, wheelset 1 left,
/// wheelset 2 right, ... (`columns.WHEELS`).
#[derive(Clone, Debug, Default)]
pub struct WagonRun {
    /// Time, s.
    pub time_s: Vec<f64>,
    /// Position of the wagon centre, m.
    pub s_m: Vec<f64>,
    /// Speed, m/s.
    pub speed_mps: Vec<f64>,
    /// Vertical wheel forces Q, N, row-major (n_t × 8).
    pub q_n: Vec<f64>,
    /// Lateral wheel forces Y, N (n_t × 8): force of the wheel on its rail, + towards the field
    /// side of that rail (outwards), so a flanging wheel has Y > 0.
    pub y_n: Vec<f64>,
    /// Sum of the lateral forces of each wheelset on the track, N (n_t × 4), + to the left.
    pub sum_y_n: Vec<f64>,
    /// Static wheel loads, N (8).
    pub static_q_n: [f64; 8],
    /// Carbody states (n_t × 6): y, z, roll front half, roll rear half, pitch, yaw (m, rad),
    /// relative to the track frame at the wagon centre.
    pub carbody: Vec<f64>,
    /// Bogie states (n_t × 2 × 5): y, z, roll, pitch, yaw, relative to their track frames.
    pub bogies: Vec<f64>,
    /// Wheelset states (n_t × 4 × 5): y, z, roll, yaw (m, rad), spin rate (rad/s).
    pub wheelsets: Vec<f64>,
    /// Axle box positions (n_t × 8 × 2): lateral and vertical displacement (m) of each box
    /// (carried by its wheelset), in the paper's wheel order.
    pub axle_boxes: Vec<f64>,
    /// Compression of the primary spring nests (n_t × 8), m, paper wheel order.
    pub primary_compression_m: Vec<f64>,
    /// How the run ended.
    pub status: Status,
    /// Why (empty when ok).
    pub status_reason: String,
    /// Time step used, s.
    pub dt_s: f64,
    /// Steps taken.
    pub steps: usize,
}

/// Column of (wheelset k, wheel LEFT/RIGHT) in the paper's order.
pub fn paper_column(k: usize, wheel: usize) -> usize {
    2 * k + if wheel == RIGHT { 0 } else { 1 }
}

/// The static state on level straight track: every spring carries its share of the weight.
pub fn static_state(sys: &WagonSystem, s_m: f64, v_mps: f64) -> Result<State> {
    let p = &sys.p;
    let r0 = sys.contact.nominal_rolling_radius_m();
    let mut st = State::new(s_m, v_mps, r0);
    let w_half = G_MPS2 * p.carbody.half_mass_kg;
    let w_b = G_MPS2 * p.bogie.mass_kg;
    let per_box = (w_half + w_b) / 4.0;
    let pr = &p.primary;
    let c_box = tare_load_compression(
        per_box,
        pr.tare_stiffness_n_per_m,
        pr.load_stiffness_n_per_m,
        pr.load_spring_clearance_m,
    );
    let wheelset_load = 2.0 * per_box + G_MPS2 * sys.wheelset_mass_kg();
    let z_w = wheelset_height_for_load(sys.contact.as_ref(), wheelset_load, v_mps)?;
    let sc = &p.secondary;
    let c_pre = sc.side_bearer_preload_n / sc.side_bearer_stiffness_n_per_m;
    let d_bowl = ((w_half - 2.0 * sc.side_bearer_stiffness_n_per_m * c_pre)
        / (sc.bowl_vertical_stiffness_n_per_m + 2.0 * sc.side_bearer_stiffness_n_per_m))
        .max(0.0);
    for k in 0..4 {
        st.q[wheelset_dof(k) + 1] = z_w;
    }
    let z_b = z_w - c_box;
    for b in 0..2 {
        st.q[bogie_dof(b) + 1] = z_b;
    }
    st.q[CB + 1] = z_b - d_bowl;
    Ok(st)
}

/// Wheelset vertical position at which the contact carries `load_n` (bisection).
pub(crate) fn wheelset_height_for_load(
    c: &dyn WheelRailContact,
    load_n: f64,
    v: f64,
) -> Result<f64> {
    let r0 = c.nominal_rolling_radius_m();
    let fz = |z: f64| -> Result<f64> {
        let k = WheelsetKinematics {
            z_m: z,
            speed_mps: v,
            spin_radps: v / r0,
            ..Default::default()
        };
        Ok(c.evaluate(&k)?.force_track_n[2])
    };
    let (mut hi, mut lo) = (0.0_f64, -1.0e-4_f64);
    while fz(lo)? < load_n {
        lo *= 2.0;
        if lo < -0.05 {
            return Err(WagonError::Geometry(
                "contact cannot carry the static load".into(),
            ));
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if fz(mid)? < load_n {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Runs the wagon over `track` from its static state at `speed_mps`.
pub fn simulate(
    params: &WagonParams,
    contact: Arc<dyn WheelRailContact>,
    track: &Track,
    speed_mps: f64,
    loads: &CouplerLoads,
    opts: &RunOptions,
) -> Result<WagonRun> {
    params.validate()?;
    if !(speed_mps.is_finite() && speed_mps > 0.0) {
        return Err(WagonError::InvalidInput(format!(
            "speed must be > 0 m/s, got {speed_mps}"
        )));
    }
    // The lower bounds keep the number of steps finite: a 1e-300 s step never ends.
    if !(opts.dt_max_s.is_finite() && (MIN_DT_S..=5e-3).contains(&opts.dt_max_s)) {
        return Err(WagonError::InvalidInput(format!(
            "dt must be in [{MIN_DT_S} s, 5 ms], got {} s",
            opts.dt_max_s
        )));
    }
    if !(opts.output_rate_hz.is_finite() && opts.output_rate_hz >= MIN_OUTPUT_RATE_HZ) {
        return Err(WagonError::InvalidInput(format!(
            "output_rate must be at least {MIN_OUTPUT_RATE_HZ} Hz, got {}",
            opts.output_rate_hz
        )));
    }
    let reach = params
        .carbody
        .half_length_m
        .max(params.bogie.half_pivot_distance_m + params.bogie.half_wheelbase_m);
    let s_start = opts.s_start_m.unwrap_or(reach + 1.0);
    let s_end = opts.s_end_m.unwrap_or(track.length_m() - reach - 1.0);
    if !(s_start.is_finite() && s_end.is_finite()) || s_end <= s_start {
        return Err(WagonError::InvalidInput(format!(
            "s_end ({s_end}) must be after s_start ({s_start})"
        )));
    }
    if s_end - s_start > MAX_TRACK_LENGTH_M {
        return Err(WagonError::InvalidInput(format!(
            "the run from s_start = {s_start} m to s_end = {s_end} m is longer than {MAX_TRACK_LENGTH_M:.0} m (MAX_TRACK_LENGTH_M)"
        )));
    }
    let record_from = opts.record_from_m.unwrap_or(s_start);
    if !record_from.is_finite() || record_from >= s_end {
        return Err(WagonError::InvalidInput(format!(
            "record_from ({record_from} m) must be before s_end ({s_end} m): nothing would be recorded"
        )));
    }
    let frames = TrackFrames::new(track, s_start - reach - 5.0, s_end + reach + 5.0);
    let sys = WagonSystem::new(params.clone(), contact, frames, opts.align_couplers_at_ends);
    let prescribed = opts.speed_profile.clone().or_else(|| {
        if params.longitudinal.free {
            None
        } else {
            Some(PiecewiseLinear::constant(speed_mps))
        }
    });
    let v0 = prescribed
        .as_ref()
        .map(|p| p.at(s_start))
        .unwrap_or(speed_mps);
    if v0.is_nan() || v0 <= 0.0 {
        return Err(WagonError::InvalidInput(
            "the prescribed speed at s_start must be > 0".into(),
        ));
    }
    if !(opts.initial_wheelset_shift_m.is_finite() && opts.initial_wheelset_shift_m.abs() <= 0.006)
    {
        return Err(WagonError::InvalidInput(format!(
            "initial wheelset shift must be within ±6 mm (the flange clearance), got {} m",
            opts.initial_wheelset_shift_m
        )));
    }
    let mut st = static_state(&sys, s_start, v0)?;
    for k in 0..4 {
        st.q[wheelset_dof(k)] += opts.initial_wheelset_shift_m;
    }

    // Output size: the recorded stretch at the starting speed, checked before anything is
    // allocated for it, then enforced while recording (a wagon slower than that runs longer).
    let duration_s = (s_end - record_from.max(s_start)) / v0;
    check_estimate(
        &format!(
            "output_rate = {} Hz over ~{duration_s:.0} s",
            opts.output_rate_hz
        ),
        duration_s * opts.output_rate_hz + 2.0,
        BYTES_PER_SAMPLE,
        opts.memory_budget_bytes,
    )
    .map_err(budget_error)?;
    let n_max = max_samples(BYTES_PER_SAMPLE, opts.memory_budget_bytes);
    let n_sub = (1.0 / (opts.output_rate_hz * opts.dt_max_s))
        .ceil()
        .max(1.0) as usize;
    let dt = 1.0 / (opts.output_rate_hz * n_sub as f64);
    st.dt_s = dt;
    let mut out = WagonRun {
        dt_s: dt,
        ..Default::default()
    };
    let q_static = sys.static_wheel_load_n();
    out.static_q_n = [q_static; 8];
    let max_shift = sys.contact.max_lateral_shift_m();
    let max_yaw = params.secondary.max_bogie_yaw_rad;
    // A time budget: the distance at a fifth of the starting speed, so a stalled wagon ends.
    let t_budget = 5.0 * (s_end - s_start) / v0 + 10.0;
    let mut lift_timer = [[0.0_f64; 2]; 4];
    let stepper = SemiImplicitEuler::new(&sys, dt);

    let mut sums = Sums::default();
    let mut first = true;
    let mut status = (Status::Ok, String::new());
    let mut poll = Poll::new(opts.interrupt.as_ref());
    'run: loop {
        if poll.stop_requested() {
            return Err(WagonError::Interrupted { time_s: st.t_s });
        }
        let s = st.q[X];
        if s >= s_end {
            break;
        }
        if st.t_s > t_budget {
            status = (
                Status::Stopped,
                format!("time budget of {t_budget:.0} s exceeded at s = {s:.1} m"),
            );
            break;
        }
        if let Some(pr) = &prescribed {
            st.v[X] = pr.at(s);
        }
        let fr = sys.body_frames(s);
        sys.track_frame_rates(&mut st, &fr, first);
        first = false;
        // Flange climb first: beyond the contact tables the contact cannot be evaluated.
        for k in 0..4 {
            let y = st.q[wheelset_dof(k)];
            if y.abs() > max_shift {
                status = (
                    Status::Derailed,
                    format!(
                        "flange climb: wheelset {} lateral shift {:.1} mm beyond {:.1} mm at s = {:.1} m",
                        k + 1,
                        y * 1e3,
                        max_shift * 1e3,
                        s
                    ),
                );
                break 'run;
            }
        }
        let ev = match sys.evaluate(&st, loads, &fr) {
            Ok(ev) => ev,
            // The contact leaves its tables when a wheel's rim (y + r0 roll) has climbed past
            // them, even with the axle's own shift inside: that is a derailment too.
            Err(WagonError::Geometry(msg)) => {
                status = (
                    Status::Derailed,
                    format!("flange climb at s = {s:.1} m: {msg}"),
                );
                break;
            }
            Err(e) => {
                status = (Status::Diverged, e.to_string());
                break;
            }
        };
        // Status checks on the state the forces were evaluated at.
        for k in 0..4 {
            for wheel in [LEFT, RIGHT] {
                if ev.contact[k].in_contact[wheel] {
                    lift_timer[k][wheel] = 0.0;
                } else {
                    lift_timer[k][wheel] += dt;
                    if lift_timer[k][wheel] >= opts.lift_time_s {
                        status = (
                            Status::WheelLift,
                            format!(
                                "wheel {}{} out of contact for {:.2} s at s = {:.1} m",
                                k + 1,
                                if wheel == RIGHT { 1 } else { 2 },
                                lift_timer[k][wheel],
                                s
                            ),
                        );
                        break 'run;
                    }
                }
            }
            if st.q[wheelset_dof(k) + 3].abs() > 0.15 {
                status = (
                    Status::Invalid,
                    format!("wheelset {} yaw beyond 0.15 rad at s = {s:.1} m", k + 1),
                );
                break 'run;
            }
        }
        for b in 0..2 {
            if ev.bogie_rotation_rad[b].abs() > max_yaw {
                status = (
                    Status::CannotPass,
                    format!(
                        "bogie {} rotation {:.3} rad beyond {:.3} rad at s = {s:.1} m",
                        b + 1,
                        ev.bogie_rotation_rad[b],
                        max_yaw
                    ),
                );
                break 'run;
            }
        }
        // The carbody is a chord of the curve: measure its lateral motion from the chord.
        let chord = 0.5 * fr[0].curvature_per_m * params.bogie.half_pivot_distance_m.powi(2);
        if (st.q[CB] - chord).abs() > 0.3 || st.q[CB + 2].abs() > 0.3 || st.q[CB + 3].abs() > 0.3 {
            status = (
                Status::Invalid,
                format!("carbody displacement beyond the model's range at s = {s:.1} m"),
            );
            break;
        }
        if s >= record_from {
            sums.add(&ev);
        }

        // ---- step
        if let Err(e) = stepper.step(&mut st, &ev, prescribed.is_none()) {
            status = (Status::Diverged, e.to_string());
            break 'run;
        }
        out.steps += 1;
        if st.q.iter().chain(st.v.iter()).any(|x| !x.is_finite()) {
            status = (
                Status::Diverged,
                format!("non-finite state at t = {:.4} s", st.t_s),
            );
            break;
        }
        if st.v[X] < 0.3 {
            status = (
                Status::Stopped,
                format!("speed fell to {:.2} m/s at s = {:.1} m", st.v[X], st.q[X]),
            );
            break;
        }
        if out.steps.is_multiple_of(n_sub) && st.q[X] >= record_from && sums.n > 0 {
            if out.time_s.len() >= n_max {
                return Err(WagonError::InvalidInput(format!(
                    "the output reached the memory budget of {:.0} MB ({} samples at output_rate = {} Hz) at \
                     s = {:.1} m: lower the output rate or shorten the run (the budget is set by \
                     RAILTWIN_MEMORY_BUDGET_MB)",
                    ltd_core::memory::mb(opts.memory_budget_bytes as f64),
                    out.time_s.len(),
                    opts.output_rate_hz,
                    st.q[X]
                )));
            }
            sums.flush(&mut out, &st, &ev, &sys)?;
        }
    }
    out.status = status.0;
    out.status_reason = status.1;
    Ok(out)
}

/// [`Integrator::SemiImplicitEuler`] (see the module docs) and what it keeps between steps: the
/// step and the system's generalised masses.
pub struct SemiImplicitEuler {
    dt_s: f64,
    mass: [f64; N_DOF],
    inv_mass: [f64; N_DOF],
}

impl SemiImplicitEuler {
    /// The stepper of `sys` with step `dt_s`, s.
    pub fn new(sys: &WagonSystem, dt_s: f64) -> Self {
        Self {
            dt_s,
            mass: *sys.mass(),
            inv_mass: *sys.inv_mass(),
        }
    }

    /// The step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// One step of `st` with the forces `ev` evaluated at it: the friction memory of `ev`,
    /// velocities from the forces (the wheelsets' creep blocks linearly implicit), then positions
    /// from the new velocities, then the time. `free_speed`: the forward speed follows the longitudinal balance (otherwise the
    /// caller prescribes it).
    pub fn step(&self, st: &mut State, ev: &Evaluation, free_speed: bool) -> Result<()> {
        let dt = self.dt_s;
        let (mass, inv_m) = (&self.mass, &self.inv_mass);
        // The friction memory the evaluation computed becomes the state's.
        st.commit_friction(ev);
        // ---- explicit part
        let f = &ev.force;
        for i in 1..N_DOF {
            st.v[i] += dt * f[i] * inv_m[i];
        }
        let dv_speed = if free_speed {
            st.v[X] += dt * ev.ax_mps2;
            dt * ev.ax_mps2
        } else {
            0.0
        };
        // ---- implicit creep correction per wheelset block (vy, vz, roll rate, yaw rate, spin)
        for k in 0..4 {
            let i = wheelset_dof(k);
            let idx = [i, i + 1, i + 2, i + 3, i + 4];
            let mut m = [0.0; 5];
            let mut force = [0.0; 5];
            for r in 0..5 {
                m[r] = mass[idx[r]];
                // Forces at the end of the step also see this step's change of speed.
                force[r] = f[idx[r]] + ev.creep_speed[k][r] * dv_speed;
                // Undo the explicit update of this block.
                st.v[idx[r]] -= dt * f[idx[r]] * inv_m[idx[r]];
            }
            let dv =
                implicit_creep_block(&m, &ev.creep_damping[k], &force, dt).ok_or_else(|| {
                    WagonError::Diverged {
                        time_s: st.t_s,
                        message: "singular creep matrix".into(),
                    }
                })?;
            for r in 0..5 {
                st.v[idx[r]] += dv[r];
            }
        }
        for i in 0..N_DOF {
            st.q[i] += dt * st.v[i];
        }
        st.t_s += dt;
        Ok(())
    }
}

/// One wheelset's block of the linearly implicit step over (vy, vz, roll rate, yaw rate, spin):
/// the velocity change Δv with (M − h D) Δv = h F, M the block's masses, D its creep damping
/// (<= 0), F its forces; None when the matrix is singular. Shared by the wagon stepper and the
/// free-wheelset check.
pub fn implicit_creep_block(
    mass: &[f64; 5],
    damping: &CreepBlock,
    force: &[f64; 5],
    dt_s: f64,
) -> Option<nalgebra::SVector<f64, 5>> {
    let mut a = -dt_s * damping;
    let mut rhs = nalgebra::SVector::<f64, 5>::zeros();
    for r in 0..5 {
        a[(r, r)] += mass[r];
        rhs[r] = dt_s * force[r];
    }
    a.lu().solve(&rhs)
}

/// Means over one output interval.
#[derive(Default)]
struct Sums {
    n: usize,
    q: [f64; 8],
    y: [f64; 8],
    sum_y: [f64; 4],
}

impl Sums {
    fn add(&mut self, ev: &crate::vehicle::model::Evaluation) {
        self.n += 1;
        for k in 0..4 {
            for wheel in [LEFT, RIGHT] {
                let col = paper_column(k, wheel);
                self.q[col] += ev.q_n[k][wheel];
                let outward = if wheel == LEFT { 1.0 } else { -1.0 };
                self.y[col] += outward * ev.y_n[k][wheel];
            }
            self.sum_y[k] += ev.y_n[k][LEFT] + ev.y_n[k][RIGHT];
        }
    }

    fn flush(
        &mut self,
        out: &mut WagonRun,
        st: &State,
        ev: &crate::vehicle::model::Evaluation,
        sys: &WagonSystem,
    ) -> Result<()> {
        // Fallible growth: the number of samples comes from the input (rate and distance).
        if out.time_s.len() == out.time_s.capacity() {
            let k = out.time_s.len().max(256);
            let grow = |e: std::collections::TryReserveError| {
                WagonError::InvalidInput(format!(
                    "cannot allocate the output of the run ({k} more samples): {e}"
                ))
            };
            for v in [&mut out.time_s, &mut out.s_m, &mut out.speed_mps] {
                v.try_reserve(k).map_err(grow)?;
            }
            for (v, cols) in [
                (&mut out.q_n, 8),
                (&mut out.y_n, 8),
                (&mut out.sum_y_n, 4),
                (&mut out.carbody, 6),
                (&mut out.bogies, 10),
                (&mut out.wheelsets, 20),
                (&mut out.axle_boxes, 16),
                (&mut out.primary_compression_m, 8),
            ] {
                v.try_reserve(k * cols).map_err(grow)?;
            }
        }
        let n = self.n as f64;
        out.time_s.push(st.t_s);
        out.s_m.push(st.q[X]);
        out.speed_mps.push(st.v[X]);
        out.q_n.extend(self.q.iter().map(|x| x / n));
        out.y_n.extend(self.y.iter().map(|x| x / n));
        out.sum_y_n.extend(self.sum_y.iter().map(|x| x / n));
        out.carbody.extend_from_slice(&st.q[CB..CB + 6]);
        for b in 0..2 {
            out.bogies
                .extend_from_slice(&st.q[bogie_dof(b)..bogie_dof(b) + 5]);
        }
        let yb = sys.p.axle_box.lateral_half_distance_m;
        let mut boxes = [0.0; 16];
        let mut comp = [0.0; 8];
        for k in 0..4 {
            let i = wheelset_dof(k);
            out.wheelsets.extend_from_slice(&st.q[i..i + 4]);
            out.wheelsets.push(st.v[i + 4]);
            for (wheel, sigma) in [(LEFT, 1.0), (RIGHT, -1.0)] {
                let col = paper_column(k, wheel);
                boxes[2 * col] = st.q[i];
                boxes[2 * col + 1] = st.q[i + 1] + sigma * yb * st.q[i + 2];
                comp[col] = ev.primary_compression_m[2 * k + if wheel == LEFT { 0 } else { 1 }];
            }
        }
        out.axle_boxes.extend_from_slice(&boxes);
        out.primary_compression_m.extend_from_slice(&comp);
        *self = Sums::default();
        Ok(())
    }
}

/// The default wheel-rail contact of the default wagon (`WagonParams::default()`); see
/// [`wagon_contact`].
pub fn default_contact() -> Result<Arc<dyn WheelRailContact>> {
    static PARAMS: std::sync::OnceLock<WagonParams> = std::sync::OnceLock::new();
    let m = wagon_contact(
        PARAMS.get_or_init(WagonParams::default),
        &crate::contact::ContactParams::default(),
    )?;
    Ok(m as Arc<dyn WheelRailContact>)
}

/// The profile contact of a wagon: S1002 on UIC60 1:40 (`crate::contact`) with `contact`'s
/// material, friction and method, its patches spread by the virtual penetration of the wagon's
/// static wheel load ([`crate::contact::geometry`]). Built once per process for each distinct
/// wheel load and contact and shared (a table takes about 0.2 s).
pub fn wagon_contact(
    params: &WagonParams,
    contact: &crate::contact::ContactParams,
) -> Result<Arc<crate::contact::ContactModel>> {
    use crate::contact::{ContactModel, GeometryTable, Profile, WheelsetSetup};
    type Cache = Vec<(([u64; 2], String), Arc<ContactModel>)>;
    static CACHE: std::sync::Mutex<Cache> = std::sync::Mutex::new(Vec::new());
    contact.validate()?;
    // Keyed by what the virtual penetration depends on, so a hit costs no geometry work.
    let key = (
        [
            params.total_mass_kg().to_bits(),
            params.wheelset.contact_virtual_penetration_factor.to_bits(),
        ],
        format!("{contact:?}"),
    );
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, m)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(m.clone());
    }
    let dv = virtual_penetration_m(params, contact)?;
    let setup = WheelsetSetup {
        virtual_penetration_m: dv,
        ..WheelsetSetup::default()
    };
    let geometry = GeometryTable::build(&Profile::s1002(), &Profile::uic60_canted(), &setup)?;
    let m = Arc::new(ContactModel::new(geometry, contact.clone())?);
    cache.push((key, m.clone()));
    Ok(m)
}

/// Virtual penetration of the wagon's profile contact, m: its factor times the Hertz approach of
/// the static wheel load (total weight / 8 wheels) at the centred S1002/UIC60 contact.
pub fn virtual_penetration_m(
    params: &WagonParams,
    contact: &crate::contact::ContactParams,
) -> Result<f64> {
    let factor = params.wheelset.contact_virtual_penetration_factor;
    if factor == 0.0 {
        return Ok(0.0);
    }
    contact.validate()?;
    // the centred patch of the single-point table (cached; no contact model is built)
    let g = crate::contact::model::default_geometry_ref()?;
    let centre = &g.nodes[g.nodes.len() / 2];
    let patch = &centre.patches[crate::contact::LEFT][centre.primary[crate::contact::LEFT]];
    let e_star =
        crate::contact::hertz::combined_modulus_pa(contact.shear_modulus_pa, contact.poisson);
    let unit = crate::contact::hertz::hertz_unit(
        patch.curvature_long_per_m,
        patch.curvature_lat_per_m,
        e_star,
    )?;
    let wheel_load_n = params.total_mass_kg() * super::model::G_MPS2 / 8.0;
    Ok(factor * unit.scaled(wheel_load_n).1)
}
