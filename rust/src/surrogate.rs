//! Batch prediction of a fitted Gaussian process: the surrogate SAIL
//! illuminates (docs/sail.md).
//!
//! The fit is scikit-learn's (`GaussianProcessRegressor` with an ARD kernel
//! `c · k(x, x') + noise · δ`); its numbers come here as they are: the
//! training inputs, α = (K + noise I)⁻¹ (y − ȳ)/s, the amplitude c, the
//! length scales l (one per input), the noise, the target's mean ȳ and scale
//! s (`normalize_y`), and L⁻¹, the inverse of the Cholesky factor of
//! K + noise I, for the spread. For a batch X*:
//!
//! ```text
//! mean(x) = ȳ + s · c Σ_i α_i k(x, x_i)
//! var(x)  = s² · (c + noise − ‖L⁻¹ k*(x)‖²),   k*(x)_i = c k(x, x_i)
//! ```
//!
//! exactly what `predict(X, return_std=True)` computes (the noise is part
//! of its prior variance, a negative variance is clipped to 0). k is the
//! squared exponential `exp(−r²/2)` or Matérn ν = 5/2
//! `(1 + √5 r + 5r²/3) exp(−√5 r)`, r the distance scaled by l.
//!
//! Cost per row: the distances to the n training points by one dgemm per
//! block of rows (n·d), the spread by a second dgemm against L⁻¹ᵀ (n²).
//! Blocks run in parallel; each row's numbers are its own, whatever the
//! batch or the threads.

use rayon::prelude::*;

use crate::error::invalid;
use crate::Result;

/// Rows per block: one pair of dgemms per block, blocks run in parallel.
const BLOCK: usize = 64;
/// Below this much work (rows × training points × (dims + points)) a batch
/// runs on the calling thread: waking the pool costs more than it saves.
const PARALLEL_WORK: usize = 4_000_000;

/// Columns of the spread's product per dgemm (the triangle's steps).
const COLUMN_BLOCK: usize = 128;

const SQRT5: f64 = 2.236_067_977_499_79;

/// The kernel's shape (its amplitude and length scales are separate).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// `exp(−r²/2)`: scikit-learn's `RBF`, gpml's `covSEard` (SAIL's).
    SquaredExponential,
    /// `(1 + √5 r + 5r²/3) exp(−√5 r)`: scikit-learn's `Matern(nu=2.5)`.
    Matern52,
}

impl Kernel {
    /// The kernel's name in the Python API (`"rbf"`, `"matern52"`).
    pub fn parse(name: &str) -> Result<Kernel> {
        match name {
            "rbf" => Ok(Kernel::SquaredExponential),
            "matern52" => Ok(Kernel::Matern52),
            _ => invalid(format!("kernel must be 'rbf' or 'matern52', got {name:?}")),
        }
    }

    /// k of the squared scaled distance r².
    #[inline]
    fn of_sq(self, r2: f64) -> f64 {
        match self {
            Kernel::SquaredExponential => (-0.5 * r2).exp(),
            Kernel::Matern52 => {
                let r = r2.sqrt();
                (1.0 + SQRT5 * r + (5.0 / 3.0) * r2) * (-SQRT5 * r).exp()
            }
        }
    }
}

/// The numbers of a fitted GP (see the module's text).
#[derive(Debug, Clone)]
pub struct GpFit {
    pub kernel: Kernel,
    /// Training inputs, row-major n × d.
    pub x: Vec<f64>,
    pub length_scale: Vec<f64>,
    /// α (n), in the normalised target's units.
    pub alpha: Vec<f64>,
    pub amplitude: f64,
    pub noise: f64,
    pub y_mean: f64,
    pub y_std: f64,
    /// L⁻¹ (n × n, row-major, lower triangular), or None for a mean-only
    /// predictor.
    pub l_inv: Option<Vec<f64>>,
}

/// A fitted GP, ready to predict batches.
#[derive(Debug, Clone)]
pub struct GpPredictor {
    kernel: Kernel,
    d: usize,
    n: usize,
    /// Training inputs scaled by 1/l and centred, row-major n × d.
    x: Vec<f64>,
    center: Vec<f64>,
    inv_len: Vec<f64>,
    x_sq: Vec<f64>,
    /// c · α.
    weights: Vec<f64>,
    amplitude: f64,
    prior_var: f64,
    y_mean: f64,
    y_std: f64,
    l_inv: Option<Vec<f64>>,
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl GpPredictor {
    pub fn new(fit: GpFit) -> Result<GpPredictor> {
        let d = fit.length_scale.len();
        if d == 0 {
            return invalid("length_scale must hold one value per input (at least one)");
        }
        if fit.x.len() % d != 0 {
            return invalid(format!(
                "x holds {} numbers, not a whole number of rows of {d} inputs",
                fit.x.len()
            ));
        }
        let n = fit.x.len() / d;
        if n == 0 {
            return invalid("a GP needs at least one training point");
        }
        if fit.alpha.len() != n {
            return invalid(format!(
                "alpha must have {n} values (one per training point), got {}",
                fit.alpha.len()
            ));
        }
        check_finite(&fit.x, "x")?;
        check_finite(&fit.alpha, "alpha")?;
        check_finite(&fit.length_scale, "length_scale")?;
        if fit.length_scale.iter().any(|&l| l <= 0.0) {
            return invalid("length_scale must be positive");
        }
        for (name, v, min_ok) in [
            ("amplitude", fit.amplitude, fit.amplitude > 0.0),
            ("noise", fit.noise, fit.noise >= 0.0),
            ("y_mean", fit.y_mean, true),
            ("y_std", fit.y_std, fit.y_std > 0.0),
        ] {
            if !v.is_finite() || !min_ok {
                return invalid(format!(
                    "{name} must be finite{}, got {v}",
                    if name == "y_mean" {
                        ""
                    } else if name == "noise" {
                        " and >= 0"
                    } else {
                        " and > 0"
                    }
                ));
            }
        }
        if let Some(li) = &fit.l_inv {
            if li.len() != n * n {
                return invalid(format!("l_inv must be {n} x {n}, got {} numbers", li.len()));
            }
            check_finite(li, "l_inv")?;
        }
        let inv_len: Vec<f64> = fit.length_scale.iter().map(|l| 1.0 / l).collect();
        let mut center = vec![0.0; d];
        for row in fit.x.chunks_exact(d) {
            for ((c, v), s) in center.iter_mut().zip(row).zip(&inv_len) {
                *c += v * s;
            }
        }
        center.iter_mut().for_each(|c| *c /= n as f64);
        let mut x = Vec::with_capacity(n * d);
        for row in fit.x.chunks_exact(d) {
            x.extend(
                row.iter()
                    .zip(&inv_len)
                    .zip(&center)
                    .map(|((v, s), c)| v * s - c),
            );
        }
        let x_sq = x.chunks_exact(d).map(|r| dot(r, r)).collect();
        let weights = fit.alpha.iter().map(|a| a * fit.amplitude).collect();
        Ok(GpPredictor {
            kernel: fit.kernel,
            d,
            n,
            x,
            center,
            inv_len,
            x_sq,
            weights,
            amplitude: fit.amplitude,
            prior_var: fit.amplitude + fit.noise,
            y_mean: fit.y_mean,
            y_std: fit.y_std,
            l_inv: fit.l_inv,
        })
    }

    /// Inputs per point.
    pub fn dim(&self) -> usize {
        self.d
    }

    /// Training points.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Can this predictor give the spread (was it built with L⁻¹)?
    pub fn has_std(&self) -> bool {
        self.l_inv.is_some()
    }

    /// Mean (k) and, with `std`, standard deviation (k) of each row of a
    /// row-major k × d batch.
    pub fn predict(&self, batch: &[f64], std: bool) -> Result<(Vec<f64>, Option<Vec<f64>>)> {
        if batch.len() % self.d != 0 {
            return invalid(format!(
                "the batch holds {} numbers, not a whole number of rows of {} inputs",
                batch.len(),
                self.d
            ));
        }
        check_finite(batch, "solutions")?;
        if std && self.l_inv.is_none() {
            return invalid("this GP predictor was built without l_inv, so it has no spread");
        }
        let k = batch.len() / self.d;
        let mut mean = vec![0.0; k];
        let mut sd = if std { vec![0.0; k] } else { Vec::new() };
        let work = k * self.n * (self.d + if std { self.n } else { 0 });
        let block_len = BLOCK * self.d;
        if k > BLOCK && work >= PARALLEL_WORK {
            crate::parallel::install(|| {
                if std {
                    mean.par_chunks_mut(BLOCK)
                        .zip(sd.par_chunks_mut(BLOCK))
                        .zip(batch.par_chunks(block_len))
                        .for_each(|((m, s), b)| self.block(b, m, Some(s)));
                } else {
                    mean.par_chunks_mut(BLOCK)
                        .zip(batch.par_chunks(block_len))
                        .for_each(|(m, b)| self.block(b, m, None));
                }
            });
        } else if std {
            for ((m, s), b) in mean
                .chunks_mut(BLOCK)
                .zip(sd.chunks_mut(BLOCK))
                .zip(batch.chunks(block_len))
            {
                self.block(b, m, Some(s));
            }
        } else {
            for (m, b) in mean.chunks_mut(BLOCK).zip(batch.chunks(block_len)) {
                self.block(b, m, None);
            }
        }
        Ok((mean, if std { Some(sd) } else { None }))
    }

    /// One block of at most `BLOCK` rows.
    fn block(&self, batch: &[f64], mean: &mut [f64], sd: Option<&mut [f64]>) {
        let (d, n) = (self.d, self.n);
        let rows = mean.len();
        let mut b = Vec::with_capacity(batch.len());
        for row in batch.chunks_exact(d) {
            b.extend(
                row.iter()
                    .zip(&self.inv_len)
                    .zip(&self.center)
                    .map(|((v, s), c)| v * s - c),
            );
        }
        // g = b · xᵀ (rows × n), then k = kernel(‖b‖² + ‖x‖² − 2g).
        let mut g = vec![0.0; rows * n];
        // SAFETY: b is rows × d, self.x is n × d (read as its transpose,
        // d × n), g is rows × n; all row-major with the strides given.
        unsafe {
            matrixmultiply::dgemm(
                rows,
                d,
                n,
                1.0,
                b.as_ptr(),
                d as isize,
                1,
                self.x.as_ptr(),
                1,
                d as isize,
                0.0,
                g.as_mut_ptr(),
                n as isize,
                1,
            );
        }
        for (i, m) in mean.iter_mut().enumerate() {
            let bi = &b[i * d..(i + 1) * d];
            let b_sq = dot(bi, bi);
            let gi = &mut g[i * n..(i + 1) * n];
            for (v, xs) in gi.iter_mut().zip(&self.x_sq) {
                let r2 = (b_sq + xs - 2.0 * *v).max(0.0);
                *v = self.kernel.of_sq(r2);
            }
            *m = self.y_mean + self.y_std * dot(gi, &self.weights);
        }
        let (Some(sd), Some(l_inv)) = (sd, &self.l_inv) else {
            return;
        };
        // v = (c k) · L⁻¹ᵀ (rows × n); var = c + noise − ‖v‖². L⁻¹ is lower
        // triangular, so the columns j0..j1 of v need only the first j1
        // columns of k: one dgemm per block of columns, half the work of a
        // full product.
        let mut v = vec![0.0; rows * n];
        let mut j0 = 0;
        while j0 < n {
            let j1 = (j0 + COLUMN_BLOCK).min(n);
            // SAFETY: g is rows × n (its first j1 columns read); the rows
            // j0..j1 of l_inv (n × n, row-major), first j1 columns, read as
            // their transpose (j1 × (j1 − j0)); v's columns j0..j1 written
            // (rows × (j1 − j0), row stride n). All within their buffers.
            unsafe {
                matrixmultiply::dgemm(
                    rows,
                    j1,
                    j1 - j0,
                    self.amplitude,
                    g.as_ptr(),
                    n as isize,
                    1,
                    l_inv.as_ptr().add(j0 * n),
                    1,
                    n as isize,
                    0.0,
                    v.as_mut_ptr().add(j0),
                    n as isize,
                    1,
                );
            }
            j0 = j1;
        }
        for (i, s) in sd.iter_mut().enumerate() {
            let vi = &v[i * n..(i + 1) * n];
            let var = (self.prior_var - dot(vi, vi)).max(0.0);
            *s = self.y_std * var.sqrt();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A GP on one input with two points, checked against the closed form.
    fn two_point_fit(with_std: bool) -> GpFit {
        // K = [[1, e^-0.5], [e^-0.5, 1]] (l = 1, c = 1, noise = 0).
        let e = (-0.5f64).exp();
        let det: f64 = 1.0 - e * e;
        let y = [1.0, -1.0];
        // α = K⁻¹ y
        let alpha = vec![(y[0] - e * y[1]) / det, (y[1] - e * y[0]) / det];
        // L = [[1, 0], [e, sqrt(1 - e²)]], L⁻¹ = [[1, 0], [-e/s, 1/s]]
        let s = det.sqrt();
        GpFit {
            kernel: Kernel::SquaredExponential,
            x: vec![0.0, 1.0],
            length_scale: vec![1.0],
            alpha,
            amplitude: 1.0,
            noise: 0.0,
            y_mean: 0.0,
            y_std: 1.0,
            l_inv: if with_std {
                Some(vec![1.0, 0.0, -e / s, 1.0 / s])
            } else {
                None
            },
        }
    }

    #[test]
    fn interpolates_its_training_points_with_no_spread() {
        let gp = GpPredictor::new(two_point_fit(true)).unwrap();
        let (m, s) = gp.predict(&[0.0, 1.0], true).unwrap();
        assert!(
            (m[0] - 1.0).abs() < 1e-12 && (m[1] + 1.0).abs() < 1e-12,
            "{m:?}"
        );
        let s = s.unwrap();
        assert!(s[0] < 1e-6 && s[1] < 1e-6, "{s:?}");
    }

    #[test]
    fn far_away_gives_the_prior() {
        let gp = GpPredictor::new(two_point_fit(true)).unwrap();
        let (m, s) = gp.predict(&[100.0], true).unwrap();
        assert!(m[0].abs() < 1e-12);
        assert!((s.unwrap()[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_row_is_the_same_alone_or_in_a_big_batch() {
        let gp = GpPredictor::new(two_point_fit(true)).unwrap();
        let batch: Vec<f64> = (0..5000).map(|i| (i as f64) * 0.001 - 1.0).collect();
        let (m, s) = gp.predict(&batch, true).unwrap();
        let s = s.unwrap();
        for i in [0usize, 63, 64, 1777, 4999] {
            let (mi, si) = gp.predict(&batch[i..i + 1], true).unwrap();
            assert_eq!(mi[0], m[i]);
            assert_eq!(si.unwrap()[0], s[i]);
        }
    }

    #[test]
    fn the_spread_matches_a_direct_product_beyond_one_column_block() {
        // n = 300 training points (three column blocks), l_inv any lower
        // triangle: the blocked product must equal the plain sum.
        let n = 300;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let mut l_inv = vec![0.0; n * n];
        for j in 0..n {
            for k in 0..=j {
                l_inv[j * n + k] = ((j * 7 + k * 3) % 11) as f64 * 0.01 - 0.05;
            }
        }
        let fit = GpFit {
            kernel: Kernel::SquaredExponential,
            x: x.clone(),
            length_scale: vec![0.5],
            alpha: vec![0.0; n],
            amplitude: 2.0,
            noise: 100.0,
            y_mean: 0.0,
            y_std: 1.0,
            l_inv: Some(l_inv.clone()),
        };
        let gp = GpPredictor::new(fit).unwrap();
        let q = [0.37, 1.9, 2.95];
        let (_, s) = gp.predict(&q, true).unwrap();
        for (i, &qi) in q.iter().enumerate() {
            let k: Vec<f64> = x
                .iter()
                .map(|xi| 2.0 * (-0.5 * ((qi - xi) / 0.5f64).powi(2)).exp())
                .collect();
            let mut sq = 0.0;
            for j in 0..n {
                let vj: f64 = (0..=j).map(|m| l_inv[j * n + m] * k[m]).sum();
                sq += vj * vj;
            }
            let want = (102.0 - sq).max(0.0).sqrt();
            assert!(
                (s.as_ref().unwrap()[i] - want).abs() < 1e-9 * want.max(1.0),
                "{} vs {want}",
                s.as_ref().unwrap()[i]
            );
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(GpPredictor::new(GpFit {
            alpha: vec![1.0],
            ..two_point_fit(true)
        })
        .is_err());
        assert!(GpPredictor::new(GpFit {
            length_scale: vec![0.0],
            ..two_point_fit(true)
        })
        .is_err());
        assert!(GpPredictor::new(GpFit {
            y_std: 0.0,
            ..two_point_fit(true)
        })
        .is_err());
        let gp = GpPredictor::new(two_point_fit(false)).unwrap();
        assert!(gp.predict(&[0.5], true).is_err());
        assert!(gp.predict(&[f64::NAN], false).is_err());
        assert!(Kernel::parse("cubic").is_err());
    }
}
