//! Gaussian mutation of a batch of parents (docs/design.md §5): child = clip(parent +
//! N(0, sigma_j^2), lower_j, upper_j). Here rather than in numpy because the
//! normal draws were the largest Python cost of a MAP-Elites generation; the
//! caller passes a seed drawn from its own generator, so runs stay
//! reproducible from one RNG state.

use crate::error::{invalid, Result};
use crate::rng::Rng;

/// Check the mutation's settings: `sigma`, `lower`, `upper` of one length
/// `d ≥ 1`, sigma finite and ≥ 0, `lower ≤ upper`.
pub fn check(sigma: &[f64], lower: &[f64], upper: &[f64]) -> Result<()> {
    let d = sigma.len();
    if d == 0 || lower.len() != d || upper.len() != d {
        return invalid(format!(
            "mutation needs sigma, lower and upper of one length, got {d}, {} and {}",
            lower.len(),
            upper.len()
        ));
    }
    if sigma.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return invalid("mutation sigma must be finite and >= 0");
    }
    if lower.iter().zip(upper).any(|(l, u)| !(l <= u)) {
        return invalid("every lower bound must be <= its upper bound");
    }
    Ok(())
}

/// Mutate `rows` (rows of `sigma.len()`, settings [`check`]ed) in place
/// with draws from `rng`, gene by gene in row-major order.
pub fn mutate_with(rows: &mut [f64], sigma: &[f64], lower: &[f64], upper: &[f64], rng: &mut Rng) {
    let d = sigma.len();
    for row in rows.chunks_exact_mut(d) {
        for j in 0..d {
            let z = rng.normal();
            row[j] = (row[j] + sigma[j] * z).clamp(lower[j], upper[j]);
        }
    }
}

/// Mutate `parents` (rows of `sigma.len()`) in place, the draws from a
/// stream seeded with `seed`.
pub fn mutate(
    parents: &mut [f64],
    sigma: &[f64],
    lower: &[f64],
    upper: &[f64],
    seed: u64,
) -> Result<()> {
    check(sigma, lower, upper)?;
    let d = sigma.len();
    if parents.len() % d != 0 {
        return invalid(format!(
            "mutation needs parents of width {d}, got {} values",
            parents.len()
        ));
    }
    mutate_with(parents, sigma, lower, upper, &mut Rng::new(seed));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_clipped_and_spread() {
        let n = 20000;
        let mut a = vec![0.0; n * 2];
        mutate(&mut a, &[1.0, 0.0], &[-10.0, -1.0], &[10.0, 1.0], 7).unwrap();
        let mut b = vec![0.0; n * 2];
        mutate(&mut b, &[1.0, 0.0], &[-10.0, -1.0], &[10.0, 1.0], 7).unwrap();
        assert_eq!(a, b);
        let col0: Vec<f64> = a.chunks(2).map(|r| r[0]).collect();
        let mean = col0.iter().sum::<f64>() / n as f64;
        let var = col0.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        assert!(a.chunks(2).all(|r| r[1] == 0.0));
        let mut c = vec![9.5; 100];
        mutate(&mut c, &[5.0], &[-10.0], &[10.0], 1).unwrap();
        assert!(c.iter().all(|v| (-10.0..=10.0).contains(v)));
        assert!(mutate(&mut c, &[1.0, 1.0], &[0.0], &[1.0], 1).is_err());
        assert!(mutate(&mut c, &[f64::NAN], &[0.0], &[1.0], 1).is_err());
    }
}
