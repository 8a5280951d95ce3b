//! Speed of the EN 14363 feature kernel (`ltd_core::post`) on a real LTD record: the paper's
//! train (19 vehicles) through a single curve (R = 600 m, E = 0.10 m, twist 0.001, 200 m
//! curve, grade 0.005, 800 m tangents) at 20 m/s with the default options (output at 100 Hz).
//!
//! Benches `wagon_features_in` with a warm workspace, `check_ltd_record` and `sample_rate_hz`,
//! each on the dispatched path (AVX2 where the CPU has it) and on the generic one (as with
//! `RAILTWIN_NO_SIMD=1`), and prints beside them the LTD run the kernel follows (the twin's
//! add-on must stay below 2 % of it), so the ratios are read off one run:
//! `CARGO_BUILD_JOBS=1 cargo bench -p ltd-core --bench post`.

use criterion::{criterion_group, criterion_main, Criterion};
use ltd_core::post::{
    check_ltd_record, sample_rate_hz, simd_level, wagon_features_in, with_simd_level,
    FeatureSettings, FeatureWorkspace, Layout, Record, SimdLevel,
};
use ltd_core::{simulate, Consist, SimOptions, SingleCurve, SpeedReference, Track};

/// Best wall time of `reps` calls, s (the minimum: the figure least disturbed by the other
/// jobs of a shared machine).
fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let start = std::time::Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Best time of `f` on the dispatched and on the generic path, interleaved in rounds (so a
/// busy spell of the machine hits both alike), s.
fn both(mut f: impl FnMut()) -> (f64, f64) {
    let (mut fast, mut generic) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        fast = fast.min(best(400, &mut f));
        generic = generic.min(with_simd_level(SimdLevel::Generic, || best(400, &mut f)));
    }
    (fast, generic)
}

fn bench(c: &mut Criterion) {
    let track = Track::single_curve(&SingleCurve {
        radius_m: 600.0,
        superelevation_m: 0.10,
        twist: 0.001,
        curve_length_m: 200.0,
        grade: 0.005,
        right_hand: true,
        tangent_length_m: 800.0,
    })
    .unwrap();
    let consist = Consist::paper_default();
    let opts = SimOptions::default();
    let run = || simulate(&consist, &track, SpeedReference::Constant(20.0), &opts).unwrap();
    let out = run();
    let t_ltd = best(5, || drop(std::hint::black_box(run())));

    // the window of `railtwin.window.assessment_window` (50 m of straight each side of the
    // curved extent; clothoids of E / twist = 100 m) and the full curve
    let l_cl = 0.10 / 0.001;
    let curve_start = 800.0 + l_cl;
    let set = FeatureSettings::en14363(
        curve_start - l_cl - 50.0,
        curve_start + 200.0 + l_cl + 50.0,
        curve_start,
        200.0,
    );
    let (n_t, n_v) = (out.n_t(), out.n_vehicles);
    let time = &out.time_s;
    let pos = Record::new(&out.position_m, n_t, n_v, Layout::RowMajor).unwrap();
    let force = Record::new(&out.coupler_force_n, n_t, n_v - 1, Layout::RowMajor).unwrap();
    let fs = sample_rate_hz(time).unwrap();
    let mut ws = FeatureWorkspace::default();
    let mut features = || {
        std::hint::black_box(wagon_features_in(&mut ws, time, &pos, &force, fs, &set).unwrap());
    };
    let (t_feat, t_feat_g) = both(&mut features);
    // the kernel as the twin meets it: right after another LTD run, which has evicted the
    // workspace and most of the record from the caches (best of alternating runs); then the
    // same after the record alone was brought back into cache (by a call with another
    // workspace), and after both were (the same call twice): how much of the first figure is
    // memory the LTD run evicted, and whether it is the record or the kernel's own buffers
    let (mut ws_cold, mut ws_other) = (FeatureWorkspace::default(), FeatureWorkspace::default());
    let (mut t_cold, mut t_record_warm, mut t_all_warm) =
        (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for round in 0..120 {
        let fresh = run();
        let pos = Record::new(&fresh.position_m, n_t, n_v, Layout::RowMajor).unwrap();
        let force = Record::new(&fresh.coupler_force_n, n_t, n_v - 1, Layout::RowMajor).unwrap();
        let call = |ws: &mut FeatureWorkspace| {
            let start = std::time::Instant::now();
            std::hint::black_box(
                wagon_features_in(ws, &fresh.time_s, &pos, &force, fs, &set).unwrap(),
            );
            start.elapsed().as_secs_f64()
        };
        match round % 3 {
            0 => t_cold = t_cold.min(call(&mut ws_cold)),
            1 => {
                call(&mut ws_other);
                t_record_warm = t_record_warm.min(call(&mut ws_cold));
            }
            _ => {
                call(&mut ws_cold);
                t_all_warm = t_all_warm.min(call(&mut ws_cold));
            }
        }
    }
    let (t_check, t_check_g) = both(|| check_ltd_record(time, &pos, &force).unwrap());
    let (t_fs, t_fs_g) = both(|| {
        std::hint::black_box(sample_rate_hz(std::hint::black_box(time)).unwrap());
    });
    let us = |t: f64| t * 1e6;
    eprintln!(
        "paper train, {n_t} x {n_v} record at {fs:.0} Hz; LTD run {:.2} ms\n\
         {:<18} {:>10} {:>10} {:>7}\n\
         {:<18} {:>10.1} {:>10.1} {:>6.2}x\n\
         {:<18} {:>10.1} {:>10.1} {:>6.2}x\n\
         {:<18} {:>10.1} {:>10.1} {:>6.2}x\n\
         kernel + check + sample rate = {:.2} % of the LTD run ({:?}; {:.2} % generic)\n\
         wagon_features_in right after an LTD run (best of 40): {:.1} us = {:.2} % of the run; \
         with the record back in cache {:.1} us, with the record and the workspace {:.1} us",
        t_ltd * 1e3,
        "best of 2000, us",
        format!("{:?}", simd_level()),
        "generic",
        "gain",
        "wagon_features_in",
        us(t_feat),
        us(t_feat_g),
        t_feat_g / t_feat,
        "check_ltd_record",
        us(t_check),
        us(t_check_g),
        t_check_g / t_check,
        "sample_rate_hz",
        us(t_fs),
        us(t_fs_g),
        t_fs_g / t_fs,
        100.0 * (t_feat + t_check + t_fs) / t_ltd,
        simd_level(),
        100.0 * (t_feat_g + t_check_g + t_fs_g) / t_ltd,
        us(t_cold),
        100.0 * t_cold / t_ltd,
        us(t_record_warm),
        us(t_all_warm),
    );

    let mut g = c.benchmark_group("post_paper_19_vehicles");
    g.bench_function("wagon_features_in", |b| b.iter(&mut features));
    g.bench_function("wagon_features_in_generic", |b| {
        with_simd_level(SimdLevel::Generic, || b.iter(&mut features))
    });
    g.bench_function("check_ltd_record", |b| {
        b.iter(|| check_ltd_record(time, &pos, &force).unwrap())
    });
    g.bench_function("sample_rate_hz", |b| {
        b.iter(|| sample_rate_hz(std::hint::black_box(time)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
