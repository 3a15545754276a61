//! The paper's claims, measured: each quantity on every grid, its Richardson-extrapolated value
//! with the grid convergence index as its error bar (Celik et al. 2008, src/convergence/gci.rs),
//! and a verdict decided on that bar by the rule stated beside the claim.

use crate::discretisation::{Limiter, TransportKind};
use crate::figures::fig3::{fit_a0, measure};
use crate::figures::{FigureError, FigureSettings};
use crate::observables::h_at;
use crate::physics::GridKind;
use crate::simulation::{RunRecord, SolverSettings};
use std::collections::BTreeMap;

/// How the claims are measured.
#[derive(Clone, Debug)]
pub struct ClaimSettings {
    /// The grids, coarsest first (the last is the finest, to which the error bar belongs).
    pub cells: Vec<usize>,
    /// Solver of every run.
    pub solver: SolverSettings,
    /// Transport of every run, with its limiter (ignored for upwind and on the material grid).
    pub transport: (TransportKind, Limiter),
    /// Grid of every run.
    pub grid: GridKind,
    /// Runs at once.
    pub jobs: usize,
}

impl ClaimSettings {
    /// "upwind" or "muscl/van-leer", as the table's sections name the transport; "material
    /// grid" on the material grid.
    pub fn transport_label(&self) -> String {
        match self.grid {
            GridKind::Material => "material grid".into(),
            GridKind::Fixed => self.transport.0.with_limiter(self.transport.1).label(),
        }
    }
}

/// The rule a claim's quantity is judged by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    /// The quantity is below this.
    Below(f64),
    /// The quantity is above this.
    Above(f64),
    /// The quantity is within `tol` of `target`.
    Near {
        /// The paper's value.
        target: f64,
        /// The accepted absolute distance.
        tol: f64,
    },
    /// A count or a yes/no outcome (no error bar): the finest grid's value equals this.
    Exactly(f64),
}

/// What a rule says of an interval [lo, hi] of the quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Judgement {
    /// The rule holds on the whole interval.
    Holds,
    /// The rule fails on the whole interval.
    Fails,
    /// The interval straddles the rule's threshold: the grids cannot decide.
    Undecided,
}

impl Rule {
    /// Judges the interval [lo, hi] (lo = hi for a point value).
    pub fn judge(self, lo: f64, hi: f64) -> Judgement {
        if !(lo.is_finite() && hi.is_finite()) {
            return Judgement::Undecided;
        }
        let (all, none) = match self {
            Rule::Below(t) => (hi < t, lo >= t),
            Rule::Above(t) => (lo > t, hi <= t),
            Rule::Near { target, tol } => (
                lo >= target - tol && hi <= target + tol,
                hi < target - tol || lo > target + tol,
            ),
            Rule::Exactly(v) => (lo == v && hi == v, lo != v || hi != v),
        };
        match (all, none) {
            (true, _) => Judgement::Holds,
            (_, true) => Judgement::Fails,
            _ => Judgement::Undecided,
        }
    }
}

pub use crate::convergence::bar::{bar, Bar};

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
    /// The extrapolated value and its bar (None for a count or a yes/no outcome).
    pub bar: Option<Bar>,
    /// The rule the verdict applies.
    pub rule: Rule,
    /// Verdict: the rule applied to the bar (to the finest value for a count).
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
        transport: settings.transport,
        grid: settings.grid,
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

/// What a verdict says when the rule holds, fails, or cannot be decided.
struct Words {
    holds: &'static str,
    fails: &'static str,
}

const REPRODUCED: Words = Words {
    holds: "reproduced",
    fails: "not reproduced",
};

const UNDECIDED: &str = "undecided (the bar straddles the rule's threshold)";

/// A claim from its quantity on every grid: the values, the bar and the verdict on the bar.
fn judged(
    id: &'static str,
    paper: &'static str,
    quantity: &'static str,
    values: &[(usize, f64)],
    rule: Rule,
    words: Words,
    note: String,
) -> Claim {
    let formatted = values.iter().map(|&(n, v)| (n, sig4(v))).collect();
    let (bar, judgement) = match rule {
        Rule::Exactly(_) => {
            let finest = values.last().map_or(f64::NAN, |v| v.1);
            (None, rule.judge(finest, finest))
        }
        _ => match bar(values) {
            Some(b) => {
                let j = rule.judge(b.centre - b.half_width, b.centre + b.half_width);
                (Some(b), j)
            }
            None => (None, Judgement::Undecided),
        },
    };
    Claim {
        id,
        paper,
        quantity,
        values: formatted,
        bar,
        rule,
        verdict: match judgement {
            Judgement::Holds => words.holds.into(),
            Judgement::Fails => words.fails.into(),
            Judgement::Undecided => UNDECIDED.into(),
        },
        note,
    }
}

/// Largest relative spread (max - min)/mean of T_d / c(U) across U at each phi0 in `keep`.
fn collapse_spread(delays: &[crate::figures::fig3::DelayPoint], keep: impl Fn(f64) -> bool) -> f64 {
    let mut worst: f64 = 0.0;
    for p in delays.iter().map(|d| d.phi0).filter(|&p| keep(p)) {
        let v: Vec<f64> = delays
            .iter()
            .filter(|d| d.phi0 == p)
            .map(|d| d.t_d / d.c_u)
            .collect();
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(0.0, f64::max);
        worst = worst.max((hi - lo) / (0.5 * (hi + lo)));
    }
    worst
}

/// Measures every claim on every grid of `settings`.
pub fn compute_claims(settings: &ClaimSettings) -> Result<Vec<Claim>, FigureError> {
    let mut per_grid = Vec::new();
    for &n in &settings.cells {
        per_grid.push((n, measure_grid(settings, n)?));
    }
    let finest = &per_grid.last().expect("at least one grid").1;
    let column = |f: &dyn Fn(&Measured) -> f64| -> Vec<(usize, f64)> {
        per_grid.iter().map(|(n, m)| (*n, f(m))).collect()
    };
    let mut claims = Vec::new();

    let regimes = |m: &Measured| {
        let r = &m.default;
        (r.trajectory.delay_time.is_some() as u8
            + r.linear.is_some() as u8
            + r.compaction.is_some() as u8) as f64
    };
    claims.push(judged(
        "three-regimes",
        "\"We observe three regimes: an initial delay, a linear 'collapse', and an exponential compaction\" (Sec. Time-Evolution, Fig. 1)",
        "regimes detected in the default case (phi0 = 0.25, U = 30, t = 8 t_s): delay + linear + compaction",
        &column(&regimes),
        Rule::Exactly(3.0),
        REPRODUCED,
        "Delay: T_d found; linear: a stretch of constant speed within 5%; compaction: a fit of h - h_inf after it (see the compaction row for its law).".into(),
    ));

    let lin_speed = |m: &Measured| {
        m.default
            .linear
            .map_or(f64::NAN, |l| l.speed / m.default.derived.V_g)
    };
    claims.push(judged(
        "linear-speed",
        "\"In linear regime, the interface settles at a constant velocity (1 - phi0/phi_m)^-1 V_g\" (Fig. 1 slope, scaled coordinate)",
        "fitted interface speed / V_g in real height (default case); the scaled slope is then (1 - phi0/phi_m)^-1 V_g",
        &column(&lin_speed),
        Rule::Near { target: 1.0, tol: 0.02 },
        REPRODUCED,
        "Rule: within 2% of 1. In real height the interface falls at V_g; in the scaled coordinate of Fig. 1 that is the paper's slope.".into(),
    ));

    let lin_speed_u = |m: &Measured| {
        let f = |r: &RunRecord| r.linear.map_or(f64::NAN, |l| l.speed / r.derived.V_g);
        (f(&m.weak) - f(&m.strong)).abs()
    };
    claims.push(judged(
        "linear-speed-independent-of-U",
        "the linear speed is \"determined by the porous structure of the gel medium rather than its resistance to deformations\" (Sec. Time-Evolution)",
        "abs(speed/V_g at U = 10 - speed/V_g at U = 50), phi0 = 0.25",
        &column(&lin_speed_u),
        Rule::Below(0.02),
        REPRODUCED,
        "Rule: below 0.02.".into(),
    ));

    let lin_end = |m: &Measured| m.default.linear.map_or(f64::NAN, |l| l.end);
    claims.push(judged(
        "end-of-linear-collapse",
        "\"The transition from linear collapse to exponential settling occurs around t = 2.1 t_s\" for phi0 = 0.25, U = 30",
        "end of the linear stretch [t_s] (speed leaves 5% of its median)",
        &column(&lin_end),
        Rule::Near { target: 2.1, tol: 0.05 * 2.1 },
        REPRODUCED,
        "Rule: within 5% of 2.1 t_s. Holds only with time in t_s = H/v_s, v_s the Stokes speed (docs/model.md); in H/v_g (v_g = k0^2 v_s) it would be 18x later.".into(),
    ));

    let (_, bulk) = debris(&finest.default);
    claims.push(judged(
        "debris-peak",
        "\"a small (physical) peak at the upper end of this flat range, which represents the accumulation of debris\" (Fig. 2a)",
        "largest phi/phi0 within 5 zeta below the interface at t = 1 t_s",
        &column(&|m: &Measured| debris(&m.default).0),
        Rule::Above(1.02f64.max(bulk + 0.02)),
        REPRODUCED,
        format!("Rule: peak above 1.02 and above the bulk + 0.02 (bulk phi/phi0 at mid-height = {} on the finest grid).", sig4(bulk)),
    ));

    let bottom = |m: &Measured| snapshot_at(&m.default, 0.1).phi[0] / m.default.model.phi0;
    claims.push(judged(
        "bottom-compacts-at-once",
        "\"at the bottom of the sample ... the gel begins to compact immediately\" (Fig. 2a, Sec. Layering)",
        "phi/phi0 in the bottom cell at t = 0.1 t_s",
        &column(&bottom),
        Rule::Above(1.05),
        REPRODUCED,
        match settings.grid {
            GridKind::Fixed => "Rule: above 1.05. The bottom cell's value depends on dz (it resolves the bed's sharp profile).".into(),
            GridKind::Material => "Rule: above 1.05. The bottom cell of the profile resampled to N uniform cells; the material cells there are about 3/N H thick, so it converges as the fixed grid's does.".into(),
        },
    ));

    let td = |m: &Measured| m.default.trajectory.delay_time.unwrap_or(f64::NAN);
    let td_theory = finest.default.derived.T_d_theory;
    let td_claim = judged(
        "delay-time-default",
        "T_d = a0 (1 - phi0/phi_m) tau_d with a0 ~ 5/2 (eq. theory_delayt); for phi0 = 0.25, U = 30 that is 0.1420 t_s",
        "T_d [t_s], first time the top cell falls to phi0/2 (root of the solver)",
        &column(&td),
        Rule::Near { target: td_theory, tol: 0.1 * td_theory },
        Words { holds: "reproduced", fails: "reproduced with a different constant" },
        String::new(),
    );
    let td_ratio = td_claim.bar.as_ref().map_or(td(finest), |b| b.centre) / td_theory;
    claims.push(Claim {
        note: format!(
            "Rule: within 10% of the law. T_d / (a0 (1 - phi0/phi_m) tau_d) = {} (extrapolated). {} With the docs/model.md convention (h < H as soon as the top cell drops below phi0/2) the delay is a fraction of the paper's; the paper does not say how its interface was located, which is the likeliest reason (its own text calls a0 'a fit parameter likely resulting from the way in which we define the gel interface').",
            sig4(td_ratio),
            match settings.grid {
                GridKind::Fixed => "T_d converges at first order in dz (the top cell's thickness).",
                GridKind::Material => "T_d converges at second order (the top material cell is about 0.09 N^-2 H thick): at N = 250 it is the fixed grids' extrapolated value.",
            }
        ),
        ..td_claim
    });

    let fit = fit_a0(&finest.delays);
    let ratios: Vec<f64> = finest.delays.iter().map(|p| p.t_d / p.law).collect();
    let (lo, hi) = (
        ratios.iter().cloned().fold(f64::INFINITY, f64::min),
        ratios.iter().cloned().fold(0.0, f64::max),
    );
    let scatter = judged(
        "delay-law-scatter",
        "(same claim) the law holds across phi0 and U",
        "relative scatter (std/mean) of T_d / ((1 - phi0/phi_m) tau_d) over the 55 cases",
        &column(&|m: &Measured| {
            let f = fit_a0(&m.delays);
            f.scatter / f.a0
        }),
        Rule::Below(0.15),
        REPRODUCED,
        "Rule: below 0.15.".into(),
    );
    let mut constant = judged(
        "delay-law-constant",
        "\"a0 ~ 5/2 is a fit parameter ... This result matches our numerical data extremely well across the range of U and phi0\" (Fig. 3)",
        "best-fit a0 = mean of T_d / ((1 - phi0/phi_m) tau_d) over phi0 = 0.05..0.55 (11) x U = 5, 10, 20, 30, 50",
        &column(&|m: &Measured| fit_a0(&m.delays).a0),
        Rule::Near { target: 2.5, tol: 0.25 },
        Words { holds: "reproduced", fails: "reproduced with a different constant" },
        format!(
            "Rule: within 0.25 of 2.5, unless the scatter row fails (then the law's shape does not hold: not reproduced). Finest grid: a0 = {} +- {} (scatter; standard error {}), the ratio running from {} to {} with phi0: T_d grows faster with phi0 than (1 - phi0/phi_m) tau_d.",
            sig4(fit.a0), sig4(fit.scatter), sig4(fit.standard_error), sig4(lo), sig4(hi)
        ),
    );
    if scatter.verdict != REPRODUCED.holds {
        constant.verdict = scatter.verdict.clone();
    }
    claims.push(constant);
    claims.push(scatter);

    claims.push(judged(
        "c(U)-collapse",
        "\"The delay time is scaled by c(U) = sqrt(U(1 - e^-U)) to ensure data collapse\" (Fig. 3)",
        "largest relative spread of T_d / c(U) across U = 5..50 at fixed phi0, phi0 <= 0.3",
        &column(&|m: &Measured| collapse_spread(&m.delays, |p| p <= 0.3 + 1e-9)),
        Rule::Below(0.1),
        REPRODUCED,
        format!(
            "Rule: below 0.1. At phi0 = 0.55 the spread is {} on the finest grid: the collapse degrades at high phi0.",
            sig4(collapse_spread(&finest.delays, |p| (p - 0.55).abs() < 1e-9))
        ),
    ));

    let law = |m: &Measured| match m.default.compaction {
        Some(c) if c.best == "exponential" => 1.0,
        Some(_) => 0.0,
        None => f64::NAN,
    };
    claims.push(judged(
        "exponential-compaction",
        "\"The interface subsequently slows down exponentially as the sample compacts and h approaches its asymptotic limit h_inf\" (Sec. Settling and Rupture)",
        "1 if an exponential fits h - h_inf after the linear collapse (to t = 8 t_s) better than a power law, else 0",
        &column(&law),
        Rule::Exactly(1.0),
        REPRODUCED,
        match finest.default.compaction {
            Some(c) => format!(
                "Finest grid, fit over [{}, {}] t_s: exponential tau = {} t_s (rms log residual {}), power law exponent p = {} (rms {}). With h_inf = H phi0/phi_m as the asymptote the approach is closer to algebraic: the permeability vanishes like (1 - phi/phi_m)^3 as the bed packs.",
                sig4(c.start), sig4(c.end), sig4(c.exponential.rate), sig4(c.exponential.rms_log_residual), sig4(c.power.rate), sig4(c.power.rms_log_residual)
            ),
            None => "no compaction stage found".into(),
        },
    ));

    let compaction_u = |m: &Measured| {
        let h = |r: &RunRecord| h_at(&r.trajectory.interface, 6.0);
        (h(&m.weak) - h(&m.strong)).abs()
    };
    claims.push(judged(
        "compaction-independent-of-U",
        "in the compaction regime \"sedimentation speed is predominantly governed by colloid-solvent hydrodynamic drag, with minimal deviations observed among systems with different potential strengths U\"",
        "abs(h(t = 6 t_s; U = 10) - h(t = 6 t_s; U = 50)) / H at phi0 = 0.25",
        &column(&compaction_u),
        Rule::Below(0.01),
        REPRODUCED,
        "Rule: below 0.01 H.".into(),
    ));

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
    claims.push(judged(
        "delay-hard-to-see-at-low-phi0",
        "\"The former [the delay] is hard to distinguish for low phi0\"",
        "T_d as a fraction of the linear-collapse time (H - h_inf)/V_g at phi0 = 0.05, U = 30",
        &column(&low_phi_delay),
        Rule::Below(0.02),
        REPRODUCED,
        "Rule: below 2% of the collapse time.".into(),
    ));
    Ok(claims)
}

#[cfg(test)]
mod tests {
    use super::{bar, sig4, Judgement, Rule};

    #[test]
    fn a_rule_decides_only_when_the_whole_bar_is_on_one_side() {
        assert_eq!(Rule::Below(0.1).judge(0.05, 0.09), Judgement::Holds);
        assert_eq!(Rule::Below(0.1).judge(0.1, 0.2), Judgement::Fails);
        assert_eq!(Rule::Below(0.1).judge(0.09, 0.11), Judgement::Undecided);
        let near = Rule::Near {
            target: 2.1,
            tol: 0.105,
        };
        assert_eq!(near.judge(2.0, 2.05), Judgement::Holds);
        assert_eq!(near.judge(1.9, 1.98), Judgement::Fails);
        assert_eq!(near.judge(1.99, 2.01), Judgement::Undecided);
        assert_eq!(Rule::Above(1.0).judge(f64::NAN, 2.0), Judgement::Undecided);
    }

    #[test]
    fn the_bar_of_a_first_order_sequence_covers_its_limit() {
        // 0.04357 + 0.7 dz: first order, as T_d converges.
        let v: Vec<(usize, f64)> = [250, 500, 1000, 2000]
            .iter()
            .map(|&n| (n, 0.04357 + 0.7 / n as f64))
            .collect();
        let b = bar(&v).unwrap();
        assert!((b.centre - 0.04357).abs() < 1e-12, "{}", b.centre);
        assert!(
            b.half_width > 0.0 && b.half_width < 0.7 / 2000.0 * 1.26,
            "{}",
            b.half_width
        );
        assert_eq!(b.estimate.order.map(|p| (p - 1.0).abs() < 1e-9), Some(true));
    }

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(2.02651), "2.027");
        assert_eq!(sig4(0.044929), "0.04493");
        assert_eq!(sig4(1234.5), "1234");
        assert_eq!(sig4(1.0), "1.000");
    }
}
