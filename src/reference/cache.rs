//! The runs of reference solutions, kept on disk so that a repeated or extended request (more
//! grids, more times, a later end, a tighter tolerance, after an interruption) runs only what is
//! new.
//!
//! One JSON file per grid, named by the FNV-1a hash of its key: the program version and the
//! run's whole configuration (case, grid, N, solver, rtol) except its output times and end
//! time. The file holds h at every time any run of that grid reached, T_d, and a checksum; an
//! entry is used only if its key equals the request's and the checksum matches (a crafted or
//! damaged file is ignored and run again, never trusted). A request for times the entry lacks
//! runs the grid again only to the latest of them and adds them to the entry: a time-marching
//! run cannot be interpolated to the tolerances asked of a reference. Values of one grid may
//! thus come from runs with different stop times; they agree within the time error that every
//! reference measures and adds to its bars. Files are written atomically, so two processes
//! sharing a cache at worst run the same grid twice.

use super::GridResult;
use crate::io::summary::{fnv1a, version};
use crate::simulation::RunConfig;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The default folder: `reference-runs` beside `compare`'s cache
/// ([`crate::io::cache::default_folder`]), in the user's cache folder; None without one.
pub fn default_folder() -> Option<PathBuf> {
    crate::io::cache::default_folder().and_then(|d| d.parent().map(|p| p.join("reference-runs")))
}

/// What the cache keeps of one grid: h at every time its runs reached, and T_d.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Cells N.
    pub cells: usize,
    /// Relative tolerance of its runs.
    pub rtol: f64,
    /// The latest time a run of this grid reached \[t_s\].
    pub t_reached: f64,
    /// Output times \[t_s\], increasing.
    pub times: Vec<f64>,
    /// h at each \[H\].
    pub h: Vec<f64>,
    /// T_d \[t_s\], if a run reached it.
    pub delay_time: Option<f64>,
    /// Accepted steps of the longest run.
    pub steps: u64,
    /// Wall time of the longest run \[s\].
    pub wall_s: f64,
}

/// A run that would complete an entry for a request.
#[derive(Clone, Debug, PartialEq)]
pub struct Missing {
    /// The request's times the entry lacks.
    pub times: Vec<f64>,
    /// How far the run must go \[t_s\].
    pub t_end: f64,
}

impl Entry {
    /// The request's values, or the run that would supply what is missing.
    pub fn answer(&self, times: &[f64], t_end: f64, delay: bool) -> Result<GridResult, Missing> {
        let missing: Vec<f64> = times
            .iter()
            .copied()
            .filter(|t| self.index(*t).is_none())
            .collect();
        let delay_unknown = delay && self.delay_time.is_none() && self.t_reached < t_end;
        if missing.is_empty() && !delay_unknown {
            return Ok(GridResult {
                cells: self.cells,
                rtol: self.rtol,
                h: times
                    .iter()
                    .map(|&t| self.h[self.index(t).expect("present")])
                    .collect(),
                delay_time: self.delay_time.filter(|&d| d <= t_end),
                steps: self.steps,
                wall_s: self.wall_s,
                cached: true,
            });
        }
        let last = missing.last().copied().unwrap_or(0.0);
        Err(Missing {
            t_end: if delay_unknown { t_end } else { last },
            times: missing,
        })
    }

    fn index(&self, t: f64) -> Option<usize> {
        self.times.binary_search_by(|x| x.total_cmp(&t)).ok()
    }

    /// Adds `other`'s times (values already held are kept), its T_d if this one has none, and
    /// takes its cost if it ran further.
    pub fn merge(&mut self, other: &Entry) {
        for (&t, &h) in other.times.iter().zip(&other.h) {
            if let Err(i) = self.times.binary_search_by(|x| x.total_cmp(&t)) {
                self.times.insert(i, t);
                self.h.insert(i, h);
            }
        }
        self.delay_time = self.delay_time.or(other.delay_time);
        if other.t_reached > self.t_reached {
            self.t_reached = other.t_reached;
            self.steps = other.steps;
            self.wall_s = other.wall_s;
        }
    }

    /// Whether the entry is one a run could have produced for `config`.
    fn sane(&self, config: &RunConfig) -> bool {
        self.cells == config.params.cells
            && self.rtol == config.solver.rtol
            && self.times.len() == self.h.len()
            && self.t_reached.is_finite()
            && self.times.windows(2).all(|w| w[0] < w[1])
            && self.times.iter().all(|&t| t > 0.0 && t <= self.t_reached)
            && self.h.iter().all(|h| (0.0..=1.0).contains(h))
            && self.delay_time.map_or(true, |t| {
                t.is_finite() && (0.0..=self.t_reached).contains(&t)
            })
            && self.wall_s.is_finite()
            && self.wall_s >= 0.0
    }
}

/// A cache folder.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
}

/// The largest cache entry read [bytes] (an entry is a few kB; 1e4 times are 300 kB).
const MAX_ENTRY: u64 = 4 << 20;

impl Cache {
    /// The cache in `dir` (created on the first write).
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
        }
    }

    /// Its folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The key of `config`'s grid: everything but its output and end times.
    fn key(config: &RunConfig) -> Value {
        let grid = RunConfig {
            t_end: 0.0,
            times: Vec::new(),
            ..config.clone()
        };
        json!({"program": "gelcollapse", "version": version(), "grid": grid})
    }

    fn path(&self, key: &Value) -> PathBuf {
        self.dir
            .join(format!("{:016x}.json", fnv1a(key.to_string().as_bytes())))
    }

    fn checksum(key: &Value, entry: &Value) -> String {
        format!("{:016x}", fnv1a(format!("{key}{entry}").as_bytes()))
    }

    /// The entry of `config`'s grid, if a valid one is stored.
    pub fn get(&self, config: &RunConfig) -> Option<Entry> {
        let key = Self::key(config);
        let path = self.path(&key);
        let meta = std::fs::metadata(&path).ok()?;
        if !meta.is_file() || meta.len() > MAX_ENTRY {
            return None;
        }
        let file: Value = serde_json::from_str(&std::fs::read_to_string(&path).ok()?).ok()?;
        let entry = file.get("entry")?;
        if file.get("key") != Some(&key)
            || file.get("checksum").and_then(Value::as_str) != Some(&Self::checksum(&key, entry))
        {
            return None;
        }
        let e: Entry = serde_json::from_value(entry.clone()).ok()?;
        e.sane(config).then_some(e)
    }

    /// Stores `entry` as `config`'s grid's.
    pub fn put(&self, config: &RunConfig, entry: &Entry) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let key = Self::key(config);
        let value = serde_json::to_value(entry).map_err(std::io::Error::other)?;
        let file = json!({
            "key": key,
            "entry": value,
            "checksum": Self::checksum(&key, &value),
        });
        crate::io::atomic::write_atomic(&self.path(&key), file.to_string().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(times: &[f64], t_reached: f64, delay: Option<f64>) -> Entry {
        Entry {
            cells: 200,
            rtol: 1e-8,
            t_reached,
            times: times.to_vec(),
            h: times.iter().map(|t| 1.0 - 0.1 * t).collect(),
            delay_time: delay,
            steps: 10,
            wall_s: 0.1,
        }
    }

    #[test]
    fn an_entry_answers_only_what_it_holds_and_names_the_run_that_completes_it() {
        let e = entry(&[0.5, 1.0, 2.0], 2.0, Some(0.04));
        let g = e.answer(&[1.0, 2.0], 2.0, true).unwrap();
        assert_eq!(g.h, vec![0.9, 0.8]);
        assert_eq!(g.delay_time, Some(0.04));
        // A new time runs only to that time.
        let m = e.answer(&[0.7, 1.0], 2.0, true).unwrap_err();
        assert_eq!(
            m,
            Missing {
                times: vec![0.7],
                t_end: 0.7
            }
        );
        // T_d not reached by 2 t_s: a request to 3 t_s runs to 3.
        let late = entry(&[1.0], 2.0, None);
        let m = late.answer(&[1.0], 3.0, true).unwrap_err();
        assert_eq!(
            m,
            Missing {
                times: vec![],
                t_end: 3.0
            }
        );
        assert!(late.answer(&[1.0], 2.0, true).unwrap().delay_time.is_none());
        // A T_d beyond the request's end is not the request's.
        let g = entry(&[0.01], 2.0, Some(0.04))
            .answer(&[0.01], 0.02, true)
            .unwrap();
        assert_eq!(g.delay_time, None);
    }

    #[test]
    fn merging_adds_new_times_in_order_and_keeps_the_values_held() {
        let mut e = entry(&[0.5, 2.0], 2.0, None);
        let mut other = entry(&[0.5, 1.0, 3.0], 3.0, Some(2.5));
        other.h[0] = 0.0;
        e.merge(&other);
        assert_eq!(e.times, vec![0.5, 1.0, 2.0, 3.0]);
        assert_eq!(e.h, vec![0.95, 0.9, 0.8, 0.7]);
        assert_eq!((e.t_reached, e.delay_time), (3.0, Some(2.5)));
    }
}
