//! User selection drift of a batch (paper §3, docs/design.md §6 step 4).
//!
//! [`ProjectionGp`] is the mean of the projection model T̂: two GP regressions
//! (genome → each t-SNE coordinate) with an isotropic Matérn ν = 3/2 kernel,
//! exported from a fit done elsewhere (scikit-learn) as plain numbers: the
//! training genomes, α = (K + σ_n² I)⁻¹ (y − ȳ) per coordinate, the constant
//! mean ȳ, the signal variance σ² and the length scale l of each coordinate.
//!
//! ```text
//! T̂_c(x) = ȳ_c + σ_c² Σ_i α_ci k(‖x − x_i‖ / l_c),   k(u) = (1 + √3 u) e^(−√3 u)
//! ```
//!
//! Both coordinates share one distance matrix (computed as
//! ‖x‖² + ‖x_i‖² − 2 x·x_i by a dgemm, on genomes centred at the training
//! mean to keep the cancellation small); only the kernels differ.
//!
//! [`DriftModel`] adds the archive's t-SNE coordinates split into selected S
//! and deselected S̄: δ_S = min_{s∈S} ‖T̂(x) − s‖, δ_S̄ likewise, and
//! d(x) = δ_S / (δ_S + δ_S̄) ∈ [0, 1]; d = 0.5 when both distances are 0.
//!
//! Every row of a batch is computed on its own (the same numbers whether it
//! is scored alone or in a batch, on one thread or many).

use rayon::prelude::*;

use crate::error::invalid;
/// e^(−u) for u ≥ 0: the hand-written one in [`crate::fastmath`].
pub use crate::fastmath::exp_neg;
use crate::fastmath::{exp_neg_with, madd};
use crate::Result;

/// Rows per block: one dgemm per block, blocks run in parallel.
const BLOCK: usize = 32;
/// Below this much work (batch rows × training points × dims) a batch runs on
/// the calling thread: waking the pool costs more than it saves.
const PARALLEL_WORK: usize = 1_000_000;

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// The GP mean of the projection model T̂ (genome → 2-D).
#[derive(Debug, Clone)]
pub struct ProjectionGp {
    n: usize,
    m: usize,
    /// Training genomes minus `center`, row-major m × n.
    x: Vec<f64>,
    center: Vec<f64>,
    /// ‖x_i − center‖² per training row.
    x_sq: Vec<f64>,
    alpha: [Vec<f64>; 2],
    y_mean: [f64; 2],
    signal_variance: [f64; 2],
    length_scale: [f64; 2],
}

fn check_finite(v: &[f64], name: &str) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => invalid(format!(
            "{name} must be finite; found {} at index {i}",
            v[i]
        )),
        None => Ok(()),
    }
}

impl ProjectionGp {
    /// `x`: training genomes, row-major m × `n`; `alpha`: one weight vector
    /// of length m per coordinate.
    pub fn new(
        x: &[f64],
        n: usize,
        alpha: [Vec<f64>; 2],
        y_mean: [f64; 2],
        signal_variance: [f64; 2],
        length_scale: [f64; 2],
    ) -> Result<Self> {
        if n == 0 {
            return invalid("genomes must have at least one dimension");
        }
        if x.is_empty() || !x.len().is_multiple_of(n) {
            return invalid(format!(
                "training genomes: {} numbers do not form rows of {n}",
                x.len()
            ));
        }
        let m = x.len() / n;
        check_finite(x, "training genomes")?;
        for (c, a) in alpha.iter().enumerate() {
            if a.len() != m {
                return invalid(format!(
                    "alpha of coordinate {c} has {} entries, expected {m} (one per training genome)",
                    a.len()
                ));
            }
            check_finite(a, "alpha")?;
        }
        check_finite(&y_mean, "y_mean")?;
        for c in 0..2 {
            if !(signal_variance[c].is_finite() && signal_variance[c] > 0.0) {
                return invalid(format!(
                    "signal variance must be finite and > 0, got {}",
                    signal_variance[c]
                ));
            }
            if !(length_scale[c].is_finite() && length_scale[c] > 0.0) {
                return invalid(format!(
                    "length scale must be finite and > 0, got {}",
                    length_scale[c]
                ));
            }
        }
        let mut center = vec![0.0; n];
        for row in x.chunks_exact(n) {
            for (c, v) in center.iter_mut().zip(row) {
                *c += v;
            }
        }
        for c in center.iter_mut() {
            *c /= m as f64;
        }
        let mut xc = Vec::with_capacity(x.len());
        for row in x.chunks_exact(n) {
            xc.extend(row.iter().zip(&center).map(|(v, c)| v - c));
        }
        let x_sq = xc.chunks_exact(n).map(|r| dot(r, r)).collect();
        Ok(ProjectionGp {
            n,
            m,
            x: xc,
            center,
            x_sq,
            alpha,
            y_mean,
            signal_variance,
            length_scale,
        })
    }

    /// Genome dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of training genomes.
    pub fn len(&self) -> usize {
        self.m
    }

    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    fn check_batch(&self, batch: &[f64]) -> Result<usize> {
        if !batch.len().is_multiple_of(self.n) {
            return invalid(format!(
                "solutions: {} numbers do not form rows of {}",
                batch.len(),
                self.n
            ));
        }
        check_finite(batch, "solutions")?;
        Ok(batch.len() / self.n)
    }

    /// T̂ of every row of `batch` (row-major k × n).
    pub fn predict(&self, batch: &[f64]) -> Result<Vec<[f64; 2]>> {
        let k = self.check_batch(batch)?;
        let mut out = vec![[0.0; 2]; k];
        let work = k.saturating_mul(self.m).saturating_mul(self.n);
        let threads = crate::parallel::num_threads();
        if work >= PARALLEL_WORK && threads > 1 && k > 1 {
            // Enough blocks for every thread: a batch of 32 against 10 000
            // training points is one block's worth of rows but 2 ms of work.
            // Each row's numbers do not depend on its block (the rows are
            // independent, tested), so neither do the results.
            let rows = k.div_ceil(threads).clamp(1, BLOCK);
            crate::parallel::install(|| {
                out.par_chunks_mut(rows)
                    .zip(batch.par_chunks(rows * self.n))
                    .for_each(|(o, b)| self.predict_block(b, o));
            });
        } else {
            let block_len = BLOCK * self.n;
            for (o, b) in out.chunks_mut(BLOCK).zip(batch.chunks(block_len)) {
                self.predict_block(b, o);
            }
        }
        Ok(out)
    }

    /// One block of at most `BLOCK` rows: a dgemm for the cross products,
    /// then the two kernels and their weighted sums per row.
    fn predict_block(&self, batch: &[f64], out: &mut [[f64; 2]]) {
        let (n, m) = (self.n, self.m);
        let rows = out.len();
        let mut b = Vec::with_capacity(batch.len());
        for row in batch.chunks_exact(n) {
            b.extend(row.iter().zip(&self.center).map(|(v, c)| v - c));
        }
        let mut g = vec![0.0; rows * m];
        // SAFETY: b is rows × n, self.x is m × n (read as its transpose,
        // n × m), g is rows × m; all row-major with the strides given.
        unsafe {
            matrixmultiply::dgemm(
                rows,
                n,
                m,
                1.0,
                b.as_ptr(),
                n as isize,
                1,
                self.x.as_ptr(),
                1,
                n as isize,
                0.0,
                g.as_mut_ptr(),
                m as isize,
                1,
            );
        }
        let s = [SQRT3 / self.length_scale[0], SQRT3 / self.length_scale[1]];
        let mut k0 = vec![0.0; m];
        let mut k1 = vec![0.0; m];
        for (i, o) in out.iter_mut().enumerate() {
            let bi = &b[i * n..(i + 1) * n];
            let b_sq = dot(bi, bi);
            if !b_sq.is_finite() {
                // So far from every training genome (|b| > 1e154) that each
                // kernel value is exactly 0 in f64; computing them would
                // give inf - inf = NaN.
                *o = self.y_mean;
                continue;
            }
            let gi = &g[i * m..(i + 1) * m];
            let row = KernelRow {
                b_sq,
                x_sq: &self.x_sq,
                g: gi,
                s,
            };
            kernel_row(row, &mut k0, &mut k1);
            o[0] = self.y_mean[0] + self.signal_variance[0] * dot(&k0, &self.alpha[0]);
            o[1] = self.y_mean[1] + self.signal_variance[1] * dot(&k1, &self.alpha[1]);
        }
    }
}

/// The drift model: T̂ plus the archive's t-SNE coordinates split by the
/// user's selection.
#[derive(Debug, Clone)]
pub struct DriftModel {
    gp: ProjectionGp,
    selected: Points,
    deselected: Points,
}

impl DriftModel {
    /// `coords[i]` is the t-SNE coordinate of archive member i and
    /// `selected[i]` whether the user selected it. Both S and S̄ must be
    /// non-empty (the drift is undefined otherwise).
    pub fn new(gp: ProjectionGp, coords: &[[f64; 2]], selected: &[bool]) -> Result<Self> {
        if coords.len() != selected.len() {
            return invalid(format!(
                "coords has {} rows but the selection mask has {} entries",
                coords.len(),
                selected.len()
            ));
        }
        let flat: Vec<f64> = coords.iter().flatten().copied().collect();
        check_finite(&flat, "coords")?;
        let pick = |want: bool| {
            Points::new(
                coords
                    .iter()
                    .zip(selected)
                    .filter(move |(_, &m)| m == want)
                    .map(|(c, _)| *c),
            )
        };
        let (s, d) = (pick(true), pick(false));
        if s.is_empty() {
            return invalid("the selection is empty: at least one member must be selected");
        }
        if d.is_empty() {
            return invalid("the selection holds every member: at least one must be deselected");
        }
        Ok(DriftModel {
            gp,
            selected: s,
            deselected: d,
        })
    }

    pub fn projection(&self) -> &ProjectionGp {
        &self.gp
    }

    /// T̂ of every row of `batch`.
    pub fn predict(&self, batch: &[f64]) -> Result<Vec<[f64; 2]>> {
        self.gp.predict(batch)
    }

    /// d(x) of every row of `batch` (row-major k × n).
    pub fn drift(&self, batch: &[f64]) -> Result<Vec<f64>> {
        let p = self.gp.predict(batch)?;
        Ok(self.drift_of_points(&p))
    }

    /// d of points already in similarity space.
    pub fn drift_of_points(&self, points: &[[f64; 2]]) -> Vec<f64> {
        points
            .iter()
            .map(|p| {
                let ds = self.selected.nearest(p);
                let dd = self.deselected.nearest(p);
                drift_value(ds, dd)
            })
            .collect()
    }
}

/// δ_S / (δ_S + δ_S̄), 0.5 when both are 0.
pub fn drift_value(ds: f64, dd: f64) -> f64 {
    let t = ds + dd;
    if t > 0.0 {
        ds / t
    } else {
        0.5
    }
}

/// Points in similarity space, stored as two coordinate arrays.
#[derive(Debug, Clone)]
struct Points {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Points {
    fn new(p: impl Iterator<Item = [f64; 2]>) -> Self {
        let (x, y) = p.map(|q| (q[0], q[1])).unzip();
        Points { x, y }
    }

    fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Distance from `p` to the nearest point (the set is non-empty). Eight
    /// independent running minima so the loop vectorises.
    fn nearest(&self, p: &[f64; 2]) -> f64 {
        let mut best = [f64::INFINITY; 8];
        let cx = self.x.chunks_exact(8);
        let cy = self.y.chunks_exact(8);
        let (rx, ry) = (cx.remainder(), cy.remainder());
        for (xs, ys) in cx.zip(cy) {
            for l in 0..8 {
                let dx = p[0] - xs[l];
                let dy = p[1] - ys[l];
                let d = dx * dx + dy * dy;
                best[l] = if d < best[l] { d } else { best[l] };
            }
        }
        let mut b = best.iter().copied().fold(f64::INFINITY, f64::min);
        for (x, y) in rx.iter().zip(ry) {
            let dx = p[0] - x;
            let dy = p[1] - y;
            b = b.min(dx * dx + dy * dy);
        }
        b.sqrt()
    }
}

/// Dot product with eight independent accumulators (vectorises).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// One batch row's inputs to [`kernel_row`]: its squared norm `b_sq`, the
/// training rows' squared norms `x_sq`, the cross products `g` and the two
/// inverse length scales `s` (times √3).
#[derive(Clone, Copy)]
struct KernelRow<'a> {
    b_sq: f64,
    x_sq: &'a [f64],
    g: &'a [f64],
    s: [f64; 2],
}

/// Matérn 3/2 kernels of one batch row against every training row, both
/// coordinates: `k_c[j] = (1 + u)e^(−u)`, u = s_c ‖x − x_j‖, from the cross
/// products `g` and squared norms.
#[inline(always)]
fn kernel_row_impl<const FMA: bool>(row: KernelRow<'_>, k0: &mut [f64], k1: &mut [f64]) {
    let KernelRow { b_sq, x_sq, g, s } = row;
    for (((k0j, k1j), &xs), &gj) in k0.iter_mut().zip(k1.iter_mut()).zip(x_sq).zip(g) {
        let r2 = madd::<FMA>(-2.0, gj, b_sq + xs).max(0.0);
        let r = r2.sqrt();
        let u0 = r * s[0];
        let u1 = r * s[1];
        let e0 = exp_neg_with::<FMA>(u0);
        let e1 = exp_neg_with::<FMA>(u1);
        *k0j = madd::<FMA>(u0, e0, e0);
        *k1j = madd::<FMA>(u1, e1, e1);
    }
}

/// The fused kernel compiled for a target feature set (one function per set).
macro_rules! kernel_row_for {
    ($name:ident, $level:ident) => {
        crate::cpu::simd_copy! { $level:
        unsafe fn $name(row: KernelRow<'_>, k0: &mut [f64], k1: &mut [f64]) {
            kernel_row_impl::<true>(row, k0, k1)
        }
        }
    };
}

kernel_row_for!(kernel_row_avx512, avx512);
kernel_row_for!(kernel_row_avx2, avx2_fma);

/// The widest of the variants this CPU runs (detected once per call; the
/// detection is cached by std).
fn kernel_row(row: KernelRow<'_>, k0: &mut [f64], k1: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::cpu::{has, Level};
        if has(Level::Avx512) {
            // SAFETY: the CPU has AVX-512 and FMA.
            unsafe { kernel_row_avx512(row, k0, k1) };
            return;
        }
        if has(Level::Avx2Fma) {
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe { kernel_row_avx2(row, k0, k1) };
            return;
        }
    }
    kernel_row_impl::<false>(row, k0, k1)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::rng::Rng;

    fn matern(r: f64, l: f64) -> f64 {
        let u = SQRT3 * r / l;
        (1.0 + u) * (-u).exp()
    }

    /// The GP mean computed the slow, direct way.
    fn naive(
        x: &[f64],
        n: usize,
        alpha: &[Vec<f64>; 2],
        ym: [f64; 2],
        sv: [f64; 2],
        ls: [f64; 2],
        q: &[f64],
    ) -> [f64; 2] {
        let mut out = ym;
        for (i, row) in x.chunks_exact(n).enumerate() {
            let r = row
                .iter()
                .zip(q)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            for c in 0..2 {
                out[c] += sv[c] * alpha[c][i] * matern(r, ls[c]);
            }
        }
        out
    }

    fn model(rng: &mut Rng, m: usize, n: usize) -> (Vec<f64>, [Vec<f64>; 2], ProjectionGp) {
        let x = rng.vec(m * n, -1.0, 1.0);
        let alpha = [rng.vec(m, -2.0, 2.0), rng.vec(m, -2.0, 2.0)];
        let gp =
            ProjectionGp::new(&x, n, alpha.clone(), [0.5, -1.0], [30.0, 20.0], [1.7, 2.3]).unwrap();
        (x, alpha, gp)
    }

    #[test]
    fn predict_matches_direct_sum() {
        let mut rng = Rng::new(7);
        let (m, n) = (150, 23);
        let (x, alpha, gp) = model(&mut rng, m, n);
        let mut q = rng.vec(40 * n, -1.2, 1.2);
        q[..n].copy_from_slice(&x[..n]); // a training point itself
        let p = gp.predict(&q).unwrap();
        for (row, got) in q.chunks_exact(n).zip(&p) {
            let want = naive(&x, n, &alpha, [0.5, -1.0], [30.0, 20.0], [1.7, 2.3], row);
            for c in 0..2 {
                assert!(
                    (got[c] - want[c]).abs() < 1e-10 * (1.0 + want[c].abs()),
                    "{got:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn rows_are_independent_of_the_batch_and_threads() {
        let mut rng = Rng::new(11);
        let (m, n) = (400, 92);
        let (_, _, gp) = model(&mut rng, m, n);
        let q = rng.vec(200 * n, -1.0, 1.0); // 200·400·92 > PARALLEL_WORK
        let all = gp.predict(&q).unwrap();
        for (i, row) in q.chunks_exact(n).enumerate().step_by(17) {
            let one = gp.predict(row).unwrap();
            assert_eq!(one[0], all[i]);
        }
        for threads in [1, 2, 3] {
            let got = crate::parallel::with_threads(threads, || gp.predict(&q).unwrap());
            assert_eq!(got, all, "{threads} threads");
        }
        // A batch of 32 (one block) is split across the threads when the
        // training set makes it enough work: 32·400·92 > PARALLEL_WORK.
        let small = &q[..32 * n];
        let one = crate::parallel::with_threads(1, || gp.predict(small).unwrap());
        assert_eq!(one, all[..32].to_vec());
        for threads in [2, 3, 5] {
            let got = crate::parallel::with_threads(threads, || gp.predict(small).unwrap());
            assert_eq!(got, one, "{threads} threads");
        }
    }

    #[test]
    fn nearest_is_the_plain_minimum() {
        // Sets of 1 to 20 points: the eight-lane loop and its remainder.
        let mut rng = Rng::new(13);
        for m in 1..=20 {
            let pts: Vec<[f64; 2]> = (0..m)
                .map(|_| [rng.next() * 10.0 - 5.0, rng.next() * 10.0 - 5.0])
                .collect();
            let set = Points::new(pts.iter().copied());
            for _ in 0..50 {
                let q = [rng.next() * 14.0 - 7.0, rng.next() * 14.0 - 7.0];
                let want = pts
                    .iter()
                    .map(|p| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                let got = set.nearest(&q);
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want),
                    "{m}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn drift_is_zero_on_selected_one_on_deselected() {
        let mut rng = Rng::new(3);
        let (_, _, gp) = model(&mut rng, 20, 4);
        let coords: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, (i * i) as f64]).collect();
        let sel = [true, true, false, false, true, false];
        let dm = DriftModel::new(gp, &coords, &sel).unwrap();
        let d = dm.drift_of_points(&coords);
        for (di, s) in d.iter().zip(sel) {
            assert_eq!(*di, if s { 0.0 } else { 1.0 });
        }
        // On the line between a selected (0, 0) and a deselected (10, 0).
        let (_, _, gp2) = model(&mut rng, 20, 4);
        let line = DriftModel::new(gp2, &[[0.0, 0.0], [10.0, 0.0]], &[true, false]).unwrap();
        let d = line.drift_of_points(&[[5.0, 0.0], [2.0, 0.0], [-3.0, 0.0]]);
        assert!(
            (d[0] - 0.5).abs() < 1e-15 && (d[1] - 0.2).abs() < 1e-15,
            "{d:?}"
        );
        assert!((d[2] - 3.0 / 16.0).abs() < 1e-15, "{d:?}");
        assert_eq!(drift_value(0.0, 0.0), 0.5);
        let q = rng.vec(30 * 4, -3.0, 3.0);
        for v in dm.drift(&q).unwrap() {
            assert!((0.0..=1.0).contains(&v));
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut rng = Rng::new(5);
        let (_, _, gp) = model(&mut rng, 10, 3);
        assert!(gp.predict(&[0.0; 4]).is_err());
        assert!(gp.predict(&[0.0, f64::NAN, 0.0]).is_err());
        assert!(gp.predict(&[]).unwrap().is_empty());
        let c = [[0.0, 0.0], [1.0, 1.0]];
        assert!(DriftModel::new(gp.clone(), &c, &[true, true]).is_err());
        assert!(DriftModel::new(gp.clone(), &c, &[false, false]).is_err());
        assert!(DriftModel::new(gp.clone(), &c, &[true]).is_err());
        let x = vec![0.0; 6];
        // (dim, alpha, length scales): alpha of another length, a zero length scale, a dim
        // that does not divide the genomes
        let cases = [
            (3, [vec![0.0; 2], vec![0.0; 3]], [1.0; 2]),
            (3, [vec![0.0; 2], vec![0.0; 2]], [0.0, 1.0]),
            (4, [vec![0.0; 2], vec![0.0; 2]], [1.0; 2]),
        ];
        for (dim, alpha, length) in cases {
            assert!(ProjectionGp::new(&x, dim, alpha, [0.0; 2], [1.0; 2], length).is_err());
        }
    }
}
