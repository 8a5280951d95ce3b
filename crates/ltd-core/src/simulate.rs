//! One LTD run: steady initial state, integration, output on a fixed time grid, stop rules.

use crate::brake::{AirBrake, BrakeSchedule};
use crate::consist::Consist;
use crate::controller::ControllerGains;
use crate::dynamics::{SpeedReference, TrainSystem};
use crate::error::{require_non_negative, require_positive, LtdError, Result};
use crate::integrator::{Method, Stats, Stepper, DEFAULT_RKC_DT_S};
use crate::interrupt::{Interrupt, Poll};
use crate::memory::{check_estimate, max_samples, try_reserve, DEFAULT_MEMORY_BUDGET_BYTES};
use crate::track::Track;

/// Options of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Integrator (default RKC, 5 ms).
    pub method: Method,
    /// Output rate, Hz (default 100 Hz).
    pub output_rate_hz: f64,
    /// Stop at this time, s (default: none).
    pub t_end_s: Option<f64>,
    /// Position of the rear buffer plane of the last vehicle at t = 0, m (default 0).
    pub start_rear_m: f64,
    /// Stop once the rear of the train has left the curved part of the track (default true).
    pub stop_after_curve: bool,
    /// How far past the end of the curved part the rear of the train runs before that stop, m
    /// (default [`DEFAULT_AFTER_CURVE_M`]).
    pub after_curve_m: f64,
    /// Controller gains (default: `ControllerGains::for_mass(total mass)`).
    pub gains: Option<ControllerGains>,
    /// Largest memory the recorded output may take, bytes (default
    /// [`DEFAULT_MEMORY_BUDGET_BYTES`]): checked against an estimate before the run and enforced
    /// while recording.
    pub memory_budget_bytes: usize,
    /// Asked every ~0.1 s of wall-clock time; true stops the run with
    /// [`LtdError::Interrupted`] (default: none).
    pub interrupt: Option<Interrupt>,
    /// Brake-valve commands (default: none, the brakes stay released and the run is exactly the
    /// paper's model). While the air brake is applied the speed controller is off.
    pub brake_schedule: Option<BrakeSchedule>,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            method: Method::Rkc {
                dt_s: DEFAULT_RKC_DT_S,
            },
            output_rate_hz: 100.0,
            t_end_s: None,
            start_rear_m: 0.0,
            stop_after_curve: true,
            after_curve_m: DEFAULT_AFTER_CURVE_M,
            gains: None,
            memory_budget_bytes: DEFAULT_MEMORY_BUDGET_BYTES,
            interrupt: None,
            brake_schedule: None,
        }
    }
}

/// Default run-out past the curve, m: the assessment window of the EN 14363 post-processing
/// reaches 50 m past the curve for every vehicle's centre (`railtwin.window`), plus 10 m so that
/// the zero-phase filter has data beyond the window's end.
pub const DEFAULT_AFTER_CURVE_M: f64 = 60.0;

/// Below this locomotive speed the train counts as stalled, m/s (walking pace is ~1.4 m/s).
pub const STALL_SPEED_MPS: f64 = 0.05;

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// `t_end_s` reached.
    TimeEnd,
    /// The rear of the train has passed the end of the curved part.
    PassedCurve,
    /// The front of the train reached the end of the track.
    TrackEnd,
    /// The train came to a stand (the locomotive cannot haul it, e.g. up a steep grade): the run
    /// ends there instead of rolling back or idling for ever.
    Stalled,
    /// The train came to a stand under its air brake.
    Stopped,
}

impl StopReason {
    /// Short name ("t_end", "passed_curve", "track_end", "stalled", "stopped").
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::TimeEnd => "t_end",
            StopReason::PassedCurve => "passed_curve",
            StopReason::TrackEnd => "track_end",
            StopReason::Stalled => "stalled",
            StopReason::Stopped => "stopped",
        }
    }
}

/// Recorded output on the fixed grid `t_k = k / output_rate`. 2-D arrays are row-major
/// `(n_t, n_vehicles)` or `(n_t, n_couplers)`.
#[derive(Clone, Debug)]
pub struct LtdOutput {
    /// Number of vehicles.
    pub n_vehicles: usize,
    /// Time, s (n_t).
    pub time_s: Vec<f64>,
    /// Track position of each vehicle's centre, m.
    pub position_m: Vec<f64>,
    /// Speed of each vehicle, m/s.
    pub speed_mps: Vec<f64>,
    /// Coupler force, N, + tension; coupler i joins vehicle i and i + 1.
    pub coupler_force_n: Vec<f64>,
    /// Coupler deflection, m, + extension (0 = buffers just touching).
    pub coupler_deflection_m: Vec<f64>,
    /// Tractive (+) or braking (-) force of the locomotive, N.
    pub traction_n: Vec<f64>,
    /// Reference position x_set of the controller, m.
    pub reference_position_m: Vec<f64>,
    /// Whether eq. 3 asked for more than the tractive-effort envelope allows (force clipped).
    pub traction_limited: Vec<bool>,
    /// Brake-pipe pressure at each vehicle, Pa gauge (empty without a brake schedule).
    pub brake_pipe_pa: Vec<f64>,
    /// Brake-cylinder pressure of each vehicle, Pa gauge (empty without a brake schedule).
    pub brake_cylinder_pa: Vec<f64>,
    /// Air-brake force on each vehicle, N, + opposing forward motion (empty without a brake
    /// schedule).
    pub brake_force_n: Vec<f64>,
    /// Integrator counters.
    pub stats: Stats,
    /// Why the run ended.
    pub stop_reason: StopReason,
    /// Every recorded position is finite and no vehicle's position ever decreases from one
    /// sample to the next: what `post::check_ltd_record` would verify, found while recording
    /// (the forces are finite by construction, the speeds and deflections are bounded). A
    /// caller that hands the record on unchanged may skip that check.
    pub positions_monotone: bool,
}

impl LtdOutput {
    /// Number of output samples.
    pub fn n_t(&self) -> usize {
        self.time_s.len()
    }

    /// Force of coupler `c` at sample `k`, N.
    pub fn coupler_force(&self, k: usize, c: usize) -> f64 {
        self.coupler_force_n[k * (self.n_vehicles - 1) + c]
    }
}

/// The steady state for speed `v0_mps` with the rear buffer plane at `rear_m`: all vehicles at
/// `v0`, every coupler carrying the resistance (grade + running + curve, eqs. 4-7) of all vehicles
/// behind it at its static (mid-band) deflection, and the controller's reference placed so that
/// eq. 3 demands exactly the total resistance. Returns the state vector.
pub fn steady_state(sys: &TrainSystem, v0_mps: f64, rear_m: f64) -> Vec<f64> {
    let n = sys.n;
    let mut y = vec![0.0; 2 * n + 1];
    let mut defl = vec![0.5 * sys.slack_m; n - 1];
    // Two passes: the resistances depend (weakly) on where the deflections put the vehicles.
    for _ in 0..3 {
        y[n - 1] = rear_m + 0.5 * sys.length_m[n - 1];
        for i in (0..n - 1).rev() {
            y[i] = y[i + 1] + sys.gap_m[i] + defl[i];
        }
        let mut behind = 0.0;
        for i in (0..n - 1).rev() {
            behind += sys.resistance_n(i + 1, y[i + 1], v0_mps);
            defl[i] = sys.coupler.static_deflection(behind, sys.slack_m);
        }
    }
    let total: f64 = (0..n).map(|i| sys.resistance_n(i, y[i], v0_mps)).sum();
    for i in 0..n {
        y[n + i] = v0_mps;
    }
    y[2 * n] = y[0] + total / sys.gains.k_pos_n_per_m;
    y
}

/// `a` is behind `b`, or either is NaN (for the record's certificate: both must fail it).
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn behind_or_nan(a: f64, b: f64) -> bool {
    !(a >= b)
}

/// Cubic Hermite interpolation of the state between `(t0, y0, f0)` and `(t1, y1, f1)`.
fn hermite(
    t0: f64,
    y0: &[f64],
    f0: &[f64],
    t1: f64,
    y1: &[f64],
    f1: &[f64],
    t: f64,
    out: &mut [f64],
) {
    let h = t1 - t0;
    let th = (t - t0) / h;
    let (t2, t3) = (th * th, th * th * th);
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = (t3 - 2.0 * t2 + th) * h;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = (t3 - t2) * h;
    for i in 0..out.len() {
        out[i] = h00 * y0[i] + h10 * f0[i] + h01 * y1[i] + h11 * f1[i];
    }
}

/// Largest speed accepted before a run is declared diverged, m/s.
const MAX_SPEED_MPS: f64 = 150.0;
/// Largest coupler deflection magnitude accepted, m (buffers are solid at -0.21 m).
const MAX_DEFLECTION_M: f64 = 0.5;
/// Largest number of integrator steps of one run.
const MAX_STEPS: u64 = 200_000_000;

/// Runs the consist on the track at reference speed `reference` from the steady state.
pub fn simulate(
    consist: &Consist,
    track: &Track,
    reference: SpeedReference,
    opts: &SimOptions,
) -> Result<LtdOutput> {
    require_positive("output_rate (Hz)", opts.output_rate_hz)?;
    require_non_negative("after_curve (m)", opts.after_curve_m)?;
    require_non_negative("start_rear (m)", opts.start_rear_m)?;
    if let Some(te) = opts.t_end_s {
        require_positive("t_end (s)", te)?;
    }
    consist.validate()?;
    let train_len = consist.length_m();
    if opts.start_rear_m + train_len > track.length_m() {
        return Err(LtdError::TrackTooShort(format!(
            "the train ({train_len:.1} m) starting at {:.1} m does not fit on the track ({:.1} m)",
            opts.start_rear_m,
            track.length_m()
        )));
    }
    let gains = opts
        .gains
        .unwrap_or_else(|| ControllerGains::for_mass(consist.total_mass_kg()));
    let mut sys = TrainSystem::new(consist, track, gains, reference, train_len + 100.0)?;
    let air = match &opts.brake_schedule {
        Some(s) => Some(AirBrake::new(consist, s)?),
        None => None,
    };
    if let Some(a) = &air {
        sys.brake = Some(a.forces());
    }
    opts.method.validate(&sys)?;
    let n = sys.n;
    let nc = n - 1;
    let dim = sys.dim();
    let x_front0 = opts.start_rear_m + train_len - 0.5 * sys.length_m[0];
    let v0 = sys.reference.at(x_front0);
    if v0 <= 0.0 {
        return Err(LtdError::InvalidInput(
            "the reference speed at the start must be > 0".into(),
        ));
    }
    let mut y = steady_state(&sys, v0, opts.start_rear_m);
    let mut f = vec![0.0; dim];
    sys.rhs(&y, &mut f);

    let curve_end = track.curved_extent().map(|(_, e)| e);
    let track_len = track.length_m();
    let dt_out = 1.0 / opts.output_rate_hz;

    // Output size: estimated from the distance to the first stop rule at the starting speed, then
    // enforced while recording (a train slower than its reference runs longer than estimated).
    let brake_cols = if air.is_some() { 3 * n } else { 0 };
    let bytes_per_sample = std::mem::size_of::<f64>() * (1 + 2 * n + 2 * nc + 2 + brake_cols)
        + std::mem::size_of::<bool>();
    let front0 = opts.start_rear_m + train_len;
    let mut distance = track_len - front0;
    if let (true, Some(ce)) = (opts.stop_after_curve, curve_end) {
        distance = distance.min(ce + opts.after_curve_m - opts.start_rear_m);
    }
    let mut duration_s = distance.max(0.0) / v0;
    if let Some(te) = opts.t_end_s {
        duration_s = duration_s.min(te);
    }
    let n_est = duration_s * opts.output_rate_hz + 2.0;
    check_estimate(
        &format!(
            "output_rate = {} Hz over ~{duration_s:.0} s for {n} vehicles",
            opts.output_rate_hz
        ),
        n_est,
        bytes_per_sample,
        opts.memory_budget_bytes,
    )?;
    let n_max = max_samples(bytes_per_sample, opts.memory_budget_bytes);
    let mut out = LtdOutput {
        n_vehicles: n,
        time_s: vec![],
        position_m: vec![],
        speed_mps: vec![],
        coupler_force_n: vec![],
        coupler_deflection_m: vec![],
        traction_n: vec![],
        reference_position_m: vec![],
        traction_limited: vec![],
        brake_pipe_pa: vec![],
        brake_cylinder_pa: vec![],
        brake_force_n: vec![],
        stats: Stats::default(),
        stop_reason: StopReason::TrackEnd,
        positions_monotone: true,
    };
    let reserve = |out: &mut LtdOutput, k: usize| -> Result<()> {
        try_reserve(&mut out.time_s, k, "the output time")?;
        try_reserve(&mut out.position_m, k * n, "the output positions")?;
        try_reserve(&mut out.speed_mps, k * n, "the output speeds")?;
        try_reserve(
            &mut out.coupler_force_n,
            k * nc,
            "the output coupler forces",
        )?;
        try_reserve(
            &mut out.coupler_deflection_m,
            k * nc,
            "the output coupler deflections",
        )?;
        try_reserve(&mut out.traction_n, k, "the output traction")?;
        try_reserve(&mut out.reference_position_m, k, "the output reference")?;
        try_reserve(&mut out.traction_limited, k, "the output traction flags")?;
        if brake_cols > 0 {
            try_reserve(&mut out.brake_pipe_pa, k * n, "the output pipe pressures")?;
            try_reserve(
                &mut out.brake_cylinder_pa,
                k * n,
                "the output cylinder pressures",
            )?;
            try_reserve(&mut out.brake_force_n, k * n, "the output brake forces")?;
        }
        Ok(())
    };
    reserve(&mut out, (n_est as usize).min(n_max))?;
    // `brake`: the pneumatic state at `t` as (pipe, cylinder) pressures, Pa.
    let record = |out: &mut LtdOutput,
                  sys: &TrainSystem,
                  t: f64,
                  ys: &[f64],
                  brake: Option<(&[f64], &[f64])>|
     -> Result<()> {
        let len = out.time_s.len();
        if len >= n_max {
            return Err(LtdError::InvalidInput(format!(
                "the output reached the memory budget of {:.0} MB ({len} samples at output_rate = {} Hz) at \
                 t = {t:.1} s: lower the output rate or shorten the run (the budget is set by \
                 RAILTWIN_MEMORY_BUDGET_MB)",
                crate::memory::mb(opts.memory_budget_bytes as f64),
                opts.output_rate_hz
            )));
        }
        if len == out.time_s.capacity() {
            reserve(out, len.max(64))?;
        }
        out.time_s.push(t);
        // finite and not behind the previous sample;
        // branch-free over the row, so it costs a few instructions per sample
        let row = &ys[..n];
        let prev = if len > 0 {
            &out.position_m[(len - 1) * n..len * n]
        } else {
            row
        };
        let bad = row.iter().zip(prev).fold(false, |acc, (&a, &b)| {
            acc | behind_or_nan(a, b) | !a.is_finite()
        });
        out.positions_monotone &= !bad;
        out.position_m.extend_from_slice(row);
        out.speed_mps.extend_from_slice(&ys[n..2 * n]);
        for i in 0..nc {
            let (d, dd) = sys.coupler_state(ys, i);
            if d.is_nan() || d.abs() >= MAX_DEFLECTION_M {
                return Err(LtdError::Diverged {
                    time_s: t,
                    message: format!(
                        "coupler {i} deflection {d:.3} m is beyond any buffer or hook"
                    ),
                });
            }
            out.coupler_deflection_m.push(d);
            out.coupler_force_n.push(sys.coupler.force(d, dd));
        }
        for (i, &v) in ys[n..2 * n].iter().enumerate() {
            if v.is_nan() || v.abs() >= MAX_SPEED_MPS {
                return Err(LtdError::Diverged {
                    time_s: t,
                    message: format!("vehicle {i} speed {v} m/s"),
                });
            }
        }
        out.traction_n.push(sys.traction_n(ys));
        out.reference_position_m.push(ys[2 * n]);
        out.traction_limited.push(!sys.traction_unsaturated(ys));
        if let (Some(a), Some((pipe, cyl))) = (&air, brake) {
            out.brake_pipe_pa.extend_from_slice(pipe);
            out.brake_cylinder_pa.extend_from_slice(cyl);
            for i in 0..n {
                out.brake_force_n
                    .push(a.brake_force_at(i, cyl[i], ys[n + i]));
            }
        }
        Ok(())
    };
    // Pneumatic state at the step's start and end, and at an output sample.
    let mut b0 = air.as_ref().map(|a| a.initial_state());
    let mut b1 = b0.clone();
    let mut bk = b0.clone();
    record(
        &mut out,
        &sys,
        0.0,
        &y,
        b0.as_ref().map(|b| (&b.pipe_pa[..], &b.cylinder_pa[..])),
    )?;
    let mut k_out: u64 = 1;
    let mut stepper = Stepper::new(opts.method, dim);
    let (mut y0, mut f0) = (y.clone(), f.clone());
    let mut ys = vec![0.0; dim];
    let mut t = 0.0;
    let mut poll = Poll::new(opts.interrupt.as_ref());
    let stop = loop {
        if poll.stop_requested() {
            return Err(LtdError::Interrupted { time_s: t });
        }
        if let Some(te) = opts.t_end_s {
            if t >= te {
                break StopReason::TimeEnd;
            }
        }
        if y[0] + 0.5 * sys.length_m[0] >= track_len {
            break StopReason::TrackEnd;
        }
        if opts.stop_after_curve {
            if let Some(ce) = curve_end {
                if y[n - 1] - 0.5 * sys.length_m[n - 1] >= ce + opts.after_curve_m {
                    break StopReason::PassedCurve;
                }
            }
        }
        // y[n] is the locomotive's speed: a train at a stand has nothing more to show.
        if t > 0.0 && y[n] <= STALL_SPEED_MPS {
            if b0.as_ref().is_some_and(|b| b.braking()) {
                break StopReason::Stopped;
            }
            break StopReason::Stalled;
        }
        if stepper.stats.steps >= MAX_STEPS {
            return Err(LtdError::Diverged {
                time_s: t,
                message: "too many integration steps".into(),
            });
        }
        y0.copy_from_slice(&y);
        f0.copy_from_slice(&f);
        let t0 = t;
        // The brake: pneumatics advanced over the step the stepper will try, block forces held
        // at the mean of its ends; re-advanced if an adaptive step came out shorter.
        let h_try = stepper.next_step_hint();
        if let (Some(a), Some(s0), Some(s1)) = (&air, &b0, &mut b1) {
            s1.copy_from(s0);
            a.advance(s1, t0, t0 + h_try);
            if let Some(bf) = sys.brake.as_mut() {
                a.set_forces(s0, s1, bf);
            }
        }
        stepper.step(&sys, &mut t, &mut y, &mut f)?;
        if let (Some(a), Some(s0), Some(s1)) = (&air, &b0, &mut b1) {
            if t != t0 + h_try {
                s1.copy_from(s0);
                a.advance(s1, t0, t);
            }
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(LtdError::Diverged {
                time_s: t,
                message: "non-finite state".into(),
            });
        }
        loop {
            let tk = k_out as f64 * dt_out;
            if tk > t + 1e-12 || opts.t_end_s.is_some_and(|te| tk > te + 1e-12) {
                break;
            }
            hermite(t0, &y0, &f0, t, &y, &f, tk, &mut ys);
            let brake = match (&air, &b0, &mut bk) {
                (Some(a), Some(s0), Some(sk)) => {
                    // The pneumatic state is advanced exactly to the sample time.
                    sk.copy_from(s0);
                    a.advance(sk, t0, tk);
                    Some((&sk.pipe_pa[..], &sk.cylinder_pa[..]))
                }
                _ => None,
            };
            record(&mut out, &sys, tk, &ys, brake)?;
            k_out += 1;
        }
        if let (Some(s0), Some(s1)) = (&mut b0, &b1) {
            s0.copy_from(s1);
        }
    };
    out.stop_reason = stop;
    out.stats = stepper.stats;
    Ok(out)
}
