//! The forward-Euler step bound of the semi-discrete column (docs/explicit-stability.md).
//!
//! The reduced ODE d(phi)/dt = f(phi) (the velocity solve inside the upwind volume balance),
//! linearised with the coefficients of cell k frozen, has the modes (doc, (Sym))
//! `lambda(theta) = -2x [a + 2 beta w] + i sin(theta) [a - g w]`, `x = sin^2(theta/2)`,
//! `w = 1/(1 + 4cx)`: upwind transport (a = |v|/dz), the bed's compaction mode (beta: a denser
//! cell is stiffer and compacts more slowly) and the bed's kinematic wave (g = phi |G'|/dz,
//! centred through the face mean in G(phi_f)), all in 1/t_s. Forward Euler is stable on a mode
//! when `dt phi(x) <= 1` (doc, (S)); [`max_rate`] returns R, the largest `phi_k(x)` over the
//! occupied cells at the sampled modes [`STEP_MODES`], and the CFL rule takes dt = cfl / R
//! (doc, (B)). In pure transport R = max|v|/dz, the usual CFL. O(N), one square root per cell,
//! no allocation. SSP-RK2 is stable wherever forward Euler is (doc, section 5) and keeps (B).
//!
//! The step rules do not evaluate (B) itself: [`rate_bound`] is an upper bound of every
//! cell's `phi_k(x)` over all modes 0 <= x <= 1 (so of (B)), in closed form from the same a,
//! beta, g and c, within 2x of that supremum, in one pass that vectorises and takes c from the
//! velocity solve's own couplings; and [`CachedRate`] refreshes it at an interval adapted to its
//! measured drift, using it with a margin in between (doc, section 5).
//!
//! (B) is 4-30x conservative in the bed (doc, section 4). The forward-Euler step rule
//! ([`StepBound`], doc, eq. (K)) therefore also estimates the exact limit
//! `L = min over eigenvalues of -2 Re(lambda)/|lambda|^2` of the assembled Jacobian by at most
//! 40 Arnoldi steps (fewer once the limit stalls) on analytic J-vector products
//! ([`Linearisation`], one tridiagonal solve each), refreshed every 100 to 3200 steps, and
//! takes dt = cfl / max(min(R, 1/(0.6 L_K)), max|v|/dz): within 2x of L and below it at every
//! state checked (doc, section 5).

use super::grid::Grid;
use crate::physics::Model;
use multiversion::multiversion;

/// `phi d(ln Lam)/d(phi)` of the closure Lam = B phi^2 / W (docs/model.md, "Closures"), W =
/// q s, q = phi + s sqrt(phi s)/5 + s^3/100 (the expanded form of [`Model::lam_denominator`]),
/// s = 1 - phi/phi_m [-]: `2 - phi q'/q + phi/(phi_m s)` (doc, (L)), one square root.
#[inline]
pub fn log_lam_slope(model: &Model, phi: f64) -> f64 {
    let inv_m = 1.0 / model.phi_m;
    let s = 1.0 - phi * inv_m;
    if phi <= 0.0 || s <= 0.0 {
        return if phi <= 0.0 { 2.0 } else { f64::INFINITY };
    }
    let r = (phi * s).sqrt();
    let q = phi + 0.2 * s * r + 0.01 * s * s * s;
    // phi q' with dq/dphi = 1 + 0.2 (s^(1/2) phi^(-1/2)/2 - 3 s^(1/2) phi^(1/2)/(2 phi_m))
    //                       - 0.03 s^2/phi_m, and s^(1/2) phi^(1/2) = r.
    let phi_dq = phi + 0.2 * (0.5 * s * r - 1.5 * phi * r * inv_m) - 0.03 * s * s * phi * inv_m;
    2.0 - phi_dq / q + phi * inv_m / s
}

/// The frozen-coefficient symbol of one cell (doc, section 2): the coefficients of
/// `lambda(theta) = -2x [a + 2 beta w] + i sin(theta) [a - g w]`, `x = sin^2(theta/2)`,
/// `w = 1/(1 + 4 c x)` [1/t_s, except c].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CellSymbol {
    /// Upwind transport rate a = |v_k|/dz (cell k's outflow face) [1/t_s].
    pub a: f64,
    /// Compaction rate beta = (phi d ln Lam/d phi)_k (-dv/dz)_k c_k [1/t_s] (signed: < 0 where
    /// the cell extends).
    pub beta: f64,
    /// Kinematic-wave rate g = phi_k |G'(phi_f)|/dz [1/t_s] (centred: phi_f is a face mean).
    pub g: f64,
    /// Coupling c = F(phi_f) Lam(phi_k)/dz^2 of the face [-].
    pub c: f64,
}

impl CellSymbol {
    /// `phi(x) = x P + (1 - x) Q^2 / P`, P = a + 2 beta w, Q = a - g w: forward Euler is stable
    /// on the mode x when dt phi(x) <= 1 (doc, eq. (S)) [1/t_s]. Compaction that would make P
    /// smaller than a (extension, beta < 0) is not counted: those modes grow in the ODE too.
    #[inline]
    pub fn phi(&self, x: f64) -> f64 {
        let w = 1.0 / (1.0 + 4.0 * self.c * x);
        let p = self.a + 2.0 * self.beta.max(0.0) * w;
        let q = self.a - self.g * w;
        if p > 0.0 {
            x * p + (1.0 - x) * q * q / p
        } else {
            0.0
        }
    }

    /// max over the modes 0 < x <= 1 of [`Self::phi`], sampled finely (for the checks).
    pub fn exact_rate(&self) -> f64 {
        (0..=2000)
            .map(|j| {
                let u = j as f64 / 2000.0;
                self.phi(u * u)
            })
            .fold(0.0, f64::max)
    }

    /// The cheap rate of the step rule: [`Self::phi`] at the modes `STEP_MODES` (doc, eq. (B)).
    #[inline]
    pub fn rate(&self) -> f64 {
        STEP_MODES.iter().map(|&x| self.phi(x)).fold(0.0, f64::max)
    }
}

/// The modes x = sin^2(theta/2) at which the step rule samples each cell's symbol.
pub const STEP_MODES: [f64; 5] = [0.0, 0.0625, 0.25, 0.5, 1.0];

/// The symbol of cell k of the state `phi` with face velocities `v` (N+1, walls 0); None for an
/// empty cell (it stays empty: its modes are not excited).
#[inline]
pub fn cell_symbol(
    model: &Model,
    grid: &Grid,
    phi: &[f64],
    v: &[f64],
    k: usize,
) -> Option<CellSymbol> {
    let n = phi.len();
    let p = phi[k];
    // Empty, or the trace an emptied cell leaves below the carried floor (it carries nothing).
    if p < super::volume_balance::PHI_CARRIED || n < 2 {
        return None;
    }
    let inv_dz = 1.0 / grid.dz;
    // Face k below the cell (its outflow face); the bottom cell takes face 1 for F and G'.
    let other = if k > 0 { phi[k - 1] } else { phi[1] };
    let pf = 0.5 * (p + other.max(0.0));
    let sf = 1.0 - pf / model.phi_m;
    let f = (1.0 - pf) * sf * sf * sf / (model.k0 * model.k0 * pf); // F(phi_f), docs/model.md
    let c = f * model.stress_coefficient(p) * inv_dz * inv_dz;
    let squeeze = (v[k] - v[k + 1]) * inv_dz; // -dv/dz [1/t_s]
    Some(CellSymbol {
        a: -v[k].min(0.0) * inv_dz,
        beta: log_lam_slope(model, p) * squeeze * c,
        g: p * model.settling_speed_derivative(pf).abs() * inv_dz,
        c,
    })
}

/// The largest [`CellSymbol::rate`] over the cells, and where [1/t_s]: the explicit step is
/// `cfl / rate` (doc, eq. (B)). `exact` samples each symbol finely instead (checks only).
pub fn max_rate(model: &Model, grid: &Grid, phi: &[f64], v: &[f64], exact: bool) -> (f64, usize) {
    let mut best = (0.0, 0);
    for k in 0..phi.len() {
        if let Some(s) = cell_symbol(model, grid, phi, v, k) {
            let r = if exact { s.exact_rate() } else { s.rate() };
            if r > best.0 {
                best = (r, k);
            }
        }
    }
    best
}

/// An upper bound R' of [`max_rate`] over the occupied cells, and of each cell's
/// [`CellSymbol::phi`] over *all* modes 0 <= x <= 1, not only the sampled ones [1/t_s]
/// (docs/explicit-stability.md, eq. (B')). `coupling` holds the couplings of the last velocity
/// solve at `phi` ([`super::velocity::VelocityCoefficients`]: C+_i/dz^2 = F(phi_f,i)
/// Lam(phi_i)/dz^2 on face i, the c of cell i; cell 0 takes C-_1/dz^2 of face 1), `v` its face
/// velocities.
///
/// Why it is a bound. With P = a + 2 beta+ w, Q = a - g w, w = 1/(1 + 4 c x) in
/// [1/(1 + 4c), 1], beta+ = max(beta, 0) (doc, eq. (S)):
/// - x P = x a + 2 beta+ x/(1 + 4 c x) <= x a + 2 beta+/(1 + 4c), since x/(1 + 4cx) increases
///   with x;
/// - Q^2/P = (a - g w)^2/(a + 2 beta+ w) is a quadratic over a positive linear function of w,
///   convex in w, so on 0 <= w <= 1 it is at most its larger end value: M = max(a, (a - g)^2/(a +
///   2 beta+)) (w = 0 gives a^2/a = a);
/// - so phi(x) = x P + (1 - x) Q^2/P <= x a + (1 - x) M + 2 beta+/(1 + 4c) <= M + 2 beta+/(1 + 4c)
///   =: R'_k, since a <= M. A cell with P = 0 at every mode (a = beta+ = 0) counts 0, as in
///   [`CellSymbol::phi`].
///
/// And R'_k <= 2 sup_x phi(x): (a - g)^2/(a + 2 beta+) = phi(0), a and 2 beta+/(1 + 4c) are each
/// at most phi(1) = a + 2 beta+/(1 + 4c). So the step cfl/R' is never below half of the step the
/// exact frozen-coefficient rate would give. beta, g and c are those of [`cell_symbol`] (c read
/// from the velocity solve instead of the closures, so rounded differently); three divisions and
/// one square root per cell, no branch, compiled for AVX2 as well (chosen at run time).
pub fn rate_bound(model: &Model, grid: &Grid, phi: &[f64], v: &[f64], coupling: Couplings) -> f64 {
    let n = phi.len();
    if n < 2 {
        return 0.0;
    }
    let (lower, upper) = coupling;
    let consts = BoundConstants {
        inv_dz: 1.0 / grid.dz,
        phi_m: model.phi_m,
        inv_phi_m: 1.0 / model.phi_m,
    };
    // Cell 0 (its outflow face is the wall: a = 0) on face 1's coupling C-_1, then cells 1..N-1
    // on C+ of their outflow face.
    let bottom = cell_bound(&consts, phi[0], phi[1], v[0], v[1], lower[1]);
    // Cells above the highest carrying one count 0 (they are not occupied): left out.
    let m = super::volume_balance::carrying_extent(phi).max(1);
    let rest = cells_bound(&consts, &phi[1..m], &phi[..m - 1], &v[1..=m], &upper[1..m]);
    if bottom > rest {
        bottom
    } else {
        rest
    }
}

/// The couplings C-/dz^2 and C+/dz^2 per face (N + 1 slots) of the last velocity solve.
pub type Couplings<'a> = (&'a [f64], &'a [f64]);

/// The constants of [`cell_bound`].
struct BoundConstants {
    inv_dz: f64,
    phi_m: f64,
    inv_phi_m: f64,
}

/// R'_k of [`rate_bound`] for a cell of value `p` over the cell `other` that shares its
/// outflow face (the cell below; cell 0: the cell above), with the velocities `v_out` of its
/// outflow face and `v_in` of the face above, and the coupling `c` of that face [1/t_s].
#[inline(always)]
fn cell_bound(k: &BoundConstants, p: f64, other: f64, v_out: f64, v_in: f64, c: f64) -> f64 {
    let a = (-v_out).max(0.0) * k.inv_dz;
    let squeeze = ((v_out - v_in) * k.inv_dz).max(0.0);
    // g = phi |G'(phi_f)|/dz, |G'| = s^3 + 3 (1 - phi) s^2/phi_m ([`Model::settling_speed_derivative`]).
    let pf = 0.5 * (p + other.max(0.0));
    let sf = 1.0 - pf * k.inv_phi_m;
    let g = p * (sf * sf * (sf + 3.0 * (1.0 - pf) * k.inv_phi_m)) * k.inv_dz;
    // phi d(ln Lam)/d(phi) as in [`log_lam_slope`] (p > 0 and s > 0 in an occupied cell).
    let s = 1.0 - p * k.inv_phi_m;
    let r = (p.max(0.0) * s).sqrt();
    let q = p + 0.2 * s * r + 0.01 * s * s * s;
    let p_dq = p + 0.2 * (0.5 * s * r - 1.5 * p * r * k.inv_phi_m) - 0.03 * s * s * p * k.inv_phi_m;
    let slope = 2.0 - p_dq / q + p / (k.phi_m - p);
    let beta2 = 2.0 * (slope * squeeze).max(0.0) * c; // 2 beta+
    let d = a + beta2;
    let wave = (a - g) * (a - g) / d;
    let m = if wave > a { wave } else { a };
    let r = m + beta2 / (1.0 + 4.0 * c);
    // Empty cells and cells with no damping at any mode (d = 0) count 0 (as cell_symbol, phi).
    let occupied = p >= super::volume_balance::PHI_CARRIED && d > 0.0;
    if occupied {
        r
    } else {
        0.0
    }
}

/// The largest [`cell_bound`] of cells 1..N-1: `phi`, the cells below `below`, the outflow and
/// inflow velocities `v[k]`, `v[k+1]` (here `v` starts at the cells' outflow faces) and the
/// couplings `c`, all indexed alike; an `f64::max` reduction, so that the pass vectorises (a
/// compare-and-select reduction does not; R'_k is never NaN where it counts).
#[multiversion(targets("x86_64+avx2"))]
fn cells_bound(k: &BoundConstants, phi: &[f64], below: &[f64], v: &[f64], c: &[f64]) -> f64 {
    let m = phi.len();
    let (below, c, v_out, v_in) = (&below[..m], &c[..m], &v[..m], &v[1..=m]);
    let mut best = 0.0f64;
    for j in 0..m {
        best = best.max(cell_bound(k, phi[j], below[j], v_out[j], v_in[j], c[j]));
    }
    best
}

/// The factor on the measured drift of [`CachedRate`]: the margin covers this many times the
/// drift the last interval's rate of change extrapolates to over the next interval [-].
pub const DRIFT_SAFETY: f64 = 4.0;
/// The largest margin of [`CachedRate`] [-]: an interval that would need more is halved until
/// it does not (down to a refresh at every step, which needs none).
pub const BOUND_MAX_MARGIN: f64 = 0.25;
/// The smallest margin of [`CachedRate`] between refreshes [-], where the measured drift is less.
pub const BOUND_MIN_MARGIN: f64 = 0.01;
/// The longest interval between two evaluations of [`rate_bound`] \[steps\].
pub const BOUND_MAX_INTERVAL: u32 = 16;

/// [`rate_bound`] R' evaluated at an interval of 1 to [`BOUND_MAX_INTERVAL`] steps set by its
/// measured drift, with a margin m in between: the rate is `(1 + m) R'` of the last evaluation
/// (docs/explicit-stability.md, section 5, "The bound between refreshes").
///
/// At each evaluation the relative change of R' since the one before, over the k steps between
/// them, gives a drift rate d = |R'_new / R'_old - 1| / k per step. The next interval k' is at
/// most twice the last (starting from every step), and halved until the margin it needs,
/// m = [`DRIFT_SAFETY`] d k' (at least [`BOUND_MIN_MARGIN`]), is at most [`BOUND_MAX_MARGIN`];
/// at k' = 1 the value is used only at the state it was evaluated at, so m = 0 and the step is
/// the every-step rule's. So between two evaluations the margin covers four times the drift the
/// last interval's rate extrapolates to. A later evaluation that finds R' above `(1 + m)` times
/// the one before counts in `exceeded` (the steps between may have used a rate below R') and
/// drops the interval to every step. That holds R' only where it drifts smoothly: a jump of
/// the largest R'_k from one cell to another is found at the next evaluation. Measured, not
/// proven: tests/stability.rs feeds a `CachedRate` the states of long runs and requires at
/// least 0.6 of a fresh R' at every state (0.87 and 0.71 at worst on its two runs).
#[derive(Clone, Debug)]
pub struct CachedRate {
    /// R' at the last evaluation [1/t_s] (NaN before the first).
    value: f64,
    /// The margin m in use [-].
    margin: f64,
    /// Steps since the last evaluation, and the interval until the next.
    since: u32,
    interval: u32,
    /// Evaluations of [`rate_bound`] so far.
    pub refreshes: u64,
    /// Evaluations that found R' above `(1 + m)` times the value used since the one before.
    pub exceeded: u64,
}

impl Default for CachedRate {
    fn default() -> Self {
        Self::new()
    }
}

impl CachedRate {
    /// Nothing evaluated yet: the first call evaluates.
    pub fn new() -> Self {
        Self {
            value: f64::NAN,
            margin: 0.0,
            since: 0,
            interval: 1,
            refreshes: 0,
            exceeded: 0,
        }
    }

    /// The margin in use [-] (0 when the value is evaluated at every step).
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// `(1 + m) R'` [1/t_s], R' evaluated by `evaluate` when due.
    #[inline]
    pub fn rate(&mut self, evaluate: impl FnOnce() -> f64) -> f64 {
        if self.since >= self.interval || self.value.is_nan() {
            self.refresh(evaluate());
        }
        self.since += 1;
        (1.0 + self.margin) * self.value
    }

    /// Takes the new value `new` of R' and sets the next interval and margin.
    fn refresh(&mut self, new: f64) {
        let old = self.value;
        let per_step = if old.is_nan() {
            f64::INFINITY
        } else if new == old {
            0.0
        } else {
            // (old = 0 < new: infinite.)
            (new - old).abs() / old / f64::from(self.since.max(1))
        };
        // A value used only at its own state (since = 1) cannot have been exceeded.
        let beyond = self.since > 1 && new > (1.0 + self.margin) * old;
        self.exceeded += u64::from(beyond);
        let mut k = if beyond || !per_step.is_finite() {
            1
        } else {
            (2 * self.interval).min(BOUND_MAX_INTERVAL)
        };
        while k > 1 && DRIFT_SAFETY * per_step * f64::from(k) > BOUND_MAX_MARGIN {
            k /= 2;
        }
        self.margin = if k == 1 {
            0.0
        } else {
            (DRIFT_SAFETY * per_step * f64::from(k)).max(BOUND_MIN_MARGIN)
        };
        self.interval = k;
        self.value = new;
        self.since = 0;
        self.refreshes += 1;
    }
}

/// The Jacobian J = d(rate)/d(phi) of the reduced ODE (upwind transport) at one state, applied
/// without forming it (docs/explicit-stability.md, section 5): `J u = -(1/dz) D [v u_up +
/// phi_up dv]`, `dv = -A^{-1} (dR/dphi) u` with A = dR/dv the tridiagonal velocity matrix. The
/// velocity rows are the analytic ones of the DAE ([`super::jacobian`], the band IDA uses), so
/// one product is one tridiagonal solve, O(N), no allocation.
#[derive(Clone, Debug)]
pub struct Linearisation {
    n: usize,
    inv_dz: f64,
    /// Per face i (1..N-1): A's diagonal, its couplings to v_(i+1) and v_(i-1) (`lower`
    /// divided by the Thomas denominator once factored, [`Self::assemble`]), and dR_i/dphi of
    /// the cell above (i) and below (i - 1).
    diag: Vec<f64>,
    upper: Vec<f64>,
    lower: Vec<f64>,
    d_above: Vec<f64>,
    d_below: Vec<f64>,
    /// Per face the velocity split by its upwind cell (`v_above`: v_i where the cell above
    /// is upwind, else 0; `v_below` likewise; walls 0), and the upwind phi.
    v_above: Vec<f64>,
    v_below: Vec<f64>,
    phi_up: Vec<f64>,
    /// The factors of A, computed once per state ([`Self::assemble`]): eliminated from the
    /// bottom wall over faces 1..=`meet` and from the top wall over faces N-1 down to
    /// `meet` + 1, so that each solve runs two independent recurrences side by side (each
    /// hides the other's latency, as the velocity solve's `eliminate` does). Per face: the
    /// inverse of its pivot, its coupling to the face it was eliminated from over that pivot
    /// (in `lower` or `upper`), and its coupling to the face beyond over the pivot (`ratio`).
    ratio: Vec<f64>,
    inv_denom: Vec<f64>,
    meet: usize,
    /// 1 / (1 - ratio_meet ratio_(meet+1)): the two sweeps' last faces solved together.
    inv_join: f64,
    /// dv (N+1, walls 0).
    dv: Vec<f64>,
}

impl super::jacobian::BandSink for Linearisation {
    fn set(&mut self, row: usize, col: usize, value: f64) {
        // Velocity rows only: row 2i - 1 is face i; columns 2i - 1 +- 2 are v_(i+-1), 2i and
        // 2i - 2 the cells above and below (DaeLayout).
        let i = row.div_ceil(2);
        if col == row {
            self.diag[i] = value;
        } else if col == row + 2 {
            self.upper[i] = value;
        } else if col + 2 == row {
            self.lower[i] = value;
        } else if col == row + 1 {
            self.d_above[i] = value;
        } else if col + 1 == row {
            self.d_below[i] = value;
        }
    }
}

impl Linearisation {
    /// Workspace for `cells` cells.
    pub fn new(cells: usize) -> Self {
        let f = vec![0.0; cells + 1];
        Self {
            n: cells,
            inv_dz: cells as f64,
            diag: f.clone(),
            upper: f.clone(),
            lower: f.clone(),
            d_above: f.clone(),
            d_below: f.clone(),
            v_above: f.clone(),
            v_below: f.clone(),
            phi_up: f.clone(),
            ratio: f.clone(),
            inv_denom: f.clone(),
            meet: 0,
            inv_join: 1.0,
            dv: f,
        }
    }

    /// Linearises about the state `phi` with its face velocities `v` (N+1).
    pub fn assemble(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &[f64]) {
        let n = self.n;
        self.inv_dz = 1.0 / grid.dz;
        for x in [
            &mut self.diag,
            &mut self.upper,
            &mut self.lower,
            &mut self.d_above,
            &mut self.d_below,
        ] {
            x.iter_mut().for_each(|c| *c = 0.0);
        }
        super::jacobian::velocity_rows(model, grid, phi, v, self);
        for i in 1..n {
            let k = super::volume_balance::upwind_cell(v, i);
            let (above, below) = if k == i { (v[i], 0.0) } else { (0.0, v[i]) };
            self.v_above[i] = above;
            self.v_below[i] = below;
            self.phi_up[i] = phi[k];
        }
        // A's factors (the same for every product at this state). From the bottom (faces
        // 1..=meet): pivots d_i = diag_i - lower_i ratio_(i-1), ratio_i = upper_i/d_i, and
        // lower_i/d_i stored in place of lower_i; from the top (faces N-1 down to meet+1)
        // likewise with lower and upper exchanged. The couplings to the walls (lower_1,
        // upper_(N-1)) are dropped: v_0 = v_N = 0.
        let faces = n.saturating_sub(1);
        let meet = faces - faces / 2;
        self.meet = meet;
        let mut prev_ratio = 0.0;
        for i in 1..=meet {
            let l = if i > 1 { self.lower[i] } else { 0.0 };
            let inv = 1.0 / (self.diag[i] - l * prev_ratio);
            self.inv_denom[i] = inv;
            self.lower[i] = l * inv;
            prev_ratio = self.upper[i] * inv;
            self.ratio[i] = prev_ratio;
        }
        let mut prev_ratio = 0.0;
        for i in (meet + 1..n).rev() {
            let u = if i + 1 < n { self.upper[i] } else { 0.0 };
            let inv = 1.0 / (self.diag[i] - u * prev_ratio);
            self.inv_denom[i] = inv;
            self.upper[i] = u * inv;
            prev_ratio = self.lower[i] * inv;
            self.ratio[i] = prev_ratio;
        }
        // Faces meet and meet + 1 hold v_meet = y_meet - ratio_meet v_(meet+1) and
        // v_(meet+1) = z_(meet+1) - ratio_(meet+1) v_meet (|ratios| < 1: diagonal dominance).
        self.inv_join = if meet + 1 < n {
            1.0 / (1.0 - self.ratio[meet] * self.ratio[meet + 1])
        } else {
            1.0
        };
    }

    /// `out = J u` [1/t_s] (`u`, `out`: N cells).
    pub fn apply(&mut self, u: &[f64], out: &mut [f64]) {
        let n = self.n;
        // Forward sweep of A dv = -(dR/dphi) u over faces 1..N-1 (strictly diagonally dominant).
        // (A's factors from `assemble`: multiplications only.)
        // The two sweeps of [`Self::assemble`]'s factors side by side, from the walls to the
        // meeting faces, then the substitution outwards from there, again two chains at once.
        let dv = &mut self.dv;
        dv[0] = 0.0;
        dv[n] = 0.0;
        let (meet, faces) = (self.meet, n.saturating_sub(1));
        let both = faces / 2;
        let rhs = |i: usize| -(self.d_above[i] * u[i] + self.d_below[i] * u[i - 1]);
        let (mut bottom, mut top) = (0.0, 0.0);
        for k in 0..both {
            let (i, j) = (1 + k, n - 1 - k);
            bottom = rhs(i) * self.inv_denom[i] - self.lower[i] * bottom;
            dv[i] = bottom;
            top = rhs(j) * self.inv_denom[j] - self.upper[j] * top;
            dv[j] = top;
        }
        if meet > both {
            dv[meet] = rhs(meet) * self.inv_denom[meet] - self.lower[meet] * bottom;
        }
        if meet == 0 {
            return self.fluxes(u, out);
        }
        if meet + 1 < n {
            let (y, z) = (dv[meet], dv[meet + 1]);
            let v_meet = (y - self.ratio[meet] * z) * self.inv_join;
            dv[meet] = v_meet;
            dv[meet + 1] = z - self.ratio[meet + 1] * v_meet;
        }
        let (mut down, mut up) = (meet, meet + 1);
        while down > 1 || up + 1 < n {
            if down > 1 {
                down -= 1;
                dv[down] -= self.ratio[down] * dv[down + 1];
            }
            if up + 1 < n {
                up += 1;
                dv[up] -= self.ratio[up] * dv[up - 1];
            }
        }
        self.fluxes(u, out);
    }

    /// `out = -(1/dz) D [v u_up + phi_up dv]` with the `dv` of [`Self::apply`]'s solve: the
    /// flux perturbation of face i, `v_above_i u_i + v_below_i u_(i-1) + phi_up_i dv_i` (0 on
    /// the walls), overwrites dv_i, then its differences give `out`: two passes without a
    /// gather or a branch, so that they vectorise.
    fn fluxes(&mut self, u: &[f64], out: &mut [f64]) {
        let n = self.n;
        let flux = &mut self.dv[..=n];
        for i in 1..n {
            flux[i] =
                self.v_above[i] * u[i] + self.v_below[i] * u[i - 1] + self.phi_up[i] * flux[i];
        }
        for (o, f) in out[..n].iter_mut().zip(flux.windows(2)) {
            *o = -(f[1] - f[0]) * self.inv_dz;
        }
    }
}

/// The most Arnoldi steps of the Krylov estimate (docs/explicit-stability.md, section 5).
pub const KRYLOV_DIM: usize = 40;
/// The first Arnoldi step at which a full estimate looks at its limit \[steps\].
pub const KRYLOV_CHECK_FROM: usize = 16;
/// The Arnoldi steps between two looks at the limit \[steps\].
pub const KRYLOV_CHECK_EVERY: usize = 8;
/// The relative change of the limit between two looks at or below which a full estimate
/// stops (at the second look or later) \[-\]: measured, its stopped limit lay within 0.5 % of
/// a 96-step one at every full refresh of five runs (docs/explicit-stability.md, section 5).
pub const KRYLOV_STALL: f64 = 0.005;

/// Workspace of [`krylov_limit`], allocated once for a grid (so that a refresh inside the
/// explicit time loop allocates nothing).
#[derive(Clone, Debug)]
pub struct KrylovWork {
    occ: Vec<usize>,
    full: Vec<f64>,
    out: Vec<f64>,
    w: Vec<f64>,
    basis: Vec<Vec<f64>>,
    h: Vec<Vec<f64>>,
    a: Vec<Vec<Cx>>,
    rot: Vec<(Cx, Cx)>,
    eig: Vec<(f64, f64)>,
    /// The limiting Ritz vector of the last estimate (real part plus imaginary part, over all
    /// cells; empty before the first), a start for [`krylov_limit_warm`].
    ritz: Vec<f64>,
    /// Inverse iteration's matrix and vector for the Ritz vector.
    lu: Vec<Vec<Cx>>,
    y: Vec<Cx>,
    swapped: Vec<bool>,
}

impl KrylovWork {
    /// Workspace for `cells` cells and [`KRYLOV_DIM`] Arnoldi steps.
    pub fn new(cells: usize) -> Self {
        Self::with_steps(cells, KRYLOV_DIM)
    }

    /// Workspace for `cells` cells and up to `steps` Arnoldi steps (for
    /// [`krylov_limit_unstopped`]).
    pub fn with_steps(cells: usize, steps: usize) -> Self {
        let m = steps.max(1);
        Self {
            occ: Vec::with_capacity(cells),
            full: vec![0.0; cells],
            out: vec![0.0; cells],
            w: vec![0.0; cells],
            basis: vec![vec![0.0; cells]; m + 1],
            h: vec![vec![0.0; m]; m + 1],
            a: vec![vec![Cx::default(); m]; m],
            rot: vec![(Cx::default(), Cx::default()); m],
            eig: Vec::with_capacity(m),
            ritz: Vec::with_capacity(cells),
            lu: vec![vec![Cx::default(); m]; m],
            y: vec![Cx::default(); m],
            swapped: vec![false; m],
        }
    }
}

/// Forward Euler's step limit `min over lambda of -2 Re(lambda)/|lambda|^2` over the Ritz values
/// of at most [`KRYLOV_DIM`] Arnoldi steps on J restricted to the occupied cells (empty cells
/// stay empty), from a fixed pseudo-random start, stopped once the limit stalls
/// ([`KRYLOV_STALL`]) \[t_s\]; and the limiting Ritz value (re, im).
/// Ritz values with Re >= 0 (growth of the ODE itself) are not counted. No allocation.
pub fn krylov_limit(
    lin: &mut Linearisation,
    phi: &[f64],
    work: &mut KrylovWork,
) -> (f64, (f64, f64)) {
    arnoldi_limit(lin, phi, work, KRYLOV_DIM, false, true)
}

/// [`krylov_limit`] in all the Arnoldi steps `work` has room for ([`KrylovWork::with_steps`]),
/// without the early stop on a stalled limit: a reference for the checks of the estimates the
/// step rule makes \[t_s\].
pub fn krylov_limit_unstopped(
    lin: &mut Linearisation,
    phi: &[f64],
    work: &mut KrylovWork,
) -> (f64, (f64, f64)) {
    let steps = work.lu.len();
    arnoldi_limit(lin, phi, work, steps, false, false)
}

/// Arnoldi steps of a refresh started from the previous estimate's limiting Ritz vector
/// ([`krylov_limit_warm`]).
pub const KRYLOV_WARM_DIM: usize = 16;
/// The fraction of a warm-started estimate's limit that the step rule takes for the limit
/// (below the full estimate of [`krylov_limit`] at every forced refresh measured: warm / full
/// at most 1.034, docs/explicit-stability.md section 5).
pub const KRYLOV_WARM_SAFETY: f64 = 0.95;
/// The oldest estimate \[steps\] whose Ritz vector starts a forced refresh
/// ([`krylov_limit_warm`]); an older one starts a full estimate (after 320-1728 steps the warm
/// estimate was up to 1.21x the full one, within 200 steps at most 1.034x).
pub const WARM_MAX_AGE: u32 = 200;

/// [`krylov_limit`] in [`KRYLOV_WARM_DIM`] Arnoldi steps from a start that adds to the fixed
/// pseudo-random one (of equal norm) the limiting Ritz vector of the previous estimate made
/// with `work` (its real plus imaginary part, restricted to the cells occupied now), or the
/// fixed start alone when there is none. The previous limiting mode then converges within a
/// few steps, the other modes as in a fresh run of that many steps. No allocation.
pub fn krylov_limit_warm(
    lin: &mut Linearisation,
    phi: &[f64],
    work: &mut KrylovWork,
) -> (f64, (f64, f64)) {
    let warm = work.ritz.len() == phi.len();
    arnoldi_limit(lin, phi, work, KRYLOV_WARM_DIM, warm, true)
}

fn arnoldi_limit(
    lin: &mut Linearisation,
    phi: &[f64],
    work: &mut KrylovWork,
    max_dim: usize,
    warm: bool,
    stall: bool,
) -> (f64, (f64, f64)) {
    let n = phi.len();
    let KrylovWork {
        occ,
        full,
        out,
        w,
        basis,
        h,
        a,
        rot,
        eig,
        ritz,
        lu,
        y,
        swapped,
    } = work;
    occ.clear();
    occ.extend((0..n).filter(|&k| phi[k] >= super::volume_balance::PHI_CARRIED));
    let m_occ = occ.len();
    let dim = max_dim.min(lu.len()).min(m_occ);
    if dim == 0 {
        return (f64::INFINITY, (0.0, 0.0));
    }
    full.iter_mut().for_each(|x| *x = 0.0);
    h.iter_mut()
        .for_each(|r| r.iter_mut().for_each(|x| *x = 0.0));
    // A fixed start touching every occupied cell (golden-ratio sequence), normalised.
    for (j, x) in basis[0][..m_occ].iter_mut().enumerate() {
        *x = (j as f64 * 0.618_033_988_749_895).fract() - 0.5;
    }
    let norm = basis[0][..m_occ].iter().map(|x| x * x).sum::<f64>().sqrt();
    basis[0][..m_occ].iter_mut().for_each(|x| *x /= norm);
    if warm {
        let r2 = occ.iter().map(|&k| ritz[k] * ritz[k]).sum::<f64>();
        if r2 > 0.0 && r2.is_finite() {
            let s = 1.0 / r2.sqrt();
            for (x, &k) in basis[0][..m_occ].iter_mut().zip(occ.iter()) {
                *x += s * ritz[k];
            }
            let norm = basis[0][..m_occ].iter().map(|x| x * x).sum::<f64>().sqrt();
            basis[0][..m_occ].iter_mut().for_each(|x| *x /= norm);
        }
    }
    // The occupied cells are most often the bottom ones, 0..m_occ (the gel below its
    // interface): then the basis vectors are copied in and the products read out in place,
    // without the scatter and gather through `occ`.
    let prefix = occ[m_occ - 1] == m_occ - 1;
    let mut k_dim = dim;
    // The limit (and limiting Ritz value) at the last stall check, and its step (NaN and 0
    // before the first: never stalled).
    let mut checked = (f64::NAN, (0.0, 0.0));
    let mut checked_at = 0;
    for j in 0..dim {
        if prefix {
            full[..m_occ].copy_from_slice(&basis[j][..m_occ]);
            lin.apply(full, w);
        } else {
            for (&k, &x) in occ.iter().zip(&basis[j][..m_occ]) {
                full[k] = x;
            }
            lin.apply(full, out);
            for (x, &k) in w.iter_mut().zip(occ.iter()) {
                *x = out[k];
            }
        }
        let w = &mut w[..m_occ];
        // Modified Gram-Schmidt: for each q_i in turn h = q_i . w, w -= h q_i, each subtraction
        // fused with the next product (one pass over w instead of two); repeated once when the
        // pass cancelled more than 1 - 1/sqrt(2) of w's norm (the DGKS criterion, as in ARPACK:
        // the basis then stays orthogonal to rounding; a second pass on a w that kept its norm
        // changes it at rounding only).
        let before = dot(w, w);
        let mut hij = dot(&basis[0][..m_occ], w);
        let mut nw2 = 0.0;
        for pass in 0..2 {
            for i in 0..=j {
                h[i][j] += hij;
                let q = &basis[i][..m_occ];
                let next = if i < j {
                    Some(&basis[i + 1][..m_occ])
                } else {
                    None
                };
                hij = subtract_then_dot(w, q, hij, next);
            }
            // hij is now |w|^2.
            nw2 = hij;
            if pass == 1 || nw2 > 0.5 * before {
                break;
            }
            hij = dot(&basis[0][..m_occ], w);
        }
        let nw = nw2.sqrt();
        h[j + 1][j] = nw;
        // (A NaN norm stops the iteration too.)
        let grows = nw > 1e-13 * h[j][j].abs().max(1e-300);
        // A full estimate stops early once its limit has stalled: changed by at most
        // KRYLOV_STALL over the last KRYLOV_CHECK_EVERY steps, looked at from
        // KRYLOV_CHECK_FROM steps on (docs/explicit-stability.md, section 5).
        let check = stall
            && j + 1 >= KRYLOV_CHECK_FROM
            && (j + 1) % KRYLOV_CHECK_EVERY == 0
            && j + 1 < dim
            && grows;
        let mut stalled = false;
        if check {
            let now = ritz_limit(h, j + 1, a, rot, eig);
            stalled = (now.0 / checked.0 - 1.0).abs() <= KRYLOV_STALL;
            (checked, checked_at) = (now, j + 1);
        }
        if !grows || j + 1 == dim || stalled {
            k_dim = j + 1;
            break;
        }
        basis[j + 1][..m_occ]
            .iter_mut()
            .zip(w.iter())
            .for_each(|(q, &x)| *q = x / nw);
    }
    // (A stalled estimate ends on the look it just took.)
    let best = if checked_at == k_dim {
        checked
    } else {
        ritz_limit(h, k_dim, a, rot, eig)
    };
    // The limiting Ritz vector V y, (H - theta) y = 0, for the next warm start.
    ritz.clear();
    if best.0.is_finite() && ritz_coefficients(h, k_dim, Cx(best.1 .0, best.1 .1), lu, y, swapped) {
        ritz.resize(n, 0.0);
        for (q, c) in basis.iter().zip(y.iter()).take(k_dim) {
            let c = c.0 + c.1;
            if prefix {
                for (r, &x) in ritz[..m_occ].iter_mut().zip(&q[..m_occ]) {
                    *r += c * x;
                }
            } else {
                for (&k, &x) in occ.iter().zip(&q[..m_occ]) {
                    ritz[k] += c * x;
                }
            }
        }
    }
    best
}

/// Forward Euler's limit `min -2 Re/|theta|^2` over the Ritz values theta with Re < 0 of the
/// leading k x k block of the Hessenberg matrix `h` \[t_s\], and the limiting Ritz value
/// (infinite and (0, 0) when none has Re < 0); `a`, `rot`, `eig` are workspace.
fn ritz_limit(
    h: &[Vec<f64>],
    k: usize,
    a: &mut [Vec<Cx>],
    rot: &mut [(Cx, Cx)],
    eig: &mut Vec<(f64, f64)>,
) -> (f64, (f64, f64)) {
    for (row_a, row_h) in a.iter_mut().zip(h.iter()).take(k) {
        for (x, &y) in row_a.iter_mut().zip(row_h.iter()).take(k) {
            *x = Cx(y, 0.0);
        }
    }
    hessenberg_into(&mut a[..k], k, rot, eig);
    let mut best = (f64::INFINITY, (0.0, 0.0));
    for &(re, im) in eig.iter() {
        let m2 = re * re + im * im;
        if re < 0.0 {
            let lim = -2.0 * re / m2;
            if lim < best.0 {
                best = (lim, (re, im));
            }
        }
    }
    best
}

/// The eigenvector `y` (first `k` entries) of the leading k x k block of the Hessenberg matrix
/// `h` for its eigenvalue `theta`: two steps of inverse iteration with a shift 1e-10 |theta|
/// off it, Gaussian elimination with partial pivoting (a Hessenberg matrix: one row exchange
/// candidate per column). False if it failed (a zero or non-finite vector).
#[allow(clippy::needless_range_loop)] // rows and columns of the small dense block
fn ritz_coefficients(
    h: &[Vec<f64>],
    k: usize,
    theta: Cx,
    lu: &mut [Vec<Cx>],
    y: &mut [Cx],
    swapped: &mut [bool],
) -> bool {
    let shift = theta.add(Cx(1e-10 * theta.abs(), 0.0));
    for i in 0..k {
        for j in 0..k {
            lu[i][j] = Cx(h[i][j], 0.0);
        }
        lu[i][i] = lu[i][i].sub(shift);
    }
    // Factor in place: for a Hessenberg matrix only row j + 1 lies below the pivot of column j;
    // the exchanges are applied to the right-hand sides through `swapped`.
    swapped[..k].iter_mut().for_each(|x| *x = false);
    for j in 0..k.saturating_sub(1) {
        if lu[j + 1][j].norm_sqr() > lu[j][j].norm_sqr() {
            for c in j..k {
                let (u, v) = (lu[j][c], lu[j + 1][c]);
                lu[j][c] = v;
                lu[j + 1][c] = u;
            }
            swapped[j] = true;
        }
        let p = lu[j][j];
        if p.norm_sqr() == 0.0 {
            continue;
        }
        let l = lu[j + 1][j].mul(p.conj()).scale(1.0 / p.norm_sqr());
        lu[j + 1][j] = l;
        for c in j + 1..k {
            let u = lu[j][c];
            lu[j + 1][c] = lu[j + 1][c].sub(l.mul(u));
        }
    }
    y[..k].iter_mut().for_each(|x| *x = Cx(1.0, 0.0));
    for _ in 0..2 {
        for j in 0..k.saturating_sub(1) {
            if swapped[j] {
                y.swap(j, j + 1);
            }
            let l = lu[j + 1][j];
            y[j + 1] = y[j + 1].sub(l.mul(y[j]));
        }
        for i in (0..k).rev() {
            let mut acc = y[i];
            for c in i + 1..k {
                acc = acc.sub(lu[i][c].mul(y[c]));
            }
            let p = lu[i][i];
            let p2 = p.norm_sqr().max(f64::MIN_POSITIVE);
            y[i] = acc.mul(p.conj()).scale(1.0 / p2);
        }
        let norm = y[..k].iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return false;
        }
        y[..k].iter_mut().for_each(|c| *c = c.scale(1.0 / norm));
    }
    true
}

/// The dot product of `a` and `b` (same length) in eight independent partial sums, so that
/// it vectorises and is not bound by the latency of one running sum (the Gram-Schmidt of
/// [`krylov_limit`] is made of these); compiled for AVX2 as well (chosen at run time).
#[multiversion(targets("x86_64+avx2"))]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    const LANES: usize = 8;
    let b = &b[..a.len()];
    let mut acc = [0.0f64; LANES];
    let (ac, bc) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = ac
        .remainder()
        .iter()
        .zip(bc.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ac.zip(bc) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// `w -= h q`, then the dot product of the new `w` with `next` (with `w` itself when `next` is
/// `None`), in one pass: the subtraction element by element, the product in the same eight
/// partial sums and tail as [`dot`], so the result is bit for bit `dot(next, w)` after the
/// subtraction. Compiled for AVX2 as well (chosen at run time).
#[multiversion(targets("x86_64+avx2"))]
fn subtract_then_dot(w: &mut [f64], q: &[f64], h: f64, next: Option<&[f64]>) -> f64 {
    const LANES: usize = 8;
    let n = w.len();
    let q = &q[..n];
    let body = n - n % LANES;
    let mut acc = [0.0f64; LANES];
    let mut tail = 0.0;
    match next {
        Some(next) => {
            let next = &next[..n];
            for ((wc, qc), nc) in w[..body]
                .chunks_exact_mut(LANES)
                .zip(q.chunks_exact(LANES))
                .zip(next.chunks_exact(LANES))
            {
                for l in 0..LANES {
                    wc[l] -= h * qc[l];
                    acc[l] += nc[l] * wc[l];
                }
            }
            for k in body..n {
                w[k] -= h * q[k];
            }
            tail = (body..n).map(|k| next[k] * w[k]).sum::<f64>();
        }
        None => {
            for (wc, qc) in w[..body].chunks_exact_mut(LANES).zip(q.chunks_exact(LANES)) {
                for l in 0..LANES {
                    wc[l] -= h * qc[l];
                    acc[l] += wc[l] * wc[l];
                }
            }
            for k in body..n {
                w[k] -= h * q[k];
            }
            if body < n {
                tail = w[body..].iter().map(|x| x * x).sum::<f64>();
            }
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// A complex number for [`hessenberg_eigenvalues`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Cx(f64, f64);

impl Cx {
    fn add(self, o: Cx) -> Cx {
        Cx(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: Cx) -> Cx {
        Cx(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: Cx) -> Cx {
        Cx(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn conj(self) -> Cx {
        Cx(self.0, -self.1)
    }
    /// |z| without `hypot`'s care for overflow (its cost was a fifth of the eigenvalue
    /// iteration's): the Hessenberg entries are rates of at most ~1e6 [1/t_s].
    fn abs(self) -> f64 {
        self.norm_sqr().sqrt()
    }
    fn norm_sqr(self) -> f64 {
        self.0 * self.0 + self.1 * self.1
    }
    fn scale(self, s: f64) -> Cx {
        Cx(self.0 * s, self.1 * s)
    }
    fn sqrt(self) -> Cx {
        let r = self.abs();
        let re = (0.5 * (r + self.0)).max(0.0).sqrt();
        let im = (0.5 * (r - self.0)).max(0.0).sqrt();
        Cx(re, if self.1 < 0.0 { -im } else { im })
    }
}

/// The eigenvalues (re, im) of the real upper Hessenberg matrix `h` (rows; m <= a few dozen):
/// the complex shifted QR algorithm with Wilkinson shifts, Givens rotations and deflation on the
/// active block (eigenvalues only, no Schur vectors). O(m^3) per sweep of deflations.
#[allow(clippy::needless_range_loop)] // rows and columns of the active block
pub fn hessenberg_eigenvalues(h: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let m = h.len();
    let mut a: Vec<Vec<Cx>> = h
        .iter()
        .map(|r| r.iter().map(|&x| Cx(x, 0.0)).collect())
        .collect();
    let mut out = Vec::with_capacity(m);
    let mut rot = vec![(Cx::default(), Cx::default()); m];
    hessenberg_into(&mut a, m, &mut rot, &mut out);
    out
}

/// [`hessenberg_eigenvalues`] of the leading m x m block of `a` (overwritten), into `out`
/// (cleared; no allocation when its capacity is >= m), `rot` workspace (>= m).
#[allow(clippy::needless_range_loop)] // rows and columns of the active block
fn hessenberg_into(a: &mut [Vec<Cx>], m: usize, rot: &mut [(Cx, Cx)], out: &mut Vec<(f64, f64)>) {
    out.clear();
    let mut hi = m; // active block [lo, hi)
    let mut iter = 0u32;
    while hi > 0 {
        if hi == 1 {
            out.push((a[0][0].0, a[0][0].1));
            break;
        }
        // Deflate negligible subdiagonals; lo = start of the unreduced block ending at hi - 1.
        let mut lo = hi - 1;
        while lo > 0 {
            let tiny = f64::EPSILON * (a[lo][lo].abs() + a[lo - 1][lo - 1].abs());
            if a[lo][lo - 1].abs() <= tiny {
                a[lo][lo - 1] = Cx::default();
                break;
            }
            lo -= 1;
        }
        if lo == hi - 1 {
            out.push((a[lo][lo].0, a[lo][lo].1));
            hi -= 1;
            iter = 0;
            continue;
        }
        iter += 1;
        if iter > 300 {
            // Not converged (never seen): report the diagonal of the block as it stands.
            for d in (lo..hi).map(|k| a[k][k]) {
                out.push((d.0, d.1));
            }
            hi = lo;
            iter = 0;
            continue;
        }
        // Wilkinson shift: the eigenvalue of the trailing 2x2 closest to its last entry
        // (an exceptional shift every 11th iteration).
        let (p, q) = (hi - 2, hi - 1);
        let shift = if iter % 11 == 0 {
            a[q][q].add(Cx(a[q][p].abs() * 0.75, a[q][p].abs() * 0.5))
        } else {
            let (x, y, z, w) = (a[p][p], a[p][q], a[q][p], a[q][q]);
            let half = x.sub(w).scale(0.5);
            let disc = half.mul(half).add(y.mul(z)).sqrt();
            let (m1, m2) = (w.add(half).add(disc), w.add(half).sub(disc));
            if m1.sub(w).abs() < m2.sub(w).abs() {
                m1
            } else {
                m2
            }
        };
        for k in lo..hi {
            a[k][k] = a[k][k].sub(shift);
        }
        // QR by Givens rotations on the block, then RQ.
        for k in lo..hi - 1 {
            let (x, y) = (a[k][k], a[k + 1][k]);
            let r = (x.norm_sqr() + y.norm_sqr()).sqrt();
            let (c, s) = if r == 0.0 {
                (Cx(1.0, 0.0), Cx::default())
            } else {
                (x.scale(1.0 / r), y.scale(1.0 / r))
            };
            rot[k] = (c, s);
            for j in k..hi {
                let (u, v) = (a[k][j], a[k + 1][j]);
                a[k][j] = c.conj().mul(u).add(s.conj().mul(v));
                a[k + 1][j] = c.mul(v).sub(s.mul(u));
            }
        }
        for k in lo..hi - 1 {
            let (c, s) = rot[k];
            for row in a.iter_mut().take((k + 2).min(hi)).skip(lo) {
                let (u, v) = (row[k], row[k + 1]);
                row[k] = u.mul(c).add(v.mul(s));
                row[k + 1] = v.mul(c.conj()).sub(u.mul(s.conj()));
            }
        }
        for k in lo..hi {
            a[k][k] = a[k][k].add(shift);
        }
    }
}

/// The fraction of the Krylov limit the step rule takes at cfl = 1.
pub const KRYLOV_SAFETY: f64 = 0.6;
/// The shortest interval between Krylov refreshes \[steps\] (sooner when the bound moves by more
/// than `REFRESH_DRIFT` relatively).
pub const REFRESH_STEPS: u32 = 100;
/// The longest interval between Krylov refreshes \[steps\].
pub const REFRESH_MAX_STEPS: u32 = 3200;
/// The change of the Krylov limit between two refreshes below which the interval doubles
/// (above four times it, the interval halves, down to [`REFRESH_STEPS`]).
pub const KRYLOV_DRIFT: f64 = 0.025;
/// Relative change of the bound R' of [`rate_bound`] since the last Krylov refresh that forces
/// one. (0.1 on the sampled rate (B) refreshed about every second step from 1e3 t_s on, its
/// maximum jumping between cells: 4x the cost of a step; a drift of 50 % of the limit within a
/// refresh leaves the step at 0.6 x 1.5 = 0.9 of it.)
pub const REFRESH_DRIFT: f64 = 0.5;
/// Fall of the bound R' since the last Krylov refresh that forces one (a factor). Through the
/// forming of the bed on the default case R' halves every 40-60 steps while the Krylov limit
/// changes by 6-12 % between refreshes; a refresh only at a fall by 8x saves a third of the
/// refreshes at N = 8000 but lengthens the steps there enough to raise the error against IDA
/// by 0.3-1.6 % (CFL 0.5 to 1), so the fall is held to 2x, the rise to 1 + `REFRESH_DRIFT`.
pub const REFRESH_FALL: f64 = 2.0;

/// The Krylov estimate is made only where the bound R exceeds the transport rate max|v|/dz by
/// more than this factor: below it the estimate could lengthen the step by at most this factor,
/// and R alone (never less safe than with the estimate, which only lengthens steps) sets it.
/// (On the default case the bound held with its 1 % margin lies at 1.01 x the transport rate
/// through the linear collapse, where the estimate was refreshed every 100 to 3200 steps for
/// nothing.)
pub const KRYLOV_MIN_GAIN: f64 = 1.05;

/// The stability rate of the step rule (docs/explicit-stability.md, eq. (K)): the bound R of
/// [`CachedRate`] ([`rate_bound`] with its margin, refreshed on its measured drift), and, where
/// it binds (R > max|v|/dz), the Krylov rate 1/(S L_K), refreshed at an interval between
/// [`REFRESH_STEPS`] and [`REFRESH_MAX_STEPS`] steps adapted to the measured change of L_K
/// between refreshes, or sooner when R drifts: the step is `cfl / max(min(R, 1/(S L_K)),
/// max|v|/dz)`.
///
/// Why the Krylov rate still bounds forward Euler's limit between refreshes: S = 0.6 leaves the
/// step within the limit while the limit has fallen by less than 40 % since the refresh; the
/// interval grows (doubles) only after two consecutive refreshes found L_K changed by less than
/// [`KRYLOV_DRIFT`] = 2.5 %, and halves when the change exceeds 10 %, so the interval is one over
/// which the limit was just measured to move by well under the 40 %; an abrupt change moves R
/// and forces a refresh (`REFRESH_DRIFT`) while the Krylov rate sets the step. A refresh that
/// finds the Krylov rate at or above R (R sets the step, as in the linear collapse) doubles the
/// interval whatever the change: a stale estimate there costs no stability, since min(R, .)
/// is R; should R later rise above it, an estimate older than [`REFRESH_STEPS`] is refreshed
/// before it is used. A refresh forced by R within [`WARM_MAX_AGE`] steps of the last is
/// warm-started ([`krylov_limit_warm`]) and its limit taken at [`KRYLOV_WARM_SAFETY`], at or
/// below the full estimate's wherever compared.
#[derive(Clone, Debug)]
pub struct StepBound {
    lin: Linearisation,
    work: KrylovWork,
    /// The frozen-coefficient bound, refreshed on its drift.
    pub bound: CachedRate,
    /// 1/(S L_K) of the last refresh [1/t_s] (0 before the first).
    krylov_rate: f64,
    /// The bound R at that refresh [1/t_s].
    cheap_then: f64,
    since: u32,
    interval: u32,
    /// The last refresh found the Krylov rate at or above R (so not setting the step).
    idle: bool,
    /// Refreshes so far.
    pub refreshes: u64,
    /// Refreshes so far that were warm-started ([`krylov_limit_warm`]).
    pub warm_refreshes: u64,
}

impl StepBound {
    /// Workspace for `cells` cells.
    pub fn new(cells: usize) -> Self {
        Self {
            lin: Linearisation::new(cells),
            work: KrylovWork::new(cells),
            bound: CachedRate::new(),
            krylov_rate: 0.0,
            cheap_then: 0.0,
            since: 0,
            interval: REFRESH_STEPS,
            idle: false,
            refreshes: 0,
            warm_refreshes: 0,
        }
    }

    /// 1/(S L) of the last Krylov refresh, L the limit the rule took (a warm estimate's at
    /// [`KRYLOV_WARM_SAFETY`]) [1/t_s]; 0 before the first refresh.
    pub fn krylov_rate(&self) -> f64 {
        self.krylov_rate
    }

    /// The rate [1/t_s] of the state `phi` with face velocities `v` and the couplings of the
    /// velocity solve there ([`rate_bound`]), whose largest carrying speed is `speed` \[v_s\]: the
    /// step at `cfl` is `cfl / max(rate, speed/dz)`.
    pub fn rate(
        &mut self,
        model: &Model,
        grid: &Grid,
        phi: &[f64],
        v: &[f64],
        coupling: Couplings,
        speed: f64,
    ) -> f64 {
        let cheap = self
            .bound
            .rate(|| rate_bound(model, grid, phi, v, coupling));
        if cheap <= KRYLOV_MIN_GAIN * speed / grid.dz {
            // Transport binds, or the bound lies so close to it that no estimate could lengthen
            // the step by more than KRYLOV_MIN_GAIN: the bound alone, as safe as ever.
            self.since = self.since.saturating_add(1);
            return cheap;
        }
        // (NaN before the first refresh: cheap_then = 0.) A rise of R by REFRESH_DRIFT, or a
        // fall to 1/REFRESH_FALL of it, counts as a change of state.
        let ratio = cheap / self.cheap_then;
        let steady = ratio <= 1.0 + REFRESH_DRIFT && ratio * REFRESH_FALL >= 1.0;
        let due = self.since >= self.interval;
        // The Krylov rate sets the step only where it lies below R; an estimate that did not
        // (idle) is used once it does only if at most REFRESH_STEPS old, as before.
        let binds = cheap > self.krylov_rate;
        let stale = self.idle && self.since >= REFRESH_STEPS;
        if self.krylov_rate == 0.0 || due || (binds && (!steady || stale)) {
            self.refresh(model, grid, phi, v, cheap, due && steady);
        }
        self.since = self.since.saturating_add(1);
        cheap.min(self.krylov_rate)
    }

    /// Recomputes the Krylov rate at `phi`; `due` when the interval ran out with R steady (the
    /// change of L_K since the last refresh then sets the next interval).
    fn refresh(
        &mut self,
        model: &Model,
        grid: &Grid,
        phi: &[f64],
        v: &[f64],
        cheap: f64,
        due: bool,
    ) {
        // Between the scheduled refreshes (a change of R forced this one), within
        // WARM_MAX_AGE steps of the last, the cheaper warm-started estimate.
        let warm =
            self.krylov_rate > 0.0 && self.since < self.interval && self.since <= WARM_MAX_AGE;
        self.lin.assemble(model, grid, phi, v);
        let (limit, _) = if warm {
            krylov_limit_warm(&mut self.lin, phi, &mut self.work)
        } else {
            krylov_limit(&mut self.lin, phi, &mut self.work)
        };
        let limit = if warm {
            KRYLOV_WARM_SAFETY * limit
        } else {
            limit
        };
        let rate = if limit.is_finite() && limit > 0.0 {
            1.0 / (KRYLOV_SAFETY * limit)
        } else {
            cheap
        };
        let consecutive = due && self.krylov_rate > 0.0 && self.since <= 2 * self.interval;
        self.idle = rate >= cheap;
        if self.idle && due {
            // R binds: the estimate's age costs no stability, only steps it might lengthen.
            self.interval = (2 * self.interval).min(REFRESH_MAX_STEPS);
        } else if consecutive {
            let change = (rate / self.krylov_rate - 1.0).abs();
            if change < KRYLOV_DRIFT {
                self.interval = (2 * self.interval).min(REFRESH_MAX_STEPS);
            } else if change > 4.0 * KRYLOV_DRIFT {
                self.interval = (self.interval / 2).max(REFRESH_STEPS);
            }
        } else if !due {
            self.interval = REFRESH_STEPS;
        }
        self.krylov_rate = rate;
        self.cheap_then = cheap;
        self.since = 0;
        self.refreshes += 1;
        self.warm_refreshes += u64::from(warm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Params;

    /// Feeds `values` (one per step) to a fresh [`CachedRate`]; returns it and the smallest
    /// rate / value seen.
    fn feed(values: impl Iterator<Item = f64>) -> (CachedRate, f64) {
        let mut c = CachedRate::new();
        let mut worst = f64::INFINITY;
        for x in values {
            worst = worst.min(c.rate(|| x) / x);
        }
        (c, worst)
    }

    #[test]
    fn the_cached_rate_spaces_its_evaluations_by_the_drift() {
        // Constant: every step until the interval has doubled to its longest, then the floor
        // margin (1 %): evaluations at steps 0, 1, 3, 7, then 15, 31, ..., 991 (intervals 1, 2, 4,
        // 8, then 16).
        let (c, worst) = feed(std::iter::repeat(3.0).take(1000));
        assert_eq!(c.interval, BOUND_MAX_INTERVAL);
        assert_eq!(c.margin(), BOUND_MIN_MARGIN);
        assert_eq!(c.refreshes, 4 + 62);
        assert_eq!((c.exceeded, worst), (0, 1.0));
        // A steady growth of 1 % per step: m = 4 (0.01) k <= 0.25 allows k = 4 at most (m = 16 %),
        // and the cached rate stays above the value at every step.
        let (c, worst) = feed((0..2000).map(|j| 1.01f64.powi(j)));
        assert_eq!(c.interval, 4);
        assert!(worst >= 1.0, "{worst}");
        assert_eq!(c.exceeded, 0);
        // 5 % per step: 4 (0.05) 2 = 0.4 > 0.25, so every step, no margin, exact.
        let (c, worst) = feed((0..200).map(|j| 1.05f64.powi(j)));
        assert_eq!((c.interval, c.margin(), c.refreshes), (1, 0.0, 200));
        assert_eq!(worst, 1.0);
        // A jump of 2x after a long constant stretch is found at the next evaluation (counted),
        // used below the value until then, and drops the interval to every step.
        let (c, worst) = feed((0..500).map(|j| if j < 400 { 1.0 } else { 2.0 }));
        assert_eq!(c.exceeded, 1);
        assert!(worst < 1.0);
        assert_eq!(
            c.interval, 16,
            "back to the longest interval after 100 constant steps"
        );
    }

    #[test]
    fn no_krylov_estimate_where_the_bound_lies_near_the_transport_rate() {
        // The default case at t = 0: with the transport rate within KRYLOV_MIN_GAIN of the
        // bound, the bound alone sets the rate and no Krylov estimate is made; 1.2x below it,
        // one is (and the rate is at most the bound).
        let cells = 200;
        let model = crate::physics::Model::new(&Params {
            cells,
            ..Params::default()
        });
        let mut column = crate::discretisation::Column::new(model, cells);
        let phi = column.initial_state();
        let mut rate = vec![0.0; cells];
        column.rate(&phi, &mut rate).unwrap();
        let (v, coupling) = (column.last_velocity(), column.last_couplings());
        let (model, grid) = (&column.model, &column.grid);
        let bound = rate_bound(model, grid, &phi, v, coupling);
        assert!(bound > 0.0);
        for (gain, refreshes) in [(1.02, 0), (1.2, 1)] {
            let speed = bound * grid.dz / gain;
            let mut b = StepBound::new(cells);
            let r = b.rate(model, grid, &phi, v, coupling, speed);
            assert_eq!(b.refreshes, refreshes, "gain {gain}");
            assert!(r <= bound, "gain {gain}: {r} > {bound}");
            if refreshes == 0 {
                assert_eq!(r, bound);
            }
        }
    }

    #[test]
    fn the_jacobian_product_matches_central_differences_of_the_rate() {
        // J u of [`Linearisation`] (two sweeps meeting in the middle) against
        // (f(phi + e u) - f(phi - e u)) / 2e of the column's rate, at a state with a dense bed,
        // a thinning gel above it and an empty top, on even and odd face counts and the
        // smallest grids (one and two interior faces); u is zero on the empty cells.
        for cells in [2usize, 3, 4, 37, 64] {
            let model = Model::new(&Params {
                cells,
                ..Params::default()
            });
            let phi_m = model.phi_m;
            let mut column = crate::discretisation::Column::new(model, cells);
            let top = (cells * 4).div_ceil(5);
            let phi: Vec<f64> = (0..cells)
                .map(|k| {
                    let z = (k as f64 + 0.5) / cells as f64;
                    if k < top {
                        (0.85 * phi_m) * (1.0 - z) + 0.05
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut next = crate::test_util::uniform(cells as u64);
            let u: Vec<f64> = (0..cells)
                .map(|k| if k < top { next() - 0.5 } else { 0.0 })
                .collect();
            let mut f0 = vec![0.0; cells];
            column.rate(&phi, &mut f0).unwrap();
            let mut lin = Linearisation::new(cells);
            lin.assemble(&column.model, &column.grid, &phi, column.last_velocity());
            let mut ju = vec![0.0; cells];
            lin.apply(&u, &mut ju);
            let e = 1e-6;
            let shifted = |sign: f64, column: &mut crate::discretisation::Column| {
                let p: Vec<f64> = phi.iter().zip(&u).map(|(p, d)| p + sign * e * d).collect();
                let mut f = vec![0.0; cells];
                column.rate(&p, &mut f).unwrap();
                f
            };
            let (fp, fm) = (shifted(1.0, &mut column), shifted(-1.0, &mut column));
            let scale = ju.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(scale > 0.0, "cells {cells}");
            for k in 0..cells {
                let fd = (fp[k] - fm[k]) / (2.0 * e);
                assert!(
                    (ju[k] - fd).abs() <= 1e-6 * scale,
                    "cells {cells}, cell {k}: J u {} against {fd}",
                    ju[k]
                );
            }
        }
    }

    #[test]
    fn the_fused_subtraction_and_product_are_dot_s_bit_for_bit() {
        let mut next = crate::test_util::uniform(7);
        for n in [1usize, 7, 8, 9, 23, 64, 1001] {
            let q: Vec<f64> = (0..n).map(|_| next() - 0.5).collect();
            let other: Vec<f64> = (0..n).map(|_| next() - 0.5).collect();
            let w0: Vec<f64> = (0..n).map(|_| next() - 0.5).collect();
            let h = next();
            let mut expected = w0.clone();
            expected
                .iter_mut()
                .zip(&q)
                .for_each(|(x, &qi)| *x -= h * qi);
            let mut w = w0.clone();
            let got = subtract_then_dot(&mut w, &q, h, Some(&other));
            assert_eq!(w, expected);
            assert_eq!(got.to_bits(), dot(&other, &expected).to_bits(), "n = {n}");
            let mut w = w0.clone();
            let got = subtract_then_dot(&mut w, &q, h, None);
            assert_eq!(
                got.to_bits(),
                dot(&expected, &expected).to_bits(),
                "n = {n}"
            );
        }
    }

    #[test]
    fn the_ritz_coefficients_are_eigenvectors_of_the_hessenberg_matrix() {
        // A random 12 x 12 upper Hessenberg matrix (complex pairs among its eigenvalues): for
        // each eigenvalue the inverse iteration's y has |H y - theta y| <= 1e-8 |theta| |y|.
        let k = 12;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let h: Vec<Vec<f64>> = (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| if i <= j + 1 { next() } else { 0.0 })
                    .collect()
            })
            .collect();
        let mut lu = vec![vec![Cx::default(); KRYLOV_DIM]; KRYLOV_DIM];
        let mut y = vec![Cx::default(); KRYLOV_DIM];
        let mut swapped = vec![false; KRYLOV_DIM];
        let eig = hessenberg_eigenvalues(&h);
        assert!(eig.iter().any(|e| e.1.abs() > 1e-3), "{eig:?}");
        for &(re, im) in &eig {
            let theta = Cx(re, im);
            assert!(ritz_coefficients(
                &h,
                k,
                theta,
                &mut lu,
                &mut y,
                &mut swapped
            ));
            let mut res = 0.0;
            for (i, row) in h.iter().enumerate() {
                let hy = row
                    .iter()
                    .zip(&y)
                    .fold(Cx::default(), |acc, (&x, &c)| acc.add(c.scale(x)));
                res += hy.sub(theta.mul(y[i])).norm_sqr();
            }
            assert!(
                res.sqrt() <= 1e-8 * theta.abs().max(1.0),
                "{theta:?}: {res:e}"
            );
        }
    }

    #[test]
    fn hessenberg_eigenvalues_match_nalgebra() {
        // Pseudo-random real Hessenberg matrices, with complex pairs and a near-imaginary pair.
        for (m, seed) in [(1usize, 1u64), (2, 2), (5, 3), (17, 4), (40, 5)] {
            let mut next = crate::test_util::uniform(seed);
            let h: Vec<Vec<f64>> = (0..m)
                .map(|i| {
                    (0..m)
                        .map(|j| if i > j + 1 { 0.0 } else { next() })
                        .collect()
                })
                .collect();
            let mut got = hessenberg_eigenvalues(&h);
            let d = nalgebra::DMatrix::from_fn(m, m, |i, j| h[i][j]);
            let mut want: Vec<(f64, f64)> = d
                .complex_eigenvalues()
                .iter()
                .map(|c| (c.re, c.im))
                .collect();
            let key = |a: &(f64, f64)| (a.0 * 1e6).round() * 1e7 + a.1;
            got.sort_by(|a, b| key(a).total_cmp(&key(b)));
            want.sort_by(|a, b| key(a).total_cmp(&key(b)));
            assert_eq!(got.len(), m);
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g.0 - w.0).abs() + (g.1 - w.1).abs() < 1e-9,
                    "m {m}: {g:?} vs {w:?}"
                );
            }
        }
    }

    #[test]
    fn log_lam_slope_matches_a_central_difference() {
        let m = Model::new(&Params::default());
        for phi in [1e-3f64, 0.1, 0.25, 0.5, 0.69, 0.6999] {
            let h = 1e-7 * phi.min(m.phi_m - phi);
            let d = (m.stress_coefficient(phi + h).ln() - m.stress_coefficient(phi - h).ln())
                / (2.0 * h);
            let got = log_lam_slope(&m, phi);
            assert!(
                (got / (phi * d) - 1.0).abs() < 1e-5,
                "{phi}: {got} vs {}",
                phi * d
            );
        }
    }
}
