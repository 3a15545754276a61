//! The face values of phi that the volume-balance fluxes carry (docs/model.md, "Discretisation":
//! upwind fluxes J = v_c phi_face): the paper's first-order upwind cell value, or a limited
//! piecewise-linear (MUSCL) reconstruction evaluated on the upwind side of the face.
//!
//! Why MUSCL: during the linear collapse the falling interface is a contact discontinuity (it
//! moves with the colloids), which first-order upwind smears over a width that shrinks only like
//! N^-0.35 on the default case (docs/transport.md), so h(t) barely converges in N. A
//! limited second-order reconstruction keeps the front within a few cells.
//!
//! Reconstruction in cell k (width dz): phi(z) = phi_k + delta_k (z - z_k)/dz, with the limited
//! difference delta_k = L(a, b) of the backward and forward differences a = phi_k - phi_{k-1},
//! b = phi_{k+1} - phi_k (van Leer's MUSCL; LeVeque, *Finite Volume Methods for Hyperbolic
//! Problems*, 2002, sec. 6.9-6.12). The two wall cells take delta = 0 (no ghost values are
//! needed: the walls carry no flux). Every limiter here is TVD (|delta| <= 2 min(|a|, |b|),
//! delta = 0 at extrema), so each face value lies between the two cell averages beside it: face
//! values stay in [0, phi_m) whenever the cells do, and an empty cell (phi = 0) next to the
//! supernatant has delta = 0.
//!
//! Face i (between cells i-1 and i) carries the value of its upwind cell at the face: the bottom
//! value phi_i - delta_i / 2 of the cell above when v_i < 0 (colloids fall), the top value
//! phi_{i-1} + delta_{i-1} / 2 of the cell below otherwise. The fluxes still telescope, so mass
//! is conserved to round-off whatever the face values are.

use super::volume_balance;
pub use crate::physics::scheme::{Limiter, TransportKind};
use serde::{Deserialize, Serialize};

impl Limiter {
    /// The limited difference delta = L(a, b) of the backward difference `a` and the forward
    /// difference `b` [-]; 0 unless a and b have the same sign.
    #[inline]
    pub fn limit(self, a: f64, b: f64) -> f64 {
        self.limit_with_derivatives(a, b).0
    }

    /// delta = L(a, b) with its partial derivatives (dL/da, dL/db), one-sided where L has a kink
    /// (the branch that the value takes).
    #[inline]
    pub fn limit_with_derivatives(self, a: f64, b: f64) -> (f64, f64, f64) {
        if a * b <= 0.0 || a.is_nan() || b.is_nan() {
            return (0.0, 0.0, 0.0);
        }
        let sign = if a > 0.0 { 1.0 } else { -1.0 };
        let (x, y) = (a.abs(), b.abs()); // both > 0; the result is sign * l(x, y)
        match self {
            Limiter::Minmod => {
                if x <= y {
                    (a, 1.0, 0.0)
                } else {
                    (b, 0.0, 1.0)
                }
            }
            Limiter::VanLeer => {
                // 2ab/(a + b): d/da = 2b^2/(a + b)^2, d/db = 2a^2/(a + b)^2 (sign-symmetric).
                // (a + b)^2 underflows for |a|, |b| < 1e-154, which the nearly empty cells
                // above the front reach: there the derivatives are squares of ratios instead.
                let s = a + b;
                let s2 = s * s;
                if s2 >= f64::MIN_POSITIVE {
                    (2.0 * a * b / s, 2.0 * b * b / s2, 2.0 * a * a / s2)
                } else {
                    let (rb, ra) = (b / s, a / s);
                    (2.0 * a * b / s, 2.0 * rb * rb, 2.0 * ra * ra)
                }
            }
            Limiter::Mc => {
                let c = 0.5 * (x + y);
                if 2.0 * x <= c.min(2.0 * y) {
                    (2.0 * a, 2.0, 0.0)
                } else if 2.0 * y <= c {
                    (2.0 * b, 0.0, 2.0)
                } else {
                    (sign * c, 0.5, 0.5)
                }
            }
            Limiter::Superbee => {
                // max(min(2x, y), min(x, 2y)).
                let (p, dp) = if 2.0 * x <= y {
                    (2.0 * x, (2.0, 0.0))
                } else {
                    (y, (0.0, 1.0))
                };
                let (q, dq) = if x <= 2.0 * y {
                    (x, (1.0, 0.0))
                } else {
                    (2.0 * y, (0.0, 2.0))
                };
                let (v, d) = if p >= q { (p, dp) } else { (q, dq) };
                (sign * v, d.0, d.1)
            }
            Limiter::VanAlbada => {
                // ab(a + b)/(a^2 + b^2). q^2 underflows for |a|, |b| < 1e-77 (NaN derivatives);
                // L is homogeneous of degree 1, so its derivatives are of degree 0 and are then
                // taken at (a, b)/max(|a|, |b|).
                let q = a * a + b * b;
                let num = a * b * (a + b);
                let derivatives = |a: f64, b: f64| {
                    let q = a * a + b * b;
                    let num = a * b * (a + b);
                    (
                        (b * (2.0 * a + b) * q - num * 2.0 * a) / (q * q),
                        (a * (a + 2.0 * b) * q - num * 2.0 * b) / (q * q),
                    )
                };
                let (da, db) = if q * q >= f64::MIN_POSITIVE {
                    derivatives(a, b)
                } else {
                    let m = x.max(y);
                    derivatives(a / m, b / m)
                };
                (num / q, da, db)
            }
        }
    }
}

impl crate::physics::Params {
    /// The transport scheme with its limiter.
    pub fn transport_scheme(&self) -> Transport {
        self.transport.with_limiter(self.limiter)
    }
}

impl TransportKind {
    /// The transport with `limiter` (ignored for upwind).
    pub fn with_limiter(self, limiter: Limiter) -> Transport {
        match self {
            TransportKind::Upwind => Transport::Upwind,
            TransportKind::Muscl => Transport::Muscl(limiter),
            TransportKind::Weno5 => Transport::Weno5,
        }
    }
}

/// How the fluxes' face values are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(tag = "scheme", content = "limiter", rename_all = "lowercase")]
pub enum Transport {
    /// The upwind cell's average: the paper's first-order scheme.
    #[default]
    Upwind,
    /// The limited linear reconstruction of the upwind cell at the face: second order in smooth
    /// regions, TVD.
    Muscl(Limiter),
    /// The WENO5 reconstruction of the upwind cell at the face ([`weno5_face`]).
    Weno5,
}

impl Transport {
    /// "upwind" or "muscl/`<limiter>`", as outputs name it.
    pub fn label(self) -> String {
        match self {
            Transport::Upwind => "upwind".into(),
            Transport::Muscl(l) => format!("muscl/{}", l.name()),
            Transport::Weno5 => "weno5".into(),
        }
    }

    /// How many cells on each side of its upwind cell a face value depends on (0, 1 or 2).
    pub fn stencil_halfwidth(self) -> usize {
        match self {
            Transport::Upwind => 0,
            Transport::Muscl(_) => 1,
            Transport::Weno5 => 2,
        }
    }
}

/// Writes the limited differences delta_k of the N cells (0 in the two wall cells).
pub fn limited_differences(limiter: Limiter, phi: &[f64], delta: &mut [f64]) {
    let n = phi.len();
    delta[0] = 0.0;
    delta[n - 1] = 0.0;
    for k in 1..n.saturating_sub(1) {
        delta[k] = limiter.limit(phi[k] - phi[k - 1], phi[k + 1] - phi[k]);
    }
}

/// The face value carried through interior face i for velocity `vi`, from the limited
/// differences `delta` of [`limited_differences`].
#[inline]
pub fn face_value(phi: &[f64], delta: &[f64], vi: f64, i: usize) -> f64 {
    let (c, value) = if vi < 0.0 {
        (i, phi[i] - 0.5 * delta[i])
    } else {
        (i - 1, phi[i - 1] + 0.5 * delta[i - 1])
    };
    // A cell below the floor carries nothing (volume_balance::PHI_CARRIED).
    if volume_balance::carries(phi[c]) {
        value
    } else {
        0.0
    }
}

/// Writes the MUSCL fluxes J_i = v_i phi_face(i) (N+1 faces, zero on the walls) \[v_s\] and
/// returns the largest outflow speed max_k (outflow of cell k)/phi_k over non-empty cells \[v_s\]
/// (0 when nothing flows out), where the outflow counts each face whose upwind cell is k.
///
/// Why this speed: a cell's new value is phi_k + dt (inflow - outflow)/dz with inflow >= 0, so
/// dt <= dz / speed keeps one forward-Euler stage >= 0. With upwind face values (= phi_k) it is
/// the largest |v| over the faces that carry colloids, the paper's CFL speed; a MUSCL face value
/// can reach 2 phi_k, so the speed can be twice |v|.
pub fn muscl_fluxes(
    limiter: Limiter,
    phi: &[f64],
    v: &[f64],
    delta: &mut [f64],
    flux: &mut [f64],
) -> f64 {
    let n = phi.len();
    limited_differences(limiter, phi, delta);
    flux[0] = 0.0;
    flux[n] = 0.0;
    for i in 1..n {
        flux[i] = v[i] * face_value(phi, delta, v[i], i);
    }
    outflow_speed(phi, v, flux)
}

/// The largest outflow speed max_k (outflow of cell k)/phi_k over non-empty cells [v_s] of the
/// fluxes `flux` at velocities `v` (0 when nothing flows out); see [`muscl_fluxes`].
fn outflow_speed(phi: &[f64], v: &[f64], flux: &[f64]) -> f64 {
    let n = phi.len();
    let mut speed = 0.0f64;
    for k in 0..n {
        // Outflow of cell k: down through face k when v_k < 0, up through face k+1 when > 0.
        let down = if k >= 1 && v[k] < 0.0 { -flux[k] } else { 0.0 };
        let up = if k + 1 < n && v[k + 1] > 0.0 {
            flux[k + 1]
        } else {
            0.0
        };
        let out = down + up;
        if out > 0.0 && phi[k] > 0.0 {
            speed = speed.max(out / phi[k]);
        }
    }
    speed
}

/// WENO5-JS's small constant in its nonlinear weights [-], absolute: far below the smoothness
/// indicators of any resolved feature (the front's are ~1e-2), so the weights are the ideal
/// (linear) ones where the profile is smooth, and also in the near-empty supernatant, where
/// every indicator is below it (phi ~ 1e-9 and less): there the face values may oscillate
/// within the clamp of [`weno5_face_value`], and below [`WENO5_EMPTY`] a cell carries its own
/// value instead.
const WENO_EPSILON: f64 = 1e-12;

/// The fifth-order WENO value (Jiang & Shu, J. Comput. Phys. 126 (1996) 202, eqs. 2.8-2.10 and
/// 3.1-3.4) at the downstream face of cell `c` from the cell averages `p` = [c - 2, c - 1, c,
/// c + 1, c + 2] counted in the direction of the flow: three third-order candidates, weighted by
/// how smooth each sub-stencil is (ideal weights 1/10, 6/10, 3/10).
#[inline]
pub fn weno5_face(p: [f64; 5]) -> f64 {
    let [a, b, c, d, e] = p;
    let q0 = (2.0 * a - 7.0 * b + 11.0 * c) / 6.0;
    let q1 = (-b + 5.0 * c + 2.0 * d) / 6.0;
    let q2 = (2.0 * c + 5.0 * d - e) / 6.0;
    let sq = |x: f64| x * x;
    let b0 = 13.0 / 12.0 * sq(a - 2.0 * b + c) + 0.25 * sq(a - 4.0 * b + 3.0 * c);
    let b1 = 13.0 / 12.0 * sq(b - 2.0 * c + d) + 0.25 * sq(b - d);
    let b2 = 13.0 / 12.0 * sq(c - 2.0 * d + e) + 0.25 * sq(3.0 * c - 4.0 * d + e);
    let w0 = 0.1 / sq(WENO_EPSILON + b0);
    let w1 = 0.6 / sq(WENO_EPSILON + b1);
    let w2 = 0.3 / sq(WENO_EPSILON + b2);
    (w0 * q0 + w1 * q1 + w2 * q2) / (w0 + w1 + w2)
}

/// [`weno5_face`] and its derivatives with respect to the five averages `p`: the value by the
/// same operations (bit for bit), and with the normalised weights w_k = alpha_k / sum(alpha),
/// alpha_k = g_k / (eps + beta_k)^2,
/// d f = sum_k w_k d q_k + sum_k w_k (q_k - f) (-2 / (eps + beta_k)) d beta_k
/// (the quotient rule on f = sum alpha_k q_k / sum alpha_k with d alpha_k = -2 alpha_k
/// d beta_k / (eps + beta_k)). The weights are smooth in p (eps > 0), so this is the exact
/// derivative everywhere: the analytic Jacobian of IDA and the sensitivity tangent use it.
#[inline]
pub fn weno5_face_with_derivatives(p: [f64; 5]) -> (f64, [f64; 5]) {
    let [a, b, c, d, e] = p;
    let q = [
        (2.0 * a - 7.0 * b + 11.0 * c) / 6.0,
        (-b + 5.0 * c + 2.0 * d) / 6.0,
        (2.0 * c + 5.0 * d - e) / 6.0,
    ];
    let dq = [
        [2.0 / 6.0, -7.0 / 6.0, 11.0 / 6.0, 0.0, 0.0],
        [0.0, -1.0 / 6.0, 5.0 / 6.0, 2.0 / 6.0, 0.0],
        [0.0, 0.0, 2.0 / 6.0, 5.0 / 6.0, -1.0 / 6.0],
    ];
    let sq = |x: f64| x * x;
    // beta_k = 13/12 s_k^2 + 1/4 t_k^2 with the second and first differences s_k, t_k.
    let (s0, t0) = (a - 2.0 * b + c, a - 4.0 * b + 3.0 * c);
    let (s1, t1) = (b - 2.0 * c + d, b - d);
    let (s2, t2) = (c - 2.0 * d + e, 3.0 * c - 4.0 * d + e);
    let beta = [
        13.0 / 12.0 * sq(s0) + 0.25 * sq(t0),
        13.0 / 12.0 * sq(s1) + 0.25 * sq(t1),
        13.0 / 12.0 * sq(s2) + 0.25 * sq(t2),
    ];
    let dbeta = [
        [
            13.0 / 6.0 * s0 + 0.5 * t0,
            13.0 / 6.0 * -2.0 * s0 + 0.5 * -4.0 * t0,
            13.0 / 6.0 * s0 + 0.5 * 3.0 * t0,
            0.0,
            0.0,
        ],
        [
            0.0,
            13.0 / 6.0 * s1 + 0.5 * t1,
            13.0 / 6.0 * -2.0 * s1,
            13.0 / 6.0 * s1 - 0.5 * t1,
            0.0,
        ],
        [
            0.0,
            0.0,
            13.0 / 6.0 * s2 + 0.5 * 3.0 * t2,
            13.0 / 6.0 * -2.0 * s2 + 0.5 * -4.0 * t2,
            13.0 / 6.0 * s2 + 0.5 * t2,
        ],
    ];
    let alpha = [
        0.1 / sq(WENO_EPSILON + beta[0]),
        0.6 / sq(WENO_EPSILON + beta[1]),
        0.3 / sq(WENO_EPSILON + beta[2]),
    ];
    let total = alpha[0] + alpha[1] + alpha[2];
    let f = (alpha[0] * q[0] + alpha[1] * q[1] + alpha[2] * q[2]) / total;
    let mut df = [0.0; 5];
    for k in 0..3 {
        let w = alpha[k] / total;
        let pull = w * (q[k] - f) * (-2.0 / (WENO_EPSILON + beta[k]));
        for m in 0..5 {
            df[m] += w * dq[k][m] + pull * dbeta[k][m];
        }
    }
    (f, df)
}

/// The face value carried through interior face i for velocity `vi` under WENO5: the upwind
/// cell's [`weno5_face`] (cells beyond a wall repeat the wall cell: faces 1, 2, N - 2 and N - 1
/// use them; the wall faces themselves carry nothing), kept in [0, 2 phi_upwind] so that the
/// outflow speed of `outflow_speed` bounds a positive step as for MUSCL (WENO5 is not TVD: at the front it can overshoot); a cell below
/// the floor carries nothing (volume_balance::PHI_CARRIED), and an empty one, below
/// [`WENO5_EMPTY`] (an implicit solver's undershoots included), carries its own value, as
/// upwind does, so that its noise decays.
///
/// In the bed, a local maximum of `bed` or more (the upwind cell at least as full as both its
/// neighbours; `bed` = [`WENO5_BED_FRACTION`] phi_m) carries its own value, as upwind does
/// and as a TVD limiter makes MUSCL do at every extremum. Why: the velocity solve sees the
/// face mean of two cells (G(phi_f)), not a checkerboard, so at the top of a compacting bed only
/// the transport can drain a cell that is fuller than its neighbours, and WENO5's interpolated
/// face value drains it less than it fills: measured (default case, before this rule), a cell
/// driven to phi_m - 3.9e-6 at N = 400 (IDA and CVODE stalled at t = 78.3 t_s, 1.2 million
/// steps) and past phi_m at N = 1000 (`auto` failed at t = 2842.7 t_s, cell 358); with it, N = 400
/// runs to 100 t_s in 8146 CVODE steps (5522 since empty cells carry themselves) and N = 1000
/// to 1e4 t_s (docs/transport.md). The rule never acts during the collapse of the default case:
/// its profiles to t = 4 t_s were bit for bit those without it at N = 1000, 2000 and 4000.
#[inline]
pub fn weno5_face_value(phi: &[f64], vi: f64, i: usize, bed: f64) -> f64 {
    let n = phi.len() as isize;
    let (c, dir) = if vi < 0.0 {
        (i as isize, -1)
    } else {
        (i as isize - 1, 1)
    };
    let at = |k: isize| phi[(c + dir * k).clamp(0, n - 1) as usize];
    let up = at(0);
    if !volume_balance::carries(up) {
        return 0.0;
    }
    if carries_itself(up, at(-1), at(1), bed) {
        return up;
    }
    weno5_face([at(-2), at(-1), up, at(1), at(2)])
        .max(0.0)
        .min(2.0 * up)
}

/// Below this volume fraction an upwind cell is empty for WENO5 and carries its own value
/// ([`weno5_face_value`]) [-]: the default absolute tolerance, under which an implicit solver's
/// values are noise.
///
/// Why: in the supernatant every smoothness indicator (~phi^2) is far below `WENO_EPSILON`,
/// so the weights are the linear ones and the face value interpolates the solver's noise,
/// clamped to [0, 2 phi_up]; the Newton iterations then see a flux that switches between its
/// clamps as cells cross zero. Carrying the cell's own value there is upwind's monotone flux,
/// under which noise decays. Measured with CVODE, against negative cells alone carrying
/// themselves (the previous rule) and against a clamp to 0 (before that; undershoots froze):
///
/// | run (default case, WENO5) | this rule | negative cells only | clamp to 0 |
/// |---|---|---|---|
/// | N = 1000 to t = 50, rtol 1e-8, atol 1e-10 | 18652 steps, 300 Newton failures, min phi -1.5e-79 | 23202, 3303, -1.4e-11 | 20256, 1437, -2.7e-8 |
/// | N = 2000 to t = 4, rtol 1e-6, atol 1e-10 | 10443, 346, -1.5e-10 | 10813, 504, -5.3e-11 | 11930, 493, -3.4e-9 |
/// | N = 4000 to t = 4, rtol 1e-6, atol 1e-10 | 19238, 1559, -9.5e-13 | 19731, 1880, -2.9e-11 | 19024, 701, -3.4e-9 |
///
/// IDA took 6796 steps against 7201 (N = 1000, rtol 1e-6), `auto` 9761 against 12179, and on
/// N = 400 to t = 100 t_s CVODE 5522 against 8123 and IDA 7445 against 14314. The semi-discrete
/// solution moves little: h(t <= 4) by at most 2.1e-7 H (N = 4000, CVODE at rtol 1e-8, atol
/// 1e-12), 40x below the continuum value's bar (docs/transport.md). A larger threshold reaches
/// into the foot of the front, whose cells then switch schemes as it passes: 1e-6 took 18939 steps where this one takes 6040 (N =
/// 1000 to t = 4, rtol 1e-6, atol 1e-10). At a looser atol (1e-8) part of the noise lies above
/// it, and the steps went either way (N = 2000: 8430 against 7667; N = 4000: 12846 against
/// 13145). Clamping negative cells to 0 takes 11591 at N = 4000, but it freezes an
/// undershoot of -1.7e-7 at N = 2000.
pub const WENO5_EMPTY: f64 = 1e-10;

/// Whether an upwind cell of value `up` (neighbours `a` upstream, `b` downstream) carries its
/// own value under WENO5: empty ([`WENO5_EMPTY`]) or a maximum of the bed ([`is_bed_maximum`]).
#[inline]
pub fn carries_itself(up: f64, a: f64, b: f64, bed: f64) -> bool {
    up < WENO5_EMPTY || is_bed_maximum(up, a, b, bed)
}

/// The fraction of phi_m above which a local maximum carries its own value under WENO5
/// ([`weno5_face_value`]) [-]: the bed, where the packing constraint acts (the debris and the
/// gel above the bed stay below it during the collapse of the default case: 0.25-0.45).
pub const WENO5_BED_FRACTION: f64 = 0.8;

/// Whether an upwind cell of value `up` with neighbours `a`, `b` is a local maximum in the bed
/// (`up` >= `bed`), where WENO5 carries `up` itself ([`weno5_face_value`]). Maxima only: with
/// minima too (up - a)(b - up) <= 0, `auto` to 1e4 t_s (N = 1000) failed at t = 9777 t_s (cell
/// 357 past phi_m), where with maxima only it passed (65274 steps).
#[inline]
pub fn is_bed_maximum(up: f64, a: f64, b: f64, bed: f64) -> bool {
    up >= bed && up >= a && up >= b
}

/// Writes the WENO5 fluxes J_i = v_i phi_face(i) (N+1 faces, zero on the walls) \[v_s\] and
/// returns the outflow speed of [`muscl_fluxes`]; `bed` as in [`weno5_face_value`].
pub fn weno5_fluxes(phi: &[f64], v: &[f64], flux: &mut [f64], bed: f64) -> f64 {
    let n = phi.len();
    flux[0] = 0.0;
    flux[n] = 0.0;
    for i in 1..n {
        flux[i] = v[i] * weno5_face_value(phi, v[i], i, bed);
    }
    outflow_speed(phi, v, flux)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiters_are_tvd_symmetric_and_consistent() {
        let pairs = [
            (1.0, 1.0),
            (0.3, 1.0),
            (1.0, 0.3),
            (-0.2, -0.9),
            (0.1, 2.5),
            (2.5, 0.1),
        ];
        for l in Limiter::ALL {
            assert_eq!(l.limit(1.0, -1.0), 0.0, "{l:?}");
            assert_eq!(l.limit(0.0, 1.0), 0.0, "{l:?}");
            // A linear profile is reconstructed exactly.
            assert!((l.limit(0.7, 0.7) - 0.7).abs() < 1e-15, "{l:?}");
            for (a, b) in pairs {
                let d = l.limit(a, b);
                // TVD region: same sign, |delta| <= 2 min(|a|, |b|).
                assert!(d * a >= 0.0, "{l:?} {a} {b}");
                assert!(d.abs() <= 2.0 * a.abs().min(b.abs()) * (1.0 + 1e-15));
                // Symmetric in its arguments and odd.
                assert!((d - l.limit(b, a)).abs() < 1e-15, "{l:?} {a} {b}");
                assert!((d + l.limit(-a, -b)).abs() < 1e-15, "{l:?} {a} {b}");
            }
        }
    }

    #[test]
    fn weno5_is_exact_on_quadratics_and_bounded_at_a_jump() {
        // Cell averages of q(z) = 1 + 2z - 3z^2 on unit cells [k, k+1]: every candidate
        // reproduces q at the face z = 3, so the weights do not matter.
        let avg = |k: f64| 1.0 + (2.0 * k + 1.0) - (3.0 * k * k + 3.0 * k + 1.0);
        let face = weno5_face([avg(0.0), avg(1.0), avg(2.0), avg(3.0), avg(4.0)]);
        let exact = 1.0 + 2.0 * 3.0 - 3.0 * 9.0;
        assert!((face - exact).abs() < 1e-12, "{face} vs {exact}");
        // A jump right after the upwind cell: the smooth upwind sub-stencil wins.
        let f = weno5_face([0.25, 0.25, 0.25, 0.0, 0.0]);
        assert!((f - 0.25).abs() < 1e-6, "{f}");
        // Face values through a wall, a draining cell and an empty one stay in [0, 2 phi_up].
        let phi = [0.6, 0.6, 0.3, 1e-3, 0.0, 0.0];
        for i in 1..phi.len() {
            for vi in [-1.0, 1.0] {
                let up = if vi < 0.0 { phi[i] } else { phi[i - 1] };
                let f = weno5_face_value(&phi, vi, i, f64::INFINITY);
                assert!((0.0..=2.0 * up).contains(&f), "face {i}, v {vi}: {f}");
            }
        }
        assert_eq!(
            weno5_face_value(&[0.2, -1e-9, 0.2], -1.0, 1, f64::INFINITY),
            -1e-9
        );
        // An empty upwind cell (below WENO5_EMPTY) between full ones carries itself, where
        // WENO5 would give it twice its value (the clamp); just above, WENO5 interpolates.
        let empty = 0.5 * WENO5_EMPTY;
        assert_eq!(
            weno5_face_value(&[0.2, 0.2, empty, 0.2, 0.2], 1.0, 3, f64::INFINITY),
            empty
        );
        let above = 2.0 * WENO5_EMPTY;
        assert_eq!(
            weno5_face_value(&[0.2, 0.2, above, 0.2, 0.2], 1.0, 3, f64::INFINITY),
            weno5_face([0.2, 0.2, above, 0.2, 0.2]).clamp(0.0, 2.0 * above)
        );
        // A bed maximum carries itself; below the bed fraction WENO5 interpolates.
        let peak = [0.5, 0.6, 0.69, 0.62, 0.6];
        assert_eq!(weno5_face_value(&peak, -1.0, 2, 0.56), 0.69);
        assert!(weno5_face_value(&peak, -1.0, 2, 0.7) < 0.69);
    }

    #[test]
    fn limiter_derivatives_match_difference_quotients() {
        for l in Limiter::ALL {
            for (a, b) in [
                (0.3, 1.0),
                (1.0, 0.37),
                (-0.2, -0.9),
                (0.5, 0.6),
                (0.1, 0.33),
            ] {
                let (_, da, db) = l.limit_with_derivatives(a, b);
                let (fa, fb) = crate::test_util::partials(|a, b| l.limit(a, b), a, b, 1e-7);
                assert!(
                    (da - fa).abs() < 1e-6,
                    "{l:?} d/da at {a},{b}: {da} vs {fa}"
                );
                assert!(
                    (db - fb).abs() < 1e-6,
                    "{l:?} d/db at {a},{b}: {db} vs {fb}"
                );
                // Derivatives of degree 0 down to the nearly empty cells' differences, where
                // squares underflow (below |a b| ~ 1e-308 the limiter is 0, flat).
                for scale in [1e-80, 1e-120, 1e-150] {
                    let (sv, sa, sb) = l.limit_with_derivatives(a * scale, b * scale);
                    assert!(
                        (sa - da).abs() < 1e-12 && (sb - db).abs() < 1e-12,
                        "{l:?} at ({a}, {b}) x {scale}: ({sa}, {sb}) vs ({da}, {db})"
                    );
                    assert!(sv.is_finite(), "{l:?} x {scale}: {sv}");
                }
            }
        }
    }

    #[test]
    fn face_values_stay_between_neighbours_and_step_keeps_positivity() {
        let phi = [0.6, 0.5, 0.45, 0.25, 0.24, 0.0, 0.0, 0.1, 0.0];
        let n = phi.len();
        let v: Vec<f64> = (0..=n)
            .map(|i| {
                if i == 0 || i == n {
                    0.0
                } else {
                    -0.3 - 0.01 * i as f64
                }
            })
            .collect();
        for l in Limiter::ALL {
            let (mut delta, mut flux) = (vec![0.0; n], vec![0.0; n + 1]);
            let dz = 1.0 / n as f64;
            let speed = muscl_fluxes(l, &phi, &v, &mut delta, &mut flux);
            let step = dz / speed;
            for i in 1..n {
                let f = flux[i] / v[i];
                let (lo, hi) = (phi[i - 1].min(phi[i]), phi[i - 1].max(phi[i]));
                assert!(f >= lo - 1e-15 && f <= hi + 1e-15, "{l:?} face {i}: {f}");
            }
            // One forward-Euler stage at that step leaves every cell >= 0.
            for k in 0..n {
                let next = phi[k] + step * (flux[k] - flux[k + 1]) / dz;
                assert!(next >= -1e-15, "{l:?} cell {k}: {next}");
            }
        }
    }
}
