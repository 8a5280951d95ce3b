//! Times the vectorised kernel exponential against `f64::exp` on one twin call's worth of
//! kernel arguments (8 widths x 18 points x 496 training points).
fn main() {
    let n = 8 * 18 * 496;
    let xs: Vec<f64> = (0..n).map(|i| -((i % 997) as f64) * 0.05).collect();
    let mut buf = xs.clone();
    let reps = 200;
    let t = std::time::Instant::now();
    for _ in 0..reps {
        buf.copy_from_slice(&xs);
        surrogate_core::exp_nonpositive_slice(std::hint::black_box(&mut buf));
    }
    let fast = t.elapsed().as_secs_f64() / reps as f64;
    let t = std::time::Instant::now();
    for _ in 0..reps {
        for (b, &x) in buf.iter_mut().zip(&xs) {
            *b = x.exp();
        }
        std::hint::black_box(&buf);
    }
    let libm = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "{n} values: vectorised {:.1} us, f64::exp {:.1} us",
        fast * 1e6,
        libm * 1e6
    );
}
