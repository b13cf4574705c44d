//! A small, accurate SVD for the controller's tiny matrices (one-sided Jacobi).
//!
//! nalgebra 0.35's `SVD` returns wrong singular values on some inputs when singular
//! vectors are requested (nalgebra issue #1172: e.g. the all-ones 3×5 matrix, or a
//! 7×3 rank-2 task matrix met by this crate's tests, reconstructed with 10 % error).
//! The HQP relies on exact least-squares and row-space bases, so it uses this instead.
//! One-sided (Hestenes) Jacobi rotates column pairs of A until they are orthogonal:
//! A V = U Σ with V orthogonal; it is accurate to machine precision (it never forms
//! AᵀA) and fast enough for the ≤ 30-column matrices of a control tick.

use nalgebra::{DMatrix, DVector};

/// A V = B, where the columns of B are mutually orthogonal: B's column norms are the
/// singular values of A and V holds the right singular vectors.
#[derive(Debug, Clone)]
pub struct JacobiSvd {
    /// A·V (m×n), orthogonal columns of norms σ_j.
    b: DMatrix<f64>,
    /// Right singular vectors (n×n, orthogonal).
    v: DMatrix<f64>,
    /// Singular values σ_j = ‖B_j‖ (unsorted, paired with the columns of V).
    sigma: DVector<f64>,
}

impl JacobiSvd {
    /// Decomposes `a` (any shape).
    pub fn new(a: &DMatrix<f64>) -> Self {
        let (m, n) = a.shape();
        let mut b = a.clone();
        let mut v = DMatrix::identity(n, n);
        for _sweep in 0..60 {
            let mut rotated = false;
            for p in 0..n {
                for q in p + 1..n {
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for i in 0..m {
                        let (bp, bq) = (b[(i, p)], b[(i, q)]);
                        alpha += bp * bp;
                        beta += bq * bq;
                        gamma += bp * bq;
                    }
                    if gamma == 0.0 || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for i in 0..m {
                        let (bp, bq) = (b[(i, p)], b[(i, q)]);
                        b[(i, p)] = c * bp - s * bq;
                        b[(i, q)] = s * bp + c * bq;
                    }
                    for i in 0..n {
                        let (vp, vq) = (v[(i, p)], v[(i, q)]);
                        v[(i, p)] = c * vp - s * vq;
                        v[(i, q)] = s * vp + c * vq;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        let sigma = DVector::from_fn(n, |j, _| b.column(j).norm());
        Self { b, v, sigma }
    }

    /// The singular values (unsorted; n of them, zeros included).
    pub fn singular_values(&self) -> &DVector<f64> {
        &self.sigma
    }

    /// Indices of the singular values above `rel_tol · σ_max` (the numerical rank's).
    fn significant(&self, rel_tol: f64) -> Vec<usize> {
        let cut = rel_tol * self.sigma.max();
        (0..self.sigma.len()).filter(|&j| self.sigma[j] > cut && self.sigma[j] > 0.0).collect()
    }

    /// The numerical rank at relative tolerance `rel_tol`.
    pub fn rank(&self, rel_tol: f64) -> usize {
        self.significant(rel_tol).len()
    }

    /// Minimum-norm least-squares solution of A x = c, dropping singular values below
    /// `rel_tol · σ_max`: x = Σ_j V_j (B_jᵀ c) / σ_j².
    pub fn solve(&self, c: &DVector<f64>, rel_tol: f64) -> DVector<f64> {
        let mut x = DVector::zeros(self.v.nrows());
        for j in self.significant(rel_tol) {
            let coeff = self.b.column(j).dot(c) / (self.sigma[j] * self.sigma[j]);
            x.axpy(coeff, &self.v.column(j), 1.0);
        }
        x
    }

    /// An orthonormal basis of A's row space, one row per significant singular value.
    pub fn row_space(&self, rel_tol: f64) -> DMatrix<f64> {
        let keep = self.significant(rel_tol);
        DMatrix::from_fn(keep.len(), self.v.nrows(), |r, c| self.v[(c, keep[r])])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reconstruction_error(a: &DMatrix<f64>) -> f64 {
        let svd = JacobiSvd::new(a);
        (&svd.b * svd.v.transpose() - a).amax()
    }

    /// The inputs on which nalgebra's SVD fails (issue #1172) decompose exactly here.
    #[test]
    fn reconstructs_known_hard_inputs() {
        let ones = DMatrix::from_element(3, 5, 1.0);
        assert!(reconstruction_error(&ones) < 1e-14);
        let svd = JacobiSvd::new(&ones);
        assert_eq!(svd.rank(1e-9), 1);
        assert!((svd.singular_values().max() - 15f64.sqrt()).abs() < 1e-14);
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 2.0, 2.0, -1.0, -1.0, 2.0, 1.0, -1.0]);
        let s2: f64 = JacobiSvd::new(&m).singular_values().iter().map(|s| s * s).sum();
        assert!((s2 - 21.0).abs() < 1e-12);
    }

    /// Least squares: the residual is orthogonal to A's range and x is in its row space.
    #[test]
    fn solve_is_the_minimum_norm_least_squares_solution() {
        let a = DMatrix::from_fn(7, 3, |i, j| ((i * 3 + j) as f64).sin());
        let rank2 = &a * DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        for m in [a, rank2.clone(), rank2.transpose()] {
            let c = DVector::from_fn(m.nrows(), |i, _| (i as f64).cos());
            let svd = JacobiSvd::new(&m);
            let x = svd.solve(&c, 1e-12);
            let grad = m.transpose() * (&m * &x - &c);
            assert!(grad.amax() < 1e-12, "gradient {grad}");
            let basis = svd.row_space(1e-12);
            let projected = basis.transpose() * (&basis * &x);
            assert!((projected - &x).amax() < 1e-12, "x has a null-space part");
        }
    }
}
