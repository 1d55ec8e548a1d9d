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
