//! The exponential of the RBF kernel, exp(x) for x <= 0, in a form the compiler vectorises.
//!
//! Why not `f64::exp`: the twin evaluates ~10^5 kernel values after every LTD run, and a libm
//! call per value (5-10 ns, never vectorised) would cost more than the rest of the prediction.
//! This is the classic table-driven reduction x = (8 k + j) ln 2 / 8 + r with |r| <= ln 2 / 16,
//! exp(x) = 2^k 2^(j/8) exp(r): exp(r) by its Taylor series to degree 8 (truncation 1.5e-18
//! relative), 2^(j/8) from an 8-entry table (a vector gather), 2^k built in the exponent bits:
//! branch-free, every step lane-wise, so a loop over a slice becomes SIMD code. Accuracy about
//! 1 ulp (checked against `f64::exp` in the tests).

/// Arguments below this are evaluated here: exp(-708) = 3.3e-308 is the smallest value whose
/// 2^k is still a normal number. A kernel weight that small is zero to every sum it enters.
pub const EXP_FLOOR_ARG: f64 = -708.0;

/// 8 / ln 2.
const EIGHT_LOG2E: f64 = 11.541_560_327_111_707;
/// ln 2 / 8 split so that n * LN2_8_HI is exact for |n| < 2^21 (its low 32 bits are zero).
const LN2_8_HI: f64 = 0.086_643_338_203_430_18;
const LN2_8_LO: f64 = 5.936_656_298_789_591e-8;
/// 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// 2^(j/8), j = 0..8, correctly rounded.
const TWO_POW_J8: [f64; 8] = [
    1.0,
    1.090_507_732_665_257_7,
    1.189_207_115_002_721,
    1.296_839_554_651_009_6,
    std::f64::consts::SQRT_2,
    1.542_210_825_407_940_7,
    1.681_792_830_507_429,
    1.834_008_086_409_342_4,
];

/// 1 / n! for n = 0..=8 (each quotient of exact integers, so correctly rounded).
const INV_FACT: [f64; 9] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
];

/// exp(x) for x in [EXP_FLOOR_ARG, 0]; x > 0 is taken as 0 and x < EXP_FLOOR_ARG as
/// EXP_FLOOR_ARG (the kernel arguments -d^2 / (2 sigma^2) are never positive); NaN stays NaN.
#[inline(always)]
pub fn exp_nonpositive(x: f64) -> f64 {
    let x = x.clamp(EXP_FLOOR_ARG, 0.0);
    let t = x * EIGHT_LOG2E + SHIFT;
    let nf = t - SHIFT; // round(8 x / ln 2), in [-8171, 0]
    let n = (t.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    let r = (x - nf * LN2_8_HI) - nf * LN2_8_LO;
    let mut p = INV_FACT[8];
    for c in INV_FACT[..8].iter().rev() {
        p = p * r + c;
    }
    // n = 8 k + j with j in 0..8 (two's complement: the low bits and an arithmetic shift);
    // k + 1023 in [1, 1023], a normal number's biased exponent
    let j = (n & 7) as usize;
    let k = n >> 3;
    f64::from_bits(((k + 1023) as u64) << 52) * (TWO_POW_J8[j] * p)
}

/// `xs[i] = exp(xs[i])` for every element (see [`exp_nonpositive`]).
#[inline(always)]
pub fn exp_nonpositive_slice(xs: &mut [f64]) {
    for v in xs.iter_mut() {
        *v = exp_nonpositive(*v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn agrees_with_libm_to_two_ulps_over_the_range() {
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = EXP_FLOOR_ARG * (i as f64 / n as f64).powi(3); // dense near 0
            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
    }

    #[test]
    fn near_the_reduction_boundaries() {
        // x = (k + 1/2) ln 2 is where the rounding of k flips: both sides must agree
        for k in [-1000.0, -500.5, -20.0, -1.0, -0.5] {
            for dx in [-1e-12, 0.0, 1e-12] {
                let x: f64 = (k + 0.5) * std::f64::consts::LN_2 + dx;
                if (EXP_FLOOR_ARG..=0.0).contains(&x) {
                    assert!(ulps(exp_nonpositive(x), x.exp()) <= 2, "x = {x}");
                }
            }
        }
    }

    #[test]
    fn out_of_range_arguments_are_clamped() {
        assert_eq!(exp_nonpositive(1.0), 1.0);
        assert!(ulps(exp_nonpositive(-1e4), EXP_FLOOR_ARG.exp()) <= 2);
        assert!(exp_nonpositive(-1e4) > 0.0 && exp_nonpositive(-1e4) < 1e-307);
        assert!(exp_nonpositive(f64::NAN).is_nan());
    }

    #[test]
    fn the_slice_form_is_the_scalar_form() {
        let mut xs: Vec<f64> = (0..1000).map(|i| -0.37 * i as f64).collect();
        let want: Vec<f64> = xs.iter().map(|&x| exp_nonpositive(x)).collect();
        exp_nonpositive_slice(&mut xs);
        assert_eq!(xs, want);
    }
}
