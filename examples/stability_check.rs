//! The eigenvalue check of docs/explicit-stability.md: an IDA run of the default case (rtol
//! 1e-8) to the last of the given times, and at each of them the dense Jacobian d(rate)/d(phi)
//! of the reduced ODE (central differences of `Column::rate`), its eigenvalues (nalgebra's
//! Schur form), the exact forward-Euler step limit `min over lambda of -2 Re(lambda)/|lambda|^2`
//! against the cheap frozen-coefficient step 1/max(R, max|v|/dz) (eq. (B)) and the rule's step
//! at cfl = 1, 1/max(min(R, 1/(S L_K)), max|v|/dz) (eq. (K), `StepBound`); also the analytic
//! J-vector product of `Linearisation` against the dense Jacobian (relative max difference).
//!
//! `cargo run --release --example stability_check -- CELLS T1,T2,...`
use gelcollapse::discretisation::stability::{
    krylov_limit, max_rate, KrylovWork, Linearisation, StepBound,
};
use gelcollapse::discretisation::Column;
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig};
use nalgebra::DMatrix;

#[path = "../tests/common/states.rs"]
mod states;

/// The dense Jacobian of the reduced ODE at `phi` by central differences (one-sided at 0).
pub fn jacobian(column: &mut Column, phi: &[f64]) -> DMatrix<f64> {
    let phi_m = column.model.phi_m;
    let cells: Vec<usize> = (0..phi.len()).collect();
    states::rate_jacobian(column, phi, &cells, |p| {
        let room = (phi_m - p).min(p);
        if room > 1e-10 {
            1e-6 * room
        } else {
            1e-10
        }
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = args.get(1).map_or(1000, |s| s.parse().unwrap());
    let times: Vec<f64> = args
        .get(2)
        .map_or("1,10,100,300,1000", |s| s.as_str())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let mut config = RunConfig {
        params: Params {
            cells,
            ..Params::default()
        },
        t_end: *times.last().unwrap(),
        times: times.clone(),
        ..RunConfig::default()
    };
    config.solver.kind = if std::env::var("CHECK_EXPLICIT").is_ok() {
        SolverKind::Explicit
    } else {
        SolverKind::Ida
    };
    config.solver.rtol = 1e-8;
    config.solver.atol = 1e-12;
    let r = run(&config);
    if let Some(f) = &r.failure {
        eprintln!("run failed: {f}");
    }
    let verbose = args.get(3).is_some();
    let mut column = Column::new(r.model, cells);
    println!("| t [t_s] | limiting eigenvalue | true limit [t_s] | cheap step (B) | ratio | rule step (K) | ratio | Krylov/true | J u check |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for s in &r.trajectory.snapshots {
        if s.t == 0.0 {
            continue;
        }
        let phi: Vec<f64> = s
            .phi
            .iter()
            .map(|&p| if p < 1e-12 { 0.0 } else { p })
            .collect();
        let full = jacobian(&mut column, &phi);
        // Empty cells stay empty (their rows hold only the diagonal): the block of the
        // occupied cells carries every eigenvalue the explicit solver meets.
        let occ: Vec<usize> = (0..cells).filter(|&k| phi[k] > 0.0).collect();
        let jac = DMatrix::from_fn(occ.len(), occ.len(), |i, j| full[(occ[i], occ[j])]);
        let eig = jac.complex_eigenvalues();
        let mut worst = (0.0, 0.0);
        let (mut limit, mut max_re, mut max_im, mut rho) =
            (f64::INFINITY, f64::MIN, 0.0f64, 0.0f64);
        for l in eig.iter() {
            let m2 = l.re * l.re + l.im * l.im;
            rho = rho.max(m2.sqrt());
            max_re = max_re.max(l.re);
            max_im = max_im.max(l.im.abs());
            if l.re < 0.0 && -2.0 * l.re / m2 < limit {
                limit = -2.0 * l.re / m2;
                worst = (l.re, l.im);
            }
        }
        let mut rate = vec![0.0; cells];
        column.rate(&phi, &mut rate).unwrap();
        let (exact, _) = max_rate(
            &column.model,
            &column.grid,
            &phi,
            column.last_velocity(),
            true,
        );
        let (cheap, cell) = max_rate(
            &column.model,
            &column.grid,
            &phi,
            column.last_velocity(),
            false,
        );
        let bound_dt = 1.0 / cheap;
        {
            // The analytic product of `Linearisation` against the dense difference Jacobian,
            // its Krylov limit, and the step rule's rate at cfl = 1.
            let v = column.last_velocity().to_vec();
            let mut lin = Linearisation::new(cells);
            lin.assemble(&column.model, &column.grid, &phi, &v);
            let u: Vec<f64> = (0..cells)
                .map(|k| {
                    if phi[k] > 0.0 {
                        ((k as f64) * 0.37).sin()
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut ju = vec![0.0; cells];
            lin.apply(&u, &mut ju);
            let uo = nalgebra::DVector::from_fn(occ.len(), |i, _| u[occ[i]]);
            let dense = &jac * &uo;
            let err = (0..occ.len())
                .map(|i| (dense[i] - ju[occ[i]]).abs())
                .fold(0.0, f64::max);
            let scale = dense.amax();
            let (kl, kval) = krylov_limit(&mut lin, &phi, &mut KrylovWork::new(cells));
            let speed = column.max_carrying_speed(&phi);
            let mut sb = StepBound::new(cells);
            let rule = sb
                .rate(
                    &column.model,
                    &column.grid,
                    &phi,
                    &v,
                    column.last_couplings(),
                    speed,
                )
                .max(speed / column.grid.dz);
            let cheap_step = 1.0 / cheap.max(speed / column.grid.dz);
            println!(
                "| {} | {:.3e} {:+.3e}i | {:.3e} | {:.3e} | {:.2} | {:.3e} | {:.3} | {:.4} | {:.1e} |",
                s.t,
                worst.0,
                worst.1.abs(),
                limit,
                cheap_step,
                limit / cheap_step,
                1.0 / rule,
                limit * rule,
                kl / limit,
                err / scale
            );
            let _ = (kval, exact, bound_dt, max_re, max_im, rho);
        }
        if verbose {
            dump(&column, &phi, cell);
            for theta in [0.1f64, 0.3, 0.6, 1.0, 2.0, std::f64::consts::PI] {
                let kk = occ
                    .iter()
                    .position(|&c| c == cell.saturating_sub(10))
                    .unwrap_or(0);
                let (mut re, mut im) = (0.0, 0.0);
                for j in 0..occ.len() {
                    let ph = theta * (j as f64 - kk as f64);
                    re += jac[(kk, j)] * ph.cos();
                    im += jac[(kk, j)] * ph.sin();
                }
                let sym = gelcollapse::discretisation::stability::cell_symbol(
                    &column.model,
                    &column.grid,
                    &phi,
                    column.last_velocity(),
                    occ[kk],
                )
                .unwrap();
                let x = (theta / 2.0).sin().powi(2);
                let w = 1.0 / (1.0 + 4.0 * sym.c * x);
                println!("      theta {theta}: J e^(i theta k) / e^(i theta k) at cell {} = {:.4e} {:+.4e}i; symbol {:.4e} {:+.4e}i", occ[kk], re, im, -2.0 * x * (sym.a + 2.0 * sym.beta * w), theta.sin() * (sym.a - sym.g * w));
            }
            let vec = eigenvector(&jac, worst);
            let mut idx: Vec<usize> = (0..vec.len()).collect();
            idx.sort_by(|&a, &b| vec[b].norm().total_cmp(&vec[a].norm()));
            for &i in idx.iter().take(8) {
                println!(
                    "      mode cell {} |x| {:.3} phase {:.2} phi {:.5}",
                    occ[i],
                    vec[i].norm(),
                    vec[i].arg(),
                    phi[occ[i]]
                );
            }
            println!("    limiting eigenvalue {:.4e} {:+.4e}i", worst.0, worst.1);
        }
    }
}

/// Per-cell terms of the bound around `cell` (debugging aid).
#[allow(dead_code)]
pub fn dump(column: &Column, phi: &[f64], cell: usize) {
    let v = column.last_velocity();
    let m = &column.model;
    for k in cell.saturating_sub(8)..(cell + 3).min(phi.len()) {
        if let Some(sym) =
            gelcollapse::discretisation::stability::cell_symbol(m, &column.grid, phi, v, k)
        {
            println!("      k {k} phi {:.6} a {:.3e} beta {:.3e} g {:.3e} c {:.3e} rate {:.3e} phi(0) {:.3e} phi(1) {:.3e}", phi[k], sym.a, sym.beta, sym.g, sym.c, sym.rate(), sym.phi(0.0), sym.phi(1.0));
        }
    }
}

/// The eigenvector of `jac` for the eigenvalue `lambda` by inverse iteration (max norm 1).
pub fn eigenvector(jac: &DMatrix<f64>, lambda: (f64, f64)) -> Vec<nalgebra::Complex<f64>> {
    use nalgebra::Complex;
    let n = jac.nrows();
    let shift = Complex::new(lambda.0, lambda.1 * (1.0 + 1e-9));
    let a = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(jac[(i, j)], 0.0)
            - if i == j {
                shift
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let lu = a.lu();
    let mut x = nalgebra::DVector::from_element(n, Complex::new(1.0, 0.0));
    for _ in 0..4 {
        x = lu.solve(&x).unwrap();
        let m = x.iter().map(|c| c.norm()).fold(0.0, f64::max);
        let top = *x
            .iter()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap();
        x /= top / Complex::new(top.norm(), 0.0) * m;
    }
    x.iter().copied().collect()
}
