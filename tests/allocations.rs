//! No heap allocation on the hot path: a counting global allocator shows that IDA's residual,
//! the analytic Jacobian assembly, the rhs (velocity solve + fluxes) and the explicit solver's
//! steps allocate nothing once their workspaces exist.
//!
//! The counter is per thread (the test harness runs tests on several threads), and counts every
//! `alloc`, `alloc_zeroed` and `realloc`.

use gelcollapse::discretisation::jacobian::{DaeLayout, BANDWIDTHS};
use gelcollapse::discretisation::{Column, Grid};
use gelcollapse::integrators::ida::ColumnDae;
use gelcollapse::integrators::observer::NullObserver;
use gelcollapse::integrators::{ExplicitEuler, Integrator, OutputPlan, StepRule};
use gelcollapse::physics::{Model, Params};
use gelcollapse::sundials::{BandMut, DaeSystem};
use std::alloc::{GlobalAlloc, Layout, System};

mod common;
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // try_with: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator; the counter is a const-initialised thread-local
// Cell, which never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread by `f`.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

const CELLS: usize = 400;

fn model() -> Model {
    Model::new(&Params {
        cells: CELLS,
        ..Params::default()
    })
}

/// A mid-collapse state: bed, gel, front, empty supernatant (every branch of the closures).
fn state() -> Vec<f64> {
    common::states::mid_collapse_cells(CELLS)
}

/// The DAE unknowns and a y' for `phi`.
fn dae_state(phi: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut column = Column::new(model(), CELLS);
    let mut rate = vec![0.0; CELLS];
    column.rate(phi, &mut rate).expect("admissible");
    let layout = DaeLayout::new(CELLS);
    let mut y = vec![0.0; layout.len()];
    layout.scatter(phi, column.last_velocity(), &mut y);
    let mut yp = vec![0.0; layout.len()];
    layout.scatter(&rate, &vec![0.0; CELLS + 1], &mut yp);
    (y, yp)
}

#[test]
fn the_counter_sees_allocations() {
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1.0f64; 8]))) >= 1);
}

#[test]
fn residual_does_not_allocate() {
    let (y, yp) = dae_state(&state());
    let mut r = vec![0.0; y.len()];
    let mut dae = ColumnDae::new(model(), Grid::new(CELLS));
    dae.residual(0.0, &y, &yp, &mut r).expect("admissible"); // warm-up
    let n = allocations_in(|| {
        for _ in 0..10 {
            dae.residual(0.0, &y, &yp, &mut r).expect("admissible");
        }
    });
    assert_eq!(n, 0, "the residual allocated {n} times in 10 evaluations");
    assert!(r.iter().all(|x| x.is_finite()));
}

#[test]
fn jacobian_assembly_does_not_allocate() {
    let (y, yp) = dae_state(&state());
    let (mu, ml) = BANDWIDTHS;
    let (smu, ldim) = (mu + ml, 2 * ml + mu + 1);
    let mut storage = vec![0.0; y.len() * ldim];
    let mut dae = ColumnDae::new(model(), Grid::new(CELLS));
    let n = allocations_in(|| {
        for _ in 0..10 {
            let mut band = BandMut::from_storage(&mut storage, y.len(), mu, ml, smu, ldim);
            band.zero();
            dae.jacobian(0.0, 1e3, &y, &yp, &mut band)
                .expect("admissible");
        }
    });
    assert_eq!(
        n, 0,
        "the Jacobian assembly allocated {n} times in 10 evaluations"
    );
    assert!(storage.iter().any(|&x| x != 0.0));
}

#[test]
fn rhs_does_not_allocate() {
    let phi = state();
    let mut column = Column::new(model(), CELLS);
    let mut rate = vec![0.0; CELLS];
    let n = allocations_in(|| {
        for _ in 0..10 {
            column.rate(&phi, &mut rate).expect("admissible");
        }
    });
    assert_eq!(n, 0, "the rhs allocated {n} times in 10 evaluations");
}

/// The explicit solver allocates its two work vectors once per integration, whatever the number
/// of steps: so a step allocates nothing.
#[test]
fn explicit_steps_do_not_allocate() {
    let run = |max_steps: u64| -> (u64, u64) {
        let mut column = Column::new(model(), CELLS);
        let mut phi = column.initial_state();
        let plan = OutputPlan::new(vec![], 1e3);
        let mut solver = ExplicitEuler::new(StepRule::Cfl(0.5));
        solver.max_steps = max_steps;
        let mut steps = 0;
        // The step budget ends the run with an error; the error's construction may allocate,
        // so count the whole integration in both runs alike.
        let n = allocations_in(|| {
            steps = match solver.integrate(&mut column, &mut phi, &plan, &mut NullObserver) {
                Ok(s) => s.steps,
                Err(f) => f.stats.steps,
            };
        });
        (n, steps)
    };
    let (few, s_few) = run(10);
    let (many, s_many) = run(1010);
    assert_eq!((s_few, s_many), (10, 1010));
    assert_eq!(
        few,
        many,
        "1000 more explicit steps allocated {} more times",
        many as i64 - few as i64
    );
}
