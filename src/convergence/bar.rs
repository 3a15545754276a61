//! The error bar of a quantity measured on a grid sequence: its Richardson-extrapolated value
//! +- GCI_fine (Celik et al. 2008), as the claims table and `compare` state it.

use super::gci::{self, Estimate};
use super::ObservableStudy;

/// The error bar of a quantity: the extrapolated value +- GCI_fine.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    /// Richardson-extrapolated value (the finest value where no extrapolation exists).
    pub centre: f64,
    /// Half-width: GCI_fine in absolute terms (3 |f1 - f2| where no GCI exists).
    pub half_width: f64,
    /// The analysis behind it (observed order, flags).
    pub estimate: Estimate,
}

/// The bar of a sequence of (cells, value), coarsest first.
pub fn bar(values: &[(usize, f64)]) -> Option<Bar> {
    let grids: Vec<(f64, f64)> = values
        .iter()
        .filter(|(_, v)| v.is_finite())
        .map(|&(n, v)| (1.0 / n as f64, v))
        .collect();
    Bar::from_estimate(gci::analyse(&grids, &gci::Settings::default()))
}

impl Bar {
    /// The bar of an observable of a study, analysed as `converge` analyses it (its noise floor
    /// included); None where no grid measured it.
    pub fn of(o: &ObservableStudy) -> Option<Self> {
        Self::from_estimate(o.estimate.clone())
    }

    /// The bar of an analysis: the extrapolation where there is one (else the finest value)
    /// +- GCI_fine (else 3 |f1 - f2|; NaN from a single grid).
    pub fn from_estimate(estimate: Estimate) -> Option<Self> {
        let v = &estimate.values;
        let finest = *v.last()?;
        let fallback = match v.len() {
            0 | 1 => f64::NAN,
            k => 3.0 * (v[k - 1] - v[k - 2]).abs(),
        };
        Some(Self {
            centre: estimate.extrapolated.unwrap_or(finest),
            half_width: estimate.gci_abs.unwrap_or(fallback),
            estimate,
        })
    }
}
