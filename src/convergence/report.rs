//! Outputs of `gelcollapse converge`: converge.csv, converge.json, converge.png (+ .svg) and the
//! terminal table.

use super::{ObservableStudy, Study};
use crate::io::atomic::{write_atomic, write_atomic_with};
use crate::io::chart::{palette, render, Chart, LineStyle, Panel, Series};
use crate::io::summary::{delay_convention_of, with_provenance};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// How the numbers were made, written into converge.json.
pub const METHOD: &str = "grid convergence after Celik et al., J. Fluids Eng. 130 (2008) 078001: \
    observed order p from the three finest grids by the fixed-point form of eqs. (3)-(5) \
    (s = sign(eps32/eps21)); Richardson extrapolation eq. (6); e_a, e_ext, GCI_fine eqs. (7)-(9) \
    with Fs = 1.25 (3 when two grids, or when any flag is raised); 'gci' is relative to the finest \
    value, 'gci_abs' absolute (finest +- gci_abs); asymptotic: GCI_34/(r32^p GCI_23) within \
    asymptotic_tol of 1 using the finest triple's p on the next coarser pair (with exactly three \
    grids that ratio is identically 1, so it needs an assumed order or is 'asymptotic-unverified'); \
    flagged results use p clamped into order_range for the extrapolation and the GCI, and an \
    oscillating sequence's GCI is at least Fs times its amplitude";

fn num(x: Option<f64>) -> Value {
    x.filter(|v| v.is_finite()).map_or(Value::Null, Value::from)
}

/// One observable's entry of converge.json.
pub fn observable_json(o: &ObservableStudy) -> Value {
    let e = &o.estimate;
    let mut m = json!({
        "unit": o.unit,
        "cells": o.cells,
        "values": o.values.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "order": num(e.order),
        "extrapolated": num(e.extrapolated),
        "gci": num(e.gci),
        "asymptotic": e.asymptotic,
        "gci_abs": num(e.gci_abs),
        "order_used": num(e.order_used),
        "approx_rel_error": num(e.approx_rel_error),
        "extrap_rel_error": num(e.extrap_rel_error),
        "safety_factor": e.safety_factor,
        "asymptotic_ratio": num(e.asymptotic_ratio),
        "orders": e.orders.iter().map(|p| num(*p)).collect::<Vec<_>>(),
        "difference_ratios": e.difference_ratios.iter().map(|q| num(Some(*q))).collect::<Vec<_>>(),
        "flags": e.flags.iter().map(|f| f.name()).collect::<Vec<_>>(),
        "reliable": e.reliable,
    });
    for f in &e.flags {
        m[f.name().replace('-', "_")] = Value::Bool(true);
    }
    if let Some(x) = o.exact {
        m["exact"] = Value::from(x);
        m["exact_within_gci"] = Value::Bool(e.covers(x));
    }
    m
}

/// converge.json: `{"observables": {NAME: {...}}}` with the case, the grids and provenance.
pub fn json_value(s: &Study) -> Value {
    let c = &s.config.case;
    let mut obs = Map::new();
    for o in &s.observables {
        obs.insert(o.name.clone(), observable_json(o));
    }
    with_provenance(
        &c.params,
        json!({
            "method": METHOD,
            "T_d_convention": delay_convention_of(&c.params),
            "case": {
                "params": &c.params,
                "t_end": c.t_end,
                "output_times": c.plan().times(),
                "solver_settings": &c.solver,
            },
            "backend": format!(
                "{} rtol {:e} atol {:e} (time error kept far below the space error)",
                c.solver.kind.name(), c.solver.rtol, c.solver.atol
            ),
            "settings": &s.config.settings,
            "grids": &s.grids,
            "observables": obs,
        }),
    )
}

/// Writes converge.json atomically.
pub fn write_json(s: &Study, path: &Path) -> io::Result<()> {
    let text = serde_json::to_string_pretty(&json_value(s)).map_err(io::Error::other)?;
    write_atomic(path, format!("{text}\n").as_bytes())
}

/// A number, or an empty field where there is none (a failed grid, no order): no CSV of this
/// program holds NaN or inf; an empty field reads as missing (pandas: NaN).
fn csv_num(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or_else(String::new, |v| format!("{v:.10e}"))
}

/// converge.csv: one row per observable, one value column per grid.
pub fn write_csv(s: &Study, path: &Path) -> io::Result<()> {
    write_atomic_with(path, |w| {
        let cols: Vec<String> = s
            .config
            .cells
            .iter()
            .map(|n| format!("value_N{n}"))
            .collect();
        writeln!(
            w,
            "observable,unit,{},order,order_used,extrapolated,gci,gci_abs,asymptotic_ratio,\
             asymptotic,reliable,flags,exact",
            cols.join(",")
        )?;
        for o in &s.observables {
            let e = &o.estimate;
            let vals: Vec<String> = o.values.iter().map(|v| csv_num(*v)).collect();
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                o.name,
                o.unit,
                vals.join(","),
                csv_num(e.order),
                csv_num(e.order_used),
                csv_num(e.extrapolated),
                csv_num(e.gci),
                csv_num(e.gci_abs),
                csv_num(e.asymptotic_ratio),
                e.asymptotic,
                e.reliable,
                e.flag_names(),
                csv_num(o.exact),
            )?;
        }
        Ok(())
    })
}

/// converge.png and converge.svg. Left: each observable relative to its extrapolated value,
/// phi/phi_ext, against dz, with the fitted phi_ext + C dz^p (dashed) down to dz = 0. Right:
/// |phi - phi_ext| / |phi_ext| against dz on log-log axes with a dashed line of the observed
/// slope p through the finest grid. Observables without an extrapolation are left out.
pub fn write_plot(s: &Study, png: &Path) -> Result<(), crate::io::chart::PlotError> {
    let shown: Vec<&ObservableStudy> = s
        .observables
        .iter()
        .filter(|o| {
            o.estimate
                .extrapolated
                .is_some_and(|x| x != 0.0 && x.is_finite())
        })
        .collect();
    let n = shown.len().max(1);
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (i, o) in shown.iter().enumerate() {
        let e = &o.estimate;
        let ext = e.extrapolated.expect("filtered");
        let color = palette(i, n);
        let mark = if e.reliable { "" } else { " (flagged)" };
        let p = e.order_used.unwrap_or(1.0);
        let pts: Vec<(f64, f64)> = e.h.iter().zip(&e.values).map(|(&h, &v)| (h, v)).collect();
        left.push(Series::new(
            format!("{}{mark}", o.name),
            pts.iter().map(|&(h, v)| (h, v / ext)).collect(),
            color,
            LineStyle::Markers,
        ));
        if let Some(&(h1, f1)) = pts.last() {
            let c = (f1 - ext) / h1.powf(p);
            let hmax = pts.first().map_or(h1, |q| q.0);
            left.push(Series::new(
                "",
                (0..=40)
                    .map(|k| {
                        let h = hmax * k as f64 / 40.0;
                        (h, (ext + c * h.powf(p)) / ext)
                    })
                    .collect(),
                color,
                LineStyle::Dashed,
            ));
            let err: Vec<(f64, f64)> = pts
                .iter()
                .map(|&(h, v)| (h, ((v - ext) / ext).abs()))
                .collect();
            let e1 = ((f1 - ext) / ext).abs();
            right.push(Series::new(
                if e.order == e.order_used {
                    format!("{} p = {}", o.name, short(e.order))
                } else {
                    format!(
                        "{} p = {}, used {}",
                        o.name,
                        short(e.order),
                        short(e.order_used)
                    )
                },
                err,
                color,
                LineStyle::SolidWithMarkers,
            ));
            right.push(Series::new(
                "",
                vec![(h1, e1), (hmax, e1 * (hmax / h1).powf(p))],
                color,
                LineStyle::Dashed,
            ));
        }
    }
    let c = &s.config.case;
    let chart = Chart {
        title: format!(
            "Grid convergence, phi0 = {}, U = {}, t_end = {} ({} rtol {:e})",
            c.params.phi0,
            c.params.u,
            c.t_end,
            c.solver.kind.name(),
            c.solver.rtol
        ),
        panels: vec![
            Panel {
                title: "value / extrapolated value, dashed: phi_ext + C dz^p".into(),
                x_label: "dz [H]".into(),
                y_label: "phi / phi_ext".into(),
                series: left,
                ..Panel::default()
            },
            Panel {
                title: "|phi - phi_ext| / |phi_ext|, dashed: slope p".into(),
                x_label: "dz [H]".into(),
                y_label: "relative error".into(),
                series: right,
                log_x: true,
                log_y: true,
                ..Panel::default()
            },
        ],
        width: 1600,
        height: 700,
        ..Chart::default()
    };
    render(&chart, png)
}

fn short(x: Option<f64>) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.3}"))
}

fn g(x: Option<f64>) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.6}"))
}

/// The terminal table: per observable its values, order, extrapolation and GCI; a flagged
/// estimate shows its numbers in brackets and names its flags, since it is not an error bar.
pub fn table(s: &Study) -> String {
    let mut out = String::new();
    let _ = write!(out, "{:<14}", "observable");
    for n in &s.config.cells {
        let _ = write!(out, " {:>12}", format!("N={n}"));
    }
    let _ = writeln!(
        out,
        " {:>8} {:>14} {:>10} {:>6}  flags",
        "order", "extrapolated", "GCI abs", "asym"
    );
    for o in &s.observables {
        let e = &o.estimate;
        let _ = write!(out, "{:<14}", o.name);
        for v in &o.values {
            let _ = write!(out, " {:>12}", g(*v));
        }
        let wrap = |x: String| if e.reliable { x } else { format!("[{x}]") };
        let _ = writeln!(
            out,
            " {:>8} {:>14} {:>10} {:>6}  {}",
            wrap(short(e.order)),
            wrap(g(e.extrapolated)),
            wrap(e.gci_abs.map_or("n/a".into(), |x| format!("{x:.2e}"))),
            if e.asymptotic { "yes" } else { "no" },
            if e.reliable {
                "ok".to_string()
            } else {
                e.flag_names()
            }
        );
        if let Some(x) = o.exact {
            let _ = writeln!(
                out,
                "{:<14} exact {:.10}: {} the GCI of the finest grid",
                "",
                x,
                if e.covers(x) { "within" } else { "OUTSIDE" }
            );
        }
    }
    for gr in &s.grids {
        let _ = writeln!(
            out,
            "grid N = {}: {} steps, {:.2} s{}{}",
            gr.cells,
            gr.steps,
            gr.wall_s,
            if gr.cached { " (cached)" } else { "" },
            gr.failure
                .as_ref()
                .map_or(String::new(), |f| format!(", FAILED: {f}"))
        );
    }
    if s.observables.iter().any(|o| !o.estimate.reliable) {
        let _ = writeln!(
            out,
            "[bracketed]: flagged, not an error bar (conservative Fs = 3 and p clamped to {:?}); \
             see the flags in converge.json",
            s.config.settings.order_range
        );
    }
    out
}

/// Writes the outputs into `dir`; returns the files written (converge.json last).
pub fn write_all(s: &Study, dir: &Path) -> Result<Vec<PathBuf>, String> {
    crate::io::write_csv_plot_json(
        dir,
        "converge",
        |p| write_csv(s, p),
        |p| write_plot(s, p),
        |p| write_json(s, p),
    )
}
