//! The working set of the active-set method: the constraints held with equality, as an
//! orthonormal basis of their rows (Gram–Schmidt, twice) and the triangular factor that
//! maps it back to them. No SVD: a row is added only when it is independent of the
//! rows already in, so the factor stays invertible.

use nalgebra::{DMatrix, DVector};

use super::active_set::Constraint;

/// A row whose part outside the working set's span is below this fraction of its norm
/// counts as dependent (and is not added).
pub(crate) const DEPENDENT: f64 = 1e-10;

/// Which side of a constraint is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(crate) enum Side {
    /// An equality (fixed equality row, or a bound row whose two sides coincide): its
    /// multiplier may take either sign and it is never released.
    Fixed,
    /// Held at its lower bound: its multiplier must be ≤ 0.
    Lower,
    /// Held at its upper bound: its multiplier must be ≥ 0.
    Upper,
}

/// One held constraint and the value it is held at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Member {
    /// The constraint.
    pub id: Constraint,
    /// The side held.
    pub side: Side,
    /// Its right-hand side (the bound's value).
    pub value: f64,
}

/// Held constraints C_W z = d_W as C_W = L B with B's rows orthonormal and L lower
/// triangular with a positive diagonal. Storage is allocated once, for `dim` rows.
#[derive(Debug, Clone)]
pub(crate) struct WorkingSet {
    dim: usize,
    members: Vec<Member>,
    /// Column i is the orthonormal row b_i (the first k columns are in use).
    basis: DMatrix<f64>,
    /// L (k×k in use): row i holds the coefficients of constraint i on b_0..b_i.
    factor: DMatrix<f64>,
}

impl WorkingSet {
    /// An empty working set over `dim` variables.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            members: Vec::with_capacity(dim),
            basis: DMatrix::zeros(dim, dim),
            factor: DMatrix::zeros(dim, dim),
        }
    }

    /// The held constraints, in the order they were added.
    pub fn members(&self) -> &[Member] {
        &self.members
    }

    /// Whether `id` is held.
    pub fn holds(&self, id: Constraint) -> bool {
        self.members.iter().any(|m| m.id == id)
    }

    fn k(&self) -> usize {
        self.members.len()
    }

    /// Adds `member`, whose row's `dim` entries `row` yields, if the row is independent
    /// of those held; returns whether it was added.
    pub fn add_from(&mut self, member: Member, row: impl Iterator<Item = f64>) -> bool {
        let (k, dim) = (self.k(), self.dim);
        if k == dim {
            return false;
        }
        // The new basis column is built in place in column k (unused until pushed).
        let (done, rest) = self.basis.as_mut_slice().split_at_mut(k * dim);
        let residual = &mut rest[..dim];
        for (r, v) in residual.iter_mut().zip(row) {
            *r = v;
        }
        let row_norm = residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        if row_norm.is_nan() || row_norm <= 0.0 {
            return false;
        }
        for i in 0..k {
            self.factor[(k, i)] = 0.0;
        }
        // Classical Gram–Schmidt, repeated once: "twice is enough" for orthogonality to
        // round-off even when the row is nearly dependent.
        for _ in 0..2 {
            for i in 0..k {
                let b = &done[i * dim..(i + 1) * dim];
                let c: f64 = b.iter().zip(residual.iter()).map(|(x, y)| x * y).sum();
                self.factor[(k, i)] += c;
                for (r, x) in residual.iter_mut().zip(b) {
                    *r -= c * x;
                }
            }
        }
        let rest_norm = residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        if rest_norm.is_nan() || rest_norm <= DEPENDENT * row_norm {
            return false;
        }
        self.factor[(k, k)] = rest_norm;
        for r in residual.iter_mut() {
            *r /= rest_norm;
        }
        self.members.push(member);
        true
    }

    /// Releases the member at `index`: the members before it keep their basis rows
    /// (Gram–Schmidt is sequential, so theirs do not depend on it); those after it are
    /// removed too and moved, in order, into `tail` for the caller to hold again (they
    /// stay independent). The result is the same set, bit for bit, as rebuilding it
    /// from the kept members in order, at the cost of the tail only.
    pub fn release(&mut self, index: usize, tail: &mut Vec<Member>) {
        tail.clear();
        tail.extend(self.members.drain(index + 1..));
        self.members.truncate(index);
    }

    /// The point of least norm satisfying every held constraint: Bᵀ L⁻¹ d_W.
    pub fn least_norm_point(&self) -> DVector<f64> {
        let mut z = DVector::zeros(self.dim);
        self.least_norm_point_into(&mut z, &mut Vec::with_capacity(self.k()));
        z
    }

    /// [`Self::least_norm_point`] into `z` (length `dim`); `v` is scratch.
    pub fn least_norm_point_into(&self, z: &mut DVector<f64>, v: &mut Vec<f64>) {
        let k = self.k();
        z.fill(0.0);
        v.clear();
        for i in 0..k {
            let head: f64 = (0..i).map(|j| self.factor[(i, j)] * v[j]).sum();
            v.push((self.members[i].value - head) / self.factor[(i, i)]);
            z.axpy(v[i], &self.basis.column(i), 1.0);
        }
    }

    /// M (I − BᵀB) into `out` (the shape of `m`): the rows of `m` restricted to the
    /// directions every held constraint leaves free.
    pub fn project_rows_into(&self, m: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        out.copy_from(m);
        let (k, dim) = (self.k(), self.dim);
        let rows = m.nrows();
        let basis = &self.basis.as_slice()[..k * dim];
        let data = out.as_mut_slice();
        for r in 0..rows {
            for b in basis.chunks_exact(dim) {
                // Coefficient of row r of M on b (from M itself: classical projection).
                let c: f64 = (0..dim).map(|j| m[(r, j)] * b[j]).sum();
                for (j, x) in b.iter().enumerate() {
                    data[j * rows + r] -= c * x;
                }
            }
        }
    }

    /// u ← (I − BᵀB) u.
    pub fn project_in_place(&self, u: &mut DVector<f64>) {
        let dim = self.dim;
        for b in self.basis.as_slice()[..self.k() * dim].chunks_exact(dim) {
            let c: f64 = b.iter().zip(u.iter()).map(|(x, y)| x * y).sum();
            for (y, x) in u.iter_mut().zip(b) {
                *y -= c * x;
            }
        }
    }

    /// Multipliers λ of the held constraints for gradient `g` at a point optimal on the
    /// working set, into `lambda`: g + C_Wᵀ λ = 0, i.e. Lᵀ λ = −B g.
    pub fn multipliers_into(&self, g: &DVector<f64>, lambda: &mut Vec<f64>) {
        let k = self.k();
        lambda.clear();
        lambda.resize(k, 0.0);
        for i in (0..k).rev() {
            let rhs = -self.basis.column(i).dot(g);
            let tail: f64 = (i + 1..k).map(|j| self.factor[(j, i)] * lambda[j]).sum();
            lambda[i] = (rhs - tail) / self.factor[(i, i)];
        }
    }
}
