//! Error weights that respect the gap to maximum packing.
//!
//! In a compacting bed phi_k approaches phi_m, where the dilatational viscosity diverges and the
//! permeability vanishes (docs/model.md, closures: Lam -> infinity, K ~ s^3 with s = 1 - phi/phi_m), so
//! the quantity the physics sees is the gap g_k = phi_m - phi_k, not phi_k itself. SUNDIALS'
//! weights W_k = 1/(rtol |phi_k| + atol) allow an error of about rtol phi_m in a cell whatever
//! its gap. On the default case (N = 1000) the top cell of the bed comes within 4.7e-6 of phi_m
//! near t = 6500 t_s (its neighbour above drains) and recedes; IDA accepts its last Newton
//! iterate without evaluating the residual there, so an accepted state can lie beyond phi_m, and
//! every retry then fails (IDA_REP_RES_ERR). Measured, restarting IDA from states of a run at
//! 20 times in [500, 3060] t_s: 3 of 20 restarts failed at rtol 1e-6, and one of 14 at each of
//! rtol 1e-5 and 1e-7 (t in [400, 7280] t_s); `gelcollapse resume` failed the same way. Capping
//! each cell's tolerance at a fraction f of its gap,
//!
//! ```text
//!     W_k = 1 / (min(rtol |phi_k|, f g_k) + min(atol, max(f g_k, eps phi_m))),   g_k = phi_m - phi_k   [1/-]
//! ```
//!
//! makes the error test and the Newton convergence test hold the cell to a fraction of its
//! distance from the pole, and leaves every other weight as SUNDIALS computes it, bit for bit
//! (the same two operations, rtol |phi_k| + atol and its reciprocal, as IDA's `idaEwtSetSV`).
//! Both tests use a weighted RMS norm, in which one component may reach sqrt(2N - 1) (45 at
//! N = 1000) times its tolerance, so f must lie well below 1/45: with f = 0.01 one restart of 21
//! still failed, with f = 3e-3, 1e-3 and 3e-4 none of the 20 (nor of the 28 at rtol 1e-5 and
//! 1e-7 with f = 1e-3), with the same number of steps (+-3%) and h(1e4) as uncapped. The face
//! velocities keep W = 1/(rtol |v_i| + atol_v) [1/v_s].
//!
//! The absolute part is capped too: where f g_k < atol (g_k < 1e-7 at
//! atol 1e-10) the cell's tolerance is a fraction of its gap down to the round-off of phi_m.
//! Coarse grids compact their bottom cells that close: at N = 200 (rtol 1e-6, outputs at 1,
//! 10, ..., 1e4 t_s) IDA took 35874 steps to 1e4 t_s without the cap, 6119 with it. CVODE takes the same weights of its cells
//! (CVodeWFtolerances, its per-cell atol). Without them it failed with a cell beyond phi_m
//! (CV_REPTD_RHSFUNC_ERR) in 11 of 18 runs to 1e4 t_s, N = 100 to 2000 at rtol 1e-6 and 1e-5
//! (at 931 t_s for N = 200, 3392 t_s for N = 400, 7830 t_s for N = 600). With them, IDA and
//! CVODE reach 1e4 t_s at every N from 200 to 2000 at rtol 1e-5, 1e-6 and 1e-8 (48 runs),
//! with the default case's steps unchanged (no cell there comes within 1e-7 of phi_m). At
//! N = 100 and 150, 9 of the 12 runs end with a bottom cell at phi_m, mostly at nearly the same
//! time whatever the solver and tolerance (2437.1-2437.3 t_s in 4 of the 5 at N = 100, CVODE at
//! rtol 1e-8 at 3505 t_s; 5676-5761 t_s at N = 150), while IDA at 1e-5 (N = 100, 44541 steps)
//! and CVODE at 1e-6 and 1e-5 (N = 150, about 88000 steps) got through: a limit of the coarse
//! semi-discrete model rather than of the integrators.

use multiversion::multiversion;

/// The gap fraction f of [`IdaSolver::packing_gap_fraction`](super::IdaSolver) by default.
/// The cap is active where g_k < rtol phi_k / f (7e-4 at rtol 1e-6): in the default case in the
/// bed from the compaction on.
pub const DEFAULT_GAP_FRACTION: f64 = 1e-3;

/// The tolerances the weights are made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GapWeights {
    /// Relative tolerance [-].
    pub rtol: f64,
    /// Absolute tolerance on phi [-].
    pub atol: f64,
    /// Absolute tolerance on the face velocities \[v_s\].
    pub velocity_atol: f64,
    /// f: the largest tolerance of a cell as a fraction of its gap phi_m - phi_k [-].
    pub fraction: f64,
    /// Maximum packing phi_m [-].
    pub phi_m: f64,
}

impl GapWeights {
    /// Writes the weights of the interleaved DAE unknowns `y` into `ewt` (phi_k at 2k, v_i at
    /// 2i - 1: [`crate::discretisation::jacobian::DaeLayout`]).
    /// The loop goes over (phi_k, v_(k+1)) pairs, then the last cell, and is compiled for AVX2
    /// as well (the same IEEE operations either way, so the same bits): IDA calls it at every
    /// step, and its 2N - 1 divisions were 3% of a run.
    pub fn fill(&self, y: &[f64], ewt: &mut [f64]) {
        assert_eq!(y.len(), ewt.len());
        interleaved_weights(self, y, ewt);
    }

    /// Writes the weights of the cells `y` (CVODE's unknowns) into `ewt`; `velocity_atol`
    /// does not enter.
    pub fn fill_cells(&self, y: &[f64], ewt: &mut [f64]) {
        assert_eq!(y.len(), ewt.len());
        cell_weights(self, y, ewt);
    }

    /// The weight of a cell at `phi`: 1/(min(rtol |phi|, f g) + min(atol, max(f g, eps phi_m))),
    /// g = phi_m - phi.
    #[inline]
    fn cell(&self, phi: f64) -> f64 {
        let cap = self.fraction * (self.phi_m - phi).max(0.0);
        // Round-off of phi near phi_m: no tolerance below it means anything.
        let floor = f64::EPSILON * self.phi_m;
        1.0 / ((self.rtol * phi.abs()).min(cap) + self.atol.min(cap.max(floor)))
    }
}

#[multiversion(targets("x86_64+avx2"))]
fn interleaved_weights(weights: &GapWeights, y: &[f64], ewt: &mut [f64]) {
    let mut pairs = ewt.chunks_exact_mut(2);
    for (w, yj) in (&mut pairs).zip(y.chunks_exact(2)) {
        w[0] = weights.cell(yj[0]);
        w[1] = 1.0 / (weights.rtol * yj[1].abs() + weights.velocity_atol);
    }
    // The last cell (2N - 1 unknowns: the remainder is never empty in a column).
    if let (Some(w), Some(&last)) = (pairs.into_remainder().first_mut(), y.last()) {
        *w = weights.cell(last);
    }
}

#[multiversion(targets("x86_64+avx2"))]
fn cell_weights(weights: &GapWeights, y: &[f64], ewt: &mut [f64]) {
    for (&yj, w) in y.iter().zip(ewt.iter_mut()) {
        *w = weights.cell(yj);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights() -> GapWeights {
        GapWeights {
            rtol: 1e-6,
            atol: 1e-10,
            velocity_atol: 1e-9,
            fraction: 0.1,
            phi_m: 0.7,
        }
    }

    #[test]
    fn far_from_packing_the_weights_are_sundials_own_bit_for_bit() {
        let w = weights();
        // phi, v interleaved: cells at 0, 1e-300, 0.25, 0.69 and faces between.
        let y = [0.0, -0.3, 1e-300, -1.0, 0.25, 2e-7, 0.69];
        let mut ewt = [0.0; 7];
        w.fill(&y, &mut ewt);
        for (j, (&yj, &e)) in y.iter().zip(&ewt).enumerate() {
            let atol = if j % 2 == 0 { w.atol } else { w.velocity_atol };
            assert_eq!(
                e.to_bits(),
                (1.0 / (w.rtol * yj.abs() + atol)).to_bits(),
                "j = {j}"
            );
        }
    }

    #[test]
    fn near_packing_a_cell_may_err_by_a_fraction_of_its_gap() {
        let w = weights();
        // gaps 1e-6, 1e-9 (f g = atol) and 0 (at phi_m, and beyond it: a rejected Newton
        // iterate).
        let y = [0.7 - 1e-6, 0.0, 0.7 - 1e-9, 0.0, 0.7, 0.0, 0.71];
        let mut ewt = [0.0; 7];
        w.fill(&y, &mut ewt);
        let expected = [1e-7 + 1e-10, 2e-10, f64::EPSILON * 0.7, f64::EPSILON * 0.7];
        for (k, tol) in expected.iter().enumerate() {
            let got = 1.0 / ewt[2 * k];
            assert!(
                (got / tol - 1.0).abs() < 1e-6,
                "cell {k}: {got:e} against {tol:e}"
            );
        }
        assert!(ewt.iter().all(|e| e.is_finite() && *e > 0.0));
        // The cells alone (CVODE's unknowns) weigh the same.
        let cells = [y[0], y[2], y[4], y[6]];
        let mut cell_ewt = [0.0; 4];
        w.fill_cells(&cells, &mut cell_ewt);
        for k in 0..4 {
            assert_eq!(cell_ewt[k].to_bits(), ewt[2 * k].to_bits());
        }
    }
}
