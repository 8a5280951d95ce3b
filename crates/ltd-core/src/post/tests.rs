//! Unit tests of the post-processing kernel: the filter design against scipy's coefficients,
//! closed forms of the filter and the sliding mean, percentiles against a sort, and the
//! features of a hand-built record with known answers.

use super::*;

/// `scipy.signal.butter(4, 20.0, fs=fs, output="sos")` printed by scipy 1.17 (repr).
const SCIPY_SOS_100: [Sos; 2] = [
    [
        0.046582906636443676,
        0.09316581327288735,
        0.046582906636443676,
        1.0,
        -0.32897567737095285,
        0.06458765491644297,
    ],
    [1.0, 2.0, 1.0, 1.0, -0.4531195206523847, 0.4663255707632367],
];
const SCIPY_SOS_1000: [Sos; 2] = [
    [
        1.32937288987529e-05,
        2.65874577975058e-05,
        1.32937288987529e-05,
        1.0,
        -1.778313488139435,
        0.7924474718329468,
    ],
    [1.0, 2.0, 1.0, 1.0, -1.8934156010225003, 0.9084644129492953],
];

#[test]
fn butterworth_design_matches_scipy() {
    for (fs, want) in [(100.0, SCIPY_SOS_100), (1000.0, SCIPY_SOS_1000)] {
        let got = butter_lowpass_sos(4, 20.0, fs).unwrap();
        assert_eq!(got.len(), 2);
        for (g, w) in got.iter().zip(want.iter()) {
            for (a, b) in g.iter().zip(w.iter()) {
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1e-3),
                    "fs {fs}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn butterworth_rejects_bad_design() {
    assert!(butter_lowpass_sos(3, 20.0, 100.0).is_err());
    assert!(butter_lowpass_sos(4, 60.0, 100.0).is_err());
    assert!(butter_lowpass_sos(1 << 40, 20.0, 100.0).is_err());
    assert!(butter_lowpass_sos(4, f64::NAN, 100.0).is_err());
}

#[test]
fn scipy_steady_state_initial_conditions() {
    // scipy.signal.sosfilt_zi of the fs = 100 Hz design
    let want = [
        [0.2067186058912693, 0.03022275595549069],
        [0.746698487472287, -0.21302405823552376],
    ];
    let f = ZeroPhaseFilter::new(SCIPY_SOS_100.to_vec());
    for (z, w) in f.zi.iter().zip(want.iter()) {
        assert!(
            (z[0] - w[0]).abs() < 1e-14 && (z[1] - w[1]).abs() < 1e-14,
            "{z:?} vs {w:?}"
        );
    }
    assert_eq!(f.padlen(), 15);
}

#[test]
fn dc_gain_is_one_and_constants_pass_exactly() {
    for fs in [50.0, 100.0, 200.0, 1000.0, 5000.0] {
        let sos = butter_lowpass_sos(4, 20.0, fs).unwrap();
        let g: f64 = sos
            .iter()
            .map(|s| (s[0] + s[1] + s[2]) / (1.0 + s[4] + s[5]))
            .product();
        assert!((g - 1.0).abs() < 1e-12, "fs {fs}: DC gain {g}");
        let mut f = ZeroPhaseFilter::new(sos);
        let x = vec![-3.7e4; 400];
        let mut y = vec![0.0; 400];
        f.filter(&x, &mut y).unwrap();
        assert!(
            y.iter().all(|v| (v + 3.7e4).abs() < 1e-12 * 3.7e4),
            "fs {fs}"
        );
    }
}

fn sine(n: usize, fs: f64, f_hz: f64) -> Vec<f64> {
    (0..n)
        .map(|i| (2.0 * std::f64::consts::PI * f_hz * i as f64 / fs).sin())
        .collect()
}

#[test]
fn passband_and_stopband() {
    let fs = 1000.0;
    let mut f = ZeroPhaseFilter::new(butter_lowpass_sos(4, 20.0, fs).unwrap());
    let n = 4000;
    let mut y = vec![0.0; n];
    // 2 Hz: |H|^2 = 1 / (1 + 0.1^8) = 1 - 1e-8, zero phase: unchanged
    let x = sine(n, fs, 2.0);
    f.filter(&x, &mut y).unwrap();
    let err = (1000..3000)
        .map(|i| (y[i] - x[i]).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-6, "2 Hz changed by {err}");
    // 60 Hz: |H|^2 = 1 / (1 + 3^8) = 1.5e-4
    let x = sine(n, fs, 60.0);
    f.filter(&x, &mut y).unwrap();
    let amp = (1000..3000).map(|i| y[i].abs()).fold(0.0, f64::max);
    assert!(amp < 2e-4 && amp > 1e-4, "60 Hz amplitude {amp}");
    // 20 Hz: forward-backward squares the -3 dB point to 0.5
    let x = sine(n, fs, 20.0);
    f.filter(&x, &mut y).unwrap();
    let amp = (1000..3000).map(|i| y[i].abs()).fold(0.0, f64::max);
    assert!((amp - 0.5).abs() < 2e-3, "20 Hz amplitude {amp}");
}

#[test]
fn zero_phase_impulse_response_is_symmetric() {
    let fs = 1000.0;
    let mut f = ZeroPhaseFilter::new(butter_lowpass_sos(4, 20.0, fs).unwrap());
    let n = 2001;
    let c = 1000;
    let mut x = vec![0.0; n];
    x[c] = 1.0;
    let mut y = vec![0.0; n];
    f.filter(&x, &mut y).unwrap();
    let peak = y.iter().copied().fold(0.0, f64::max);
    assert_eq!(y.iter().position(|&v| v == peak), Some(c), "peak moved");
    for k in 1..c {
        assert!(
            (y[c + k] - y[c - k]).abs() < 1e-12 * peak,
            "asymmetric at {k}"
        );
    }
    // the area of the impulse response is the DC gain
    let area: f64 = y.iter().sum();
    assert!((area - 1.0).abs() < 1e-9, "area {area}");
}

#[test]
fn too_short_for_the_filter_is_an_error() {
    let mut f = ZeroPhaseFilter::new(SCIPY_SOS_100.to_vec());
    let mut y = vec![0.0; 15];
    let e = f.filter(&[1.0; 15], &mut y).unwrap_err();
    assert!(
        e.to_string().contains("greater than padlen, which is 15"),
        "{e}"
    );
    let mut y = vec![0.0; 16];
    f.filter(&[1.0; 16], &mut y).unwrap();
}

#[test]
fn sliding_mean_attenuates_a_sinusoid_by_the_box_response() {
    let w = 2.0;
    let p: Vec<f64> = (0..20001).map(|i| i as f64 * 0.01).collect(); // 0..200 m
    for lambda in [2.5, 3.0, 5.0, 10.0, 40.0] {
        let k = 2.0 * std::f64::consts::PI / lambda;
        let x: Vec<f64> = p.iter().map(|s| (k * s).sin()).collect();
        let n_q = grid_len(10.0, 190.0, 0.5).unwrap();
        let mut g = GridMean::new(10.0, 0.5, n_q, w);
        assert!(g.m == 2, "the 0.5 m grid shares window ends");
        let (mut mf, mut mr) = (vec![0.0; n_q], vec![0.0; n_q]);
        g.means2(&p, &x, &x, &mut mf, &mut mr);
        let a = std::f64::consts::PI * w / lambda;
        let gain = a.sin() / a;
        for (i, m) in mf.iter().enumerate() {
            let q = 10.0 + 0.5 * i as f64;
            // trapezoid of a sampled sine: relative error ~ (k h)^2 / 12
            assert!(
                (m - gain * (k * q).sin()).abs() < 1e-4,
                "lambda {lambda} at {q}: {m}"
            );
        }
        assert_eq!(mf, mr);
    }
}

#[test]
fn sliding_mean_is_exact_for_piecewise_linear_data_at_uneven_spacing() {
    // positions at uneven (and repeated) steps; x linear in position: the 2 m mean of a line is
    // its value at the centre, except where the window is clipped at the record's ends
    let mut p = vec![0.0];
    for i in 1..3000 {
        let step = if i % 7 == 0 {
            0.0
        } else {
            0.02 + 0.05 * ((i as f64 * 0.37).sin() + 1.0)
        };
        p.push(p[i - 1] + step);
    }
    let x: Vec<f64> = p.iter().map(|s| 3.0 - 0.25 * s).collect();
    let end = p[p.len() - 1];
    let n_q = grid_len(0.0, end - 0.3, 0.5).unwrap();
    for step in [0.5, 0.3] {
        let n_q = if step == 0.5 {
            n_q
        } else {
            grid_len(0.0, end - 0.3, step).unwrap()
        };
        let mut g = GridMean::new(0.0, step, n_q, 2.0);
        assert_eq!(g.m > 0, step == 0.5);
        let (mut mf, mut mr) = (vec![0.0; n_q], vec![0.0; n_q]);
        let zeros = vec![0.0; p.len()];
        g.means2(&p, &x, &zeros, &mut mf, &mut mr);
        for (i, m) in mf.iter().enumerate() {
            let q = step * i as f64;
            let (lo, hi) = ((q - 1.0).max(0.0), (q + 1.0).min(end));
            let want = 3.0 - 0.25 * 0.5 * (lo + hi);
            assert!(
                (m - want).abs() < 1e-11,
                "step {step} at {q}: {m} vs {want}"
            );
        }
        assert!(mr.iter().all(|&v| v == 0.0));
    }
}

/// numpy's linear percentile on a sorted copy.
fn reference_percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let x = (n - 1) as f64 * (q / 100.0);
    let lo = (x.floor() as usize).min(n - 1);
    let hi = (lo + 1).min(n - 1);
    let g = x - lo as f64;
    let d = s[hi] - s[lo];
    if g >= 0.5 {
        s[hi] - d * (1.0 - g)
    } else {
        s[lo] + d * g
    }
}

#[test]
fn percentiles_match_a_full_sort() {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e5
    };
    let pct = [0.15, 50.0, 99.85];
    for n in [1usize, 2, 3, 4, 7, 10, 100, 667, 1001, 2400] {
        let mut v: Vec<f64> = (0..n).map(|_| rnd()).collect();
        if n > 10 {
            for i in (0..n).step_by(5) {
                v[i] = v[0]; // ties
            }
        }
        let want: Vec<f64> = pct.iter().map(|&q| reference_percentile(&v, q)).collect();
        let mut got = [0.0; 3];
        percentiles_linear(&mut v, &pct, &mut got);
        assert_eq!(got.to_vec(), want, "n = {n}");
    }
    // known values: 1..=5, median 3, P25 = 2, P0.15 = 1.006
    let mut v = vec![5.0, 1.0, 4.0, 2.0, 3.0];
    let mut got = [0.0; 3];
    percentiles_linear(&mut v, &[0.15, 25.0, 50.0], &mut got);
    assert!(
        (got[0] - 1.006).abs() < 1e-12 && got[1] == 2.0 && got[2] == 3.0,
        "{got:?}"
    );
}

#[test]
fn sample_rate_of_uniform_time_and_errors() {
    let t: Vec<f64> = (0..1000).map(|i| i as f64 / 100.0).collect();
    assert!((sample_rate_hz(&t).unwrap() - 100.0).abs() < 1e-9);
    let mut bad = t.clone();
    bad[500] += 0.003;
    assert!(sample_rate_hz(&bad)
        .unwrap_err()
        .to_string()
        .contains("not uniformly spaced"));
    bad[500] = bad[499];
    assert!(sample_rate_hz(&bad)
        .unwrap_err()
        .to_string()
        .contains("strictly increasing"));
}

/// A train at constant speed `v` past a window, couplers at constant forces: every statistic
/// of coupler c is its force (DC passes the filter, the mean of a constant is itself).
fn constant_run(layout: Layout) -> (Vec<f64>, Vec<f64>, Vec<f64>, usize, usize) {
    let (n_v, fs, v) = (6usize, 100.0, 20.0);
    let n_t = 6000;
    let time: Vec<f64> = (0..n_t).map(|i| i as f64 / fs).collect();
    let x = |i: usize, j: usize| 100.0 + v * time[i] - 16.0 * j as f64;
    let f =
        |_: usize, c: usize| 1e4 * (c as f64 + 1.0) * if c.is_multiple_of(2) { 1.0 } else { -1.0 };
    let (mut pos, mut force) = (Vec::new(), Vec::new());
    match layout {
        Layout::RowMajor => {
            for i in 0..n_t {
                pos.extend((0..n_v).map(|j| x(i, j)));
                force.extend((0..n_v - 1).map(|c| f(i, c)));
            }
        }
        Layout::ColMajor => {
            for j in 0..n_v {
                pos.extend((0..n_t).map(|i| x(i, j)));
            }
            for c in 0..n_v - 1 {
                force.extend((0..n_t).map(|i| f(i, c)));
            }
        }
    }
    (time, pos, force, n_t, n_v)
}

#[test]
fn features_of_a_constant_run() {
    let set = FeatureSettings::en14363(400.0, 700.0, 450.0, 200.0);
    let mut rows = Vec::new();
    for layout in [Layout::RowMajor, Layout::ColMajor] {
        let (time, pos, force, n_t, n_v) = constant_run(layout);
        let p = Record::new(&pos, n_t, n_v, layout).unwrap();
        let f = Record::new(&force, n_t, n_v - 1, layout).unwrap();
        check_ltd_record(&time, &p, &f).unwrap();
        let fs = sample_rate_hz(&time).unwrap();
        let out = wagon_features(&time, &p, &f, fs, &set).unwrap();
        assert_eq!(out.len(), n_v - 1);
        for (w, r) in out.iter().enumerate() {
            assert!((r[0] - 20.0).abs() < 1e-9, "speed {}", r[0]);
            let front = 1e4 * (w as f64 + 1.0) * if w % 2 == 0 { 1.0 } else { -1.0 };
            let rear = if w + 1 < n_v - 1 {
                -front * (w as f64 + 2.0) / (w as f64 + 1.0)
            } else {
                0.0
            };
            assert!(
                (r[1] - front).abs() < 1e-7 && (r[3] - front.abs()).abs() < 1e-7,
                "{r:?}"
            );
            assert!(
                (r[2] - rear).abs() < 1e-7 && (r[4] - rear.abs()).abs() < 1e-7,
                "{r:?}"
            );
        }
        rows.push(out);
    }
    assert_eq!(rows[0], rows[1], "layout changes nothing");
}

#[test]
fn record_errors_say_what_is_wrong() {
    let (time, mut pos, force, n_t, n_v) = constant_run(Layout::RowMajor);
    let f = Record::new(&force, n_t, n_v - 1, Layout::RowMajor).unwrap();
    // a window beyond the record's reach
    let set = FeatureSettings::en14363(400.0, 5000.0, 450.0, 200.0);
    let p = Record::new(&pos, n_t, n_v, Layout::RowMajor).unwrap();
    let e = wagon_features(&time, &p, &f, 100.0, &set)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("vehicle record (column 0) covers [")
            && e.contains("shorter than the assessment window [400.0, 5000.0] m"),
        "{e}"
    );
    pos[7 * n_v + 2] = f64::NAN;
    let p = Record::new(&pos, n_t, n_v, Layout::RowMajor).unwrap();
    let e = check_ltd_record(&time, &p, &f).unwrap_err().to_string();
    assert_eq!(e, "LTD result position contains 1 NaN or infinite value(s)");
    pos[7 * n_v + 2] = 0.0;
    let p = Record::new(&pos, n_t, n_v, Layout::RowMajor).unwrap();
    let e = check_ltd_record(&time, &p, &f).unwrap_err().to_string();
    assert_eq!(
        e,
        "LTD result position is not monotonic (a vehicle moves back)"
    );
    assert!(Record::new(&pos, n_t, n_v + 1, Layout::RowMajor).is_err());
}

#[test]
fn lanes_filter_exactly_like_one_signal_at_a_time() {
    let mut f = ZeroPhaseFilter::new(butter_lowpass_sos(4, 20.0, 250.0).unwrap());
    let n = 777;
    let sig = |l: usize, i: usize| ((i * (l + 3)) as f64 * 0.013).sin() * 1e4 + l as f64 * 100.0;
    for lanes in [1, 2, 3, 4, 5, LANES] {
        let mut got = vec![vec![0.0; n]; lanes];
        f.filter_lanes(n, lanes, sig, |l, i, v| got[l][i] = v)
            .unwrap();
        for (l, g) in got.iter().enumerate() {
            let x: Vec<f64> = (0..n).map(|i| sig(l, i)).collect();
            let mut y = vec![0.0; n];
            f.filter(&x, &mut y).unwrap();
            assert_eq!(g, &y, "lane {l} of {lanes}");
        }
    }
}

#[test]
fn record_scan_finds_a_step_back_anywhere() {
    // across block boundaries of the row-major scan, and in Fortran order
    let (n_t, n_c) = (3000, 7);
    for layout in [Layout::RowMajor, Layout::ColMajor] {
        for at in [1usize, 585, 586, 1170, 2999] {
            let mut data = vec![0.0; n_t * n_c];
            for i in 0..n_t {
                for j in 0..n_c {
                    let k = if layout == Layout::RowMajor {
                        i * n_c + j
                    } else {
                        j * n_t + i
                    };
                    data[k] = i as f64 - if i >= at && j == 3 { 1.5 } else { 0.0 };
                }
            }
            let r = Record::new(&data, n_t, n_c, layout).unwrap();
            assert_eq!(r.scan_monotone(), (false, true), "{layout:?} at {at}");
        }
        let data: Vec<f64> = (0..n_t * n_c).map(|k| k as f64).collect();
        let r = Record::new(&data, n_t, n_c, layout).unwrap();
        assert_eq!(r.scan_monotone(), (false, false));
    }
}

#[test]
fn a_reused_workspace_changes_nothing() {
    let (time, pos, force, n_t, n_v) = constant_run(Layout::RowMajor);
    let p = Record::new(&pos, n_t, n_v, Layout::RowMajor).unwrap();
    let mut noisy = force.clone();
    for (k, v) in noisy.iter_mut().enumerate() {
        *v += 3e3 * ((k as f64) * 0.37).sin();
    }
    let f = Record::new(&noisy, n_t, n_v - 1, Layout::RowMajor).unwrap();
    let mut ws = FeatureWorkspace::default();
    for (fs, set) in [
        (100.0, FeatureSettings::en14363(400.0, 700.0, 450.0, 200.0)),
        (100.0, FeatureSettings::en14363(500.0, 600.0, 520.0, 50.0)),
        (50.0, FeatureSettings::en14363(400.0, 700.0, 450.0, 200.0)), // another filter design
        (100.0, FeatureSettings::en14363(400.0, 700.0, 450.0, 200.0)),
    ] {
        let fresh = wagon_features(&time, &p, &f, fs, &set).unwrap();
        let reused = wagon_features_in(&mut ws, &time, &p, &f, fs, &set).unwrap();
        assert_eq!(fresh, reused);
    }
}

// ------------------------------------------------------------------ bit identity (golden)

/// FNV-1a over the bit patterns of `values`: a stable fingerprint of outputs that must not
/// change by a single bit (datasets already built store them).
fn fingerprint(values: impl IntoIterator<Item = f64>) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG; no dependency).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A random-ish LTD record of `n_c` couplers (n_c + 1 vehicles 16 m apart, front first)
/// running at ~22 m/s with uneven steps (some zero, so positions repeat) past the window
/// [300, 600] m and the curve [350, 550] m, sampled at `fs` Hz in `layout`; the record ends
/// `tail_s` after the rear vehicle leaves the window (a short tail clips the last wagons'
/// segments at the record's end). Returns (time, position, force, n_t).
fn random_record(
    seed: u64,
    n_c: usize,
    fs: f64,
    tail_s: f64,
    layout: Layout,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, usize) {
    let mut r = Lcg(seed);
    let n_v = n_c + 1;
    let x0 = 280.0 + 15.0 * r.next(); // front vehicle's start: vehicle 1 starts before 299 m
    let reach = 601.0 - (x0 - 16.0 * n_c as f64); // distance the rear vehicle must cover
    let n_t = ((reach / 20.0 + tail_s) * fs).ceil() as usize | 1; // odd
    let time: Vec<f64> = (0..n_t).map(|i| i as f64 / fs).collect();
    let mut x = vec![vec![0.0; n_t]; n_v];
    for (j, xj) in x.iter_mut().enumerate() {
        xj[0] = x0 - 16.0 * j as f64 + 0.2 * r.next();
        for i in 1..n_t {
            let step = if r.next() < 0.02 {
                0.0
            } else {
                (22.0 + 8.0 * (r.next() - 0.5)) / fs
            };
            xj[i] = xj[i - 1] + step;
        }
    }
    let mut f = vec![vec![0.0; n_t]; n_c];
    for (c, fc) in f.iter_mut().enumerate() {
        let (a, w, b) = (
            1e5 * (r.next() - 0.5),
            0.02 + 0.3 * r.next(),
            3e4 * r.next(),
        );
        for (i, v) in fc.iter_mut().enumerate() {
            let t = i as f64 / fs;
            *v = a + 4e4 * (w * t + c as f64).sin() + b * (r.next() - 0.5);
        }
    }
    let (mut pos, mut force) = (Vec::with_capacity(n_t * n_v), Vec::with_capacity(n_t * n_c));
    match layout {
        Layout::RowMajor => {
            for i in 0..n_t {
                pos.extend(x.iter().map(|xj| xj[i]));
                force.extend(f.iter().map(|fc| fc[i]));
            }
        }
        Layout::ColMajor => {
            pos.extend(x.iter().flatten());
            force.extend(f.iter().flatten());
        }
    }
    (time, pos, force, n_t)
}

/// Every output of the kernel on a random record (features, check, sample rate), in order.
fn record_outputs(seed: u64, n_c: usize, fs: f64, tail_s: f64, layout: Layout) -> Vec<f64> {
    let (time, pos, force, n_t) = random_record(seed, n_c, fs, tail_s, layout);
    let p = Record::new(&pos, n_t, n_c + 1, layout).unwrap();
    let f = Record::new(&force, n_t, n_c, layout).unwrap();
    check_ltd_record(&time, &p, &f).unwrap();
    let rate = sample_rate_hz(&time).unwrap();
    let mut out = vec![rate];
    let mut ws = FeatureWorkspace::default();
    for set in [
        FeatureSettings::en14363(300.0, 600.0, 350.0, 200.0),
        FeatureSettings {
            grid_step_m: 0.3, // a step that does not divide the window: the two-walk branch
            ..FeatureSettings::en14363(301.0, 598.7, 350.0, 200.0)
        },
    ] {
        let rows = wagon_features_in(&mut ws, &time, &p, &f, rate, &set).unwrap();
        out.extend(rows.iter().flatten());
    }
    out
}

/// The random records of the golden test: couplers 1..=40 (every remainder of the filter's
/// lane blocks), odd lengths, both layouts, 100 Hz, 250 Hz and 30 Hz (no filter).
fn golden_records() -> Vec<(u64, usize, f64, f64, Layout)> {
    (1..=40usize)
        .map(|n_c| {
            let fs = [100.0, 100.0, 250.0, 30.0][n_c % 4];
            let layout = if n_c % 3 == 0 {
                Layout::ColMajor
            } else {
                Layout::RowMajor
            };
            let tail_s = [0.1, 2.0, 0.6][n_c % 3];
            (1000 + n_c as u64, n_c, fs, tail_s, layout)
        })
        .collect()
}

/// Percentiles of random arrays (sizes around the end-scan and selection thresholds, ties,
/// zeros of both signs, values spread over many magnitudes), several percentile lists.
fn percentile_outputs() -> Vec<f64> {
    let mut r = Lcg(77);
    let lists: [&[f64]; 5] = [
        &[0.15, 50.0, 99.85],
        &[0.0, 100.0],
        &[1.0, 10.0, 25.0, 50.0, 75.0, 90.0, 99.0],
        &[50.0],
        &[12.5, 12.5, 60.0, 99.85, 100.0],
    ];
    let mut out = Vec::new();
    for n in [
        1usize, 2, 5, 31, 32, 33, 64, 100, 333, 1000, 1001, 1002, 1005, 4099,
    ] {
        for (k, list) in lists.iter().enumerate() {
            let mut v: Vec<f64> = (0..n)
                .map(|i| {
                    let x = (r.next() - 0.5) * 10f64.powi((r.next() * 12.0) as i32 - 3);
                    match (i + k) % 11 {
                        0 => 0.0,
                        1 if k % 2 == 0 => -0.0,
                        2 => 1.25, // ties
                        _ => x,
                    }
                })
                .collect();
            let mut got = vec![0.0; list.len()];
            percentiles_linear(&mut v, list, &mut got);
            out.extend(got);
            // the kernel's case: smooth data of distinct values
            let mut v: Vec<f64> = (0..n)
                .map(|i| 1e4 * (i as f64 * 0.013 + k as f64).sin() + r.next())
                .collect();
            let mut got = vec![0.0; list.len()];
            percentiles_linear(&mut v, list, &mut got);
            out.extend(got);
        }
    }
    out
}

/// The filter alone and in lanes, at lengths and lane counts of every remainder.
fn filter_outputs() -> Vec<f64> {
    let mut out = Vec::new();
    for fs in [100.0, 250.0] {
        let mut f = ZeroPhaseFilter::new(butter_lowpass_sos(4, 20.0, fs).unwrap());
        for n in [16usize, 17, 100, 777, 2048] {
            let sig = |l: usize, i: usize| {
                ((i * (l + 3)) as f64 * 0.013).sin() * 1e4 + l as f64 * 100.0 + (i % 7) as f64
            };
            for lanes in 1..=LANES {
                let mut got = vec![0.0; n * lanes];
                f.filter_lanes(n, lanes, sig, |l, i, v| got[l * n + i] = v)
                    .unwrap();
                out.extend(got);
            }
            let x: Vec<f64> = (0..n).map(|i| sig(5, i)).collect();
            let mut y = vec![0.0; n];
            f.filter(&x, &mut y).unwrap();
            out.extend(y);
        }
    }
    let mut f = ZeroPhaseFilter::new(butter_lowpass_sos(8, 3.0, 100.0).unwrap());
    let x: Vec<f64> = (0..1001).map(|i| (i as f64 * 0.07).cos() * 5e3).collect();
    let mut y = vec![0.0; 1001];
    f.filter(&x, &mut y).unwrap();
    out.extend(y);
    out
}

/// Time axes for the sample-rate fingerprint: exact and rounded steps, odd and even lengths,
/// jitter inside and outside the 0.1 % tolerance, too short, not increasing.
fn time_axes() -> Vec<Vec<f64>> {
    let mut r = Lcg(99);
    let mut axes = Vec::new();
    for (n, fs) in [
        (2usize, 100.0),
        (3, 100.0),
        (6301, 100.0),
        (6300, 100.0),
        (1001, 250.0),
        (4097, 1000.0),
        (777, 30.0),
    ] {
        axes.push((0..n).map(|i| i as f64 / fs).collect::<Vec<f64>>());
        axes.push((0..n).map(|i| 12.5 + i as f64 * (1.0 / fs)).collect());
        let mut t = 0.0;
        axes.push(
            (0..n)
                .map(|_| {
                    let v = t;
                    t += (1.0 + 8e-4 * (r.next() - 0.5)) / fs;
                    v
                })
                .collect(),
        );
        let mut t = 0.0;
        axes.push(
            (0..n)
                .map(|_| {
                    let v = t;
                    t += (1.0 + 3e-3 * (r.next() - 0.5)) / fs;
                    v
                })
                .collect(),
        );
    }
    axes.push(vec![0.0]);
    axes.push(vec![0.0, 0.01, 0.01, 0.03]);
    axes.push(vec![0.0, 0.01, f64::NAN, 0.03]);
    // equal steps so large that d + d overflows (the deviation is then infinite: rejected)
    axes.push(vec![-1.6e308, 0.0, 1.6e308]);
    axes
}

/// Every sample-rate answer as numbers: the rate, or -1 / -2 / -3 for the three errors.
fn rate_outputs() -> Vec<f64> {
    time_axes()
        .iter()
        .map(|t| match sample_rate_hz(t) {
            Ok(v) => v,
            Err(e) if e.to_string().contains("at least 2") => -1.0,
            Err(e) if e.to_string().contains("strictly increasing") => -2.0,
            Err(e) if e.to_string().contains("uniformly spaced") => -3.0,
            Err(e) => panic!("{e}"),
        })
        .collect()
}

/// Fingerprints of the outputs of the kernel as it was before the instruction-set dispatch
/// (commit dc81ef0, generic x86-64 build), on the inputs above: built datasets store these
/// features, so neither path may move a single bit.
const GOLDEN_RECORDS: u64 = 0x7a1d889125a2ea13;
const GOLDEN_PERCENTILES: u64 = 0xc6ee56cc4cff758e;
const GOLDEN_FILTER: u64 = 0x0a68171946875e80;
// (the original kernel on the first 31 axes gave 0x86703d71c6314e92; on the last it returns
// Ok(1 / inf) = 0.0, so the 32 answers give this)
const GOLDEN_RATE: u64 = 0xb7940530db5f54d2;

/// The levels to test: the generic path and whatever this CPU dispatches to.
fn levels() -> Vec<SimdLevel> {
    let mut l = vec![SimdLevel::Generic];
    if simd_level() != SimdLevel::Generic {
        l.push(simd_level());
    }
    l
}

#[test]
fn every_path_reproduces_the_original_outputs_bit_for_bit() {
    for level in levels() {
        with_simd_level(level, || {
            let rec: Vec<f64> = golden_records()
                .into_iter()
                .flat_map(|(s, n, fs, tail, l)| record_outputs(s, n, fs, tail, l))
                .collect();
            assert_eq!(rec.len(), 8240);
            assert_eq!(fingerprint(rec), GOLDEN_RECORDS, "{level:?}: features");
            let pct = percentile_outputs();
            assert_eq!(
                fingerprint(pct),
                GOLDEN_PERCENTILES,
                "{level:?}: percentiles"
            );
            let filt = filter_outputs();
            assert_eq!(fingerprint(filt), GOLDEN_FILTER, "{level:?}: filter");
            assert_eq!(
                fingerprint(rate_outputs()),
                GOLDEN_RATE,
                "{level:?}: sample rate"
            );
        });
    }
}

#[test]
fn dispatched_and_generic_paths_agree_on_random_records() {
    // value by value (the fingerprint test says that, this one says where)
    for (seed, n_c, fs, tail, layout) in golden_records() {
        let want = with_simd_level(SimdLevel::Generic, || {
            record_outputs(seed, n_c, fs, tail, layout)
        });
        let got = record_outputs(seed, n_c, fs, tail, layout);
        for (i, (a, b)) in want.iter().zip(&got).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{n_c} couplers, value {i}: {a} vs {b}"
            );
        }
    }
}

/// The paper's train through a single curve (R = 600 m, E = 0.10 m, twist 0.001, 200 m,
/// grade 0.005, 800 m tangents) at 20 m/s: a real LTD record (100 Hz).
fn paper_run() -> crate::LtdOutput {
    let track = crate::Track::single_curve(&crate::SingleCurve {
        radius_m: 600.0,
        superelevation_m: 0.10,
        twist: 0.001,
        curve_length_m: 200.0,
        grade: 0.005,
        right_hand: true,
        tangent_length_m: 800.0,
    })
    .unwrap();
    crate::simulate(
        &crate::Consist::paper_default(),
        &track,
        crate::SpeedReference::Constant(20.0),
        &crate::SimOptions::default(),
    )
    .unwrap()
}

#[test]
fn dispatched_and_generic_paths_agree_on_a_real_ltd_run() {
    let out = paper_run();
    let (n_t, n_v) = (out.n_t(), out.n_vehicles);
    let p = Record::new(&out.position_m, n_t, n_v, Layout::RowMajor).unwrap();
    let f = Record::new(&out.coupler_force_n, n_t, n_v - 1, Layout::RowMajor).unwrap();
    // the window of `railtwin.window.assessment_window` and the full curve
    let set = FeatureSettings::en14363(750.0, 1250.0, 900.0, 200.0);
    let run = || {
        check_ltd_record(&out.time_s, &p, &f).unwrap();
        let fs = sample_rate_hz(&out.time_s).unwrap();
        let mut ws = FeatureWorkspace::default();
        let rows = wagon_features_in(&mut ws, &out.time_s, &p, &f, fs, &set).unwrap();
        // a reused workspace gives the same again
        let again = wagon_features_in(&mut ws, &out.time_s, &p, &f, fs, &set).unwrap();
        assert_eq!(rows, again);
        let mut v = vec![fs];
        v.extend(rows.iter().flatten());
        v
    };
    let want = with_simd_level(SimdLevel::Generic, run);
    let got = run();
    assert_eq!(want.len(), 1 + 5 * (n_v - 1));
    for (i, (a, b)) in want.iter().zip(&got).enumerate() {
        assert_eq!(a.to_bits(), b.to_bits(), "value {i}: {a} vs {b}");
    }
}

#[test]
fn check_rejects_and_accepts_the_same_records_on_every_path() {
    let (time, pos, force, n_t, n_v) = constant_run(Layout::RowMajor);
    let msg = |time: &[f64], pos: &[f64], force: &[f64], layout: Layout| {
        let p = Record::new(pos, n_t, n_v, layout).unwrap();
        let f = Record::new(force, n_t, n_v - 1, layout).unwrap();
        check_ltd_record(time, &p, &f).err().map(|e| e.to_string())
    };
    for level in levels() {
        with_simd_level(level, || {
            assert_eq!(msg(&time, &pos, &force, Layout::RowMajor), None);
            let mut t = time.clone();
            t[17] = f64::NAN;
            assert_eq!(
                msg(&t, &pos, &force, Layout::RowMajor).as_deref(),
                Some("LTD result time contains 1 NaN or infinite value(s)")
            );
            let mut p = pos.clone();
            p[3 * n_v + 1] = f64::INFINITY;
            p[4001 * n_v + 4] = f64::NAN;
            assert_eq!(
                msg(&time, &p, &force, Layout::RowMajor).as_deref(),
                Some("LTD result position contains 2 NaN or infinite value(s)")
            );
            let mut f = force.clone();
            f[5 * (n_v - 1)] = f64::NEG_INFINITY;
            assert_eq!(
                msg(&time, &pos, &f, Layout::RowMajor).as_deref(),
                Some("LTD result coupler_force contains 1 NaN or infinite value(s)")
            );
            let mut p = pos.clone();
            p[2500 * n_v + 2] -= 1.0;
            assert_eq!(
                msg(&time, &p, &force, Layout::RowMajor).as_deref(),
                Some("LTD result position is not monotonic (a vehicle moves back)")
            );
            // large finite values whose sums overflow are still finite values
            let big_p = vec![1e308; n_t * n_v];
            let big_f: Vec<f64> = (0..n_t * (n_v - 1))
                .map(|k| if k % 3 == 0 { -1.7e308 } else { 1.7e308 })
                .collect();
            assert_eq!(msg(&time, &big_p, &big_f, Layout::RowMajor), None);
            assert_eq!(msg(&time, &big_p, &big_f, Layout::ColMajor), None);
            let mut big_f = big_f;
            big_f[n_t] = f64::NAN;
            assert_eq!(
                msg(&time, &big_p, &big_f, Layout::RowMajor).as_deref(),
                Some("LTD result coupler_force contains 1 NaN or infinite value(s)")
            );
        });
    }
}

#[test]
fn a_pinned_level_is_clipped_to_the_cpu_and_restored() {
    let cpu = simd_level();
    assert_eq!(
        with_simd_level(SimdLevel::Generic, simd_level),
        SimdLevel::Generic
    );
    assert_eq!(with_simd_level(SimdLevel::Avx2, simd_level), cpu);
    let nested = with_simd_level(SimdLevel::Generic, || {
        with_simd_level(SimdLevel::Avx2, simd_level)
    });
    assert_eq!(nested, cpu);
    assert_eq!(simd_level(), cpu);
}
