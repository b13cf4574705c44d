//! The working set of the active-set method: the constraints held with equality, as an
//! orthonormal basis of their rows (Gram–Schmidt, twice; a joint held at a bound is its
//! unit row, kept implicitly) and the triangular factor that maps it back to them. No
//! SVD: a row is added only when it is independent of the rows already in, so the
//! factor stays invertible.

use nalgebra::{DMatrix, DVector};

/// A row whose part outside the working set's span is below this fraction of its norm
/// counts as dependent (and is not added).
pub(crate) const DEPENDENT: f64 = 1e-10;

/// A Gram–Schmidt pass that leaves more than this fraction of the residual's norm
/// needs no second pass (1/√2, the DGKS criterion).
const REORTHOGONALISE: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A constraint of the active-set problem: a fixed equality row or a bound row, by
/// index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(crate) enum Constraint {
    /// Row of `equality`.
    Equality(usize),
    /// Row of `bounds`.
    Bound(usize),
}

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

/// The bound rows a [`WorkingSet`] holds: a bit per row below 128, a search above.
pub(crate) struct HeldBounds<'a> {
    bits: u128,
    working: &'a WorkingSet,
}

impl HeldBounds<'_> {
    /// Whether bound row `r` is held.
    pub fn contains(&self, r: usize) -> bool {
        if r < 128 {
            (self.bits >> r) & 1 == 1
        } else {
            self.working.holds(Constraint::Bound(r))
        }
    }
}

/// Held constraints C_W z = d_W as C_W = L B with B's rows orthonormal and L lower
/// triangular with a positive diagonal. Storage is allocated once, for `dim` rows.
///
/// Members that hold a single variable (a unit row e_j: a joint at its bound) come
/// first, whatever the order they were held in. Their basis rows are e_j, implied by
/// `unit_var` and not stored, so Gram–Schmidt against them, projections, least-norm
/// points and multipliers take O(1) per unit instead of a pass over the row, and every
/// other basis row is exactly zero at their variables: holding a joint is a bit of
/// bookkeeping, not a factorisation.
#[derive(Debug, Clone)]
pub(crate) struct WorkingSet {
    dim: usize,
    members: Vec<Member>,
    /// The first `units` members hold a variable each.
    units: usize,
    /// The variable of unit member i (for i < `units`).
    unit_var: Vec<usize>,
    /// Column i is the orthonormal row b_i (the first k columns are in use; a unit's
    /// column is never written or read: its row is e_j, from `unit_var`).
    basis: DMatrix<f64>,
    /// L (k×k in use), row after row (row i from i·dim): row i holds the coefficients
    /// of constraint i on b_0..b_i (a unit's row, (0, …, 0, 1), is implied and not
    /// stored).
    factor: Vec<f64>,
    /// Column i is member i's row as given, for the members that are not units (to
    /// hold them again behind a new unit).
    rows: DMatrix<f64>,
    /// Scratch: the members moved out while a unit is put before them.
    moved: Vec<Member>,
}

impl WorkingSet {
    /// An empty working set over `dim` variables.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            members: Vec::with_capacity(dim),
            units: 0,
            unit_var: vec![0; dim],
            basis: DMatrix::zeros(dim, dim),
            factor: vec![0.0; dim * dim],
            rows: DMatrix::zeros(dim, dim),
            moved: Vec::with_capacity(dim),
        }
    }

    /// Empties the set for `dim` variables, keeping its storage when `dim` is
    /// unchanged (`add_from` writes every entry it later reads).
    pub fn reset(&mut self, dim: usize) {
        if dim == self.dim {
            self.members.clear();
            self.units = 0;
        } else {
            *self = Self::new(dim);
        }
    }

    /// The held constraints: those holding one variable first, each group in the
    /// order it was held.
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

    /// The variable basis row i is the unit row of, if it is one.
    pub fn unit_of(&self, i: usize) -> Option<usize> {
        (i < self.units).then(|| self.unit_var[i])
    }

    /// The bound rows held, for loops that test every bound row ([`Self::holds`]
    /// searches the members each time).
    pub fn held_bounds(&self) -> HeldBounds<'_> {
        let mut bits = 0u128;
        for m in &self.members {
            if let Constraint::Bound(r) = m.id {
                if r < 128 {
                    bits |= 1 << r;
                }
            }
        }
        HeldBounds {
            bits,
            working: self,
        }
    }

    /// Adds `member`, whose row is `row` (`dim` entries), if the row is independent of
    /// those held; returns whether it was added.
    pub fn add_from(&mut self, member: Member, row: &[f64]) -> bool {
        let k = self.k();
        if k == self.dim {
            return false;
        }
        self.rows.column_mut(k).copy_from_slice(row);
        self.add_stored(member)
    }

    /// Adds `member`, whose row is the unit row e_j (it holds variable j), if it is
    /// independent of those held; returns whether it was added. It goes after the
    /// other units: the members after them are held again behind it.
    pub fn add_unit(&mut self, member: Member, j: usize) -> bool {
        let k = self.k();
        if k == self.dim || self.unit_var[..self.units].contains(&j) {
            return false;
        }
        if self.units == k {
            self.push_unit(member, j);
            return true;
        }
        // Move the other members out, their rows one column up, put the unit in, and
        // hold them again. If one of them no longer fits (e_j lies in their span, up
        // to round-off), undo: holding them again without the unit gives back the
        // same set, bit for bit.
        let units = self.units;
        self.moved.clear();
        self.moved.extend(self.members.drain(units..));
        let dim = self.dim;
        (self.rows.as_mut_slice()).copy_within(units * dim..k * dim, (units + 1) * dim);
        self.push_unit(member, j);
        if self.hold_moved() {
            return true;
        }
        self.members.truncate(units);
        self.units = units;
        (self.rows.as_mut_slice()).copy_within((units + 1) * dim..(k + 1) * dim, units * dim);
        self.hold_moved(); // the same rows in the same order: they fit again
        false
    }

    /// Holds the `moved` members again after the held ones, their rows stored in the
    /// columns that follow; whether all of them fitted (the first that does not ends
    /// it).
    fn hold_moved(&mut self) -> bool {
        (0..self.moved.len()).all(|t| self.add_stored(self.moved[t]))
    }

    /// Appends unit member `member` (variable j) when every held member is a unit.
    fn push_unit(&mut self, member: Member, j: usize) {
        let k = self.k();
        self.unit_var[k] = j;
        self.units += 1;
        self.members.push(member);
    }

    /// Adds `member`, whose row is stored in column k of `rows`, after the held ones.
    fn add_stored(&mut self, member: Member) -> bool {
        let (k, dim, units) = (self.k(), self.dim, self.units);
        if k == dim {
            return false;
        }
        // The new basis column is built in place in column k (unused until pushed).
        let (done, rest) = self.basis.as_mut_slice().split_at_mut(k * dim);
        let residual = &mut rest[..dim];
        residual.copy_from_slice(self.rows.column(k).as_slice());
        let row_norm = residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        if row_norm.is_nan() || row_norm <= 0.0 {
            return false;
        }
        let factor = &mut self.factor[k * dim..(k + 1) * dim];
        factor[..k].fill(0.0);
        // A unit basis row e_j takes the row's entry j out, exactly; the other basis
        // rows are zero there, so a second pass finds nothing more along the units.
        for (i, &j) in self.unit_var[..units].iter().enumerate() {
            factor[i] = residual[j];
            residual[j] = 0.0;
        }
        // Classical Gram–Schmidt against the other rows, repeated once when the first
        // pass cancelled much of the row (the Kahan–Parlett / DGKS criterion): "twice
        // is enough" for orthogonality to round-off even when the row is nearly
        // dependent, and a row that kept most of its norm is already orthogonal to
        // round-off after one pass.
        let mut rest_norm = if units > 0 {
            residual.iter().map(|x| x * x).sum::<f64>().sqrt()
        } else {
            row_norm
        };
        for _pass in 0..2 {
            let before = rest_norm;
            for i in units..k {
                let b = &done[i * dim..(i + 1) * dim];
                let c: f64 = b.iter().zip(residual.iter()).map(|(x, y)| x * y).sum();
                factor[i] += c;
                for (r, x) in residual.iter_mut().zip(b) {
                    *r -= c * x;
                }
            }
            rest_norm = residual.iter().map(|x| x * x).sum::<f64>().sqrt();
            if k == units || rest_norm >= REORTHOGONALISE * before {
                break;
            }
        }
        if rest_norm.is_nan() || rest_norm <= DEPENDENT * row_norm {
            return false;
        }
        factor[k] = rest_norm;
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
        self.units = self.units.min(index);
    }

    /// The point of least norm satisfying every held constraint: Bᵀ L⁻¹ d_W.
    #[cfg(test)]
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
        // A unit's row of L is (0, …, 0, 1): it holds its variable at its value.
        for (i, &j) in self.unit_var[..self.units].iter().enumerate() {
            v.push(self.members[i].value);
            z[j] = v[i];
        }
        for i in self.units..k {
            let row = &self.factor[i * self.dim..(i + 1) * self.dim];
            let head: f64 = row[..i].iter().zip(v.iter()).map(|(l, x)| l * x).sum();
            v.push((self.members[i].value - head) / row[i]);
            z.axpy(v[i], &self.basis.column(i), 1.0);
        }
    }

    /// M (I − BᵀB) into `out` (the shape of `m`): the rows of `m` restricted to the
    /// directions every held constraint leaves free. `coefficients` is scratch (the
    /// rows' coefficients on one basis row, from M itself: a classical projection).
    #[cfg(test)]
    pub fn project_rows_into(
        &self,
        m: &DMatrix<f64>,
        out: &mut DMatrix<f64>,
        coefficients: &mut Vec<f64>,
    ) {
        out.copy_from(m);
        for i in 0..self.k() {
            match self.unit_of(i) {
                Some(j) => out.column_mut(j).fill(0.0),
                None => subtract_projection(m, self.basis_row(i), out.as_mut_slice(), coefficients),
            }
        }
    }

    /// Basis row i (orthonormal).
    fn basis_row(&self, i: usize) -> &[f64] {
        &self.basis.as_slice()[i * self.dim..(i + 1) * self.dim]
    }

    /// u ← (I − BᵀB) u.
    pub fn project_in_place(&self, u: &mut DVector<f64>) {
        let dim = self.dim;
        let u = u.as_mut_slice();
        for &j in &self.unit_var[..self.units] {
            u[j] = 0.0;
        }
        for b in self.basis.as_slice()[self.units * dim..self.k() * dim].chunks_exact(dim) {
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
            let rhs = match self.unit_of(i) {
                Some(j) => -g[j],
                None => -self.basis.column(i).dot(g),
            };
            // Only the other rows have coefficients on a unit (a unit's row of L is
            // (0, …, 0, 1)).
            let first = (i + 1).max(self.units);
            let tail: f64 = (first..k)
                .map(|j| self.factor[j * self.dim + i] * lambda[j])
                .sum();
            lambda[i] = match self.unit_of(i) {
                Some(_) => rhs - tail,
                None => (rhs - tail) / self.factor[i * self.dim + i],
            };
        }
    }
}

/// `data` (M's shape, column-major) ← `data` − (M b) bᵀ: one basis row's part taken out
/// of the rows, with their coefficients on `b` from M itself. `coefficients` is scratch.
fn subtract_projection(m: &DMatrix<f64>, b: &[f64], data: &mut [f64], coefficients: &mut Vec<f64>) {
    let rows = m.nrows();
    if rows == 0 {
        return;
    }
    // Column-major: column j of M is source[j·rows .. (j+1)·rows].
    coefficients.clear();
    coefficients.resize(rows, 0.0);
    // A basis row is exactly zero at every variable held at a bound: those columns
    // add nothing and lose nothing.
    for (column, &bj) in m.as_slice().chunks_exact(rows).zip(b) {
        if bj != 0.0 {
            for (c, &x) in coefficients.iter_mut().zip(column) {
                *c += x * bj;
            }
        }
    }
    for (column, &bj) in data.chunks_exact_mut(rows).zip(b) {
        if bj != 0.0 {
            for (x, &c) in column.iter_mut().zip(coefficients.iter()) {
                *x -= c * bj;
            }
        }
    }
}

/// M (I − BᵀB) for the working sets of one solve: M with the columns of the held
/// variables zeroed (one snapshot for the units, whose order does not matter), then
/// one snapshot per other held row, in order. After a hold only the new row's part is
/// taken out, after a release the result for the rows before it is reused (a unit
/// released or added redoes the units' snapshot and the rows after it). Each result is
/// the one of `project_rows_into` bit for bit (the same updates in the same order).
/// Valid for one M: [`Self::clear`] before a solve.
#[derive(Debug, Clone, Default)]
pub(crate) struct ProjectionCache {
    /// Whether the first snapshot (the units') is computed.
    has_units: bool,
    /// The variables the units' snapshot zeroed, in order.
    unit_vars: Vec<usize>,
    /// The other held constraints the following snapshots were computed for, in order.
    ids: Vec<Constraint>,
    /// The units' snapshot, then snapshot j (after the j + 1 first other rows), M's
    /// shape, back to back.
    snapshots: Vec<f64>,
    coefficients: Vec<f64>,
}

impl ProjectionCache {
    /// Forgets every snapshot (M changed).
    pub fn clear(&mut self) {
        self.has_units = false;
        self.unit_vars.clear();
        self.ids.clear();
        self.snapshots.clear();
    }

    /// M (I − BᵀB) for `working`'s basis B into `out` (the shape of `m`).
    pub fn project(&mut self, working: &WorkingSet, m: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        let (size, rows) = (m.len(), m.nrows());
        let units = working.units;
        let held_vars = &working.unit_var[..units];
        if !self.has_units || self.unit_vars != held_vars {
            self.snapshots.clear();
            self.snapshots.extend_from_slice(m.as_slice());
            for &j in held_vars {
                // Column j of M, column-major.
                self.snapshots[j * rows..(j + 1) * rows].fill(0.0);
            }
            self.unit_vars.clear();
            self.unit_vars.extend_from_slice(held_vars);
            self.ids.clear();
            self.has_units = true;
        }
        // The other basis rows depend only on the units and the rows held before them:
        // the prefix held in the same order has the same basis.
        let others = &working.members()[units..];
        let reused = (self.ids.iter().zip(others))
            .take_while(|(id, member)| **id == member.id)
            .count();
        self.ids.truncate(reused);
        self.snapshots.truncate((1 + reused) * size);
        for (i, member) in others.iter().enumerate().skip(reused) {
            let from = self.snapshots.len();
            self.snapshots.extend_from_within(from - size..from);
            let b = working.basis_row(units + i);
            subtract_projection(m, b, &mut self.snapshots[from..], &mut self.coefficients);
            self.ids.push(member.id);
        }
        let last = self.snapshots.len() - size;
        out.as_mut_slice().copy_from_slice(&self.snapshots[last..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bound(r: usize, value: f64) -> Member {
        Member {
            id: Constraint::Bound(r),
            side: Side::Upper,
            value,
        }
    }

    /// Everything a caller reads off a working set: members, least-norm point,
    /// projection of a vector and of a matrix's rows, multipliers.
    type Readings = (Vec<Member>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

    fn readings(w: &WorkingSet) -> Readings {
        let dim = w.dim;
        let mut u = DVector::from_fn(dim, |i, _| 0.3 + 0.17 * i as f64);
        w.project_in_place(&mut u);
        let m = DMatrix::from_fn(2, dim, |r, c| ((r * 5 + c * 3) % 7) as f64 - 2.5);
        let mut projected = DMatrix::zeros(2, dim);
        w.project_rows_into(&m, &mut projected, &mut Vec::new());
        let mut cached = DMatrix::zeros(2, dim);
        ProjectionCache::default().project(w, &m, &mut cached);
        assert_eq!(
            projected, cached,
            "the cache projects as project_rows_into does"
        );
        let g = DVector::from_fn(dim, |i, _| 1.0 - 0.4 * i as f64);
        let mut lambda = Vec::new();
        w.multipliers_into(&g, &mut lambda);
        let z = w.least_norm_point();
        (
            w.members().to_vec(),
            z.as_slice().to_vec(),
            u.as_slice().to_vec(),
            projected.as_slice().to_vec(),
            lambda,
        )
    }

    fn unit_row(dim: usize, j: usize) -> Vec<f64> {
        (0..dim).map(|i| f64::from(u8::from(i == j))).collect()
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-13)
    }

    /// A joint held as a unit row goes before the other rows, whenever it is held, and
    /// the set reads the same as one that holds its unit row as an ordinary row:
    /// least-norm point, projections and multipliers (matched member by member).
    #[test]
    fn units_go_first_and_read_as_ordinary_rows() {
        let dim = 4;
        let general = [[1.0, 2.0, 0.5, -1.0], [0.0, 1.0, 1.0, 3.0]];
        let mut w = WorkingSet::new(dim);
        assert!(w.add_from(bound(10, 1.0), &general[0]));
        assert!(w.add_unit(bound(2, 0.25), 2), "behind a general row");
        assert!(w.add_from(bound(11, -0.5), &general[1]));
        assert!(w.add_unit(bound(0, -0.75), 0), "behind two");
        let ids: Vec<_> = w.members().iter().map(|m| m.id).collect();
        assert_eq!(
            ids,
            [2, 0, 10, 11].map(Constraint::Bound).to_vec(),
            "units first, each group in the order held"
        );
        assert_eq!(
            (w.unit_of(0), w.unit_of(1), w.unit_of(2)),
            (Some(2), Some(0), None)
        );
        let mut plain = WorkingSet::new(dim);
        assert!(plain.add_from(bound(2, 0.25), &unit_row(dim, 2)));
        assert!(plain.add_from(bound(0, -0.75), &unit_row(dim, 0)));
        assert!(plain.add_from(bound(10, 1.0), &general[0]));
        assert!(plain.add_from(bound(11, -0.5), &general[1]));
        let (members, z, u, projected, lambda) = readings(&w);
        let (plain_members, plain_z, plain_u, plain_projected, plain_lambda) = readings(&plain);
        assert_eq!(members, plain_members);
        assert!(close(&z, &plain_z), "{z:?} vs {plain_z:?}");
        assert!(close(&u, &plain_u), "{u:?} vs {plain_u:?}");
        assert!(close(&projected, &plain_projected));
        assert!(
            close(&lambda, &plain_lambda),
            "{lambda:?} vs {plain_lambda:?}"
        );
        // The point holds every member.
        assert_eq!((z[2], z[0]), (0.25, -0.75));
        for (row, value) in general.iter().zip([1.0, -0.5]) {
            let y: f64 = row.iter().zip(&z).map(|(a, b)| a * b).sum();
            assert!((y - value).abs() < 1e-13);
        }
    }

    /// A unit in the span of the held rows, or already held, is refused, and the set is
    /// left as it was, bit for bit; releasing a unit hands back what followed it.
    #[test]
    fn a_dependent_unit_is_refused_and_a_released_one_returns_the_rest() {
        let mut w = WorkingSet::new(4);
        assert!(w.add_unit(bound(1, 0.5), 1));
        assert!(w.add_from(bound(7, 2.0), &[1.0, 1.0, 0.0, 0.0]));
        assert!(w.add_from(bound(8, 1.0), &[0.0, 0.0, 1.0, 1.0]));
        let before = readings(&w);
        assert!(!w.add_unit(bound(0, 0.0), 0), "e_0 = row 7 − e_1");
        assert!(!w.add_unit(bound(1, 0.0), 1), "joint 1 is held");
        let after = readings(&w);
        assert_eq!(before.0, after.0);
        for (a, b) in [
            (&before.1, &after.1),
            (&before.2, &after.2),
            (&before.4, &after.4),
        ] {
            assert_eq!(
                a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
        let dim = 3;
        let mut w = WorkingSet::new(dim);
        assert!(w.add_unit(bound(0, 1.0), 0));
        assert!(w.add_unit(bound(2, 2.0), 2));
        assert!(w.add_from(bound(9, 3.0), &[0.0, 1.0, 1.0]));
        let mut tail = Vec::new();
        w.release(0, &mut tail);
        assert!(w.members().is_empty());
        assert_eq!(tail, vec![bound(2, 2.0), bound(9, 3.0)]);
        assert_eq!(w.unit_of(0), None, "no unit is left");
        assert!(w.add_unit(tail[0], 2) && w.add_from(tail[1], &[0.0, 1.0, 1.0]));
        assert_eq!(w.least_norm_point().as_slice(), &[0.0, 1.0, 2.0]);
    }

    /// A row is dependent when its part outside the held rows is at most DEPENDENT of
    /// its own norm, whatever that norm.
    #[test]
    fn dependence_is_relative_to_the_rows_norm() {
        let mut w = WorkingSet::new(2);
        assert!(w.add_from(bound(0, 0.0), &[1.0, 0.0]));
        assert!(!w.add_from(bound(1, 0.0), &[100.0, 0.5e-8]));
        assert!(w.add_from(bound(1, 0.0), &[1.0, 2e-10]));
        assert!(!w.add_from(bound(2, 0.0), &[0.3, 0.7]), "full");
        let mut w = WorkingSet::new(2);
        assert!(!w.add_from(bound(0, 0.0), &[0.0, 0.0]), "zero row");
        assert!(!w.add_from(bound(0, 0.0), &[f64::NAN, 1.0]), "NaN row");
        assert!(w.members().is_empty());
    }

    /// Releasing keeps the members before the released one and hands back those
    /// after it; holding them again gives the set rebuilt from scratch, bit for bit.
    #[test]
    fn release_keeps_the_head_and_returns_the_tail() {
        let rows = [[1.0, 2.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 3.0]];
        let mut w = WorkingSet::new(3);
        for (r, row) in rows.iter().enumerate() {
            assert!(w.add_from(bound(r, r as f64 + 1.0), row));
        }
        let mut tail = Vec::new();
        w.release(1, &mut tail);
        assert_eq!(w.members(), &[bound(0, 1.0)]);
        assert_eq!(tail, vec![bound(2, 3.0)]);
        for &m in &tail {
            let Constraint::Bound(r) = m.id else {
                unreachable!()
            };
            assert!(w.add_from(m, &rows[r]));
        }
        let mut fresh = WorkingSet::new(3);
        for r in [0, 2] {
            assert!(fresh.add_from(bound(r, r as f64 + 1.0), &rows[r]));
        }
        assert_eq!(
            w.least_norm_point().as_slice(),
            fresh.least_norm_point().as_slice()
        );
    }

    /// The least-norm point satisfies the held rows and is orthogonal to the free
    /// directions; projections remove the held directions; multipliers solve
    /// g + C_Wᵀ λ = 0.
    #[test]
    fn least_norm_point_projections_and_multipliers() {
        let mut w = WorkingSet::new(3);
        assert!(w.add_from(bound(0, 2.0), &[1.0, 1.0, 0.0]));
        assert!(w.add_from(bound(1, 1.0), &[0.0, 1.0, 1.0]));
        let z = w.least_norm_point();
        assert!((z[0] + z[1] - 2.0).abs() < 1e-15 && (z[1] + z[2] - 1.0).abs() < 1e-15);
        // The free direction is (1, −1, 1): z has no part along it.
        assert!((z[0] - z[1] + z[2]).abs() < 1e-15);
        let mut u = DVector::from_column_slice(&[1.0, 0.0, 0.0]);
        w.project_in_place(&mut u);
        for (x, e) in u.iter().zip([1.0, -1.0, 1.0]) {
            assert!((x - e / 3.0).abs() < 1e-15, "{u}");
        }
        let m = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 2.0, 0.0]);
        let mut out = DMatrix::zeros(2, 3);
        w.project_rows_into(&m, &mut out, &mut Vec::new());
        for (r, scale) in [(0, 1.0 / 3.0), (1, -2.0 / 3.0)] {
            for (j, e) in [1.0, -1.0, 1.0].into_iter().enumerate() {
                assert!((out[(r, j)] - scale * e).abs() < 1e-15, "{out}");
            }
        }
        // g = −(λ₀ (1,1,0) + λ₁ (0,1,1)) with λ = (3, −2).
        let g = DVector::from_column_slice(&[-3.0, -1.0, 2.0]);
        let mut lambda = Vec::new();
        w.multipliers_into(&g, &mut lambda);
        assert!((lambda[0] - 3.0).abs() < 1e-14 && (lambda[1] + 2.0).abs() < 1e-14);
    }
}
