//! The archives of MAP-Elites: a cell store ([`store`]) and the binning that
//! maps a measure vector to its cell, a regular grid ([`grid`], pyribs's
//! `GridArchive`) or the nearest of a set of centroids ([`cvt`], pyribs's
//! `CVTArchive`).
//!
//! A new kind of archive is a new [`Binning`] variant: its `cells_of` is
//! all it has to provide; the store, the batch insertion rule, the state
//! round trip and the one-call generation ([`crate::generation`]) come with
//! [`Archive`].

pub mod cvt;
pub mod grid;
pub mod store;

pub use cvt::Centroids;
pub use grid::{Grid, DEFAULT_EPSILON};
pub use store::{AddResult, EliteStore, Rule, Soft, Stats, IMPROVED, NEW, NOT_ADDED};

use crate::error::{invalid, Result};

/// How measures map to cells.
#[derive(Debug, Clone)]
pub enum Binning {
    Grid(Grid),
    Centroids(Centroids),
}

impl Binning {
    pub fn cells(&self) -> usize {
        match self {
            Binning::Grid(g) => g.cells(),
            Binning::Centroids(c) => c.cells(),
        }
    }

    pub fn measure_dim(&self) -> usize {
        match self {
            Binning::Grid(g) => g.measure_dim(),
            Binning::Centroids(c) => c.dim(),
        }
    }

    /// The cells of a batch of rows (whole rows, finite; checked by the caller).
    fn cells_of(&self, measures: &[f64]) -> Vec<usize> {
        match self {
            Binning::Grid(g) => g.cells_of(measures),
            Binning::Centroids(c) => c.cells_of(measures),
        }
    }
}

/// An archive: a [`Binning`] and the [`EliteStore`] of its cells. Reading
/// goes through the store (`Deref`); every change goes through the archive,
/// so an elite always sits in the cell its measures bin to.
#[derive(Debug, Clone)]
pub struct Archive {
    binning: Binning,
    store: EliteStore,
}

impl std::ops::Deref for Archive {
    type Target = EliteStore;
    fn deref(&self) -> &EliteStore {
        &self.store
    }
}

impl Archive {
    /// A grid archive (see [`Grid::new`] for the rules on `dims` and
    /// `ranges`); `solution_dim` 0 keeps no solutions (the caller keeps them).
    pub fn grid(
        solution_dim: usize,
        dims: &[usize],
        ranges: &[(f64, f64)],
        minimize: bool,
        epsilon: f64,
    ) -> Result<Self> {
        Archive::new(
            Binning::Grid(Grid::new(dims, ranges, epsilon)?),
            solution_dim,
            minimize,
        )
    }

    /// A CVT archive: one cell per centroid.
    pub fn cvt(solution_dim: usize, centroids: Centroids, minimize: bool) -> Result<Self> {
        Archive::new(Binning::Centroids(centroids), solution_dim, minimize)
    }

    fn new(binning: Binning, solution_dim: usize, minimize: bool) -> Result<Self> {
        let store = EliteStore::new(
            solution_dim,
            binning.measure_dim(),
            binning.cells(),
            minimize,
        )?;
        Ok(Archive { binning, store })
    }

    pub fn binning(&self) -> &Binning {
        &self.binning
    }

    /// Cells of a batch of measures (`N × measure_dim`, row-major, finite).
    pub fn index_of(&self, measures: &[f64]) -> Result<Vec<i64>> {
        let m = self.measure_dim();
        if !measures.len().is_multiple_of(m) {
            return invalid(format!(
                "measures must have {m} columns, got {} values",
                measures.len()
            ));
        }
        store::check_finite(measures, m, "measures")?;
        Ok(self
            .binning
            .cells_of(measures)
            .into_iter()
            .map(|c| c as i64)
            .collect())
    }

    /// Inserts a batch in row order (see [`store`]). `solutions` is
    /// `N × solution_dim`, `objective` `N`, `measures` `N × measure_dim`,
    /// all row-major and finite; a bad batch changes nothing.
    pub fn add(
        &mut self,
        solutions: &[f64],
        objective: &[f64],
        measures: &[f64],
    ) -> Result<AddResult> {
        let r = self.decide(objective, measures)?;
        self.commit(&r, solutions, objective, measures)?;
        Ok(r)
    }

    /// The first half of [`add`](Self::add): checks objective and measures
    /// and decides every row as if the batch were inserted in order, without
    /// changing the archive. [`commit`](Self::commit) with the same objective
    /// and measures (and checked solutions) then applies the result; nothing
    /// else may change the archive in between.
    pub fn decide(&mut self, objective: &[f64], measures: &[f64]) -> Result<AddResult> {
        self.store.check_batch(objective, measures)?;
        let cells = self.binning.cells_of(measures);
        Ok(self.store.decide(objective, &cells))
    }

    /// The second half of [`add`](Self::add): checks the batch's solutions
    /// (a bad one changes nothing) and stores the rows `r` kept.
    pub fn commit(
        &mut self,
        r: &AddResult,
        solutions: &[f64],
        objective: &[f64],
        measures: &[f64],
    ) -> Result<()> {
        self.store.check_solutions(solutions, objective.len())?;
        self.store.commit(r, objective, measures, solutions);
        Ok(())
    }

    /// Removes every elite.
    pub fn clear(&mut self) {
        self.store.clear()
    }

    /// See [`EliteStore::set_rule`]; the archive must be empty.
    pub fn set_rule(&mut self, rule: Rule, soft: Option<Soft>) -> Result<()> {
        if !self.store.is_empty() {
            return invalid("the insertion rule can only be set on an empty archive");
        }
        self.store.set_rule(rule, soft)
    }

    /// See [`EliteStore::set_thresholds`].
    pub fn set_thresholds(&mut self, cells: &[i64], values: &[f64]) -> Result<()> {
        self.store.set_thresholds(cells, values)
    }

    /// Replaces the contents by saved elites ([`EliteStore::restore`]'s
    /// rules, binned by this archive's binning).
    pub fn restore(
        &mut self,
        cells: &[i64],
        objective: &[f64],
        measures: &[f64],
        solutions: &[f64],
    ) -> Result<()> {
        let binning = &self.binning;
        self.store.restore(
            |m| binning.cells_of(m),
            cells,
            objective,
            measures,
            solutions,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    fn unit(dims: &[usize], minimize: bool) -> Archive {
        Archive::grid(
            2,
            dims,
            &vec![(0.0, 1.0); dims.len()],
            minimize,
            DEFAULT_EPSILON,
        )
        .unwrap()
    }

    fn cell_of(a: &Archive, m: &[f64]) -> usize {
        a.index_of(m).unwrap()[0] as usize
    }

    #[test]
    fn maximise_order_and_ties() {
        let mut a = unit(&[2, 2], false);
        let s = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0, 5.0];
        let o = [1.0, 1.0, 2.0, 0.5, 3.0];
        let m = [0.1, 0.1, 0.2, 0.2, 0.3, 0.3, 0.4, 0.4, 0.9, 0.9];
        let r = a.add(&s, &o, &m).unwrap();
        assert_eq!(r.status, vec![NEW, NOT_ADDED, IMPROVED, NOT_ADDED, NEW]);
        assert_eq!(r.index, vec![0, 0, 0, 0, 3]);
        assert_eq!(r.kept, vec![2, 4]);
        let (obj, meas, sol) = a.gather(&a.occupied_indices()).unwrap();
        assert_eq!(obj, vec![2.0, 3.0]);
        assert_eq!(meas, vec![0.3, 0.3, 0.9, 0.9]);
        assert_eq!(sol, vec![3.0, 3.0, 5.0, 5.0]);
        let st = a.stats(0.0);
        assert_eq!(st.num_elites, 2);
        assert_eq!(st.coverage, 0.5);
        assert_eq!(st.qd_score, 5.0);
        assert_eq!(
            (st.obj_max, st.obj_min, st.obj_mean),
            (Some(3.0), Some(2.0), Some(2.5))
        );
    }

    #[test]
    fn minimise() {
        let mut a = unit(&[2, 2], true);
        let s = [0.0; 8];
        let o = [5.0, 6.0, 4.0, 4.0];
        let m = [0.6, 0.1, 0.6, 0.1, 0.6, 0.1, 0.6, 0.1];
        let r = a.add(&s, &o, &m).unwrap();
        assert_eq!(r.status, vec![NEW, NOT_ADDED, IMPROVED, NOT_ADDED]);
        assert_eq!(r.index, vec![2; 4]);
        assert_eq!(a.stats(10.0).qd_score, 6.0);
    }

    #[test]
    fn bad_input_leaves_archive_unchanged() {
        let mut a = unit(&[3, 3], false);
        a.add(&[0.0, 0.0], &[1.0], &[0.5, 0.5]).unwrap();
        let e = a.add(
            &[0.0, 0.0, 1.0, 1.0],
            &[2.0, f64::NAN],
            &[0.1, 0.1, 0.2, 0.2],
        );
        assert!(
            matches!(e, Err(Error::Invalid(ref s)) if s.contains("objective") && s.contains("row 1"))
        );
        let e = a.add(&[0.0, 0.0], &[2.0], &[0.1, f64::INFINITY]);
        assert!(matches!(e, Err(Error::Invalid(ref s)) if s.contains("measures")));
        let e = a.add(&[0.0, f64::NAN], &[2.0], &[0.1, 0.1]);
        assert!(matches!(e, Err(Error::Invalid(ref s)) if s.contains("solution")));
        assert!(a.add(&[0.0, 0.0, 0.0], &[2.0], &[0.1, 0.1]).is_err());
        assert!(a.add(&[0.0, 0.0], &[2.0], &[0.1]).is_err());
        assert!(a
            .add(&[0.0, 0.0], &[2.0, 3.0], &[0.1, 0.1, 0.1, 0.1])
            .is_err());
        assert!(a.index_of(&[0.1, f64::NAN]).is_err());
        assert_eq!(a.len(), 1);
        assert_eq!(a.occupied_indices(), vec![4]);
        assert!(a.gather(&[0]).is_err());
        assert!(a.gather(&[-1]).is_err());
        assert!(a.gather(&[99]).is_err());
        let r = a.add(&[], &[], &[]).unwrap();
        assert!(r.status.is_empty());
    }

    #[test]
    fn bad_construction() {
        assert!(Archive::grid(1, &[], &[], false, 1e-6).is_err());
        assert!(Archive::grid(1, &[2, 2], &[(0.0, 1.0)], false, 1e-6).is_err());
        assert!(Archive::grid(1, &[0], &[(0.0, 1.0)], false, 1e-6).is_err());
        assert!(Archive::grid(1, &[2], &[(1.0, 1.0)], false, 1e-6).is_err());
        assert!(Archive::grid(1, &[2], &[(0.0, f64::NAN)], false, 1e-6).is_err());
        assert!(Archive::grid(1, &[2], &[(0.0, 1.0)], false, f64::NAN).is_err());
        assert!(Archive::grid(1, &[usize::MAX, 3], &[(0.0, 1.0); 2], false, 1e-6).is_err());
    }

    #[test]
    fn clear_restore_and_stamps() {
        let mut a = unit(&[4], true);
        let mut b = unit(&[4], true);
        for k in 0..5 {
            let o = [k as f64, -(k as f64)];
            a.add(&[k as f64; 4], &o, &[0.3, 0.3]).unwrap();
        }
        let occ = a.occupied_indices();
        let (o, m, s) = a.gather(&occ).unwrap();
        b.restore(&occ, &o, &m, &s).unwrap();
        assert_eq!(b.filled(), a.filled());
        assert_eq!(b.solutions_of(&occ).unwrap(), s);
        assert!(b.solutions_of(&[0]).is_err() || occ.contains(&0));
        assert_eq!(b.gather(&occ).unwrap(), (o, m, s));
        assert_eq!(b.stats(0.0), a.stats(0.0));
        assert!(b
            .restore(&[1, 1], &[0.0, 0.0], &[0.0; 2], &[0.0; 4])
            .is_err());
        assert!(b.restore(&[9], &[0.0], &[0.0], &[0.0; 2]).is_err());
        a.clear();
        assert!(a.is_empty() && a.filled().is_empty());
        assert_eq!(a.stats(0.0).obj_max, None);
        a.store.batch = u32::MAX;
        let r = a.add(&[0.0; 4], &[1.0, 0.0], &[0.3, 0.3]).unwrap();
        assert_eq!(r.kept, vec![1]);
    }

    #[test]
    fn matches_naive_sequential_insertion() {
        let mut rng = crate::rng::Rng::new(0x2545_f491_4f6c_dd1d);
        let mut next = move || rng.next();
        for minimize in [false, true] {
            let mut a = unit(&[5, 4], minimize);
            type Elite = (f64, [f64; 2], [f64; 2]);
            let mut best: Vec<Option<Elite>> = vec![None; 20];
            for batch in [1usize, 7, 64, 300] {
                let mut s = Vec::new();
                let mut o = Vec::new();
                let mut m = Vec::new();
                for _ in 0..batch {
                    s.extend([next(), next()]);
                    o.push((next() * 6.0).floor()); // ties
                    m.extend([next() * 1.2 - 0.1, next() * 1.2 - 0.1]);
                }
                let r = a.add(&s, &o, &m).unwrap();
                for k in 0..batch {
                    let cell = cell_of(&a, &m[2 * k..2 * k + 2]);
                    assert_eq!(r.index[k], cell as i64);
                    let want = match best[cell] {
                        None => NEW,
                        Some((c, _, _)) if (minimize && o[k] < c) || (!minimize && o[k] > c) => {
                            IMPROVED
                        }
                        _ => NOT_ADDED,
                    };
                    assert_eq!(r.status[k], want);
                    if want != NOT_ADDED {
                        best[cell] =
                            Some((o[k], [m[2 * k], m[2 * k + 1]], [s[2 * k], s[2 * k + 1]]));
                    }
                }
            }
            let occ = a.occupied_indices();
            // the sorted list of filled cells is the scan of the occupancy
            let scan: Vec<usize> = (0..20).filter(|&c| a.is_occupied(c)).collect();
            assert_eq!(a.filled(), &scan[..]);
            let want: Vec<i64> = (0..20)
                .filter(|&c| best[c].is_some())
                .map(|c| c as i64)
                .collect();
            assert_eq!(occ, want);
            let (obj, meas, sol) = a.gather(&occ).unwrap();
            for (j, &c) in occ.iter().enumerate() {
                let (bo, bm, bs) = best[c as usize].unwrap();
                assert_eq!(obj[j], bo);
                assert_eq!(&meas[2 * j..2 * j + 2], &bm);
                assert_eq!(&sol[2 * j..2 * j + 2], &bs);
            }
        }
    }

    #[test]
    fn cvt_bins_to_the_nearest_centroid_and_checks_restores() {
        let c = Centroids::new(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 2).unwrap();
        let mut a = Archive::cvt(1, c, false).unwrap();
        assert_eq!((a.cells(), a.measure_dim()), (3, 2));
        let r = a
            .add(
                &[1.0, 2.0, 3.0],
                &[1.0, 2.0, 0.5],
                &[0.9, 0.1, 0.1, 0.8, 0.2, 0.7],
            )
            .unwrap();
        assert_eq!(r.index, vec![1, 2, 2]);
        assert_eq!(r.status, vec![NEW, NEW, NOT_ADDED]);
        // the true measures are stored, not a stand-in
        let (_, meas, _) = a.gather(&[1, 2]).unwrap();
        assert_eq!(meas, vec![0.9, 0.1, 0.1, 0.8]);
        let Binning::Centroids(c) = a.binning() else {
            panic!("a CVT archive bins by centroids")
        };
        let mut b = Archive::cvt(1, c.clone(), false).unwrap();
        assert!(b.restore(&[0], &[1.0], &[0.9, 0.1], &[1.0]).is_err());
        b.restore(&[1], &[1.0], &[0.9, 0.1], &[1.0]).unwrap();
        assert_eq!(b.len(), 1);
        assert!(a.add(&[1.0], &[1.0], &[0.0, f64::NAN]).is_err());
    }

    fn pyribs_grid(rule: Rule, soft: Option<Soft>) -> Archive {
        let mut a = Archive::grid(1, &[10, 10], &[(-1.0, 1.0); 2], false, DEFAULT_EPSILON).unwrap();
        a.set_rule(rule, soft).unwrap();
        a
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn batch_rule_compares_with_the_archive_before_the_batch() {
        let mut a = pyribs_grid(Rule::Batch, None);
        a.add(&[0.0], &[1.0], &[0.25, 0.25]).unwrap();
        let m = [
            0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0,
        ];
        let s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let r = a.add(&s, &[0.0, -1.0, 2.0, 3.0, 1.0, 2.0], &m).unwrap();
        assert_eq!(
            r.status,
            vec![NOT_ADDED, NOT_ADDED, IMPROVED, IMPROVED, NEW, NEW]
        );
        assert!(close(&r.value, &[-1.0, -2.0, 1.0, 2.0, 1.0, 2.0]));
        assert_eq!(r.kept, vec![3, 5]);
        // the same batch in order: the later rows meet the earlier ones
        let mut b = pyribs_grid(Rule::Ordered, None);
        b.add(&[0.0], &[1.0], &[0.25, 0.25]).unwrap();
        let r = b.add(&s, &[0.0, -1.0, 2.0, 3.0, 1.0, 2.0], &m).unwrap();
        assert_eq!(
            r.status,
            vec![NOT_ADDED, NOT_ADDED, IMPROVED, IMPROVED, NEW, IMPROVED]
        );
        assert!(close(&r.value, &[-1.0, -2.0, 1.0, 1.0, 1.0, 1.0]));
        assert_eq!(
            a.gather(&a.occupied_indices()).unwrap(),
            b.gather(&b.occupied_indices()).unwrap()
        );
        // ties: the first row wins
        let r = a
            .add(&[7.0, 8.0], &[9.0, 9.0], &[0.0, 0.0, 0.0, 0.0])
            .unwrap();
        assert_eq!(r.kept, vec![0]);
    }

    #[test]
    fn soft_archive_follows_pyribs_threshold_updates() {
        let soft = Some(Soft {
            learning_rate: 0.1,
            threshold_min: -1.0,
        });
        // pyribs's test_add_batch_threshold_update
        let mut a = pyribs_grid(Rule::Batch, soft);
        let (m1, m2) = ([0.1, 0.1], [-0.1, -0.1]);
        let m: Vec<f64> = [m1, m1, m1, m2, m2, m2].concat();
        let r = a
            .add(&[0.0; 6], &[0.0, 1.0, 2.0, 10.0, 100.0, -10.0], &m)
            .unwrap();
        assert_eq!(r.status, vec![NEW, NEW, NEW, NEW, NEW, NOT_ADDED]);
        assert!(close(&r.value, &[1.0, 2.0, 3.0, 11.0, 101.0, -9.0]));
        let t = a
            .thresholds_of(&a.index_of(&[m1, m2].concat()).unwrap())
            .unwrap();
        let t1 = 0.9f64.powi(3) * -1.0 + 1.0 * (1.0 - 0.9f64.powi(3));
        let t2 = 0.9f64.powi(2) * -1.0 + 55.0 * (1.0 - 0.9f64.powi(2));
        assert!(close(&t, &[t1, t2]));
        // the elite is the best row, its threshold the batch's update
        let (obj, _, _) = a.gather(&a.index_of(&[m1, m2].concat()).unwrap()).unwrap();
        assert_eq!(obj, vec![2.0, 100.0]);
        // pyribs's test_add_single_threshold_update, row after row
        let mut b = pyribs_grid(Rule::Ordered, soft);
        let r = b
            .add(&[0.0; 3], &[0.0, -0.95, -0.8], &[m1, m1, m1].concat())
            .unwrap();
        assert_eq!(r.status, vec![NEW, NOT_ADDED, IMPROVED]);
        assert!(close(&r.value, &[1.0, -0.05, 0.1]));
        let t = b.thresholds_of(&b.index_of(&m1).unwrap()).unwrap();
        assert!(close(&t, &[0.9 * -0.9 + 0.1 * -0.8]));
        // a soft archive keeps a worse elite that beats the threshold
        let (obj, _, _) = b.gather(&b.index_of(&m1).unwrap()).unwrap();
        assert_eq!(obj, vec![-0.8]);
        // restoring keeps the thresholds apart from the objectives
        let mut c = pyribs_grid(Rule::Ordered, soft);
        let occ = b.occupied_indices();
        let (o, mm, s) = b.gather(&occ).unwrap();
        c.restore(&occ, &o, &mm, &s).unwrap();
        c.set_thresholds(&occ, &b.thresholds_of(&occ).unwrap())
            .unwrap();
        assert_eq!(
            c.thresholds_of(&occ).unwrap(),
            b.thresholds_of(&occ).unwrap()
        );
        assert!(c.set_thresholds(&occ, &[f64::NAN]).is_err());
        assert!(c.set_thresholds(&[0], &[1.0]).is_err());
    }

    #[test]
    fn minimising_soft_archive_mirrors_maximising() {
        let soft = Some(Soft {
            learning_rate: 0.5,
            threshold_min: 1.0,
        });
        for rule in [Rule::Ordered, Rule::Batch] {
            let mut a = Archive::grid(1, &[2], &[(0.0, 1.0)], true, DEFAULT_EPSILON).unwrap();
            a.set_rule(rule, soft).unwrap();
            let r = a.add(&[0.0, 0.0], &[2.0, 0.0], &[0.1, 0.9]).unwrap();
            assert_eq!(r.status, vec![NOT_ADDED, NEW]);
            assert!(close(&r.value, &[-1.0, 1.0]));
            assert_eq!(a.thresholds_of(&[1]).unwrap(), vec![0.5]);
        }
    }

    #[test]
    fn bad_rule_settings() {
        let mut a = pyribs_grid(Rule::Ordered, None);
        let bad = |lr: f64, t: f64| {
            Some(Soft {
                learning_rate: lr,
                threshold_min: t,
            })
        };
        assert!(a.set_rule(Rule::Batch, bad(-0.1, 0.0)).is_err());
        assert!(a.set_rule(Rule::Batch, bad(1.5, 0.0)).is_err());
        assert!(a.set_rule(Rule::Batch, bad(f64::NAN, 0.0)).is_err());
        assert!(a
            .set_rule(Rule::Batch, bad(0.5, f64::NEG_INFINITY))
            .is_err());
        a.add(&[0.0], &[1.0], &[0.0, 0.0]).unwrap();
        assert!(a.set_rule(Rule::Batch, None).is_err());
        assert!(a.set_thresholds(&[0], &[1.0]).is_err());
    }

    #[test]
    fn zero_genes_keep_no_solutions() {
        let mut a = Archive::grid(0, &[4], &[(0.0, 1.0)], false, DEFAULT_EPSILON).unwrap();
        let r = a.add(&[], &[1.0, 2.0], &[0.1, 0.9]).unwrap();
        assert_eq!(r.status, vec![NEW, NEW]);
        assert_eq!(a.gather(&[0, 3]).unwrap().2, Vec::<f64>::new());
    }
}
