//! The reference cache of `compare`: one JSON file per reference, named by a hash of its whole
//! configuration and the program's version, so that a second comparison of the same case costs
//! no solve and a changed program never reads an old reference.
//!
//! A file that cannot be read or parsed, or whose stored configuration is not the one asked for
//! (a hash collision, a crafted file), is ignored and recomputed; a cache that cannot be written
//! costs the next run a solve, never this run its result.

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

#[derive(Serialize, Deserialize)]
struct Entry<T> {
    version: String,
    key: serde_json::Value,
    value: T,
}

/// `compute()`'s value for `key`, from `dir`'s file for it when there is a valid one; else
/// computed and stored. Returns the value and whether it came from the cache.
pub fn cached<T: Serialize + DeserializeOwned>(
    dir: Option<&Path>,
    what: &str,
    key: &impl Serialize,
    compute: impl FnOnce() -> Result<T, String>,
) -> Result<(T, bool), String> {
    let key = serde_json::to_value(key).map_err(|e| e.to_string())?;
    let Some(dir) = dir else {
        return compute().map(|v| (v, false));
    };
    let text = serde_json::to_string(&(version(), &key)).map_err(|e| e.to_string())?;
    let path = dir.join(format!("{what}-{:016x}.json", fnv1a(text.as_bytes())));
    let stored = read_text_capped(&path, JSON_CAP)
        .ok()
        .and_then(|t| serde_json::from_str::<Entry<T>>(&t).ok())
        .filter(|e| e.version == version() && e.key == key);
    if let Some(e) = stored {
        return Ok((e.value, true));
    }
    let value = compute()?;
    let entry = Entry {
        version: version().to_string(),
        key,
        value,
    };
    if let Ok(text) = serde_json::to_string(&entry) {
        if std::fs::create_dir_all(dir).is_ok() {
            let _ = write_atomic(&path, text.as_bytes());
        }
    }
    Ok((entry.value, false))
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
}
