//! The synthetic fitting study that the fit examples share (docs/fitting.md): h(t) of the
//! default case on `cells` cells from a plain CVODE run at 40 times from 0.1 to 4 t_s, plus
//! seeded Gaussian noise of SIGMA, fitted for phi0, phi_m and ell from a start 8%, 3% and 15%
//! off the truth.

use gelcollapse::fitting::synthetic::GaussianNoise;
use gelcollapse::fitting::{FitParameter, Measurements};
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, SolverSettings};

/// Noise of the synthetic data [H].
pub const SIGMA: f64 = 1e-3;
/// The fitted parameters.
pub const FREE: [FitParameter; 3] = [FitParameter::Phi0, FitParameter::PhiM, FitParameter::Ell];

/// The study's truth (the default case) and the noise-free h at its output times.
pub struct Study {
    /// The true parameters.
    pub truth: Params,
    /// Output times [t_s].
    pub times: Vec<f64>,
    /// h at `times` [H].
    pub h: Vec<f64>,
}

impl Study {
    /// The default case on `cells` cells, run once.
    pub fn new(cells: usize) -> Self {
        let truth = Params {
            cells,
            ..Params::default()
        };
        let times: Vec<f64> = (0..40).map(|i| 0.1 + 3.9 * i as f64 / 39.0).collect();
        let h = truth_h(&truth, &times);
        Self { truth, times, h }
    }

    /// The start of the fit: 8%, 3% and 15% off the truth in phi0, phi_m and l_R (ell).
    pub fn start(&self) -> Params {
        Params {
            phi0: 0.23,
            phi_m: 0.68,
            l_r: 1.1e-4,
            ..self.truth.clone()
        }
    }

    /// `h` plus Gaussian noise of SIGMA from `seed`, as a data file of 40 lines would give it.
    pub fn measurements(&self, seed: u64) -> Measurements {
        Measurements {
            lines: (2..2 + self.times.len()).collect(),
            t: self.times.clone(),
            h: GaussianNoise::new(seed).add_to(&self.h, SIGMA),
            sigma: Some(vec![SIGMA; self.h.len()]),
        }
    }
}

/// h at the output times `times` of a plain CVODE run of `params` (rtol 1e-9, atol 1e-12).
fn truth_h(params: &Params, times: &[f64]) -> Vec<f64> {
    let config = RunConfig {
        params: params.clone(),
        t_end: *times.last().expect("times"),
        times: times.to_vec(),
        solver: SolverSettings {
            kind: SolverKind::Cvode,
            rtol: 1e-9,
            atol: 1e-12,
            ..SolverSettings::default()
        },
    };
    let record = run(&config);
    assert!(record.failure.is_none(), "{:?}", record.failure);
    times
        .iter()
        .map(|&t| {
            record
                .trajectory
                .interface
                .iter()
                .find(|p| p.0 == t)
                .expect("a row at every output time")
                .1
        })
        .collect()
}
