//! Criterion micro-benchmarks of the hot path at N = 1e3, 1e4, 1e5 cells: the tridiagonal
//! velocity solve, IDA's DAE residual, the analytic band Jacobian assembly and one explicit
//! (forward Euler, CFL) step. Each reports its throughput in cells per second, so that the cost
//! per cell (the linear-scaling check) is 1 / throughput; `bench/run.sh` turns criterion's
//! estimates into ns per cell in `bench/results.md`.
//!
//! The state is a mid-collapse profile that scales with N: a dense bed at the bottom, the gel
//! at phi0, a front, and colloid-free liquid (empty cells) on top, so every branch of the
//! closures (empty cells, the upwind switch) is exercised.
//!
//! Run with `cargo bench --bench kernels` (add `-- --quick` for a fast pass).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gelcollapse::discretisation::jacobian::{DaeLayout, BANDWIDTHS};
use gelcollapse::discretisation::{Column, VelocitySolver};
use gelcollapse::integrators::explicit::advance;
use gelcollapse::integrators::ida::ColumnDae;
use gelcollapse::physics::{Model, Params};
use gelcollapse::sundials::{BandMut, DaeSystem};
use std::hint::black_box;
use std::time::Duration;

const SIZES: [usize; 3] = [1_000, 10_000, 100_000];

#[path = "../tests/common/states.rs"]
mod states;
use states::mid_collapse_cells;

/// The case and its state on `cells` cells: model, cell values, face velocities.
fn case(cells: usize) -> (Model, Vec<f64>, Vec<f64>) {
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let phi = mid_collapse_cells(cells);
    let mut column = Column::new(model, cells);
    let v = column.velocity(&phi).expect("admissible").to_vec();
    (model, phi, v)
}

/// The interleaved DAE unknowns and a consistent y' (d(phi)/dt in the phi slots).
fn dae_state(model: Model, phi: &[f64], v: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let cells = phi.len();
    let layout = DaeLayout::new(cells);
    let mut y = vec![0.0; layout.len()];
    layout.scatter(phi, v, &mut y);
    let mut rate = vec![0.0; cells];
    Column::new(model, cells)
        .rate(phi, &mut rate)
        .expect("admissible");
    let mut yp = vec![0.0; layout.len()];
    layout.scatter(&rate, &vec![0.0; cells + 1], &mut yp);
    (y, yp)
}

/// The benchmark group `name` over [`SIZES`]: `kernel(n)` sets up the case on n cells and
/// returns the routine timed, with its throughput in cells.
fn over_sizes<R: FnMut()>(c: &mut Criterion, name: &str, mut kernel: impl FnMut(usize) -> R) {
    let mut g = c.benchmark_group(name);
    for &n in &SIZES {
        let mut routine = kernel(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(&mut routine)
        });
    }
    g.finish();
}

fn velocity_solve(c: &mut Criterion) {
    over_sizes(c, "velocity_solve", |n| {
        let (model, phi, _) = case(n);
        let grid = gelcollapse::discretisation::Grid::new(n);
        let mut solver = VelocitySolver::new(&grid);
        let mut v = vec![0.0; n + 1];
        move || {
            solver.solve(&model, &grid, black_box(&phi), &mut v);
            black_box(v[1]);
        }
    });
}

fn residual(c: &mut Criterion) {
    over_sizes(c, "residual", |n| {
        let (model, phi, v) = case(n);
        let (y, yp) = dae_state(model, &phi, &v);
        let mut r = vec![0.0; y.len()];
        let mut dae = ColumnDae::new(model, gelcollapse::discretisation::Grid::new(n));
        move || {
            dae.residual(0.0, black_box(&y), black_box(&yp), &mut r)
                .expect("admissible");
            black_box(r[0]);
        }
    });
}

fn jacobian(c: &mut Criterion) {
    over_sizes(c, "jacobian", |n| {
        let (model, phi, v) = case(n);
        let (y, yp) = dae_state(model, &phi, &v);
        let len = y.len();
        let (mu, ml) = BANDWIDTHS;
        // SUNDIALS' storage for a band LU: smu = mu + ml stored upper diagonals.
        let smu = mu + ml;
        let ldim = smu + ml + 1;
        let mut storage = vec![0.0; len * ldim];
        let mut dae = ColumnDae::new(model, gelcollapse::discretisation::Grid::new(n));
        move || {
            // As the trampoline does: zero the storage, then assemble.
            let mut band = BandMut::from_storage(&mut storage, len, mu, ml, smu, ldim);
            band.zero();
            dae.jacobian(0.0, 1e3, black_box(&y), black_box(&yp), &mut band)
                .expect("admissible");
            black_box(storage[smu]);
        }
    });
}

/// One forward Euler step as `ExplicitEuler` takes it: the CFL step size from the largest
/// carrying speed, the update pass (subnormal flush, admissibility and gap-limiter test), the
/// buffer swap, and the rate (velocity solve, fluxes with the carrying speed, upwind volume
/// balance) at the new state.
fn explicit_step(c: &mut Criterion) {
    over_sizes(c, "explicit_step", |n| {
        let (model, phi0, _) = case(n);
        let mut column = Column::new(model, n);
        let mut rate = vec![0.0; n];
        let mut speed = column
            .rate_and_carrying_speed(&phi0, &mut rate)
            .expect("admissible");
        let mut phi = phi0.clone();
        let mut next = vec![0.0; n];
        let cfl = 0.5;
        move || {
            let dt = cfl * column.grid.dz / speed;
            // A tiny step keeps the state (and so the work per step) the same throughout.
            let pass = advance(
                &phi,
                &rate,
                &mut next,
                1e-9 * dt,
                model.phi_m,
                Some((cfl, dt)),
            );
            assert!(!pass.inadmissible);
            std::mem::swap(&mut phi, &mut next);
            speed = column.rate_of_admissible(&phi, &mut rate);
            black_box(rate[0]);
        }
    });
}

criterion_group! {
    name = kernels;
    config = Criterion::default()
        .without_plots()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = velocity_solve, residual, jacobian, explicit_step
}
criterion_main!(kernels);
