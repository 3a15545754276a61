//! Steps per second of the explicit solver on the default case (N = 1000 and 4000): the median
//! of several interleaved repetitions, with min and max. Run with `cargo bench --bench explicit_steps`.

use gelcollapse::discretisation::Column;
use gelcollapse::integrators::{
    observer::NullObserver, ExplicitEuler, Integrator, OutputPlan, StepRule,
};
use gelcollapse::physics::{Model, Params};
use std::time::Instant;

fn steps_per_second(cells: usize, t_end: f64) -> f64 {
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let mut column = Column::new(model, cells);
    let mut phi = column.initial_state();
    let plan = OutputPlan::new(vec![], t_end);
    let start = Instant::now();
    let stats = ExplicitEuler::new(StepRule::Cfl(0.5))
        .integrate(&mut column, &mut phi, &plan, &mut NullObserver)
        .expect("default case runs");
    stats.steps as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let reps = 7;
    let cases = [(1000usize, 1.0), (4000, 0.25)];
    let mut samples = vec![Vec::new(); cases.len()];
    for _ in 0..reps {
        for (i, &(n, t)) in cases.iter().enumerate() {
            samples[i].push(steps_per_second(n, t));
        }
    }
    println!("explicit solver, default case, CFL 0.5, {reps} interleaved repetitions");
    for (i, &(n, _)) in cases.iter().enumerate() {
        let s = &mut samples[i];
        s.sort_by(f64::total_cmp);
        println!(
            "N = {n:5}: median {:8.0} steps/s (min {:.0}, max {:.0}), {:.1} ns per cell-step",
            s[reps / 2],
            s[0],
            s[reps - 1],
            1e9 / (s[reps / 2] * n as f64)
        );
    }
}
