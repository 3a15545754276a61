//! The tangent of the reduced ODE's rate d(phi)/dt = f(phi; q): the exact directional
//! derivative (df/dphi) s + df/dq, from the DAE's analytic Jacobian (the forward-sensitivity
//! right-hand side of [`crate::sensitivity`]).
//!
//! The CVODE column solves the velocity problem inside f: with the DAE residual of
//! [`super::jacobian`], r_phi = phi' + R(phi, v) and r_v = V(phi, v; q), f(phi; q) = -R(phi, v)
//! where V(phi, v; q) = 0. Differentiating V = 0 along (s, dq):
//!
//! ```text
//!     dv = -(dV/dv)^-1 [(dV/dphi) s + (dV/dq) dq],      (dV/dv tridiagonal, diagonally dominant)
//!     df = -[(dR/dphi) s + (dR/dv) dv],
//! ```
//!
//! so one tangent costs one band product with the velocity rows, one tridiagonal solve and one
//! band product with the flux rows. The dense df/dphi (the velocity at one face depends on phi
//! everywhere) is never formed, and nothing is differenced: no increment to choose, no round-off
//! noise of a quotient. R does not depend on the model's coefficients.

use super::grid::Grid;
use super::jacobian::{self, BandSink, Coefficient, DaeLayout};
use super::reconstructed_dae;
use super::transport::Transport;
use crate::physics::Model;

/// A (2N-1)-square band matrix with equal half-bandwidths `half`, stored row by row, each row
/// as its 2 half + 1 diagonals (entries outside the matrix stay 0).
#[derive(Clone, Debug)]
struct RowBand {
    half: usize,
    data: Vec<f64>,
}

impl RowBand {
    fn width(&self) -> usize {
        2 * self.half + 1
    }

    /// Row `row`'s entry of column `col` (|row - col| <= half).
    #[inline]
    fn at(&self, row: usize, col: usize) -> f64 {
        self.data[row * self.width() + col + self.half - row]
    }

    /// Row `row` times the vector whose entry c is `padded[c + half]` (`half` zeros each side),
    /// so that every row is the same dot product of width W = 2 half + 1 (a constant, so that
    /// it unrolls).
    #[inline]
    fn row_times<const W: usize>(&self, row: usize, padded: &[f64]) -> f64 {
        let coefficients: &[f64; W] = self.data[row * W..(row + 1) * W]
            .try_into()
            .expect("W is the band's width");
        let x: &[f64; W] = padded[row..row + W].try_into().expect("padded");
        let mut sum = 0.0;
        for j in 0..W {
            sum += coefficients[j] * x[j];
        }
        sum
    }

    /// [`Self::row_times`] for a velocity row, whose entries all lie within the upwind band
    /// (v_(i-1), v_i, v_(i+1) and the two cells beside face i: [`jacobian::BANDWIDTHS`], the
    /// same for every transport): only those five diagonals are multiplied.
    #[inline]
    fn velocity_row_times<const W: usize>(&self, row: usize, padded: &[f64]) -> f64 {
        const V: usize = 2 * jacobian::BANDWIDTHS.0 + 1;
        let skip = (W - V) / 2;
        let start = row * W + skip;
        let coefficients: &[f64; V] = self.data[start..start + V]
            .try_into()
            .expect("the band is at least the upwind band");
        let x: &[f64; V] = padded[row + skip..row + skip + V]
            .try_into()
            .expect("padded");
        let mut sum = 0.0;
        for j in 0..V {
            sum += coefficients[j] * x[j];
        }
        sum
    }
}

impl BandSink for RowBand {
    fn set(&mut self, row: usize, col: usize, value: f64) {
        let w = self.width();
        self.data[row * w + col + self.half - row] = value;
    }
}

/// The linearisation of the rate at one state, applied to any number of directions.
#[derive(Clone, Debug)]
pub struct RateTangent {
    grid: Grid,
    transport: Transport,
    band: RowBand,
    /// d r_v/dq at the linearisation point, per [`Coefficient`] (N+1 faces each).
    dv_dq: [Vec<f64>; 2],
    /// Interleaved DAE state [phi, v] of the linearisation point.
    y: Vec<f64>,
    /// The interleaved direction [s, dv], with `half` zeros on each side ([`RowBand::row_times`]).
    x: Vec<f64>,
    /// Thomas' factors of dV/dv per face: the coupling to the face below, the eliminated
    /// coupling to the face above, and the inverse pivot (the matrix is the same for every
    /// direction, so it is factored once per linearisation).
    lower: Vec<f64>,
    ratio: Vec<f64>,
    inv_pivot: Vec<f64>,
    /// Scratch: gathered phi (N), v (N+1), the eliminated right-hand side (N+1).
    phi: Vec<f64>,
    v: Vec<f64>,
    reduced: Vec<f64>,
}

impl RateTangent {
    /// Workspace for `transport` on `grid`.
    pub fn new(grid: &Grid, transport: Transport) -> Self {
        let layout = DaeLayout::new(grid.cells);
        let (mu, ml) = reconstructed_dae::bandwidths(transport);
        let half = mu.max(ml);
        let faces = vec![0.0; grid.faces()];
        Self {
            grid: *grid,
            transport,
            band: RowBand {
                half,
                data: vec![0.0; layout.len() * (2 * half + 1)],
            },
            dv_dq: [faces.clone(), faces.clone()],
            y: vec![0.0; layout.len()],
            x: vec![0.0; layout.len() + 2 * half],
            lower: faces.clone(),
            ratio: faces.clone(),
            inv_pivot: faces.clone(),
            phi: vec![0.0; grid.cells],
            v: faces.clone(),
            reduced: faces,
        }
    }

    /// Linearises the rate of `model` at the state `phi` (N cells) with its face velocities `v`
    /// (N+1, from the velocity solve at `phi`).
    pub fn linearise(&mut self, model: &Model, phi: &[f64], v: &[f64]) {
        let n = self.grid.cells;
        let layout = DaeLayout::new(n);
        layout.scatter(phi, v, &mut self.y);
        self.band.data.fill(0.0);
        reconstructed_dae::jacobian(
            model,
            &self.grid,
            self.transport,
            &self.y,
            0.0,
            &mut self.band,
            &mut self.phi,
            &mut self.v,
        );
        let [d_phi_m, d_b] = &mut self.dv_dq;
        jacobian::velocity_rows_derivatives(model, &self.grid, phi, v, d_phi_m, d_b);
        // Thomas' factors of the tridiagonal dV/dv (rows and columns v_1..v_(N-1)), eliminated
        // upwards from face 1: dv_i = reduced_i - ratio_i dv_(i+1).
        let mut ratio_below = 0.0;
        for i in 1..n {
            let row = layout.v(i);
            let lower = if i > 1 {
                self.band.at(row, layout.v(i - 1))
            } else {
                0.0
            };
            let upper = if i + 1 < n {
                self.band.at(row, layout.v(i + 1))
            } else {
                0.0
            };
            let inv_pivot = 1.0 / (self.band.at(row, row) - lower * ratio_below);
            self.lower[i] = lower;
            self.inv_pivot[i] = inv_pivot;
            self.ratio[i] = upper * inv_pivot;
            ratio_below = self.ratio[i];
        }
    }

    /// Writes (df/dphi) s + w df/dq into `out` [1/t_s per unit of the direction] at the last
    /// linearisation point, for `forcing` = Some((q, w)); None gives (df/dphi) s alone.
    pub fn apply(&mut self, s: &[f64], forcing: Option<(Coefficient, f64)>, out: &mut [f64]) {
        match self.band.width() {
            5 => self.apply_width::<5>(s, forcing, out),
            9 => self.apply_width::<9>(s, forcing, out),
            13 => self.apply_width::<13>(s, forcing, out),
            w => unreachable!("band width {w}: upwind is 5, MUSCL 9, WENO5 13"),
        }
    }

    fn apply_width<const W: usize>(
        &mut self,
        s: &[f64],
        forcing: Option<(Coefficient, f64)>,
        out: &mut [f64],
    ) {
        let n = self.grid.cells;
        let h = self.band.half;
        let layout = DaeLayout::new(n);
        // x = [s, 0] (the padding stays 0).
        for (k, &sk) in s.iter().enumerate() {
            self.x[h + layout.phi(k)] = sk;
        }
        for i in 1..n {
            self.x[h + layout.v(i)] = 0.0;
        }
        let (forcing, weight) = match forcing {
            Some((Coefficient::PhiM, w)) => (&self.dv_dq[0], w),
            Some((Coefficient::StressPrefactor, w)) => (&self.dv_dq[1], w),
            None => (&self.dv_dq[0], 0.0),
        };
        // (dV/dv) dv = -[(dV/dphi) s + w dV/dq], by the factors of `linearise`.
        let mut reduced_below = 0.0;
        for (i, &dq) in forcing.iter().enumerate().take(n).skip(1) {
            let rhs = -(self.band.velocity_row_times::<W>(layout.v(i), &self.x) + weight * dq);
            reduced_below = (rhs - self.lower[i] * reduced_below) * self.inv_pivot[i];
            self.reduced[i] = reduced_below;
        }
        let mut above = 0.0;
        for i in (1..n).rev() {
            above = self.reduced[i] - self.ratio[i] * above;
            self.x[h + layout.v(i)] = above;
        }
        for (k, o) in out.iter_mut().enumerate() {
            *o = -self.band.row_times::<W>(layout.phi(k), &self.x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretisation::{Column, Limiter};
    use crate::physics::Params;

    /// A rough state with a bed, a front, a debris bump and empty cells at the top.
    fn rough(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let z = (k as f64 + 0.5) / n as f64;
                if z > 0.8 {
                    0.0
                } else {
                    0.25 + 0.3 * (-(z / 0.15).powi(2)).exp() + 0.05 * (9.0 * z).sin().powi(2)
                }
            })
            .collect()
    }

    fn rate(column: &mut Column, phi: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; phi.len()];
        column.rate(phi, &mut out).unwrap();
        out
    }

    /// `analytic` against (plus - minus)/(2 step) to 1e-6 of its largest entry (nonzero).
    fn assert_central_difference(
        analytic: &[f64],
        plus: &[f64],
        minus: &[f64],
        step: f64,
        what: &str,
    ) {
        let scale = analytic.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(scale > 0.0, "{what}: zero");
        for (k, a) in analytic.iter().enumerate() {
            let fd = (plus[k] - minus[k]) / (2.0 * step);
            assert!(
                (a - fd).abs() < 1e-6 * scale,
                "{what}, cell {k}: {a} vs {fd}"
            );
        }
    }

    #[test]
    fn the_tangent_is_the_derivative_of_the_rate() {
        let n = 40;
        let model = Model::new(&Params::default());
        let phi = rough(n);
        let dir: Vec<f64> = (0..n)
            .map(|k| {
                if phi[k] > 0.0 {
                    (0.7 * k as f64).cos() * 1e-2
                } else {
                    0.0
                }
            })
            .collect();
        for transport in [
            Transport::Upwind,
            Transport::Muscl(Limiter::VanAlbada),
            Transport::Weno5,
        ] {
            let mut column = Column::with_transport(model, n, transport);
            let v = column.velocity(&phi).unwrap().to_vec();
            let mut tangent = RateTangent::new(&column.grid, transport);
            tangent.linearise(&model, &phi, &v);
            let mut js = vec![0.0; n];
            tangent.apply(&dir, None, &mut js);
            let e = 1e-6;
            let plus: Vec<f64> = phi.iter().zip(&dir).map(|(p, d)| p + e * d).collect();
            let minus: Vec<f64> = phi.iter().zip(&dir).map(|(p, d)| p - e * d).collect();
            let (fp, fm) = (rate(&mut column, &plus), rate(&mut column, &minus));
            assert_central_difference(&js, &fp, &fm, e, &format!("{transport:?} J s"));
            for q in [Coefficient::PhiM, Coefficient::StressPrefactor] {
                let zero = vec![0.0; n];
                let mut dq = vec![0.0; n];
                tangent.apply(&zero, Some((q, 1.0)), &mut dq);
                let shifted = |d: f64| match q {
                    Coefficient::PhiM => Model {
                        phi_m: model.phi_m + d,
                        ..model
                    },
                    Coefficient::StressPrefactor => Model {
                        stress_prefactor: model.stress_prefactor + d,
                        ..model
                    },
                };
                let h = 1e-6
                    * match q {
                        Coefficient::PhiM => model.phi_m,
                        Coefficient::StressPrefactor => model.stress_prefactor,
                    };
                column.model = shifted(h);
                let fp = rate(&mut column, &phi);
                column.model = shifted(-h);
                let fm = rate(&mut column, &phi);
                column.model = model;
                assert_central_difference(&dq, &fp, &fm, h, &format!("{transport:?} {q:?}"));
            }
        }
    }
}
