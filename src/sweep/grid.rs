//! The grid of a sweep: a base configuration and the axes that vary.

use crate::physics::params::ParamError;
use crate::simulation::RunConfig;
use serde::{Deserialize, Serialize};

/// One varied parameter and its values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepAxis {
    /// Parameter name (one of [`AXIS_NAMES`]).
    pub name: String,
    /// Its values, in sweep order.
    pub values: Vec<f64>,
}

/// A sweep: the base case and the axes; cases are the Cartesian product, first axis outermost.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepGrid {
    /// Everything not varied.
    pub base: RunConfig,
    /// The varied parameters.
    pub axes: Vec<SweepAxis>,
}

/// One case of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepCase {
    /// Index in the full grid (stable across shards).
    pub index: usize,
    /// Its configuration.
    pub config: RunConfig,
}

impl SweepCase {
    /// Folder name of the case inside the sweep's `cases/` folder.
    pub fn folder(&self) -> String {
        format!("case-{:05}", self.index)
    }
}

/// Most cases of one sweep.
pub const MAX_CASES: usize = 100_000;

/// The I-th of N slices of a grid (0 <= I < N); case k belongs to slice k mod N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Slice index I.
    pub index: usize,
    /// Number of slices N.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses "I/N".
    pub fn parse(spec: &str) -> Result<Self, String> {
        let bad = || format!("invalid `shard` = \"{spec}\": expected I/N with 0 <= I < N");
        let (i, n) = spec.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether case `k` belongs to this slice.
    pub fn holds(&self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// Builds [`AXIS_NAMES`] and [`set_parameter`] from
/// [`crate::physics::params::physics_parameters`]: the numbers are the axes.
macro_rules! sweep_axes {
    (reals { $($r:ident: $rh:literal, $rs:literal;)* }
     count { $c:ident: $ch:literal, $cs:literal; }
     choices { $($k:ident: $kt:ty, $kh:literal;)* }) => {
        /// The parameters a sweep can vary, by their TOML names.
        pub const AXIS_NAMES: &[&str] = &[$(stringify!($r),)* stringify!($c)];

        /// Sets parameter `name` of `config` to `value`.
        pub fn set_parameter(
            config: &mut RunConfig,
            name: &str,
            value: f64,
        ) -> Result<(), ParamError> {
            let p = &mut config.params;
            match name {
                $(stringify!($r) => p.$r = value,)*
                stringify!($c) => {
                    if value.fract() != 0.0 || !(0.0..=1e9).contains(&value) {
                        return Err(ParamError::new(
                            stringify!($c),
                            value,
                            "a whole number >= 16",
                        ));
                    }
                    p.$c = value as usize;
                }
                _ => {
                    return Err(ParamError::new(
                        "axis",
                        name,
                        format!("one of {}", AXIS_NAMES.join(", ")),
                    ))
                }
            }
            Ok(())
        }
    };
}
crate::physics::params::physics_parameters!(sweep_axes!);

impl SweepGrid {
    /// Number of cases in the full grid.
    pub fn len(&self) -> usize {
        self.checked_len().unwrap_or(usize::MAX)
    }

    /// The number of cases, `None` if it overflows.
    pub fn checked_len(&self) -> Option<usize> {
        self.axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
    }

    /// The number of cases if at most [`MAX_CASES`], else the error to report (a
    /// grid of 1e10 cases aborted allocating 1.9 TB).
    pub fn bounded_len(&self) -> Result<usize, String> {
        match self.checked_len() {
            Some(n) if n <= MAX_CASES => Ok(n),
            n => Err(format!(
                "the grid has {} cases ({}), more than the {MAX_CASES} one sweep runs: use \
                 fewer values, or split it into several sweeps",
                n.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string()),
                self.axes
                    .iter()
                    .map(|a| format!("{} x{}", a.name, a.values.len()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }

    /// Whether the grid has no case.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every case of the full grid, in index order; fails on the first value that cannot be set.
    pub fn cases(&self) -> Result<Vec<SweepCase>, ParamError> {
        let n = self.len().min(MAX_CASES);
        let mut cases = Vec::with_capacity(n);
        for index in 0..n {
            let mut config = self.base.clone();
            let mut rest = index;
            for axis in self.axes.iter().rev() {
                let k = rest % axis.values.len();
                rest /= axis.values.len();
                set_parameter(&mut config, &axis.name, axis.values[k])?;
            }
            cases.push(SweepCase { index, config });
        }
        Ok(cases)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_are_the_cartesian_product_first_axis_outermost() {
        let grid = SweepGrid {
            base: RunConfig::default(),
            axes: vec![
                SweepAxis {
                    name: "phi0".into(),
                    values: vec![0.1, 0.2],
                },
                SweepAxis {
                    name: "u".into(),
                    values: vec![5.0, 10.0, 20.0],
                },
            ],
        };
        let cases = grid.cases().unwrap();
        assert_eq!(cases.len(), 6);
        assert_eq!(
            (cases[0].config.params.phi0, cases[0].config.params.u),
            (0.1, 5.0)
        );
        assert_eq!(
            (cases[2].config.params.phi0, cases[2].config.params.u),
            (0.1, 20.0)
        );
        assert_eq!(
            (cases[3].config.params.phi0, cases[3].config.params.u),
            (0.2, 5.0)
        );
        assert_eq!(cases[5].folder(), "case-00005");
    }

    #[test]
    fn shards_partition_the_grid() {
        let shards: Vec<Shard> = (0..3)
            .map(|i| Shard::parse(&format!("{i}/3")).unwrap())
            .collect();
        for k in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.holds(k)).count(), 1);
        }
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("1").is_err());
        assert!(Shard::parse("a/2").is_err());
    }

    #[test]
    fn unknown_axes_and_fractional_cells_are_refused() {
        let mut c = RunConfig::default();
        assert!(set_parameter(&mut c, "phi_zero", 1.0)
            .unwrap_err()
            .to_string()
            .contains("one of phi0"));
        assert!(set_parameter(&mut c, "cells", 100.5).is_err());
        set_parameter(&mut c, "cells", 128.0).unwrap();
        assert_eq!(c.params.cells, 128);
    }
}
