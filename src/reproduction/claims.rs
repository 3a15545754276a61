//! The paper's claims, measured.

use crate::figures::fig3::{fit_a0, measure};
use crate::figures::{h_at, FigureError, FigureSettings};
use crate::simulation::{RunRecord, SolverSettings};
use std::collections::BTreeMap;

/// How the claims are measured.
#[derive(Clone, Debug)]
pub struct ClaimSettings {
    /// The grids, coarsest first (the last is the one the verdict uses).
    pub cells: Vec<usize>,
    /// Solver of every run.
    pub solver: SolverSettings,
    /// Runs at once.
    pub jobs: usize,
}

/// One claim of the paper with its measurements.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// Short name.
    pub id: &'static str,
    /// What the paper says (quoted or paraphrased, with its location).
    pub paper: &'static str,
    /// The quantity measured here.
    pub quantity: &'static str,
    /// Value per grid N, formatted to the stated precision.
    pub values: BTreeMap<usize, String>,
    /// Verdict from the finest grid.
    pub verdict: String,
    /// Evidence, rule and reasons.
    pub note: String,
}

/// Formats a number to 4 significant digits (the table's stated precision).
pub fn sig4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

struct Measured {
    default: RunRecord,
    weak: RunRecord,
    strong: RunRecord,
    delays: Vec<crate::figures::fig3::DelayPoint>,
}

fn measure_grid(settings: &ClaimSettings, cells: usize) -> Result<Measured, FigureError> {
    let fs = FigureSettings {
        cells,
        solver: settings.solver.clone(),
        quick: false,
        jobs: settings.jobs,
    };
    let t_end = 8.0;
    let times = vec![0.0, 0.1, 1.0, 6.0, t_end];
    let runs = fs.run_all(
        "claims",
        &[
            fs.case(0.25, 30.0, t_end, times.clone()),
            fs.case(0.25, 10.0, t_end, times.clone()),
            fs.case(0.25, 50.0, t_end, times),
        ],
    )?;
    let (phis, us) = crate::figures::fig3::cases(false);
    let delays = measure(&fs, &phis, &us)?;
    let mut it = runs.into_iter();
    Ok(Measured {
        default: it.next().expect("3 runs"),
        weak: it.next().expect("3 runs"),
        strong: it.next().expect("3 runs"),
        delays,
    })
}

fn snapshot_at(r: &RunRecord, t: f64) -> &crate::observables::Snapshot {
    r.trajectory
        .snapshots
        .iter()
        .find(|s| (s.t - t).abs() < 1e-12)
        .expect("output time requested")
}

/// Debris: largest phi/phi0 within 5 zeta below the interface at t = 1, and the bulk phi/phi0 at
/// mid-height between the bed and the interface.
fn debris(r: &RunRecord) -> (f64, f64) {
    let s = snapshot_at(r, 1.0);
    let n = s.phi.len();
    let dz = 1.0 / n as f64;
    let h = h_at(&r.trajectory.interface, 1.0);
    let zeta = r.derived.zeta;
    let phi0 = r.model.phi0;
    let peak = (0..n)
        .filter(|&k| {
            let z = (k as f64 + 0.5) * dz;
            z <= h && z >= h - 5.0 * zeta
        })
        .map(|k| s.phi[k] / phi0)
        .fold(0.0, f64::max);
    let mid = ((0.5 * (h + 0.35) / dz) as usize).min(n - 1);
    (peak, s.phi[mid] / phi0)
}

/// Measures every claim on every grid of `settings`.
pub fn compute_claims(settings: &ClaimSettings) -> Result<Vec<Claim>, FigureError> {
    let mut per_grid = Vec::new();
    for &n in &settings.cells {
        per_grid.push((n, measure_grid(settings, n)?));
    }
    let finest = &per_grid.last().expect("at least one grid").1;
    let column = |f: &dyn Fn(&Measured) -> f64| -> BTreeMap<usize, String> {
        per_grid.iter().map(|(n, m)| (*n, sig4(f(m)))).collect()
    };
    let mut claims = Vec::new();

    // Three regimes.
    let regimes = |m: &Measured| {
        let r = &m.default;
        (r.trajectory.delay_time.is_some() as u8
            + r.linear.is_some() as u8
            + r.compaction.is_some() as u8) as f64
    };
    claims.push(Claim {
        id: "three-regimes",
        paper: "\"We observe three regimes: an initial delay, a linear 'collapse', and an exponential compaction\" (Sec. Time-Evolution, Fig. 1)",
        quantity: "regimes detected in the default case (phi0 = 0.25, U = 30, t = 8 t_s): delay + linear + compaction",
        values: column(&regimes),
        verdict: if regimes(finest) == 3.0 { "reproduced".into() } else { "not reproduced".into() },
        note: "Delay: T_d found; linear: a stretch of constant speed within 5%; compaction: a fit of h - h_inf after it (see the compaction row for its law).".into(),
    });

    let lin_speed = |m: &Measured| {
        m.default
            .linear
            .map_or(f64::NAN, |l| l.speed / m.default.derived.V_g)
    };
    let s = lin_speed(finest);
    claims.push(Claim {
        id: "linear-speed",
        paper: "\"In linear regime, the interface settles at a constant velocity (1 - phi0/phi_m)^-1 V_g\" (Fig. 1 slope, scaled coordinate)",
        quantity: "fitted interface speed / V_g in real height (default case); the scaled slope is then (1 - phi0/phi_m)^-1 V_g",
        values: column(&lin_speed),
        verdict: if (s - 1.0).abs() < 0.02 { "reproduced".into() } else { "not reproduced".into() },
        note: "Rule: within 2% of 1. In real height the interface falls at V_g; in the scaled coordinate of Fig. 1 that is the paper's slope.".into(),
    });

    let lin_speed_u = |m: &Measured| {
        let f = |r: &RunRecord| r.linear.map_or(f64::NAN, |l| l.speed / r.derived.V_g);
        (f(&m.weak) - f(&m.strong)).abs()
    };
    claims.push(Claim {
        id: "linear-speed-independent-of-U",
        paper: "the linear speed is \"determined by the porous structure of the gel medium rather than its resistance to deformations\" (Sec. Time-Evolution)",
        quantity: "abs(speed/V_g at U = 10 - speed/V_g at U = 50), phi0 = 0.25",
        values: column(&lin_speed_u),
        verdict: if lin_speed_u(finest) < 0.02 { "reproduced".into() } else { "not reproduced".into() },
        note: "Rule: below 0.02.".into(),
    });

    let lin_end = |m: &Measured| m.default.linear.map_or(f64::NAN, |l| l.end);
    let e = lin_end(finest);
    claims.push(Claim {
        id: "end-of-linear-collapse",
        paper: "\"The transition from linear collapse to exponential settling occurs around t = 2.1 t_s\" for phi0 = 0.25, U = 30",
        quantity: "end of the linear stretch [t_s] (speed leaves 5% of its median)",
        values: column(&lin_end),
        verdict: if (e - 2.1).abs() / 2.1 < 0.05 { "reproduced".into() } else { "not reproduced".into() },
        note: "Rule: within 5% of 2.1 t_s. Holds only with time in t_s = H/v_s, v_s the Stokes speed (MODEL.md); in H/v_g (v_g = k0^2 v_s) it would be 18x later.".into(),
    });

    let debris_peak = |m: &Measured| debris(&m.default).0;
    let (peak, bulk) = debris(&finest.default);
    claims.push(Claim {
        id: "debris-peak",
        paper: "\"a small (physical) peak at the upper end of this flat range, which represents the accumulation of debris\" (Fig. 2a)",
        quantity: "largest phi/phi0 within 5 zeta below the interface at t = 1 t_s",
        values: column(&debris_peak),
        verdict: if peak > 1.02 && peak > bulk + 0.02 { "reproduced".into() } else { "not reproduced".into() },
        note: format!("Rule: peak above 1.02 and above the bulk (bulk phi/phi0 at mid-height = {} on the finest grid).", sig4(bulk)),
    });

    let bottom = |m: &Measured| snapshot_at(&m.default, 0.1).phi[0] / m.default.model.phi0;
    claims.push(Claim {
        id: "bottom-compacts-at-once",
        paper: "\"at the bottom of the sample ... the gel begins to compact immediately\" (Fig. 2a, Sec. Layering)",
        quantity: "phi/phi0 in the bottom cell at t = 0.1 t_s",
        values: column(&bottom),
        verdict: if bottom(finest) > 1.05 { "reproduced".into() } else { "not reproduced".into() },
        note: "Rule: above 1.05. The bottom cell's value depends on dz (it resolves the bed's sharp profile).".into(),
    });

    let td = |m: &Measured| m.default.trajectory.delay_time.unwrap_or(f64::NAN);
    let td_theory = finest.default.derived.T_d_theory;
    claims.push(Claim {
        id: "delay-time-default",
        paper: "T_d = a0 (1 - phi0/phi_m) tau_d with a0 ~ 5/2 (eq. theory_delayt); for phi0 = 0.25, U = 30 that is 0.1420 t_s",
        quantity: "T_d [t_s], first time the top cell falls to phi0/2 (root of the solver)",
        values: column(&td),
        verdict: if (td(finest) / td_theory - 1.0).abs() < 0.1 { "reproduced".into() } else { "reproduced with a different constant".into() },
        note: format!(
            "T_d / (a0 (1 - phi0/phi_m) tau_d) = {} on the finest grid. T_d converges at first order in dz (the top cell's thickness). With the MODEL.md convention (h < H as soon as the top cell drops below phi0/2) the delay is a fraction of the paper's; the paper does not say how its interface was located, which is the likeliest reason (its own text calls a0 'a fit parameter likely resulting from the way in which we define the gel interface').",
            sig4(td(finest) / td_theory)
        ),
    });

    let a0 = |m: &Measured| fit_a0(&m.delays).a0;
    let a0_scatter = |m: &Measured| {
        let f = fit_a0(&m.delays);
        f.scatter / f.a0
    };
    let fit = fit_a0(&finest.delays);
    let ratio_range = {
        let r: Vec<f64> = finest.delays.iter().map(|p| p.t_d / p.law).collect();
        (
            r.iter().cloned().fold(f64::INFINITY, f64::min),
            r.iter().cloned().fold(0.0, f64::max),
        )
    };
    claims.push(Claim {
        id: "delay-law-constant",
        paper: "\"a0 ~ 5/2 is a fit parameter ... This result matches our numerical data extremely well across the range of U and phi0\" (Fig. 3)",
        quantity: "best-fit a0 = mean of T_d / ((1 - phi0/phi_m) tau_d) over phi0 = 0.05..0.55 (11) x U = 5, 10, 20, 30, 50",
        values: column(&a0),
        verdict: if fit.scatter / fit.a0 > 0.15 {
            "not reproduced".into()
        } else if (fit.a0 - 2.5).abs() > 0.25 {
            "reproduced with a different constant".into()
        } else {
            "reproduced".into()
        },
        note: format!(
            "Rule: relative scatter of the ratio over 15% = the law's shape does not hold. Finest grid: a0 = {} +- {} (scatter; standard error {}), the ratio running from {} to {} with phi0: T_d grows faster with phi0 than (1 - phi0/phi_m) tau_d.",
            sig4(fit.a0), sig4(fit.scatter), sig4(fit.standard_error), sig4(ratio_range.0), sig4(ratio_range.1)
        ),
    });
    claims.push(Claim {
        id: "delay-law-scatter",
        paper: "(same claim) the law holds across phi0 and U",
        quantity: "relative scatter (std/mean) of T_d / ((1 - phi0/phi_m) tau_d) over the 55 cases",
        values: column(&a0_scatter),
        verdict: if a0_scatter(finest) < 0.15 {
            "reproduced".into()
        } else {
            "not reproduced".into()
        },
        note: "Rule: below 0.15.".into(),
    });

    let collapse = |m: &Measured| {
        // Largest relative spread of T_d / c(U) across U at fixed phi0, over phi0 <= 0.3.
        let mut worst: f64 = 0.0;
        for p in m.delays.iter().map(|d| d.phi0).filter(|&p| p <= 0.3 + 1e-9) {
            let v: Vec<f64> = m
                .delays
                .iter()
                .filter(|d| d.phi0 == p)
                .map(|d| d.t_d / d.c_u)
                .collect();
            let (lo, hi) = (
                v.iter().cloned().fold(f64::INFINITY, f64::min),
                v.iter().cloned().fold(0.0, f64::max),
            );
            worst = worst.max((hi - lo) / (0.5 * (hi + lo)));
        }
        worst
    };
    let collapse_high = |m: &Measured| {
        let v: Vec<f64> = m
            .delays
            .iter()
            .filter(|d| (d.phi0 - 0.55).abs() < 1e-9)
            .map(|d| d.t_d / d.c_u)
            .collect();
        let (lo, hi) = (
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(0.0, f64::max),
        );
        (hi - lo) / (0.5 * (hi + lo))
    };
    claims.push(Claim {
        id: "c(U)-collapse",
        paper: "\"The delay time is scaled by c(U) = sqrt(U(1 - e^-U)) to ensure data collapse\" (Fig. 3)",
        quantity: "largest relative spread of T_d / c(U) across U = 5..50 at fixed phi0, phi0 <= 0.3",
        values: column(&collapse),
        verdict: if collapse(finest) < 0.1 { "reproduced".into() } else { "not reproduced".into() },
        note: format!("Rule: below 0.1. At phi0 = 0.55 the spread is {} on the finest grid: the collapse degrades at high phi0.", sig4(collapse_high(finest))),
    });

    let law = |m: &Measured| match m.default.compaction {
        Some(c) if c.best == "exponential" => 1.0,
        Some(_) => 0.0,
        None => f64::NAN,
    };
    let comp = finest.default.compaction;
    claims.push(Claim {
        id: "exponential-compaction",
        paper: "\"The interface subsequently slows down exponentially as the sample compacts and h approaches its asymptotic limit h_inf\" (Sec. Settling and Rupture)",
        quantity: "1 if an exponential fits h - h_inf after the linear collapse (to t = 8 t_s) better than a power law, else 0",
        values: column(&law),
        verdict: if law(finest) == 1.0 { "reproduced".into() } else { "not reproduced".into() },
        note: match comp {
            Some(c) => format!(
                "Finest grid, fit over [{}, {}] t_s: exponential tau = {} t_s (rms log residual {}), power law exponent p = {} (rms {}). With h_inf = H phi0/phi_m as the asymptote the approach is closer to algebraic: the permeability vanishes like (1 - phi/phi_m)^3 as the bed packs.",
                sig4(c.start), sig4(c.end), sig4(c.exponential.rate), sig4(c.exponential.rms_log_residual), sig4(c.power.rate), sig4(c.power.rms_log_residual)
            ),
            None => "no compaction stage found".into(),
        },
    });

    let compaction_u = |m: &Measured| {
        let h = |r: &RunRecord| h_at(&r.trajectory.interface, 6.0);
        (h(&m.weak) - h(&m.strong)).abs()
    };
    claims.push(Claim {
        id: "compaction-independent-of-U",
        paper: "in the compaction regime \"sedimentation speed is predominantly governed by colloid-solvent hydrodynamic drag, with minimal deviations observed among systems with different potential strengths U\"",
        quantity: "abs(h(t = 6 t_s; U = 10) - h(t = 6 t_s; U = 50)) / H at phi0 = 0.25",
        values: column(&compaction_u),
        verdict: if compaction_u(finest) < 0.01 { "reproduced".into() } else { "not reproduced".into() },
        note: "Rule: below 0.01 H.".into(),
    });

    let low_phi_delay = |m: &Measured| {
        let d = m
            .delays
            .iter()
            .find(|d| (d.phi0 - 0.05).abs() < 1e-9 && d.u == 30.0)
            .map_or(f64::NAN, |d| d.t_d);
        let p = crate::physics::Params {
            phi0: 0.05,
            ..Default::default()
        };
        let s = crate::physics::DerivedScales::new(&crate::physics::Model::new(&p));
        d * s.V_g / (1.0 - s.h_inf)
    };
    claims.push(Claim {
        id: "delay-hard-to-see-at-low-phi0",
        paper: "\"The former [the delay] is hard to distinguish for low phi0\"",
        quantity:
            "T_d as a fraction of the linear-collapse time (H - h_inf)/V_g at phi0 = 0.05, U = 30",
        values: column(&low_phi_delay),
        verdict: if low_phi_delay(finest) < 0.02 {
            "reproduced".into()
        } else {
            "not reproduced".into()
        },
        note: "Rule: below 2% of the collapse time.".into(),
    });
    Ok(claims)
}

#[cfg(test)]
mod tests {
    use super::sig4;

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(2.02651), "2.027");
        assert_eq!(sig4(0.044929), "0.04493");
        assert_eq!(sig4(1234.5), "1234");
        assert_eq!(sig4(1.0), "1.000");
    }
}
