//! A band LU with partial pivoting for fixed small half-bandwidths, on SUNDIALS' band storage.
//!
//! Why: in a profile of IDA on the column (N = 1000, rtol 1e-8) SUNDIALS' generic band
//! factorisation and back-solve (`SUNDlsMat_bandGBTRF`/`GBTRS`) took 36% of the run, the
//! back-solve alone 28%: its loops run over run-time bandwidths and every update goes through
//! memory. The interleaved DAE Jacobian has mu = ml = 2 (a pentadiagonal matrix, block
//! tridiagonal in 2x2 blocks of (phi_k, v_k+1)); with the bandwidths fixed at compile time the
//! active rows live in registers and the back-solve keeps its last four unknowns in registers.
//!
//! The arithmetic is SUNDIALS' own, operation for operation (LINPACK `dgbfa`/`dgbsl` order, the
//! same pivot choice: the first largest magnitude in the column; negated multipliers
//! `-1/a_kk * a_ik`; back-solve contributions added farthest-first, then one division by the
//! pivot), so the factors and solutions are bit-for-bit those of `SUNLinSol_Band`: IDA takes
//! exactly the same steps (checked: 3395 steps to t = 8 at rtol 1e-8, 9141 to t = 1e4 at rtol
//! 1e-6, every counter equal; with IDA's Jacobian at every step, 3811 steps to t = 8 at rtol
//! 1e-8, every counter and h(t) equal). For SUNDIALS' band solvers (CVODE, IDA's band path)
//! bit-compatibility is kept: multiplying by stored reciprocals there changed the step sequence
//! by round-off, which on the long compaction run (before the packing guard) was enough to end
//! it at t = 6481 with repeated phi >= phi_m trial states where SUNDIALS' own factors get
//! through. Solvers of our own take [`BandLu::solve_by_reciprocals`] (rows pre-divided by their
//! pivots). The forward pass keeps its recurrence in a register when the factorisation
//! exchanged no rows (bit for bit the same): in IDA's eliminated solve (N = 1000, to t = 8 t_s)
//! the forward pass went from 19% of the run to 5.7%.
//!
//! `ML` is the lower half-bandwidth and `W = 1 + mu + ml` the width of an upper-factor row
//! (the diagonal and the mu + ml stored upper diagonals that pivoting can fill).

/// The LU factors of one n x n band matrix with lower half-bandwidth `ML` and factor-row width
/// `W = 1 + mu + ml`.
#[derive(Clone, Debug)]
pub struct BandLu<const ML: usize, const W: usize> {
    n: usize,
    mu: usize,
    /// Row of the pivot relative to k (0..=ML) at elimination step k.
    pivots: Vec<u8>,
    /// Whether the last factorisation exchanged any rows.
    exchanged: bool,
    /// Negated multipliers -l_{k+i,k}, i = 1..=ML.
    lower: Vec<[f64; ML]>,
    /// Upper factor row k: u_{k,k} .. u_{k,k+W-1}.
    upper: Vec<[f64; W]>,
    /// Upper factor rows divided by their pivots, [1/u_kk, u_k,k+1/u_kk, ..], where
    /// [`Self::keep_reciprocal_pivots`] asked for them.
    scaled_upper: Vec<[f64; W]>,
}

impl<const ML: usize, const W: usize> BandLu<ML, W> {
    /// Workspace for order `n`.
    pub fn new(n: usize) -> Self {
        assert!(W > ML && ML <= u8::MAX as usize);
        Self {
            n,
            mu: W - 1 - ML,
            pivots: vec![0; n],
            exchanged: false,
            lower: vec![[0.0; ML]; n],
            upper: vec![[0.0; W]; n],
            scaled_upper: Vec::new(),
        }
    }

    /// Stores the rows of U divided by their pivots (and the pivots' reciprocals) of the last
    /// [`Self::factor`] for [`Self::solve_by_reciprocals`].
    pub fn keep_reciprocal_pivots(&mut self) {
        self.scaled_upper.clear();
        self.scaled_upper.extend(self.upper.iter().map(|row| {
            let r = 1.0 / row[0];
            let mut scaled = row.map(|u| u * r);
            scaled[0] = r;
            scaled
        }));
    }

    /// [`Self::solve`] with U's rows divided by their pivots beforehand
    /// ([`Self::keep_reciprocal_pivots`], after the factorisation): the back substitution's
    /// critical path is one multiplication and one addition per row instead of two
    /// multiplications, an addition and a division; the result loses its bit-compatibility
    /// with SUNDIALS' band LU (a few ulps). For solvers of our own, whose results SUNDIALS'
    /// never had to match.
    pub fn solve_by_reciprocals(&self, b: &mut [f64]) {
        assert_eq!(self.scaled_upper.len(), self.n, "no reciprocal pivots kept");
        self.solve_with(
            b,
            &self.scaled_upper,
            |k, b| b * self.scaled_upper[k][0],
            |_, acc| acc,
        );
    }

    /// L y = P b in place. Without row exchanges (the usual case of a diagonally dominant
    /// Newton matrix) each step's multiplier b_k is carried to the next in a register instead
    /// of through memory (a store and its reload on the recurrence): the same operations in
    /// the same order, so the same bits.
    fn forward(&self, b: &mut [f64]) {
        let n = self.n;
        if self.exchanged {
            for k in 0..n - 1 {
                let p = self.pivots[k] as usize;
                if p != 0 {
                    b.swap(k, k + p);
                }
                let m = b[k];
                let rows = ML.min(n - 1 - k);
                let l = &self.lower[k];
                for i in 1..=rows {
                    b[k + i] += m * l[i - 1];
                }
            }
            return;
        }
        // The multiplier of the next step stays in a register; the farther rows' updates are
        // read one or more steps later, off the recurrence.
        let mut m = b[0];
        for k in 0..n - 1 {
            let rows = ML.min(n - 1 - k);
            let l = &self.lower[k];
            for i in 2..=rows {
                b[k + i] += m * l[i - 1];
            }
            b[k] = m;
            m = b[k + 1] + m * l[0];
        }
        b[n - 1] = m;
    }

    /// Order of the matrix.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Upper half-bandwidth mu of the matrices this factors.
    pub fn upper_bandwidth(&self) -> usize {
        self.mu
    }

    /// Factors the matrix held in SUNDIALS band storage: element (i, j) with -mu <= i - j <= ml
    /// at `data[j * ldim + smu + i - j]` (`smu` >= mu the stored upper bandwidth). `data` is only
    /// read. Returns `Err(k + 1)` if the pivot of column k is zero (as SUNDIALS' band LU does).
    pub fn factor(&mut self, data: &[f64], smu: usize, ldim: usize) -> Result<(), usize> {
        let n = self.n;
        let mu = self.mu;
        assert!(smu >= mu && ldim > smu + ML && data.len() >= n * ldim);
        // Element (r, c) of the original matrix, zero outside the band and the matrix.
        let a = |r: usize, c: usize| -> f64 {
            if r < n && c < n && c + ML >= r && r + mu >= c {
                data[c * ldim + smu + r - c]
            } else {
                0.0
            }
        };
        self.exchanged = false;
        // Window of the ML + 1 active rows k..=k+ML over columns k..k+W.
        let mut w = [[0.0f64; W]; 8];
        assert!(ML < 8, "band LU window holds at most 8 rows");
        for (i, row) in w.iter_mut().enumerate().take(ML + 1) {
            for (c, x) in row.iter_mut().enumerate() {
                *x = a(i, c);
            }
        }
        for k in 0..n {
            let rows = ML.min(n - 1 - k); // sub-diagonal rows present
            let mut p = 0;
            let mut max = w[0][0].abs();
            for (i, row) in w.iter().enumerate().take(rows + 1).skip(1) {
                if row[0].abs() > max {
                    max = row[0].abs();
                    p = i;
                }
            }
            self.pivots[k] = p as u8;
            self.exchanged |= p != 0;
            if w[p][0] == 0.0 {
                return Err(k + 1);
            }
            if p != 0 {
                w.swap(0, p);
            }
            let mult = -1.0 / w[0][0];
            let mut l = [0.0; ML];
            for i in 1..=rows {
                l[i - 1] = w[i][0] * mult;
            }
            let pivot_row = w[0];
            for (row, &li) in w[1..=rows].iter_mut().zip(&l) {
                for (x, &u) in row[1..].iter_mut().zip(&pivot_row[1..]) {
                    *x += u * li;
                }
            }
            self.lower[k] = l;
            self.upper[k] = w[0];
            // Shift the window down one row and one column, bringing in row k + 1 + ML.
            for i in 1..=ML {
                let (head, tail) = w.split_at_mut(i);
                let dst = &mut head[i - 1];
                let src = &tail[0];
                dst[..W - 1].copy_from_slice(&src[1..]);
                dst[W - 1] = 0.0;
            }
            let r = k + 1 + ML;
            for (c, x) in w[ML].iter_mut().enumerate() {
                *x = a(r, k + 1 + c);
            }
        }
        Ok(())
    }

    /// Solves A x = b in place (`b` becomes x) with the factors of the last [`Self::factor`].
    pub fn solve(&self, b: &mut [f64]) {
        self.solve_with(b, &self.upper, |_, b| b, |k, acc| acc / self.upper[k][0]);
    }

    /// L y = P b, then U x = y row by row from the bottom with the factor rows `rows` (U's or
    /// their scaled copies): the row sum starts at `start(k, y_k)`, takes the contributions
    /// farthest first (SUNDIALS' order), and x_k = `finish(k, sum)`; the last W - 1 unknowns
    /// ride along in `x` (x[j - 1] = x_{k+j}), zero beyond the matrix.
    #[inline(always)]
    fn solve_with(
        &self,
        b: &mut [f64],
        rows: &[[f64; W]],
        start: impl Fn(usize, f64) -> f64,
        finish: impl Fn(usize, f64) -> f64,
    ) {
        let n = self.n;
        assert_eq!(b.len(), n);
        if n == 0 {
            return;
        }
        self.forward(b);
        let mut x = [0.0f64; W];
        for k in (0..n).rev() {
            let u = &rows[k];
            let mut acc = start(k, b[k]);
            for j in (1..W).rev() {
                acc += -x[j - 1] * u[j];
            }
            let xk = finish(k, acc);
            b[k] = xk;
            for j in (1..W - 1).rev() {
                x[j] = x[j - 1];
            }
            x[0] = xk;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pseudo-random n x n band matrix (mu, ml) in SUNDIALS storage with smu = mu + ml, and
    /// its dense copy; `diagonal` is added to the diagonal (0.05: weak, pivoting is exercised).
    fn band_with(
        n: usize,
        mu: usize,
        ml: usize,
        seed: u64,
        diagonal: f64,
    ) -> (Vec<f64>, usize, usize, Vec<f64>) {
        let smu = mu + ml;
        let ldim = smu + ml + 1;
        let mut data = vec![0.0; n * ldim];
        let mut dense = vec![0.0; n * n];
        let mut rnd = crate::test_util::uniform(seed);
        for j in 0..n {
            for i in j.saturating_sub(mu)..(j + ml + 1).min(n) {
                let x = rnd() + if i == j { diagonal } else { 0.0 };
                data[j * ldim + smu + i - j] = x;
                dense[i * n + j] = x;
            }
        }
        (data, smu, ldim, dense)
    }

    fn band(n: usize, mu: usize, ml: usize, seed: u64) -> (Vec<f64>, usize, usize, Vec<f64>) {
        band_with(n, mu, ml, seed, 0.05)
    }

    fn check<const ML: usize, const W: usize>(n: usize, mu: usize, seed: u64) {
        check_with::<ML, W>(n, mu, seed, 0.05);
        // Diagonally dominant: no row exchanges, the forward pass in registers.
        check_with::<ML, W>(n, mu, seed, 2.0 * (W as f64));
    }

    fn check_with<const ML: usize, const W: usize>(n: usize, mu: usize, seed: u64, diagonal: f64) {
        let (data, smu, ldim, dense) = band_with(n, mu, ML, seed, diagonal);
        let mut lu = BandLu::<ML, W>::new(n);
        assert_eq!(lu.upper_bandwidth(), mu);
        lu.factor(&data, smu, ldim).expect("nonsingular");
        lu.keep_reciprocal_pivots();
        if diagonal > W as f64 {
            assert!(!lu.exchanged, "a dominant diagonal needs no exchanges");
        }
        let x_true: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.37).sin()).collect();
        let times = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| (0..n).map(|j| dense[i * n + j] * x[j]).sum())
                .collect()
        };
        let b = times(&x_true);
        let mut x = b.clone();
        lu.solve(&mut x);
        let mut by_reciprocals = b.clone();
        lu.solve_by_reciprocals(&mut by_reciprocals);
        for x in [&x, &by_reciprocals] {
            // Backward error: random band matrices with a weak diagonal can be ill-conditioned
            // (a bidiagonal one exponentially), so the residual is the test.
            let ax = times(x);
            let res = ax
                .iter()
                .zip(&b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                res <= 1e-12 * (1.0 + xmax),
                "n = {n}, mu = {mu}, ml = {ML}, diagonal {diagonal}: residual {res}, |x| {xmax}"
            );
        }
        // The forward pass in registers is the one through memory, bit for bit.
        if !lu.exchanged && n > 0 {
            let (mut in_registers, mut in_memory) = (b.clone(), b.clone());
            lu.forward(&mut in_registers);
            lu.exchanged = true;
            lu.forward(&mut in_memory);
            lu.exchanged = false;
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&in_registers), bits(&in_memory), "n = {n}, ml = {ML}");
        }
    }

    #[test]
    fn solves_band_systems_that_need_pivoting() {
        for seed in 1..6 {
            for n in [1, 2, 3, 5, 17, 200] {
                check::<2, 5>(n, 2, seed);
                check::<1, 3>(n, 1, seed);
                check::<1, 2>(n, 0, seed);
                check::<3, 5>(n, 1, seed);
                check::<6, 13>(n, 6, seed);
            }
        }
    }

    #[test]
    fn reports_a_zero_pivot() {
        let n = 4;
        let (mut data, smu, ldim, _) = band(n, 2, 2, 3);
        // Column 1 entirely zero: singular.
        for i in 0..n {
            if i + 2 >= 1 && i <= 1 + 2 {
                data[ldim + smu + i - 1] = 0.0;
            }
        }
        let mut lu = BandLu::<2, 5>::new(n);
        assert_eq!(lu.factor(&data, smu, ldim), Err(2));
    }
}
