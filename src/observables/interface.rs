//! The gel-supernatant interface (docs/model.md, "Observables").

use crate::discretisation::Grid;

/// h \[H\] at time t by linear interpolation of an interface trace.
pub fn h_at(trace: &[(f64, f64)], t: f64) -> f64 {
    let i = trace
        .partition_point(|&(ti, _)| ti < t)
        .clamp(1, trace.len() - 1);
    let ((t0, h0), (t1, h1)) = (trace[i - 1], trace[i]);
    if t1 > t0 {
        h0 + (h1 - h0) * (t - t0) / (t1 - t0)
    } else {
        h1
    }
}

/// Interface height h \[H\]: the tallest z where phi > phi0/2.
///
/// Convention: h = H (= 1) while the top cell is above phi0/2 (the gel still reaches the top
/// wall); below that, linear interpolation between the two cell centres that bracket the
/// highest crossing of phi0/2. So h jumps by dz/2 at T_d, and it can jump further wherever a
/// debris maximum falls below phi0/2. Returns 0 if no cell exceeds phi0/2.
///
/// The same convention serves MUSCL runs. The crossing of the limited reconstruction (measured with scripts/limiter_study.py) differs from it by at most 8e-5 H at
/// N = 1000 and 1e-5 H at N = 4000 during the collapse, but in the compaction the interface is
/// the top of the bed, where the reconstruction jumps through phi0/2 at a face: h then sits on a
/// face for long stretches (h = 0.366 exactly, a face of N = 1000, at t = 300 t_s in both the
/// explicit and the CVODE MUSCL runs; on 10% of the steps at N = 500).
pub fn interface_height(grid: &Grid, phi: &[f64], phi0: f64) -> f64 {
    let level = 0.5 * phi0;
    match crossing(phi, level) {
        Crossing::Top => 1.0,
        Crossing::Below(k) => {
            let (lo, hi) = (phi[k], phi[k + 1]); // hi <= level < lo
            grid.centre(k) + grid.dz * (lo - level) / (lo - hi)
        }
        Crossing::Nowhere => 0.0,
    }
}

/// Where the cell profile first exceeds a level, searched from the top.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crossing {
    /// The top cell exceeds it.
    Top,
    /// Cell k is the highest that exceeds it (cell k + 1 does not).
    Below(usize),
    /// No cell exceeds it.
    Nowhere,
}

/// Where `phi` first exceeds `level`, from the top cell down.
pub fn crossing(phi: &[f64], level: f64) -> Crossing {
    let n = phi.len();
    if phi[n - 1] > level {
        return Crossing::Top;
    }
    (0..n - 1)
        .rev()
        .find(|&k| phi[k] > level)
        .map_or(Crossing::Nowhere, Crossing::Below)
}

/// The scaled height of Fig. 1, (h - h_inf)/(H - h_inf) [-].
pub fn scaled_height(h: f64, h_inf: f64) -> f64 {
    (h - h_inf) / (1.0 - h_inf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_between_bracketing_centres() {
        let g = Grid::new(4); // centres 0.125, 0.375, 0.625, 0.875
        assert_eq!(interface_height(&g, &[0.2, 0.2, 0.2, 0.2], 0.2), 1.0);
        // Crossing of 0.1 between centres 1 (0.3) and 2 (0.0): a third of the way at 0.375+0.25*2/3...
        let h = interface_height(&g, &[0.3, 0.3, 0.0, 0.0], 0.2);
        assert!((h - (0.375 + 0.25 * (0.3 - 0.1) / 0.3)).abs() < 1e-15);
        // The highest crossing wins (a debris peak above a gap).
        let h = interface_height(&g, &[0.3, 0.0, 0.3, 0.05], 0.2);
        assert!((h - (0.625 + 0.25 * 0.2 / 0.25)).abs() < 1e-15);
        assert_eq!(interface_height(&g, &[0.0; 4], 0.2), 0.0);
        assert!((scaled_height(0.5, 0.25) - 1.0 / 3.0).abs() < 1e-15);
    }
}
