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
/// or unstable run): no CSV of this program holds NaN or inf, and an empty field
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
            "max L1 φ error [H]",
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
            "Explicit solver vs {} (rtol {:e}), φ₀ = {}, U = {}, N = {}, t_end = {} tₛ",
            v.reference.solver.to_uppercase(),
            v.config.ref_rtol,
            p.phi0,
            p.u,
            p.cells,
            v.config.case.t_end
        ),
        panels: vec![Panel {
            x_label: "mean step t_end / steps [tₛ]".into(),
            y_label: "error".into(),
            series,
            log_x: true,
            log_y: true,
            note: Some(match v.order.none_because {
                Some(_) => format!("observed order: none ({} admissible runs)", v.order.runs),
                None => format!(
                    "observed order: {} (phi L1), {} (h)",
                    opt_short(v.order.phi_l1),
                    opt_short(v.order.h)
                ),
            }),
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

/// "largest" as the table states it: a value is the largest within tol only when a larger one
/// was tried and failed; else it is `value and everything tried`.
pub fn largest_text(
    largest: Option<f64>,
    failing: Option<f64>,
    show: &dyn Fn(f64) -> String,
) -> String {
    match (largest, failing) {
        (Some(v), Some(f)) => format!("{} ({} is not)", show(v), show(f)),
        (Some(v), None) => format!(
            "{} and everything tried (no larger value was tried: add larger ones to find the \
             limit)",
            show(v)
        ),
        (None, Some(f)) => format!("none (the smallest tried, {}, is not)", show(f)),
        (None, None) => "none tried".into(),
    }
}

/// What `--cfl` means here, and how to judge another code's step (`--dt`): the CFL is this
/// program's own step rule dt = cfl / R, R the bound on the rates of the transport and the
/// bed's modes (docs/explicit-stability.md), not a transport CFL number of another code.
pub fn cfl_meaning(v: &Validation) -> String {
    let n = v.config.case.params.cells;
    let speed = initial_max_speed(&v.config.case.params);
    let example = speed.filter(|s| *s > 0.0).map_or(String::new(), |s| {
        format!(
            " (here max|v| = {} v_s at t = 0, so C = 1 is dt = {} t_s)",
            crate::io::chart::num(s),
            crate::io::chart::num(1.0 / (n as f64 * s))
        )
    });
    format!(
        "CFL above is this program's own step rule dt = cfl / R (R bounds the transport and the \
         bed's modes, docs/explicit-stability.md), not the CFL number of another code; to judge \
         your own code's step, give it as --dt [t_s]: from a transport CFL C, dt = C dz / max|v| \
         = C / (N max|v|) t_s, dz = H/N, v in v_s{example}"
    )
}

/// The largest colloid speed |v_c| [v_s] of the uniform initial state of `p` on the fixed grid.
fn initial_max_speed(p: &crate::physics::Params) -> Option<f64> {
    let model = crate::physics::Model::new(p);
    let mut column = crate::discretisation::Column::new(model, p.cells);
    let phi = column.initial_state();
    let v = column.velocity(&phi).ok()?;
    Some(v.iter().fold(0.0, |m: f64, x| m.max(x.abs())))
}

/// The terminal table.
pub fn table(v: &Validation) -> String {
    let mut s = String::new();
    let r = &v.reference;
    let _ = writeln!(
        s,
        "reference: {} rtol {:e} on N = {}: {} steps, {:.2} s, T_d = {} ({}), h(t_end) = {:.6}",
        r.solver.to_uppercase(),
        r.rtol,
        r.cells,
        r.steps,
        r.wall_s,
        opt_short(r.delay_time),
        crate::io::summary::delay_convention_name(&v.config.case.params),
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
    // name the mean step the run actually took beside the one asked for.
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
    let dt_text = |c: f64| format!("{} t_s", super::Choice::Dt(c).value_text());
    let _ = writeln!(
        s,
        "largest CFL within tol {} in h: {}; largest dt: {}{}",
        v.config.tol,
        largest_text(v.largest_cfl, v.failing_cfl, &|c| c.to_string()),
        largest_text(v.largest_dt, v.failing_dt, &dt_text),
        v.largest_dt.map_or(String::new(), used)
    );
    if !v.config.transport_cfls.is_empty() {
        let _ = writeln!(
            s,
            "largest transport-only CFL within tol: {}",
            largest_text(v.largest_transport_cfl, v.failing_transport_cfl, &|c| c
                .to_string())
        );
    }
    if !v.config.cfls.is_empty() {
        let _ = writeln!(s, "{}", cfl_meaning(v));
    }
    s.push_str(&super::windows::table(&v.windows));
    // The explicit solver steps upwind with forward Euler, MUSCL with SSP-RK2, WENO5 with
    // SSP-RK3 (integrators::explicit).
    let formal = match v.config.case.params.transport_scheme() {
        Transport::Upwind => "forward Euler: 1",
        Transport::Muscl(_) => "SSP-RK2: 2",
        Transport::Weno5 => "SSP-RK3: 3",
    };
    let _ = match &v.order.none_because {
        Some(why) => writeln!(s, "observed order in time: none ({why}; formal {formal})"),
        None => writeln!(
            s,
            "observed order in time ({} runs): {} in the L1 phi error, {} in h ({formal})",
            v.order.runs,
            opt_short(v.order.phi_l1),
            opt_short(v.order.h)
        ),
    };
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
        // The timestep stops mattering where its error is below the grid's.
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
