//! Outputs of `gelcollapse validate`: validation.csv, validation.json, validation.png (+ .svg)
//! and the terminal table.

use super::{Errors, Validation};
use crate::discretisation::transport::Transport;
use crate::io::atomic::{write_atomic, write_atomic_with};
use crate::io::chart::{palette, render, Chart, LineStyle, Panel, Series};
use crate::io::summary::version;
use serde_json::json;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// A number for the CSV, or an empty field where there is none or it is not finite (a failed
/// or unstable run): no CSV of this program holds NaN or inf (issue 14), and an empty field
/// reads as missing in every CSV reader (pandas: NaN).
fn opt(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or_else(String::new, |v| format!("{v:.6e}"))
}

/// [`opt`] of a value that is always there.
fn num(x: f64) -> String {
    opt(Some(x))
}

/// The error columns of validation.csv (max_h_error .. linear_speed_rel_error).
fn error_fields(e: &Errors) -> String {
    [
        num(e.max_h),
        num(e.max_phi_l1),
        num(e.max_phi_max),
        opt(e.delay),
        opt(e.linear_speed),
        opt(e.linear_speed_rel),
    ]
    .join(",")
}

/// `validation.csv`: one row per explicit choice (empty fields where a value is missing or not
/// finite), then one row `spatial` (reference N vs 2N, value = 2N, no steps) and one row `spatial_extrapolated` (grid N against the Richardson
/// extrapolation of N, 2N, 4N: max |h_N - h_ext|, |T_d - T_d_ext|, |speed - speed_ext|;
/// value = 4N; admissible = in the asymptotic range).
pub fn write_csv(v: &Validation, path: &Path) -> io::Result<()> {
    write_atomic_with(path, |w| {
        writeln!(
            w,
            "kind,value,mean_step,steps,wall_s,max_h_error,max_phi_l1_error,max_phi_error,\
             T_d_error,linear_speed_error,linear_speed_rel_error,admissible,within_tol"
        )?;
        for c in &v.choices {
            writeln!(
                w,
                "{},{},{},{},{:.4},{},{},{}",
                c.choice.kind(),
                c.choice.value_text(),
                num(c.mean_step),
                c.steps,
                c.wall_s,
                error_fields(&c.errors),
                c.admissible,
                c.within_tol
            )?;
        }
        if let (Some(e), Some(r)) = (&v.spatial, &v.reference_2n) {
            writeln!(
                w,
                "spatial,{},,{},{:.4},{},{},",
                r.cells,
                r.steps,
                r.wall_s,
                error_fields(e),
                r.failure.is_none()
            )?;
        }
        if let (Some(g), Some(r)) = (&v.spatial_gci, &v.reference_4n) {
            let speed_rel = match (g.linear_speed_error, r.linear_speed) {
                (Some(e), Some(s)) => Some(e / s.abs()),
                _ => None,
            };
            writeln!(
                w,
                "spatial_extrapolated,{},,{},{:.4},{},,,{},{},{},{},",
                r.cells,
                r.steps,
                r.wall_s,
                num(g.max_h_error),
                opt(g.delay_error),
                opt(g.linear_speed_error),
                opt(speed_rel),
                g.asymptotic
            )?;
        }
        Ok(())
    })
}

/// `validation.json`: every input and result, with the per-output-time errors.
pub fn write_json(v: &Validation, path: &Path) -> io::Result<()> {
    let text = serde_json::to_string_pretty(&json_value(v)).map_err(io::Error::other)?;
    write_atomic(path, format!("{text}\n").as_bytes())
}

/// What `validation.json` holds.
pub fn json_value(v: &Validation) -> serde_json::Value {
    json!({
        "program": "gelcollapse",
        "version": version(),
        "method": "time error: explicit vs the SUNDIALS reference (reference.solver: IDA, or \
                   CVODE for WENO5) on the same grid; spatial error: the reference on N \
                   against the Richardson extrapolation of it on N, 2N, 4N with the GCI (Celik \
                   et al. 2008; spatial_gci, flagged where not asymptotic), and the N vs 2N \
                   difference (2N restricted to N by pair averages; spatial); largest step: largest choice that, with \
                   every smaller choice of its kind, has max|h - h_ref| <= tol and stayed in \
                   [0, phi_m); order: least-squares slope of ln(error) vs ln(t_end/steps)",
        "validation": v,
        "windows": &v.windows,
    })
}

/// `validation.png` and `validation.svg`: error against mean step, log-log, with a reference
/// slope of 1 (forward Euler), the tolerance and the spatial error.
pub fn write_plot(v: &Validation, png: &Path) -> Result<(), crate::io::chart::PlotError> {
    let ok: Vec<_> = v.choices.iter().filter(|c| c.admissible).collect();
    let pts = |f: &dyn Fn(&Errors) -> f64| -> Vec<(f64, f64)> {
        ok.iter().map(|c| (c.mean_step, f(&c.errors))).collect()
    };
    let h = pts(&|e| e.max_h);
    let l1 = pts(&|e| e.max_phi_l1);
    let mut series = vec![
        Series::new(
            "max |h - h_ref| [H]",
            h.clone(),
            palette(0, 6),
            LineStyle::SolidWithMarkers,
        ),
        Series::new(
            "max L1 phi error [H]",
            l1.clone(),
            palette(1, 6),
            LineStyle::SolidWithMarkers,
        ),
    ];
    let xs: Vec<f64> = ok.iter().map(|c| c.mean_step).collect();
    let (x_lo, x_hi) = xs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    if let Some(&(x0, y0)) = h
        .iter()
        .filter(|p| p.1 > 0.0)
        .min_by(|a, b| a.0.total_cmp(&b.0))
    {
        series.push(Series::new(
            "slope 1",
            vec![(x_lo, y0 * x_lo / x0), (x_hi, y0 * x_hi / x0)],
            RGB_GREY,
            LineStyle::Dashed,
        ));
    }
    if x_hi > 0.0 {
        series.push(Series::new(
            format!("tol = {}", v.config.tol),
            vec![(x_lo, v.config.tol), (x_hi, v.config.tol)],
            palette(3, 6),
            LineStyle::Dashed,
        ));
        if let Some(s) = &v.spatial {
            series.push(Series::new(
                "|h_N - h_2N| (difference)",
                vec![(x_lo, s.max_h), (x_hi, s.max_h)],
                palette(2, 6),
                LineStyle::Dashed,
            ));
        }
        if let Some(g) = &v.spatial_gci {
            series.push(Series::new(
                format!(
                    "spatial: |h_N - h_ext|{}",
                    if g.asymptotic {
                        ""
                    } else {
                        " (not asymptotic)"
                    }
                ),
                vec![(x_lo, g.max_h_error), (x_hi, g.max_h_error)],
                palette(4, 6),
                LineStyle::Dashed,
            ));
        }
    }
    let p = &v.config.case.params;
    let chart = Chart {
        title: format!(
            "Explicit solver vs {} (rtol {:e}), phi0 = {}, U = {}, N = {}, t_end = {}",
            v.reference.solver.to_uppercase(),
            v.config.ref_rtol,
            p.phi0,
            p.u,
            p.cells,
            v.config.case.t_end
        ),
        panels: vec![Panel {
            x_label: "mean step t_end / steps [t_s]".into(),
            y_label: "error".into(),
            series,
            log_x: true,
            log_y: true,
            note: Some(format!(
                "observed order: {} (phi L1), {} (h)",
                opt_short(v.order.phi_l1),
                opt_short(v.order.h)
            )),
            ..Panel::default()
        }],
        ..Chart::default()
    };
    render(&chart, png)
}

const RGB_GREY: plotters::style::RGBColor = plotters::style::RGBColor(90, 90, 90);

fn opt_short(x: Option<f64>) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.3}"))
}

/// The terminal table.
pub fn table(v: &Validation) -> String {
    let mut s = String::new();
    let r = &v.reference;
    let _ = writeln!(
        s,
        "reference: {} rtol {:e} on N = {}: {} steps, {:.2} s, T_d = {}, h(t_end) = {:.6}",
        r.solver.to_uppercase(),
        r.rtol,
        r.cells,
        r.steps,
        r.wall_s,
        opt_short(r.delay_time),
        r.h_final
    );
    let _ = writeln!(
        s,
        "{:>10} {:>10} {:>9} {:>8} {:>11} {:>11} {:>11} {:>10} {:>10} {:>5} {:>5}",
        "choice",
        "mean dt",
        "steps",
        "wall s",
        "max|dh|",
        "max L1 phi",
        "max|dphi|",
        "|dT_d|",
        "dspeed rel",
        "in[]",
        "<tol"
    );
    let row = |s: &mut String, name: String, dt: String, steps: String, wall: f64, e: &Errors| {
        let _ = writeln!(
            s,
            "{:>10} {:>10} {:>9} {:>8.3} {:>11.3e} {:>11.3e} {:>11.3e} {:>10} {:>10}",
            name,
            dt,
            steps,
            wall,
            e.max_h,
            e.max_phi_l1,
            e.max_phi_max,
            e.delay.map_or("n/a".into(), |d| format!("{d:.2e}")),
            e.linear_speed_rel
                .map_or("n/a".into(), |d| format!("{d:.2e}")),
        );
        s.pop();
    };
    for c in &v.choices {
        row(
            &mut s,
            c.choice.label(),
            format!("{:.3e}", c.mean_step),
            c.steps.to_string(),
            c.wall_s,
            &c.errors,
        );
        let _ = writeln!(
            s,
            " {:>5} {:>5}",
            if c.admissible { "yes" } else { "NO" },
            if c.within_tol { "yes" } else { "no" }
        );
    }
    if let (Some(e), Some(r2)) = (&v.spatial, &v.reference_2n) {
        row(
            &mut s,
            format!("N vs {}", r2.cells),
            "-".into(),
            r2.steps.to_string(),
            r2.wall_s,
            e,
        );
        let _ = writeln!(s, "   (N vs 2N difference)");
    }
    if let Some(g) = &v.spatial_gci {
        let _ = writeln!(
            s,
            "spatial error of N = {} against the extrapolation of N, 2N, 4N (ratio 2, Celik GCI): \
             max |h_N - h_ext| = {:.3e} H at t = {}, bound |h_N - h_4N| + GCI = {:.3e} H, \
             |T_d - T_d_ext| = {}; {}",
            g.cells[0],
            g.max_h_error,
            g.max_h_error_at,
            g.max_h_bound,
            g.delay_error.map_or("n/a".into(), |d| format!("{d:.2e}")),
            if g.asymptotic {
                "in the asymptotic range".to_string()
            } else {
                format!(
                    "NOT in the asymptotic range (formal order {}; flags: {}): the numbers are \
                     conservative estimates, not error bars",
                    g.formal_order,
                    g.flags.join(" ")
                )
            }
        );
    }
    // A fixed step larger than the output spacing is shortened to land on every output time:
    // name the mean step the run actually took beside the one asked for (issue 14).
    let used = |dt: f64| {
        v.choices
            .iter()
            .find(|c| c.choice.kind() == "dt" && c.choice.value() == dt)
            .map(|c| c.mean_step)
            .filter(|&m| m < 0.5 * dt)
            .map_or(String::new(), |m| {
                format!(" (shortened to land on the output times: mean step used {m:.4e} t_s)")
            })
    };
    let _ = writeln!(
        s,
        "largest CFL within tol {} in h: {}; largest dt: {}",
        v.config.tol,
        v.largest_cfl.map_or("none".into(), |c| c.to_string()),
        v.largest_dt.map_or("none".into(), |c| format!(
            "{} t_s{}",
            super::Choice::Dt(c).value_text(),
            used(c)
        ))
    );
    s.push_str(&super::windows::table(&v.windows));
    // The explicit solver steps upwind with forward Euler, MUSCL with SSP-RK2, WENO5 with
    // SSP-RK3 (integrators::explicit).
    let formal = match v.config.case.params.transport_scheme() {
        Transport::Upwind => "forward Euler: 1",
        Transport::Muscl(_) => "SSP-RK2: 2",
        Transport::Weno5 => "SSP-RK3: 3",
    };
    let _ = writeln!(
        s,
        "observed order in time ({} runs): {} in the L1 phi error, {} in h ({formal})",
        v.order.runs,
        opt_short(v.order.phi_l1),
        opt_short(v.order.h)
    );
    if let Some(c) = &v.spatial_continuum {
        let _ = writeln!(
            s,
            "spatial error of N = {} against the continuum to {:e} (`gelcollapse reference`, \
             material grid up to N = {}{}): max |h_N - h| = {:.3e} H at t = {} t_s (continuum \
             bars <= {:.1e} H){}",
            v.reference.cells,
            c.tol,
            c.finest_cells,
            if c.converged {
                ""
            } else {
                ", tolerance NOT reached"
            },
            c.max_h_error,
            c.max_h_error_at,
            c.max_h_bar,
            c.delay_error
                .map_or(String::new(), |e| format!(", |T_d error| = {e:.3e} t_s"))
        );
    }
    if let Some(why) = &v.spatial_continuum_missing {
        let _ = writeln!(s, "no spatial error against the continuum: {why}");
    }
    // The spatial error: against the continuum where measured, else the extrapolation, else
    // the N vs 2N difference.
    let spatial_h = v
        .spatial_continuum
        .as_ref()
        .map(|c| c.max_h_error)
        .or(v.spatial_gci.as_ref().map(|g| g.max_h_error))
        .or(v.spatial.as_ref().map(|e| e.max_h));
    if let Some(sp_h) = spatial_h {
        // The timestep stops mattering where its error is below the grid's (issue 5).
        let below: Vec<String> = v
            .choices
            .iter()
            .filter(|c| c.admissible && c.errors.max_h < sp_h)
            .map(|c| c.choice.label())
            .collect();
        if below.is_empty() {
            let _ = writeln!(
                s,
                "every choice's time error in h exceeds the spatial error ({:.2e})",
                sp_h
            );
        } else {
            let _ = writeln!(
                s,
                "time error in h below the spatial error ({:.2e}) for {}: there the timestep no \
                 longer matters, the grid does",
                sp_h,
                below.join(", ")
            );
        }
    }
    s
}

/// Writes the three outputs into `dir`; returns the files written.
pub fn write_all(v: &Validation, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut written = crate::io::write_csv_plot_json(
        dir,
        "validation",
        |p| write_csv(v, p),
        |p| write_plot(v, p),
        |p| write_json(v, p),
    )?;
    let wpng = dir.join("validation_windows.png");
    super::windows::write_plot(&v.windows, v.config.tol, &wpng).map_err(|e| e.to_string())?;
    written.extend([wpng.with_extension("svg"), wpng]);
    Ok(written)
}
