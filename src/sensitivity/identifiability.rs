//! The identifiability summary of a sensitivity run: the singular values and right singular
//! vectors of the scaled sensitivity matrix S_ij = p_j dh/dp_j (t_i) over the output times.
//!
//! A small singular value sigma_k (relative to the largest) names the parameter combination
//! sum_j V_jk dp_j/p_j (relative changes) that the interface h(t) can hardly see: changing the
//! parameters along it moves h by only sigma_k per unit relative change over all times.

use super::SensitivityRun;
use serde::Serialize;

/// Singular values (descending) and right singular vectors of a scaled sensitivity matrix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Identifiability {
    /// Parameter names, in the order of the vectors' components.
    pub parameters: Vec<&'static str>,
    /// Singular values, largest first [H per unit relative change].
    pub singular_values: Vec<f64>,
    /// Right singular vectors, one per singular value (unit length, in relative changes
    /// dp_j / p_j).
    pub vectors: Vec<Vec<f64>>,
}

impl Identifiability {
    /// The summary of `run`'s scaled sensitivities p dh/dp over its output times.
    pub fn of(run: &SensitivityRun) -> Self {
        let rows: Vec<Vec<f64>> = run
            .outputs
            .iter()
            .map(|o| o.dh.iter().zip(&run.values).map(|(d, p)| p * d).collect())
            .collect();
        let (singular_values, vectors) = svd_values_vectors(&rows, run.parameters.len());
        Self {
            parameters: run.parameters.iter().map(|p| p.name()).collect(),
            singular_values,
            vectors,
        }
    }
}

/// Singular values (descending) and right singular vectors of the m x n matrix `rows`, by
/// one-sided Jacobi rotations of its columns (accurate for small singular values, unlike the
/// eigenvalues of A^T A).
pub fn svd_values_vectors(rows: &[Vec<f64>], n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut a: Vec<Vec<f64>> = (0..n)
        .map(|j| rows.iter().map(|r| r[j]).collect())
        .collect();
    let mut v: Vec<Vec<f64>> = (0..n)
        .map(|j| (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
                let (alpha, beta, gamma) =
                    (dot(&a[p], &a[p]), dot(&a[q], &a[q]), dot(&a[p], &a[q]));
                if gamma.abs() <= 1e-15 * (alpha * beta).sqrt() || gamma == 0.0 {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate(&mut a, p, q, c, s);
                rotate(&mut v, p, q, c, s);
            }
        }
        if !rotated {
            break;
        }
    }
    let norms: Vec<f64> = a
        .iter()
        .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    (
        order.iter().map(|&j| norms[j]).collect(),
        order.iter().map(|&j| v[j].clone()).collect(),
    )
}

/// Columns p < q of `cols` become (c x - s y, s x + c y).
fn rotate(cols: &mut [Vec<f64>], p: usize, q: usize, c: f64, s: f64) {
    let (left, right) = cols.split_at_mut(q);
    for (x, y) in left[p].iter_mut().zip(right[0].iter_mut()) {
        let (a, b) = (*x, *y);
        *x = c * a - s * b;
        *y = s * a + c * b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn singular_values_of_a_known_matrix() {
        // Columns: x, 2x + 1e-6 y, y with x, y orthonormal-ish over 4 rows.
        let rows = vec![
            vec![1.0, 2.0, 0.0],
            vec![0.0, 1e-6, 1.0],
            vec![1.0, 2.0, 0.0],
            vec![0.0, 1e-6, 1.0],
        ];
        let (s, v) = svd_values_vectors(&rows, 3);
        assert!(s[0] > s[1] && s[1] > s[2]);
        assert!(s[2] < 1e-6, "{s:?}");
        // The null-ish direction is (2, -1, 0)/sqrt(5) up to the 1e-6 coupling.
        let w = &v[2];
        let e = [2.0 / 5f64.sqrt(), -1.0 / 5f64.sqrt(), 0.0];
        let cos = (w[0] * e[0] + w[1] * e[1] + w[2] * e[2]).abs();
        assert!((cos - 1.0).abs() < 1e-9, "{w:?}");
        // Orthonormal vectors.
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| v[i][k] * v[j][k]).sum();
                assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        // A v_k = sigma_k u_k: |A v_k| = sigma_k.
        for k in 0..3 {
            let av: f64 = rows
                .iter()
                .map(|r| (0..3).map(|j| r[j] * v[k][j]).sum::<f64>().powi(2))
                .sum::<f64>()
                .sqrt();
            assert!((av - s[k]).abs() < 1e-12 * s[0], "{av} vs {}", s[k]);
        }
    }
}
