//! A small, accurate SVD for the controller's tiny matrices (one-sided Jacobi).
//!
//! nalgebra 0.35's `SVD` returns wrong singular values on some inputs when singular
//! vectors are requested (nalgebra bug #1172: e.g. the all-ones 3×5 matrix, or a
//! 7×3 rank-2 task matrix met by this crate's tests, reconstructed with 10 % error).
//! The HQP relies on exact least-squares and row-space bases, so it uses this instead.
//! One-sided (Hestenes) Jacobi rotates column pairs of A until they are orthogonal:
//! it is accurate to machine precision (it never forms
//! AᵀA) and fast enough for the ≤ 30-column matrices of a control tick.

use nalgebra::{DMatrix, DVector};

/// The decomposition of A (m×n) as A = U Σ Vᵀ, stored as the rotated side B with
/// orthogonal columns of norms σ_j and the accumulated rotations W:
/// * if m ≥ n: A W = B, so V = W and U_j = B_j / σ_j;
/// * if m < n (wide, as task Jacobians are): Aᵀ W = B, so U = W and V_j = B_j / σ_j.
///
/// Rotating the shorter side keeps the number of column pairs small and avoids chasing
/// the exactly dependent columns a wide matrix must have.
#[derive(Debug, Clone)]
pub struct JacobiSvd {
    b: DMatrix<f64>,
    w: DMatrix<f64>,
    sigma: DVector<f64>,
    wide: bool,
}

impl JacobiSvd {
    /// Decomposes `a` (any shape).
    pub fn new(a: &DMatrix<f64>) -> Self {
        let wide = a.nrows() < a.ncols();
        let mut b = if wide { a.transpose() } else { a.clone() };
        let (m, n) = b.shape();
        let mut w = DMatrix::identity(n, n);
        // Columns below this squared norm are zero for our purpose (round-off dust).
        let dust = (f64::EPSILON * b.norm()).powi(2);
        for _sweep in 0..40 {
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
                    if alpha <= dust
                        || beta <= dust
                        || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt()
                    {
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
                        let (wp, wq) = (w[(i, p)], w[(i, q)]);
                        w[(i, p)] = c * wp - s * wq;
                        w[(i, q)] = s * wp + c * wq;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        let sigma = DVector::from_fn(n, |j, _| b.column(j).norm());
        Self { b, w, sigma, wide }
    }

    /// The singular values (unsorted; min(m, n) of them, zeros included).
    pub fn singular_values(&self) -> &DVector<f64> {
        &self.sigma
    }

    /// The cut for a relative tolerance, `rel_tol · σ_max`.
    pub fn relative_cut(&self, rel_tol: f64) -> f64 {
        rel_tol * self.sigma.max()
    }

    /// Indices of the singular values above `cut`.
    fn significant(&self, cut: f64) -> Vec<usize> {
        (0..self.sigma.len())
            .filter(|&j| self.sigma[j] > cut && self.sigma[j] > 0.0)
            .collect()
    }

    /// The numerical rank at relative tolerance `rel_tol`.
    pub fn rank(&self, rel_tol: f64) -> usize {
        self.significant(self.relative_cut(rel_tol)).len()
    }

    /// The number of singular values above the absolute `cut`.
    pub fn rank_above(&self, cut: f64) -> usize {
        self.significant(cut).len()
    }

    /// Minimum-norm least-squares solution of A x = c, dropping singular values below
    /// `rel_tol · σ_max`: x = Σ_j v_j (u_jᵀ c) / σ_j.
    pub fn solve(&self, c: &DVector<f64>, rel_tol: f64) -> DVector<f64> {
        self.solve_above(c, self.relative_cut(rel_tol))
    }

    /// As [`Self::solve`], dropping singular values below the absolute `cut`: for
    /// matrices whose scale is known (orthonormal rows, projections), where a relative
    /// cut would keep round-off directions of an all-tiny spectrum.
    pub fn solve_above(&self, c: &DVector<f64>, cut: f64) -> DVector<f64> {
        let n_x = if self.wide {
            self.b.nrows()
        } else {
            self.w.nrows()
        };
        let mut x = DVector::zeros(n_x);
        for j in self.significant(cut) {
            let s2 = self.sigma[j] * self.sigma[j];
            if self.wide {
                // v_j = B_j/σ, u_j = W_j: x += B_j (W_jᵀ c) / σ².
                x.axpy(self.w.column(j).dot(c) / s2, &self.b.column(j), 1.0);
            } else {
                // v_j = W_j, u_j = B_j/σ: x += W_j (B_jᵀ c) / σ².
                x.axpy(self.b.column(j).dot(c) / s2, &self.w.column(j), 1.0);
            }
        }
        x
    }

    /// An orthonormal basis of A's row space, one row per singular value above
    /// `rel_tol · σ_max`.
    pub fn row_space(&self, rel_tol: f64) -> DMatrix<f64> {
        self.row_space_above(self.relative_cut(rel_tol))
    }

    /// As [`Self::row_space`] with an absolute cut.
    pub fn row_space_above(&self, cut: f64) -> DMatrix<f64> {
        let keep = self.significant(cut);
        let n_x = if self.wide {
            self.b.nrows()
        } else {
            self.w.nrows()
        };
        DMatrix::from_fn(keep.len(), n_x, |r, c| {
            let j = keep[r];
            if self.wide {
                self.b[(c, j)] / self.sigma[j]
            } else {
                self.w[(c, j)]
            }
        })
    }

    /// U Σ Vᵀ, for checks.
    pub fn recompose(&self) -> DMatrix<f64> {
        let rotated_back = &self.b * self.w.transpose();
        if self.wide {
            rotated_back.transpose()
        } else {
            rotated_back
        }
    }
}

/// A basic least-squares solution of M y ≈ r by Householder QR with column pivoting
/// (M = Q R Πᵀ): the columns are taken largest-remaining-norm first, and the
/// factorisation stops at the first pivot of norm ≤ `cut` (absolute: the caller knows
/// the scale of M, which may be all round-off), which sets the numerical rank k; y has the k pivot components and zeros elsewhere.
/// Cheaper than an SVD and exact on full-rank problems; on rank-deficient ones it is
/// a minimiser (not the minimum-norm one), which is what an active-set step needs.
/// Ties between equal column norms go to the lower index, so the result is a fixed
/// function of the input.
pub fn basic_least_squares(m: &DMatrix<f64>, r: &DVector<f64>, cut: f64) -> LeastSquares {
    let mut y = DVector::zeros(m.ncols());
    let rank =
        basic_least_squares_in_place(&mut m.clone(), &mut r.clone(), cut, &mut y, &mut Vec::new());
    LeastSquares { y, rank }
}

/// [`basic_least_squares`] without allocation (for the active set's inner loop): `m`
/// and `r` are overwritten by the factorisation, the solution goes to `y` (length
/// `m.ncols()`), `perm` is scratch. Returns the rank found.
pub fn basic_least_squares_in_place(
    m: &mut DMatrix<f64>,
    r: &mut DVector<f64>,
    cut: f64,
    y: &mut DVector<f64>,
    perm: &mut Vec<usize>,
) -> usize {
    let (rows, cols) = m.shape();
    let rhs = r.as_mut_slice();
    // Column-major: column j is data[j·rows .. (j+1)·rows].
    let data = m.as_mut_slice();
    perm.clear();
    perm.extend(0..cols);
    // Columns that are exactly zero go to the back, the others keeping their order: a
    // zero column stays zero under the reflections and is never a pivot before a
    // non-zero one (the active set's projected objective has one for every variable
    // held at a bound), so the loops below leave them out.
    let mut live = 0;
    for j in 0..cols {
        if data[j * rows..(j + 1) * rows].iter().any(|&x| x != 0.0) {
            if j != live {
                for i in 0..rows {
                    data.swap(live * rows + i, j * rows + i);
                }
                perm.swap(live, j);
            }
            live += 1;
        }
    }
    let mut rank = 0;
    for k in 0..rows.min(live) {
        let tail_norm2 = |col: &[f64]| col[k..].iter().map(|x| x * x).sum::<f64>();
        let (mut best, mut best_norm2) = (k, -1.0);
        for j in k..live {
            let norm2 = tail_norm2(&data[j * rows..(j + 1) * rows]);
            if norm2 > best_norm2 {
                (best, best_norm2) = (j, norm2);
            }
        }
        let norm = best_norm2.sqrt();
        if norm.is_nan() || norm <= cut || norm <= 0.0 {
            break;
        }
        if best != k {
            for i in 0..rows {
                data.swap(k * rows + i, best * rows + i);
            }
            perm.swap(k, best);
        }
        let (head, rest) = data.split_at_mut((k + 1) * rows);
        let v = &mut head[k * rows + k..(k + 1) * rows];
        // Householder reflector taking column k's tail to alpha·e_k; v overwrites it.
        let alpha = if v[0] > 0.0 { -norm } else { norm };
        v[0] -= alpha;
        let v_norm2: f64 = v.iter().map(|x| x * x).sum();
        if v_norm2 > 0.0 {
            let reflect = |col: &mut [f64]| {
                let dot: f64 = v.iter().zip(col.iter()).map(|(x, y)| x * y).sum();
                let f = 2.0 * dot / v_norm2;
                for (c, x) in col.iter_mut().zip(v.iter()) {
                    *c -= f * x;
                }
            };
            for j in k + 1..live {
                reflect(&mut rest[(j - k - 1) * rows + k..(j - k) * rows]);
            }
            reflect(&mut rhs[k..]);
        }
        v[0] = alpha; // R's diagonal (the rest of v is not read again)
        rank = k + 1;
    }
    // Back substitution on the leading rank×rank block of R, in place in rhs (row k
    // only reads the rows after it, already solved).
    for k in (0..rank).rev() {
        let tail: f64 = (k + 1..rank).map(|j| data[j * rows + k] * rhs[j]).sum();
        rhs[k] = (rhs[k] - tail) / data[k * rows + k];
    }
    y.fill(0.0);
    for k in 0..rank {
        y[perm[k]] = rhs[k];
    }
    rank
}

/// What [`basic_least_squares`] returns.
#[derive(Debug, Clone)]
pub struct LeastSquares {
    /// The solution.
    pub y: DVector<f64>,
    /// The numerical rank of M found.
    pub rank: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded generator of numbers in [−1, 1) (a linear congruential one: the tests
    /// need the same matrices on every run, not good randomness).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    fn reconstruction_error(a: &DMatrix<f64>) -> f64 {
        (JacobiSvd::new(a).recompose() - a).amax()
    }

    /// The inputs on which nalgebra's SVD fails (its bug #1172) decompose exactly here.
    #[test]
    fn reconstructs_known_hard_inputs() {
        let ones = DMatrix::from_element(3, 5, 1.0);
        assert!(reconstruction_error(&ones) < 1e-14);
        assert!(reconstruction_error(&ones.transpose()) < 1e-14);
        let svd = JacobiSvd::new(&ones);
        assert_eq!(svd.rank(1e-9), 1);
        assert!((svd.singular_values().max() - 15f64.sqrt()).abs() < 1e-14);
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 2.0, 2.0, -1.0, -1.0, 2.0, 1.0, -1.0]);
        let s2: f64 = JacobiSvd::new(&m)
            .singular_values()
            .iter()
            .map(|s| s * s)
            .sum();
        assert!((s2 - 21.0).abs() < 1e-12);
    }

    /// Every shape from 1×1 to 8×8, full rank and rank-deficient: U Σ Vᵀ recomposes A,
    /// the row-space basis is orthonormal and spans A's rows, and `solve` is the
    /// minimum-norm least-squares solution.
    #[test]
    fn random_shapes_and_ranks() {
        let mut rand = uniform(1);
        for m in 1..=8 {
            for n in 1..=8 {
                for rank in 1..=m.min(n) {
                    let left = DMatrix::from_fn(m, rank, |_, _| rand());
                    let right = DMatrix::from_fn(rank, n, |_, _| rand());
                    let a = left * right;
                    let svd = JacobiSvd::new(&a);
                    assert!(
                        (svd.recompose() - &a).amax() < 1e-12,
                        "{m}x{n} rank {rank}: recompose"
                    );
                    assert_eq!(svd.rank(1e-9), rank, "{m}x{n} rank {rank}");
                    let basis = svd.row_space(1e-9);
                    assert!(
                        (&basis * basis.transpose() - DMatrix::identity(rank, rank)).amax() < 1e-12
                    );
                    let projected = &a * basis.transpose() * &basis;
                    assert!(
                        (projected - &a).amax() < 1e-12,
                        "{m}x{n} rank {rank}: rows outside the basis"
                    );
                    let c = DVector::from_fn(m, |_, _| rand());
                    let x = svd.solve(&c, 1e-9);
                    assert!(
                        (a.transpose() * (&a * &x - &c)).amax() < 1e-10,
                        "{m}x{n} rank {rank}: gradient"
                    );
                    assert!(
                        (basis.transpose() * (&basis * &x) - &x).amax() < 1e-12,
                        "{m}x{n}: not minimum norm"
                    );
                }
            }
        }
    }

    /// Least squares: the residual is orthogonal to A's range and x is in its row space.
    #[test]
    fn solve_is_the_minimum_norm_least_squares_solution() {
        let a = DMatrix::from_fn(7, 3, |i, j| ((i * 3 + j) as f64).sin());
        let rank2 =
            &a * DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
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

    /// The pivoted-QR least squares minimises the residual on every shape and rank, and
    /// finds the rank.
    #[test]
    fn basic_least_squares_minimises_on_every_shape_and_rank() {
        let mut rand = uniform(7);
        for m in 1..=8 {
            for n in 1..=8 {
                for rank in 0..=m.min(n) {
                    let left = DMatrix::from_fn(m, rank, |_, _| rand());
                    let right = DMatrix::from_fn(rank, n, |_, _| rand());
                    let a = left * right;
                    let c = DVector::from_fn(m, |_, _| rand());
                    let scale = (0..n).map(|j| a.column(j).norm()).fold(0.0, f64::max);
                    let ls = basic_least_squares(&a, &c, 1e-10 * scale);
                    assert_eq!(ls.rank, rank, "{m}x{n} rank {rank}");
                    assert!(
                        (a.transpose() * (&a * &ls.y - &c)).amax() < 1e-10,
                        "{m}x{n} rank {rank}: gradient"
                    );
                    assert!(ls.y.iter().filter(|v| **v != 0.0).count() <= rank);
                }
            }
        }
    }
}
