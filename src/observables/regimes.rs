//! The linear-collapse regime (paper Fig. 1: "an initial delay, a linear collapse, and an
//! exponential compaction").
//!
//! Method, stated so that its numbers can be judged: resample h(t) on a uniform grid, take the
//! interface speed -dh/dt as a centred difference over a window of 1% of the run, find the
//! longest contiguous stretch where the speed stays within `tol` (relative) of its own median,
//! and fit h(t) by least squares over that stretch. The end of the stretch is reported as the
//! end of the linear collapse.

use serde::Serialize;

/// The linear regime of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LinearRegime {
    /// Interface speed -dh/dt from the least-squares fit [H/t_s].
    pub speed: f64,
    /// Start of the stretch \[t_s\].
    pub start: f64,
    /// End of the stretch: the end of the linear collapse \[t_s\].
    pub end: f64,
    /// Largest |h - fit| over the stretch \[H\].
    pub max_residual: f64,
}

/// Linear interpolation of the trace at time t (trace sorted by t).
fn sample(trace: &[(f64, f64)], t: f64) -> f64 {
    let i = trace.partition_point(|&(ti, _)| ti < t);
    if i == 0 {
        return trace[0].1;
    }
    if i >= trace.len() {
        return trace[trace.len() - 1].1;
    }
    let (t0, h0) = trace[i - 1];
    let (t1, h1) = trace[i];
    if t1 == t0 {
        h1
    } else {
        h0 + (h1 - h0) * (t - t0) / (t1 - t0)
    }
}

/// The speed with the most samples within a relative band of `tol` above it.
fn most_frequent(mut xs: Vec<f64>, tol: f64) -> f64 {
    xs.sort_by(f64::total_cmp);
    let (mut best, mut best_count, mut hi) = (xs[0], 0, 0);
    for lo in 0..xs.len() {
        while hi < xs.len() && xs[hi] <= xs[lo] * (1.0 + 2.0 * tol) {
            hi += 1;
        }
        if hi - lo > best_count {
            best_count = hi - lo;
            best = xs[(lo + hi) / 2];
        }
    }
    best
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Detects the linear regime in an interface trace (t \[t_s\], h \[H\]); `tol` is the relative
/// speed tolerance (e.g. 0.05). `None` if the interface never moves steadily.
pub fn detect_linear_regime(trace: &[(f64, f64)], tol: f64) -> Option<LinearRegime> {
    if trace.len() < 8 {
        return None;
    }
    let (t0, t1) = (trace[0].0, trace[trace.len() - 1].0);
    let m = 2000usize;
    let dt = (t1 - t0) / m as f64;
    let half = (m / 200).max(1); // window of 1% of the run
    let speeds: Vec<(f64, f64)> = (half..=m - half)
        .map(|j| {
            let t = t0 + j as f64 * dt;
            let s = -(sample(trace, t + half as f64 * dt) - sample(trace, t - half as f64 * dt))
                / (2.0 * half as f64 * dt);
            (t, s)
        })
        .collect();
    let s_max = speeds.iter().map(|&(_, s)| s).fold(0.0, f64::max);
    if s_max <= 0.0 {
        return None;
    }
    // Start from the most frequent speed: the value the interface holds longest (an early
    // transient can be faster than the plateau, so the largest speeds are no guide).
    let positive: Vec<f64> = speeds
        .iter()
        .map(|&(_, s)| s)
        .filter(|&s| s > 0.0)
        .collect();
    let mut s_ref = most_frequent(positive, tol);
    let mut run = (0, 0);
    for _ in 0..8 {
        run = longest_run(&speeds, 2 * half, |s| (s - s_ref).abs() <= tol * s_ref);
        if run.1 <= run.0 {
            return None;
        }
        let new_ref = median(speeds[run.0..run.1].iter().map(|&(_, s)| s).collect());
        if new_ref == s_ref {
            break;
        }
        s_ref = new_ref;
    }
    let (start, end) = (speeds[run.0].0, speeds[run.1 - 1].0);
    // Fit inside the stretch less half a window at each end, where the windowed speed still
    // averages over the neighbouring regime; on the uniform samples, not the solver's steps, so
    // that the fit weighs time evenly whatever the step sequence (fitting the raw trace moved
    // the speed by ~4e-5 relative between IDA runs that differed by round-off in their steps).
    let w = half as f64 * dt;
    let pts: Vec<(f64, f64)> = (0..=m)
        .map(|j| t0 + j as f64 * dt)
        .filter(|&t| t >= start + w && t <= end - w)
        .map(|t| (t, sample(trace, t)))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let (slope, intercept) = least_squares(&pts);
    let max_residual = pts
        .iter()
        .map(|&(t, h)| (h - (intercept + slope * t)).abs())
        .fold(0.0, f64::max);
    Some(LinearRegime {
        speed: -slope,
        start,
        end,
        max_residual,
    })
}

/// Half-open index range of the longest stretch where `ok` holds, bridging excursions of at most
/// `gap` samples: a jump of h (a debris maximum falling below phi0/2 moves the interface by several
/// cells at once) spoils the windowed speed for exactly one window width.
fn longest_run(speeds: &[(f64, f64)], gap: usize, ok: impl Fn(f64) -> bool) -> (usize, usize) {
    let mut best = (0, 0);
    let mut start: Option<usize> = None;
    let mut last_ok = 0;
    for (j, &(_, s)) in speeds.iter().enumerate() {
        if ok(s) {
            match start {
                Some(_) if j - last_ok > gap + 1 => start = Some(j),
                None => start = Some(j),
                _ => {}
            }
            last_ok = j;
            let a = start.expect("set above");
            if last_ok + 1 - a > best.1 - best.0 {
                best = (a, last_ok + 1);
            }
        }
    }
    best
}

/// Least-squares line h = intercept + slope t.
fn least_squares(pts: &[(f64, f64)]) -> (f64, f64) {
    let n = pts.len() as f64;
    let tm = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let hm = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|&(t, h)| (t - tm) * (h - hm)).sum();
    let sxx: f64 = pts.iter().map(|&(t, _)| (t - tm) * (t - tm)).sum();
    let slope = sxy / sxx;
    (slope, hm - slope * tm)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (t, h(t)) at t = i / 1000, i = 0..=last.
    fn sampled(last: usize, h: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
        (0..=last)
            .map(|i| i as f64 * 1e-3)
            .map(|t| (t, h(t)))
            .collect()
    }

    #[test]
    fn finds_the_straight_stretch_of_a_delay_line_then_decay_curve() {
        // h = 1 until 0.2, then 1 - 0.2 (t - 0.2) until 2.2, then exponential approach to 0.5.
        let h = |t: f64| {
            if t < 0.2 {
                1.0
            } else if t < 2.2 {
                1.0 - 0.2 * (t - 0.2)
            } else {
                0.5 + 0.1 * (-(t - 2.2) * 0.2 / 0.1).exp()
            }
        };
        let trace = sampled(4000, h);
        let r = detect_linear_regime(&trace, 0.05).unwrap();
        assert!((r.speed / 0.2 - 1.0).abs() < 1e-5, "{r:?}");
        assert!((r.start - 0.22).abs() < 0.03, "{r:?}");
        assert!((r.end - 2.2).abs() < 0.03, "{r:?}");
    }

    #[test]
    fn a_jump_of_the_interface_does_not_split_the_linear_stretch() {
        let h = |t: f64| {
            let base = if t < 0.2 { 1.0 } else { 1.0 - 0.2 * (t - 0.2) };
            if t > 1.0 {
                base - 0.003
            } else {
                base
            }
        };
        let trace = sampled(2000, h);
        let r = detect_linear_regime(&trace, 0.05).unwrap();
        assert!(r.start < 0.3 && r.end > 1.9, "{r:?}");
    }

    #[test]
    fn a_resting_interface_has_no_linear_regime() {
        let trace: Vec<(f64, f64)> = (0..100).map(|i| (i as f64, 1.0)).collect();
        assert!(detect_linear_regime(&trace, 0.05).is_none());
    }

    #[test]
    fn the_fitted_speed_does_not_depend_on_where_the_solver_stepped() {
        // One trace, h = 1 - 0.2 t with a small wiggle (an interface crossing cells), sampled
        // by two step sequences: uniform, and crowded into the first half of the stretch.
        let h = |t: f64| 1.0 - 0.2 * t + 1e-4 * (40.0 * t).sin();
        let uniform = sampled(4000, h);
        let crowded: Vec<(f64, f64)> = (0..=8000)
            .map(|i| {
                let x = i as f64 / 8000.0;
                4.0 * x * x // dense near t = 0, sparse near t = 4
            })
            .map(|t| (t, h(t)))
            .collect();
        let a = detect_linear_regime(&uniform, 0.05).expect("a linear regime");
        let b = detect_linear_regime(&crowded, 0.05).expect("a linear regime");
        assert!((a.speed - 0.2).abs() < 1e-3, "{}", a.speed);
        assert!(
            (a.speed - b.speed).abs() < 1e-6 * a.speed,
            "{} vs {}",
            a.speed,
            b.speed
        );
    }
}
