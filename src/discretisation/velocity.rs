//! The instantaneous velocity problem (docs/model.md, "Closures"):
//! `v_c - F(phi) d/dz( Lam(phi) dv_c/dz ) = -G(phi)`, `v_c(0) = v_c(1) = 0`, in natural units.
//!
//! Discretised on the staggered grid with the stress `Lam_k (v_{k+1} - v_k)/dz` living in cell k
//! and F, G taken at the face from the arithmetic mean of the two cells. At interior face i
//! (between cells i-1 and i):
//!
//! `v_i - [C+_i (v_{i+1} - v_i) - C-_i (v_i - v_{i-1})] / dz^2 = -G(phi_f)`,
//! `C+_i = F(phi_f) Lam(phi_i)`, `C-_i = F(phi_f) Lam(phi_{i-1})`.
//!
//! The matrix is a strictly diagonally dominant M-matrix and the right-hand side is <= 0, so the
//! solution satisfies -1 <= v <= 0 (in v_s): colloids never move up. O(N), no pivoting needed,
//! no allocation after construction.
//!
//! Arranged for speed (about 2.6x the single Thomas sweep first written, benches/kernels.rs):
//! a per-cell and a per-face pass that vectorise (one square root per cell, one division per
//! face), then Thomas' elimination run from both walls at once as two independent linear
//! recurrences (continuants; no division on their critical paths) meeting in the middle, and
//! the back substitution outwards from there. The passes are also compiled for AVX2 and chosen
//! at run time (`multiversion`); without FMA contraction (Rust never contracts) both forms
//! perform the same IEEE operations, so the results are bit for bit the same.

use super::grid::Grid;
use crate::physics::Model;
use multiversion::multiversion;

/// Coefficients of the velocity equation at one interior face.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaceCoefficients {
    /// C+ = F(phi_f) Lam(cell above) [H^2].
    pub upper: f64,
    /// C- = F(phi_f) Lam(cell below) [H^2].
    pub lower: f64,
    /// G(phi_f) \[v_s\].
    pub gravity: f64,
}

/// The coefficients at interior face `i` (1 <= i <= N-1) for the state `phi`.
#[inline]
pub fn face_coefficients(model: &Model, phi: &[f64], i: usize) -> FaceCoefficients {
    let (below, above) = (phi[i - 1], phi[i]);
    let pf = (0.5 * (below + above)).max(0.0);
    FaceCoefficients {
        upper: model.face_coupling(above, below),
        lower: model.face_coupling(below, above),
        gravity: model.settling_speed(pf),
    }
}

/// Cells below this volume fraction (2^-300) do not couple across their faces (see
/// `face_couplings`: the coupling would be below 1e-70, far below the rounding of v).
const PHI_FLOOR: f64 = super::volume_balance::PHI_CARRIED;

/// Rescaling threshold of the sweeps' continuants (2^600): they grow by a factor >= 1 per face.
const HUGE: f64 = 4.149515568880993e180;
/// Its inverse 2^-600: multiplying by a power of two is exact, so rescaling changes no ratio.
const TINY: f64 = 2.409919865102884e-181;

/// The smallest coupling C/dz^2 kept (2^-500): a product of two kept couplings is a normal number.
pub(crate) const FLOOR: f64 = 3.054936363499605e-151;

/// The coefficients of the velocity equation on every interior face of one grid, arranged for
/// speed in passes that vectorise: what [`VelocitySolver::solve`] solves with, and what the
/// DAE residual ([`super::jacobian::composed_residual`]) evaluates its velocity rows with.
///
/// Same coefficients as [`face_coefficients`] (a unit test holds them to it): with
/// `A = F phi = (1 - phi)(1 - phi/phi_m)^3 / k0^2` and `Lam = B phi^2 / W` per cell
/// ([`Model::lam_denominator`]), `C+ = 2 B A(phi_f) phi_i^2 / ((phi_(i-1) + phi_i) W_i)` (and
/// C- likewise), `G = k0^2 A(phi_f)`; negative trial values count as 0, cells below 2^-300 as
/// empty and couplings below `FLOOR` as none.
#[derive(Clone, Debug)]
pub struct VelocityCoefficients {
    /// W_k = [sqrt(phi) + s^(3/2)/10]^2 s per cell (Lam = B phi^2 / W).
    lam_denominator: Vec<f64>,
    /// C-_i / dz^2 per face [1]: the coupling to the face below.
    lower: Vec<f64>,
    /// C+_i / dz^2 per face [1]: the coupling to the face above.
    upper: Vec<f64>,
    /// -G(phi_f) per face [v_s]: the right-hand side.
    rhs: Vec<f64>,
}

impl VelocityCoefficients {
    /// Workspace for `grid`.
    pub fn new(grid: &Grid) -> Self {
        let faces = vec![0.0; grid.faces()];
        Self {
            lam_denominator: vec![0.0; grid.cells],
            lower: faces.clone(),
            upper: faces.clone(),
            rhs: faces,
        }
    }

    /// The coefficients of the state `phi` (N cells; N >= 2).
    pub fn assemble(&mut self, model: &Model, grid: &Grid, phi: &[f64]) {
        let inv_phi_m = 1.0 / model.phi_m;
        cell_denominators(model, inv_phi_m, phi, &mut self.lam_denominator);
        // 2 B / (k0^2 dz^2): C / dz^2 = coef G(phi_f) phi_a^2 / ((phi_a + phi_b) W_a).
        let coef = 2.0 * model.stress_prefactor / (model.k0 * model.k0 * grid.dz * grid.dz);
        face_couplings(
            (coef, inv_phi_m),
            phi,
            &self.lam_denominator,
            &mut self.lower,
            &mut self.upper,
            &mut self.rhs,
        );
    }

    /// [`Self::assemble`] for a state whose cells from `top` up do not carry colloids
    /// ([`super::volume_balance::carrying_extent`] is at most `top`): the couplings and
    /// right-hand sides of faces 1..=top from the cells 0..=top, and above them the values
    /// `assemble` gives there, computed without the couplings' division: no coupling (both
    /// cells are below the coupling floor) and -G(phi_f). The same numbers bit for bit (a unit
    /// test holds them to `assemble`'s), in about top/N of the time.
    pub fn assemble_below(&mut self, model: &Model, grid: &Grid, phi: &[f64], top: usize) {
        let n = phi.len();
        if top + 1 >= n {
            return self.assemble(model, grid, phi);
        }
        let inv_phi_m = 1.0 / model.phi_m;
        let cells = top + 1;
        cell_denominators(
            model,
            inv_phi_m,
            &phi[..cells],
            &mut self.lam_denominator[..cells],
        );
        let coef = 2.0 * model.stress_prefactor / (model.k0 * model.k0 * grid.dz * grid.dz);
        face_couplings(
            (coef, inv_phi_m),
            &phi[..cells],
            &self.lam_denominator[..cells],
            &mut self.lower[..=cells],
            &mut self.upper[..=cells],
            &mut self.rhs[..=cells],
        );
        // Faces top + 1 ..= N - 1 (face `cells` was zeroed as the slice's wall slot).
        for i in cells..n {
            let pf = 0.5 * (phi[i - 1].max(0.0) + phi[i].max(0.0));
            let sf = 1.0 - pf * inv_phi_m;
            self.lower[i] = 0.0;
            self.upper[i] = 0.0;
            self.rhs[i] = -((1.0 - pf) * sf * sf * sf);
        }
        for slots in [&mut self.lower, &mut self.upper, &mut self.rhs] {
            slots[n] = 0.0;
        }
    }

    /// C-_i / dz^2 per face (N + 1 slots, the walls 0).
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// C+_i / dz^2 per face (N + 1 slots, the walls 0).
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// -G(phi_f) per face \[v_s\] (N + 1 slots, the walls 0).
    pub fn rhs(&self) -> &[f64] {
        &self.rhs
    }
}

/// Workspace for the tridiagonal velocity solve of one grid.
#[derive(Clone, Debug)]
pub struct VelocitySolver {
    coefficients: VelocityCoefficients,
    /// The eliminated coupling per face: `v_i = reduced_i + ratio_i v_(i+1)` below the meeting
    /// face, `v_i = reduced_i + ratio_i v_(i-1)` above it.
    ratio: Vec<f64>,
    /// The eliminated right-hand side per face (see `ratio`) [v_s].
    reduced: Vec<f64>,
}

impl VelocitySolver {
    /// Workspace for `grid`.
    pub fn new(grid: &Grid) -> Self {
        let faces = vec![0.0; grid.faces()];
        Self {
            coefficients: VelocityCoefficients::new(grid),
            ratio: faces.clone(),
            reduced: faces,
        }
    }

    /// The coefficients of the last [`Self::solve`].
    pub fn coefficients(&self) -> &VelocityCoefficients {
        &self.coefficients
    }

    /// Solves for the face velocities `v` (length N+1, walls set to zero) given cell values `phi`
    /// (length N, each in [0, phi_m); negative trial values are treated as 0 in the
    /// coefficients): the [`VelocityCoefficients`], then one elimination from each wall at once.
    pub fn solve(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &mut [f64]) {
        let n = grid.cells;
        assert_eq!(phi.len(), n);
        assert_eq!(v.len(), n + 1);
        v[0] = 0.0;
        v[n] = 0.0;
        if n < 2 {
            return;
        }
        self.coefficients.assemble(model, grid, phi);
        let c = &self.coefficients;
        solve_coupled_faces(
            (&c.lower, &c.upper, &c.rhs),
            (&mut self.ratio, &mut self.reduced),
            v,
        );
    }

    /// [`Self::solve`] over the faces below the highest cell that carries colloids only
    /// ([`super::volume_balance::carrying_extent`]): nothing couples above it, so faces
    /// 1..=top form the system (face top's coupling upwards is 0: v_(top+1) does not enter
    /// it) and each face above has v = -G(phi_f), its right-hand side. The same solution to
    /// rounding (the two sweeps meet at another face) in about top/N of the time: the explicit
    /// solver's step, where the supernatant is most of the column late in a run.
    pub fn solve_below_top(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &mut [f64]) {
        let n = grid.cells;
        let top = super::volume_balance::carrying_extent(phi).max(1);
        if n < 2 || top + 1 >= n {
            return self.solve(model, grid, phi, v);
        }
        assert!(phi.len() == n && v.len() == n + 1);
        self.coefficients.assemble_below(model, grid, phi, top);
        let c = &self.coefficients;
        let faces = top + 2;
        solve_coupled_faces(
            (&c.lower[..faces], &c.upper[..faces], &c.rhs[..faces]),
            (&mut self.ratio[..faces], &mut self.reduced[..faces]),
            &mut v[..faces],
        );
        v[top + 1..n].copy_from_slice(&c.rhs[top + 1..n]);
        v[n] = 0.0;
    }
}

/// Solves `-lo_i x_(i-1) + (1 + lo_i + up_i) x_i - up_i x_(i+1) = rhs_i` over the interior
/// faces 1..N-1 (x_0 = x_N = 0; every slice has N + 1 entries, the couplings of the wall slots
/// unused) into `x`, by the solve of [`VelocitySolver::solve`]: the couplings must be >= 0 and
/// either 0 or >= [`FLOOR`]. `ratio` and `reduced` are scratch of N + 1 entries.
pub(crate) fn solve_coupled_faces(
    (lower, upper, rhs): (&[f64], &[f64], &[f64]),
    (ratio, reduced): (&mut [f64], &mut [f64]),
    x: &mut [f64],
) {
    let n = x.len() - 1;
    x[0] = 0.0;
    x[n] = 0.0;
    if n < 2 {
        return;
    }
    let meet = eliminate((lower, upper, rhs), ratio, reduced);
    substitute(ratio, reduced, meet, x);
}

/// The factors of one face operator (the matrix of [`solve_coupled_faces`]) for several
/// right-hand sides: per face the ratio of the substitution (`x_i = reduced_i + ratio_i x_far`)
/// and the ratio of consecutive continuants `q_i = p_(i-1)/p_i`, which turns the reduced
/// right-hand side into `reduced_i = q_i (rhs_i + near_i reduced_(i-1))`: a solve without a
/// division, for the two solves with E of each eliminated Newton solve
/// ([`super::velocity_elimination`]). Rounded differently from [`solve_coupled_faces`].
#[derive(Clone, Debug)]
pub(crate) struct FaceFactors {
    ratio: Vec<f64>,
    q: Vec<f64>,
    reduced: Vec<f64>,
    meet: usize,
}

impl FaceFactors {
    /// Workspace for `faces` = N + 1 face slots.
    pub(crate) fn new(faces: usize) -> Self {
        Self {
            ratio: vec![0.0; faces],
            q: vec![0.0; faces],
            reduced: vec![0.0; faces],
            meet: 0,
        }
    }

    /// Number of face slots N + 1.
    fn slots(&self) -> usize {
        self.ratio.len()
    }

    /// The faces eliminated from the bottom (1..=meet) and from the top (N-1 down to meet+1)
    /// as [`eliminate`] splits them, and how many steps the two sweeps take together.
    fn sweeps(n: usize) -> (usize, usize) {
        let faces = n - 1;
        let meet = faces - faces / 2;
        (meet, faces / 2)
    }

    /// Factors the operator of couplings `lower`, `upper` (N + 1 slots each, as
    /// [`solve_coupled_faces`] takes them).
    pub(crate) fn factor(&mut self, lower: &[f64], upper: &[f64]) {
        let n = self.slots() - 1;
        assert!(lower.len() == n + 1 && upper.len() == n + 1);
        if n < 2 {
            return;
        }
        let (meet, both) = Self::sweeps(n);
        self.meet = meet;
        let (mut from_bottom, mut from_top) = (Elimination::start(), Elimination::start());
        for k in 0..both {
            let (i, j) = (1 + k, n - 1 - k);
            (self.ratio[i], self.q[i]) = from_bottom.factor_step(lower[i], upper[i]);
            (self.ratio[j], self.q[j]) = from_top.factor_step(upper[j], lower[j]);
        }
        if meet > both {
            (self.ratio[meet], self.q[meet]) = from_bottom.factor_step(lower[meet], upper[meet]);
        }
    }

    /// Solves with the factors of the last [`Self::factor`] (of the same `lower`, `upper`) for
    /// `rhs` into `x` (N + 1 slots, walls set to 0).
    pub(crate) fn solve(&mut self, (lower, upper, rhs): (&[f64], &[f64], &[f64]), x: &mut [f64]) {
        let n = self.slots() - 1;
        assert!(lower.len() == n + 1 && upper.len() == n + 1);
        assert!(rhs.len() == n + 1 && x.len() == n + 1);
        x[0] = 0.0;
        x[n] = 0.0;
        if n < 2 {
            return;
        }
        let (meet, both) = Self::sweeps(n);
        let (q, reduced) = (&self.q, &mut self.reduced);
        let (mut bottom, mut top) = (0.0, 0.0);
        for k in 0..both {
            let (i, j) = (1 + k, n - 1 - k);
            bottom = q[i] * (rhs[i] + lower[i] * bottom);
            reduced[i] = bottom;
            top = q[j] * (rhs[j] + upper[j] * top);
            reduced[j] = top;
        }
        if meet > both {
            reduced[meet] = q[meet] * (rhs[meet] + lower[meet] * bottom);
        }
        substitute(&self.ratio, reduced, meet, x);
    }
}

/// W_k = [sqrt(phi) + s^(3/2)/10]^2 s per cell ([`Model::lam_denominator`]): one square root
/// per cell. Compiled for AVX2 as well, chosen at run time (the same IEEE operations in either
/// form, so the results are bit for bit the same).
#[multiversion(targets("x86_64+avx2"))]
fn cell_denominators(model: &Model, inv_phi_m: f64, phi: &[f64], w: &mut [f64]) {
    for (w, &p) in w.iter_mut().zip(phi) {
        let p = p.max(0.0);
        *w = model.lam_denominator(p, 1.0 - p * inv_phi_m);
    }
}

/// The couplings C-/dz^2, C+/dz^2 and the right-hand side -G of every interior face (N+1 slots;
/// the wall slots are zeroed), from the cells' phi and W: one division per face. `scales` is
/// (2 B / (k0^2 dz^2), 1/phi_m). Multiversioned like [`cell_denominators`]. The coupling is
/// [`Model::face_couplings`] rearranged to vectorise (so rounded differently); a unit test holds
/// it to [`face_coefficients`], which calls the model.
#[multiversion(targets("x86_64+avx2"))]
fn face_couplings(
    scales: (f64, f64),
    phi: &[f64],
    w: &[f64],
    lower: &mut [f64],
    upper: &mut [f64],
    rhs: &mut [f64],
) {
    let (coef, inv_phi_m) = scales;
    let n = phi.len();
    // Faces 1..=n-1, between cells k = i-1 and i; equal lengths let the loop vectorise.
    let m = n - 1;
    let (phi_b, phi_a) = (&phi[..m], &phi[1..=m]);
    let (w_b, w_a) = (&w[..m], &w[1..=m]);
    let (lo, up, d) = (&mut lower[1..=m], &mut upper[1..=m], &mut rhs[1..=m]);
    for k in 0..m {
        let (below, above) = (phi_b[k].max(0.0), phi_a[k].max(0.0));
        let (w_below, w_above) = (w_b[k], w_a[k]);
        let sum = below + above;
        let pf = 0.5 * sum;
        let sf = 1.0 - pf * inv_phi_m;
        let g = (1.0 - pf) * sf * sf * sf; // G(phi_f), Model::settling_speed
                                           // A cell below 2^-300 (the decaying tail of an emptying cell) couples by less than 1e-70
                                           // (C/dz^2, even at N = 1e6): it is dropped, which moves v far below its rounding, and so
                                           // no product underflows (each underflow costs a microcode assist, ~100 cycles). Where
                                           // both are below it, the sum may be subnormal or zero and t is not finite: t = 0 there.
        let t = coef * g / (sum * w_below * w_above);
        let t = if sum >= PHI_FLOOR { t } else { 0.0 };
        let above = if above >= PHI_FLOOR { above } else { 0.0 };
        let below = if below >= PHI_FLOOR { below } else { 0.0 };
        // Left to right: t phi_a is O(1) at most.
        let c_up = t * above * w_below * above;
        let c_lo = t * below * w_above * below;
        // Couplings below 2^-500 (near phi_m, where G ~ s^3 is tiny) are dropped likewise: a
        // product of two kept couplings is then a normal number.
        up[k] = if c_up < FLOOR { 0.0 } else { c_up };
        lo[k] = if c_lo < FLOOR { 0.0 } else { c_lo };
        d[k] = -g;
    }
    for slots in [lower, upper, rhs] {
        slots[0] = 0.0;
        slots[n] = 0.0;
    }
}

/// Eliminates faces 1..=meet upwards from the bottom wall and faces meet+1..N-1 downwards
/// from the top wall, interleaved: two independent recurrences, so each hides the other's
/// latency. Returns `meet`. Multiversioned (AVX2's three-operand forms save register copies).
///
/// Row i reads `-lo_i v_(i-1) + (1 + lo_i + up_i) v_i - up_i v_(i+1) = rhs_i`. Thomas'
/// pivots are ratios `p_i / p_(i-1)` of the continuants
/// `p_i = b_i p_(i-1) - lo_i up_(i-1) p_(i-2)` (p_0 = 1, p_(-1) = 0), and its reduced
/// right-hand side is `y_i / p_i` with `y_i = rhs_i p_(i-1) + lo_i y_(i-1)`: both are linear
/// recurrences (a multiply and a subtraction on the critical path instead of a division).
/// Strict diagonal dominance makes every pivot >= 1, so `p` grows and is rescaled by a power
/// of two (exact) before it can overflow. Downwards likewise with lo and up exchanged.
#[multiversion(targets("x86_64+avx2"))]
fn eliminate(
    (lower, upper, rhs): (&[f64], &[f64], &[f64]),
    ratio: &mut [f64],
    reduced: &mut [f64],
) -> usize {
    let n = lower.len() - 1;
    let faces = n - 1; // interior faces 1..=n-1
    let down_count = faces / 2;
    let meet = faces - down_count;
    let (ratio_b, ratio_t) = ratio.split_at_mut(meet + 1);
    let (reduced_b, reduced_t) = reduced.split_at_mut(meet + 1);
    let bottom = lower[1..=meet]
        .iter()
        .zip(&upper[1..=meet])
        .zip(&rhs[1..=meet])
        .zip(ratio_b[1..].iter_mut().zip(&mut reduced_b[1..]));
    let top = lower[meet + 1..n]
        .iter()
        .zip(&upper[meet + 1..n])
        .zip(&rhs[meet + 1..n])
        .zip(
            ratio_t[..n - 1 - meet]
                .iter_mut()
                .zip(&mut reduced_t[..n - 1 - meet]),
        )
        .rev();
    let mut from_bottom = Elimination::start();
    let mut from_top = Elimination::start();
    let mut bottom = bottom.fuse();
    // `top` first: zip stops on it without taking a face from `bottom`.
    for ((((&lo_t, &up_t), &d_t), (g_t, e_t)), (((&lo, &up), &d), (g, e))) in
        top.zip(bottom.by_ref())
    {
        (*g, *e) = from_bottom.step(lo, up, d);
        (*g_t, *e_t) = from_top.step(up_t, lo_t, d_t);
    }
    // An odd number of interior faces: the meeting face is the bottom sweep's last.
    for (((&lo, &up), &d), (g, e)) in bottom {
        (*g, *e) = from_bottom.step(lo, up, d);
    }
    meet
}

/// Back substitution outwards from the meeting face `meet` (eliminated from below) and
/// `meet + 1` (from above, or the top wall), again two interleaved recurrences.
#[multiversion(targets("x86_64+avx2"))]
fn substitute(ratio: &[f64], reduced: &[f64], meet: usize, v: &mut [f64]) {
    let n = v.len() - 1;
    // v_m = d_m + g_m v_(m+1) and v_(m+1) = e_(m+1) + h_(m+1) v_m, solved for the pair
    // (g h < 1: both ratios lie in [0, 1) by diagonal dominance).
    let top = meet + 1;
    if top == n {
        v[meet] = reduced[meet];
    } else {
        v[meet] = (reduced[meet] + ratio[meet] * reduced[top]) / (1.0 - ratio[meet] * ratio[top]);
        v[top] = reduced[top] + ratio[top] * v[meet];
    }
    let below = meet - 1; // faces meet-1 ..= 1
    let above = n - 1 - top.min(n - 1); // faces top+1 ..= n-1
    let both = below.min(above);
    let (mut lo, mut hi) = (v[meet], if top < n { v[top] } else { 0.0 });
    for k in 1..=both {
        let i = meet - k;
        lo = reduced[i] + ratio[i] * lo;
        v[i] = lo;
        let j = top + k;
        hi = reduced[j] + ratio[j] * hi;
        v[j] = hi;
    }
    for i in (1..meet - both).rev() {
        lo = reduced[i] + ratio[i] * lo;
        v[i] = lo;
    }
    for j in top + both + 1..n {
        hi = reduced[j] + ratio[j] * hi;
        v[j] = hi;
    }
}

/// One direction of the elimination: the continuants of the last two eliminated faces.
struct Elimination {
    /// p of the last eliminated face.
    p1: f64,
    /// p of the face before it.
    p2: f64,
    /// y of the last eliminated face.
    y1: f64,
    /// The coupling of the last eliminated face away from the wall.
    far1: f64,
}

impl Elimination {
    /// At a wall: p_0 = 1, p_(-1) = 0, y_0 = 0.
    fn start() -> Self {
        Self {
            p1: 1.0,
            p2: 0.0,
            y1: 0.0,
            far1: 0.0,
        }
    }

    /// The factors of the next face (the row of [`Self::step`], without its right-hand side):
    /// (ratio, p_(i-1)/p_i).
    #[inline(always)]
    fn factor_step(&mut self, near: f64, far: f64) -> (f64, f64) {
        let p = (1.0 + near + far) * self.p1 - near * self.far1 * self.p2;
        let q = self.p1 / p;
        (self.p2, self.p1, self.far1) = (self.p1, p, far);
        if p > HUGE {
            (self.p1, self.p2, _) = rescale(self.p1, self.p2, 0.0);
        }
        (far * q, q)
    }

    /// Eliminates the next face, whose row is `-near v_near + (1 + near + far) v - far v_far =
    /// rhs` (near: towards the wall this elimination started from). Returns (ratio, reduced):
    /// `v = reduced + ratio v_far`.
    #[inline(always)]
    fn step(&mut self, near: f64, far: f64, rhs: f64) -> (f64, f64) {
        let p = (1.0 + near + far) * self.p1 - near * self.far1 * self.p2;
        let y = rhs * self.p1 + near * self.y1;
        let r = 1.0 / p;
        let out = (far * self.p1 * r, y * r);
        (self.p2, self.p1, self.y1, self.far1) = (self.p1, p, y, far);
        if p > HUGE {
            (self.p1, self.p2, self.y1) = rescale(self.p1, self.p2, self.y1);
        }
        out
    }
}

/// The continuants divided by 2^600 (exact). Out of line (and cold, values in registers) so
/// that the test above stays a branch, predicted not taken, instead of a select on the
/// recurrence's critical path.
#[cold]
#[inline(never)]
fn rescale(p1: f64, p2: f64, y1: f64) -> (f64, f64, f64) {
    (p1 * TINY, p2 * TINY, y1 * TINY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{exact::initial_velocity, DerivedScales, Params};

    /// The default model and grid on `phi.len()` cells, and the velocities solved for `phi`
    /// (from `start` at every face).
    /// The default case's model on `cells` cells, and its grid.
    fn default_case(cells: usize) -> (Model, Grid) {
        let model = Model::new(&Params {
            cells,
            ..Params::default()
        });
        (model, Grid::new(cells))
    }

    fn solved(phi: &[f64], start: f64) -> (Model, Grid, Vec<f64>) {
        let cells = phi.len();
        let (model, grid) = default_case(cells);
        let mut v = vec![start; cells + 1];
        VelocitySolver::new(&grid).solve(&model, &grid, phi, &mut v);
        (model, grid, v)
    }

    /// A smooth, strongly varying profile on `cells` cells (phi in [0, 0.69]).
    fn wavy(cells: usize) -> Vec<f64> {
        (0..cells)
            .map(|k| (0.3 + 0.39 * ((k as f64) * 0.37).sin()).max(0.0))
            .collect()
    }

    /// 1e5 cells of a collapsing column: strong coupling ((zeta/dz)^2 ~ 3e6), a bed at the edge
    /// of packing, a gel, a front whose cells drain geometrically into the subnormal range, and
    /// empty liquid on top.
    fn collapsing_column() -> Vec<f64> {
        (0..100_000usize)
            .map(|k| match k {
                0..=9_999 => 0.7 - 1e-9 * (1.0 + k as f64),
                10_000..=59_999 => 0.25 + 0.05 * ((k as f64) * 1e-3).sin(),
                60_000..=60_399 => 0.25 * 0.2f64.powi(k as i32 - 59_999),
                _ => 0.0,
            })
            .collect()
    }

    fn max_error_over_vg(cells: usize) -> f64 {
        let p = Params {
            cells,
            ..Params::default()
        };
        let model = Model::new(&p);
        let scales = DerivedScales::new(&model);
        let grid = Grid::new(cells);
        let phi = vec![model.phi0; cells];
        let mut v = vec![0.0; cells + 1];
        VelocitySolver::new(&grid).solve(&model, &grid, &phi, &mut v);
        (0..=cells)
            .map(|i| (v[i] - initial_velocity(&scales, grid.face(i))).abs())
            .fold(0.0, f64::max)
            / scales.V_g
    }

    #[test]
    fn initial_velocity_matches_exact_solution_to_second_order() {
        let errs: Vec<f64> = [250, 500, 1000, 2000]
            .iter()
            .map(|&n| max_error_over_vg(n))
            .collect();
        for w in errs.windows(2) {
            assert!(
                w[0] / w[1] >= 3.5,
                "errors {errs:?} do not fall at second order"
            );
        }
        assert!(errs[2] < 1e-3, "{errs:?}");
    }

    /// The largest |residual| [v_s] of the velocity equation at the interior faces, written
    /// directly from [`face_coefficients`], and the face where it occurs.
    fn worst_face_residual(model: &Model, grid: &Grid, phi: &[f64], v: &[f64]) -> (usize, f64) {
        let inv = 1.0 / (grid.dz * grid.dz);
        (1..grid.cells)
            .map(|i| {
                let f = face_coefficients(model, phi, i);
                let r = v[i] - (f.upper * (v[i + 1] - v[i]) - f.lower * (v[i] - v[i - 1])) * inv
                    + f.gravity;
                (i, r.abs())
            })
            .fold(
                (0, 0.0),
                |a, b| if b.1.is_nan() || b.1 > a.1 { b } else { a },
            )
    }

    #[test]
    fn fast_solve_uses_the_same_coefficients_as_face_coefficients() {
        let phi: Vec<f64> = (0..32)
            .map(|k| [0.0, 0.05, 0.3, 0.69][k % 4] * (k as f64 / 31.0))
            .collect();
        let (model, grid, v) = solved(&phi, 0.0);
        let (face, residual) = worst_face_residual(&model, &grid, &phi, &v);
        assert!(residual < 1e-12, "face {face}: residual {residual}");
    }

    #[test]
    fn rescaling_constants_are_exact_powers_of_two() {
        assert_eq!(HUGE, 2f64.powi(600));
        assert_eq!(TINY, 2f64.powi(-600));
        assert_eq!(FLOOR, 2f64.powi(-500));
        assert_eq!(PHI_FLOOR, 2f64.powi(-300));
    }

    #[test]
    fn two_sided_elimination_solves_every_size() {
        // Odd and even numbers of interior faces, the smallest grids, and continuants that must
        // be rescaled (strong coupling on a fine grid).
        for cells in [1, 2, 3, 4, 5, 6, 7, 64, 65, 3001] {
            let phi = wavy(cells);
            let (model, grid, v) = solved(&phi, 1.0);
            assert_eq!((v[0], v[cells]), (0.0, 0.0));
            let (face, residual) = worst_face_residual(&model, &grid, &phi, &v);
            assert!(residual < 1e-12, "N = {cells}, face {face}: {residual}");
        }
    }

    #[test]
    fn subnormal_cells_give_finite_velocities() {
        let mut phi = vec![0.25; 16];
        phi[10] = 1e-310;
        phi[11] = 0.0;
        phi[12] = 5e-324;
        phi[13] = 5e-324;
        let (_, _, v) = solved(&phi, 0.0);
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
    }

    #[test]
    fn velocity_is_bounded_by_minus_stokes_speed_and_zero() {
        // A rough state: empty supernatant on top, dense bed below, noise in between.
        let phi: Vec<f64> = (0..64)
            .map(|k| match k {
                0..=9 => 0.69,
                50..=63 => 0.0,
                _ => 0.25 + 0.1 * ((k as f64) * 1.7).sin(),
            })
            .collect();
        let (_, _, v) = solved(&phi, 1.0);
        assert_eq!(v[0], 0.0);
        assert_eq!(v[64], 0.0);
        for (i, &vi) in v.iter().enumerate() {
            assert!((-1.0..=0.0).contains(&vi), "v[{i}] = {vi}");
        }
        // Deep in colloid-free liquid a lone colloid settles at the Stokes speed.
        assert!((v[57] + 1.0).abs() < 1e-12, "{}", v[57]);
    }

    /// The classic Thomas sweep on [`face_coefficients`]: one division chain, no tricks.
    fn reference_thomas(model: &Model, grid: &Grid, phi: &[f64]) -> Vec<f64> {
        let n = grid.cells;
        let inv = 1.0 / (grid.dz * grid.dz);
        let (mut c, mut d) = (vec![0.0; n + 1], vec![0.0; n + 1]);
        for i in 1..n {
            let f = face_coefficients(model, phi, i);
            let (a, cc, b) = (
                -f.lower * inv,
                -f.upper * inv,
                1.0 + (f.upper + f.lower) * inv,
            );
            let denom = b - a * c[i - 1];
            c[i] = cc / denom;
            d[i] = (-f.gravity - a * d[i - 1]) / denom;
        }
        let mut v = vec![0.0; n + 1];
        for i in (1..n).rev() {
            v[i] = d[i] - c[i] * v[i + 1];
        }
        v
    }

    #[test]
    fn agrees_with_a_plain_thomas_sweep_on_a_collapsing_column_of_1e5_cells() {
        let phi = collapsing_column();
        let (model, grid, v) = solved(&phi, 0.0);
        let reference = reference_thomas(&model, &grid, &phi);
        let worst = v
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // Both are backward stable; the matrix's condition (~1e7) bounds their difference.
        assert!(worst < 1e-10, "max |v - v_thomas| = {worst:e} v_s"); // measured 5.5e-12
        let (lo, hi) = v
            .iter()
            .fold((0.0f64, -1.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        let (rlo, rhi) = reference
            .iter()
            .fold((0.0f64, -1.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        // -1 <= v <= 0 up to rounding (both solvers reach -1 - 2.2e-16 in the empty liquid).
        assert!(
            lo >= -1.0 - 1e-15 && hi <= 0.0,
            "v in [{lo:e}, {hi:e}], thomas [{rlo:e}, {rhi:e}], worst {worst:e}"
        );
    }

    /// States with an empty top: the collapsing column (its front drains into the subnormal
    /// range), and wavy profiles emptied above 60 % with traces below the carrying floor and a
    /// negative one in the liquid; plus the full column and an empty one.
    fn emptied_tops() -> Vec<Vec<f64>> {
        let mut states = vec![collapsing_column()];
        for cells in [16usize, 17, 64, 1001] {
            let mut phi = wavy(cells);
            let top = cells * 3 / 5;
            for (k, p) in phi.iter_mut().enumerate().skip(top) {
                *p = match k % 4 {
                    0 => 0.0,
                    1 => 1e-310,
                    2 => 3e-91,
                    _ => -2e-91,
                };
            }
            states.push(phi);
        }
        states.push(wavy(50));
        states.push(vec![0.0; 40]);
        states
    }

    #[test]
    fn coefficients_assembled_below_the_top_are_assemble_s_bit_for_bit() {
        for phi in emptied_tops() {
            let cells = phi.len();
            let (model, grid) = default_case(cells);
            let mut full = VelocityCoefficients::new(&grid);
            full.assemble(&model, &grid, &phi);
            let top = super::super::volume_balance::carrying_extent(&phi).max(1);
            let mut below = VelocityCoefficients::new(&grid);
            // Stale values in the slots above the top must not survive.
            below.assemble(&model, &grid, &wavy(cells));
            below.assemble_below(&model, &grid, &phi, top);
            for (name, a, b) in [
                ("lower", full.lower(), below.lower()),
                ("upper", full.upper(), below.upper()),
                ("rhs", full.rhs(), below.rhs()),
            ] {
                for (i, (x, y)) in a.iter().zip(b).enumerate() {
                    assert_eq!(x.to_bits(), y.to_bits(), "N = {cells}, {name} of face {i}");
                }
            }
        }
    }

    #[test]
    fn the_solve_below_the_top_is_the_solve_of_the_whole_column() {
        // The faces above the highest carrying cell decouple: solving only below it and setting
        // v = -G(phi_f) above gives the full system's solution to rounding. (A solve that
        // took a carrying cell for empty would miss its coupling: O(1) off.)
        for phi in emptied_tops() {
            let cells = phi.len();
            let (model, grid) = default_case(cells);
            let mut v = vec![0.5; cells + 1];
            VelocitySolver::new(&grid).solve_below_top(&model, &grid, &phi, &mut v);
            let mut c = VelocityCoefficients::new(&grid);
            c.assemble(&model, &grid, &phi);
            let (mut ratio, mut reduced) = (vec![0.0; cells + 1], vec![0.0; cells + 1]);
            let mut whole = vec![0.5; cells + 1];
            solve_coupled_faces(
                (c.lower(), c.upper(), c.rhs()),
                (&mut ratio, &mut reduced),
                &mut whole,
            );
            let worst = v
                .iter()
                .zip(&whole)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            // The two solves meet at different faces: their difference is rounding, bounded by
            // the matrix's condition (~1e7 on the 1e5-cell column: measured 1.9e-12 there).
            assert!(worst <= 1e-10, "N = {cells}: max |dv| = {worst:e} v_s");
            assert_eq!((v[0], v[cells]), (0.0, 0.0));
        }
    }

    #[test]
    fn factored_faces_solve_as_the_two_sided_elimination_for_every_size() {
        // The 1e5-cell column of the test above (continuants rescaled many times) and small
        // grids with odd and even numbers of interior faces; two right-hand sides per factoring.
        for phi in [1, 2, 3, 4, 5, 64, 65, 3001]
            .map(wavy)
            .into_iter()
            .chain([collapsing_column()])
        {
            let cells = phi.len();
            let (model, grid) = default_case(cells);
            let mut c = VelocityCoefficients::new(&grid);
            c.assemble(&model, &grid, &phi);
            let mut factors = FaceFactors::new(cells + 1);
            factors.factor(&c.lower, &c.upper);
            for rhs in [
                c.rhs.clone(),
                (0..=cells).map(|i| (i as f64 * 0.7).cos()).collect(),
            ] {
                let (mut ratio, mut reduced) = (vec![0.0; cells + 1], vec![0.0; cells + 1]);
                let mut expected = vec![1.0; cells + 1];
                solve_coupled_faces(
                    (&c.lower, &c.upper, &rhs),
                    (&mut ratio, &mut reduced),
                    &mut expected,
                );
                let mut x = vec![1.0; cells + 1];
                factors.solve((&c.lower, &c.upper, &rhs), &mut x);
                let scale = expected.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
                let worst = x
                    .iter()
                    .zip(&expected)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst <= 1e-12 * scale,
                    "N = {cells}: {worst:e} of {scale:e}"
                );
                assert_eq!((x[0], x[cells]), (0.0, 0.0));
            }
        }
    }
}
