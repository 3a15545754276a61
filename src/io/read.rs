//! Reading input files safely: only regular files, and no more than a cap, so that
//! `--config /dev/zero` or `resume /dev/zero` is refused at once instead of filling memory.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Most bytes of a configuration file.
pub const CONFIG_CAP: u64 = 1 << 20;
/// Most bytes of a summary.json or sweep.json read back.
pub const JSON_CAP: u64 = 64 << 20;

fn not_regular() -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        "not a regular file (a device, pipe or folder is not read)",
    )
}

/// Opens `path` for reading only if it is a regular file. Its metadata is checked before it is
/// opened (opening a FIFO blocks until a writer comes), the open does not block (O_NONBLOCK,
/// should the file be replaced by a FIFO in between; it changes nothing for a regular file),
/// and the opened file is checked again.
pub fn open_regular(path: &Path) -> io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    if !std::fs::metadata(path)?.is_file() {
        return Err(not_regular());
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    if !file.metadata()?.is_file() {
        return Err(not_regular());
    }
    Ok(file)
}

/// The bytes of `path`, refusing anything but a regular file and a file longer than `cap`.
pub fn read_capped(path: &Path, cap: u64) -> io::Result<Vec<u8>> {
    let file = open_regular(path)?;
    let meta = file.metadata()?;
    if meta.len() > cap {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} bytes, more than the {cap} bytes accepted", meta.len()),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("grew past the {cap} bytes accepted while being read"),
        ));
    }
    Ok(bytes)
}

/// Like [`read_capped`], as UTF-8 text.
pub fn read_text_capped(path: &Path, cap: u64) -> io::Result<String> {
    String::from_utf8(read_capped(path, cap)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Most bytes of a data file read as a table (a solution to compare, measured data).
pub const TABLE_CAP: u64 = 256 << 20;

/// The lines of a data file that hold something, with their 1-based line numbers: trimmed, and
/// neither blank nor a `#` comment (the rule every CSV file the program reads follows).
fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// The records of CSV text as every table the program reads is read (a solution to compare,
/// measured data): each line that holds something (`content_lines`: neither blank nor a `#`
/// comment) split at its commas, every field trimmed, with its 1-based line number so that an
/// error can name it. There is no quoting: a field holds no comma (the files are numbers under
/// a header of names).
pub fn csv_records(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    content_lines(text).map(|(n, line)| (n, line.split(',').map(str::trim).collect()))
}

/// A CSV table of numbers under a header row, each row with the line it came from, so that an
/// error can name it.
#[derive(Clone, Debug, PartialEq)]
pub struct NumericTable {
    /// Column names, as in the header (trimmed).
    pub header: Vec<String>,
    /// The rows, each with one finite number per column.
    pub rows: Vec<Vec<f64>>,
    /// The 1-based line of each row in the file.
    pub lines: Vec<usize>,
}

impl NumericTable {
    /// Parses CSV text: the first line that is neither blank nor a `#` comment is the header;
    /// every later such line must hold one finite number per header column. `origin` names the
    /// file in errors, which give the line and the reason.
    pub fn parse(text: &str, origin: &str) -> Result<Self, String> {
        let mut records = csv_records(text);
        let Some((_, head)) = records.next() else {
            return Err(format!(
                "{origin}: empty: expected a header row naming the columns"
            ));
        };
        let header: Vec<String> = head.into_iter().map(str::to_string).collect();
        if let Some(c) = header.iter().find(|c| c.parse::<f64>().is_ok()) {
            return Err(format!(
                "{origin}: the first row must be a header naming the columns, found the number {c}"
            ));
        }
        let mut table = Self {
            header,
            rows: Vec::new(),
            lines: Vec::new(),
        };
        for (n, fields) in records {
            if fields.len() != table.header.len() {
                return Err(format!(
                    "{origin} line {n}: {} fields, the header has {}",
                    fields.len(),
                    table.header.len()
                ));
            }
            let mut row = Vec::with_capacity(fields.len());
            for (name, f) in table.header.iter().zip(fields) {
                match f.parse::<f64>() {
                    Ok(x) if x.is_finite() => row.push(x),
                    _ => {
                        return Err(format!(
                            "{origin} line {n}: column `{name}` = {f:?} is not a finite number"
                        ))
                    }
                }
            }
            table.rows.push(row);
            table.lines.push(n);
        }
        if table.rows.is_empty() {
            return Err(format!("{origin}: a header and no data rows"));
        }
        Ok(table)
    }

    /// Reads and parses a CSV file of at most [`TABLE_CAP`] bytes.
    pub fn read(path: &Path) -> Result<Self, String> {
        let origin = path.display().to_string();
        let text = read_text_capped(path, TABLE_CAP).map_err(|e| format!("{origin}: {e}"))?;
        Self::parse(&text, &origin)
    }

    /// The index of column `name`, or an error naming the columns there are.
    pub fn index(&self, name: &str, origin: &str) -> Result<usize, String> {
        self.header.iter().position(|c| c == name).ok_or_else(|| {
            format!(
                "{origin}: no column `{name}` (the header names {})",
                self.header.join(", ")
            )
        })
    }

    /// The values of column `i`.
    pub fn column(&self, i: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[i]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_numeric_table_names_the_line_and_column_of_each_fault() {
        let t = NumericTable::parse("# a comment\nt, h\n0,1\n\n0.5, 0.9\n", "f").unwrap();
        assert_eq!(t.header, ["t", "h"]);
        assert_eq!(t.rows, [vec![0.0, 1.0], vec![0.5, 0.9]]);
        assert_eq!(t.lines, [3, 5]);
        assert_eq!(t.column(t.index("h", "f").unwrap()), [1.0, 0.9]);
        let cases = [
            ("", "empty"),
            ("0,1\n", "must be a header"),
            ("t,h\n", "no data rows"),
            ("t,h\n0,1\n1\n", "line 3: 1 fields, the header has 2"),
            (
                "t,h\n0,nan\n",
                "line 2: column `h` = \"nan\" is not a finite number",
            ),
            ("t,h\n0,x\n", "line 2: column `h` = \"x\""),
        ];
        for (text, want) in cases {
            let e = NumericTable::parse(text, "f").unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        let e = t.index("sigma", "f").unwrap_err();
        assert!(
            e.contains("no column `sigma` (the header names t, h)"),
            "{e}"
        );
    }

    #[test]
    fn devices_folders_and_oversized_files_are_refused() {
        let e = read_capped(Path::new("/dev/zero"), 10).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        assert!(read_capped(dir.path(), 10).is_err());
        let p = dir.path().join("a");
        std::fs::write(&p, b"0123456789ab").unwrap();
        let e = read_capped(&p, 10).unwrap_err();
        assert!(e.to_string().contains("more than the 10 bytes"), "{e}");
        assert_eq!(read_capped(&p, 12).unwrap(), b"0123456789ab");
    }
}
