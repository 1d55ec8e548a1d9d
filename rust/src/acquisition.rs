//! SAIL's airfoil surrogate for a batch in one call: the PARSEC geometry
//! (`parsec`), the GPs of log cD and cL (`surrogate`) on the valid shapes,
//! and the drag fitness of the predicted cD (optimistic by κ standard
//! deviations of log cD) and cL with the shape's exact area. This is what
//! `udqd.sail.outputs.AirfoilOutputs` computes in numpy, to rounding.

use std::sync::Arc;

use crate::error::invalid;
use crate::parsec::{self, Stations, GENES};
use crate::surrogate::GpPredictor;
use crate::Result;

/// The acquisition (κ > 0: `mean(log cD) − κ · std(log cD)`) or the
/// prediction (κ = 0: the means) of the airfoil's objective.
#[derive(Debug, Clone)]
pub struct AirfoilSurrogate {
    log_cd: Arc<GpPredictor>,
    cl: Arc<GpPredictor>,
    lower: Vec<f64>,
    width: Vec<f64>,
    kappa: f64,
    base_area: f64,
    base_cl: f64,
    stations: Stations,
}

/// One batch's predictions; rows the geometry refuses are invalid, with
/// mean 0 and spread NaN (not predicted).
#[derive(Debug, Clone, Default)]
pub struct AirfoilPrediction {
    pub objective: Vec<f64>,
    pub valid: Vec<bool>,
    pub log_cd_mean: Vec<f64>,
    /// NaN where not predicted; 0 on predicted rows when κ = 0.
    pub log_cd_std: Vec<f64>,
    pub cl_mean: Vec<f64>,
}

impl AirfoilSurrogate {
    /// `log_cd` needs the spread when `kappa` > 0. The GPs' inputs are the
    /// genes scaled to the unit cube of `lower`..`upper`.
    pub fn new(
        log_cd: Arc<GpPredictor>,
        cl: Arc<GpPredictor>,
        lower: Vec<f64>,
        upper: Vec<f64>,
        kappa: f64,
        base_area: f64,
        base_cl: f64,
    ) -> Result<AirfoilSurrogate> {
        if log_cd.dim() != GENES || cl.dim() != GENES {
            return invalid(format!(
                "the airfoil's GPs take {GENES} inputs, got {} and {}",
                log_cd.dim(),
                cl.dim()
            ));
        }
        if lower.len() != GENES || upper.len() != GENES {
            return invalid(format!("lower and upper must hold {GENES} values each"));
        }
        if !lower
            .iter()
            .zip(&upper)
            .all(|(l, u)| l.is_finite() && u.is_finite() && u > l)
        {
            return invalid("lower and upper must be finite with upper > lower");
        }
        if !kappa.is_finite() || kappa < 0.0 {
            return invalid(format!("kappa must be finite and >= 0, got {kappa}"));
        }
        if kappa > 0.0 && !log_cd.has_std() {
            return invalid("kappa > 0 needs the log cD predictor's spread (built with l_inv)");
        }
        for (name, v) in [("base_area", base_area), ("base_cl", base_cl)] {
            if !v.is_finite() || v <= 0.0 {
                return invalid(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        let width = lower.iter().zip(&upper).map(|(l, u)| u - l).collect();
        Ok(AirfoilSurrogate {
            log_cd,
            cl,
            lower,
            width,
            kappa,
            base_area,
            base_cl,
            stations: Stations::sail(),
        })
    }

    /// The prediction of every shape of a row-major batch (N × 10 genes).
    pub fn predict(&self, genes: &[f64]) -> Result<AirfoilPrediction> {
        let shapes = parsec::shapes(genes, &self.stations)?;
        let n = shapes.len();
        let rows: Vec<usize> = (0..n).filter(|&i| shapes[i].valid).collect();
        let mut x = Vec::with_capacity(rows.len() * GENES);
        for &i in &rows {
            let g = &genes[i * GENES..(i + 1) * GENES];
            x.extend(
                g.iter()
                    .zip(&self.lower)
                    .zip(&self.width)
                    .map(|((v, l), w)| (v - l) / w),
            );
        }
        let mut out = AirfoilPrediction {
            objective: vec![0.0; n],
            valid: vec![false; n],
            log_cd_mean: vec![0.0; n],
            log_cd_std: vec![f64::NAN; n],
            cl_mean: vec![0.0; n],
        };
        if rows.is_empty() {
            return Ok(out);
        }
        let spread = self.kappa > 0.0;
        let (m_cd, s_cd) = self.log_cd.predict(&x, spread)?;
        let (m_cl, _) = self.cl.predict(&x, false)?;
        for (r, &i) in rows.iter().enumerate() {
            let sd = s_cd.as_ref().map_or(0.0, |s| s[r]);
            out.log_cd_mean[i] = m_cd[r];
            out.log_cd_std[i] = sd;
            out.cl_mean[i] = m_cl[r];
            // Optimism on drag: a lower log cD by κ standard deviations.
            let cd = (m_cd[r] - self.kappa * sd).exp();
            let f = parsec::drag_fitness(cd, m_cl[r], shapes[i].area, self.base_area, self.base_cl);
            if f.is_finite() {
                out.objective[i] = f;
                out.valid[i] = true;
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surrogate::{GpFit, Kernel};

    fn gp(y: f64, with_std: bool) -> Arc<GpPredictor> {
        // Two training points, far from each other: near them the mean is
        // about y_mean + y_std · (their target).
        let mut x = vec![0.2; GENES];
        x.extend(vec![0.8; GENES]);
        Arc::new(
            GpPredictor::new(GpFit {
                kernel: Kernel::SquaredExponential,
                x,
                length_scale: vec![0.3; GENES],
                alpha: vec![0.0, 0.0],
                amplitude: 1.0,
                noise: 1e-6,
                y_mean: y,
                y_std: 1.0,
                l_inv: with_std.then(|| vec![1.0, 0.0, 0.0, 1.0]),
            })
            .unwrap(),
        )
    }

    #[test]
    fn invalid_shapes_are_not_predicted_and_valid_ones_score_their_fitness() {
        let base = crate::parsec::BASE;
        let mut bad = base;
        bad[2] = 0.0;
        bad[6] = 1.0;
        bad[8] = 1.0;
        bad[9] = 0.0;
        let genes: Vec<f64> = base.iter().chain(&bad).copied().collect();
        let area = parsec::shape(&base, &Stations::sail()).area;
        let s = AirfoilSurrogate::new(
            gp(-4.0, true),
            gp(0.6, false),
            vec![0.0; GENES],
            vec![1.0; GENES],
            0.0,
            area,
            0.5,
        )
        .unwrap();
        let p = s.predict(&genes).unwrap();
        assert_eq!(p.valid, vec![true, false]);
        assert!((p.objective[0] - 4.0).abs() < 1e-12, "{:?}", p.objective);
        assert_eq!(p.log_cd_std[0], 0.0);
        assert!(p.log_cd_std[1].is_nan());
        assert_eq!((p.objective[1], p.log_cd_mean[1]), (0.0, 0.0));
        // κ > 0: optimism by the spread (the prior's, far from the data).
        let s = AirfoilSurrogate::new(
            gp(-4.0, true),
            gp(0.6, false),
            vec![0.0; GENES],
            vec![1.0; GENES],
            1.0,
            area,
            0.5,
        )
        .unwrap();
        let p = s.predict(&genes[..GENES]).unwrap();
        let sd = p.log_cd_std[0];
        assert!(sd > 0.0);
        assert!((p.objective[0] - (4.0 + sd)).abs() < 1e-12);
    }

    #[test]
    fn bad_settings_are_an_error() {
        let mk = |kappa: f64, cd: Arc<GpPredictor>| {
            AirfoilSurrogate::new(
                cd,
                gp(0.6, false),
                vec![0.0; GENES],
                vec![1.0; GENES],
                kappa,
                0.08,
                0.5,
            )
        };
        assert!(mk(1.0, gp(-4.0, false)).is_err()); // the spread is needed
        assert!(mk(f64::NAN, gp(-4.0, true)).is_err());
        assert!(mk(-1.0, gp(-4.0, true)).is_err());
        assert!(mk(0.0, gp(-4.0, false)).is_ok());
    }
}
