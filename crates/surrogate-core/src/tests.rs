use super::*;

/// Deterministic uniform numbers in [0, 1) (a 64-bit LCG; the tests need no statistics).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

const D_RAW: usize = 9;

fn physics() -> Transform {
    Transform::Physics {
        radius: 0,
        superelevation: 1,
        speed: 4,
        gravity_mps2: 9.81,
        contact_point_distance_m: 1.5,
    }
}

/// A model like the twin's: l training points, m outputs on `widths` distinct sigmas, SVR-like
/// sparse supports on every third output.
fn model(
    transform: Transform,
    l: usize,
    m: usize,
    widths: usize,
) -> (IsoRbfSurrogate, Vec<IsoOutput>, Vec<f64>, Scaling) {
    let mut rng = Lcg(7);
    let d = D_RAW + transform.extra();
    let train: Vec<f64> = (0..l * d).map(|_| 2.0 * rng.next() - 1.0).collect();
    let outputs: Vec<IsoOutput> = (0..m)
        .map(|j| {
            let support: Vec<usize> = if j % 3 == 2 {
                (0..l).filter(|r| (r + j) % 4 == 0).collect()
            } else {
                (0..l).collect()
            };
            IsoOutput {
                sigma: 0.5 + (j % widths) as f64 * 0.7,
                dual_coef: support.iter().map(|_| rng.next() - 0.5).collect(),
                support,
                intercept: rng.next() - 0.5,
                residual_std: 0.1 + 0.01 * j as f64,
            }
        })
        .collect();
    let scaling = Scaling {
        raw_min: vec![100.0; D_RAW],
        raw_max: vec![1000.0; D_RAW],
        feature_mean: (0..d).map(|k| 300.0 + k as f64).collect(),
        feature_scale: (0..d).map(|k| 200.0 + 10.0 * k as f64).collect(),
        output_mean: (0..m).map(|j| 0.1 * j as f64).collect(),
        output_scale: (0..m).map(|j| 1.0 + 0.5 * j as f64).collect(),
    };
    let s = IsoRbfSurrogate::new(transform, scaling.clone(), &train, l, &outputs).unwrap();
    (s, outputs, train, scaling)
}

fn raw_points(n: usize) -> Vec<f64> {
    let mut rng = Lcg(11);
    (0..n * D_RAW).map(|_| 150.0 + 800.0 * rng.next()).collect()
}

/// The model written out term by term with `f64::exp` (no grouping, no vector code).
fn naive(
    transform: &Transform,
    outputs: &[IsoOutput],
    train: &[f64],
    scaling: &Scaling,
    raw: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let d = D_RAW + transform.extra();
    let l = train.len() / d;
    let mut mean = vec![];
    let mut dist = vec![];
    for row in raw.chunks(D_RAW) {
        let mut z = row.to_vec();
        if let Transform::Physics {
            gravity_mps2,
            contact_point_distance_m,
            ..
        } = *transform
        {
            let (r, e, v) = (row[0], row[1], row[4]);
            z.extend([
                1.0 / r,
                r.ln(),
                v * v / r - gravity_mps2 * e / contact_point_distance_m,
            ]);
        }
        for (k, zk) in z.iter_mut().enumerate() {
            *zk = (*zk - scaling.feature_mean[k]) / scaling.feature_scale[k];
        }
        let d2: Vec<f64> = (0..l)
            .map(|i| (0..d).map(|k| (z[k] - train[i * d + k]).powi(2)).sum())
            .collect();
        dist.push(d2.iter().copied().fold(f64::INFINITY, f64::min).sqrt());
        for (j, o) in outputs.iter().enumerate() {
            let y: f64 = o
                .support
                .iter()
                .zip(&o.dual_coef)
                .map(|(&r, &a)| a * (-d2[r] / (2.0 * o.sigma * o.sigma)).exp())
                .sum();
            mean.push((y + o.intercept) * scaling.output_scale[j] + scaling.output_mean[j]);
        }
    }
    (mean, dist)
}

#[test]
fn predictions_equal_the_term_by_term_model() {
    // 20 outputs on 8 widths: groups of 2 and 3 outputs (the last 2 points in a pack of 3
    // output slots); on 5: of 4; on 2: of 10 (beyond the sums held in registers); on 1: of all
    // 20; 40 on 8: a pack of 5 slots; 3 outputs on 3 widths: one output each, the third on a
    // sparse subset of the rows
    for (transform, m, widths) in [
        (Transform::Paper, 20, 8),
        (physics(), 20, 8),
        (physics(), 40, 8),
        (physics(), 20, 5),
        (physics(), 20, 2),
        (Transform::Paper, 20, 1),
        (physics(), 3, 3),
    ] {
        let (s, outputs, train, scaling) = model(transform.clone(), 150, m, widths);
        assert_eq!(s.n_widths(), widths);
        assert_eq!(s.groups.iter().any(|g| g.rows.is_some()), m == 3);
        let raw = raw_points(18);
        let p = s.predict(&raw).unwrap();
        let (mean, dist) = naive(&transform, &outputs, &train, &scaling, &raw);
        for (a, b) in p.mean.iter().zip(&mean) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
        }
        for (a, b) in p.distance.iter().zip(&dist) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + b), "{a} vs {b}");
        }
        for (j, o) in outputs.iter().enumerate() {
            assert_eq!(p.std[j], o.residual_std * scaling.output_scale[j]);
        }
    }
}

/// The means and distances of `raw`'s points, as bits.
fn prediction_bits(p: &Prediction) -> (Vec<u64>, Vec<u64>) {
    (
        p.mean.iter().map(|v| v.to_bits()).collect(),
        p.distance.iter().map(|v| v.to_bits()).collect(),
    )
}

#[test]
fn every_instruction_set_gives_the_same_bits() {
    let (s, ..) = model(physics(), 203, 20, 5); // 203: a remainder in every chunked loop
                                                // two blocks, the second of 6 points (8 lanes), of 4 (4 lanes) and of 2 (2 lanes)
    for (n, lanes) in [(70, 8), (68, 4), (66, 2)] {
        let raw = raw_points(n);
        let mut ws = Workspace::default();
        let dispatched = s.predict_in(&mut ws, &raw).unwrap();
        // the last (partial) block again, through the generic body
        let b = n - 64;
        assert_eq!(block_lanes(b), lanes);
        let mut z = vec![0.0; s.d];
        ws.z.fill(0.0);
        for p in 0..b {
            let row = &raw[(64 + p) * D_RAW..(65 + p) * D_RAW];
            s.transform.apply(row, &mut z).unwrap();
            for (k, &zk) in z.iter().enumerate() {
                ws.z[k * lanes + p] = (zk - s.feature_mean[k]) / s.feature_scale[k];
            }
        }
        match lanes {
            2 => block_body::<2>(&s, &mut ws, b),
            4 => block_body::<4>(&s, &mut ws, b),
            _ => block_body::<8>(&s, &mut ws, b),
        }
        for p in 0..b {
            let i = 64 + p;
            assert_eq!(
                dispatched.distance[i].to_bits(),
                ws.min_d2[p].sqrt().to_bits()
            );
            for j in 0..s.m {
                let y =
                    (ws.out[j * lanes + p] + s.intercept[j]) * s.output_scale[j] + s.output_mean[j];
                assert_eq!(
                    dispatched.mean[i * s.m + j].to_bits(),
                    y.to_bits(),
                    "{n} points: point {i} output {j}"
                );
            }
        }
    }
}

#[test]
fn every_instruction_set_level_gives_the_same_bits() {
    // on a CPU without AVX-512 (or AVX2) the higher levels run the next lower code, and the
    // comparison holds trivially for them
    for (m, widths) in [(20, 5), (20, 8), (40, 8), (11, 11)] {
        let (s, ..) = model(physics(), 203, m, widths);
        let mut ws = Workspace::default();
        for n in [1, 2, 3, 5, 8, 18, 20, 70] {
            let raw = raw_points(n);
            let generic = s.predict_at(dispatch::GENERIC, &mut ws, &raw).unwrap();
            for level in [dispatch::AVX2, dispatch::AVX512] {
                let p = s.predict_at(level, &mut ws, &raw).unwrap();
                assert_eq!(
                    prediction_bits(&p),
                    prediction_bits(&generic),
                    "{m} outputs on {widths} widths, {n} points, level {level}"
                );
            }
        }
    }
}

#[test]
fn a_point_gives_the_same_bits_in_a_full_and_in_a_narrow_block() {
    // 5 widths: narrow blocks by width; 8 widths: the last block's points through a pack of
    // all 8 (3 output slots, or 5 for 40 outputs); 11 widths of one output each, 3 of them
    // sparse: 8 in a pack, 3 by width
    for (m, widths, packed) in [(20, 5, false), (20, 8, true), (40, 8, true), (11, 11, true)] {
        let (s, ..) = model(physics(), 203, m, widths);
        assert_eq!(s.packs_pay(2, 2), packed);
        assert_eq!(s.packs_pay(4, 3), packed);
        assert!(!s.packs_pay(8, 8));
        let raw = raw_points(20);
        let rows = |from: usize, to: usize| raw[from * D_RAW..to * D_RAW].to_vec();
        let point = |p: &Prediction, i: usize| {
            let (mean, dist) = prediction_bits(p);
            (mean[i * s.m..(i + 1) * s.m].to_vec(), dist[i])
        };
        let mut ws = Workspace::default();
        // points 0..8 in a full block each time; 16, 17 in a 2-lane block of 18 points and in
        // a 4-lane one of 20 points; 16..20 alone (4 lanes) and one by one (2 lanes); 13..20
        // as 7 points of an 8-lane block
        let all18 = s.predict_in(&mut ws, &rows(0, 18)).unwrap();
        let all20 = s.predict_in(&mut ws, &rows(0, 20)).unwrap();
        let full = s.predict_in(&mut ws, &rows(12, 20)).unwrap(); // 16..20 at lanes 4..8
        let tail = s.predict_in(&mut ws, &rows(16, 20)).unwrap();
        let seven = s.predict_in(&mut ws, &rows(13, 20)).unwrap();
        for i in 16..20 {
            let want = point(&full, i - 12);
            if i < 18 {
                assert_eq!(point(&all18, i), want, "{widths} widths: point {i} of 18");
            }
            assert_eq!(point(&all20, i), want, "{widths} widths: point {i} of 20");
            assert_eq!(
                point(&tail, i - 16),
                want,
                "{widths} widths: point {i} of 4"
            );
            assert_eq!(
                point(&seven, i - 13),
                want,
                "{widths} widths: point {i} of 7"
            );
            let one = s.predict_in(&mut ws, &rows(i, i + 1)).unwrap();
            assert_eq!(point(&one, 0), want, "{widths} widths: point {i} alone");
        }
        for i in 0..8 {
            assert_eq!(point(&all18, i), point(&all20, i));
        }
    }
}

#[test]
fn range_flags_follow_the_training_range() {
    let (s, ..) = model(Transform::Paper, 50, 3, 2);
    let mut raw = raw_points(2);
    raw[3] = 99.0; // point 0, input 3 below its minimum
    raw[D_RAW + 8] = 1000.5; // point 1, input 8 above its maximum
    let p = s.predict(&raw).unwrap();
    let flagged: Vec<usize> = (0..2 * D_RAW).filter(|&i| p.outside[i]).collect();
    assert_eq!(flagged, vec![3, D_RAW + 8]);
}

#[test]
fn verdict_is_the_normal_tail() {
    let p = Prediction {
        n: 1,
        m: 4,
        d_raw: 1,
        mean: vec![0.8, -0.8, 0.4, 1.0],
        std: vec![0.1, 0.1, 0.0, 0.0],
        outside: vec![false],
        distance: vec![2.0],
    };
    let lim = Limits {
        limit: vec![0.8, 0.8, 0.5, 0.5],
        distance_threshold: 1.5,
    };
    let v = p.verdict(&lim).unwrap();
    // at the limit: half the mass above it, and the far tail below -limit (16 std away)
    assert!((v.p_exceed[0] - 0.5).abs() < 1e-15);
    assert!((v.p_exceed[1] - 0.5).abs() < 1e-15);
    assert_eq!(&v.p_exceed[2..], &[0.0, 1.0]);
    assert_eq!(v.exceeded, vec![false, false, false, true]);
    assert_eq!(v.utilisation, vec![1.0, 1.0, 0.8, 2.0]);
    assert_eq!(v.extrapolated, vec![true]); // 2.0 > 1.5
                                            // one std above the limit: Phi(1) = 0.841344746068543 (tables)
    let one = Prediction {
        mean: vec![0.9, 0.0, 0.0, 0.0],
        ..p
    };
    let v1 = one.verdict(&lim).unwrap();
    assert!((v1.p_exceed[0] - 0.841_344_746_068_543).abs() < 1e-14);
    // the lower tail keeps its relative accuracy far out: Phi(-30) = 4.906713927148187e-198
    assert!((normal_cdf(-30.0) / 4.906_713_927_148_187e-198 - 1.0).abs() < 1e-13);
}

#[test]
fn bad_models_and_inputs_are_refused() {
    let (s, outputs, train, scaling) = model(Transform::Paper, 20, 2, 1);
    assert!(s.predict(&[1.0; D_RAW + 1]).is_err());
    let mut nan = raw_points(1);
    nan[0] = f64::NAN;
    assert!(s.predict(&nan).unwrap_err().to_string().contains("NaN"));
    let mut bad = outputs.clone();
    bad[0].sigma = 0.0;
    assert!(IsoRbfSurrogate::new(Transform::Paper, scaling.clone(), &train, 20, &bad).is_err());
    let mut bad = outputs.clone();
    bad[1].support[0] = 20;
    assert!(IsoRbfSurrogate::new(Transform::Paper, scaling.clone(), &train, 20, &bad).is_err());
    assert!(
        IsoRbfSurrogate::new(Transform::Paper, scaling.clone(), &train[1..], 20, &outputs).is_err()
    );
    let mut sc = scaling.clone();
    sc.feature_scale[0] = 0.0;
    assert!(IsoRbfSurrogate::new(Transform::Paper, sc, &train, 20, &outputs).is_err());
    let (sp, ..) = model(physics(), 20, 2, 1);
    let mut neg = raw_points(1);
    neg[0] = -5.0;
    assert!(sp
        .predict(&neg)
        .unwrap_err()
        .to_string()
        .contains("positive radius"));
    let p = s.predict(&raw_points(1)).unwrap();
    let lim = Limits {
        limit: vec![1.0],
        distance_threshold: 1.0,
    };
    assert!(p.verdict(&lim).is_err()); // 1 limit for 2 outputs
}

#[test]
fn the_simd_switch_reads_as_ltd_cores() {
    use crate::dispatch::simd_disabled;
    use std::ffi::OsStr;
    assert!(!simd_disabled(None));
    assert!(!simd_disabled(Some(OsStr::new(""))));
    assert!(!simd_disabled(Some(OsStr::new("0"))));
    for on in ["1", "yes", "true", "00"] {
        assert!(simd_disabled(Some(OsStr::new(on))), "{on}");
    }
}

#[test]
fn the_verdict_is_the_scalar_normal_tail_bit_for_bit_on_every_level() {
    // the exceedance probability, per entry Phi((mu - lim) / s) + Phi((-lim - mu) / s) with
    // libm's erfc, next to the verdict's vectorised erfc on each instruction-set level: means
    // from far inside the limit to far beyond it (every erfc range, both signs), zero stds,
    // and 37 outputs so that the erfc blocks' remainder is taken too
    let mut rng = Lcg(11);
    let (n, m) = (23, 37);
    let lim: Vec<f64> = (0..m).map(|j| 0.5 + 0.1 * j as f64).collect();
    let mut mean = Vec::new();
    let mut std = Vec::new();
    for _ in 0..n {
        for &l in &lim {
            mean.push(l * (4.0 * rng.next() - 2.0));
            let s = l * 10f64.powf(-3.0 * rng.next());
            std.push(if rng.next() < 0.05 { 0.0 } else { s });
        }
    }
    let p = Prediction {
        n,
        m,
        d_raw: 1,
        mean,
        std,
        outside: vec![false; n],
        distance: vec![0.0; n],
    };
    let limits = Limits {
        limit: lim.clone(),
        distance_threshold: 1.0,
    };
    let want: Vec<u64> = (0..n * m)
        .map(|at| {
            let (mu, s, l) = (p.mean[at], p.std[at], lim[at % m]);
            let v = if s > 0.0 {
                (normal_cdf((mu - l) / s) + normal_cdf((-l - mu) / s)).clamp(0.0, 1.0)
            } else if mu.abs() > l {
                1.0
            } else {
                0.0
            };
            v.to_bits()
        })
        .collect();
    let mut tails_hit = 0;
    for level in [dispatch::GENERIC, dispatch::AVX2, dispatch::AVX512] {
        let v = p.verdict_at(level, &limits).unwrap();
        let got: Vec<u64> = v.p_exceed.iter().map(|x| x.to_bits()).collect();
        assert_eq!(got, want, "level {level}");
        tails_hit = v.p_exceed.iter().filter(|&&x| x > 0.0 && x < 1e-10).count();
    }
    assert!(tails_hit > 100, "{tails_hit} far-tail entries");
}
