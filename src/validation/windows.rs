//! `validate` over long windows: each explicit choice judged on log-spaced windows
//! [0, T] up to the run's t_end, from the same runs (no extra integration): stable or not (the
//! run reached T, stayed admissible and the instability detector had not fired by T,
//! [`crate::integrators::instability`]) and max |h - h_ref| over the output times <= T.

use super::{ChoiceResult, Errors};
use crate::integrators::instability::Instability;
use serde::Serialize;

/// One choice on one window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowChoice {
    /// The choice.
    pub choice: super::Choice,
    /// Reached T admissibly with no instability detected before T.
    pub stable: bool,
    /// max |h - h_ref| over the output times <= T \[H\] (infinite if it did not reach T).
    pub max_h_error: f64,
}

/// Every choice on the window [0, t_end].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Window {
    /// End of the window \[t_s\].
    pub t_end: f64,
    /// One entry per choice, in the order of `Validation::choices`.
    pub choices: Vec<WindowChoice>,
}

/// Window ends 1, 3, 10, 30, ... t_s below `t_end` (log-spaced, two per decade, up to 1e4), and
/// `t_end` itself.
pub fn window_ends(t_end: f64) -> Vec<f64> {
    let mut ends: Vec<f64> = (0..=4)
        .flat_map(|d| [1.0, 3.0].map(|m| m * 10f64.powi(d)))
        .filter(|&t| t < t_end * (1.0 - 1e-9) && t <= 1e4)
        .collect();
    ends.push(t_end);
    ends
}

/// The result of one choice on [0, t_end] from its run's errors (`errors.times` the output
/// times compared) and the detector's finding.
pub fn judge(
    choice: &ChoiceResult,
    instability: Option<&Instability>,
    reached: f64,
    t_end: f64,
) -> WindowChoice {
    let e: &Errors = &choice.errors;
    let reached_t = reached >= t_end * (1.0 - 1e-12);
    let admissible = reached_t && (choice.admissible || choice.failure.is_some());
    let calm = instability.map_or(true, |f| f.t > t_end);
    let max_h_error = if reached_t {
        e.times
            .iter()
            .zip(&e.h)
            .filter(|(t, _)| **t <= t_end * (1.0 + 1e-12))
            .map(|(_, h)| *h)
            .fold(0.0, f64::max)
    } else {
        f64::INFINITY
    };
    WindowChoice {
        choice: choice.choice,
        stable: admissible && calm,
        max_h_error,
    }
}

/// The values of `kind` in increasing order, each with whether it is stable and within `tol`
/// on every window.
fn judged_in_order(windows: &[Window], kind: &str, tol: f64) -> Vec<(f64, bool)> {
    let Some(first) = windows.first() else {
        return Vec::new();
    };
    let mut out: Vec<(f64, bool)> = (0..first.choices.len())
        .filter(|&i| first.choices[i].choice.kind() == kind)
        .map(|i| {
            let ok = windows
                .iter()
                .all(|w| w.choices[i].stable && w.choices[i].max_h_error <= tol);
            (first.choices[i].choice.value(), ok)
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The largest value of `kind` that is stable and within `tol` on every window, together with
/// every smaller value of that kind (as [`super::Validation::largest_cfl`]).
pub fn largest_on_every_window(windows: &[Window], kind: &str, tol: f64) -> Option<f64> {
    judged_in_order(windows, kind, tol)
        .into_iter()
        .take_while(|&(_, ok)| ok)
        .last()
        .map(|(v, _)| v)
}

/// The smallest value of `kind` that is not stable and within `tol` on every window, with
/// every smaller value of that kind that is: the value that bounds
/// [`largest_on_every_window`] from above (`None` when every value tried passes).
pub fn first_failing_on_every_window(windows: &[Window], kind: &str, tol: f64) -> Option<f64> {
    judged_in_order(windows, kind, tol)
        .into_iter()
        .find(|&(_, ok)| !ok)
        .map(|(v, _)| v)
}

/// The windows as text: one line per window, `stable`/`UNSTABLE` and max |h - h_ref| per choice.
pub fn table(windows: &[Window]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for w in windows {
        let _ = write!(s, "window [0, {}] t_s:", w.t_end);
        for c in &w.choices {
            let _ = write!(
                s,
                "  {}: {} {:.2e}",
                c.choice.label(),
                if c.stable { "stable" } else { "UNSTABLE" },
                c.max_h_error
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// `validation_windows.png` (+ .svg): max |h - h_ref| on [0, T] against T for each choice,
/// log-log (a choice's curve ends at its last stable window).
pub fn write_plot(
    windows: &[Window],
    tol: f64,
    png: &std::path::Path,
) -> Result<(), crate::io::chart::PlotError> {
    use crate::io::chart::{palette, render, Chart, LineStyle, Panel, Series};
    let count = windows.first().map_or(0, |w| w.choices.len());
    let mut series: Vec<Series> = (0..count)
        .map(|i| {
            let c = windows[0].choices[i].choice;
            Series::new(
                format!("{} {}", c.kind(), c.value()),
                windows
                    .iter()
                    .filter(|w| w.choices[i].stable && w.choices[i].max_h_error > 0.0)
                    .map(|w| (w.t_end, w.choices[i].max_h_error))
                    .collect(),
                palette(i, count.max(1)),
                LineStyle::SolidWithMarkers,
            )
        })
        .collect();
    if let (Some(a), Some(b)) = (windows.first(), windows.last()) {
        series.push(Series::new(
            format!("tol = {tol}"),
            vec![(a.t_end, tol), (b.t_end, tol)],
            plotters::style::RGBColor(90, 90, 90),
            LineStyle::Dashed,
        ));
    }
    let chart = Chart {
        title: "Explicit choices on windows [0, T]: max |h - h_ref|".into(),
        panels: vec![Panel {
            x_label: "window end T [tₛ]".into(),
            y_label: "max |h - h_ref| [H]".into(),
            series,
            log_x: true,
            log_y: true,
            ..Panel::default()
        }],
        ..Chart::default()
    };
    render(&chart, png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_ends_are_log_spaced_up_to_t_end() {
        assert_eq!(window_ends(4.0), vec![1.0, 3.0, 4.0]);
        assert_eq!(window_ends(300.0), vec![1.0, 3.0, 10.0, 30.0, 100.0, 300.0]);
        assert_eq!(window_ends(0.5), vec![0.5]);
    }
}
