//! A measured interface height h(t): loading and validating the CSV that `gelcollapse fit`
//! reads.
//!
//! Format: a header line naming the columns `t` and `h` and optionally `sigma` (the standard
//! deviation of each h), in any order and beside other columns (which are ignored), then one row
//! per measurement. Blank lines and lines starting with `#` are skipped. Units: SI (t in s, h
//! and sigma in m) by default, or natural (t in t_s, h and sigma in H; docs/model.md, "Units and the
//! paper's numbers"); both are converted to natural units with the case's own scales
//! H = `height` and t_s = H / v_s ([`crate::physics::Units`]).
//!
//! Every row is checked: finite numbers, 0 <= t strictly increasing, 0 < h <= H (h is a height
//! inside the sample; h = H while the gel has not started to fall), sigma > 0. Every problem is
//! reported with its line number ([`DataError`]).

use crate::io::read::{csv_records, read_text_capped};
use crate::physics::Units;
use std::fmt;
use std::path::Path;

/// Most bytes of a data file (a million rows of three numbers fit easily).
pub const DATA_CAP: u64 = 64 << 20;

/// Units of a data file (`fit --data-units`, `compare --units`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DataUnits {
    /// t in s, h and sigma in m.
    #[default]
    Si,
    /// t in t_s = H / v_s, h and sigma in H (the case's own scales).
    Natural,
}

impl DataUnits {
    /// Names of the units of (t, h) for messages.
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            DataUnits::Si => ("s", "m"),
            DataUnits::Natural => ("t_s", "H"),
        }
    }
}

/// Measured interface heights in natural units (t in t_s of the case's v_s, h in H).
#[derive(Clone, Debug, PartialEq)]
pub struct Measurements {
    /// Times \[t_s\], >= 0, strictly increasing.
    pub t: Vec<f64>,
    /// Interface heights \[H\], in (0, 1].
    pub h: Vec<f64>,
    /// Standard deviation of each h \[H\], > 0, if the file gives it.
    pub sigma: Option<Vec<f64>>,
    /// The file's line number of each row (1-based); for arrays ([`from_arrays`]), the
    /// element's index.
    pub lines: Vec<usize>,
}

impl Measurements {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// One problem of a data file: the line (None for the file as a whole) and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct DataProblem {
    /// 1-based line number.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

/// What the rows of the data are, for messages: a file's lines, or the elements of arrays (a
/// data set handed over from Python).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Rows {
    /// The lines of a file (1-based, the header counted).
    #[default]
    Lines,
    /// The elements of arrays (0-based indices; as text, element i is on line i + 2).
    Elements,
}

impl Rows {
    /// Row `line` of the text in words: "line 4", or "index 2" for arrays.
    pub fn name(self, line: usize) -> String {
        match self {
            Rows::Lines => format!("line {line}"),
            Rows::Elements => format!("index {}", line.saturating_sub(2)),
        }
    }
}

/// Every problem found in a data file (never empty).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct DataError {
    /// The file as named.
    pub file: String,
    /// What its rows are.
    pub rows: Rows,
    /// The problems, in file order (at most [`DataError::MAX_LISTED`]).
    pub problems: Vec<DataProblem>,
    /// Problems found beyond those listed.
    pub more: usize,
}

impl DataError {
    /// Most problems listed in one message.
    pub const MAX_LISTED: usize = 20;

    fn whole(file: &str, reason: impl Into<String>) -> Self {
        Self {
            file: file.to_string(),
            rows: Rows::Lines,
            problems: vec![DataProblem {
                line: None,
                reason: reason.into(),
            }],
            more: 0,
        }
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            match p.line {
                Some(l) => write!(
                    f,
                    "invalid data {} {}: {}",
                    self.file,
                    self.rows.name(l),
                    p.reason
                )?,
                None => write!(f, "invalid data {}: {}", self.file, p.reason)?,
            }
        }
        if self.more > 0 {
            write!(f, "\n... and {} more problems", self.more)?;
        }
        Ok(())
    }
}

/// Reads and validates the data file `path` (units `units`, converted with the case's scales `case`).
pub fn load(path: &Path, units: DataUnits, case: &Units) -> Result<Measurements, DataError> {
    let name = path.display().to_string();
    let text =
        read_text_capped(path, DATA_CAP).map_err(|e| DataError::whole(&name, e.to_string()))?;
    parse(&text, &name, units, case)
}

/// Parses and validates data `text` (see the module documentation); `file` names it in
/// messages.
pub fn parse(
    text: &str,
    file: &str,
    units: DataUnits,
    case: &Units,
) -> Result<Measurements, DataError> {
    parse_rows(text, file, Rows::Lines, units, case)
}

/// Validates data given as arrays (`t`, `h` and optionally `sigma`, one length), exactly as a
/// file of the same numbers is checked; `label` names them in messages and each problem names
/// its element's index. (Rust prints an f64 so that it parses back to the same number.)
pub fn from_arrays(
    t: &[f64],
    h: &[f64],
    sigma: Option<&[f64]>,
    label: &str,
    units: DataUnits,
    case: &Units,
) -> Result<Measurements, DataError> {
    if t.len() != h.len() || sigma.is_some_and(|s| s.len() != t.len()) {
        return Err(DataError::whole(
            label,
            format!(
                "t, h and sigma must have one length: got {}, {} and {}",
                t.len(),
                h.len(),
                sigma.map_or("none".to_string(), |s| s.len().to_string())
            ),
        ));
    }
    if t.is_empty() {
        return Err(DataError::whole(label, "the arrays are empty"));
    }
    let mut text = String::from(if sigma.is_some() {
        "t,h,sigma\n"
    } else {
        "t,h\n"
    });
    for i in 0..t.len() {
        text += &match sigma {
            Some(s) => format!("{},{},{}\n", t[i], h[i], s[i]),
            None => format!("{},{}\n", t[i], h[i]),
        };
    }
    let mut data = parse_rows(&text, label, Rows::Elements, units, case)?;
    data.lines = (0..data.len()).collect();
    Ok(data)
}

fn parse_rows(
    text: &str,
    file: &str,
    rows_are: Rows,
    units: DataUnits,
    case: &Units,
) -> Result<Measurements, DataError> {
    let (t_unit, h_unit) = units.names();
    let (t_scale, h_scale) = match units {
        DataUnits::Si => (case.time_s, case.length_m),
        DataUnits::Natural => (1.0, 1.0),
    };
    let mut rows = csv_records(text);
    let Some((header_line, names)) = rows.next() else {
        return Err(DataError::whole(
            file,
            "empty file: expected a header line naming the columns t and h (and optionally sigma)",
        ));
    };
    let column = |want: &str| names.iter().position(|n| *n == want);
    let mut problems = Vec::new();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) && ["t", "h", "sigma"].contains(n) {
            problems.push(DataProblem {
                line: Some(header_line),
                reason: format!("column `{n}` named twice in the header"),
            });
        }
    }
    let (ti, hi, si) = (column("t"), column("h"), column("sigma"));
    for (want, at) in [("t", ti), ("h", hi)] {
        if at.is_none() {
            problems.push(DataProblem {
                line: Some(header_line),
                reason: format!(
                    "the header has no column `{want}` (it names: {}); expected t and h, \
                     optionally sigma",
                    names.join(", ")
                ),
            });
        }
    }
    let (Some(ti), Some(hi)) = (ti, hi) else {
        return Err(DataError {
            file: file.to_string(),
            rows: rows_are,
            problems,
            more: 0,
        });
    };
    if !problems.is_empty() {
        return Err(DataError {
            file: file.to_string(),
            rows: rows_are,
            problems,
            more: 0,
        });
    }
    let mut out = Measurements {
        t: Vec::new(),
        h: Vec::new(),
        sigma: si.map(|_| Vec::new()),
        lines: Vec::new(),
    };
    // The last accepted time and its line, for the monotonicity check.
    let mut previous: Option<(f64, usize)> = None;
    // Every finite h read, and the lines whose h lies above H: SI data whose h all lie in
    // (0, 1], most of them above H, were most likely written in natural units.
    let (mut heights, mut above_h) = (Vec::new(), Vec::new());
    for (line, fields) in rows {
        let mut bad = |reason: String| {
            problems.push(DataProblem {
                line: Some(line),
                reason,
            })
        };
        if fields.len() != names.len() {
            bad(format!(
                "{} fields, the header names {}",
                fields.len(),
                names.len()
            ));
            continue;
        }
        let number = |name: &str, at: usize| -> Result<f64, String> {
            let s = fields[at];
            match s.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                Ok(x) => Err(format!("{name} = {x} is not a finite number")),
                Err(_) => Err(format!("{name} = '{s}' is not a number")),
            }
        };
        let sigma = si.map(|at| number("sigma", at));
        let mut ok = true;
        // A valid time is checked (and counts for the next row's order) even when the row's
        // h is bad: every problem of the file is named at once.
        let t = match number("t", ti) {
            Ok(t) if t < 0.0 => {
                bad(format!("t = {t} {t_unit} is negative: times start at 0"));
                None
            }
            Ok(t) if t > 0.0 && t / t_scale < crate::simulation::MIN_TIME => {
                let min = crate::simulation::MIN_TIME;
                let compact = crate::physics::scales::compact;
                let floor = match units {
                    DataUnits::Si => format!("{} {t_unit} ({min:e} t_s)", compact(min * t_scale)),
                    DataUnits::Natural => format!("{min:e} {t_unit}"),
                };
                bad(format!(
                    "t = {} {t_unit} is below {floor}, the smallest time the solvers step to: \
                     use 0 or a later time",
                    compact(t)
                ));
                None
            }
            Ok(t) => {
                if let Some((tp, lp)) = previous.filter(|&(tp, _)| t <= tp) {
                    bad(format!(
                        "t = {t} {t_unit} is not after t = {tp} {t_unit} of {}: times must \
                         increase strictly",
                        rows_are.name(lp)
                    ));
                    ok = false;
                } else {
                    previous = Some((t, line));
                }
                Some(t)
            }
            Err(e) => {
                bad(e);
                None
            }
        };
        // h in (0, H]: compared in the file's units, so that h = H exactly is accepted.
        let top = match units {
            DataUnits::Si => case.length_m,
            DataUnits::Natural => 1.0,
        };
        let h = match number("h", hi) {
            Ok(h) if h > 0.0 && h <= top => {
                heights.push(h);
                Some(h)
            }
            Ok(h) => {
                heights.push(h);
                if h > top {
                    above_h.push(line);
                }
                bad(format!(
                    "h = {h} {h_unit} is outside (0, H], H = {top} {h_unit}: an interface lies \
                     inside the sample"
                ));
                None
            }
            Err(e) => {
                bad(e);
                None
            }
        };
        let sigma = match sigma {
            None => None,
            Some(Ok(s)) if s > 0.0 => Some(s),
            Some(Ok(s)) => {
                bad(format!("sigma = {s} {h_unit} must be > 0"));
                ok = false;
                None
            }
            Some(Err(e)) => {
                bad(e);
                ok = false;
                None
            }
        };
        let (Some(t), Some(h)) = (t, h) else {
            continue;
        };
        if ok {
            out.t.push(t / t_scale);
            out.h.push(h / h_scale);
            if let (Some(v), Some(s)) = (out.sigma.as_mut(), sigma) {
                v.push(s / h_scale);
            }
            out.lines.push(line);
        }
    }
    let natural_looking = units == DataUnits::Si
        && top_of(units, case) < 1.0
        && 2 * above_h.len() > heights.len()
        && heights.iter().all(|&h| h > 0.0 && h <= 1.0);
    if natural_looking {
        // One hint in place of a line per row.
        problems.retain(|p| {
            !p.line.is_some_and(|l| above_h.contains(&l)) || !p.reason.contains("outside (0, H]")
        });
        problems.insert(
            0,
            DataProblem {
                line: None,
                reason: format!(
                    "{} of {} h lie above H = {} m, and every h is in (0, 1]: the data look like \
                     natural units (h in H, t in t_s); say so with --data-units natural \
                     (units=\"natural\" in Python)",
                    above_h.len(),
                    heights.len(),
                    case.length_m
                ),
            },
        );
    }
    if problems.is_empty() && out.is_empty() {
        problems.push(DataProblem {
            line: None,
            reason: "no data rows after the header".into(),
        });
    }
    if problems.is_empty() {
        Ok(out)
    } else {
        let more = problems.len().saturating_sub(DataError::MAX_LISTED);
        problems.truncate(DataError::MAX_LISTED);
        Err(DataError {
            file: file.to_string(),
            rows: rows_are,
            problems,
            more,
        })
    }
}

/// H in the units of the data file.
fn top_of(units: DataUnits, case: &Units) -> f64 {
    match units {
        DataUnits::Si => case.length_m,
        DataUnits::Natural => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn si_data_in_natural_units_get_one_hint_naming_the_flag() {
        let text = "t,h\n0,1\n0.5,0.97\n1,0.8\n2,0.6\n";
        let e = parse(text, "d.csv", DataUnits::Si, &units()).unwrap_err();
        let message = e.to_string();
        assert!(message.contains("--data-units natural"), "{message}");
        assert!(
            message.contains("4 of 4 h lie above H = 0.05 m"),
            "{message}"
        );
        assert_eq!(e.problems.len(), 1, "{message}");
        // A file with one h above H among SI heights is an error of that line only.
        let text = "t,h\n0,0.05\n5000,0.9\n6000,0.03\n";
        let e = parse(text, "d.csv", DataUnits::Si, &units()).unwrap_err();
        assert!(!e.to_string().contains("natural"), "{e}");
    }

    #[test]
    fn problems_of_arrays_name_the_index_not_a_line() {
        let e = from_arrays(
            &[0.5, 1.0, 0.7],
            &[0.9, 0.8, f64::NAN],
            None,
            "(the arrays given to fit())",
            DataUnits::Natural,
            &units(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("(the arrays given to fit()) index 2: t = 0.7 t_s is not after t = 1 t_s of index 1"),
            "{e}"
        );
        assert!(e.contains("index 2: h = NaN is not a finite number"), "{e}");
        assert!(!e.contains("line"), "{e}");
        let m = from_arrays(
            &[0.5, 1.0],
            &[0.9, 0.8],
            Some(&[1e-3, 1e-3]),
            "a",
            DataUnits::Natural,
            &units(),
        )
        .unwrap();
        assert_eq!((m.t, m.lines), (vec![0.5, 1.0], vec![0, 1]));
        let e =
            from_arrays(&[0.5], &[0.9, 0.8], None, "a", DataUnits::Natural, &units()).unwrap_err();
        assert!(
            e.to_string().contains("one length: got 1, 2 and none"),
            "{e}"
        );
    }

    fn units() -> Units {
        Units::new(0.05, 1e-5)
    }

    #[test]
    fn si_rows_are_converted_to_natural_units() {
        let text = "# a comment\nt,h,sigma\n0,0.05,5e-5\n\n5000,0.04,5e-5\n";
        let m = parse(text, "d.csv", DataUnits::Si, &units()).unwrap();
        assert_eq!(m.t, [0.0, 1.0]);
        assert!((m.h[1] - 0.8).abs() < 1e-15 && m.h[0] == 1.0);
        assert!((m.sigma.unwrap()[0] - 1e-3).abs() < 1e-15);
        assert_eq!(m.lines, [3, 5]);
    }

    #[test]
    fn columns_in_any_order_and_extra_columns_are_accepted() {
        let text = "h,note,t\n0.9,x,0.5\n0.8,y,1\n";
        let m = parse(text, "d.csv", DataUnits::Natural, &units()).unwrap();
        assert_eq!(m.t, [0.5, 1.0]);
        assert_eq!(m.h, [0.9, 0.8]);
        assert!(m.sigma.is_none());
    }
}
