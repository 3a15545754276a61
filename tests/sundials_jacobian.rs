//! The analytic Jacobian of the interleaved DAE (discretisation/jacobian.rs) against finite
//! differences of its residual, and the conservative CVODE Jacobian's zero column sums.
use gelcollapse::discretisation::jacobian::{jacobian, BandSink, DaeLayout, BANDWIDTHS};
use gelcollapse::discretisation::{
    reconstructed_dae, Column, ConservativeBandDq, Grid, Limiter, Transport,
};
use gelcollapse::physics::{Model, Params};

use crate::common;
use common::states::{rough_state, rough_state_without_kinks};

/// The residual of (y, y') written into its third argument.
type ResidualInto<'a> = dyn FnMut(&[f64], &[f64], &mut [f64]) + 'a;

/// The residual as a function of (y, y').
type Residual<'a> = dyn FnMut(&[f64], &[f64]) -> Vec<f64> + 'a;

/// A dense matrix that receives band entries and remembers which were written.
struct Dense {
    n: usize,
    a: Vec<f64>,
    band: (usize, usize),
}

impl Dense {
    fn new(n: usize, band: (usize, usize)) -> Self {
        Self {
            n,
            a: vec![0.0; n * n],
            band,
        }
    }
    fn get(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }
}

impl BandSink for Dense {
    fn set(&mut self, i: usize, j: usize, value: f64) {
        let (mu, ml) = self.band;
        assert!(j <= i + mu && i <= j + ml, "({i}, {j}) outside the band");
        self.a[i * self.n + j] = value;
    }
}

#[test]
fn analytic_dae_jacobian_equals_finite_differences_of_the_residual() {
    let cells = 60;
    let model = Model::new(&Params::default());
    let grid = Grid::new(cells);
    let (phi, v) = rough_state(cells, &model);
    let (mut sp, mut sv) = (vec![0.0; cells], vec![0.0; cells + 1]);
    let mut scratch = reconstructed_dae::ResidualScratch::new(&grid);
    check_against_differences(
        &model,
        &phi,
        &v,
        BANDWIDTHS,
        &mut |y, cj, jac| jacobian(&model, &grid, y, cj, jac, &mut sp, &mut sv),
        &mut |y, yp, r| {
            reconstructed_dae::residual(&model, &grid, Transport::Upwind, y, yp, r, &mut scratch)
        },
    );
}

#[test]
fn reconstructed_dae_jacobian_equals_finite_differences_of_the_residual() {
    let cells = 60;
    let model = Model::new(&Params::default());
    let grid = Grid::new(cells);
    let (phi, mut v) = rough_state_without_kinks(cells, &model);
    // Some faces with v > 0 (as Newton iterates can have), so both upwind sides are checked.
    for i in [20usize, 21, 40] {
        v[i] = 0.05;
    }
    let transports = Limiter::ALL
        .into_iter()
        .map(Transport::Muscl)
        .chain([Transport::Weno5]);
    for transport in transports {
        let (mut sp, mut sv) = (vec![0.0; cells], vec![0.0; cells + 1]);
        let mut scratch = reconstructed_dae::ResidualScratch::new(&grid);
        eprintln!("transport {}", transport.label());
        check_against_differences(
            &model,
            &phi,
            &v,
            reconstructed_dae::bandwidths(transport),
            &mut |y, cj, jac| {
                reconstructed_dae::jacobian(&model, &grid, transport, y, cj, jac, &mut sp, &mut sv)
            },
            &mut |y, yp, r| {
                reconstructed_dae::residual(&model, &grid, transport, y, yp, r, &mut scratch)
            },
        );
    }
}

/// The Jacobian written by `jac_fn` against finite differences of `res_fn` at the state
/// (`phi`, `v`), velocities perturbed away from consistency, within 1e-6 of each row's largest
/// entry.
fn check_against_differences(
    model: &Model,
    phi: &[f64],
    v: &[f64],
    band: (usize, usize),
    jac_fn: &mut dyn FnMut(&[f64], f64, &mut Dense),
    res_fn: &mut ResidualInto,
) {
    let cells = phi.len();
    let layout = DaeLayout::new(cells);
    let n = layout.len();
    let mut y = vec![0.0; n];
    layout.scatter(phi, v, &mut y);
    // Perturb the velocities away from consistency so that every term of the Jacobian matters.
    for i in 1..cells {
        y[layout.v(i)] *= 1.0 + 0.01 * (i as f64).cos();
    }
    let yp: Vec<f64> = (0..n).map(|j| 0.1 * (j as f64).sin()).collect();
    let cj = 37.0;
    let mut jac = Dense::new(n, band);
    jac_fn(&y, cj, &mut jac);

    let mut res = |y: &[f64], yp: &[f64]| {
        let mut r = vec![0.0; n];
        res_fn(y, yp, &mut r);
        r
    };
    let r0 = res(&y, &yp);
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let is_phi = j % 2 == 0;
        // Columns of colloid-free cells: the coupling is only one-sidedly differentiable there
        // (docs/model.md, "Limits"), so they are differenced forwards; the sqrt(phi) in lambda gives
        // that difference an O(sqrt(h)) bias, removed by Richardson extrapolation.
        let empty = is_phi && y[j] == 0.0;
        // Velocity columns: the residual is linear in v on each side of the upwind switch at
        // v = 0, so a one-sided difference away from zero is exact up to round-off (a central one
        // would straddle the switch where v is tiny, next to the walls).
        let velocity = !is_phi;
        let column = |h: f64, res: &mut Residual| -> Vec<f64> {
            let (mut yf, mut ypf) = (y.clone(), yp.clone());
            yf[j] += h;
            if is_phi {
                ypf[j] += cj * h; // d/dy + cj d/dy' along the direction (e_j, cj e_j)
            }
            let rp = res(&yf, &ypf);
            if empty || velocity {
                rp.iter().zip(&r0).map(|(a, b)| (a - b) / h).collect()
            } else {
                let (mut yb, mut ypb) = (y.clone(), yp.clone());
                yb[j] -= h;
                if is_phi {
                    ypb[j] -= cj * h;
                }
                let rm = res(&yb, &ypb);
                rp.iter()
                    .zip(&rm)
                    .map(|(a, b)| (a - b) / (2.0 * h))
                    .collect()
            }
        };
        let fd: Vec<f64> = if empty {
            // D(h) = D + a sqrt(h) + b h + O(h^1.5): two Richardson steps in sqrt(h) (ratio 2)
            // remove a and b.
            let h = 1e-9;
            let d1 = column(h, &mut res);
            let d4 = column(4.0 * h, &mut res);
            let d16 = column(16.0 * h, &mut res);
            (0..n)
                .map(|i| {
                    let e1 = 2.0 * d1[i] - d4[i];
                    let e4 = 2.0 * d4[i] - d16[i];
                    (4.0 * e1 - e4) / 3.0
                })
                .collect()
        } else if velocity {
            let h = if y[j] < 0.0 { -1e-6 } else { 1e-6 };
            column(h, &mut res)
        } else {
            // Near phi_m the closures vary on the scale phi_m - phi: keep the step well inside it.
            let h = (1e-6 * y[j].abs().max(1e-3)).min(1e-4 * (model.phi_m - y[j]));
            column(h, &mut res)
        };
        for (i, &fd_ij) in fd.iter().enumerate() {
            let exact = jac.get(i, j);
            // Relative to the largest entry of the row (entries can vanish individually).
            let scale = (0..n).map(|c| jac.get(i, c).abs()).fold(0.0, f64::max);
            let err = (exact - fd_ij).abs() / scale;
            assert!(
                err < 1e-6,
                "row {i} col {j} (phi? {is_phi}, y = {}): analytic {exact} vs FD {fd_ij} (rel {err:.2e})",
                y[j]
            );
            worst = worst.max(err);
        }
    }
    eprintln!("largest relative difference analytic vs FD: {worst:.2e}");
}

#[test]
fn conservative_cvode_jacobian_has_zero_column_sums() {
    // Every column of df/dphi sums to zero (f is a flux divergence); the approximation keeps this
    // to round-off so that CVODE's Newton corrections conserve sum(phi).
    let cells = 80;
    let model = Model::new(&Params::default());
    let (phi, _) = rough_state(cells, &model);
    let mut column = Column::new(model, cells);
    column.tolerate_negative = true;
    for b in [0, 1, 3] {
        let band = ConservativeBandDq::bandwidths(b);
        let mut jac = Dense::new(cells, band);
        ConservativeBandDq::new(cells, b)
            .assemble(&mut column, &phi, &mut jac)
            .unwrap();
        let scale = jac.a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..cells {
            let sum: f64 = (0..cells).map(|i| jac.get(i, j)).sum();
            assert!(sum.abs() <= 1e-12 * scale, "b = {b}, column {j}: sum {sum}");
        }
        // The diagonal is the dominant local term d f_k/d phi_k = (v_{k+1} + ...)/dz: nonzero.
        assert!(jac.get(cells / 2, cells / 2).abs() > 0.0);
    }
}

#[test]
fn conservative_cvode_jacobian_equals_difference_quotients_of_the_rate_inside_its_band() {
    // The zero column sums above hold by telescoping for any flux values; this checks the
    // values. The approximation perturbs every (2b + 2)-th cell at once and keeps, for column j,
    // the fluxes of faces j - b ..= j + b + 1; so once 2b + 2 >= N each group holds one cell and
    // rows |k - j| <= b must equal a central difference of the full rate f = Column::rate (the
    // outermost rows drop a face by design and are not checked). With fewer cells per group
    // the grouping is the approximation: the velocity solve couples the whole column.
    let model = Model::new(&Params::default());
    for (cells, b) in [(16usize, 7usize), (10, 4)] {
        let (phi, _) = rough_state_without_kinks(cells, &model);
        let mut column = Column::new(model, cells);
        column.tolerate_negative = true;
        let mut rate = |phi: &[f64]| {
            let mut r = vec![0.0; phi.len()];
            column.rate(phi, &mut r).unwrap();
            r
        };
        let mut jac = Dense::new(cells, ConservativeBandDq::bandwidths(b));
        let mut inner = Column::new(model, cells);
        inner.tolerate_negative = true;
        ConservativeBandDq::new(cells, b)
            .assemble(&mut inner, &phi, &mut jac)
            .unwrap();
        let mut worst = 0.0f64;
        for j in 0..cells {
            let h = 1e-6 * phi[j].abs().max(1e-6).min(model.phi_m - phi[j]);
            let (mut up, mut down) = (phi.clone(), phi.clone());
            up[j] += h;
            down[j] -= h;
            let (fu, fd) = (rate(&up), rate(&down));
            for k in j.saturating_sub(b)..=(j + b).min(cells - 1) {
                let fd_kj = (fu[k] - fd[k]) / (2.0 * h);
                let scale = (0..cells).map(|c| jac.get(k, c).abs()).fold(0.0, f64::max);
                let err = (jac.get(k, j) - fd_kj).abs() / scale;
                // The approximation's one-sided increment (sqrt(eps) relative) against closures
                // that vary on the scale phi_m - phi = 1e-4 in the bed: ~1e-4 there.
                assert!(
                    err < 1e-3,
                    "N = {cells}, b = {b}, ({k}, {j}): {} vs {fd_kj} (rel {err:.1e})",
                    jac.get(k, j)
                );
                worst = worst.max(err);
            }
        }
        assert!(worst > 0.0, "a difference quotient is not exact");
    }
}

/// The eliminated Newton solve (discretisation::velocity_elimination), set up and linearised at
/// the state where the analytic Newton matrix M is formed: its solution satisfies M's velocity
/// rows to round-off (E and C are M's own blocks), conserves the cells' correction as M does
/// (cj sum p = sum b_p: M's cell columns sum to cj), and its cells come close to those of
/// M^-1 b, the closer the larger cj: S = cj I - df/dphi is approximated by CVODE's band of flux
/// difference quotients, whose error relative to S falls like 1/cj. Measured at N = 120: the
/// cells off by 9.4e-2 (upwind), 1.2e-1 (MUSCL) of the largest at cj = 1/dz, 8.5e-3 (upwind)
/// at cj = 10/dz.
#[test]
fn the_eliminated_newton_solve_satisfies_the_velocity_rows_and_conserves_volume() {
    use gelcollapse::discretisation::velocity_elimination::VelocityElimination;
    let cells = 120;
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let grid = Grid::new(cells);
    let layout = DaeLayout::new(cells);
    let n = layout.len();
    let (phi, v) = rough_state(cells, &model);
    let mut y = vec![0.0; n];
    layout.scatter(&phi, &v, &mut y);
    let (mut sp, mut sv) = (vec![0.0; cells], vec![0.0; cells + 1]);
    let mut scratch = reconstructed_dae::ResidualScratch::new(&grid);
    let b: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).sin()).collect();
    let transports = [
        Transport::Upwind,
        Transport::Muscl(Limiter::VanLeer),
        Transport::Weno5,
    ];
    for (transport, steps_per_cell) in transports.into_iter().flat_map(|t| [(t, 1.0), (t, 10.0)]) {
        let cj = steps_per_cell / grid.dz;
        let mut m = Dense::new(n, reconstructed_dae::bandwidths(transport));
        reconstructed_dae::jacobian(&model, &grid, transport, &y, cj, &mut m, &mut sp, &mut sv);
        let mut elimination = VelocityElimination::new(model, grid, transport);
        elimination.setup(&y, cj).expect("an admissible state");
        let mut r = vec![0.0; n];
        reconstructed_dae::residual_recorded(
            &model,
            &grid,
            transport,
            &y,
            &vec![0.0; n],
            &mut r,
            &mut scratch,
            elimination.linearisation(),
        );
        let mut x = b.clone();
        elimination.solve(cj, &mut x);
        let mx: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| m.get(i, j) * x[j]).sum())
            .collect();
        for i in 1..cells {
            let row = layout.v(i);
            let scale: f64 =
                (0..n).map(|j| (m.get(row, j) * x[j]).abs()).sum::<f64>() + b[row].abs();
            assert!(
                (mx[row] - b[row]).abs() <= 1e-13 * scale,
                "{transport:?}, velocity row {i}: {} against {}",
                mx[row],
                b[row]
            );
        }
        let cells_of = |z: &[f64]| (0..cells).map(|k| z[layout.phi(k)]).collect::<Vec<_>>();
        let (p, bp) = (cells_of(&x), cells_of(&b));
        let (sum_p, sum_b): (f64, f64) = (p.iter().sum(), bp.iter().sum());
        let size: f64 = bp.iter().map(|x| x.abs()).sum();
        assert!(
            (cj * sum_p - sum_b).abs() <= 1e-13 * size,
            "{transport:?}: cj sum p = {} against sum b_p = {sum_b}",
            cj * sum_p
        );
        let dense = nalgebra::DMatrix::from_fn(n, n, |i, j| m.get(i, j));
        let exact = dense
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&b))
            .expect("M is regular");
        let p_exact = cells_of(exact.as_slice());
        let largest = p_exact.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let off = p
            .iter()
            .zip(&p_exact)
            .fold(0.0f64, |a, (x, e)| a.max((x - e).abs()));
        assert!(
            off <= 0.2 / steps_per_cell * largest,
            "{transport:?}, cj = {steps_per_cell}/dz: the cells off by {off} against {largest}"
        );
    }
}
