//! Times one twin prediction (the model of `benches/common`, which `benches/predict.rs`
//! times too: 18 points, 496 training points, 12 features, 20 outputs on 8 widths) as the
//! minimum and median over batches, which a machine shared with other work disturbs less than
//! criterion's mean. `predict_in` alone and with the EN 14363 verdict. `RAILTWIN_NO_SIMD=1`
//! times the generic code.
use surrogate_core::Workspace;

#[path = "../benches/common/mod.rs"]
mod common;

fn main() {
    let (s, raw, limits) = common::paper_sized_model();
    let mut ws = Workspace::default();
    let (batches, per_batch) = (400, 20);
    let mut time = |with_verdict: bool| {
        let mut per_call: Vec<f64> = (0..batches)
            .map(|_| {
                let t = std::time::Instant::now();
                for _ in 0..per_batch {
                    let p = s.predict_in(&mut ws, std::hint::black_box(&raw)).unwrap();
                    if with_verdict {
                        std::hint::black_box(p.verdict(&limits).unwrap());
                    } else {
                        std::hint::black_box(p);
                    }
                }
                t.elapsed().as_secs_f64() / per_batch as f64 * 1e6
            })
            .collect();
        per_call.sort_by(f64::total_cmp);
        (per_call[0], per_call[batches / 2])
    };
    time(true); // warm-up
    let (min_p, med_p) = time(false);
    let (min_v, med_v) = time(true);
    println!(
        "predict_in: min {min_p:.1} us, median {med_p:.1} us; with verdict: min {min_v:.1} us, \
         median {med_v:.1} us"
    );
}
