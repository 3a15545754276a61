//! A solution this program did not compute (a user's own explicit code, another program),
//! read and checked: h(t), and optionally the profiles phi(z, t) on the solver's own uniform
//! grid of cell averages.

use crate::fitting::data::{load, DataUnits};
use crate::io::read::NumericTable;
use crate::physics::scales::compact;
use crate::physics::units::Units;
use std::path::Path;

/// Profiles at output times: cell averages of phi on a uniform grid of N cells over [0, H].
#[derive(Clone, Debug, PartialEq)]
pub struct Profiles {
    /// Output times \[t_s\], increasing.
    pub times: Vec<f64>,
    /// phi at each time, N cells, bottom first.
    pub phi: Vec<Vec<f64>>,
}

impl Profiles {
    /// The grid's cell count N.
    pub fn cells(&self) -> usize {
        self.phi.first().map_or(0, Vec::len)
    }
}

/// A solution to compare: the interface h(t) and optionally the profiles.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// Times \[t_s\], increasing.
    pub t: Vec<f64>,
    /// The interface height at each \[H\], in (0, 1].
    pub h: Vec<f64>,
    /// The profiles, if given.
    pub profiles: Option<Profiles>,
    /// T_d \[t_s\] as the solver found it, if given (else it is estimated from the samples).
    pub delay_time: Option<f64>,
}

/// Slack on h <= H and on the cell centres, for values printed with ten digits.
const SLACK: f64 = 1e-9;

impl Solution {
    /// A solution from arrays, checked: equal lengths, at least one row, finite increasing
    /// times >= 0, 0 < h <= H, and profiles of one grid (N >= 2) with -[`PHI_ROUNDOFF`] <= phi < 1 at
    /// increasing times. `row_name(i)` names row i in errors (a file's line, or an index).
    pub fn new(
        t: Vec<f64>,
        h: Vec<f64>,
        profiles: Option<Profiles>,
        delay_time: Option<f64>,
        row_name: &dyn Fn(usize) -> String,
    ) -> Result<Self, String> {
        if t.len() != h.len() {
            return Err(format!(
                "t has {} values and h has {}: they must be equal",
                t.len(),
                h.len()
            ));
        }
        if t.is_empty() {
            return Err("the solution has no rows".into());
        }
        check_times("t", &t, row_name)?;
        for (i, &x) in h.iter().enumerate() {
            if !(x.is_finite() && x > 0.0 && x <= 1.0 + SLACK) {
                let hint = if x > 1.0 + SLACK {
                    " (h is in units of H; a height in metres needs units \"si\")"
                } else {
                    ""
                };
                return Err(format!(
                    "{}: h = {x} lies outside (0, 1] H{hint}",
                    row_name(i)
                ));
            }
        }
        if let Some(p) = &profiles {
            if p.times.len() != p.phi.len() {
                return Err(format!(
                    "{} profile times and {} profiles: they must be equal",
                    p.times.len(),
                    p.phi.len()
                ));
            }
            if p.times.is_empty() {
                return Err("the profiles are empty".into());
            }
            check_times("profile time", &p.times, &|i| format!("profile {i}"))?;
            let n = p.cells();
            let min = crate::physics::params::MIN_CELLS;
            if n < min {
                return Err(format!("profiles of {n} cells: at least {min} are needed"));
            }
            for (k, phi) in p.phi.iter().enumerate() {
                if phi.len() != n {
                    return Err(format!(
                        "profile {k} (t = {}) has {} cells, the first has {n}: one grid is needed",
                        p.times[k],
                        phi.len()
                    ));
                }
                if let Some((i, x)) = phi.iter().enumerate().find(|(_, x)| !admissible(**x)) {
                    return Err(format!(
                        "profile {k} (t = {}), cell {i}: {}",
                        p.times[k],
                        inadmissible(*x)
                    ));
                }
            }
        }
        if let Some(td) = delay_time {
            if !(td.is_finite() && td > 0.0) {
                return Err(format!(
                    "invalid `delay_time` = {td}: must be finite and > 0"
                ));
            }
        }
        Ok(Self {
            t,
            h,
            profiles,
            delay_time,
        })
    }

    /// Reads `interface` (CSV with a header naming `t` and `h`, read as `fit` reads measured
    /// data, so other columns are ignored and this program's interface.csv serves) and
    /// optionally `profiles` (CSV with columns `t`, `z`, `phi`, one row per cell and time, as
    /// this program's profiles.csv), in `units` (converted with `scales`).
    pub fn read(
        interface: &Path,
        profiles: Option<&Path>,
        units: DataUnits,
        scales: &Units,
        delay_time: Option<f64>,
    ) -> Result<Self, String> {
        let origin = interface.display().to_string();
        let data = load(interface, units, scales).map_err(|e| e.to_string())?;
        let (ts, ls) = match units {
            DataUnits::Natural => (1.0, 1.0),
            DataUnits::Si => (scales.time_s, scales.length_m),
        };
        let profiles = profiles.map(|p| read_profiles(p, ts, ls)).transpose()?;
        let delay_time = delay_time.map(|x| x / ts);
        Self::new(data.t, data.h, profiles, delay_time, &|i| {
            format!("{origin} line {}", data.lines[i])
        })
    }

    /// T_d as given, or else from the samples: the first time with h < H, and the gap to the
    /// sample before it (how well the samples place it; 0 when given).
    pub fn delay(&self) -> Option<(f64, f64)> {
        if let Some(td) = self.delay_time {
            return Some((td, 0.0));
        }
        let k = self.h.iter().position(|&h| h < 1.0 - SLACK)?;
        let gap = if k == 0 {
            self.t[0]
        } else {
            self.t[k] - self.t[k - 1]
        };
        Some((self.t[k], gap))
    }
}

fn check_times(name: &str, t: &[f64], row_name: &dyn Fn(usize) -> String) -> Result<(), String> {
    for (i, &x) in t.iter().enumerate() {
        if !(x.is_finite() && x >= 0.0) {
            return Err(format!(
                "{}: {name} = {x} must be finite and >= 0",
                row_name(i)
            ));
        }
        if i > 0 && x <= t[i - 1] {
            return Err(format!(
                "{}: {name} = {x} does not come after the previous {name} = {} (times must \
                 increase)",
                row_name(i),
                t[i - 1]
            ));
        }
    }
    Ok(())
}

/// How far below 0 a profile's phi may lie: the round-off an error-controlled solver leaves in
/// the colloid-free cells (this program's IDA and CVODE leave -7e-11 on 200 cells at the default
/// atol 1e-10, its WENO5 -1.7e-7 at atol 1e-8), with a margin. Anything lower is no volume
/// fraction.
pub const PHI_ROUNDOFF: f64 = 1e-6;

/// Whether `phi` is a volume fraction of a profile: in [-[`PHI_ROUNDOFF`], 1).
fn admissible(phi: f64) -> bool {
    (-PHI_ROUNDOFF..1.0).contains(&phi)
}

/// Why `phi` is not [`admissible`].
fn inadmissible(phi: f64) -> String {
    format!(
        "phi = {} lies outside [-{}, 1) (a volume fraction; solver round-off down to -{} is \
         accepted)",
        compact(phi),
        compact(PHI_ROUNDOFF),
        compact(PHI_ROUNDOFF)
    )
}

/// Profiles from a long CSV table (`t`, `z`, `phi`): the rows of one time are one profile,
/// and their z must be the cell centres (i + 1/2)/N of a uniform grid, bottom first.
fn read_profiles(path: &Path, ts: f64, ls: f64) -> Result<Profiles, String> {
    let origin = path.display().to_string();
    let table = NumericTable::read(path)?;
    let (it, iz, ip) = (
        table.index("t", &origin)?,
        table.index("z", &origin)?,
        table.index("phi", &origin)?,
    );
    let mut groups: Vec<(f64, Vec<usize>)> = Vec::new();
    for (r, row) in table.rows.iter().enumerate() {
        let t = row[it] / ts;
        match groups.last_mut() {
            Some((t0, rows)) if *t0 == t => rows.push(r),
            _ => groups.push((t, vec![r])),
        }
    }
    let mut profiles = Profiles {
        times: Vec::new(),
        phi: Vec::new(),
    };
    for (t, rows) in groups {
        let n = rows.len();
        for (i, &r) in rows.iter().enumerate() {
            let phi = table.rows[r][ip];
            if !admissible(phi) {
                return Err(format!(
                    "{origin} line {}: cell {i} of t = {t}: {}",
                    table.lines[r],
                    inadmissible(phi)
                ));
            }
            let z = table.rows[r][iz] / ls;
            let centre = (i as f64 + 0.5) / n as f64;
            if (z - centre).abs() > 1e-6 / n as f64 + SLACK {
                return Err(format!(
                    "{origin} line {}: z = {z} H is not the centre {centre} of cell {i} of a \
                     uniform grid of {n} cells (the rows of t = {t} must list every cell, \
                     bottom first)",
                    table.lines[r]
                ));
            }
        }
        profiles.times.push(t);
        profiles
            .phi
            .push(rows.iter().map(|&r| table.rows[r][ip]).collect());
    }
    Ok(profiles)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn index(i: usize) -> String {
        format!("row {i}")
    }

    #[test]
    fn bad_solutions_are_refused_naming_the_row_and_the_reason() {
        let ok = || (vec![0.0, 1.0], vec![1.0, 0.8]);
        let cases: Vec<(Vec<f64>, Vec<f64>, &str)> = vec![
            (vec![0.0], vec![1.0, 0.9], "t has 1 values and h has 2"),
            (vec![], vec![], "no rows"),
            (
                vec![0.0, 0.0],
                vec![1.0, 0.9],
                "row 1: t = 0 does not come after",
            ),
            (
                vec![1.0, 0.5],
                vec![1.0, 0.9],
                "row 1: t = 0.5 does not come after",
            ),
            (
                vec![-1.0, 0.5],
                vec![1.0, 0.9],
                "row 0: t = -1 must be finite and >= 0",
            ),
            (
                vec![0.0, 1.0],
                vec![1.0, 0.0],
                "row 1: h = 0 lies outside (0, 1] H",
            ),
            (
                vec![0.0, 1.0],
                vec![0.05, 2.0],
                "a height in metres needs units \"si\"",
            ),
            (vec![0.0, 1.0], vec![1.0, f64::NAN], "row 1: h = NaN"),
        ];
        for (t, h, want) in cases {
            let e = Solution::new(t.clone(), h.clone(), None, None, &index).unwrap_err();
            assert!(e.contains(want), "{t:?} {h:?}: {e}");
        }
        let (t, h) = ok();
        assert!(Solution::new(t.clone(), h.clone(), None, None, &index).is_ok());
        let profile = |phi: Vec<Vec<f64>>| Profiles {
            times: vec![0.0; phi.len()]
                .iter()
                .enumerate()
                .map(|(i, _)| i as f64)
                .collect(),
            phi,
        };
        let with = |phi| Solution::new(t.clone(), h.clone(), Some(profile(phi)), None, &index);
        let e = with(vec![vec![0.1; 8]]).unwrap_err();
        assert!(e.contains("profiles of 8 cells: at least 16"), "{e}");
        let e = with(vec![vec![0.1; 16], vec![0.1; 17]]).unwrap_err();
        assert!(
            e.contains("profile 1 (t = 1) has 17 cells, the first has 16"),
            "{e}"
        );
        let mut bad = vec![0.1; 16];
        bad[3] = 1.5;
        let e = with(vec![bad]).unwrap_err();
        assert!(
            e.contains("cell 3: phi = 1.5 lies outside [-1e-6, 1)"),
            "{e}"
        );
        let mut roundoff = vec![0.1; 16];
        roundoff[3] = -7.3e-11;
        with(vec![roundoff]).unwrap();
        let mut negative = vec![0.1; 16];
        negative[3] = -2e-6;
        let e = with(vec![negative]).unwrap_err();
        assert!(e.contains("cell 3: phi = -2e-6 lies outside"), "{e}");
        let e = Solution::new(t, h, None, Some(-1.0), &index).unwrap_err();
        assert!(e.contains("delay_time"), "{e}");
    }

    #[test]
    fn the_delay_is_the_first_sample_below_h_unless_given() {
        let s = Solution::new(
            vec![0.0, 0.1, 0.2],
            vec![1.0, 1.0, 0.99],
            None,
            None,
            &index,
        )
        .unwrap();
        assert_eq!(s.delay(), Some((0.2, 0.1)));
        let s = Solution {
            delay_time: Some(0.15),
            ..s
        };
        assert_eq!(s.delay(), Some((0.15, 0.0)));
    }
}
