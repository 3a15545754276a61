//! The compaction regime: how h approaches h_inf after the linear collapse (paper: "an
//! exponential compaction"). Both an exponential and a power law are fitted to h - h_inf over
//! the late stage, by least squares in log space on a uniform resampling in time, and the law with
//! the smaller residual is reported, with both fits kept so the choice can be judged.

use super::interface::h_at;
use serde::Serialize;

/// One fitted law for y = h - h_inf \[H\].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LawFit {
    /// Exponential: amplitude A \[H\] of y = A exp(-(t - t0)/tau); power: A \[H\] of y = A (t/t0)^-p.
    pub amplitude: f64,
    /// Exponential: relaxation time tau \[t_s\]; power: exponent p [-].
    pub rate: f64,
    /// Root-mean-square residual of ln y [-].
    pub rms_log_residual: f64,
}

/// The fits of the compaction stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CompactionFit {
    /// Start t0 of the fitted stage \[t_s\].
    pub start: f64,
    /// End of the fitted stage \[t_s\].
    pub end: f64,
    /// y = A exp(-(t - t0)/tau).
    pub exponential: LawFit,
    /// y = A (t/t0)^-p.
    pub power: LawFit,
    /// "exponential" or "power": the smaller residual.
    pub best: &'static str,
}

fn line_fit(xs: &[f64], ys: &[f64]) -> (f64, f64, f64) {
    let n = xs.len() as f64;
    let xm = xs.iter().sum::<f64>() / n;
    let ym = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - xm) * (y - ym)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - xm) * (x - xm)).sum();
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let rms = (xs
        .iter()
        .zip(ys)
        .map(|(x, y)| (y - intercept - slope * x).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    (slope, intercept, rms)
}

/// Fits the stage from `start` to the end of the trace (t \[t_s\], h \[H\]); `None` if it is too
/// short (under 20% of the run or fewer than 10 positive samples).
pub fn fit_compaction(trace: &[(f64, f64)], h_inf: f64, start: f64) -> Option<CompactionFit> {
    let (t_first, t_last) = (trace.first()?.0, trace.last()?.0);
    if start.is_nan() || start <= t_first || t_last - start < 0.2 * (t_last - t_first) {
        return None;
    }
    let m = 200;
    let (mut ts, mut logs) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for j in 0..=m {
        let t = start + (t_last - start) * j as f64 / m as f64;
        let y = h_at(trace, t) - h_inf;
        if y > 0.0 {
            ts.push(t);
            logs.push(y.ln());
        }
    }
    if ts.len() < 10 {
        return None;
    }
    let shifted: Vec<f64> = ts.iter().map(|t| t - start).collect();
    let (s, c, rms_e) = line_fit(&shifted, &logs);
    let exponential = LawFit {
        amplitude: c.exp(),
        rate: -1.0 / s,
        rms_log_residual: rms_e,
    };
    let log_t: Vec<f64> = ts.iter().map(|t| (t / start).ln()).collect();
    let (s, c, rms_p) = line_fit(&log_t, &logs);
    let power = LawFit {
        amplitude: c.exp(),
        rate: -s,
        rms_log_residual: rms_p,
    };
    Some(CompactionFit {
        start,
        end: t_last,
        exponential,
        power,
        best: if rms_e <= rms_p {
            "exponential"
        } else {
            "power"
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
        (0..=2000)
            .map(|i| i as f64 * 5e-3)
            .map(|t| (t, f(t)))
            .collect()
    }

    #[test]
    fn recovers_an_exponential_approach() {
        let tr = trace(|t| 0.4 + 0.2 * (-(t - 2.0) / 1.5).exp());
        let fit = fit_compaction(&tr, 0.4, 2.0).unwrap();
        assert_eq!(fit.best, "exponential");
        assert!((fit.exponential.rate - 1.5).abs() < 1e-6, "{fit:?}");
        assert!((fit.exponential.amplitude - 0.2).abs() < 1e-6);
    }

    #[test]
    fn recovers_a_power_law_approach() {
        let tr = trace(|t| 0.4 + 0.1 * (t.max(1e-3) / 2.0).powf(-0.7));
        let fit = fit_compaction(&tr, 0.4, 2.0).unwrap();
        assert_eq!(fit.best, "power");
        assert!((fit.power.rate - 0.7).abs() < 1e-6, "{fit:?}");
    }

    #[test]
    fn too_short_a_stage_gives_no_fit() {
        let tr = trace(|t| 1.0 - 0.01 * t);
        assert!(fit_compaction(&tr, 0.4, 9.5).is_none());
    }
}
