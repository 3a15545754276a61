"""Python peer of gelcollapse's semi-discrete model (natural units: H, v_s, t_s = H / v_s).

Mirrors, operation for operation where numpy allows it,
- src/physics/closures.rs        (Model: B, A(phi), L(phi) = Lam/phi),
- src/discretisation/velocity.rs (VelocitySolver::solve: tridiagonal system on interior faces),
- src/discretisation/volume_balance.rs (upwind fluxes, d(phi)/dt),
- src/discretisation/column.rs   (max carrying speed, delay indicator),
- src/observables/interface.rs   (interface height h).

The tridiagonal solve is LAPACK's dgtsv (what scipy.linalg.solve_banded calls for l = u = 1),
called directly to skip solve_banded's argument checks and copies. It eliminates in the same
order as the Rust Thomas sweep but with partial pivoting, so results agree with Rust to round-off
(~1e-15 in v on test states), not bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

# Smallest positive normal double (Rust's f64::MIN_POSITIVE).
MIN_POSITIVE = np.finfo(np.float64).tiny
# Cell values below this count as empty in the velocity coefficients. The Rust sweep forms
# w = 2 A(phi_f) / (phi_{i-1} + phi_i), which overflows to inf (and inf * 0 = NaN) once the sum is
# subnormal; the explicit scheme flushes subnormals so it never sees one, but the trial states of
# an implicit solver do. Their couplings are ~1e-300 against a diagonal >= 1, so this changes no
# digit of v.
EMPTY = 1e-300


def bond_factor(u: float) -> float:
    """U (1 - e^-U), accurate for weak bonds (closures.rs `bond_factor`)."""
    return -u * math.expm1(-u)


@dataclass(frozen=True)
class Params:
    """Physical inputs in SI with MODEL.md's defaults (src/physics/params.rs)."""

    phi0: float = 0.25
    u: float = 30.0
    phi_m: float = 0.7
    z_max: float = 12.0
    k0: float = 3.0 * math.sqrt(2.0)
    height: float = 5e-2
    l_r: float = 1.3e-4
    cells: int = 1000


class Model:
    """The natural-unit model on a uniform staggered grid of N cells (dz = 1/N)."""

    def __init__(self, p: Params = Params()):
        l = p.l_r / p.height
        self.phi0 = p.phi0
        self.phi_m = p.phi_m
        self.k0 = p.k0
        self.k2 = p.k0 * p.k0
        # B = 9 z_max U (1 - e^-U) (l_R/H)^2 [H^2]
        self.stress_prefactor = 9.0 * p.z_max * bond_factor(p.u) * l * l
        self.n = int(p.cells)
        self.dz = 1.0 / self.n
        self.inv_dz = 1.0 / self.dz
        self.inv_dz2 = 1.0 / (self.dz * self.dz)
        self._gtsv = lapack.get_lapack_funcs("gtsv", dtype=np.float64)

    # ---- closures (closures.rs) ------------------------------------------------------------
    def s(self, phi):
        return 1.0 - phi / self.phi_m

    def darcy_numerator(self, phi):
        """A(phi) = (1 - phi)(1 - phi/phi_m)^3 / k0^2 (Rust: powi(3) = s*s*s)."""
        s = 1.0 - phi / self.phi_m
        return (1.0 - phi) * (s * s * s) / self.k2

    def lam_over_phi(self, phi):
        """L(phi) = Lam/phi = phi * B / ([sqrt(phi) + s^1.5/10]^2 s), zero at phi = 0."""
        s = 1.0 - phi / self.phi_m
        w = np.sqrt(phi) + 0.1 * s * np.sqrt(s)
        return phi * (self.stress_prefactor / (w * w * s))

    # ---- velocity problem (velocity.rs) ----------------------------------------------------
    def tridiagonal(self, phi):
        """Sub-, main-, super-diagonal and rhs of the system on interior faces 1..N-1.

        Negative trial values count as 0 in the coefficients (as the Rust solver does), and so
        do values below EMPTY (see there).
        """
        p = np.where(phi > EMPTY, phi, 0.0)
        lam = self.lam_over_phi(p)
        below, above = p[:-1], p[1:]
        total = below + above
        a_f = self.darcy_numerator(0.5 * total)
        # w = 2 A(phi_f) / (phi_{i-1} + phi_i), zero where both cells are empty.
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(total > 0.0, 2.0 * a_f / total, 0.0)
        upper = w * above * lam[1:]
        lower = w * below * lam[:-1]
        sub = -lower * self.inv_dz2  # coefficient of v_{i-1} in row i
        sup = -upper * self.inv_dz2  # coefficient of v_{i+1} in row i
        diag = 1.0 + (upper + lower) * self.inv_dz2
        rhs = -self.k2 * a_f
        return sub, diag, sup, rhs

    def velocity(self, phi):
        """Face velocities v (length N+1, zero on both walls) [v_s] for cell values phi."""
        sub, diag, sup, rhs = self.tridiagonal(phi)
        # Row i couples faces i-1, i, i+1: LAPACK's dl is the sub-diagonal of rows 2.., du the
        # super-diagonal of rows ..N-2; the wall entries (sub[0], sup[-1]) multiply v = 0.
        _, _, _, x, info = self._gtsv(
            sub[1:], diag, sup[:-1], rhs,
            overwrite_dl=1, overwrite_d=1, overwrite_du=1, overwrite_b=1,
        )
        if info != 0:
            raise FloatingPointError(f"dgtsv failed, info = {info}")
        v = np.zeros(self.n + 1)
        v[1:-1] = x
        return v

    # ---- volume balance (volume_balance.rs) ------------------------------------------------
    def rate_from_velocity(self, phi, v):
        """d(phi)/dt = -(J_{k+1} - J_k)/dz with upwind J_i = v_i phi_up, J = 0 on the walls."""
        vi = v[1:-1]
        flux = np.zeros(self.n + 1)
        flux[1:-1] = vi * np.where(vi < 0.0, phi[1:], phi[:-1])
        return -(flux[1:] - flux[:-1]) * self.inv_dz

    def rate(self, phi):
        """The reduced ODE's right-hand side f(phi) [1/t_s]."""
        return self.rate_from_velocity(phi, self.velocity(phi))

    def rate_many(self, phis):
        """f for m states at once, phis of shape (N, m) -> (N, m) (scipy's `vectorized=True`).

        The m tridiagonal systems are laid end to end as one block-diagonal system of m (N - 1)
        rows (the wall couplings are zero, so the blocks do not interact) and solved by a single
        dgtsv call, which turns m small LAPACK calls into one.
        """
        phis = np.asarray(phis, dtype=np.float64)
        if phis.ndim == 1:
            return self.rate(phis)
        m = phis.shape[1]
        sub, diag, sup, rhs = self.tridiagonal(np.ascontiguousarray(phis.T).T)
        subT = np.ascontiguousarray(sub.T)  # (m, N-1): block b, row i
        supT = np.ascontiguousarray(sup.T)
        subT[:, 0] = 0.0  # multiplies the bottom-wall velocity (0): decouples the blocks
        supT[:, -1] = 0.0  # multiplies the top-wall velocity (0)
        _, _, _, x, info = self._gtsv(
            subT.ravel()[1:], np.ascontiguousarray(diag.T).ravel(), supT.ravel()[:-1],
            np.ascontiguousarray(rhs.T).ravel(),
            overwrite_dl=1, overwrite_d=1, overwrite_du=1, overwrite_b=1,
        )
        if info != 0:
            raise FloatingPointError(f"dgtsv failed, info = {info}")
        vi = x.reshape(m, self.n - 1).T  # (N-1, m) interior faces
        flux = np.zeros((self.n + 1, m))
        flux[1:-1] = vi * np.where(vi < 0.0, phis[1:], phis[:-1])
        return -(flux[1:] - flux[:-1]) * self.inv_dz

    def max_carrying_speed(self, phi, v):
        """Largest |v| over interior faces whose upwind cell holds colloids (column.rs)."""
        vi = v[1:-1]
        up = np.where(vi < 0.0, phi[1:], phi[:-1])
        carrying = np.abs(vi)[up > 0.0]
        return float(carrying.max()) if carrying.size else 0.0

    def delay_indicator(self, phi) -> float:
        """phi_top - phi0/2: positive before T_d."""
        return float(phi[-1]) - 0.5 * self.phi0

    def initial_state(self):
        return np.full(self.n, self.phi0)

    def interface_height(self, phi) -> float:
        return interface_height(phi, self.phi0)


def interface_height(phi, phi0: float) -> float:
    """h [H]: 1 while the top cell is above phi0/2; else linear interpolation between the cell
    centres bracketing the highest crossing of phi0/2; 0 if no cell exceeds phi0/2
    (src/observables/interface.rs)."""
    phi = np.asarray(phi)
    n = phi.size
    dz = 1.0 / n
    level = 0.5 * phi0
    if phi[-1] > level:
        return 1.0
    above = np.flatnonzero(phi[:-1] > level)
    if above.size == 0:
        return 0.0
    k = int(above[-1])
    lo, hi = float(phi[k]), float(phi[k + 1])
    return (k + 0.5) * dz + dz * (lo - level) / (lo - hi)


def parse_times(text: str) -> list[float]:
    """"T1,T2,..." or "START:STOP:COUNT" (inclusive), as the Rust CLI accepts."""
    if ":" in text:
        a, b, c = text.split(":")
        start, stop, count = float(a), float(b), int(c)
        count = max(count, 2)
        return [start + (stop - start) * i / (count - 1) for i in range(count)]
    return [float(x) for x in text.split(",") if x.strip()]


def output_plan(times, t_end: float) -> list[float]:
    """Sorted, distinct times in [0, t_end], ending at t_end (src/integrators/plan.rs)."""
    kept = sorted({t for t in times if 0.0 <= t <= t_end} | {t_end})
    return kept


def write_th(path: str, rows) -> None:
    with open(path, "w") as f:
        f.write("t,h\n")
        for t, h in rows:
            f.write(f"{t:.17g},{h:.17g}\n")


def report_th(out, rows, t_d, located: str) -> None:
    """Writes the (t, h) rows to the CSV file `out` (if given), prints them and T_d (if found),
    saying how T_d was `located`."""
    if out:
        write_th(out, rows)
    for t, h in rows:
        print(f"t = {t:.6g}  h = {h:.12f}")
    if t_d is not None:
        print(f"T_d = {t_d:.12g} t_s (first time the top cell's phi falls to phi0/2, {located})")
