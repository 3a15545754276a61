//! Orders of the transport schemes on a smooth problem with a known solution: a bump
//! carried down at a prescribed constant speed, d(phi)/dt + d(v phi)/dz = 0 with v = -c, whose
//! solution is phi(z, t) = phi_init(z + c t). The bump stays away from the walls, so the walls'
//! zero fluxes do not matter. Time is integrated by SSP-RK2 at a small CFL number, so the time
//! error (second order) stays below the space error being measured.

use gelcollapse::discretisation::transport::{muscl_fluxes, Limiter};
use gelcollapse::discretisation::volume_balance;

const SPEED: f64 = 0.5;
const T_END: f64 = 0.4;

/// A smooth bump (cos^4, three continuous derivatives) centred at 0.7, half-width 0.15, in
/// empty liquid (so that nothing reaches the walls: a background would pile up on the bottom).
fn initial(z: f64) -> f64 {
    let x = (z - 0.7) / 0.15;
    if x.abs() < 1.0 {
        0.3 * (0.5 * std::f64::consts::PI * x).cos().powi(4)
    } else {
        0.0
    }
}

/// Cell averages of `initial` shifted by `shift` (Gauss-Legendre, 3 points: exact enough).
fn averages(cells: usize, shift: f64) -> Vec<f64> {
    let dz = 1.0 / cells as f64;
    let g = [
        (-0.774_596_669_241_483_4, 5.0 / 9.0),
        (0.0, 8.0 / 9.0),
        (0.774_596_669_241_483_4, 5.0 / 9.0),
    ];
    (0..cells)
        .map(|k| {
            let c = (k as f64 + 0.5) * dz;
            g.iter()
                .map(|&(x, w)| 0.5 * w * initial(c + 0.5 * dz * x + shift))
                .sum()
        })
        .collect()
}

/// L1 error [H] at T_END of the scheme (`None`: upwind) on `cells` cells.
fn l1_error(cells: usize, limiter: Option<Limiter>) -> f64 {
    let dz = 1.0 / cells as f64;
    let mut v = vec![-SPEED; cells + 1];
    v[0] = 0.0;
    v[cells] = 0.0;
    let mut phi = averages(cells, 0.0);
    let (mut flux, mut delta) = (vec![0.0; cells + 1], vec![0.0; cells]);
    let mut rate = |phi: &[f64], out: &mut [f64]| {
        match limiter {
            Some(l) => {
                muscl_fluxes(l, phi, &v, &mut delta, &mut flux);
            }
            None => {
                volume_balance::fluxes(phi, &v, &mut flux);
            }
        }
        for k in 0..cells {
            out[k] = (flux[k] - flux[k + 1]) / dz;
        }
    };
    let steps = (T_END / (0.1 * dz / SPEED)).ceil() as usize;
    let dt = T_END / steps as f64;
    let (mut r0, mut r1, mut stage) = (vec![0.0; cells], vec![0.0; cells], vec![0.0; cells]);
    for _ in 0..steps {
        rate(&phi, &mut r0);
        for k in 0..cells {
            stage[k] = phi[k] + dt * r0[k];
        }
        rate(&stage, &mut r1);
        for k in 0..cells {
            phi[k] = 0.5 * (phi[k] + stage[k] + dt * r1[k]);
        }
    }
    let exact = averages(cells, SPEED * T_END);
    phi.iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs() * dz)
        .sum()
}

/// Observed order of the two finest grids, ln(e_coarse / e_fine) / ln(N_fine / N_coarse).
fn order(cells: &[usize], errors: &[f64]) -> f64 {
    let m = cells.len();
    (errors[m - 2] / errors[m - 1]).ln() / (cells[m - 1] as f64 / cells[m - 2] as f64).ln()
}

#[test]
fn muscl_is_second_order_and_upwind_first_order_on_a_smooth_bump() {
    // Minmod's order climbs 1.76, 1.84, 1.91, ... towards 2 (its clipping at the bump's edges
    // and top shrinks with dz), so the order is taken from the finest pair.
    let cells = [400, 800, 1600, 3200];
    let upwind: Vec<f64> = cells.iter().map(|&n| l1_error(n, None)).collect();
    let p = order(&cells, &upwind);
    eprintln!("upwind: errors {upwind:?}, order {p:.3}");
    assert!((p - 1.0).abs() < 0.1, "upwind order {p}");
    for limiter in Limiter::ALL {
        let e: Vec<f64> = cells.iter().map(|&n| l1_error(n, Some(limiter))).collect();
        let p = order(&cells, &e);
        eprintln!("{limiter:?}: errors {e:?}, order {p:.3}");
        assert!(p >= 1.9, "{limiter:?}: L1 order {p}");
        // And far more accurate than upwind on the finest grid.
        assert!(e[3] < 0.05 * upwind[3], "{limiter:?}");
    }
}

/// L1 error [H] at T_END of WENO5 on `cells` cells, with SSP-RK3 (Shu & Osher) at CFL 0.05 so
/// that the time error stays below WENO's space error on these grids.
fn weno5_l1_error(cells: usize) -> f64 {
    use gelcollapse::discretisation::transport::weno5_fluxes;
    let dz = 1.0 / cells as f64;
    let mut v = vec![-SPEED; cells + 1];
    v[0] = 0.0;
    v[cells] = 0.0;
    let mut phi = averages(cells, 0.0);
    let mut flux = vec![0.0; cells + 1];
    let mut rate = |phi: &[f64], out: &mut [f64]| {
        // Pure transport: no bed, so no maximum carries itself.
        weno5_fluxes(phi, &v, &mut flux, f64::INFINITY);
        for k in 0..cells {
            out[k] = (flux[k] - flux[k + 1]) / dz;
        }
    };
    let steps = (T_END / (0.05 * dz / SPEED)).ceil() as usize;
    let dt = T_END / steps as f64;
    let (mut r, mut s1, mut s2) = (vec![0.0; cells], vec![0.0; cells], vec![0.0; cells]);
    for _ in 0..steps {
        rate(&phi, &mut r);
        for k in 0..cells {
            s1[k] = phi[k] + dt * r[k];
        }
        rate(&s1, &mut r);
        for k in 0..cells {
            s2[k] = 0.75 * phi[k] + 0.25 * (s1[k] + dt * r[k]);
        }
        rate(&s2, &mut r);
        for k in 0..cells {
            phi[k] = (phi[k] + 2.0 * (s2[k] + dt * r[k])) / 3.0;
        }
    }
    let exact = averages(cells, SPEED * T_END);
    phi.iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs() * dz)
        .sum()
}

#[test]
fn weno5_is_at_least_third_order_on_a_smooth_bump() {
    // WENO5-JS is fifth order where the weights are ideal; at the bump's top (a critical point)
    // and at its C^3 edges it drops towards third order, so the measured order lies between.
    let cells = [100, 200, 400];
    let e: Vec<f64> = cells.iter().map(|&n| weno5_l1_error(n)).collect();
    let p = order(&cells, &e);
    let muscl = l1_error(400, Some(Limiter::VanLeer));
    eprintln!("weno5: errors {e:?}, order {p:.3}; van Leer at N = 400: {muscl:.3e}");
    assert!(p >= 3.0, "weno5 L1 order {p}");
    assert!(
        e[2] < 0.1 * muscl,
        "weno5 {} against van Leer {muscl}",
        e[2]
    );
}
