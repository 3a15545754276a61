//! The runs of reference solutions, kept on disk so that a repeated or extended request (more
//! grids, a tighter tolerance, after an interruption) runs only what is new.
//!
//! One JSON file per run, named by the FNV-1a hash of its key: the program version and the run's
//! whole configuration (case, grid, N, solver, rtol, t_end, output times). The file holds the key
//! itself, the result and a checksum of both; an entry is used only if its key equals the
//! request's and the checksum matches (a crafted or damaged file is ignored and run again, never
//! trusted). Files are written atomically, so two processes sharing a cache at worst run the
//! same grid twice.

use super::GridResult;
use crate::io::summary::{fnv1a, version};
use crate::simulation::RunConfig;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The default folder: `reference-runs` beside `compare`'s cache
/// ([`crate::comparison::cache::default_folder`]), in the user's cache folder; None without one.
pub fn default_folder() -> Option<PathBuf> {
    crate::comparison::cache::default_folder()
        .and_then(|d| d.parent().map(|p| p.join("reference-runs")))
}

/// A cache folder.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
}

/// The largest cache entry read [bytes] (an entry is a few kB).
const MAX_ENTRY: u64 = 1 << 20;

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

    fn key(config: &RunConfig) -> Value {
        json!({"program": "gelcollapse", "version": version(), "config": config})
    }

    fn path(&self, key: &Value) -> PathBuf {
        self.dir
            .join(format!("{:016x}.json", fnv1a(key.to_string().as_bytes())))
    }

    fn checksum(key: &Value, result: &Value) -> String {
        format!("{:016x}", fnv1a(format!("{key}{result}").as_bytes()))
    }

    /// The cached result of `config`'s run, if a valid entry holds it.
    pub fn get(&self, config: &RunConfig) -> Option<GridResult> {
        let key = Self::key(config);
        let path = self.path(&key);
        let meta = std::fs::metadata(&path).ok()?;
        if !meta.is_file() || meta.len() > MAX_ENTRY {
            return None;
        }
        let entry: Value = serde_json::from_str(&std::fs::read_to_string(&path).ok()?).ok()?;
        let result = entry.get("result")?;
        if entry.get("key") != Some(&key)
            || entry.get("checksum").and_then(Value::as_str) != Some(&Self::checksum(&key, result))
        {
            return None;
        }
        let g: GridResult = serde_json::from_value(result.clone()).ok()?;
        let sane = g.cells == config.params.cells
            && g.h.len() + 1 >= config.times.len()
            && g.h.iter().all(|h| (0.0..=1.0).contains(h))
            && g.delay_time.map_or(true, |t| t.is_finite() && t >= 0.0);
        sane.then_some(g)
    }

    /// Stores `result` of `config`'s run.
    pub fn put(&self, config: &RunConfig, result: &GridResult) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let key = Self::key(config);
        let value = serde_json::to_value(result).map_err(std::io::Error::other)?;
        let entry = json!({
            "key": key,
            "result": value,
            "checksum": Self::checksum(&key, &value),
        });
        crate::io::atomic::write_atomic(&self.path(&key), entry.to_string().as_bytes())
    }
}
