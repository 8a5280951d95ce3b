//! The exponential of the RBF kernel, exp(x) for x <= 0, in a form the compiler vectorises.
//!
//! Why not `f64::exp`: the twin evaluates ~10^5 kernel values after every LTD run, and a libm
//! call per value (5-10 ns, never vectorised) would cost more than the rest of the prediction.
//! This is the classic table-driven reduction x = (256 k + j) ln 2 / 256 + r with
//! |r| <= ln 2 / 512, exp(x) = 2^k 2^(j/256) exp(r): exp(r) - 1 by its Taylor series to degree
//! 4 (truncation 3.8e-17 relative), 2^(j/256) from a 256-entry table (a vector gather), 2^k
//! added to the exponent bits: branch-free, every step lane-wise, so a loop over a slice becomes
//! SIMD code. Accuracy about 1 ulp (checked against `f64::exp` in the tests).
//!
//! Why 256 entries: each quadrupling of the table quarters |r| and saves about one polynomial
//! term (a multiply and an add on every value, some 6 % of the AVX-512 kernel loop; 8 entries
//! needed degree 8); the gather costs the same for any table that stays in L1 (2 KiB here). At
//! 1024 entries degree 3 would still miss double precision.

/// Arguments below this are evaluated here: exp(-708) = 3.3e-308 is the smallest value whose
/// 2^k is still a normal number. A kernel weight that small is zero to every sum it enters.
pub const EXP_FLOOR_ARG: f64 = -708.0;

/// log2 of the table length.
const TABLE_BITS: u32 = 8;
/// Entries of the table of 2^(j/256).
const TABLE_LEN: usize = 1 << TABLE_BITS;

/// 256 / ln 2 (LOG2_E scaled by a power of two, so still correctly rounded).
const TABLE_LEN_LOG2E: f64 = std::f64::consts::LOG2_E * TABLE_LEN as f64;
/// ln 2 split as LN2_HI + LN2_LO, LN2_HI with its low 32 mantissa bits zero: n LN2_HI / 256 is
/// exact for |n| < 2^21 (here |n| <= 261 486). The pair is ln 2 to 3e-24.
const LN2_HI: f64 = 0.693_146_705_627_441_4;
const LN2_LO: f64 = 4.749_325_039_031_672_6e-7;
/// ln 2 / 256 in the same two parts (divided by a power of two: exact).
const LN2_HI_TABLE: f64 = LN2_HI / TABLE_LEN as f64;
const LN2_LO_TABLE: f64 = LN2_LO / TABLE_LEN as f64;
/// 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;
/// The biased-exponent field of an f64.
const EXPONENT_MASK: u64 = 0xfff0_0000_0000_0000;

/// 2^(j/256), j = 0..256, each the f64 nearest to the exact value (the tests prove it with
/// integer arithmetic).
const TWO_POW_J: [f64; TABLE_LEN] = [
    1.0,
    1.002_711_275_050_202_5,
    1.005_429_901_112_802_7,
    1.008_155_898_118_417_5,
    1.010_889_286_051_700_5,
    1.013_630_084_951_489_4,
    1.016_378_314_910_953,
    1.019_133_996_077_738,
    1.021_897_148_654_116_6,
    1.024_667_792_897_135_7,
    1.027_445_949_118_763_7,
    1.030_231_637_686_041,
    1.033_024_879_021_228_4,
    1.035_825_693_601_957_2,
    1.038_634_101_961_378_7,
    1.041_450_124_688_316,
    1.044_273_782_427_413_8,
    1.047_105_095_879_289_8,
    1.049_944_085_800_687_2,
    1.052_790_773_004_626_4,
    1.055_645_178_360_557_2,
    1.058_507_322_794_512_8,
    1.061_377_227_289_262,
    1.064_254_912_884_464_5,
    1.067_140_400_676_823_7,
    1.070_033_711_820_241_9,
    1.072_934_867_525_975_6,
    1.075_843_889_062_791,
    1.078_760_797_757_119_9,
    1.081_685_614_993_215_2,
    1.084_618_362_213_309_2,
    1.087_559_060_917_769_7,
    1.090_507_732_665_257_7,
    1.093_464_399_072_885_8,
    1.096_429_081_816_376_9,
    1.099_401_802_630_222,
    1.102_382_583_307_841,
    1.105_371_445_701_741_2,
    1.108_368_411_723_678_7,
    1.111_373_503_344_817_5,
    1.114_386_742_595_892_4,
    1.117_408_151_567_369_3,
    1.120_437_752_409_606_7,
    1.123_475_567_333_02,
    1.126_521_618_608_241_8,
    1.129_575_928_566_288,
    1.132_638_519_598_719_2,
    1.135_709_414_157_805_5,
    1.138_788_634_756_691_6,
    1.141_876_203_969_561_6,
    1.144_972_144_431_804_2,
    1.148_076_478_840_179,
    1.151_189_229_952_982_7,
    1.154_310_420_590_216,
    1.157_440_073_633_751_1,
    1.160_578_212_027_498_8,
    1.163_724_858_777_577_5,
    1.166_880_036_952_481_7,
    1.170_043_769_683_250_2,
    1.173_216_080_163_637_3,
    1.176_396_991_650_281_2,
    1.179_586_527_462_875_8,
    1.182_784_710_984_341,
    1.185_991_565_660_993_8,
    1.189_207_115_002_721,
    1.192_431_382_583_151_2,
    1.195_664_392_039_827_3,
    1.198_906_167_074_380_6,
    1.202_156_731_452_703,
    1.205_416_109_005_123_9,
    1.208_684_323_626_581_6,
    1.211_961_399_276_801_2,
    1.215_247_359_980_469,
    1.218_542_229_827_408_5,
    1.221_846_032_972_757_6,
    1.225_158_793_637_145_5,
    1.228_480_536_106_87,
    1.231_811_284_734_075_9,
    1.235_151_063_936_933_4,
    1.238_499_898_199_816_5,
    1.241_857_812_073_484,
    1.245_224_830_175_258,
    1.248_600_977_189_204_8,
    1.251_986_277_866_316_2,
    1.255_380_757_024_691,
    1.258_784_439_549_716_5,
    1.262_197_350_394_250_7,
    1.265_619_514_578_806_3,
    1.269_050_957_191_733_2,
    1.272_491_703_389_402_8,
    1.275_941_778_396_392,
    1.279_401_207_505_669_3,
    1.282_870_016_078_778_3,
    1.286_348_229_546_025_6,
    1.289_835_873_406_665_7,
    1.293_332_973_229_089_5,
    1.296_839_554_651_009_6,
    1.300_355_643_379_650_6,
    1.303_881_265_191_935_8,
    1.307_416_445_934_677_3,
    1.310_961_211_524_764_4,
    1.314_515_587_949_354_6,
    1.318_079_601_266_064,
    1.321_653_277_603_157_5,
    1.325_236_643_159_741_3,
    1.328_829_724_205_954_4,
    1.332_432_547_083_161_5,
    1.336_045_138_204_145_8,
    1.339_667_524_053_303,
    1.343_299_731_186_835_3,
    1.346_941_786_232_945_8,
    1.350_593_715_892_034_5,
    1.354_255_546_936_892_7,
    1.357_927_306_212_901_1,
    1.361_609_020_638_224_8,
    1.365_300_717_204_012,
    1.369_002_422_974_590_5,
    1.372_714_165_087_668_4,
    1.376_435_970_754_530_2,
    1.380_167_867_260_238,
    1.383_909_881_963_832,
    1.387_662_042_298_529,
    1.391_424_375_771_926_2,
    1.395_196_909_966_200_3,
    1.398_979_672_538_311_2,
    1.402_772_691_220_204_8,
    1.406_575_993_819_015_4,
    1.410_389_608_217_270_7,
    std::f64::consts::SQRT_2,
    1.418_047_884_320_415_2,
    1.421_892_602_169_165_6,
    1.425_747_744_105_494_2,
    1.429_613_338_391_97,
    1.433_489_413_367_789,
    1.437_375_997_448_982_4,
    1.441_273_119_128_625_7,
    1.445_180_806_977_046_7,
    1.449_099_089_642_035,
    1.453_027_995_849_052_6,
    1.456_967_554_401_443_8,
    1.460_917_794_180_647,
    1.464_878_744_146_405_7,
    1.468_850_433_336_981_8,
    1.472_832_890_869_367_5,
    1.476_826_145_939_499_3,
    1.480_830_227_822_471_9,
    1.484_845_165_872_752_4,
    1.488_870_989_524_397,
    1.492_907_728_291_264_8,
    1.496_955_411_767_235_5,
    1.501_014_069_626_425_6,
    1.505_083_731_623_406_5,
    1.509_164_427_593_422_8,
    1.513_256_187_452_609_8,
    1.517_359_041_198_214_7,
    1.521_473_018_908_814_6,
    1.525_598_150_744_538_4,
    1.529_734_466_947_287,
    1.533_881_997_840_956,
    1.538_040_773_831_656_8,
    1.542_210_825_407_940_7,
    1.546_392_183_141_021_4,
    1.550_584_877_685,
    1.554_788_939_777_088_7,
    1.559_004_400_237_837,
    1.563_231_289_971_357_6,
    1.567_469_639_965_553,
    1.571_719_481_292_341_4,
    1.575_980_845_107_886_5,
    1.580_253_762_652_824_6,
    1.584_538_265_252_493_7,
    1.588_834_384_317_164,
    1.593_142_151_342_267,
    1.597_461_597_908_627,
    1.601_792_755_682_693_4,
    1.606_135_656_416_771,
    1.610_490_331_949_254_3,
    1.614_856_814_204_860_7,
    1.619_235_135_194_863_7,
    1.623_625_327_017_328_9,
    1.628_027_421_857_347_8,
    1.632_441_451_987_275,
    1.636_867_449_766_964_4,
    1.641_305_447_644_006_3,
    1.645_755_478_153_965,
    1.650_217_573_920_617_7,
    1.654_691_767_656_194_3,
    1.659_178_092_161_616_2,
    1.663_676_580_326_736_4,
    1.668_187_265_130_582_5,
    1.672_710_179_641_596_6,
    1.677_245_357_017_878_5,
    1.681_792_830_507_429,
    1.686_352_633_448_393_4,
    1.690_924_799_269_305_3,
    1.695_509_361_489_332_6,
    1.700_106_353_718_523_5,
    1.704_715_809_658_051_3,
    1.709_337_763_100_463,
    1.713_972_247_929_926,
    1.718_619_298_122_478,
    1.723_278_947_746_274,
    1.727_951_230_961_837_7,
    1.732_636_182_022_311,
    1.737_333_835_273_706_2,
    1.742_044_225_155_156_4,
    1.746_767_386_199_169,
    1.751_503_353_031_878_2,
    1.756_252_160_373_299_5,
    1.761_013_843_037_584,
    1.765_788_435_933_272_7,
    1.770_575_974_063_554_7,
    1.775_376_492_526_521_2,
    1.780_190_026_515_424_5,
    1.785_016_611_318_935,
    1.789_856_282_321_401,
    1.794_709_075_003_107_2,
    1.799_575_024_940_535_1,
    1.804_454_167_806_624,
    1.809_346_539_371_032,
    1.814_252_175_500_398_9,
    1.819_171_112_158_608_5,
    1.824_103_385_407_053_4,
    1.829_049_031_404_897_3,
    1.834_008_086_409_342_4,
    1.838_980_586_775_893_7,
    1.843_966_568_958_626,
    1.848_966_069_510_450_8,
    1.853_979_125_083_385_5,
    1.859_005_772_428_820_5,
    1.864_046_048_397_789,
    1.869_099_989_941_238_6,
    1.874_167_634_110_3,
    1.879_249_018_056_560_2,
    1.884_344_179_032_334_5,
    1.889_453_154_390_939_2,
    1.894_575_981_586_965_6,
    1.899_712_698_176_555_3,
    1.904_863_341_817_674_1,
    1.910_027_950_270_389_9,
    1.915_206_561_397_147_4,
    1.920_399_213_163_047_4,
    1.925_605_943_636_125,
    1.930_826_790_987_627,
    1.936_061_793_492_294_3,
    1.941_310_989_528_640_5,
    1.946_574_417_579_233_2,
    1.951_852_116_230_978_3,
    1.957_144_124_175_400_2,
    1.962_450_480_208_927_3,
    1.967_771_223_233_175_9,
    1.973_106_392_255_234_3,
    1.978_456_026_387_951,
    1.983_820_164_850_219_4,
    1.989_198_846_967_266_3,
    1.994_592_112_170_940_2,
];

/// 1 / n! for n = 2..=4 (each quotient of exact integers, so correctly rounded).
const INV_FACT_2: f64 = 1.0 / 2.0;
const INV_FACT_3: f64 = 1.0 / 6.0;
const INV_FACT_4: f64 = 1.0 / 24.0;

/// exp(x) for x in [EXP_FLOOR_ARG, 0]; x > 0 is taken as 0 and x < EXP_FLOOR_ARG as
/// EXP_FLOOR_ARG (the kernel arguments -d^2 / (2 sigma^2) are never positive); NaN stays NaN.
#[inline(always)]
pub fn exp_nonpositive(x: f64) -> f64 {
    exp_in_range(x.clamp(EXP_FLOOR_ARG, 0.0))
}

/// [`exp_nonpositive`] of an argument that is never positive, such as a kernel argument
/// gamma d^2 with gamma < 0 <= d^2: the same bits for every x <= 0 (and NaN), with one
/// comparison fewer per value (some 5 % of the kernel loop).
#[inline(always)]
pub(crate) fn exp_nonpositive_arg(x: f64) -> f64 {
    debug_assert!(x <= 0.0 || x.is_nan(), "positive kernel argument {x}");
    // a comparison, not f64::max, so that NaN stays NaN as in `clamp`
    exp_in_range(if x < EXP_FLOOR_ARG { EXP_FLOOR_ARG } else { x })
}

/// exp(x) for x in [EXP_FLOOR_ARG, 0] or NaN.
#[inline(always)]
fn exp_in_range(x: f64) -> f64 {
    // n = round(256 x / ln 2) in [-261 486, 0], held in the low mantissa bits of t
    let t = x * TABLE_LEN_LOG2E + SHIFT;
    let nf = t - SHIFT;
    // both products exact, the first difference exact (Sterbenz): r to about 1e-20 absolute
    let r = (x - nf * LN2_HI_TABLE) - nf * LN2_LO_TABLE;
    // exp(r) - 1, so that the table value is added last and its rounding dominates
    let q = r * (1.0 + r * (INV_FACT_2 + r * (INV_FACT_3 + r * INV_FACT_4)));
    // n = 256 k + j, j in 0..256: the low bits of t's mantissa (t's bits are SHIFT's plus n,
    // and SHIFT's low 51 bits are zero)
    let t_bits = t.to_bits();
    let two_pow_j = TWO_POW_J[(t_bits & (TABLE_LEN as u64 - 1)) as usize];
    // 2^(j/256) exp(r), in [0.998, 2)
    let m = two_pow_j + two_pow_j * q;
    // k << 52: shifting n left by 52 - 8 puts k (n's arithmetic shift by 8) in the exponent
    // field; SHIFT's bits vanish there (its low 20 bits are zero). Adding it to m's exponent
    // multiplies by 2^k exactly while the result stays normal: m < 1 only for j = 0, and
    // k = -1022 only for n >= -261 486, i.e. j >= 146, so the exponent field stays >= 1.
    let scale = (t_bits << (52 - TABLE_BITS)) & EXPONENT_MASK;
    f64::from_bits(m.to_bits().wrapping_add(scale))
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

    /// A non-negative integer as little-endian 64-bit limbs.
    #[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
    struct Big(Vec<u64>);

    impl Big {
        fn mul(&self, other: &Big) -> Big {
            let mut out = vec![0u64; self.0.len() + other.0.len()];
            for (i, &a) in self.0.iter().enumerate() {
                let mut carry = 0u128;
                for (j, &b) in other.0.iter().enumerate() {
                    let v = out[i + j] as u128 + a as u128 * b as u128 + carry;
                    out[i + j] = v as u64;
                    carry = v >> 64;
                }
                out[i + other.0.len()] = carry as u64;
            }
            Big(out).trimmed()
        }

        fn pow2(e: usize) -> Big {
            let mut limbs = vec![0u64; e / 64 + 1];
            limbs[e / 64] = 1 << (e % 64);
            Big(limbs)
        }

        fn trimmed(mut self) -> Big {
            while self.0.len() > 1 && self.0.last() == Some(&0) {
                self.0.pop();
            }
            self
        }

        fn cmp_value(&self, other: &Big) -> std::cmp::Ordering {
            // trimmed: the longer is the larger, else compare from the top limb
            self.0
                .len()
                .cmp(&other.0.len())
                .then_with(|| self.0.iter().rev().cmp(other.0.iter().rev()))
        }
    }

    #[test]
    fn the_table_is_correctly_rounded() {
        // T = M 2^-52 with M in [2^52, 2^53) is the f64 nearest to 2^(j/N), N = TABLE_LEN, iff
        // the exact value lies between the midpoints (2M -+ 1) 2^-53, i.e. iff
        // (2M - 1)^N < 2^(j + 53 N) < (2M + 1)^N, in exact integers (no tie is possible:
        // 2^(j/N) is irrational for 0 < j < N)
        assert_eq!(TWO_POW_J[0], 1.0);
        for (j, &t) in TWO_POW_J.iter().enumerate().skip(1) {
            assert!((1.0..2.0).contains(&t));
            let mantissa = (t.to_bits() & ((1 << 52) - 1)) | (1 << 52);
            let exact = Big::pow2(j + 53 * TABLE_LEN);
            let mut below = Big(vec![2 * mantissa - 1]);
            let mut above = Big(vec![2 * mantissa + 1]);
            for _ in 0..TABLE_BITS {
                below = below.mul(&below);
                above = above.mul(&above);
            }
            assert!(
                below.cmp_value(&exact).is_lt(),
                "2^({j}/{TABLE_LEN}) rounds up from {t}"
            );
            assert!(
                exact.cmp_value(&above).is_lt(),
                "2^({j}/{TABLE_LEN}) rounds down from {t}"
            );
        }
    }

    #[test]
    fn the_big_integers_multiply() {
        let a = Big(vec![u64::MAX, 3]);
        let b = Big(vec![5, 1]);
        // (3 * 2^64 + 2^64 - 1) (2^64 + 5) = 4 * 2^128 + 19 * 2^64 - 5
        assert_eq!(a.mul(&b), Big(vec![u64::MAX - 4, 18, 4]));
        // (2^66 - 1)^2 = 2^132 - 2^67 + 1
        assert!(Big::pow2(131).cmp_value(&a.mul(&a)).is_lt());
        assert!(Big::pow2(132).cmp_value(&a.mul(&a)).is_gt());
        assert_eq!(a.mul(&a).0.len(), 3);
    }

    #[test]
    fn agrees_with_libm_to_two_ulps_over_the_range() {
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = EXP_FLOOR_ARG * (i as f64 / n as f64).powi(3); // dense near 0
            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
        }
        // and uniformly, incommensurate with the reduction's step ln 2 / 256
        let n = 1_000_003;
        for i in 0..=n {
            let x = EXP_FLOOR_ARG * (i as f64 / n as f64);
            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
    }

    #[test]
    fn near_the_reduction_boundaries() {
        // x = (n + 1/2) ln 2 / 256 is where the rounding of n flips (|r| largest, either sign),
        // x = n ln 2 / 256 where r is near zero; n covers every table index j at small, medium
        // and the most negative k, and each point is taken with its neighbours a few ulps away
        let step = std::f64::consts::LN_2 / TABLE_LEN as f64;
        let mut worst = 0;
        let mut checked = 0;
        for k in [0i64, -1, -2, -15, -16, -500, -1021, -1022] {
            for j in 0..TABLE_LEN as i64 {
                let n = TABLE_LEN as i64 * k + j;
                for centre in [(n as f64 + 0.5) * step, n as f64 * step] {
                    let mut x = centre;
                    for _ in 0..4 {
                        x = x.next_down();
                    }
                    for _ in 0..9 {
                        if (EXP_FLOOR_ARG..=0.0).contains(&x) {
                            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
                            checked += 1;
                        }
                        x = x.next_up();
                    }
                }
            }
        }
        assert!(checked > 28_000, "{checked} arguments checked");
        assert!(worst <= 2, "worst error {worst} ulp");
        // and the floor itself, the one place where k = -1022
        assert!(ulps(exp_nonpositive(EXP_FLOOR_ARG), EXP_FLOOR_ARG.exp()) <= 2);
    }

    #[test]
    fn out_of_range_arguments_are_clamped() {
        assert_eq!(exp_nonpositive(1.0), 1.0);
        assert!(ulps(exp_nonpositive(-1e4), EXP_FLOOR_ARG.exp()) <= 2);
        assert!(exp_nonpositive(-1e4) > 0.0 && exp_nonpositive(-1e4) < 1e-307);
        assert!(exp_nonpositive(f64::NAN).is_nan());
        assert_eq!(
            exp_nonpositive(f64::NEG_INFINITY),
            exp_nonpositive(EXP_FLOOR_ARG)
        );
    }

    #[test]
    fn the_kernel_form_is_the_clamped_form() {
        for i in 0..=100_000 {
            let x = -1e-3 * (i as f64).powi(2) / 7.0; // 0 down to -1429, past the floor
            assert_eq!(
                exp_nonpositive_arg(x).to_bits(),
                exp_nonpositive(x).to_bits()
            );
        }
        for x in [
            -0.0,
            f64::NEG_INFINITY,
            EXP_FLOOR_ARG,
            EXP_FLOOR_ARG.next_down(),
        ] {
            assert_eq!(
                exp_nonpositive_arg(x).to_bits(),
                exp_nonpositive(x).to_bits()
            );
        }
        assert!(exp_nonpositive_arg(f64::NAN).is_nan());
    }

    #[test]
    fn the_slice_form_is_the_scalar_form() {
        let mut xs: Vec<f64> = (0..1000).map(|i| -0.37 * i as f64).collect();
        let want: Vec<f64> = xs.iter().map(|&x| exp_nonpositive(x)).collect();
        exp_nonpositive_slice(&mut xs);
        assert_eq!(xs, want);
    }
}
