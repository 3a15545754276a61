//! The cache of computed results (`compare`'s references, `converge`'s runs, `reference`'s
//! grids): one JSON file per result, named by a hash of its whole
//! configuration and the program's version, so that a second comparison of the same case costs
//! no solve and a changed program never reads an old reference.
//!
//! A file that cannot be read or parsed, whose stored configuration is not the one asked for
//! (a hash collision, a crafted file), or whose value does not match its checksum (an edit), is
//! ignored and recomputed; a cache that cannot be written costs the next run a solve, never this
//! run its result. The checksum (FNV-1a 64 of the value's JSON text) detects an edit and
//! damage, not a forgery that recomputes it.

use crate::io::atomic::write_atomic;
use crate::io::read::{read_text_capped, JSON_CAP};
use crate::io::summary::{fnv1a, version};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The default cache folder: `$XDG_CACHE_HOME/gelcollapse/references`, else
/// `$HOME/.cache/gelcollapse/references` (None without either).
pub fn default_folder() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|v| !v.is_empty())
                .map(|h| PathBuf::from(h).join(".cache"))
        })?;
    Some(base.join("gelcollapse").join("references"))
}

/// A cache file: the value with the checksum of its JSON text ([`checksum`]).
#[derive(Serialize, Deserialize)]
struct Entry {
    version: String,
    key: serde_json::Value,
    value: serde_json::Value,
    checksum: String,
}

/// The checksum of a value as stored: FNV-1a 64 of its compact JSON text (floats round-trip
/// exactly, so the text read back is the text written).
fn checksum(value: &serde_json::Value) -> String {
    format!("{:016x}", fnv1a(value.to_string().as_bytes()))
}

/// The file of `key`'s value under `what` in `dir`.
fn path_of(dir: &Path, what: &str, key: &serde_json::Value) -> Result<PathBuf, String> {
    let text = serde_json::to_string(&(version(), key)).map_err(|e| e.to_string())?;
    Ok(dir.join(format!("{what}-{:016x}.json", fnv1a(text.as_bytes()))))
}

/// The value stored for `key` under `what` in `dir`, if a valid entry holds it (this
/// program's version, the same key, the checksum right).
pub fn load<T: DeserializeOwned>(dir: &Path, what: &str, key: &impl Serialize) -> Option<T> {
    let key = serde_json::to_value(key).ok()?;
    let path = path_of(dir, what, &key).ok()?;
    read_text_capped(&path, JSON_CAP)
        .ok()
        .and_then(|t| serde_json::from_str::<Entry>(&t).ok())
        .filter(|e| e.version == version() && e.key == key && e.checksum == checksum(&e.value))
        .and_then(|e| serde_json::from_value::<T>(e.value).ok())
}

/// Stores `value` for `key` under `what` in `dir`; a cache that cannot be written is left
/// as it is (the next call computes again).
pub fn store<T: Serialize>(dir: &Path, what: &str, key: &impl Serialize, value: &T) {
    let (Ok(key), Ok(stored)) = (serde_json::to_value(key), serde_json::to_value(value)) else {
        return;
    };
    let Ok(path) = path_of(dir, what, &key) else {
        return;
    };
    let entry = Entry {
        version: version().to_string(),
        key,
        checksum: checksum(&stored),
        value: stored,
    };
    if let Ok(text) = serde_json::to_string(&entry) {
        if std::fs::create_dir_all(dir).is_ok() {
            let _ = write_atomic(&path, text.as_bytes());
        }
    }
}

/// `compute()`'s value for `key`, from `dir`'s file for it when there is a valid one; else
/// computed and stored. Returns the value and whether it came from the cache.
pub fn cached<T: Serialize + DeserializeOwned>(
    dir: Option<&Path>,
    what: &str,
    key: &impl Serialize,
    compute: impl FnOnce() -> Result<T, String>,
) -> Result<(T, bool), String> {
    let Some(dir) = dir else {
        return compute().map(|v| (v, false));
    };
    if let Some(value) = load(dir, what, key) {
        return Ok((value, true));
    }
    let value = compute()?;
    store(dir, what, key, &value);
    Ok((value, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cached_value_is_reused_and_a_crafted_or_stale_file_is_recomputed() {
        let dir = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let mut get = |key: &str| {
            cached(Some(dir.path()), "t", &key, || {
                calls += 1;
                Ok(vec![1.0, 2.0])
            })
            .unwrap()
        };
        assert_eq!(get("a"), (vec![1.0, 2.0], false));
        assert_eq!(get("a"), (vec![1.0, 2.0], true));
        assert!(!get("b").1);
        // Overwrite a's file with another key's entry: it must not be taken for a's.
        let files: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(files.len(), 2);
        for f in &files {
            std::fs::write(f, r#"{"version":"0","key":"a","value":[9.0]}"#).unwrap();
        }
        assert_eq!(get("a"), (vec![1.0, 2.0], false));
        assert_eq!(calls, 3);
        let (v, hit) = cached(None, "t", &"a", || Ok(3)).unwrap();
        assert_eq!((v, hit), (3, false));
    }

    #[test]
    fn an_edited_value_fails_its_checksum_and_is_recomputed() {
        let dir = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let mut get = || {
            cached(Some(dir.path()), "t", &"k", || {
                calls += 1;
                Ok(vec![0.5, 0.25])
            })
            .unwrap()
        };
        assert_eq!(get(), (vec![0.5, 0.25], false));
        assert_eq!(get(), (vec![0.5, 0.25], true));
        let file = std::fs::read_dir(dir.path())
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let mut entry: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        entry["value"][0] = serde_json::Value::from(0.55);
        std::fs::write(&file, entry.to_string()).unwrap();
        assert_eq!(get(), (vec![0.5, 0.25], false));
        assert_eq!(get(), (vec![0.5, 0.25], true));
        assert_eq!(calls, 2);
    }
}
