//! Atomic file writes: a reader (or a crash) never sees a half-written output.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling of `path` used while it is being written.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Whether `name` is a temporary file of this module or of the plots: `.NAME.PID.tmp` or
/// `.NAME.PID-K.tmp.EXT`; returns the writer's pid.
pub fn temporary_pid(name: &str) -> Option<u32> {
    let (stem, tail) = name.strip_prefix('.')?.rsplit_once(".tmp")?;
    if !(tail.is_empty() || matches!(tail, ".png" | ".svg")) {
        return None;
    }
    stem.rsplit_once('.')?.1.split('-').next()?.parse().ok()
}

/// Removes the temporary files (and staging folders, [`crate::io::Staging`]) a killed writer
/// left in `dir`; returns how many.
pub fn clean_temporaries(dir: &Path) -> usize {
    let alive = crate::os::process_alive;
    let Ok(entries) = fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| temporary_pid(&e.file_name().to_string_lossy()).is_some_and(|p| !alive(p)))
        .filter(|e| match e.file_type() {
            Ok(t) if t.is_file() => fs::remove_file(e.path()).is_ok(),
            Ok(t) if t.is_dir() => fs::remove_dir_all(e.path()).is_ok(),
            _ => false,
        })
        .count()
}

/// Writes `bytes` to `path` through a temporary file in the same directory, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`], with the content produced by `fill` into a buffered writer.
///
/// A `.csv` file is written through [`FiniteFields`]: a field that reads as NaN or an infinity
/// fails the write (the old file stays), so that no CSV of this program ever holds one
///, whichever writer produced it.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = temporary_sibling(path);
    let csv = path.extension().is_some_and(|e| e == "csv");
    let result = (|| {
        let file = fs::File::create(&tmp)?;
        let mut w = io::BufWriter::new(file);
        if csv {
            let mut guard = FiniteFields::new(&mut w);
            fill(&mut guard)?;
            guard.finish()?;
        } else {
            fill(&mut w)?;
        }
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// A writer that passes bytes on and fails on a comma-separated field that parses as a
/// non-finite number ("NaN", "inf", "-inf", ...). Fields longer than a number are text and
/// pass unchecked.
pub struct FiniteFields<'a> {
    inner: &'a mut dyn Write,
    field: Vec<u8>,
    line: usize,
}

/// Longest field that is checked: a float never needs more.
const LONGEST_NUMBER: usize = 40;

impl<'a> FiniteFields<'a> {
    /// Checks what is written to `inner`.
    pub fn new(inner: &'a mut dyn Write) -> Self {
        Self {
            inner,
            field: Vec::with_capacity(LONGEST_NUMBER + 1),
            line: 1,
        }
    }

    fn check_field(&mut self) -> io::Result<()> {
        let text = std::str::from_utf8(&self.field).unwrap_or("").trim();
        let bad = text.parse::<f64>().is_ok_and(|x| !x.is_finite());
        let found = text.to_string();
        self.field.clear();
        if bad {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("refusing to write `{found}` on line {} of a CSV", self.line),
            ));
        }
        Ok(())
    }

    /// Checks the last field (a file that does not end with a newline).
    pub fn finish(&mut self) -> io::Result<()> {
        self.check_field()
    }
}

impl Write for FiniteFields<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        for &b in buf {
            match b {
                b',' | b'\n' => {
                    self.check_field()?;
                    if b == b'\n' {
                        self.line += 1;
                    }
                }
                _ if self.field.len() <= LONGEST_NUMBER => self.field.push(b),
                _ => {}
            }
        }
        self.inner.write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}
