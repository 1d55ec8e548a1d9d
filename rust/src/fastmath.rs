//! Hand-written `exp`, `expm1` and `tanh` for the two hot loops that need
//! them: the Matérn kernels of a drift batch ([`crate::drift`], e^(−u)) and
//! the robot's activation tanh(5·a) ([`crate::tasks::elman`]); and
//! [`sin_cos`] for ray casts by angle ([`crate::maze::Maze::raycast`]).
//!
//! Why not libm: its `exp` / `expm1` / `tanh` are a call per element, which
//! blocks vectorisation of the loops around them; they were most of a drift
//! batch and a quarter of a robot step. The three are `#[inline(always)]`
//! and branch-free, so those loops vectorise, and accurate to a few ulp.
//! (`sin_cos` keeps a branch on the quadrant: a branch-free select measured
//! slower in the ray cast, which waits on the result.)
//!
//! The three share one core: a Cody–Waite range reduction
//! x = n·ln2 + r, |r| ≤ ln2/2 (n rounded with the 1.5·2^52 trick, no
//! float-int conversion; fdlibm's two-part ln 2), and the degree-13 Taylor
//! polynomial of e^r − 1 (truncation < 5e-18 relative). The `FMA` const
//! generic fuses the multiply-adds; callers only set it inside a
//! `#[target_feature(enable = "fma")]` function. The plain functions
//! ([`exp_neg`], [`expm1`], [`tanh`]) are unfused: the same bits on every
//! platform.

/// a·b + c, fused when `FMA` (only used where the CPU has it).
#[inline(always)]
pub(crate) fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

pub(crate) const LOG2E: f64 = std::f64::consts::LOG2_E;
/// fdlibm's split of ln 2: the high part has 32 trailing zero bits, so
/// n·LN2_HI is exact.
pub(crate) const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
pub(crate) const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5 · 2^52: adding it rounds to an integer held in the low mantissa bits.
pub(crate) const SHIFT: f64 = 6_755_399_441_055_744.0;

/// Cody–Waite reduction: `(r, 2^n)` with x = n·ln2 + r, |r| ≤ ln2/2. Needs
/// n ∈ [−1022, 1023] (x in about [−708, 709]); callers clamp or bound x.
#[inline(always)]
fn reduce<const FMA: bool>(x: f64) -> (f64, f64) {
    // Round x·log2(e) to the nearest integer n; n sits in the low mantissa
    // bits of `t`.
    let t = madd::<FMA>(x, LOG2E, SHIFT);
    let nf = t - SHIFT;
    let r = madd::<FMA>(-nf, LN2_LO, madd::<FMA>(-nf, LN2_HI, x));
    // 2^n from the integer in t's low bits.
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(n_bits.wrapping_add(1023) << 52);
    (r, scale)
}

/// P(r) = Σ_{k=0}^{12} r^k / (k+1)!, so that e^r − 1 ≈ r·P(r) (Horner).
#[inline(always)]
fn expm1_poly<const FMA: bool>(r: f64) -> f64 {
    let mut p = EXPM1_C[0];
    for &c in &EXPM1_C[1..] {
        p = madd::<FMA>(p, r, c);
    }
    p
}

/// The coefficients of [`expm1_poly`], highest degree first.
pub(crate) const EXPM1_C: [f64; 13] = [
    1.0 / 6_227_020_800.0, // 1/13!
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
];

/// e^(−u) for u ≥ 0, to about 1 ulp; fused when `FMA` (see [`exp_neg`]).
#[inline(always)]
pub fn exp_neg_with<const FMA: bool>(u: f64) -> f64 {
    let (r, scale) = reduce::<FMA>((-u).max(-700.0));
    madd::<FMA>(expm1_poly::<FMA>(r), r, 1.0) * scale
}

/// e^(−u) for u ≥ 0, to about 1 ulp, inlined and branch-free: hand-written
/// because libm's `exp` is a call per element, which kept the drift kernels
/// (most of a drift batch) from vectorising. Arguments beyond 700 return
/// e^(−700) ≈ 1e-304; +∞ too.
#[inline(always)]
pub fn exp_neg(u: f64) -> f64 {
    exp_neg_with::<false>(u)
}

/// e^y − 1 for 0 ≤ y ≤ 700; fused when `FMA` (see [`expm1`]).
#[inline(always)]
pub fn expm1_with<const FMA: bool>(y: f64) -> f64 {
    let (r, s) = reduce::<FMA>(y);
    let q = expm1_poly::<FMA>(r) * r; // e^r − 1
                                      // 2^n (e^r − 1) + (2^n − 1): for n = 0 exactly the polynomial, for n > 0
                                      // both terms are positive (no cancellation).
    madd::<FMA>(s, q, s - 1.0)
}

/// e^y − 1 for 0 ≤ y ≤ 700 (what [`tanh`] needs), to a few ulp, inlined and
/// branch-free: hand-written because libm's `expm1` is a call per element
/// (with `tanh`, a quarter of a robot step). Negative y is not covered (it
/// loses relative accuracy below −ln2/2).
#[inline(always)]
pub fn expm1(y: f64) -> f64 {
    expm1_with::<false>(y)
}

/// tanh(x); fused when `FMA` (see [`tanh`]).
#[inline(always)]
pub fn tanh_with<const FMA: bool>(x: f64) -> f64 {
    let m = expm1_with::<FMA>(2.0 * x.abs().min(19.1));
    let t = (m / (m + 2.0)).copysign(x);
    if x.is_nan() {
        x
    } else {
        t
    }
}

/// `tanh`, inlined and in plain IEEE arithmetic: within 4 ulp of the libm
/// one and the same bits on every platform. Hand-written because libm's
/// `tanh` + `expm1` calls were a quarter of a robot step (the Elman network's
/// activation) and kept its lanes from vectorising. `m / (m + 2)` with
/// `m = e^{2|x|} − 1` from [`expm1`]; |x| is capped at 19.1, where tanh
/// rounds to 1. NaN gives NaN.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    tanh_with::<false>(x)
}

/// fdlibm's split of π/2 (`__ieee754_rem_pio2`, first step): the high part
/// has 33 significant bits, so q·PIO2_1 is exact for |q| < 2^20; the tail
/// is the next 53 bits.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
/// fdlibm's kernel polynomials for sin and cos on [−π/4, π/4].
const SIN_C: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-1,
    8.333_333_333_322_489_461_24e-3,
    -1.984_126_982_985_794_931_34e-4,
    2.755_731_370_707_006_767_89e-6,
    -2.505_076_025_340_686_341_95e-8,
    1.589_690_995_211_550_102_21e-10,
];
const COS_C: [f64; 6] = [
    4.166_666_666_666_660_190_37e-2,
    -1.388_888_888_887_410_957_49e-3,
    2.480_158_728_947_672_941_78e-5,
    -2.755_731_435_139_066_330_35e-7,
    2.087_572_321_298_174_827_90e-9,
    -1.135_964_755_778_819_482_65e-11,
];
/// Beyond this |x| the reduction above loses accuracy: libm's is used.
const SIN_COS_FAST_MAX: f64 = 1e5;

/// `(sin x, cos x)` within about 1 ulp of libm's for |x| < 1e5 (libm's own
/// beyond, and for NaN and infinities; absolute error ≤ 2^-52 near the zeros).
/// fdlibm's method without its tail term: round x·2/π to q (the 1.5·2^52
/// trick), r = (x − q·PIO2_1) − q·PIO2_1T, fdlibm's kernels on r evaluated
/// by Estrin's scheme (a short dependency chain: a ray cast waits on it),
/// the quadrant q mod 4. Why by hand: libm's `sin_cos` is a call of about
/// 24 ns, a fifth of a range-100 ray cast by angle
/// ([`crate::maze::Maze::raycast`]). The robot keeps libm's: its
/// trajectories are the reference bits.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() < SIN_COS_FAST_MAX) {
        return x.sin_cos();
    }
    let qf = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = (x - qf * PIO2_1) - qf * PIO2_1T;
    let z = r * r;
    let (z2, z4) = (z * z, (z * z) * (z * z));
    let estrin = |c: &[f64; 6]| (c[0] + c[1] * z) + z2 * (c[2] + c[3] * z) + z4 * (c[4] + c[5] * z);
    let sin = r + r * z * estrin(&SIN_C);
    let pc = estrin(&COS_C);
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos = w + (((1.0 - w) - hz) + z * z * pc);
    match (qf as i64) & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether the fused variants can be checked here (they run anywhere,
    /// but through a slow software fma without the instruction).
    fn has_fma() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    fn worst_rel(f: impl Fn(f64) -> f64, want: impl Fn(f64) -> f64, xs: &[f64]) -> f64 {
        let mut worst: f64 = 0.0;
        for &x in xs {
            let (a, b) = (f(x), want(x));
            if b != 0.0 {
                worst = worst.max(((a - b) / b).abs());
            } else {
                assert_eq!(a, 0.0, "at {x}");
            }
        }
        worst
    }

    /// Both variants (plain and, where the CPU has it, fused) within `tol`
    /// relative error of `want` on `xs`.
    fn assert_close(
        plain: fn(f64) -> f64,
        fused: fn(f64) -> f64,
        want: fn(f64) -> f64,
        xs: &[f64],
        tol: f64,
    ) {
        let worst = worst_rel(plain, want, xs);
        assert!(worst < tol, "worst relative error {worst:e}");
        if has_fma() {
            let worst = worst_rel(fused, want, xs);
            assert!(worst < tol, "worst relative error (fma) {worst:e}");
        }
    }

    #[test]
    fn exp_neg_matches_std() {
        let us: Vec<f64> = (0..200_000).map(|i| i as f64 * 3.5e-3).collect();
        assert_close(exp_neg, exp_neg_with::<true>, |u| (-u).exp(), &us, 4e-16);
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(1e6) < 1e-300);
        assert!(exp_neg(f64::INFINITY) < 1e-300);
    }

    #[test]
    fn expm1_matches_std() {
        let mut ys: Vec<f64> = (0..200_000).map(|i| i as f64 * 2e-4).collect();
        ys.extend((1..20_000).map(|i| i as f64 * 1e-9));
        ys.extend((0..7_000).map(|i| i as f64 * 0.1));
        assert_close(
            expm1,
            expm1_with::<true>,
            f64::exp_m1,
            &ys,
            4.0 * f64::EPSILON,
        );
        assert_eq!(expm1(0.0), 0.0);
    }

    #[test]
    fn tanh_matches_libm() {
        let mut xs = Vec::new();
        let mut x = -25.0;
        while x < 25.0 {
            xs.extend([x, x * 1e-3, x * 1e-9]);
            x += 0.000_37;
        }
        assert_close(tanh, tanh_with::<true>, f64::tanh, &xs, 4.0 * f64::EPSILON);
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(1e300), 1.0);
        assert_eq!(tanh(-f64::INFINITY), -1.0);
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(-19.2), -1.0);
    }

    #[test]
    fn sin_cos_is_within_an_ulp_of_libm() {
        let mut rng = crate::rng::Rng::new(11);
        let ulp = |v: f64| f64::EPSILON * v.abs().max(f64::MIN_POSITIVE);
        let mut worst = 0.0f64;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            // Error in units of the larger of the value's ulp and 2^-53
            // (near a zero of sin or cos the reduction's absolute error counts).
            for (a, b) in [(s, ls), (c, lc)] {
                let e = (a - b).abs() / ulp(b).max(f64::EPSILON / 2.0);
                worst = worst.max(e);
                assert!(e <= 2.0, "x = {x:e}: {a:e} vs libm {b:e}");
            }
        };
        for _ in 0..200_000 {
            check(std::f64::consts::TAU * rng.next());
            check(200.0 * (rng.next() - 0.5));
            check(1e5 * (2.0 * rng.next() - 1.0));
        }
        for k in -1000..=1000 {
            // Around the multiples of π/2, where the reduction cancels.
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            for d in [0.0, 1e-12, -1e-12, 1e-300] {
                check(x + d);
            }
        }
        for x in [0.0, -0.0, 1e-310, 99_999.9, 1e5, -1e5, 1e300] {
            check(x);
        }
        assert!(worst > 0.0);
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert!(sin_cos(f64::INFINITY).0.is_nan());
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }
}
