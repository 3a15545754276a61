//! interface.png on a log time axis, for long runs (issue 5: "interface.png can use a log time
//! axis"). It replaces the linear-axis plot of [`crate::io::write_run`] for runs longer than
//! [`super::config::LONG_RUN`], where the delay and the linear collapse would otherwise be
//! squeezed into the first pixels of a 1e4 t_s axis.

use crate::io::chart::{palette, render, Chart, LineStyle, Panel, Series};
use crate::io::plots::PlotError;
use crate::simulation::RunRecord;
use std::path::Path;

/// Draws h/H against t/t_s (log axis, t > 0) with h_inf, the delay time and the handover of
/// `--solver auto`, into `png` (and the SVG beside it).
pub fn plot_interface_log(record: &RunRecord, png: &Path) -> Result<(), PlotError> {
    let trace: Vec<(f64, f64)> = record
        .trajectory
        .interface
        .iter()
        .copied()
        .filter(|&(t, _)| t > 0.0)
        .collect();
    let t_lo = trace.first().map_or(1e-3, |p| p.0);
    let t_hi = record.config.t_end.max(trace.last().map_or(1.0, |p| p.0));
    let d = &record.derived;
    let mut series = vec![Series {
        label: "h(t)".into(),
        points: trace,
        color: palette(0, 4),
        style: LineStyle::Solid,
    }];
    series.push(Series {
        label: format!("h_inf = {:.4} H", d.h_inf),
        points: vec![(t_lo, d.h_inf), (t_hi, d.h_inf)],
        color: palette(3, 4),
        style: LineStyle::Dashed,
    });
    if let Some(td) = record.trajectory.delay_time.filter(|&t| t > 0.0) {
        series.push(Series {
            label: format!("T_d = {td:.4} t_s"),
            points: vec![(td, d.h_inf), (td, 1.0)],
            color: palette(1, 4),
            style: LineStyle::Dashed,
        });
    }
    if let Some(h) = &record.stats.handover {
        series.push(Series {
            label: format!("handover to IDA, t = {:.4} t_s", h.t),
            points: vec![(h.t, d.h_inf), (h.t, 1.0)],
            color: palette(2, 4),
            style: LineStyle::Dashed,
        });
    }
    let p = &record.config.params;
    let chart = Chart {
        title: format!(
            "Interface height: phi0 = {}, U = {}, N = {}, solver {}{}",
            p.phi0,
            p.u,
            p.cells,
            record.stats.name,
            if record.failure.is_some() {
                " (failed)"
            } else {
                ""
            }
        ),
        panels: vec![Panel {
            x_label: "t / t_s (log)".into(),
            y_label: "h / H".into(),
            series,
            log_x: true,
            x_range: Some((t_lo, t_hi)),
            ..Panel::default()
        }],
        ..Chart::default()
    };
    render(&chart, png, &png.with_extension("svg"))
}
