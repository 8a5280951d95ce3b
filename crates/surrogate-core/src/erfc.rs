//! erfc of many arguments at once with the bits of `libm::erfc`, for the verdict's exceedance
//! probabilities.
//!
//! Why: the verdict takes two erfc per output and point (720 at the twin's 18 wagons and 20
//! outputs), and `libm::erfc` is a scalar call with range branches and two scalar `exp`
//! calls inside, some 25 ns each: about a fifth of the whole prediction. The twin's arguments
//! lie almost all in erfc's tail ranges, |x| in [1.25, 28), where libm computes
//! exp(-z^2 - 0.5625) exp((z - x)(z + x) + R(s)/S(s)) / |x| with s = 1/x^2 and z = |x| with its
//! low 32 bits cleared. This module does the very same IEEE operations in the same order
//! lane by lane with no branch (each range's choice a select), so the compiler vectorises
//! it, and so each result is the one libm gives, bit for bit:
//!
//! - the two rational functions of libm's ranges [1.25, 1/0.35) and [1/0.35, 28) are one
//!   evaluation with the coefficients selected per lane; the second range has one
//!   coefficient fewer in R and in S, padded with 0: its innermost step c + s 0 = c is exact;
//! - `exp` is libm's (FreeBSD's e_exp.c) with its branches as selects: the reduction with
//!   k = 0 gives hi = x - 0 ln2hi = x and lo = 0, exactly what libm's k = 0 branch sets, and
//!   the scaling y 2^k is libm's `scalbn`, one product (k >= -1022) or two (below, first by
//!   2^-969, as scalbn does);
//! - |x| >= 28 (finite) is libm's constant 0 or 2.
//!
//! Every other argument (|x| < 1.25, NaN, infinities) goes to `libm::erfc` itself; the tests
//! compare every lane's bits with it over the whole range.

/// Arguments per block (one AVX-512 vector of f64).
const LANES: usize = 8;

/// erfc coefficients of libm (FreeBSD's s_erf.c), by their bits as libm lists them: R = RA0 +
/// s (RA1 + ...) over S = 1 + s (SA1 + ...) for |x| in [1.25, 1/0.35), the RB / SB pair above;
/// the last entries of RB and SB are the zero padding.
const RA: [f64; 8] = [
    f64::from_bits(0xbf84_3412_600d_6435),
    f64::from_bits(0xbfe6_3416_e4ba_7360),
    f64::from_bits(0xc025_1e04_41b0_e726),
    f64::from_bits(0xc04f_300a_e4cb_a38d),
    f64::from_bits(0xc064_4cb1_8428_2266),
    f64::from_bits(0xc067_135c_ebcc_abb2),
    f64::from_bits(0xc054_5265_57e4_d2f2),
    f64::from_bits(0xc023_a0ef_c69a_c25c),
];
const SA: [f64; 8] = [
    f64::from_bits(0x4033_a6b9_bd70_7687),
    f64::from_bits(0x4061_350c_526a_e721),
    f64::from_bits(0x407b_290d_d58a_1a71),
    f64::from_bits(0x4084_2b19_21ec_2868),
    f64::from_bits(0x407a_d021_5770_0314),
    f64::from_bits(0x405b_28a3_ee48_ae2c),
    f64::from_bits(0x401a_47ef_8e48_4a93),
    f64::from_bits(0xbfae_eff2_ee74_9a62),
];
const RB: [f64; 8] = [
    f64::from_bits(0xbf84_3412_39e8_6f4a),
    f64::from_bits(0xbfe9_93ba_70c2_85de),
    f64::from_bits(0xc031_c209_555f_995a),
    f64::from_bits(0xc064_145d_43c5_ed98),
    f64::from_bits(0xc083_ec88_1375_f228),
    f64::from_bits(0xc090_0461_6a2e_5992),
    f64::from_bits(0xc07e_384e_9bdc_383f),
    0.0,
];
const SB: [f64; 8] = [
    f64::from_bits(0x403e_568b_261d_5190),
    f64::from_bits(0x4074_5cae_221b_9f0a),
    f64::from_bits(0x4098_02eb_189d_5118),
    f64::from_bits(0x40a8_ffb7_688c_246a),
    f64::from_bits(0x40a3_f219_cedf_3be6),
    f64::from_bits(0x407d_a874_e79f_e763),
    f64::from_bits(0xc036_70e2_4271_2d62),
    0.0,
];

/// High words of |x| at libm's range bounds: 1.25, 1/0.35 and 28, and of the infinities.
const HI_1_25: u32 = 0x3ff4_0000;
const HI_1_OVER_035: u32 = 0x4006_db6d;
const HI_28: u32 = 0x403c_0000;
const HI_INF: u32 = 0x7ff0_0000;

/// 2^-1022, libm's `x1p_1022`: erfc(x) for x >= 28 is its square (0), for x <= -28
/// 2 - it (2).
const X1P_1022: f64 = f64::from_bits(0x0010_0000_0000_0000);

/// libm's exp constants (FreeBSD's e_exp.c), by their bits.
const LN2HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
const INVLN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe);
const P1: f64 = f64::from_bits(0x3fc5_5555_5555_553e);
const P2: f64 = f64::from_bits(0xbf66_c16c_16be_bd93);
const P3: f64 = f64::from_bits(0x3f11_566a_af25_de2c);
const P4: f64 = f64::from_bits(0xbebb_bd41_c5d2_6bf1);
const P5: f64 = f64::from_bits(0x3e66_3769_72be_a4d0);
/// libm's exp returns 0 below this (-745.133 219 101 941 108 42).
const EXP_UNDERFLOW: f64 = f64::from_bits(0xc087_4910_d52d_3051);
/// 1.5 2^52: an integer-valued f64 below 2^51 added to it is held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;
/// The exponent field of an f64.
const EXPONENT_MASK: u64 = 0x7ff0_0000_0000_0000;
/// 2^-969: scalbn's first factor for a scale below 2^-1022 (2^-1022 2^53).
const X1P_969: f64 = f64::from_bits(0x0360_0000_0000_0000);

/// `libm::exp(x)` for x <= 708 (NaN excluded: the caller's arguments are finite), and
/// whether x is such (else the lane is redone by libm).
#[inline(always)]
fn exp_lane(x: f64) -> (f64, bool) {
    let hx_signed = (x.to_bits() >> 32) as u32;
    let negative = hx_signed >> 31 != 0;
    let hx = hx_signed & 0x7fff_ffff;
    // libm: k = (INVLN2 x +- 0.5) as i32 for |x| >= 1.5 ln2, +-1 for |x| in (0.5 ln2, 1.5 ln2),
    // 0 below 0.5 ln2 (its hi = x, lo = 0 are what the general formulas give with k = 0). k
    // is held as an f64 (exact: |k| < 2^11): the truncation `as i32` is the same integer as
    // `trunc`, which is one vector instruction where the saturating `as i32` is scalar code
    // (and |INVLN2 x| >= 1.5 there, so trunc never gives -0)
    let k_far = (INVLN2 * x + if negative { -0.5 } else { 0.5 }).trunc();
    let kf = if hx > 0x3fd6_2e42 {
        if hx >= 0x3ff0_a2b2 {
            k_far
        } else if negative {
            -1.0
        } else {
            1.0
        }
    } else {
        0.0
    };
    let hi = x - kf * LN2HI;
    let lo = kf * LN2LO;
    let r = hi - lo;
    let rr = r * r;
    let c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
    let y = 1.0 + (r * c / (2.0 - c) - lo + hi);
    // scalbn(y, k): one factor 2^k, or 2^-969 then 2^(k + 969) below 2^-1022
    let low = kf < -1022.0;
    let first = if low { X1P_969 } else { 1.0 };
    let k2 = if low { kf + 969.0 } else { kf };
    // 2^k2 from the biased exponent k2 + 1023 in [1, 2046]: added to 1.5 2^52 it sits in the
    // low mantissa bits (exact), which the shift moves into the exponent field
    let biased = (k2 + 1023.0 + SHIFT).to_bits();
    let scale = f64::from_bits((biased << 52) & EXPONENT_MASK);
    let scaled = (y * first) * scale;
    // libm: |x| <= 2^-28 gives 1 + x, x below the underflow bound 0
    let e = if hx <= 0x3e30_0000 {
        1.0 + x
    } else if x < EXP_UNDERFLOW {
        0.0
    } else {
        scaled
    };
    (e, x <= 708.0)
}

/// erfc(x) for one lane and whether it is libm's (else the lane is redone by libm).
#[inline(always)]
fn erfc_lane(x: f64) -> (f64, bool) {
    let hx = (x.to_bits() >> 32) as u32;
    let neg = hx >> 31 != 0;
    let ix = hx & 0x7fff_ffff;
    let ax = x.abs();
    let s = 1.0 / (ax * ax);
    let near = ix < HI_1_OVER_035;
    // the range's coefficients, selected per lane (blends of two constants)
    let mut c = [0.0; 8];
    let mut d = [0.0; 8];
    for i in 0..8 {
        c[i] = if near { RA[i] } else { RB[i] };
        d[i] = if near { SA[i] } else { SB[i] };
    }
    let r = c[0]
        + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * (c[5] + s * (c[6] + s * c[7]))))));
    let big_s = 1.0
        + s * (d[0]
            + s * (d[1]
                + s * (d[2] + s * (d[3] + s * (d[4] + s * (d[5] + s * (d[6] + s * d[7])))))));
    let z = f64::from_bits(ax.to_bits() & 0xffff_ffff_0000_0000);
    let (e1, ok1) = exp_lane(-z * z - 0.5625);
    let (e2, ok2) = exp_lane((z - ax) * (z + ax) + r / big_s);
    let tail = e1 * e2 / ax;
    let far = (HI_28..HI_INF).contains(&ix);
    let v = if far {
        if neg {
            2.0 - X1P_1022
        } else {
            X1P_1022 * X1P_1022
        }
    } else if neg {
        2.0 - tail
    } else {
        tail
    };
    let ok = far || ((HI_1_25..HI_28).contains(&ix) && ok1 && ok2);
    (v, ok)
}

/// `xs[i] = libm::erfc(xs[i])` for every element, blocks of [`LANES`] lane by lane, the
/// arguments outside the tail ranges by libm itself (the caller compiles it for its
/// instruction set: see `dispatch::erfc_in_place`).
#[inline(always)]
pub(crate) fn erfc_body(xs: &mut [f64]) {
    let (blocks, rest) = xs.as_chunks_mut::<LANES>();
    for b in blocks {
        let mut v = [0.0; LANES];
        let mut ok = [false; LANES];
        for i in 0..LANES {
            (v[i], ok[i]) = erfc_lane(b[i]);
        }
        for i in 0..LANES {
            b[i] = if ok[i] { v[i] } else { libm::erfc(b[i]) };
        }
    }
    for x in rest {
        let (v, ok) = erfc_lane(*x);
        *x = if ok { v } else { libm::erfc(*x) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erfc of `xs` by [`erfc_body`] next to libm's, bit for bit (NaN as NaN).
    fn check(xs: &[f64]) {
        let mut got = xs.to_vec();
        erfc_body(&mut got);
        for (&x, &g) in xs.iter().zip(&got) {
            let want = libm::erfc(x);
            assert!(
                g.to_bits() == want.to_bits() || (g.is_nan() && want.is_nan()),
                "erfc({x:e}) = {g:e}, libm {want:e}"
            );
        }
    }

    #[test]
    fn the_same_bits_as_libm_over_the_whole_range() {
        // dense over [-30, 30] (both tails, every range and every lane position), with an
        // odd count so that the blocks' remainder is taken too
        let n = 2_000_003;
        let xs: Vec<f64> = (0..n).map(|i| -30.0 + 60.0 * i as f64 / n as f64).collect();
        check(&xs);
        // pseudo-random bit patterns of |x| in [1, 32): every low word, so z != |x| in general
        let mut state = 12_345u64;
        let xs: Vec<f64> = (0..1_000_001)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                let x = 1.0 + 31.0 * ((state >> 11) as f64 / (1u64 << 53) as f64);
                if state >> 63 == 1 {
                    -x
                } else {
                    x
                }
            })
            .collect();
        check(&xs);
    }

    #[test]
    fn the_same_bits_at_the_range_bounds_and_in_the_subnormal_results() {
        let mut xs = Vec::new();
        for hi in [
            HI_1_25,
            HI_1_OVER_035,
            HI_28,
            0x3feb_0000,
            0x3fd0_0000,
            0x3c70_0000,
        ] {
            let bound = f64::from_bits((hi as u64) << 32);
            for centre in [bound, -bound] {
                let mut x = centre;
                for _ in 0..20 {
                    x = x.next_down();
                }
                for _ in 0..41 {
                    xs.push(x);
                    x = x.next_up();
                }
            }
        }
        // erfc(x) is subnormal for x in about [26.55, 27.3] and 0 from 27.3 on: there libm's
        // exp scales in two steps and underflows; each ulp-spaced run around the crossing
        let mut x = 26.0;
        while x < 28.5 {
            xs.push(x);
            x += 1.0 / 4096.0;
        }
        xs.extend([
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
        ]);
        check(&xs);
        // and in every lane of a block
        for lane in 0..LANES {
            let mut block = vec![10.0; LANES];
            block[lane] = 0.5; // a libm lane among vector lanes
            check(&block);
        }
    }

    #[test]
    fn the_libm_exp_is_reproduced_on_its_own() {
        // exp_lane over the arguments erfc gives it, and beyond: both signs, every reduction
        // branch (tiny, |x| < 0.5 ln2, < 1.5 ln2, beyond), the two-step scaling and the
        // underflow to 0
        let mut xs: Vec<f64> = (0..400_001)
            .map(|i| -800.0 + 1500.0 * i as f64 / 400_000.0)
            .collect();
        xs.extend((0..200_001).map(|i| -1.2 + 2.4 * i as f64 / 200_000.0));
        xs.extend([1e-9, -1e-9, 3e-9, -3e-9, 0.0, -0.0, 1e-300]);
        for x in xs {
            let (e, ok) = exp_lane(x);
            if ok {
                assert_eq!(e.to_bits(), libm::exp(x).to_bits(), "exp({x:e})");
            } else {
                assert!(x > 708.0);
            }
        }
    }
}
