//! The material (Lagrangian) grid (docs/model.md, "The material grid"): cells that keep their
//! colloid volume, faces that move with the colloids.
//!
//! Cell k keeps its colloid volume m_k \[H\] (volume fraction times width, per unit
//! cross-section); its faces move with the colloid velocity, dz_i/dt = v_i \[v_s\], so
//! phi_k = m_k / w_k with w_k = z_(k+1) - z_k \[H\], and no transport flux is needed: sum(m_k) is
//! conserved exactly and nothing smears. The walls z_0 = 0 and z_N = 1 stay put (v = 0 there).
//! At every instant the velocities solve the velocity problem of docs/model.md ("Closures") on
//! the moving, non-uniform grid, with the stress Lam_k (v_(k+1) - v_k)/w_k in cell k and its
//! divergence over the distance d_i = (w_(i-1) + w_i)/2 between the centres beside face i:
//!
//! ```text
//!     v_i - [up_i (v_(i+1) - v_i) - lo_i (v_i - v_(i-1))] = -G(phi_f),
//!     up_i = F(phi_f) Lam(phi_i) / (w_i d_i),   lo_i = F(phi_f) Lam(phi_(i-1)) / (w_(i-1) d_i),
//! ```
//!
//! where phi_f = (m_(i-1) + m_i)/(w_(i-1) + w_i) is the face's value (its two cells' colloid
//! volume over their joint width; on a uniform grid the arithmetic mean of the fixed grid). As
//! F = A/phi with A(phi) = (1 - phi)(1 - phi/phi_m)^3/k0^2 and phi_f d_i = M_i/2, M_i = m_(i-1) +
//! m_i, the couplings are `up_i = 2 A(phi_f) Lam(phi_i)/(M_i w_i)` (and lo_i likewise), finite
//! for every admissible state (every m_k > 0). They are >= 0 and the matrix is the same
//! diagonally dominant M-matrix as on the fixed grid, solved by the same elimination.
//!
//! The initial faces are graded toward the lid, z_i = 1 - (1 - i/N)^p: the gel thins to nothing
//! at the lid (its top face is pinned), and coarse cells there hold the interface up, while at
//! the bottom the cells are p/N thick and compact to phi0/phi_m of that.

use super::grid::Grid;
use super::jacobian::BandSink;
use super::state::StateError;
use super::velocity::{solve_coupled_faces, FLOOR};
use crate::physics::Model;

/// The grading exponent p of the initial faces ([`graded_faces`]) by default.
pub const DEFAULT_GRADING: f64 = 3.0;

/// Material cells per screening length that the material grid needs to resolve a case (N >=
/// 6/zeta): its coarsest cells, at the bottom, are about 3/N thick, and two of them per zeta
/// keep h(t) within about 1e-5 H (the threshold of `run`'s warning) [-].
pub const CELLS_PER_ZETA: f64 = 6.0;

/// The lid layer a of [`graded_faces`]: below a distance of about a N^-1 H from the lid the
/// cells shrink as (distance)^(p-1) only, so the top cell is about a/(1 + a) N^-2 H thick, not
/// N^-p. A face's position near the lid is held to an absolute [`POSITION_FLOOR`]-sized part
/// of its tolerance (round-off of z near 1), so a top cell of N^-3 H (2e-10 H at N = 1600)
/// would carry phi_top, and with it T_d, to a few 1e-5 only.
pub const LID_LAYER: f64 = 0.1;

/// The absolute size \[H\] below which a width near the lid is lost to round-off of positions
/// near 1 (100 rounding units), as the tolerances of the integrators assume.
pub const POSITION_FLOOR: f64 = 1e-14;

/// The initial faces z_0 = 0, ..., z_N = 1 \[H\] of `cells` cells graded toward the lid:
/// z_i = 1 - sigma^(p-1) (sigma + a)/(1 + a) with sigma = 1 - i/N, the exponent `p` >= 1 and
/// a = [`LID_LAYER`] (docs/model.md, "The material grid"). Away from the lid this is the power
/// grading 1 - sigma^p, whose coarsest cells, at the bottom, are about p/N thick.
pub fn graded_faces(cells: usize, p: f64) -> Vec<f64> {
    let n = cells as f64;
    let mut z: Vec<f64> = (0..=cells)
        .map(|i| {
            let sigma = 1.0 - i as f64 / n;
            1.0 - sigma.powf(p - 1.0) * (sigma + LID_LAYER) / (1.0 + LID_LAYER)
        })
        .collect();
    z[0] = 0.0;
    z[cells] = 1.0;
    z
}

/// The derivatives of one face's velocity residual r_v,i with respect to the positions of the
/// three faces it depends on, z_(i-1), z_i, z_(i+1) [v_s / H].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PositionDerivatives {
    /// d r_v,i / d z_(i-1).
    pub below: f64,
    /// d r_v,i / d z_i.
    pub centre: f64,
    /// d r_v,i / d z_(i+1).
    pub above: f64,
}

/// One case on the material grid, with the workspace that keeps evaluations allocation-free.
///
/// States are the interior face positions z_1..z_(N-1) \[H\] (N - 1 values); the walls are not
/// unknowns.
#[derive(Clone, Debug)]
pub struct MaterialColumn {
    /// The model in natural units.
    pub model: Model,
    /// The grading exponent of the initial faces.
    pub grading: f64,
    /// Colloid volume per cell m_k [H] (N).
    masses: Vec<f64>,
    /// Initial widths w_k(0) [H] (N): m_k = phi0 w_k(0).
    initial_width: Vec<f64>,
    /// Faces z_0..z_N of the last evaluated state [H] (N + 1).
    faces: Vec<f64>,
    /// Widths w_k [H] (N).
    width: Vec<f64>,
    /// phi_k = m_k / w_k (N).
    phi: Vec<f64>,
    /// lo_i, up_i, -G(phi_f) per face (N + 1, walls 0).
    lower: Vec<f64>,
    upper: Vec<f64>,
    rhs: Vec<f64>,
    /// Scratch of the elimination (N + 1).
    ratio: Vec<f64>,
    reduced: Vec<f64>,
    /// Velocities on all faces (N + 1) [v_s].
    velocity: Vec<f64>,
}

impl MaterialColumn {
    /// The column of `model` on `cells` material cells graded with exponent `grading`, holding
    /// uniform phi0.
    pub fn new(model: Model, cells: usize, grading: f64) -> Self {
        let z = graded_faces(cells, grading);
        let initial_width: Vec<f64> = z.windows(2).map(|f| f[1] - f[0]).collect();
        let masses = initial_width.iter().map(|w| model.phi0 * w).collect();
        let faces = vec![0.0; cells + 1];
        Self {
            model,
            grading,
            masses,
            initial_width,
            faces: faces.clone(),
            width: vec![0.0; cells],
            phi: vec![0.0; cells],
            lower: faces.clone(),
            upper: faces.clone(),
            rhs: faces.clone(),
            ratio: faces.clone(),
            reduced: faces.clone(),
            velocity: faces,
        }
    }

    /// The column of `model` instead of its own, on the same grading: every cell's colloid
    /// volume follows the new phi0 (m_k = phi0 times its initial width). The state is to be set
    /// again.
    pub fn set_model(&mut self, model: Model) {
        for (m, w) in self.masses.iter_mut().zip(&self.initial_width) {
            *m = model.phi0 * w;
        }
        self.model = model;
    }

    /// Number of material cells N.
    pub fn cells(&self) -> usize {
        self.masses.len()
    }

    /// Colloid volume per cell \[H\].
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// The total colloid volume sum(m_k) \[H\] (phi0 for the initial state).
    pub fn total_mass(&self) -> f64 {
        self.masses.iter().sum()
    }

    /// The initial interior faces z_1..z_(N-1) \[H\].
    pub fn initial_faces(&self) -> Vec<f64> {
        let z = graded_faces(self.cells(), self.grading);
        z[1..self.cells()].to_vec()
    }

    /// Takes the interior faces `z` (N - 1), checks that every cell has a positive width and
    /// lies below maximum packing, and fills the faces, widths and phi.
    pub fn set_state(&mut self, z: &[f64]) -> Result<(), StateError> {
        let n = self.cells();
        assert_eq!(z.len(), n - 1);
        self.faces[0] = 0.0;
        self.faces[1..n].copy_from_slice(z);
        self.faces[n] = 1.0;
        let phi_m = self.model.phi_m;
        for k in 0..n {
            let w = self.faces[k + 1] - self.faces[k];
            if !w.is_finite() {
                return Err(StateError::NotFinite { cell: k, phi: w });
            }
            if w <= 0.0 {
                return Err(StateError::FacesCrossed { cell: k, width: w });
            }
            let p = self.masses[k] / w;
            if p >= phi_m {
                return Err(StateError::AbovePacking {
                    cell: k,
                    phi: p,
                    phi_m,
                });
            }
            self.width[k] = w;
            self.phi[k] = p;
        }
        Ok(())
    }

    /// phi per material cell of the last [`Self::set_state`].
    pub fn phi(&self) -> &[f64] {
        &self.phi
    }

    /// Widths per material cell of the last [`Self::set_state`] \[H\].
    pub fn widths(&self) -> &[f64] {
        &self.width
    }

    /// Faces z_0..z_N of the last [`Self::set_state`] \[H\].
    pub fn faces(&self) -> &[f64] {
        &self.faces
    }

    /// The couplings lo_i, up_i and the right-hand side -G(phi_f) of every interior face of the
    /// state set last (the module doc's formula).
    fn assemble(&mut self) {
        let n = self.cells();
        let model = self.model;
        for i in 1..n {
            let (a, b) = (i - 1, i);
            let big_m = self.masses[a] + self.masses[b];
            let pf = big_m / (self.width[a] + self.width[b]);
            let darcy = model.darcy_numerator(pf);
            let scale = 2.0 * darcy / big_m;
            let up = scale * model.stress_coefficient(self.phi[b]) / self.width[b];
            let lo = scale * model.stress_coefficient(self.phi[a]) / self.width[a];
            self.upper[i] = if up < FLOOR { 0.0 } else { up };
            self.lower[i] = if lo < FLOOR { 0.0 } else { lo };
            self.rhs[i] = -model.settling_speed(pf);
        }
    }

    /// Solves the velocity problem for the interior faces `z` (N - 1) \[H\]; returns the velocities
    /// of all N + 1 faces \[v_s\] (zero on the walls).
    pub fn velocity(&mut self, z: &[f64]) -> Result<&[f64], StateError> {
        self.set_state(z)?;
        self.assemble();
        solve_coupled_faces(
            (&self.lower, &self.upper, &self.rhs),
            (&mut self.ratio, &mut self.reduced),
            &mut self.velocity,
        );
        if let Some(i) = self.velocity.iter().position(|v| !v.is_finite()) {
            return Err(StateError::VelocityNotFinite {
                face: i,
                v: self.velocity[i],
                below: self.phi[i.saturating_sub(1)],
                above: self.phi[i.min(self.cells() - 1)],
                coupling: self.upper[i],
                gravity: -self.rhs[i],
            });
        }
        Ok(&self.velocity)
    }

    /// dz/dt = v(z) for the interior faces (N - 1 each) \[v_s\]: the reduced ODE handed to CVODE.
    pub fn rate(&mut self, z: &[f64], zdot: &mut [f64]) -> Result<(), StateError> {
        let n = self.cells();
        let v = self.velocity(z)?;
        zdot.copy_from_slice(&v[1..n]);
        Ok(())
    }

    /// The velocity residuals r_v,i = v_i - up_i (v_(i+1) - v_i) + lo_i (v_i - v_(i-1)) + G(phi_f)
    /// of the interior faces (N - 1) \[v_s\] at the faces `z` and the velocities `v` (N - 1).
    pub fn velocity_residual(
        &mut self,
        z: &[f64],
        v: &[f64],
        r: &mut [f64],
    ) -> Result<(), StateError> {
        self.set_state(z)?;
        self.assemble();
        let n = self.cells();
        for i in 1..n {
            let below = if i > 1 { v[i - 2] } else { 0.0 };
            let above = if i < n - 1 { v[i] } else { 0.0 };
            let vi = v[i - 1];
            r[i - 1] =
                vi - self.upper[i] * (above - vi) + self.lower[i] * (vi - below) - self.rhs[i];
        }
        Ok(())
    }

    /// The derivatives of every interior face's velocity residual with respect to the face
    /// positions (N - 1 entries, index i - 1 for face i), at the state set and assembled last and
    /// the velocities `v` of all N + 1 faces. Differentiates the module doc's formula: with
    /// w_a = w_(i-1), w_b = w_i, S = w_a + w_b, phi_f = M/S,
    /// d phi_f/d w = -phi_f/S, d phi_k/d w_k = -phi_k/w_k, and Q_k = Lam(phi_k)/w_k,
    /// dQ_k/dw_k = -(Lam'(phi_k) phi_k + Lam(phi_k))/w_k^2.
    fn position_derivatives(&self, v: &[f64], out: &mut [PositionDerivatives]) {
        let n = self.cells();
        let model = self.model;
        let k0_sq = model.k0 * model.k0;
        for i in 1..n {
            let (a, b) = (i - 1, i);
            let (wa, wb) = (self.width[a], self.width[b]);
            let (pa, pb) = (self.phi[a], self.phi[b]);
            let big_m = self.masses[a] + self.masses[b];
            let sum = wa + wb;
            let pf = big_m / sum;
            let dpf = -pf / sum;
            let darcy = model.darcy_numerator(pf);
            let d_darcy = model.settling_speed_derivative(pf) / k0_sq * dpf;
            let d_gravity = model.settling_speed_derivative(pf) * dpf;
            let (lam_a, lam_b) = (model.stress_coefficient(pa), model.stress_coefficient(pb));
            let dq_a = -(model.stress_coefficient_derivative(pa) * pa + lam_a) / (wa * wa);
            let dq_b = -(model.stress_coefficient_derivative(pb) * pb + lam_b) / (wb * wb);
            let two_over_m = 2.0 / big_m;
            // Couplings dropped below FLOOR contribute nothing, as in the residual.
            let (up_on, lo_on) = (self.upper[i] > 0.0, self.lower[i] > 0.0);
            let dup_dwa = if up_on {
                two_over_m * d_darcy * lam_b / wb
            } else {
                0.0
            };
            let dup_dwb = if up_on {
                two_over_m * (d_darcy * lam_b / wb + darcy * dq_b)
            } else {
                0.0
            };
            let dlo_dwb = if lo_on {
                two_over_m * d_darcy * lam_a / wa
            } else {
                0.0
            };
            let dlo_dwa = if lo_on {
                two_over_m * (d_darcy * lam_a / wa + darcy * dq_a)
            } else {
                0.0
            };
            let dp = v[i + 1] - v[i];
            let dm = v[i] - v[i - 1];
            // r_v contains +G(phi_f) (rhs = -G).
            let dr_dwa = -dup_dwa * dp + dlo_dwa * dm + d_gravity;
            let dr_dwb = -dup_dwb * dp + dlo_dwb * dm + d_gravity;
            out[i - 1] = PositionDerivatives {
                below: -dr_dwa,
                centre: dr_dwa - dr_dwb,
                above: dr_dwb,
            };
        }
    }

    /// The analytic Jacobian of the DAE handed to IDA ([`dae_layout`]): rows
    /// r_z,i = z'_i - v_i and r_v,i ([`Self::velocity_residual`]), unknowns interleaved
    /// (z_1, v_1, z_2, v_2, ...), half-bandwidths [`DAE_BANDWIDTHS`]; `y` in that layout.
    pub fn dae_jacobian(
        &mut self,
        cj: f64,
        y: &[f64],
        scratch: &mut MaterialScratch,
        jac: &mut impl BandSink,
    ) -> Result<(), StateError> {
        let n = self.cells();
        let m = n - 1;
        for i in 0..m {
            scratch.z[i] = y[2 * i];
            scratch.v[i + 1] = y[2 * i + 1];
        }
        scratch.v[0] = 0.0;
        scratch.v[n] = 0.0;
        self.set_state(&scratch.z)?;
        self.assemble();
        self.position_derivatives(&scratch.v, &mut scratch.derivatives);
        for i in 1..n {
            let (rz, rv) = (2 * (i - 1), 2 * (i - 1) + 1);
            jac.set(rz, rz, cj);
            jac.set(rz, rv, -1.0);
            let d = scratch.derivatives[i - 1];
            let (lo, up) = (self.lower[i], self.upper[i]);
            jac.set(rv, rv, 1.0 + lo + up);
            jac.set(rv, rz, d.centre);
            if i > 1 {
                jac.set(rv, rv - 2, -lo);
                jac.set(rv, rz - 2, d.below);
            }
            if i < n - 1 {
                jac.set(rv, rv + 2, -up);
                jac.set(rv, rz + 2, d.above);
            }
        }
        Ok(())
    }

    /// The band of dv/dz of the reduced ODE (the CVODE Newton matrix's Jacobian) over
    /// `halfwidth` faces: dv/dz = -E^-1 D with E = dr_v/dv the tridiagonal velocity operator and
    /// D = dr_v/dz (`Self::position_derivatives`), one solve with E per group of columns
    /// 2 halfwidth + 1 apart. dv/dz is dense (E^-1 is), so each band entry also carries the
    /// entries of the other columns of its group, as large as the band's own in a uniform gel:
    /// this is a Newton matrix of the reduced ODE, not its Jacobian (CVODE converges on it; its
    /// statistics count the failures). IDA's DAE Jacobian ([`Self::dae_jacobian`]) is exact.
    pub fn ode_jacobian(
        &mut self,
        z: &[f64],
        halfwidth: usize,
        scratch: &mut MaterialScratch,
        jac: &mut impl BandSink,
    ) -> Result<(), StateError> {
        let n = self.cells();
        let m = n - 1;
        self.velocity(z)?;
        scratch.v.copy_from_slice(&self.velocity);
        self.position_derivatives(&scratch.v, &mut scratch.derivatives);
        let stride = 2 * halfwidth + 1;
        for group in 0..stride.min(m) {
            // rhs_i = -(D e_group)_i over faces; face i <-> column i - 1.
            scratch.rhs.fill(0.0);
            for i in 1..n {
                let col = i - 1;
                let d = scratch.derivatives[col];
                let mut s = 0.0;
                if col % stride == group {
                    s += d.centre;
                }
                if col >= 1 && (col - 1) % stride == group {
                    s += d.below;
                }
                if col + 1 < m && (col + 1) % stride == group {
                    s += d.above;
                }
                scratch.rhs[i] = -s;
            }
            solve_coupled_faces(
                (&self.lower, &self.upper, &scratch.rhs),
                (&mut self.ratio, &mut self.reduced),
                &mut scratch.x,
            );
            let mut col = group;
            while col < m {
                let lo = col.saturating_sub(halfwidth);
                let hi = (col + halfwidth).min(m - 1);
                for row in lo..=hi {
                    jac.set(row, col, scratch.x[row + 1]);
                }
                col += stride;
            }
        }
        Ok(())
    }

    /// The interface height \[H\] of the state set last (docs/model.md, "Observables"): the
    /// tallest z where phi > phi0/2, H while the top cell is above phi0/2, else interpolated
    /// linearly across the face of the two cells that bracket the crossing, over the narrower
    /// one's width centred on that face (their centres where the widths are equal); 0 if no
    /// cell is. The narrower width matters where a dense cell lies below a nearly empty one,
    /// which has stretched to many times its width (the supernatant's cells, landing on the bed
    /// late in compaction): the centre of the empty cell says nothing about where the colloid
    /// ends.
    pub fn interface_height(&self) -> f64 {
        let level = 0.5 * self.model.phi0;
        let n = self.cells();
        if self.phi[n - 1] > level {
            return 1.0;
        }
        match (0..n - 1).rev().find(|&k| self.phi[k] > level) {
            None => 0.0,
            Some(k) => {
                let (lo, hi) = (self.phi[k], self.phi[k + 1]);
                let span = self.width[k].min(self.width[k + 1]);
                self.faces[k + 1] - 0.5 * span + span * (lo - level) / (lo - hi)
            }
        }
    }

    /// The derivative dh/dp of [`Self::interface_height`] at the state set last, for the
    /// interior faces' sensitivities `dz` = dz_i/dp (N - 1; the walls do not move) and
    /// `dphi0` = dphi0/dp (the masses m_k = phi0 w_k(0) and the level phi0/2 follow phi0):
    /// the derivative of the closed form on the bracket it selects. With lo, hi the phi of
    /// the cells k, k + 1 below and above the crossing face z_(k+1), s their narrower width and
    /// theta = (lo - L)/(lo - hi), h = z_(k+1) - s/2 + s theta, so
    ///
    /// ```text
    ///     dh = dz_(k+1) + ds (theta - 1/2) + s dtheta,
    ///     dtheta = ((dlo - dL)(lo - hi) - (lo - L)(dlo - dhi)) / (lo - hi)^2,
    ///     dphi_c = (dm_c - phi_c dw_c) / w_c,   dw_c = dz_(c+1) - dz_c,   dL = dphi0/2.
    /// ```
    ///
    /// h is piecewise smooth in p (one-sided where the bracket changes); 0 while h = H or 0.
    pub fn interface_sensitivity(&self, dz: &[f64], dphi0: f64) -> f64 {
        let n = self.cells();
        assert_eq!(dz.len(), n - 1);
        let phi0 = self.model.phi0;
        let level = 0.5 * phi0;
        if self.phi[n - 1] > level {
            return 0.0;
        }
        let Some(k) = (0..n - 1).rev().find(|&k| self.phi[k] > level) else {
            return 0.0;
        };
        let dface = |i: usize| if i == 0 || i == n { 0.0 } else { dz[i - 1] };
        let dwidth = |c: usize| dface(c + 1) - dface(c);
        let dphi = |c: usize| {
            let dm = self.masses[c] / phi0 * dphi0;
            (dm - self.phi[c] * dwidth(c)) / self.width[c]
        };
        let (lo, hi) = (self.phi[k], self.phi[k + 1]);
        let (dlo, dhi, dl) = (dphi(k), dphi(k + 1), 0.5 * dphi0);
        let (span, dspan) = if self.width[k] <= self.width[k + 1] {
            (self.width[k], dwidth(k))
        } else {
            (self.width[k + 1], dwidth(k + 1))
        };
        let theta = (lo - level) / (lo - hi);
        let dtheta = ((dlo - dl) * (lo - hi) - (lo - level) * (dlo - dhi)) / (lo - hi).powi(2);
        dface(k + 1) + dspan * (theta - 0.5) + span * dtheta
    }

    /// The delay indicator phi_top - phi0/2 of the state set last: its root is T_d, the first
    /// time the top cell (a thin layer at the lid) falls to phi0/2.
    pub fn delay_indicator(&self) -> f64 {
        self.phi[self.cells() - 1] - 0.5 * self.model.phi0
    }

    /// The state set last as cell averages on the uniform `grid` (conservative: each uniform
    /// cell gets the colloid volume of the material cells' parts inside it over its width, so
    /// the mean of `out` is the total colloid volume to round-off).
    pub fn resample(&self, grid: &Grid, out: &mut [f64]) {
        assert_eq!(out.len(), grid.cells);
        out.fill(0.0);
        let mut k = 0;
        for (j, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (grid.face(j), grid.face(j + 1));
            while k + 1 < self.cells() && self.faces[k + 1] <= lo {
                k += 1;
            }
            let mut kk = k;
            let mut volume = 0.0;
            while kk < self.cells() && self.faces[kk] < hi {
                let overlap = self.faces[kk + 1].min(hi) - self.faces[kk].max(lo);
                if overlap > 0.0 {
                    volume += self.phi[kk] * overlap;
                }
                kk += 1;
            }
            *o = volume / (hi - lo);
        }
    }

    /// The velocities `v` of the material faces (N + 1) \[v_s\], of the state set last,
    /// interpolated linearly in z onto the faces of the uniform `grid`.
    pub fn resample_velocity(&self, v: &[f64], grid: &Grid, out: &mut [f64]) {
        assert_eq!(out.len(), grid.faces());
        let mut k = 0;
        for (i, o) in out.iter_mut().enumerate() {
            let z = grid.face(i);
            while k + 1 < self.cells() && self.faces[k + 1] <= z {
                k += 1;
            }
            let (za, zb) = (self.faces[k], self.faces[k + 1]);
            let t = ((z - za) / (zb - za)).clamp(0.0, 1.0);
            *o = v[k] + t * (v[k + 1] - v[k]);
        }
        out[0] = 0.0;
        out[grid.cells] = 0.0;
    }
}

/// Half-bandwidths (upper, lower) of the DAE's Jacobian in the interleaved layout
/// (z_1, v_1, z_2, v_2, ...): row v_i reaches v_(i+1) two columns right and z_(i-1) three left.
pub const DAE_BANDWIDTHS: (usize, usize) = (2, 3);

/// The interleaved DAE layout of N cells: 2 (N - 1) unknowns.
pub fn dae_layout(cells: usize) -> usize {
    2 * (cells - 1)
}

/// Scratch for the Jacobians of a [`MaterialColumn`].
#[derive(Clone, Debug)]
pub struct MaterialScratch {
    z: Vec<f64>,
    v: Vec<f64>,
    rhs: Vec<f64>,
    x: Vec<f64>,
    derivatives: Vec<PositionDerivatives>,
}

impl MaterialScratch {
    /// Workspace for `cells` material cells.
    pub fn new(cells: usize) -> Self {
        Self {
            z: vec![0.0; cells - 1],
            v: vec![0.0; cells + 1],
            rhs: vec![0.0; cells + 1],
            x: vec![0.0; cells + 1],
            derivatives: vec![PositionDerivatives::default(); cells - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{DerivedScales, Params};

    /// A dense matrix as a band sink.
    struct Dense {
        n: usize,
        a: Vec<f64>,
    }

    impl Dense {
        fn new(n: usize) -> Self {
            Self {
                n,
                a: vec![0.0; n * n],
            }
        }
        fn get(&self, i: usize, j: usize) -> f64 {
            self.a[i * self.n + j]
        }
    }

    impl BandSink for Dense {
        fn set(&mut self, i: usize, j: usize, value: f64) {
            self.a[i * self.n + j] = value;
        }
    }

    fn default_column(cells: usize) -> MaterialColumn {
        MaterialColumn::new(Model::new(&Params::default()), cells, DEFAULT_GRADING)
    }

    /// A collapsing state: the faces mapped by z -> 1 - sqrt(1 - z), which compresses the
    /// bottom (phi = 2 phi0 at z = 0) and stretches the top (phi0/2 at z = 3/4).
    fn collapsing_faces(col: &MaterialColumn) -> Vec<f64> {
        col.initial_faces()
            .iter()
            .map(|&z| 1.0 - (1.0 - z).sqrt())
            .collect()
    }

    #[test]
    fn the_interface_sensitivity_is_the_derivative_of_the_interface_height() {
        let base = default_column(60);
        let z = collapsing_faces(&base);
        let dz: Vec<f64> = (0..z.len())
            .map(|i| 0.01 * (i as f64 * 0.37).sin())
            .collect();
        let mut col = base.clone();
        col.set_state(&z).unwrap();
        let h0 = col.interface_height();
        assert!(h0 > 0.5 && h0 < 0.99, "{h0}");
        for dphi0 in [0.0, 1.0] {
            let height = |e: f64| {
                let mut c = base.clone();
                let mut m = c.model;
                m.phi0 += e * dphi0;
                c.set_model(m);
                let zz: Vec<f64> = z.iter().zip(&dz).map(|(a, b)| a + e * b).collect();
                c.set_state(&zz).unwrap();
                c.interface_height()
            };
            let e = 1e-7;
            let fd = (height(e) - height(-e)) / (2.0 * e);
            let d = col.interface_sensitivity(&dz, dphi0);
            assert!((d - fd).abs() < 1e-6 * d.abs().max(1.0), "{d} vs {fd}");
            assert!(d.abs() > 1e-3, "{d}");
        }
    }

    #[test]
    fn a_new_phi0_scales_every_cell_s_colloid_volume() {
        let mut col = default_column(50);
        let mut m = col.model;
        m.phi0 = 0.3;
        col.set_model(m);
        assert!((col.total_mass() - 0.3).abs() < 1e-15);
        let z = col.initial_faces();
        col.set_state(&z).unwrap();
        assert!(col.phi().iter().all(|&p| (p - 0.3).abs() < 1e-12));
    }

    #[test]
    fn graded_faces_are_increasing_and_finest_at_the_lid() {
        let z = graded_faces(100, 3.0);
        assert_eq!((z[0], z[100]), (0.0, 1.0));
        let w: Vec<f64> = z.windows(2).map(|f| f[1] - f[0]).collect();
        assert!(w.windows(2).all(|p| p[1] < p[0]));
        // The top cell: (1/N)^2 (1/N + a)/(1 + a), not (1/N)^3.
        let top = 1e-4 * (0.01 + LID_LAYER) / (1.0 + LID_LAYER);
        assert!((w[99] - top).abs() < 1e-15, "{}", w[99]);
        assert!(w[99] > 5.0 * 1e-6, "no thinner than 5 (1/N)^3");
        let bottom = 1.0 - 0.99f64.powi(2) * (0.99 + LID_LAYER) / (1.0 + LID_LAYER);
        assert!((w[0] - bottom).abs() < 1e-15);
    }

    #[test]
    fn initial_velocity_matches_the_exact_solution_to_second_order() {
        // docs/model.md, "Derived scales": v(z, 0) = V_g [cosh((1/2 - z)/zeta)/cosh(1/(2 zeta)) - 1].
        let mut errors = Vec::new();
        for cells in [200, 400, 800] {
            let mut col = default_column(cells);
            let d = DerivedScales::new(&col.model);
            let z = col.initial_faces();
            let v = col.velocity(&z).unwrap().to_vec();
            let exact =
                |z: f64| d.V_g * (((0.5 - z) / d.zeta).cosh() / (0.5 / d.zeta).cosh() - 1.0);
            let faces = col.faces().to_vec();
            let err = faces
                .iter()
                .zip(&v)
                .map(|(&z, &v)| (v - exact(z)).abs())
                .fold(0.0, f64::max);
            errors.push(err);
        }
        let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
        assert!(orders.iter().all(|&p| p > 1.8), "{errors:?} {orders:?}");
    }

    #[test]
    fn resampling_conserves_colloid_volume_to_round_off() {
        let mut col = default_column(300);
        let mut z = col.initial_faces();
        // A deformed state: faces pushed down by a smooth amount.
        for (i, zi) in z.iter_mut().enumerate() {
            *zi *= 1.0 - 0.2 * (i as f64 / 300.0 * 3.0).sin().abs() * 0.5;
        }
        z.sort_by(f64::total_cmp);
        col.set_state(&z).unwrap();
        for n in [17, 100, 1000] {
            let grid = Grid::new(n);
            let mut out = vec![0.0; n];
            col.resample(&grid, &mut out);
            let mean: f64 = out.iter().sum::<f64>() / n as f64;
            assert!((mean - col.total_mass()).abs() < 1e-14, "{mean}");
        }
        assert!((col.total_mass() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn crossed_faces_and_packing_are_refused() {
        let mut col = default_column(20);
        let mut z = col.initial_faces();
        z.swap(3, 4);
        assert!(matches!(
            col.velocity(&z),
            Err(StateError::FacesCrossed { cell: 4, .. })
        ));
        let mut z = col.initial_faces();
        z[0] = 1e-6; // cell 0 far above phi_m
        assert!(matches!(
            col.velocity(&z),
            Err(StateError::AbovePacking { cell: 0, .. })
        ));
    }

    #[test]
    fn dae_jacobian_matches_difference_quotients() {
        let cells = 30;
        let mut col = default_column(cells);
        let mut z = col.initial_faces();
        // A smooth, monotone deformation: z -> z - 0.05 z (1 - z) keeps the faces ordered.
        for zi in z.iter_mut() {
            *zi -= 0.05 * *zi * (1.0 - *zi);
        }
        let v_full = col.velocity(&z).unwrap().to_vec();
        // Velocities off the solution, so that the coupling terms of D matter.
        let v: Vec<f64> = (1..cells).map(|i| v_full[i] * 1.1 + 0.01).collect();
        let m = dae_layout(cells);
        let mut y = vec![0.0; m];
        for i in 0..cells - 1 {
            y[2 * i] = z[i];
            y[2 * i + 1] = v[i];
        }
        let residual = |col: &mut MaterialColumn, y: &[f64]| -> Vec<f64> {
            let zz: Vec<f64> = y.iter().step_by(2).copied().collect();
            let vv: Vec<f64> = y.iter().skip(1).step_by(2).copied().collect();
            let mut rv = vec![0.0; cells - 1];
            col.velocity_residual(&zz, &vv, &mut rv).unwrap();
            let mut r = vec![0.0; m];
            for i in 0..cells - 1 {
                r[2 * i] = -vv[i]; // z' = 0 here; the cj term is checked separately
                r[2 * i + 1] = rv[i];
            }
            r
        };
        let (mu, ml) = DAE_BANDWIDTHS;
        let mut jac = Dense::new(m);
        let mut scratch = MaterialScratch::new(cells);
        col.dae_jacobian(0.0, &y, &mut scratch, &mut jac).unwrap();
        for j in 0..m {
            let h = 1e-7 * (1.0 + y[j].abs()) * if j % 2 == 0 { 1e-2 } else { 1.0 };
            let (mut yp, mut ym) = (y.clone(), y.clone());
            yp[j] += h;
            ym[j] -= h;
            let (rp, rm) = (residual(&mut col, &yp), residual(&mut col, &ym));
            for i in j.saturating_sub(mu)..=(j + ml).min(m - 1) {
                let fd = (rp[i] - rm[i]) / (2.0 * h);
                let an = jac.get(i, j);
                let scale = 1.0 + fd.abs().max(an.abs());
                assert!(
                    (fd - an).abs() < 1e-5 * scale,
                    "({i}, {j}): analytic {an}, difference quotient {fd}"
                );
            }
        }
    }

    #[test]
    fn ode_jacobian_band_holds_the_grouped_difference_quotients_of_the_velocity() {
        // Entry (row, col) of the band is sum over the columns c of col's group (c = col mod
        // 2b + 1) of dv_row/dz_c: exactly dv/dz on the band, plus the leakage of columns 2b + 1
        // apart through the dense inverse of the velocity operator.
        let cells = 40;
        let mut col = default_column(cells);
        let z = col.initial_faces();
        let m = cells - 1;
        let b = 2;
        let stride = 2 * b + 1;
        let mut jac = Dense::new(m);
        let mut scratch = MaterialScratch::new(cells);
        col.ode_jacobian(&z, b, &mut scratch, &mut jac).unwrap();
        let mut full = Dense::new(m);
        for j in 0..m {
            let h = 1e-5 * (z[j] - if j > 0 { z[j - 1] } else { 0.0 });
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[j] += h;
            zm[j] -= h;
            let vp = col.velocity(&zp).unwrap().to_vec();
            let vm = col.velocity(&zm).unwrap().to_vec();
            for i in 0..m {
                full.set(i, j, (vp[i + 1] - vm[i + 1]) / (2.0 * h));
            }
        }
        for j in 0..m {
            for i in j.saturating_sub(b)..=(j + b).min(m - 1) {
                let grouped: f64 = (j % stride..m)
                    .step_by(stride)
                    .map(|c| full.get(i, c))
                    .sum();
                let an = jac.get(i, j);
                assert!(
                    (grouped - an).abs() < 1e-5 * (1.0 + grouped.abs()),
                    "({i}, {j}): {an} against {grouped}"
                );
            }
        }
    }
}
