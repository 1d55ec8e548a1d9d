//! PARSEC airfoils around the RAE2822, as SAIL builds them: the geometry of
//! `python/udqd/tasks/airfoil/parsec.py` (the reference, numpy) for a batch,
//! without Python in the loop, and the airfoil's drag fitness.
//!
//! A shape is 10 genes in [0, 1], scaled to SAIL's ranges (`RANGES`); the
//! trailing edge's position and thickness are frozen (`Z_TE`, `DZ_TE`). Each
//! surface is `z(x) = Σ a_n x^(n − 1/2)`, n = 1..6, whose coefficients solve
//! the six PARSEC conditions (SAIL's `solveParsec.m`, its curvature row
//! included, `CURVATURE`); the lower surface is solved for −z. Validity is
//! SAIL's `getValidity`: the upper surface above the lower one between the
//! edges, each crest read back from the coordinates within
//! `CREST_TOLERANCE` of its target, every height finite. The area is the
//! shoelace formula over the closed outline (MATLAB's `polyarea`).
//!
//! Every number here is the numpy version's to rounding (the tests in
//! `tests/tasks/test_airfoil.py` compare both); each shape is computed on
//! its own, so a batch's results do not depend on its size or the threads.

use rayon::prelude::*;

use crate::error::invalid;
use crate::Result;

/// Genes per shape.
pub const GENES: usize = 10;
/// Points per surface (SAIL's `cosspace(0, 1, 200)`).
pub const N_POINTS: usize = 200;
/// (lower, upper) of each gene's physical value (SAIL's `raeRange_aft.mat`).
pub const RANGES: [[f64; 2]; GENES] = [
    [0.00375, 0.05],
    [0.15, 0.5175],
    [0.044, 0.1588],
    [-1.0, 0.3],
    [0.00375, 0.05],
    [0.3, 0.6],
    [-0.12, -0.04],
    [-1.5, -0.3],
    [-10.0, 10.0],
    [-10.0, 20.0],
];
/// The frozen trailing edge's height and thickness.
pub const Z_TE: f64 = -0.01 + 0.511625320287671 * 0.02;
pub const DZ_TE: f64 = 0.002;
/// How far (in x and in z) a crest may sit from its PARSEC target.
pub const CREST_TOLERANCE: f64 = 0.1;
/// The crest-curvature condition's factors, SAIL's `solveParsec.m` verbatim
/// (its fifth is 53/4 where d²/dx² x^(9/2) gives 63/4; SAIL's RAE2822
/// genome was fitted with it).
pub const CURVATURE: [f64; 6] = [
    -1.0 / 4.0,
    3.0 / 4.0,
    15.0 / 4.0,
    35.0 / 4.0,
    53.0 / 4.0,
    99.0 / 4.0,
];
/// The exponents 1/2, 3/2, …, 11/2.
const EXPONENTS: [f64; 6] = [0.5, 1.5, 2.5, 3.5, 4.5, 5.5];
/// Below this many shapes a batch runs on the calling thread.
const PARALLEL_ROWS: usize = 1024;

/// `n` chord stations in [0, 1], dense at both edges (SAIL's `cosspace`).
pub fn cosspace(n: usize) -> Vec<f64> {
    let step = if n > 1 {
        std::f64::consts::PI / (n - 1) as f64
    } else {
        0.0
    };
    (0..n)
        .map(|i| {
            let t = if n > 1 && i == n - 1 {
                std::f64::consts::PI
            } else {
                i as f64 * step
            };
            0.5 * (1.0 - t.cos())
        })
        .collect()
}

/// The chord stations and their powers `x^(n − 1/2)`, n = 1..6 (one row
/// per power, so that a surface's loop over the stations vectorises).
#[derive(Debug, Clone)]
pub struct Stations {
    x: Vec<f64>,
    powers: [Vec<f64>; 6],
}

impl Stations {
    /// The stations `x` (each in [0, 1]).
    pub fn new(x: Vec<f64>) -> Result<Stations> {
        if let Some(v) = x.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return invalid(format!("chord stations must lie in [0, 1], got {v}"));
        }
        let powers = EXPONENTS.map(|e| x.iter().map(|s| s.powf(e)).collect());
        Ok(Stations { x, powers })
    }

    /// SAIL's 200 cosine-spaced stations.
    pub fn sail() -> Stations {
        Stations::new(cosspace(N_POINTS)).expect("cosspace lies in [0, 1]")
    }

    pub fn x(&self) -> &[f64] {
        &self.x
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Genes in [0, 1] → the physical PARSEC parameters.
pub fn physical(genes: &[f64]) -> [f64; GENES] {
    let mut p = [0.0; GENES];
    for ((p, g), r) in p.iter_mut().zip(genes).zip(&RANGES) {
        *p = r[0] + g * (r[1] - r[0]);
    }
    p
}

/// Solve the 6 × 6 system `m a = b` by Gaussian elimination with partial
/// pivoting (LAPACK's `gesv`, as numpy's `solve`).
fn solve6(mut m: [[f64; 6]; 6], mut b: [f64; 6]) -> [f64; 6] {
    for k in 0..6 {
        let mut p = k;
        for i in k + 1..6 {
            if m[i][k].abs() > m[p][k].abs() {
                p = i;
            }
        }
        m.swap(k, p);
        b.swap(k, p);
        let piv = m[k][k];
        for i in k + 1..6 {
            let f = m[i][k] / piv;
            if f != 0.0 {
                for j in k..6 {
                    m[i][j] -= f * m[k][j];
                }
                b[i] -= f * b[k];
            }
        }
    }
    let mut a = [0.0; 6];
    for k in (0..6).rev() {
        let mut s = b[k];
        for j in k + 1..6 {
            s -= m[k][j] * a[j];
        }
        a[k] = s / m[k][k];
    }
    a
}

/// The PARSEC conditions at the crest station `x`: z(1), z(X), z'(1), z'(X),
/// z''(X), the leading-edge term (SAIL's `getXmatrix`).
fn system(x: f64) -> [[f64; 6]; 6] {
    // x^(e − 2), x^(e − 1) and x^e share eight powers, −3/2 … 11/2.
    let mut pw = [0.0; 8];
    for (i, p) in pw.iter_mut().enumerate() {
        *p = x.powf(i as f64 - 1.5);
    }
    let mut m = [[0.0; 6]; 6];
    for (j, &e) in EXPONENTS.iter().enumerate() {
        m[0][j] = 1.0;
        m[1][j] = pw[j + 2];
        m[2][j] = e;
        m[3][j] = e * pw[j + 1];
        m[4][j] = CURVATURE[j] * pw[j];
    }
    m[5][0] = 1.0;
    m
}

/// Polynomial coefficients of the upper surface `z` and of the flipped
/// lower surface `−z` of one shape's physical parameters.
pub fn coefficients(p: &[f64; GENES]) -> ([f64; 6], [f64; 6]) {
    let [r_up, x_up, z_up, zxx_up, r_lo, x_lo, z_lo, zxx_lo, a_te, b_te] = *p;
    let b_up = [
        Z_TE + DZ_TE / 2.0,
        z_up,
        (a_te - b_te / 2.0).to_radians().tan(),
        0.0,
        zxx_up,
        (2.0 * r_up).sqrt(),
    ];
    let b_lo = [
        -Z_TE + DZ_TE / 2.0,
        -z_lo,
        (a_te + b_te / 2.0).to_radians().tan(),
        0.0,
        zxx_lo,
        (2.0 * r_lo).sqrt(),
    ];
    (solve6(system(x_up), b_up), solve6(system(x_lo), b_lo))
}

/// `sign · Σ a_n x^(n − 1/2)` at every station (the terms summed in order).
fn polyval(a: &[f64; 6], st: &Stations, sign: f64, out: &mut [f64]) {
    let [p0, p1, p2, p3, p4, p5] = &st.powers;
    let k = out.len();
    let (p0, p1, p2, p3, p4, p5) = (&p0[..k], &p1[..k], &p2[..k], &p3[..k], &p4[..k], &p5[..k]);
    for i in 0..k {
        let mut s = a[0] * p0[i];
        s += a[1] * p1[i];
        s += a[2] * p2[i];
        s += a[3] * p3[i];
        s += a[4] * p4[i];
        s += a[5] * p5[i];
        out[i] = sign * s;
    }
}

/// Both surfaces' heights at the stations: `z_up`, `z_lo` (each `st.len()`).
pub fn surfaces(genes: &[f64], st: &Stations, z_up: &mut [f64], z_lo: &mut [f64]) {
    let (a_up, a_lo) = coefficients(&physical(genes));
    polyval(&a_up, st, 1.0, z_up);
    polyval(&a_lo, st, -1.0, z_lo);
}

/// A shape's validity (SAIL's `getValidity`, non-finite heights invalid).
fn valid(p: &[f64; GENES], st: &Stations, z_up: &[f64], z_lo: &[f64]) -> bool {
    let k = z_up.len();
    if !z_up.iter().chain(z_lo).all(|v| v.is_finite()) {
        return false;
    }
    if k > 2 && !(1..k - 1).all(|i| z_up[i] > z_lo[i]) {
        return false;
    }
    // The first highest point of the upper surface, the first lowest of the
    // lower one (numpy's argmax / argmin).
    let mut iu = 0;
    let mut il = 0;
    for i in 1..k {
        if z_up[i] > z_up[iu] {
            iu = i;
        }
        if z_lo[i] < z_lo[il] {
            il = i;
        }
    }
    let x = st.x();
    [
        (x[iu], p[1]),
        (z_up[iu], p[2]),
        (x[il], p[5]),
        (z_lo[il], p[6]),
    ]
    .iter()
    .all(|(c, t)| (c - t).abs() < CREST_TOLERANCE)
}

/// The enclosed area of the closed outline in Selig order (upper trailing
/// edge → leading edge → lower trailing edge) by the shoelace formula.
fn area(x: &[f64], z_up: &[f64], z_lo: &[f64]) -> f64 {
    let k = x.len();
    if k == 0 {
        return 0.0;
    }
    let (z_up, z_lo) = (&z_up[..k], &z_lo[..k]);
    let mut s = 0.0;
    // The upper surface from the trailing edge to the leading edge ...
    for i in (1..k).rev() {
        s += x[i] * z_up[i - 1] - x[i - 1] * z_up[i];
    }
    if k > 1 {
        // ... across the leading edge (its point once) ...
        s += x[0] * z_lo[1] - x[1] * z_up[0];
        // ... along the lower one back to the trailing edge ...
        for i in 1..k - 1 {
            s += x[i] * z_lo[i + 1] - x[i + 1] * z_lo[i];
        }
        // ... and closed from the lower trailing edge to the upper one.
        s += x[k - 1] * z_up[k - 1] - x[k - 1] * z_lo[k - 1];
    }
    0.5 * s.abs()
}

/// One shape's validity and area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    pub valid: bool,
    pub area: f64,
}

/// ValueError-worthy input: a batch not of whole rows of `GENES`, or genes
/// outside [0, 1] (NaN included).
fn check_genes(genes: &[f64]) -> Result<usize> {
    if !genes.len().is_multiple_of(GENES) {
        return invalid(format!(
            "the batch holds {} numbers, not a whole number of rows of {GENES} genes",
            genes.len()
        ));
    }
    if let Some(i) = genes.iter().position(|g| !(0.0..=1.0).contains(g)) {
        return invalid(format!(
            "airfoil genes must be in [0, 1]: solution {} has {} (gene {})",
            i / GENES,
            genes[i],
            i % GENES
        ));
    }
    Ok(genes.len() / GENES)
}

/// Both surfaces' scratch buffers.
type Scratch = (Vec<f64>, Vec<f64>);

fn scratch(st: &Stations) -> Scratch {
    (vec![0.0; st.len()], vec![0.0; st.len()])
}

/// One shape's validity and area, its surfaces in `buf`.
fn shape_in(genes: &[f64], st: &Stations, buf: &mut Scratch) -> Shape {
    let (z_up, z_lo) = buf;
    let p = physical(genes);
    let (a_up, a_lo) = coefficients(&p);
    polyval(&a_up, st, 1.0, z_up);
    polyval(&a_lo, st, -1.0, z_lo);
    Shape {
        valid: valid(&p, st, z_up, z_lo),
        area: area(st.x(), z_up, z_lo),
    }
}

/// One shape's validity and area at the stations.
pub fn shape(genes: &[f64], st: &Stations) -> Shape {
    shape_in(genes, st, &mut scratch(st))
}

/// Validity and area of every shape of a row-major batch (N × `GENES`).
pub fn shapes(genes: &[f64], st: &Stations) -> Result<Vec<Shape>> {
    let n = check_genes(genes)?;
    if n >= PARALLEL_ROWS {
        Ok(crate::parallel::install(|| {
            genes
                .par_chunks_exact(GENES)
                .map_init(|| scratch(st), |buf, g| shape_in(g, st, buf))
                .collect()
        }))
    } else {
        let mut buf = scratch(st);
        Ok(genes
            .chunks_exact(GENES)
            .map(|g| shape_in(g, st, &mut buf))
            .collect())
    }
}

/// Both surfaces of every shape of a batch: `(z_up, z_lo)`, each N × K
/// row-major (K stations).
pub fn batch_surfaces(genes: &[f64], st: &Stations) -> Result<(Vec<f64>, Vec<f64>)> {
    let n = check_genes(genes)?;
    let k = st.len();
    let mut z_up = vec![0.0; n * k];
    let mut z_lo = vec![0.0; n * k];
    if k > 0 {
        for ((g, u), l) in genes
            .chunks_exact(GENES)
            .zip(z_up.chunks_exact_mut(k))
            .zip(z_lo.chunks_exact_mut(k))
        {
            surfaces(g, st, u, l);
        }
    }
    Ok((z_up, z_lo))
}

/// The airfoil's objective (maximised, ≥ 0): `−log(cD) · areaPenalty ·
/// liftPenalty` with each factor clipped at 0, `python/udqd/tasks/airfoil/
/// task.py`'s `drag_fitness`.
pub fn drag_fitness(cd: f64, cl: f64, area: f64, base_area: f64, base_cl: f64) -> f64 {
    let area_penalty = (1.0 - (area - base_area).abs() / base_area)
        .max(0.0)
        .powf(7.0);
    let lift_penalty = if cl > base_cl {
        1.0
    } else {
        let l = (1.0 - (cl - base_cl).abs() / base_cl).max(0.0);
        l * l
    };
    (-cd.ln()).max(0.0) * area_penalty * lift_penalty
}

/// SAIL's RAE2822 base genome: the tests' known shape.
#[cfg(test)]
pub(crate) const BASE: [f64; GENES] = [
    0.115455731631420,
    0.769456784342656,
    0.139077011276969,
    0.278798623701840,
    0.124359615964012,
    0.151578562448986,
    0.751881051352209,
    0.307595979711475,
    0.262943052636945,
    0.762983847665074,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_base_shape_is_valid_with_the_rae2822_area() {
        let s = shape(&BASE, &Stations::sail());
        assert!(s.valid);
        assert!((s.area - 0.07756).abs() < 5e-5, "{}", s.area);
    }

    #[test]
    fn the_surfaces_meet_their_parsec_conditions() {
        let p = physical(&BASE);
        let st = Stations::new(vec![0.0, p[1], p[5], 1.0]).unwrap();
        let mut u = [0.0; 4];
        let mut l = [0.0; 4];
        surfaces(&BASE, &st, &mut u, &mut l);
        assert!(u[0].abs() < 1e-15 && l[0].abs() < 1e-15);
        assert!(
            (u[1] - p[2]).abs() < 1e-12,
            "upper crest {} vs {}",
            u[1],
            p[2]
        );
        assert!(
            (l[2] - p[6]).abs() < 1e-12,
            "lower crest {} vs {}",
            l[2],
            p[6]
        );
        assert!((u[3] - (Z_TE + DZ_TE / 2.0)).abs() < 1e-12);
        assert!((l[3] - (Z_TE - DZ_TE / 2.0)).abs() < 1e-12);
    }

    #[test]
    fn the_solver_solves() {
        let m = system(0.37);
        let want = [0.3, -1.2, 0.7, 2.0, -0.4, 0.05];
        let mut b = [0.0; 6];
        for i in 0..6 {
            b[i] = (0..6).map(|j| m[i][j] * want[j]).sum();
        }
        let a = solve6(m, b);
        for (x, y) in a.iter().zip(&want) {
            assert!((x - y).abs() < 1e-9, "{a:?}");
        }
    }

    #[test]
    fn crossing_surfaces_are_invalid() {
        // Lower crest raised to its top, upper crest at its bottom, thick trailing edge flipped.
        let mut g = BASE;
        g[2] = 0.0;
        g[6] = 1.0;
        g[9] = 0.0;
        g[8] = 1.0;
        assert!(!shape(&g, &Stations::sail()).valid);
    }

    #[test]
    fn a_row_is_the_same_alone_or_in_a_batch() {
        let st = Stations::sail();
        let mut batch = Vec::new();
        for i in 0..2000 {
            batch.extend(BASE.iter().map(|g| (g + 0.0137 * i as f64) % 1.0));
        }
        let all = shapes(&batch, &st).unwrap();
        for i in [0usize, 5, 1999] {
            assert_eq!(shape(&batch[i * GENES..(i + 1) * GENES], &st), all[i]);
        }
    }

    #[test]
    fn bad_genes_are_an_error() {
        let st = Stations::sail();
        assert!(shapes(&[0.5; 9], &st).is_err());
        let mut g = BASE;
        g[3] = 1.5;
        assert!(shapes(&g, &st).is_err());
        g[3] = f64::NAN;
        assert!(shapes(&g, &st).is_err());
        assert!(Stations::new(vec![0.5, 1.2]).is_err());
    }

    #[test]
    fn drag_fitness_is_clipped() {
        assert_eq!(drag_fitness(0.01, 0.5, 0.2, 0.08, 0.5), 0.0); // area over twice A0
        assert_eq!(drag_fitness(2.0, 0.5, 0.08, 0.08, 0.5), 0.0); // cD over 1
        let f = drag_fitness(0.01, 0.6, 0.08, 0.08, 0.5);
        assert!((f + 0.01f64.ln()).abs() < 1e-15);
    }
}
