//! Nearest-centroid binning for CVT archives: a measure vector belongs to
//! the cell of its nearest centroid (squared Euclidean distance, ties to the
//! lowest index, as `numpy.argmin` in pyribs's brute-force search).
//!
//! Hand-written brute force rather than a k-d tree crate: QD archives have at
//! most some 10⁴ centroids in a few dimensions, a batch is a few dozen rows,
//! and the exact scan is simple, branch-light and agrees with pyribs
//! bit for bit; big batches are split over the thread pool.

use rayon::prelude::*;

use crate::error::{invalid, Result};

/// Batches with at least this many rows × centroids run in parallel.
const PARALLEL_WORK: usize = 1 << 16;

/// `values` is whole rows of `width` finite numbers.
fn check_table(values: &[f64], width: usize, name: &str) -> Result<()> {
    if !values.len().is_multiple_of(width) {
        return invalid(format!(
            "{name} must have {width} columns, got {} values",
            values.len()
        ));
    }
    super::store::check_finite(values, width, name)
}

#[derive(Debug, Clone)]
pub struct Centroids {
    dim: usize,
    /// `cells × dim`, row-major.
    points: Vec<f64>,
}

impl Centroids {
    /// `points`: `cells × dim` values, row-major; all finite, at least one centroid.
    pub fn new(points: Vec<f64>, dim: usize) -> Result<Self> {
        if dim == 0 {
            return invalid("centroids must have at least one measure dimension");
        }
        if points.is_empty() {
            return invalid("centroids must hold at least one centroid");
        }
        check_table(&points, dim, "centroids")?;
        Ok(Centroids { dim, points })
    }

    pub fn cells(&self) -> usize {
        self.points.len() / self.dim
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn points(&self) -> &[f64] {
        &self.points
    }

    /// The cell of one measure vector (`dim` finite values).
    fn nearest_one(&self, m: &[f64]) -> usize {
        let mut best = f64::INFINITY;
        let mut arg = 0usize;
        for (c, p) in self.points.chunks_exact(self.dim).enumerate() {
            let mut d2 = 0.0;
            for (a, b) in m.iter().zip(p) {
                let t = a - b;
                d2 += t * t;
            }
            if d2 < best {
                best = d2;
                arg = c;
            }
        }
        arg
    }

    /// The cell of each row of `measures` (`N × dim`, row-major, finite).
    pub fn nearest(&self, measures: &[f64]) -> Result<Vec<i64>> {
        check_table(measures, self.dim, "measures")?;
        Ok(self
            .cells_of(measures)
            .into_iter()
            .map(|c| c as i64)
            .collect())
    }

    /// [`nearest`](Self::nearest) of rows already checked (whole rows of
    /// finite numbers).
    pub fn cells_of(&self, measures: &[f64]) -> Vec<usize> {
        let rows = measures.chunks_exact(self.dim);
        if rows.len().saturating_mul(self.cells()) < PARALLEL_WORK {
            return rows.map(|m| self.nearest_one(m)).collect();
        }
        crate::parallel::install(|| {
            measures
                .par_chunks_exact(self.dim)
                .map(|m| self.nearest_one(m))
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_by_hand() {
        // centroids (0,0), (1,0), (0,1)
        let c = Centroids::new(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 2).unwrap();
        assert_eq!(c.cells(), 3);
        let got = c
            .nearest(&[0.1, 0.1, 0.9, 0.2, 0.2, 0.8, 5.0, -3.0])
            .unwrap();
        assert_eq!(got, vec![0, 1, 2, 1]);
        // a tie (0.5, 0) between cells 0 and 1 goes to the lower index
        assert_eq!(c.nearest(&[0.5, 0.0]).unwrap(), vec![0]);
    }

    #[test]
    fn nearest_is_euclidean_not_manhattan() {
        // centroids (2,0) and (1.2,1.2); from the origin the first is nearer
        // in L1 (2 < 2.4), the second in L2 (1.70 < 2): the cell is the L2 one.
        let c = Centroids::new(vec![2.0, 0.0, 1.2, 1.2], 2).unwrap();
        let m = [0.0, 0.0, 4.0, 4.0, 0.1, -0.1];
        // the same geometry, mirrored: (0,2) vs (-1.2,-1.2) seen from (0,0)
        let mirrored = Centroids::new(vec![0.0, 2.0, -1.2, -1.2], 2).unwrap();
        let l1 = |cs: &Centroids, r: &[f64]| -> i64 {
            let d: Vec<f64> = cs
                .points()
                .chunks_exact(2)
                .map(|p| (r[0] - p[0]).abs() + (r[1] - p[1]).abs())
                .collect();
            (d[1] < d[0]) as i64
        };
        assert_eq!(c.nearest(&m).unwrap(), vec![1, 1, 1]);
        assert_eq!(
            l1(&c, &m[0..2]),
            0,
            "the origin's L1 nearest centroid differs"
        );
        assert_eq!(
            l1(&c, &m[4..6]),
            0,
            "(0.1, -0.1)'s L1 nearest centroid differs"
        );
        assert_eq!(mirrored.nearest(&[0.0, 0.0]).unwrap(), vec![1]);
        assert_eq!(l1(&mirrored, &[0.0, 0.0]), 0);
        // in 3-D: (3,0,0) vs (1.5,1.5,1.5) from the origin, L1 3 < 4.5, L2 3 > 2.6
        let c3 = Centroids::new(vec![3.0, 0.0, 0.0, 1.5, 1.5, 1.5], 3).unwrap();
        assert_eq!(c3.nearest(&[0.0, 0.0, 0.0]).unwrap(), vec![1]);
    }

    #[test]
    fn parallel_equals_sequential() {
        let k = 300;
        let pts: Vec<f64> = (0..2 * k)
            .map(|i| ((i * 7919) % 1000) as f64 / 1000.0)
            .collect();
        let c = Centroids::new(pts, 2).unwrap();
        let m: Vec<f64> = (0..2 * 1000)
            .map(|i| ((i * 104729) % 997) as f64 / 997.0)
            .collect();
        let par = c.nearest(&m).unwrap();
        let seq: Vec<i64> = m.chunks_exact(2).map(|r| c.nearest_one(r) as i64).collect();
        assert_eq!(par, seq);
    }

    #[test]
    fn bad_input() {
        assert!(Centroids::new(vec![], 2).is_err());
        assert!(Centroids::new(vec![0.0, 1.0, 2.0], 2).is_err());
        assert!(Centroids::new(vec![0.0, f64::NAN], 2).is_err());
        assert!(Centroids::new(vec![0.0], 0).is_err());
        let c = Centroids::new(vec![0.0, 0.0], 2).unwrap();
        assert!(c.nearest(&[0.0, 1.0, 2.0]).is_err());
        assert!(c.nearest(&[0.0, f64::INFINITY]).is_err());
    }
}
