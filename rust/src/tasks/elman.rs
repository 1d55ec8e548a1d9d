//! The robot's controller (docs/design.md §4): an Elman network with 7 inputs plus a
//! bias, 5 hidden, 5 context and 2 output neurons, activation `tanh(gain·a)`.
//!
//! Genome order of the 92 weights:
//!
//! | slice  | weights |
//! |--------|---------|
//! | 0..40  | input+bias → hidden, 5 × 8, row j = hidden j, columns = 7 inputs then bias |
//! | 40..65 | context → hidden, 5 × 5 (row = hidden) |
//! | 65..70 | hidden j → context j |
//! | 70..75 | context j → itself |
//! | 75..80 | bias → context |
//! | 80..90 | hidden → output, 2 × 5 (row = output) |
//! | 90..92 | bias → output |
//!
//! Per step: `h = act(W_ih·[x;1] + W_ch·c)`, `c = act(w_hc⊙h + w_cc⊙c + b_c)`,
//! `y = act(W_ho·h + b_o)`. The context starts at 0. Everything lives in fixed
//! arrays: a step allocates nothing.

/// The activation's `tanh`: the hand-written one in [`crate::fastmath`].
pub use crate::fastmath::tanh;

/// Number of sensor inputs (3 lasers, 4 beacon slices).
pub const N_IN: usize = 7;
/// Hidden (and context) neurons.
pub const N_HID: usize = 5;
/// Output neurons (left and right wheel).
pub const N_OUT: usize = 2;
/// Genome length: 40 + 25 + 5 + 5 + 5 + 10 + 2.
pub const N_WEIGHTS: usize = N_HID * (N_IN + 1) + N_HID * N_HID + 3 * N_HID + N_OUT * N_HID + N_OUT;

const IH: usize = 0;
const CH: usize = IH + N_HID * (N_IN + 1);
const HC: usize = CH + N_HID * N_HID;
const CC: usize = HC + N_HID;
const BC: usize = CC + N_HID;
const HO: usize = BC + N_HID;
const BO: usize = HO + N_OUT * N_HID;
const _: () = assert!(BO + N_OUT == N_WEIGHTS && N_WEIGHTS == 92);

/// An Elman network with its weights and its context state.
#[derive(Debug, Clone, Copy)]
pub struct Elman {
    w_ih: [[f64; N_IN + 1]; N_HID],
    w_ch: [[f64; N_HID]; N_HID],
    w_hc: [f64; N_HID],
    w_cc: [f64; N_HID],
    b_c: [f64; N_HID],
    w_ho: [[f64; N_HID]; N_OUT],
    b_o: [f64; N_OUT],
    gain: f64,
    /// Context neurons' activations.
    pub context: [f64; N_HID],
}

impl Elman {
    /// A network from a genome of [`N_WEIGHTS`] numbers (docs/design.md §4 order),
    /// context at 0. `genome` must have exactly `N_WEIGHTS` entries (the task
    /// checks batch widths before calling).
    pub fn new(genome: &[f64], gain: f64) -> Elman {
        assert_eq!(genome.len(), N_WEIGHTS, "an Elman genome has 92 weights");
        let mut n = Elman {
            w_ih: [[0.0; N_IN + 1]; N_HID],
            w_ch: [[0.0; N_HID]; N_HID],
            w_hc: [0.0; N_HID],
            w_cc: [0.0; N_HID],
            b_c: [0.0; N_HID],
            w_ho: [[0.0; N_HID]; N_OUT],
            b_o: [0.0; N_OUT],
            gain,
            context: [0.0; N_HID],
        };
        for j in 0..N_HID {
            n.w_ih[j].copy_from_slice(&genome[IH + j * (N_IN + 1)..IH + (j + 1) * (N_IN + 1)]);
            n.w_ch[j].copy_from_slice(&genome[CH + j * N_HID..CH + (j + 1) * N_HID]);
        }
        n.w_hc.copy_from_slice(&genome[HC..HC + N_HID]);
        n.w_cc.copy_from_slice(&genome[CC..CC + N_HID]);
        n.b_c.copy_from_slice(&genome[BC..BC + N_HID]);
        for o in 0..N_OUT {
            n.w_ho[o].copy_from_slice(&genome[HO + o * N_HID..HO + (o + 1) * N_HID]);
        }
        n.b_o.copy_from_slice(&genome[BO..BO + N_OUT]);
        n
    }

    /// Reset the context to 0.
    pub fn reset(&mut self) {
        self.context = [0.0; N_HID];
    }

    /// One step: inputs in, outputs (each in [-1, 1]) out; updates the context.
    ///
    /// The activations are computed in two batches (the 5 hidden neurons;
    /// then the 5 context and 2 output neurons, which both read only `h`),
    /// padded to an even count so that the compiler runs the `tanh` two
    /// lanes at a time.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, x: &[f64; N_IN]) -> [f64; N_OUT] {
        let mut a = [0.0; N_HID + 1];
        for (j, aj) in a.iter_mut().take(N_HID).enumerate() {
            let w = &self.w_ih[j];
            let mut s = w[N_IN];
            for i in 0..N_IN {
                s += w[i] * x[i];
            }
            let wc = &self.w_ch[j];
            for k in 0..N_HID {
                s += wc[k] * self.context[k];
            }
            *aj = self.gain * s;
        }
        let h = tanh_lanes(a);
        let mut b = [0.0; N_HID + N_OUT + 1];
        for j in 0..N_HID {
            b[j] = self.gain * (self.w_hc[j] * h[j] + self.w_cc[j] * self.context[j] + self.b_c[j]);
        }
        for o in 0..N_OUT {
            let mut s = self.b_o[o];
            for j in 0..N_HID {
                s += self.w_ho[o][j] * h[j];
            }
            b[N_HID + o] = self.gain * s;
        }
        let r = tanh_lanes(b);
        self.context.copy_from_slice(&r[..N_HID]);
        [r[N_HID], r[N_HID + 1]]
    }
}

/// [`Elman`] networks side by side, one per lane: weight `k` of every lane
/// sits in one `[f64; L]` row, so each multiply-add of [`Elman::step`]
/// becomes one vector operation over the lanes. The operations and their
/// order are those of [`Elman::step`] (separate multiply and add, never
/// fused), so every lane gives the same bits as its scalar network.
#[derive(Debug, Clone, Copy)]
pub struct ElmanLanes<const L: usize> {
    /// `w[k][lane]`: weight `k` (genome order) of each lane's network.
    w: [[f64; L]; N_WEIGHTS],
    gain: f64,
    /// Context neurons' activations, `context[j][lane]`.
    pub context: [[f64; L]; N_HID],
}

impl<const L: usize> ElmanLanes<L> {
    /// `L` networks from the genomes `genomes[lane]` (each [`N_WEIGHTS`]
    /// long), context at 0. Not inlined: inlined, LLVM forwarded the
    /// transposed copy back to the genomes and the step read every weight
    /// with a gather from the eight rows (3x slower).
    #[inline(never)]
    pub fn new(genomes: [&[f64]; L], gain: f64) -> ElmanLanes<L> {
        let mut w = [[0.0; L]; N_WEIGHTS];
        for (lane, g) in genomes.iter().enumerate() {
            assert_eq!(g.len(), N_WEIGHTS, "an Elman genome has 92 weights");
            for (k, wk) in w.iter_mut().enumerate() {
                wk[lane] = g[k];
            }
        }
        ElmanLanes {
            w,
            gain,
            context: [[0.0; L]; N_HID],
        }
    }

    /// One step of every lane: `x[i][lane]` in, `y[o][lane]` out.
    #[inline(always)]
    pub fn step(&mut self, x: &[[f64; L]; N_IN]) -> [[f64; L]; N_OUT] {
        let w = &self.w;
        let c = &self.context;
        let g = self.gain;
        let mut a = [[0.0; L]; N_HID];
        for (j, aj) in a.iter_mut().enumerate() {
            let row = IH + j * (N_IN + 1);
            let mut s = w[row + N_IN];
            for i in 0..N_IN {
                for l in 0..L {
                    s[l] += w[row + i][l] * x[i][l];
                }
            }
            for k in 0..N_HID {
                for l in 0..L {
                    s[l] += w[CH + j * N_HID + k][l] * c[k][l];
                }
            }
            for l in 0..L {
                aj[l] = g * s[l];
            }
        }
        let h = tanh_rows(a);
        let mut b = [[0.0; L]; N_HID + N_OUT];
        for j in 0..N_HID {
            for l in 0..L {
                b[j][l] = g * (w[HC + j][l] * h[j][l] + w[CC + j][l] * c[j][l] + w[BC + j][l]);
            }
        }
        for o in 0..N_OUT {
            let mut s = w[BO + o];
            for j in 0..N_HID {
                for l in 0..L {
                    s[l] += w[HO + o * N_HID + j][l] * h[j][l];
                }
            }
            for l in 0..L {
                b[N_HID + o][l] = g * s[l];
            }
        }
        let r = tanh_rows(b);
        self.context.copy_from_slice(&r[..N_HID]);
        [r[N_HID], r[N_HID + 1]]
    }
}

/// [`ElmanLanes::step`] for 8 or 16 lanes in `std::arch` vectors: per row
/// and group of 8 lanes, one `__m512d` (AVX-512) or two `__m256d` (AVX2).
/// Written with intrinsics because LLVM, given the plain lane loops with
/// AVX-512 on, vectorised the loop over the 5 hidden neurons instead
/// (masked gathers of the weights, slower than scalar code). Each function
/// performs exactly the operations of the scalar [`Elman::step`] and
/// [`crate::fastmath::tanh`] (no fused multiply-add), so the bits are the
/// same.
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd {
    use super::{ElmanLanes, BC, BO, CC, CH, HC, HO, IH, N_HID, N_IN, N_OUT};
    use crate::fastmath::{EXPM1_C, LN2_HI, LN2_LO, LOG2E, SHIFT};
    use std::arch::x86_64::*;

    /// The lane step and the activation over a module's primitives (`V`,
    /// `splat`, `load`, `store`, `add`, `sub`, `mul`, `div`, `min`, `and`,
    /// `andnot`, `or`, `xor`, `exp2_bits`, `nan_or`), all compiled for
    /// `$level` (a [`crate::cpu::Level`]).
    macro_rules! kernels {
        ($level:ident) => {
            crate::cpu::simd_copy! { $level:
            /// [`crate::fastmath::tanh`] of every lane of `N` rows of `G`
            /// vectors. All of them go through each stage together: one
            /// row's activation is a chain of about 30 dependent operations
            /// (12 of them the polynomial's), and a row at a time left the
            /// core waiting on the chain (the 8-lane step took 560 ns
            /// instead of 315 ns).
            #[inline]
            unsafe fn tanh_rows<const N: usize, const G: usize>(x: [[V; G]; N]) -> [[V; G]; N] {
                let sign = splat(-0.0);
                let y: [[V; G]; N] = std::array::from_fn(|k| {
                    std::array::from_fn(|g| {
                        mul(splat(2.0), min(andnot(sign, x[k][g]), splat(19.1)))
                    })
                });
                // Cody–Waite reduction of y = n·ln2 + r.
                let t: [[V; G]; N] = std::array::from_fn(|k| {
                    std::array::from_fn(|g| add(mul(y[k][g], splat(LOG2E)), splat(SHIFT)))
                });
                let r: [[V; G]; N] = std::array::from_fn(|k| {
                    std::array::from_fn(|g| {
                        let neg = xor(sub(t[k][g], splat(SHIFT)), sign);
                        add(
                            mul(neg, splat(LN2_LO)),
                            add(mul(neg, splat(LN2_HI)), y[k][g]),
                        )
                    })
                });
                let mut p = [[splat(EXPM1_C[0]); G]; N];
                for &c in &EXPM1_C[1..] {
                    for k in 0..N {
                        for g in 0..G {
                            p[k][g] = add(mul(p[k][g], r[k][g]), splat(c));
                        }
                    }
                }
                std::array::from_fn(|k| {
                    std::array::from_fn(|g| {
                        let scale = exp2_bits(t[k][g]);
                        let q = mul(p[k][g], r[k][g]);
                        let m = add(mul(scale, q), sub(scale, splat(1.0)));
                        let th = div(m, add(m, splat(2.0)));
                        nan_or(x[k][g], or(andnot(sign, th), and(sign, x[k][g])))
                    })
                })
            }
            }

            crate::cpu::simd_copy! { $level:
            /// [`ElmanLanes::step`] of `L` = 8 `G` lanes, `G` vectors of 8
            /// per row: with `G` = 2 the activations of two groups of 8
            /// run through each stage together.
            pub(crate) unsafe fn step<const L: usize, const G: usize>(
                net: &mut ElmanLanes<L>,
                x: &[[f64; L]; N_IN],
            ) -> [[f64; L]; N_OUT] {
                const { assert!(L == 8 * G) };
                let part = |row: &[f64; L], g: usize| -> V {
                    let a: &[f64; 8] = row[8 * g..8 * g + 8].try_into().unwrap();
                    load(a)
                };
                let w = |k: usize, g: usize| part(&net.w[k], g);
                let xs: [[V; G]; N_IN] =
                    std::array::from_fn(|i| std::array::from_fn(|g| part(&x[i], g)));
                let c: [[V; G]; N_HID] =
                    std::array::from_fn(|j| std::array::from_fn(|g| part(&net.context[j], g)));
                let gain = splat(net.gain);
                let a: [[V; G]; N_HID] = std::array::from_fn(|j| {
                    std::array::from_fn(|g| {
                        let row = IH + j * (N_IN + 1);
                        let mut s = w(row + N_IN, g);
                        for i in 0..N_IN {
                            s = add(s, mul(w(row + i, g), xs[i][g]));
                        }
                        for k in 0..N_HID {
                            s = add(s, mul(w(CH + j * N_HID + k, g), c[k][g]));
                        }
                        mul(gain, s)
                    })
                });
                let h = tanh_rows(a);
                // The context's and the outputs' activations, one batch.
                let b: [[V; G]; N_HID + N_OUT] = std::array::from_fn(|j| {
                    std::array::from_fn(|g| {
                        if j < N_HID {
                            let b = add(
                                add(mul(w(HC + j, g), h[j][g]), mul(w(CC + j, g), c[j][g])),
                                w(BC + j, g),
                            );
                            mul(gain, b)
                        } else {
                            let o = j - N_HID;
                            let mut s = w(BO + o, g);
                            for k in 0..N_HID {
                                s = add(s, mul(w(HO + o * N_HID + k, g), h[k][g]));
                            }
                            mul(gain, s)
                        }
                    })
                });
                let r = tanh_rows(b);
                let out = |row: &mut [f64; L], g: usize, v: V| {
                    let a: &mut [f64; 8] = (&mut row[8 * g..8 * g + 8]).try_into().unwrap();
                    store(a, v)
                };
                for j in 0..N_HID {
                    for g in 0..G {
                        out(&mut net.context[j], g, r[j][g]);
                    }
                }
                let mut y = [[0.0; L]; N_OUT];
                for (o, yo) in y.iter_mut().enumerate() {
                    for g in 0..G {
                        out(yo, g, r[N_HID + o][g]);
                    }
                }
                y
            }
            }
        };
    }

    /// One `__m512d` per row.
    pub(crate) mod avx512 {
        use super::*;
        type V = __m512d;
        // SAFETY (all primitives): callers run only where the CPU has the
        // features; pointers come from `&[f64; 8]`.
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn splat(a: f64) -> V {
            _mm512_set1_pd(a)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn load(a: &[f64; 8]) -> V {
            unsafe { _mm512_loadu_pd(a.as_ptr()) }
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn store(out: &mut [f64; 8], v: V) {
            unsafe { _mm512_storeu_pd(out.as_mut_ptr(), v) }
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn add(a: V, b: V) -> V {
            _mm512_add_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn sub(a: V, b: V) -> V {
            _mm512_sub_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn mul(a: V, b: V) -> V {
            _mm512_mul_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn div(a: V, b: V) -> V {
            _mm512_div_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        /// `a.min(b)` for `b` not NaN (minpd returns `b` when `a` is NaN).
        #[inline]
        fn min(a: V, b: V) -> V {
            _mm512_min_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn and(a: V, b: V) -> V {
            _mm512_and_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        /// `!a & b`.
        #[inline]
        fn andnot(a: V, b: V) -> V {
            _mm512_andnot_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn or(a: V, b: V) -> V {
            _mm512_or_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        #[inline]
        fn xor(a: V, b: V) -> V {
            _mm512_xor_pd(a, b)
        }
        }
        crate::cpu::simd_copy! { avx512:
        /// 2^n for the integer n held in the low mantissa bits of `t`.
        #[inline]
        fn exp2_bits(t: V) -> V {
            let n = _mm512_sub_epi64(
                _mm512_castpd_si512(t),
                _mm512_set1_epi64(SHIFT.to_bits() as i64),
            );
            let e = _mm512_slli_epi64::<52>(_mm512_add_epi64(n, _mm512_set1_epi64(1023)));
            _mm512_castsi512_pd(e)
        }
        }
        crate::cpu::simd_copy! { avx512:
        /// `x` where it is NaN, `v` elsewhere.
        #[inline]
        fn nan_or(x: V, v: V) -> V {
            let nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(x, x);
            _mm512_mask_blend_pd(nan, v, x)
        }
        }
        kernels!(avx512);
    }

    /// Two `__m256d` per row.
    pub(crate) mod avx2 {
        use super::*;
        #[derive(Clone, Copy)]
        struct V(__m256d, __m256d);
        macro_rules! both {
            ($f:ident, $a:expr, $b:expr) => {
                V($f($a.0, $b.0), $f($a.1, $b.1))
            };
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn splat(a: f64) -> V {
            V(_mm256_set1_pd(a), _mm256_set1_pd(a))
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn load(a: &[f64; 8]) -> V {
            unsafe {
                V(
                    _mm256_loadu_pd(a.as_ptr()),
                    _mm256_loadu_pd(a.as_ptr().add(4)),
                )
            }
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn store(out: &mut [f64; 8], v: V) {
            unsafe {
                _mm256_storeu_pd(out.as_mut_ptr(), v.0);
                _mm256_storeu_pd(out.as_mut_ptr().add(4), v.1);
            }
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn add(a: V, b: V) -> V {
            both!(_mm256_add_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn sub(a: V, b: V) -> V {
            both!(_mm256_sub_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn mul(a: V, b: V) -> V {
            both!(_mm256_mul_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn div(a: V, b: V) -> V {
            both!(_mm256_div_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        /// `a.min(b)` for `b` not NaN (minpd returns `b` when `a` is NaN).
        #[inline]
        fn min(a: V, b: V) -> V {
            both!(_mm256_min_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn and(a: V, b: V) -> V {
            both!(_mm256_and_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        /// `!a & b`.
        #[inline]
        fn andnot(a: V, b: V) -> V {
            both!(_mm256_andnot_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn or(a: V, b: V) -> V {
            both!(_mm256_or_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        #[inline]
        fn xor(a: V, b: V) -> V {
            both!(_mm256_xor_pd, a, b)
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        /// 2^n for the integer n held in the low mantissa bits of `t`.
        #[inline]
        fn exp2_bits(t: V) -> V {
            let one = |t: __m256d| {
                let n = _mm256_sub_epi64(
                    _mm256_castpd_si256(t),
                    _mm256_set1_epi64x(SHIFT.to_bits() as i64),
                );
                let e = _mm256_slli_epi64::<52>(_mm256_add_epi64(n, _mm256_set1_epi64x(1023)));
                _mm256_castsi256_pd(e)
            };
            V(one(t.0), one(t.1))
        }
        }
        crate::cpu::simd_copy! { avx2_fma:
        /// `x` where it is NaN, `v` elsewhere.
        #[inline]
        fn nan_or(x: V, v: V) -> V {
            let one = |x: __m256d, v: __m256d| {
                _mm256_blendv_pd(v, x, _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x))
            };
            V(one(x.0, v.0), one(x.1, v.1))
        }
        }
        kernels!(avx2_fma);
    }
}

/// [`tanh`] of every entry of `R` rows of `L` lanes (a plain loop the
/// compiler vectorises).
#[inline(always)]
fn tanh_rows<const R: usize, const L: usize>(a: [[f64; L]; R]) -> [[f64; L]; R] {
    let mut out = [[0.0; L]; R];
    for r in 0..R {
        for l in 0..L {
            out[r][l] = tanh(a[r][l]);
        }
    }
    out
}

/// [`tanh`] of every lane (a plain loop the compiler vectorises).
#[inline(always)]
fn tanh_lanes<const N: usize>(a: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = tanh(a[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(a: f64) -> f64 {
        tanh(5.0 * a)
    }

    #[test]
    fn zero_genome_outputs_zero() {
        let mut n = Elman::new(&[0.0; N_WEIGHTS], 5.0);
        let x = [0.3, -1.0, 1.0, 1.0, -1.0, -1.0, -1.0];
        for _ in 0..3 {
            assert_eq!(n.step(&x), [0.0, 0.0]);
            assert_eq!(n.context, [0.0; N_HID]);
        }
    }

    #[test]
    fn bias_to_output_sets_the_outputs() {
        let mut g = [0.0; N_WEIGHTS];
        g[90] = 0.1;
        g[91] = -0.2;
        let mut n = Elman::new(&g, 5.0);
        assert_eq!(n.step(&[0.0; N_IN]), [t(0.1), t(-0.2)]);
    }

    #[test]
    fn lanes_match_the_scalar_network() {
        let mut rng = crate::rng::Rng::new(3);
        let gs: Vec<Vec<f64>> = (0..8)
            .map(|k| {
                let s = [3.0, 0.3][k % 2];
                rng.vec(N_WEIGHTS, -s, s)
            })
            .collect();
        let mut lanes = ElmanLanes::<8>::new(std::array::from_fn(|l| &gs[l][..]), 5.0);
        let mut nets: Vec<Elman> = gs.iter().map(|g| Elman::new(g, 5.0)).collect();
        for _ in 0..50 {
            let x: [[f64; 8]; N_IN] =
                std::array::from_fn(|_| std::array::from_fn(|_| 2.0 * rng.next() - 1.0));
            let y = lanes.step(&x);
            for (l, net) in nets.iter_mut().enumerate() {
                let want = net.step(&std::array::from_fn(|i| x[i][l]));
                assert_eq!([y[0][l], y[1][l]], want);
                assert_eq!(std::array::from_fn(|j| lanes.context[j][l]), net.context);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_kernels_match_the_scalar_network() {
        simd_kernels_match_at::<8, 1>();
        simd_kernels_match_at::<16, 2>();
    }

    /// Each kernel's step of `L` = 8 `G` lanes against `L` scalar networks.
    #[cfg(target_arch = "x86_64")]
    fn simd_kernels_match_at<const L: usize, const G: usize>() {
        use crate::cpu::Level;
        let has = |f: &str| {
            crate::cpu::has(match f {
                "avx512" => Level::Avx512,
                _ => Level::Avx2Fma,
            })
        };
        let mut rng = crate::rng::Rng::new(4);
        for kernel in ["avx512", "avx2"] {
            if !has(kernel) {
                continue;
            }
            let gs: Vec<Vec<f64>> = (0..L)
                .map(|k| {
                    let s = [3.0, 0.3, 1e-3, 30.0][k % 4];
                    rng.vec(N_WEIGHTS, -s, s)
                })
                .collect();
            let mut lanes = ElmanLanes::<L>::new(std::array::from_fn(|l| &gs[l][..]), 5.0);
            let mut nets: Vec<Elman> = gs.iter().map(|g| Elman::new(g, 5.0)).collect();
            for _ in 0..200 {
                let x: [[f64; L]; N_IN] =
                    std::array::from_fn(|_| std::array::from_fn(|_| 2.0 * rng.next() - 1.0));
                // SAFETY: the CPU has the kernel's features (checked above).
                let y = unsafe {
                    match kernel {
                        "avx512" => simd::avx512::step::<L, G>(&mut lanes, &x),
                        _ => simd::avx2::step::<L, G>(&mut lanes, &x),
                    }
                };
                for (l, net) in nets.iter_mut().enumerate() {
                    let want = net.step(&std::array::from_fn(|i| x[i][l]));
                    assert_eq!([y[0][l], y[1][l]], want, "{kernel}, {L} lanes, lane {l}");
                    assert_eq!(std::array::from_fn(|j| lanes.context[j][l]), net.context);
                }
            }
        }
    }

    #[test]
    fn genome_order_by_hand() {
        // Input 2 and the bias feed hidden 3; context 1 feeds hidden 3;
        // hidden 3 feeds context 3 and output 1; context 1 runs on its bias.
        let mut g = [0.0; N_WEIGHTS];
        g[3 * 8 + 2] = 0.4; // input 2 -> hidden 3
        g[3 * 8 + 7] = -0.1; // bias -> hidden 3
        g[40 + 3 * 5 + 1] = 0.7; // context 1 -> hidden 3
        g[65 + 3] = 0.5; // hidden 3 -> context 3
        g[70 + 3] = 0.2; // context 3 -> itself
        g[75 + 1] = 0.3; // bias -> context 1
        g[80 + 5 + 3] = 0.6; // hidden 3 -> output 1 (the right wheel)
        g[90] = 0.05; // bias -> output 0
        let mut n = Elman::new(&g, 5.0);
        let x = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
        let (mut c1, mut c3) = (0.0, 0.0);
        for _ in 0..4 {
            let h3 = t(0.4 * 0.5 - 0.1 + 0.7 * c1);
            c1 = t(0.3);
            c3 = t(0.5 * h3 + 0.2 * c3);
            let y = n.step(&x);
            assert_eq!(y, [t(0.05), t(0.6 * h3)]);
            assert_eq!(n.context, [0.0, c1, 0.0, c3, 0.0]);
        }
    }
}
