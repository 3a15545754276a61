//! Where and when SUNDIALS' solutions go negative: runs the default case
//! (phi0 = 0.25, U = 30) with CVODE and IDA to `t_end` and prints, per decade of t, the most
//! negative accepted phi, its cell and the interface cell.
//!
//! `negativity [t_end] [cells] [rtol] [atol] [cvode|ida|both]`; NEGATIVITY_OLD=1 runs CVODE
//! without its positivity settings (`CvodeSolver::positivity`), NEGATIVITY_TRACE=k prints
//! cells k-1..k+2 after every step while cell k is near empty.
use gelcollapse::discretisation::Column;
use gelcollapse::integrators::{CvodeSolver, IdaSolver, Integrator, Observer, OutputPlan};
use gelcollapse::physics::{Model, Params};

#[derive(Default)]
struct Worst {
    // (t, phi_min, cell, cells < 0, first cell of the supernatant (phi < phi0/2 from top))
    rows: Vec<(f64, f64, usize, usize, usize)>,
    overall: (f64, f64, usize),
    profile: Vec<f64>,
    phi0: f64,
    steps: u64,
}

impl Observer for Worst {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.steps += 1;
        if let Ok(c) = std::env::var("NEGATIVITY_TRACE") {
            let c: usize = c.parse().unwrap();
            if phi[c] < 0.2 && phi[c] != 0.0 && phi[c].abs() > 1e-13 {
                println!(
                    "trace t {t:.6} {:11.3e} {:11.3e} {:11.3e} {:11.3e}",
                    phi[c - 1],
                    phi[c],
                    phi[c + 1],
                    phi[c + 2]
                );
            }
        }
        let (cell, &p) = phi
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .unwrap();
        let neg = phi.iter().filter(|&&x| x < 0.0).count();
        let front = phi.iter().rposition(|&x| x > 0.5 * self.phi0).unwrap_or(0);
        if p < self.overall.1 {
            self.overall = (t, p, cell);
            self.profile = phi.to_vec();
        }
        let bucket = if t <= 0.0 {
            -9
        } else {
            (t.log10() * 2.0).floor() as i64
        };
        match self.rows.last_mut() {
            Some(r)
                if (if r.0 <= 0.0 {
                    -9
                } else {
                    (r.0.log10() * 2.0).floor() as i64
                }) == bucket =>
            {
                if p < r.1 {
                    *r = (t, p, cell, neg, front);
                }
            }
            _ => self.rows.push((t, p, cell, neg, front)),
        }
    }
    fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
    fn on_delay(&mut self, _t: f64) {}
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let t_end: f64 = args.get(1).map_or(200.0, |s| s.parse().unwrap());
    let cells: usize = args.get(2).map_or(1000, |s| s.parse().unwrap());
    let rtol: f64 = args.get(3).map_or(1e-8, |s| s.parse().unwrap());
    let atol: f64 = args.get(4).map_or(1e-10, |s| s.parse().unwrap());
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let plan = OutputPlan::uniform(t_end, 5);
    let which = args.get(5).map_or("both", |s| s.as_str());
    let mut solvers: Vec<Box<dyn Integrator>> = Vec::new();
    if which != "ida" {
        let mut cv = CvodeSolver::new(rtol, atol);
        // NEGATIVITY_OLD=1: SUNDIALS' Newton coefficient and the scalar atol, as they were before.
        cv.positivity = std::env::var_os("NEGATIVITY_OLD").is_none();
        solvers.push(Box::new(cv));
    }
    if which != "cvode" {
        solvers.push(Box::new(IdaSolver::new(rtol, atol)));
    }
    for mut solver in solvers {
        let mut column = Column::new(model, cells);
        let mut phi = column.initial_state();
        let mut w = Worst {
            phi0: model.phi0,
            ..Default::default()
        };
        let stats = solver.integrate(&mut column, &mut phi, &plan, &mut w);
        let mass = (column.mean_phi(&phi) - model.phi0).abs() / model.phi0;
        println!(
            "{}: wall {:.3} ok {} steps {} phi_min {:.3e} at t {:.4} cell {}  mass err {:.2e}",
            solver.name(),
            stats.as_ref().map_or(f64::NAN, |s| s.wall_s),
            stats.is_ok(),
            w.steps,
            w.overall.1,
            w.overall.0,
            w.overall.2,
            mass
        );
        let c = w.overall.2;
        let lo = c.saturating_sub(12);
        let hi = (c + 12).min(cells - 1);
        println!("  profile at the worst: cells {lo}..={hi}:");
        for k in lo..=hi {
            println!("    {k:4} {:12.4e}", w.profile[k]);
        }
        for (t, p, c, n, f) in &w.rows {
            println!("  t {t:10.4e} phi_min {p:10.3e} cell {c:4} (#neg {n:4}) front cell {f}");
        }
    }
}
