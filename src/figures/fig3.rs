//! Fig. 3: delay time T_d / c(U) against phi0 for several U, with the theory line
//! a0 (1 - phi0/phi_m) tau_d / c(U) (paper eq. theory_delayt) and the best-fit a0.
//!
//! The fit: a0 = mean over cases of T_d / ((1 - phi0/phi_m) tau_d), its uncertainty the standard
//! deviation of that ratio over the cases (the scatter says how well the law's shape holds) and
//! the standard error of the mean.

use super::{render, write_csv, FigureError, FigureSettings};
use crate::io::chart::{palette, Chart, LineStyle, Panel, Series};
use crate::simulation::RunRecord;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The (phi0, U) grid of Fig. 3.
pub fn cases(quick: bool) -> (Vec<f64>, Vec<f64>) {
    if quick {
        (vec![0.1, 0.3, 0.5], vec![10.0, 30.0])
    } else {
        (
            (0..11)
                .map(|i| 0.05 + 0.05 * i as f64)
                .map(|x: f64| (x * 100.0).round() / 100.0)
                .collect(),
            vec![5.0, 10.0, 20.0, 30.0, 50.0],
        )
    }
}

/// One measured delay.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DelayPoint {
    /// phi0 [-].
    pub phi0: f64,
    /// U [-].
    pub u: f64,
    /// c(U) [-].
    pub c_u: f64,
    /// Measured T_d \[t_s\].
    pub t_d: f64,
    /// (1 - phi0/phi_m) tau_d \[t_s\]: the theory without a0.
    pub law: f64,
}

/// The best-fit constant of the delay law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DelayFit {
    /// Mean of T_d / ((1 - phi0/phi_m) tau_d).
    pub a0: f64,
    /// Standard deviation of that ratio over the cases.
    pub scatter: f64,
    /// Standard error of the mean.
    pub standard_error: f64,
    /// Number of cases.
    pub cases: usize,
}

/// What Fig. 3 produced.
#[derive(Clone, Debug)]
pub struct Fig3 {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The measured delays.
    pub points: Vec<DelayPoint>,
    /// The fit.
    pub fit: DelayFit,
}

/// Fits a0 to delay points.
pub fn fit_a0(points: &[DelayPoint]) -> DelayFit {
    let ratios: Vec<f64> = points.iter().map(|p| p.t_d / p.law).collect();
    let n = ratios.len() as f64;
    let mean = ratios.iter().sum::<f64>() / n;
    let var = ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    DelayFit {
        a0: mean,
        scatter: var.sqrt(),
        standard_error: (var / n).sqrt(),
        cases: ratios.len(),
    }
}

fn point(r: &RunRecord) -> Option<DelayPoint> {
    let t_d = r.trajectory.delay_time?;
    Some(DelayPoint {
        phi0: r.config.params.phi0,
        u: r.config.params.u,
        c_u: r.derived.c_U,
        t_d,
        law: r.derived.T_d_theory / r.model.a0,
    })
}

/// Measures T_d on the grid of (phi0, U): each run ends at 3 theory delays (at least 0.05 t_s),
/// and a case whose top cell has not emptied by then is rerun 10x longer.
pub fn measure(
    settings: &FigureSettings,
    phis: &[f64],
    us: &[f64],
) -> Result<Vec<DelayPoint>, FigureError> {
    let horizon = |p: f64, u: f64, factor: f64| {
        let probe = settings.case(p, u, 1.0, vec![]);
        let m = crate::physics::Model::new(&probe.params);
        (factor * crate::physics::DerivedScales::new(&m).T_d_theory).max(0.05)
    };
    let configs: Vec<_> = phis
        .iter()
        .flat_map(|&p| us.iter().map(move |&u| (p, u)))
        .map(|(p, u)| settings.case(p, u, horizon(p, u, 3.0), vec![]))
        .collect();
    let mut points = Vec::new();
    for r in settings.run_all("3", &configs)? {
        match point(&r) {
            Some(pt) => points.push(pt),
            None => {
                let (p, u) = (r.config.params.phi0, r.config.params.u);
                let again =
                    settings.run_all("3", &[settings.case(p, u, horizon(p, u, 30.0), vec![])])?;
                points.push(point(&again[0]).ok_or_else(|| FigureError::Run {
                    figure: "3",
                    phi0: p,
                    u,
                    message: "the top cell never reached phi0/2".into(),
                })?);
            }
        }
    }
    Ok(points)
}

/// Runs the grid and writes fig3.csv, fig3_fit.json, fig3.png, fig3.svg.
pub fn make(settings: &FigureSettings, dir: &Path) -> Result<Fig3, FigureError> {
    let (phis, us) = cases(settings.quick);
    let points = measure(settings, &phis, &us)?;
    let fit = fit_a0(&points);
    let rows: Vec<String> = points
        .iter()
        .map(|p| {
            format!(
                "{},{},{:.8e},{:.8e},{:.8e},{:.8e},{:.8e}",
                p.phi0,
                p.u,
                p.c_u,
                p.t_d,
                p.t_d / p.c_u,
                settings_a0() * p.law / p.c_u,
                fit.a0 * p.law / p.c_u
            )
        })
        .collect();
    let mut files = vec![write_csv(
        &dir.join("fig3.csv"),
        "phi0,u,c_U,T_d,T_d_over_c,theory_over_c,fit_over_c",
        &rows,
    )?];
    let fit_path = dir.join("fig3_fit.json");
    let text =
        serde_json::to_string_pretty(&fit).map_err(|e| FigureError::Output(e.to_string()))?;
    crate::io::atomic::write_atomic(&fit_path, text.as_bytes())
        .map_err(|e| FigureError::Output(format!("cannot write {}: {e}", fit_path.display())))?;
    files.push(fit_path);
    let mut series: Vec<Series> = us
        .iter()
        .enumerate()
        .map(|(i, &u)| {
            Series::new(
                format!("U = {u}"),
                points
                    .iter()
                    .filter(|p| p.u == u)
                    .map(|p| (p.phi0, p.t_d / p.c_u))
                    .collect(),
                palette(i, us.len()),
                LineStyle::Markers,
            )
        })
        .collect();
    // The law is U-independent after scaling by c(U): tau_d / c(U) depends on phi0 only.
    let line = |a0: f64| -> Vec<(f64, f64)> {
        let u0 = us[0];
        points
            .iter()
            .filter(|p| p.u == u0)
            .map(|p| (p.phi0, a0 * p.law / p.c_u))
            .collect()
    };
    series.push(Series::new(
        "theory, a0 = 5/2",
        line(settings_a0()),
        plotters::style::RGBColor(0, 0, 0),
        LineStyle::Dashed,
    ));
    series.push(Series::new(
        format!("best fit, a0 = {:.3} +- {:.3}", fit.a0, fit.scatter),
        line(fit.a0),
        plotters::style::RGBColor(200, 30, 30),
        LineStyle::Solid,
    ));
    let panel = Panel {
        log_y: true,
        note: Some("T_d: top cell reaches φ₀/2 (convention top-cell)".into()),
        ..Panel::new("φ₀", "T_d / c(U)  [tₛ]", series)
    };
    let title = format!("Fig. 3: delay time scaled by c(U) ({})", settings.caption());
    files.extend(render(&Chart::single(title, panel), dir, "fig3")?);
    Ok(Fig3 { files, points, fit })
}

/// The paper's a0 (the default of `Params::a0`).
fn settings_a0() -> f64 {
    crate::physics::Params::default().a0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a0_fit_is_the_mean_ratio() {
        let p = |t_d, law| DelayPoint {
            phi0: 0.1,
            u: 1.0,
            c_u: 1.0,
            t_d,
            law,
        };
        let fit = fit_a0(&[p(2.0, 1.0), p(3.0, 1.0), p(5.0, 2.0)]);
        assert!((fit.a0 - 2.5).abs() < 1e-12);
        assert!((fit.scatter - 0.5).abs() < 1e-12);
        assert_eq!(fit.cases, 3);
    }
}
