//! The closures of the model in natural units (docs/model.md, "Closures" and "Limits").
//!
//! Lengths in H, speeds in v_s. `Lam` is in H^2 (it multiplies d^2/dz^2), `F` and `K` are
//! dimensionless, the gravity term `G` is a speed in v_s.

use super::params::Params;
use serde::Serialize;

/// The model of one case in natural units: everything the dynamics depend on.
///
/// In natural units the dynamics depend only on phi0, phi_m, k0 and the single stress prefactor
/// `B = 9 z_max U (1 - e^-U) (l_R/H)^2` (docs/model.md, "Useful facts"): z_max and l_R cannot be
/// told apart by the dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Model {
    /// Initial volume fraction phi0 [-].
    pub phi0: f64,
    /// Maximum packing fraction phi_m [-].
    pub phi_m: f64,
    /// Permeability constant k0 [-].
    pub k0: f64,
    /// Bond strength U [-] (kept for c(U)).
    pub u: f64,
    /// Stress prefactor B = 9 z_max U (1 - e^-U) (l_R/H)^2 [H^2].
    pub stress_prefactor: f64,
    /// Delay-law constant a0 [-].
    pub a0: f64,
    /// Where T_d is read on the fixed grid (docs/model.md, "Observables").
    pub delay_convention: super::DelayConvention,
}

impl Model {
    /// The natural-unit model of a validated parameter set.
    pub fn new(p: &Params) -> Self {
        let l = p.l_r / p.height;
        Self {
            phi0: p.phi0,
            phi_m: p.phi_m,
            k0: p.k0,
            u: p.u,
            stress_prefactor: 9.0 * p.z_max * bond_factor(p.u) * l * l,
            a0: p.a0,
            delay_convention: p.delay_convention,
        }
    }

    /// s = 1 - phi/phi_m, the distance to maximum packing [-].
    #[inline]
    pub fn s(&self, phi: f64) -> f64 {
        1.0 - phi / self.phi_m
    }

    /// Permeability K(phi) = (1 - phi/phi_m)^3 / (k0^2 phi) (paper eq. K) [-].
    pub fn permeability(&self, phi: f64) -> f64 {
        self.s(phi).powi(3) / (self.k0 * self.k0 * phi)
    }

    /// Darcy factor F(phi) = (1 - phi) K(phi) (docs/model.md) [-]; infinite at phi = 0.
    pub fn darcy_factor(&self, phi: f64) -> f64 {
        (1.0 - phi) * self.permeability(phi)
    }

    /// Stress coefficient Lam(phi) = sigma^2 lambda / mu in natural units [H^2]:
    /// `B phi^2 / ([sqrt(phi) + s^(3/2)/10]^2 s)` (paper eq. lambda, docs/model.md).
    pub fn stress_coefficient(&self, phi: f64) -> f64 {
        phi * self.lam_over_phi(phi)
    }

    /// dLam/dphi = Lam/phi + phi d(Lam/phi)/dphi [H^2] for 0 <= phi < phi_m (the material
    /// grid's Jacobian, `discretisation::material`).
    pub fn stress_coefficient_derivative(&self, phi: f64) -> f64 {
        self.lam_over_phi(phi) + phi * self.lam_over_phi_derivative(phi)
    }

    /// Hindered settling speed G(phi) = F v_g phi = (1 - phi)(1 - phi/phi_m)^3 \[v_s\], written in
    /// closed form so that it stays finite at phi = 0 (docs/model.md, "Limits").
    #[inline]
    pub fn settling_speed(&self, phi: f64) -> f64 {
        (1.0 - phi) * self.s(phi).powi(3)
    }

    /// dG/dphi \[v_s\].
    #[inline]
    pub fn settling_speed_derivative(&self, phi: f64) -> f64 {
        let s = self.s(phi);
        -s * s * s - 3.0 * (1.0 - phi) * s * s / self.phi_m
    }

    /// Darcy numerator A(phi) = F(phi) phi = (1 - phi)(1 - phi/phi_m)^3 / k0^2 [-], finite at 0.
    #[inline]
    pub fn darcy_numerator(&self, phi: f64) -> f64 {
        self.settling_speed(phi) / (self.k0 * self.k0)
    }

    /// Lam(phi)/phi = B phi / ([sqrt(phi) + s^(3/2)/10]^2 s) [H^2], regular (zero) at phi = 0.
    #[inline]
    pub fn lam_over_phi(&self, phi: f64) -> f64 {
        phi * self.lam_over_phi_sq(phi)
    }

    /// Lam(phi)/phi^2 = B / ([sqrt(phi) + s^(3/2)/10]^2 s), finite on [0, phi_m).
    #[inline]
    fn lam_over_phi_sq(&self, phi: f64) -> f64 {
        let s = self.s(phi);
        self.stress_prefactor / self.lam_denominator(phi, s)
    }

    /// The denominator W = [sqrt(phi) + s^(3/2)/10]^2 s of Lam = B phi^2 / W (paper eq. lambda)
    /// [-], for phi >= 0 and its s = 1 - phi/phi_m > 0.
    ///
    /// Expanded as `(phi + s sqrt(phi s)/5 + s^3/100) s`, since sqrt(phi) s^(3/2) = s sqrt(phi s):
    /// one square root instead of two, and every term >= 0, so nothing cancels. The one form of
    /// the denominator: the velocity solve and [`Self::lam_over_phi`] (IDA's residual and
    /// Jacobian) both use it.
    #[inline]
    pub fn lam_denominator(&self, phi: f64, s: f64) -> f64 {
        (phi + 0.2 * s * (phi * s).sqrt() + 0.01 * s * s * s) * s
    }

    /// d(Lam/phi)/dphi, regular at phi = 0.
    #[inline]
    fn lam_over_phi_derivative(&self, phi: f64) -> f64 {
        let s = self.s(phi);
        let sq = s.sqrt();
        let w = phi.sqrt() + 0.1 * s * sq;
        // phi * dw/dphi, with dw/dphi = 1/(2 sqrt(phi)) - 0.15 sqrt(s)/phi_m.
        let phi_dw = 0.5 * phi.sqrt() - 0.15 * phi * sq / self.phi_m;
        self.lam_over_phi_sq(phi) * (1.0 - 2.0 * phi_dw / w + phi / (self.phi_m * s))
    }

    /// The face coupling `F(phi_f) Lam(phi_a)` of the velocity equation [H^2], where `phi_a` is
    /// the cell whose stress acts across the face and `phi_b` the cell on the other side,
    /// `phi_f = (phi_a + phi_b)/2` (arithmetic cell-to-face mean, our stated choice).
    ///
    /// Written as `2 A(phi_f) r Lam(phi_a)/phi_a`, `A = (1 - phi)(1 - phi/phi_m)^3 / k0^2`,
    /// `r = phi_a/(phi_a + phi_b)`, so that it is finite (and -> 0) in colloid-free liquid where
    /// F -> infinity and Lam -> 0 (docs/model.md, "Limits"). Negative trial values count as 0.
    pub fn face_coupling(&self, phi_a: f64, phi_b: f64) -> f64 {
        self.face_coupling_with_derivatives(phi_a, phi_b).0
    }

    /// A(phi_f) = (1 - phi_f)(1 - phi_f/phi_m)^3 / k0^2 of a face's coupling.
    #[inline]
    fn face_darcy_numerator(&self, pf: f64) -> f64 {
        let sf = self.s(pf);
        (1.0 - pf) * sf * sf * sf / (self.k0 * self.k0)
    }

    /// Both couplings of a face [H^2], `(C+, C-) = 2 A(phi_f) (pa, pb)/(pa + pb) (la, lb)`, from
    /// the clamped values `pa` (above), `pb` (below) and their Lam/phi `la`, `lb`
    /// ([`Self::lam_over_phi`], passed in so that a pass over the faces evaluates each once).
    /// The one form of the coupling: [`Self::face_coupling_with_derivatives`] and IDA's fused
    /// residual call it; the vectorised velocity solve is tested against it.
    #[inline]
    pub fn face_couplings(&self, pa: f64, pb: f64, la: f64, lb: f64) -> (f64, f64) {
        let sum = pa + pb;
        if sum == 0.0 {
            return (0.0, 0.0);
        }
        let a = self.face_darcy_numerator(0.5 * sum);
        (2.0 * a * (pa / sum) * la, 2.0 * a * (pb / sum) * lb)
    }

    /// [`Self::face_coupling`] and its partial derivatives with respect to `phi_a` and `phi_b`.
    ///
    /// Where both cells are empty the coupling is only one-sidedly differentiable; we return the
    /// derivatives along the admissible directions (phi_a up with phi_b = 0, and 0 for phi_b).
    pub fn face_coupling_with_derivatives(&self, phi_a: f64, phi_b: f64) -> (f64, f64, f64) {
        let (a, b) = (self.cell_stress(phi_a), self.cell_stress(phi_b));
        self.coupling_with_derivatives(&a, &b, &self.face_darcy(&a, &b))
    }

    /// The terms of a cell's stress that the couplings of both its faces use, evaluated once
    /// per cell by a pass over the faces (IDA's Jacobian, `discretisation::jacobian`).
    #[inline]
    pub fn cell_stress(&self, phi: f64) -> CellStress {
        let p = phi.max(0.0);
        CellStress {
            phi,
            p,
            lam_over_phi: self.lam_over_phi(p),
            lam_over_phi_sq: self.lam_over_phi_sq(p),
            lam_over_phi_derivative: self.lam_over_phi_derivative(p),
        }
    }

    /// The Darcy numerator of the face between two cells and its derivative, the same for both
    /// couplings of the face (pa + pb = pb + pa exactly).
    #[inline]
    pub fn face_darcy(&self, a: &CellStress, b: &CellStress) -> FaceDarcy {
        let sum = a.p + b.p;
        let pf = 0.5 * sum;
        FaceDarcy {
            sum,
            a: self.face_darcy_numerator(pf),
            da: self.settling_speed_derivative(pf) / (self.k0 * self.k0),
        }
    }

    /// The coupling `C = 2 A(phi_f) r Lam(phi_a)/phi_a` of cell `a` across its face with `b`,
    /// and its partial derivatives in phi_a and phi_b ([`Self::face_coupling_with_derivatives`]).
    #[inline]
    pub fn coupling_with_derivatives(
        &self,
        a: &CellStress,
        b: &CellStress,
        face: &FaceDarcy,
    ) -> (f64, f64, f64) {
        let (pa, sum, fa) = (a.p, face.sum, face.a);
        if sum == 0.0 {
            let d_a = 2.0 * fa * a.lam_over_phi_sq;
            return (0.0, d_a * if a.phi >= 0.0 { 1.0 } else { 0.0 }, 0.0);
        }
        let (ma, mb) = (
            if a.phi > 0.0 { 1.0 } else { 0.0 },
            if b.phi > 0.0 { 1.0 } else { 0.0 },
        );
        let r = pa / sum;
        let (l, lp) = (a.lam_over_phi, a.lam_over_phi_sq);
        // [`Self::face_couplings`]' C+ with this face's A.
        let c = 2.0 * fa * r * l;
        let dc_da = 2.0
            * (0.5 * face.da * r * l
                + fa * r * (1.0 - r) * lp
                + fa * r * a.lam_over_phi_derivative);
        let dc_db = 2.0 * (0.5 * face.da * r * l - fa * r * r * lp);
        (c, dc_da * ma, dc_db * mb)
    }

    /// dG/dphi_m at fixed phi \[v_s\]: G = (1 - phi) s^3 with ds/dphi_m = phi/phi_m^2.
    #[inline]
    pub fn settling_speed_phi_m_derivative(&self, phi: f64) -> f64 {
        let s = self.s(phi);
        3.0 * (1.0 - phi) * s * s * phi / (self.phi_m * self.phi_m)
    }

    /// d(Lam/phi)/dphi_m at fixed phi [H^2]: Lam/phi = B phi / W with
    /// W = phi s + s^(5/2) sqrt(phi)/5 + s^4/100 ([`Self::lam_denominator`] expanded), so
    /// dW/ds = phi + s^(3/2) sqrt(phi)/2 + s^3/25 and ds/dphi_m = phi/phi_m^2.
    #[inline]
    pub fn lam_over_phi_phi_m_derivative(&self, phi: f64) -> f64 {
        let s = self.s(phi);
        let w = self.lam_denominator(phi, s);
        let dw_ds = phi + 0.5 * s * (phi * s).sqrt() + 0.04 * s * s * s;
        -self.stress_prefactor * phi * dw_ds * (phi / (self.phi_m * self.phi_m)) / (w * w)
    }

    /// d[`Self::face_coupling`]/dphi_m at fixed phi_a, phi_b [H^2]: C = 2 A(phi_f) r Lam(phi_a)/
    /// phi_a with dA/dphi_m = [`Self::settling_speed_phi_m_derivative`]/k0^2 (the forward
    /// sensitivity of phi_m, `crate::sensitivity`). Negative values count as 0, as in the
    /// coupling.
    pub fn face_coupling_phi_m_derivative(&self, phi_a: f64, phi_b: f64) -> f64 {
        let (pa, pb) = (phi_a.max(0.0), phi_b.max(0.0));
        let sum = pa + pb;
        if sum == 0.0 {
            return 0.0;
        }
        let pf = 0.5 * sum;
        let r = pa / sum;
        let a = self.face_darcy_numerator(pf);
        let da = self.settling_speed_phi_m_derivative(pf) / (self.k0 * self.k0);
        2.0 * r * (da * self.lam_over_phi(pa) + a * self.lam_over_phi_phi_m_derivative(pa))
    }
}

/// The bond factor U (1 - e^-U) [-] that scales lambda (paper eq. lambda).
pub fn bond_factor(u: f64) -> f64 {
    -u * (-u).exp_m1()
}

/// One cell's stress terms for the couplings of its faces ([`Model::cell_stress`]).
#[derive(Clone, Copy, Debug)]
pub struct CellStress {
    /// The cell's value as given (its sign decides the one-sided derivatives).
    phi: f64,
    /// Clamped to phi >= 0.
    p: f64,
    lam_over_phi: f64,
    lam_over_phi_sq: f64,
    lam_over_phi_derivative: f64,
}

/// A face's Darcy numerator A(phi_f) [-] and dA/dphi_f, with pa + pb ([`Model::face_darcy`]).
#[derive(Clone, Copy, Debug)]
pub struct FaceDarcy {
    sum: f64,
    a: f64,
    da: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        Model::new(&Params::default())
    }

    #[test]
    fn gravity_term_equals_darcy_factor_times_buoyancy() {
        // F v_g phi = v_s (1 - phi)(1 - phi/phi_m)^3 with v_g = k0^2 v_s (docs/model.md).
        let m = model();
        for &phi in &[1e-6, 0.1, 0.25, 0.5, 0.69] {
            let lhs = m.darcy_factor(phi) * m.k0 * m.k0 * phi;
            assert!((lhs - m.settling_speed(phi)).abs() < 1e-14, "phi = {phi}");
        }
        assert_eq!(m.settling_speed(0.0), 1.0); // a lone colloid settles at v_s
    }

    #[test]
    fn stress_coefficient_matches_papers_lambda() {
        let p = Params::default();
        let m = model();
        let phi: f64 = 0.3;
        let s: f64 = 1.0 - phi / p.phi_m;
        let alpha_inv_sq = (p.l_r / p.height).powi(2); // natural units: l_R in H
        let lam = 9.0 * alpha_inv_sq * p.z_max * p.u * (1.0 - (-p.u).exp()) * phi * phi
            / ((phi.sqrt() + s.powf(1.5) / 10.0).powi(2) * s);
        assert!((m.stress_coefficient(phi) / lam - 1.0).abs() < 1e-14);
    }

    #[test]
    fn coupling_is_finite_in_colloid_free_liquid_and_vanishes_like_phi() {
        let m = model();
        assert_eq!(m.face_coupling(0.0, 0.0), 0.0);
        assert_eq!(m.face_coupling(0.0, 0.3), 0.0);
        let c1 = m.face_coupling(1e-8, 1e-8);
        let c2 = m.face_coupling(2e-8, 2e-8);
        assert!(c1 > 0.0 && (c2 / c1 - 2.0).abs() < 1e-2, "{c1} {c2}");
        // Subnormal neighbours must not produce inf * 0.
        assert!(m.face_coupling(5e-324, 0.0).is_finite());
        // Equals F(phi_f) Lam(phi_a) away from zero.
        let (pa, pb) = (0.2, 0.4);
        let direct = m.darcy_factor(0.3) * m.stress_coefficient(pa);
        assert!((m.face_coupling(pa, pb) / direct - 1.0).abs() < 1e-13);
    }

    #[test]
    fn coupling_vanishes_towards_maximum_packing() {
        // F ~ s^3, Lam ~ 1/s: F Lam ~ s^2 -> 0 as phi -> phi_m.
        let m = model();
        let near = |eps: f64| m.face_coupling(m.phi_m - eps, m.phi_m - eps);
        let ratio = near(1e-4) / near(2e-4);
        assert!((ratio - 0.25).abs() < 1e-3, "{ratio}");
    }

    #[test]
    fn coupling_derivatives_match_central_differences() {
        let m = model();
        for &(pa, pb) in &[
            (0.25, 0.25),
            (0.1, 0.6),
            (0.6, 0.1),
            (1e-3, 0.3),
            (0.3, 1e-3),
            (0.69, 0.68),
        ] {
            let (_, da, db) = m.face_coupling_with_derivatives(pa, pb);
            let (fa, fb) = crate::test_util::partials(|a, b| m.face_coupling(a, b), pa, pb, 1e-7);
            assert!(
                (da - fa).abs() <= 1e-6 * fa.abs().max(1e-3),
                "{pa} {pb}: {da} vs {fa}"
            );
            assert!(
                (db - fb).abs() <= 1e-6 * fb.abs().max(1e-3),
                "{pa} {pb}: {db} vs {fb}"
            );
        }
        // One-sided at the empty pair: forward difference in phi_a.
        let (_, da, db) = m.face_coupling_with_derivatives(0.0, 0.0);
        let h = 1e-12; // the coupling has a sqrt(phi) correction: the forward error is O(sqrt(h))
        assert!((da - m.face_coupling(h, 0.0) / h).abs() < 1e-4 * da);
        assert_eq!(db, 0.0);
    }

    #[test]
    fn expanded_lam_denominator_equals_the_factored_form() {
        let m = model();
        for &phi in &[0.0, 5e-324, 1e-300, 1e-8, 0.1, 0.25, 0.5, 0.69, 0.7 - 1e-12] {
            let s = m.s(phi);
            let expanded = m.lam_over_phi_sq(phi);
            // Paper eq. lambda as printed: Lam/phi^2 = B / ([sqrt(phi) + s^(3/2)/10]^2 s).
            let w = phi.sqrt() + 0.1 * s * s.sqrt();
            let factored = m.stress_prefactor / (w * w * s);
            assert!(
                (expanded / factored - 1.0).abs() < 1e-14,
                "phi = {phi}: {expanded} vs {factored}"
            );
        }
    }

    #[test]
    fn settling_derivative_matches_central_difference() {
        let m = model();
        for &phi in &[0.0, 0.2, 0.5, 0.69] {
            let h = 1e-6;
            let fd = (m.settling_speed(phi + h) - m.settling_speed(phi - h)) / (2.0 * h);
            assert!((m.settling_speed_derivative(phi) - fd).abs() < 1e-8);
        }
    }

    #[test]
    fn phi_m_derivatives_match_central_differences() {
        let m = model();
        let h = 1e-6;
        let at = |dm: f64| Model {
            phi_m: m.phi_m + dm,
            ..m
        };
        let fd = |f: &dyn Fn(&Model) -> f64| (f(&at(h)) - f(&at(-h))) / (2.0 * h);
        for &phi in &[0.0, 1e-4, 0.2, 0.5, 0.69] {
            let d = m.settling_speed_phi_m_derivative(phi);
            let f = fd(&|x: &Model| x.settling_speed(phi));
            assert!(
                (d - f).abs() < 1e-7 * f.abs().max(1.0),
                "G at {phi}: {d} vs {f}"
            );
        }
        for &(pa, pb) in &[
            (0.25, 0.25),
            (0.1, 0.6),
            (0.6, 0.1),
            (1e-3, 0.3),
            (0.69, 0.68),
        ] {
            let d = m.face_coupling_phi_m_derivative(pa, pb);
            let f = fd(&|x: &Model| x.face_coupling(pa, pb));
            assert!((d - f).abs() < 1e-6 * f.abs(), "C({pa}, {pb}): {d} vs {f}");
        }
        assert_eq!(m.face_coupling_phi_m_derivative(0.0, 0.3), 0.0);
    }

    #[test]
    fn bond_factor_is_accurate_for_weak_bonds() {
        assert!((bond_factor(30.0) - 30.0).abs() < 1e-11);
        assert!((bond_factor(1e-10) - 1e-20).abs() < 1e-30);
    }
}
