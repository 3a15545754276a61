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
//! (B) is 4-30x conservative in the bed (doc, section 4). The forward-Euler step rule
//! ([`StepBound`], doc, eq. (K)) therefore also estimates the exact limit
//! `L = min over eigenvalues of -2 Re(lambda)/|lambda|^2` of the assembled Jacobian by 40
//! Arnoldi steps on analytic J-vector products ([`Linearisation`], one tridiagonal solve each),
//! refreshed every 100 steps, and takes dt = cfl / max(min(R, 1/(0.6 L_K)), max|v|/dz): within
//! 2x of L and below it at every state checked (doc, section 5).

use super::grid::Grid;
use crate::physics::Model;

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

/// The Jacobian J = d(rate)/d(phi) of the reduced ODE (upwind transport) at one state, applied
/// without forming it (docs/explicit-stability.md, section 5): `J u = -(1/dz) D [v u_up +
/// phi_up dv]`, `dv = -A^{-1} (dR/dphi) u` with A = dR/dv the tridiagonal velocity matrix. The
/// velocity rows are the analytic ones of the DAE ([`super::jacobian`], the band IDA uses), so
/// one product is one tridiagonal solve, O(N), no allocation.
#[derive(Clone, Debug)]
pub struct Linearisation {
    n: usize,
    inv_dz: f64,
    /// Per face i (1..N-1): A's diagonal, its couplings to v_(i+1) and v_(i-1), and dR_i/dphi
    /// of the cell above (i) and below (i - 1).
    diag: Vec<f64>,
    upper: Vec<f64>,
    lower: Vec<f64>,
    d_above: Vec<f64>,
    d_below: Vec<f64>,
    /// The face velocities and the upwind phi of each face.
    v: Vec<f64>,
    phi_up: Vec<f64>,
    up: Vec<usize>,
    /// Thomas workspace and dv (N+1, walls 0).
    ratio: Vec<f64>,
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
            v: f.clone(),
            phi_up: f.clone(),
            up: vec![0; cells + 1],
            ratio: f.clone(),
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
        self.v.copy_from_slice(v);
        for i in 1..n {
            let k = super::volume_balance::upwind_cell(v, i);
            self.up[i] = k;
            self.phi_up[i] = phi[k];
        }
    }

    /// `out = J u` [1/t_s] (`u`, `out`: N cells).
    #[allow(clippy::needless_range_loop)] // faces and cells indexed side by side
    pub fn apply(&mut self, u: &[f64], out: &mut [f64]) {
        let n = self.n;
        // Forward sweep of A dv = -(dR/dphi) u over faces 1..N-1 (strictly diagonally dominant).
        let dv = &mut self.dv;
        dv[0] = 0.0;
        dv[n] = 0.0;
        for i in 1..n {
            let b = -(self.d_above[i] * u[i] + self.d_below[i] * u[i - 1]);
            let (l, prev_r, prev_d) = if i > 1 {
                (self.lower[i], self.ratio[i - 1], dv[i - 1])
            } else {
                (0.0, 0.0, 0.0)
            };
            let denom = self.diag[i] - l * prev_r;
            self.ratio[i] = self.upper[i] / denom;
            dv[i] = (b - l * prev_d) / denom;
        }
        for i in (1..n.saturating_sub(1)).rev() {
            dv[i] -= self.ratio[i] * dv[i + 1];
        }
        let mut below = 0.0;
        for k in 0..n {
            let above = if k + 1 < n {
                let i = k + 1;
                self.v[i] * u[self.up[i]] + self.phi_up[i] * dv[i]
            } else {
                0.0
            };
            out[k] = -(above - below) * self.inv_dz;
            below = above;
        }
    }
}

/// Arnoldi steps of the Krylov estimate (docs/explicit-stability.md, section 5).
pub const KRYLOV_DIM: usize = 40;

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
}

impl KrylovWork {
    /// Workspace for `cells` cells.
    pub fn new(cells: usize) -> Self {
        let m = KRYLOV_DIM;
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
        }
    }
}

/// Forward Euler's step limit `min over lambda of -2 Re(lambda)/|lambda|^2` over the Ritz values
/// of `KRYLOV_DIM` Arnoldi steps on J restricted to the occupied cells (empty cells stay
/// empty), from a fixed pseudo-random start [t_s]; and the limiting Ritz value (re, im).
/// Ritz values with Re >= 0 (growth of the ODE itself) are not counted. No allocation.
pub fn krylov_limit(
    lin: &mut Linearisation,
    phi: &[f64],
    work: &mut KrylovWork,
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
    } = work;
    occ.clear();
    occ.extend((0..n).filter(|&k| phi[k] >= super::volume_balance::PHI_CARRIED));
    let m_occ = occ.len();
    let dim = KRYLOV_DIM.min(m_occ);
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
    let mut k_dim = dim;
    for j in 0..dim {
        for (&k, &x) in occ.iter().zip(&basis[j][..m_occ]) {
            full[k] = x;
        }
        lin.apply(full, out);
        let w = &mut w[..m_occ];
        for (x, &k) in w.iter_mut().zip(occ.iter()) {
            *x = out[k];
        }
        // Modified Gram-Schmidt, twice (the basis stays orthogonal to rounding).
        for _ in 0..2 {
            for (i, q) in basis[..=j].iter().enumerate() {
                let q = &q[..m_occ];
                let hij: f64 = q.iter().zip(w.iter()).map(|(a, b)| a * b).sum();
                h[i][j] += hij;
                w.iter_mut().zip(q).for_each(|(x, &qi)| *x -= hij * qi);
            }
        }
        let nw = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        h[j + 1][j] = nw;
        // (A NaN norm stops the iteration too.)
        let grows = nw > 1e-13 * h[j][j].abs().max(1e-300);
        if !grows || j + 1 == dim {
            k_dim = j + 1;
            break;
        }
        basis[j + 1][..m_occ]
            .iter_mut()
            .zip(w.iter())
            .for_each(|(q, &x)| *q = x / nw);
    }
    for (row_a, row_h) in a.iter_mut().zip(h.iter()).take(k_dim) {
        for (x, &y) in row_a.iter_mut().zip(row_h.iter()).take(k_dim) {
            *x = Cx(y, 0.0);
        }
    }
    hessenberg_into(&mut a[..k_dim], k_dim, rot, eig);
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
    fn abs(self) -> f64 {
        self.0.hypot(self.1)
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
            let r = x.abs().hypot(y.abs());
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
/// Steps between Krylov refreshes (sooner when the cheap rate moves by more than
/// `REFRESH_DRIFT` relatively).
pub const REFRESH_STEPS: u32 = 100;
/// Relative change of the cheap rate [`max_rate`] that forces a Krylov refresh. (0.1 refreshed
/// about every second step from 1e3 t_s on, the cheap rate's maximum jumping between cells:
/// 4x the cost of a step; a drift of 50 % of the limit within a refresh leaves the step at
/// 0.6 x 1.5 = 0.9 of it.)
pub const REFRESH_DRIFT: f64 = 0.5;

/// The stability rate of the step rule (docs/explicit-stability.md, eq. (K)): the cheap
/// frozen-coefficient rate R of [`max_rate`] every step, and, where it binds (R > max|v|/dz),
/// the Krylov rate 1/(S L_K) refreshed every [`REFRESH_STEPS`] steps, or sooner when R drifts:
/// the step is `cfl / max(min(R, 1/(S L_K)), max|v|/dz)`.
#[derive(Clone, Debug)]
pub struct StepBound {
    lin: Linearisation,
    work: KrylovWork,
    /// 1/(S L_K) of the last refresh [1/t_s] (0 before the first).
    krylov_rate: f64,
    /// The cheap rate at that refresh [1/t_s].
    cheap_then: f64,
    since: u32,
    /// Refreshes so far.
    pub refreshes: u64,
}

impl StepBound {
    /// Workspace for `cells` cells.
    pub fn new(cells: usize) -> Self {
        Self {
            lin: Linearisation::new(cells),
            work: KrylovWork::new(cells),
            krylov_rate: 0.0,
            cheap_then: 0.0,
            since: 0,
            refreshes: 0,
        }
    }

    /// The rate [1/t_s] of the state `phi` with face velocities `v`, whose largest carrying
    /// speed is `speed` [v_s]: the step at `cfl` is `cfl / max(rate, speed/dz)`.
    pub fn rate(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &[f64], speed: f64) -> f64 {
        let cheap = max_rate(model, grid, phi, v, false).0;
        if cheap <= speed / grid.dz {
            // Transport binds: the cheap rate already lies below it.
            self.since = self.since.saturating_add(1);
            return cheap;
        }
        // (NaN before the first refresh: cheap_then = 0.)
        let steady = (cheap / self.cheap_then - 1.0).abs() <= REFRESH_DRIFT;
        if self.krylov_rate == 0.0 || self.since >= REFRESH_STEPS || !steady {
            self.refresh(model, grid, phi, v, cheap);
        }
        self.since = self.since.saturating_add(1);
        cheap.min(self.krylov_rate)
    }

    /// Recomputes the Krylov rate at `phi`.
    fn refresh(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &[f64], cheap: f64) {
        self.lin.assemble(model, grid, phi, v);
        let (limit, _) = krylov_limit(&mut self.lin, phi, &mut self.work);
        self.krylov_rate = if limit.is_finite() && limit > 0.0 {
            1.0 / (KRYLOV_SAFETY * limit)
        } else {
            cheap
        };
        self.cheap_then = cheap;
        self.since = 0;
        self.refreshes += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Params;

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
