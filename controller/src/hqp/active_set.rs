//! Exact primal active-set method for the small dense problems of one HQP level:
//!
//! ```text
//! min ½‖A z − c‖²   s.t.   E z = t   (fixed equalities, possibly redundant)
//!                          lower ≤ G z ≤ upper   (bound rows; ±∞ allowed, lower = upper an equality)
//! ```
//!
//! The objective is only positive semidefinite (a level has fewer task rows than
//! joints): on each working set the step is any minimiser, found by a pivoted QR of
//! A projected on the free directions ([`crate::linalg::basic_least_squares`]); the
//! final minimum-norm level of the cascade picks the command among a level's optima.
//!
//! Each iteration goes to the optimum of the working set (the constraints held with
//! equality, [`WorkingSet`]); a step that would cross a bound row stops there and holds
//! it (it is independent of the held rows by construction, since the step is not
//! parallel to it); at the optimum of the working set, a held bound whose multiplier
//! has the wrong sign is released. Multipliers within a tolerance of zero count as
//! zero (degenerate optima are accepted). Against cycling on zero-length steps the
//! rule switches from "most wrong multiplier" (Dantzig) to "lowest index" (Bland)
//! after a run of zero steps, and a run that still hits the iteration cap is repeated
//! from the cold start with Bland's rule throughout. Each working-set optimum is
//! computed from the working set alone (not from the iterate), so the answer is a
//! fixed function of the data and the final working set.

use nalgebra::{DMatrix, DVector};

use super::row_major::{dot, RowMajor};
use super::working_set::{Constraint, Member, ProjectionCache, Side, WorkingSet};
use crate::linalg::basic_least_squares_in_place;

/// Relative rank cut of the projected objective matrix (of its largest column norm).
const RANK_TOL: f64 = 1e-10;
/// A step enters a bound row's half-space only if it moves into it by more than this
/// fraction of ‖row‖·‖step‖ (smaller motions are round-off along the row).
const BLOCKING_TOL: f64 = 1e-11;
/// Multipliers of the wrong sign smaller than this (relative to the gradient's scale)
/// count as zero.
const MULTIPLIER_TOL: f64 = 1e-9;
/// A warm-start point may violate a bound by this much (relative) and still be used.
const FEASIBILITY_TOL: f64 = 1e-9;

/// The problem data (see the module's documentation). `E z = t` must be consistent.
#[derive(Debug, Clone)]
pub(crate) struct DenseProblem {
    /// Objective matrix A (rows × dim).
    pub a: DMatrix<f64>,
    /// Objective target c.
    pub c: DVector<f64>,
    /// Fixed equality rows E.
    pub equality: RowMajor,
    /// Their targets t.
    pub equality_target: DVector<f64>,
    /// Bound rows G. The first `variable_bounds` of them bound one variable each: row
    /// j is the unit row e_j (a joint of the box), which the working set holds as a
    /// fixed variable.
    pub bounds: RowMajor,
    /// How many of the first bound rows are unit rows (see `bounds`).
    pub variable_bounds: usize,
    /// Lower bounds (may be −∞).
    pub lower: DVector<f64>,
    /// Upper bounds (may be +∞).
    pub upper: DVector<f64>,
    /// Whether the objective is ½‖z‖² (A = I, c = 0): then the least-norm point of a
    /// working set is its optimum, with no factorisation.
    pub least_norm: bool,
}

/// A certified optimum (what [`DenseProblem::solve`] returns, for the tests).
#[cfg(test)]
#[derive(Debug, Clone)]
pub(crate) struct Optimum {
    /// The minimiser.
    pub z: DVector<f64>,
    /// The bound rows held at a bound (their side is Lower or Upper), sorted.
    pub active: Vec<(usize, Side)>,
    /// Iterations used (subproblems solved).
    pub iterations: u32,
    /// Whether the warm start was taken.
    pub warm: bool,
    /// Whether it is the only minimiser (see [`Solved::unique`]).
    pub unique: bool,
}

/// Why the method gave up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveSetFailure {
    /// The iteration cap was hit even with Bland's rule from the cold start.
    IterationLimit,
    /// A non-finite number appeared.
    NonFinite,
}

impl std::fmt::Display for ActiveSetFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActiveSetFailure::IterationLimit => {
                write!(f, "active set hit its iteration cap (with Bland's rule)")
            }
            ActiveSetFailure::NonFinite => write!(f, "active set met a non-finite number"),
        }
    }
}

/// How a held bound is chosen for release.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rule {
    /// The most wrong multiplier (fast).
    Dantzig,
    /// The lowest constraint index with a wrong multiplier (cannot cycle).
    Bland,
}

/// The vectors and matrices of a solve, sized for the problem and kept (in a
/// [`Scratch`]) for the next solve of the same shape: neither the loop nor the next
/// tick allocates (at n = 9 an allocation costs as much as a small factorisation
/// step).
struct Buffers {
    /// The working set's optimum.
    target: DVector<f64>,
    /// target − z.
    step: DVector<f64>,
    /// Gradient of the objective at z.
    gradient: DVector<f64>,
    /// A z − c.
    residual: DVector<f64>,
    /// A projected on the free directions (overwritten by its factorisation).
    projected: DMatrix<f64>,
    /// c − A z_p (overwritten by the factorisation).
    rhs: DVector<f64>,
    /// A minimiser along the free directions.
    u: DVector<f64>,
    /// Scratch: least-norm coefficients, projection coefficients, multipliers.
    coefficients: Vec<f64>,
    /// Column permutation of the pivoted QR.
    permutation: Vec<usize>,
    /// Bound rows a step must not be stopped by again (dependent on the held ones).
    skip: Vec<usize>,
    /// Members to hold again after a release.
    tail: Vec<Member>,
    /// ‖G_r‖ of every bound row (the problem's, computed once per solve).
    row_norms: Vec<f64>,
    /// The largest column norm of A, the scale of the rank cut (once per solve).
    objective_scale: f64,
    /// A projected on the free directions of each prefix of the working set.
    projections: ProjectionCache,
    /// The numerical rank of A on the free directions, found by the last
    /// working-set optimum.
    rank: usize,
    /// Whether the optimum found is the problem's only minimiser: A determines every
    /// free direction of the working set (rank = dim − held), and every held bound has
    /// a multiplier clear of zero. Every optimum keeps the bounds whose multipliers are
    /// not zero (complementary slackness) and the value of A z (the objective is
    /// strictly convex in it), so it differs from this one by a direction that A and
    /// the working set both annihilate: none.
    unique: bool,
}

impl Buffers {
    fn new(problem: &DenseProblem) -> Self {
        let (rows, dim) = problem.a.shape();
        Self {
            objective_scale: problem.objective_scale(),
            ..Self::sized(rows, dim)
        }
    }

    /// Buffers for `rows` objective rows over `dim` variables.
    fn sized(rows: usize, dim: usize) -> Self {
        Self {
            target: DVector::zeros(dim),
            step: DVector::zeros(dim),
            gradient: DVector::zeros(dim),
            residual: DVector::zeros(rows),
            projected: DMatrix::zeros(rows, dim),
            rhs: DVector::zeros(rows),
            u: DVector::zeros(dim),
            coefficients: Vec::with_capacity(dim),
            permutation: Vec::with_capacity(dim),
            skip: Vec::new(),
            tail: Vec::with_capacity(dim),
            row_norms: Vec::new(),
            objective_scale: 0.0,
            projections: ProjectionCache::default(),
            rank: 0,
            unique: false,
        }
    }

    /// Sizes the buffers for `problem`, reallocating only if its shape differs from
    /// the last one's (every buffer is written before it is read).
    fn fit(&mut self, problem: &DenseProblem) {
        if self.projected.shape() != problem.a.shape() {
            *self = Self::new(problem);
        }
    }
}

/// The storage of a solve, kept by the caller from one solve to the next so that a
/// problem of the same shape as the last allocates nothing; the result is left in
/// `z` and `active`.
pub(crate) struct Scratch {
    buf: Buffers,
    working: WorkingSet,
    /// The minimiser found by the last successful solve.
    pub z: DVector<f64>,
    /// The bound rows held at it at a bound (their side is Lower or Upper), sorted.
    pub active: Vec<(usize, Side)>,
}

impl Scratch {
    /// Empty storage (sized by the first solve).
    pub fn new() -> Self {
        Self {
            buf: Buffers::sized(0, 0),
            working: WorkingSet::new(0),
            z: DVector::zeros(0),
            active: Vec::new(),
        }
    }
}

/// How a solve into a [`Scratch`] went.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Solved {
    /// Iterations used (subproblems solved).
    pub iterations: u32,
    /// Whether the warm start was taken.
    pub warm: bool,
    /// Whether the minimiser is the problem's only one (see [`Buffers::unique`]).
    pub unique: bool,
}

/// `v` ← a copy of `from`, reallocating only if the lengths differ.
fn assign(v: &mut DVector<f64>, from: &DVector<f64>) {
    if v.len() != from.len() {
        *v = from.clone();
    } else {
        v.copy_from(from);
    }
}

impl DenseProblem {
    fn dim(&self) -> usize {
        self.a.ncols()
    }

    /// The largest column norm of A: the scale of the least squares' rank cut.
    fn objective_scale(&self) -> f64 {
        (0..self.dim())
            .map(|j| self.a.column(j).norm())
            .fold(0.0, f64::max)
    }

    /// G_r x: entry r of x for a row that bounds one variable (a unit row).
    fn row_value(&self, r: usize, x: &[f64]) -> f64 {
        if r < self.variable_bounds {
            x[r]
        } else {
            dot(self.bounds.row(r), x)
        }
    }

    /// Holds `member` if its row is independent of the held ones.
    fn hold(&self, working: &mut WorkingSet, member: Member) -> bool {
        match member.id {
            Constraint::Equality(r) => working.add_from(member, self.equality.row(r)),
            Constraint::Bound(r) if r < self.variable_bounds => working.add_unit(member, r),
            Constraint::Bound(r) => working.add_from(member, self.bounds.row(r)),
        }
    }

    /// The objective's gradient Aᵀ(A z − c) at z, into `buf.gradient`.
    fn gradient(&self, z: &DVector<f64>, buf: &mut Buffers) {
        if self.least_norm {
            buf.gradient.copy_from(z);
            return;
        }
        buf.residual.copy_from(&self.c);
        buf.residual.gemv(1.0, &self.a, z, -1.0);
        buf.gradient.gemv_tr(1.0, &self.a, &buf.residual, 0.0);
    }

    /// The iteration cap of one run of the loop: generous (a run adds or releases one
    /// constraint per iteration), so that only cycling reaches it.
    fn iteration_cap(&self) -> u32 {
        10 * (self.dim() + self.bounds.nrows()) as u32 + 20
    }

    /// [`Self::solve_in`] with storage of its own (for the tests).
    #[cfg(test)]
    pub fn solve(
        &self,
        start: &DVector<f64>,
        guess: Option<&[(usize, Side)]>,
    ) -> Result<Optimum, ActiveSetFailure> {
        let mut scratch = Scratch::new();
        let solved = self.solve_in(start, guess, &mut scratch)?;
        Ok(Optimum {
            z: scratch.z,
            active: scratch.active,
            iterations: solved.iterations,
            warm: solved.warm,
            unique: solved.unique,
        })
    }

    /// Solves from `start` (which must satisfy E z = t and the bounds up to round-off),
    /// using `guess` (the bound rows held at the last optimum of a problem of the same
    /// shape), in this order:
    ///
    /// 1. warm: the guessed working set, from its own optimum, repaired to feasibility
    ///    (see [`Self::warm_start`]);
    /// 2. partial warm: from `start`, holding the guessed bounds `start` lies on (a
    ///    valid primal start; the usual case when the active set grew since the guess);
    /// 3. cold, Bland's rule throughout, if run 2 hit the iteration cap.
    ///
    /// The optimum is left in `scratch.z` and `scratch.active`.
    pub fn solve_in(
        &self,
        start: &DVector<f64>,
        guess: Option<&[(usize, Side)]>,
        scratch: &mut Scratch,
    ) -> Result<Solved, ActiveSetFailure> {
        let cap = self.iteration_cap();
        scratch.buf.fit(self);
        scratch.buf.projections.clear(); // a new A
        scratch.buf.row_norms.clear();
        let units = self.variable_bounds.min(self.bounds.nrows());
        scratch.buf.row_norms.resize(units, 1.0);
        let rows = (units..self.bounds.nrows()).map(|r| self.bounds.row(r));
        let norms = rows.map(|row| row.iter().fold(0.0, |s, x| s + x * x).sqrt());
        scratch.buf.row_norms.extend(norms);
        scratch.buf.objective_scale = self.objective_scale();
        let Scratch {
            buf,
            working,
            z,
            active,
        } = scratch;
        let mut used = 0;
        if let Some(guess) = guess {
            if let Some(repairs) = self.warm_start(guess, working, buf) {
                used += repairs - 1; // the last one is the loop's first iteration
                assign(z, &buf.target);
                match self.iterate(working, z, true, Rule::Dantzig, cap, buf, active) {
                    Ok(its) => {
                        return Ok(Solved {
                            iterations: its + used,
                            warm: true,
                            unique: buf.unique,
                        })
                    }
                    Err((_, its)) => used += its,
                }
            }
        }
        self.working_set_at(start, guess.unwrap_or(&[]), working);
        assign(z, start);
        match self.iterate(working, z, false, Rule::Dantzig, cap, buf, active) {
            Ok(its) => Ok(Solved {
                iterations: its + used,
                warm: false,
                unique: buf.unique,
            }),
            Err((ActiveSetFailure::IterationLimit, its)) => {
                used += its;
                self.initial_working_set(working, std::iter::empty);
                assign(z, start);
                let its = self
                    .iterate(working, z, false, Rule::Bland, cap, buf, active)
                    .map_err(|(why, _)| why)?;
                Ok(Solved {
                    iterations: its + used,
                    warm: false,
                    unique: buf.unique,
                })
            }
            Err((why, _)) => Err(why),
        }
    }

    /// The fixed equalities, the single-valued bound rows and the members `guessed`
    /// yields (redundant ones dropped), into `working` (emptied first). Rows that bound
    /// one variable are held first: the working set puts them before the other rows
    /// anyway, and holding one behind those would hold them all again.
    fn initial_working_set<I: Iterator<Item = Member>>(
        &self,
        working: &mut WorkingSet,
        guessed: impl Fn() -> I,
    ) {
        working.reset(self.dim());
        let variables = self.variable_bounds.min(self.bounds.nrows());
        let is_variable = |m: &Member| matches!(m.id, Constraint::Bound(r) if r < variables);
        self.hold_single_valued(working, 0..variables);
        for member in guessed().filter(is_variable) {
            self.hold(working, member);
        }
        for r in 0..self.equality.nrows() {
            let member = Member {
                id: Constraint::Equality(r),
                side: Side::Fixed,
                value: self.equality_target[r],
            };
            self.hold(working, member);
        }
        self.hold_single_valued(working, variables..self.bounds.nrows());
        for member in guessed().filter(|m| !is_variable(m)) {
            self.hold(working, member);
        }
    }

    /// Holds the bound rows in `rows` whose two sides coincide.
    fn hold_single_valued(&self, working: &mut WorkingSet, rows: std::ops::Range<usize>) {
        for r in rows {
            if self.lower[r] == self.upper[r] {
                let member = Member {
                    id: Constraint::Bound(r),
                    side: Side::Fixed,
                    value: self.lower[r],
                };
                self.hold(working, member);
            }
        }
    }

    /// The guessed bound `(r, side)` as a member to hold, unless it does not apply to
    /// this problem (out of range, an infinite or a two-sided-equal bound).
    fn guessed_member(&self, (r, side): (usize, Side)) -> Option<Member> {
        if r >= self.bounds.nrows() || self.lower[r] == self.upper[r] {
            return None;
        }
        let value = match side {
            Side::Lower => self.lower[r],
            Side::Upper => self.upper[r],
            Side::Fixed => return None,
        };
        value.is_finite().then_some(Member {
            id: Constraint::Bound(r),
            side,
            value,
        })
    }

    /// Whether `y` (a bound row's value) is within the feasibility tolerance of `bound`
    /// on the allowed side or beyond it: `below` asks y ≥ bound − tol, else y ≤ bound + tol.
    fn within(y: f64, bound: f64, below: bool) -> bool {
        let tol = FEASIBILITY_TOL * (1.0 + bound.abs());
        if below {
            y >= bound - tol
        } else {
            y <= bound + tol
        }
    }

    /// The initial working set plus the guessed bounds that `start` lies on (within
    /// the feasibility tolerance): a working set `start` satisfies, into `working`.
    fn working_set_at(
        &self,
        start: &DVector<f64>,
        guess: &[(usize, Side)],
        working: &mut WorkingSet,
    ) {
        let on_start = |member: &Member| {
            let Constraint::Bound(r) = member.id else {
                return false;
            };
            let y = self.row_value(r, start.as_slice());
            Self::within(y, member.value, true) && Self::within(y, member.value, false)
        };
        self.initial_working_set(working, || {
            (guess.iter())
                .filter_map(|&g| self.guessed_member(g))
                .filter(on_start)
        });
    }

    /// The initial working set plus the guessed bounds, repaired until its optimum is
    /// feasible: while the optimum crosses a bound row, the most violated one is held
    /// too (at most `dim` times; the active set usually grew by one or two rows since
    /// the guess). Leaves the working set in `working` (its optimum in `buf.target`)
    /// and returns the subproblems solved, or `None` if no repair made it feasible.
    fn warm_start(
        &self,
        guess: &[(usize, Side)],
        working: &mut WorkingSet,
        buf: &mut Buffers,
    ) -> Option<u32> {
        self.initial_working_set(working, || {
            guess.iter().filter_map(|&g| self.guessed_member(g))
        });
        for solved in 1..=self.dim() as u32 + 1 {
            self.working_optimum(working, buf);
            match self.most_violated(working, &buf.target) {
                None => return Some(solved),
                Some(member) if self.hold(working, member) => {}
                Some(_) => return None,
            }
        }
        None
    }

    /// The bound row that z violates most beyond the feasibility tolerance (relative to
    /// the bound's size; lowest index among ties), as the member that would hold it, or
    /// `None` if z is feasible. Held rows are not checked.
    fn most_violated(&self, working: &WorkingSet, z: &DVector<f64>) -> Option<Member> {
        let held = working.held_bounds();
        let mut worst: Option<(f64, Member)> = None;
        for r in 0..self.bounds.nrows() {
            let y = self.row_value(r, z.as_slice());
            let (bound, side) = if !Self::within(y, self.lower[r], true) {
                (self.lower[r], Side::Lower)
            } else if !Self::within(y, self.upper[r], false) {
                (self.upper[r], Side::Upper)
            } else {
                continue;
            };
            if held.contains(r) {
                continue;
            }
            let excess = (y - bound).abs() / (1.0 + bound.abs());
            if worst.is_none_or(|(e, _)| excess > e) {
                let side = if self.lower[r] == self.upper[r] {
                    Side::Fixed
                } else {
                    side
                };
                let member = Member {
                    id: Constraint::Bound(r),
                    side,
                    value: bound,
                };
                worst = Some((excess, member));
            }
        }
        worst.map(|(_, m)| m)
    }

    /// The minimiser of ½‖A z − c‖² on the working set, from the working set alone:
    /// its least-norm point plus a basic minimiser along the free directions. Into
    /// `buf.target`.
    fn working_optimum(&self, working: &WorkingSet, buf: &mut Buffers) {
        working.least_norm_point_into(&mut buf.target, &mut buf.coefficients);
        if self.least_norm {
            // min ½‖z‖²: the least-norm point of the working set is its optimum.
            return;
        }
        buf.projections
            .project(working, &self.a, &mut buf.projected);
        let scale = buf.objective_scale;
        buf.rhs.copy_from(&self.c);
        buf.rhs.gemv(-1.0, &self.a, &buf.target, 1.0);
        buf.rank = basic_least_squares_in_place(
            &mut buf.projected,
            &mut buf.rhs,
            RANK_TOL * scale,
            &mut buf.u,
            &mut buf.permutation,
        );
        working.project_in_place(&mut buf.u);
        buf.target += &buf.u;
    }

    /// The first bound row a step from z along `step` would cross (lowest index among
    /// ties): its step fraction in [0, 1) and the member to hold.
    fn ratio_test(
        &self,
        working: &WorkingSet,
        z: &DVector<f64>,
        step: &DVector<f64>,
        skip: &[usize],
        row_norms: &[f64],
    ) -> Option<(f64, Member)> {
        let step_norm = step.norm();
        let held = working.held_bounds();
        let mut best: Option<(f64, Member)> = None;
        for (r, &row_norm) in row_norms.iter().enumerate() {
            if skip.contains(&r) || held.contains(r) {
                continue;
            }
            let along = self.row_value(r, step.as_slice());
            let threshold = BLOCKING_TOL * row_norm * step_norm;
            let (bound, side) = if along > threshold {
                (self.upper[r], Side::Upper)
            } else if along < -threshold {
                (self.lower[r], Side::Lower)
            } else {
                continue;
            };
            if !bound.is_finite() {
                continue;
            }
            let fraction = ((bound - self.row_value(r, z.as_slice())) / along).max(0.0);
            if fraction < 1.0 && best.is_none_or(|(f, _)| fraction < f) {
                let member = Member {
                    id: Constraint::Bound(r),
                    side,
                    value: bound,
                };
                best = Some((fraction, member));
            }
        }
        best
    }

    /// The held bound to release at a working-set optimum z, if any multiplier has the
    /// wrong sign: its index in the working set.
    fn to_release(
        &self,
        working: &WorkingSet,
        z: &DVector<f64>,
        rule: Rule,
        buf: &mut Buffers,
    ) -> Option<usize> {
        self.gradient(z, buf);
        working.multipliers_into(&buf.gradient, &mut buf.coefficients);
        let tol = MULTIPLIER_TOL * (1.0 + buf.gradient.amax());
        let mut pick: Option<(usize, f64, Constraint)> = None;
        for (i, (member, &l)) in working.members().iter().zip(&buf.coefficients).enumerate() {
            let wrong = match member.side {
                Side::Fixed => continue,
                Side::Upper => -l,
                Side::Lower => l,
            };
            if wrong.is_nan() || wrong <= tol {
                continue;
            }
            let better = match (rule, pick) {
                (_, None) => true,
                (Rule::Dantzig, Some((_, w, _))) => wrong > w,
                (Rule::Bland, Some((_, _, id))) => member.id < id,
            };
            if better {
                pick = Some((i, wrong, member.id));
            }
        }
        buf.unique = pick.is_none() && self.determined(working, tol, buf);
        pick.map(|(i, _, _)| i)
    }

    /// At a working-set optimum whose multipliers are in `buf.coefficients`: whether
    /// it is the only minimiser (see [`Buffers::unique`]; multipliers within `tol` of
    /// zero count as zero).
    fn determined(&self, working: &WorkingSet, tol: f64, buf: &Buffers) -> bool {
        let free = self.dim() - working.members().len();
        let spanned = self.least_norm || buf.rank == free;
        let strict = (working.members().iter())
            .zip(&buf.coefficients)
            .all(|(m, &l)| m.side == Side::Fixed || l.abs() > tol);
        spanned && strict
    }

    /// The active-set loop from a working set and a point z satisfying it (`known`:
    /// whether `buf.target` already holds the working set's optimum). At the optimum,
    /// z is the minimiser, `active` its held bounds (sorted), and the iterations used
    /// are returned; on failure, the iterations spent.
    #[allow(clippy::too_many_arguments)]
    fn iterate(
        &self,
        working: &mut WorkingSet,
        z: &mut DVector<f64>,
        mut known: bool,
        rule: Rule,
        cap: u32,
        buf: &mut Buffers,
        active: &mut Vec<(usize, Side)>,
    ) -> Result<u32, (ActiveSetFailure, u32)> {
        // After this many zero-length steps in a row the loop may be cycling.
        let degenerate_run = self.dim() + 2;
        let mut zero_steps = 0;
        buf.skip.clear();
        for iteration in 1..=cap {
            if !std::mem::take(&mut known) {
                self.working_optimum(working, buf);
            }
            if buf.target.as_slice().iter().any(|v| !v.is_finite()) {
                return Err((ActiveSetFailure::NonFinite, iteration));
            }
            buf.step.copy_from(&buf.target);
            buf.step -= &*z;
            let blocking = self.ratio_test(working, z, &buf.step, &buf.skip, &buf.row_norms);
            if let Some((fraction, member)) = blocking {
                if self.hold(working, member) {
                    z.axpy(fraction, &buf.step, 1.0);
                    zero_steps = if fraction == 0.0 { zero_steps + 1 } else { 0 };
                    buf.skip.clear();
                } else if let Constraint::Bound(r) = member.id {
                    // Dependent on the held rows (round-off in the step): the step
                    // cannot really cross it; look again without it.
                    buf.skip.push(r);
                }
                continue;
            }
            z.copy_from(&buf.target);
            buf.skip.clear();
            let rule = if zero_steps > degenerate_run {
                Rule::Bland
            } else {
                rule
            };
            match self.to_release(working, z, rule, buf) {
                Some(index) => {
                    working.release(index, &mut buf.tail);
                    for i in 0..buf.tail.len() {
                        self.hold(working, buf.tail[i]);
                    }
                }
                None => {
                    active.clear();
                    active.extend(
                        working
                            .members()
                            .iter()
                            .filter_map(|m| match (m.id, m.side) {
                                (_, Side::Fixed) | (Constraint::Equality(_), _) => None,
                                (Constraint::Bound(r), side) => Some((r, side)),
                            }),
                    );
                    active.sort();
                    return Ok(iteration);
                }
            }
        }
        Err((ActiveSetFailure::IterationLimit, cap))
    }
}

#[cfg(test)]
mod tests {
    //! The method's rules one by one, on problems small enough to follow by hand.
    use super::*;

    /// min ½‖A z − c‖² over `lower ≤ G z ≤ upper`, no fixed equalities.
    fn problem(
        a: DMatrix<f64>,
        c: &[f64],
        g: DMatrix<f64>,
        lower: &[f64],
        upper: &[f64],
    ) -> DenseProblem {
        let dim = a.ncols();
        DenseProblem {
            a,
            c: DVector::from_column_slice(c),
            equality: RowMajor::zeros(0, dim),
            equality_target: DVector::zeros(0),
            bounds: RowMajor::from_dmatrix(&g),
            variable_bounds: 0,
            lower: DVector::from_column_slice(lower),
            upper: DVector::from_column_slice(upper),
            least_norm: false,
        }
    }

    /// z ≈ (2, 2) in the box [−1, 1]²: the optimum is the corner (1, 1).
    fn corner() -> DenseProblem {
        let i = DMatrix::identity(2, 2);
        problem(i.clone(), &[2.0, 2.0], i, &[-1.0, -1.0], &[1.0, 1.0])
    }

    /// ‖G_r‖ of every bound row of `p`.
    fn row_norms(p: &DenseProblem) -> Vec<f64> {
        (0..p.bounds.nrows())
            .map(|r| p.bounds.row(r).iter().map(|x| x * x).sum::<f64>().sqrt())
            .collect()
    }

    fn v(x: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(x)
    }

    fn upper(r: usize, value: f64) -> Member {
        Member {
            id: Constraint::Bound(r),
            side: Side::Upper,
            value,
        }
    }

    #[test]
    fn failures_say_what_happened() {
        assert_eq!(
            ActiveSetFailure::IterationLimit.to_string(),
            "active set hit its iteration cap (with Bland's rule)"
        );
        assert_eq!(
            ActiveSetFailure::NonFinite.to_string(),
            "active set met a non-finite number"
        );
    }

    #[test]
    fn the_iteration_cap_grows_with_the_problem() {
        assert_eq!(corner().iteration_cap(), 10 * (2 + 2) + 20);
        let wide = problem(
            DMatrix::identity(3, 3),
            &[0.0; 3],
            DMatrix::from_fn(6, 3, |r, c| f64::from(u8::from(r % 3 == c))),
            &[-1.0; 6],
            &[1.0; 6],
        );
        assert_eq!(wide.iteration_cap(), 10 * (3 + 6) + 20);
    }

    /// The cold path: one blocking bound per step, the lower row first on a tie, and the
    /// iterations counted (2 steps, then the optimum).
    #[test]
    fn a_cold_solve_walks_to_the_corner() {
        let p = corner();
        let opt = p.solve(&v(&[0.0, 0.0]), None).unwrap();
        assert_eq!(opt.z.as_slice(), &[1.0, 1.0]);
        assert_eq!(opt.active, vec![(0, Side::Upper), (1, Side::Upper)]);
        assert_eq!(opt.iterations, 3);
        assert!(!opt.warm);
    }

    /// Bound rows that are unit rows, held as variables (`variable_bounds`), give the
    /// optimum and the active bounds they give as ordinary rows, cold and warm, with a
    /// fixed equality among them (held after the units).
    #[test]
    fn a_box_held_as_variables_solves_as_rows() {
        let g = DMatrix::from_row_slice(
            4,
            3,
            &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0],
        );
        let a = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 0.0, 0.0, 1.0, -1.0]);
        let mut rows = problem(
            a,
            &[3.0, 2.0],
            g,
            &[-1.0, -0.5, -1.0, -1.5],
            &[1.0, 0.5, 1.0, 1.5],
        );
        rows.equality = RowMajor::from_dmatrix(&DMatrix::from_row_slice(1, 3, &[1.0, -1.0, 1.0]));
        rows.equality_target = v(&[0.25]);
        let mut variables = rows.clone();
        variables.variable_bounds = 3;
        let start = v(&[0.25, 0.0, 0.0]);
        for guess in [None, Some(&[(1, Side::Upper), (0, Side::Upper)][..])] {
            let (r, u) = (
                rows.solve(&start, guess).unwrap(),
                variables.solve(&start, guess).unwrap(),
            );
            assert_eq!(r.active, u.active, "guess {guess:?}");
            assert!((&r.z - &u.z).amax() < 1e-14, "{} vs {}", r.z, u.z);
            assert!(u.active.contains(&(1, Side::Upper)), "{:?}", u.active);
        }
    }

    /// The optimum is certified unique when the objective fixes every free direction of
    /// the working set and no held bound is degenerate, and only then.
    #[test]
    fn uniqueness_needs_a_spanning_objective_and_strict_multipliers() {
        // A = I: one minimiser, the corner, both bounds held with multipliers −1.
        let at_corner = corner().solve(&v(&[0.0, 0.0]), None).unwrap();
        assert_eq!(at_corner.z.as_slice(), &[1.0, 1.0]);
        assert!(at_corner.unique);
        // ½(z₀ + z₁ − 1)²: the segment z₀ + z₁ = 1 in the box minimises it.
        let i = DMatrix::identity(2, 2);
        let sum = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let segment = problem(sum, &[1.0], i.clone(), &[-1.0, -1.0], &[1.0, 1.0]);
        let on_segment = segment.solve(&v(&[0.0, 0.0]), None).unwrap();
        assert!((on_segment.z.sum() - 1.0).abs() < 1e-12);
        assert!(!on_segment.unique, "a line of minimisers");
        // ½(z₁ − 0.5)², z₀ held at its upper bound by the guess: A spans the one free
        // direction, but the held bound's multiplier is zero (z₀ is free to move), so
        // the minimisers are z₀ ∈ [−1, 1].
        let z1 = DMatrix::from_row_slice(1, 2, &[0.0, 1.0]);
        let flat = problem(z1, &[0.5], i, &[-1.0, -1.0], &[1.0, 1.0]);
        let held = flat
            .solve(&v(&[1.0, 0.0]), Some(&[(0, Side::Upper)]))
            .unwrap();
        assert_eq!(held.active, vec![(0, Side::Upper)]);
        assert_eq!(held.z.as_slice(), &[1.0, 0.5]);
        assert!(!held.unique, "a degenerate bound: z₀ may move");
    }

    /// A guess short of one bound is repaired (one more subproblem) and counted.
    #[test]
    fn a_repaired_warm_start_counts_its_repairs() {
        let p = corner();
        let opt = p.solve(&v(&[0.0, 0.0]), Some(&[(0, Side::Upper)])).unwrap();
        assert_eq!(opt.z.as_slice(), &[1.0, 1.0]);
        assert!(opt.warm);
        assert_eq!(opt.iterations, 2, "one repair, then the optimum");
        let exact = p
            .solve(&v(&[0.0, 0.0]), Some(&[(0, Side::Upper), (1, Side::Upper)]))
            .unwrap();
        assert!(exact.warm);
        assert_eq!(exact.iterations, 1);
    }

    /// One variable, two upper bounds (1 and 0.5): a guess holding the looser one fills
    /// the working set and still violates the other, so the warm start is refused and
    /// the solve runs from the start point.
    #[test]
    fn an_unrepairable_guess_falls_back_to_the_start_point() {
        let g = DMatrix::from_column_slice(2, 1, &[1.0, 1.0]);
        let p = problem(
            DMatrix::identity(1, 1),
            &[5.0],
            g,
            &[-1.0, -2.0],
            &[1.0, 0.5],
        );
        assert!(p
            .warm_start(
                &[(0, Side::Upper)],
                &mut WorkingSet::new(1),
                &mut Buffers::new(&p)
            )
            .is_none());
        let opt = p.solve(&v(&[0.0]), Some(&[(0, Side::Upper)])).unwrap();
        assert_eq!(opt.z.as_slice(), &[0.5]);
        assert_eq!(opt.active, vec![(1, Side::Upper)]);
        assert!(!opt.warm);
        assert_eq!(opt.iterations, 2);
    }

    /// Guesses that do not apply (out of range, a fixed row, an infinite bound, the
    /// Fixed side) are ignored.
    #[test]
    fn guesses_that_do_not_apply_are_ignored() {
        let i = DMatrix::identity(2, 2);
        let p = problem(
            i.clone(),
            &[0.0, 0.0],
            i,
            &[0.5, f64::NEG_INFINITY],
            &[0.5, 1.0],
        );
        assert_eq!(p.guessed_member((2, Side::Upper)), None);
        assert_eq!(p.guessed_member((0, Side::Upper)), None, "fixed row");
        assert_eq!(p.guessed_member((1, Side::Lower)), None, "infinite bound");
        assert_eq!(p.guessed_member((1, Side::Fixed)), None);
        assert_eq!(p.guessed_member((1, Side::Upper)), Some(upper(1, 1.0)));
    }

    /// The repair holds the row violated most relative to its bound's size (the lower
    /// index on a tie), on the violated side; unheld rows only.
    #[test]
    fn the_repair_takes_the_most_violated_row() {
        let i = DMatrix::identity(3, 3);
        let p = problem(
            i.clone(),
            &[0.0; 3],
            i,
            &[-1.0, -3.0, -1.0],
            &[1.0, 3.0, 1.0],
        );
        let w = WorkingSet::new(3);
        // Excess 0.5/2 = 0.25 (row 0) vs 1.5/4 = 0.375 (row 1, below): row 1.
        let pick = p.most_violated(&w, &v(&[1.5, -4.5, 0.0]));
        assert_eq!(
            pick,
            Some(Member {
                id: Constraint::Bound(1),
                side: Side::Lower,
                value: -3.0
            })
        );
        // Excess 0.5/2 = 0.25 (row 0) vs 0.9/4 = 0.225 (row 1): row 0, though row 1 is
        // further out in absolute terms.
        assert_eq!(
            p.most_violated(&w, &v(&[1.5, -3.9, 0.0])),
            Some(upper(0, 1.0))
        );
        // A tie between rows 0 and 2: row 0.
        assert_eq!(
            p.most_violated(&w, &v(&[1.5, 0.0, 1.5])),
            Some(upper(0, 1.0))
        );
        // Row 0 already held: row 2.
        let mut held = WorkingSet::new(3);
        assert!(p.hold(&mut held, upper(0, 1.0)));
        assert_eq!(
            p.most_violated(&held, &v(&[1.5, 0.0, 1.2])),
            Some(upper(2, 1.0))
        );
        assert_eq!(p.most_violated(&w, &v(&[1.0, -3.0, 0.0])), None);
    }

    /// A guess the start point lies on is held from the start.
    #[test]
    fn the_fallback_holds_the_guessed_bounds_the_start_is_on() {
        let g = DMatrix::from_column_slice(2, 1, &[1.0, 1.0]);
        let p = problem(
            DMatrix::identity(1, 1),
            &[5.0],
            g,
            &[-1.0, -2.0],
            &[1.0, 0.5],
        );
        let mut on = WorkingSet::new(1);
        p.working_set_at(&v(&[0.5]), &[(0, Side::Upper), (1, Side::Upper)], &mut on);
        assert!(on.holds(Constraint::Bound(1)) && !on.holds(Constraint::Bound(0)));
        let mut off = WorkingSet::new(1);
        p.working_set_at(&v(&[0.5 - 1e-6]), &[(1, Side::Upper)], &mut off);
        assert!(!off.holds(Constraint::Bound(1)));
    }

    /// Bound tolerance: 1e-9 of (1 + |bound|) on the allowed side's far end.
    #[test]
    fn the_feasibility_tolerance_is_relative_to_the_bound() {
        for (y, bound, below, ok) in [
            (1.0 - 1.5e-9, 1.0, true, true),
            (1.0 - 2.5e-9, 1.0, true, false),
            (1.0 + 1.5e-9, 1.0, false, true),
            (1.0 + 2.5e-9, 1.0, false, false),
            (-0.5e-9, 0.0, true, true),
            (-1.5e-9, 0.0, true, false),
            (f64::NAN, 0.0, true, false),
            (-1e300, f64::NEG_INFINITY, true, true),
        ] {
            assert_eq!(DenseProblem::within(y, bound, below), ok, "{y} vs {bound}");
        }
    }

    /// The ratio test: the first row crossed, the lower index on a tie, a row reached
    /// exactly at the step's end not held, no row for a zero step, and motions along a
    /// row below BLOCKING_TOL·‖row‖·‖step‖ ignored.
    #[test]
    fn the_ratio_test_takes_the_first_row_crossed() {
        let p = corner();
        let w = WorkingSet::new(2);
        let first = p.ratio_test(&w, &v(&[0.0, 0.0]), &v(&[2.0, 4.0]), &[], &row_norms(&p));
        assert_eq!(first, Some((0.25, upper(1, 1.0))));
        let tie = p.ratio_test(&w, &v(&[0.0, 0.0]), &v(&[2.0, 2.0]), &[], &row_norms(&p));
        assert_eq!(tie, Some((0.5, upper(0, 1.0))));
        let skipped = p.ratio_test(&w, &v(&[0.0, 0.0]), &v(&[2.0, 2.0]), &[0], &row_norms(&p));
        assert_eq!(skipped, Some((0.5, upper(1, 1.0))));
        assert_eq!(
            p.ratio_test(&w, &v(&[0.0, 0.0]), &v(&[1.0, 0.5]), &[], &row_norms(&p)),
            None
        );
        assert_eq!(
            p.ratio_test(&w, &v(&[1.0, 0.0]), &v(&[0.0, 0.0]), &[], &row_norms(&p)),
            None
        );
        // Row (2, 0) with upper 0.5, a hair from it; the step moves along the row by
        // 4e-11, under the threshold 1e-11·2·4: round-off, not a crossing.
        let g = DMatrix::from_row_slice(1, 2, &[2.0, 0.0]);
        let slanted = problem(DMatrix::identity(2, 2), &[0.0, 0.0], g, &[-1.0], &[0.5]);
        let z = v(&[0.25 - 1e-12, 0.0]);
        assert_eq!(
            slanted.ratio_test(&w, &z, &v(&[2e-11, 4.0]), &[], &row_norms(&slanted)),
            None
        );
    }

    /// Dantzig releases the most wrong multiplier (the first on a tie), Bland the lowest
    /// constraint, whatever the order the working set holds them in.
    #[test]
    fn the_release_rules() {
        // Both held at their upper bound 1 and 2 while the objective pulls toward 0: both
        // multipliers are wrong, by 1 and 2.
        let p = problem(
            DMatrix::identity(2, 2),
            &[0.0, 0.0],
            DMatrix::identity(2, 2),
            &[-5.0, -5.0],
            &[1.0, 2.0],
        );
        let mut buf = Buffers::new(&p);
        let mut w = WorkingSet::new(2);
        assert!(p.hold(&mut w, upper(1, 2.0)) && p.hold(&mut w, upper(0, 1.0)));
        let z = v(&[1.0, 2.0]);
        assert_eq!(p.to_release(&w, &z, Rule::Dantzig, &mut buf), Some(0));
        assert_eq!(p.to_release(&w, &z, Rule::Bland, &mut buf), Some(1));
        // Equal wrongs: Dantzig keeps the first.
        let tied = problem(
            DMatrix::identity(2, 2),
            &[0.0, 0.0],
            DMatrix::identity(2, 2),
            &[-5.0, -5.0],
            &[1.0, 1.0],
        );
        let mut w = WorkingSet::new(2);
        assert!(tied.hold(&mut w, upper(1, 1.0)) && tied.hold(&mut w, upper(0, 1.0)));
        let z = v(&[1.0, 1.0]);
        assert_eq!(tied.to_release(&w, &z, Rule::Dantzig, &mut buf), Some(0));
        assert_eq!(tied.to_release(&w, &z, Rule::Bland, &mut buf), Some(1));
    }

    /// A wrong multiplier within MULTIPLIER_TOL·(1 + ‖g‖∞) counts as zero.
    #[test]
    fn tiny_wrong_multipliers_count_as_zero() {
        let g = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let p = problem(DMatrix::identity(2, 2), &[0.0, 0.0], g, &[-1.0], &[1e-9]);
        let mut buf = Buffers::new(&p);
        let mut w = WorkingSet::new(2);
        assert!(p.hold(&mut w, upper(0, 1e-9)));
        // g = (1e-9, 1): the multiplier is wrong by 1e-9 < 1e-9·(1 + 1).
        assert_eq!(
            p.to_release(&w, &v(&[1e-9, 1.0]), Rule::Dantzig, &mut buf),
            None
        );
        // g = (3e-9, 0.5): wrong by 3e-9 > 1e-9·1.5.
        let p = problem(
            DMatrix::identity(2, 2),
            &[0.0, 0.0],
            DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            &[-1.0],
            &[3e-9],
        );
        let mut w = WorkingSet::new(2);
        assert!(p.hold(&mut w, upper(0, 3e-9)));
        assert_eq!(
            p.to_release(&w, &v(&[3e-9, 0.5]), Rule::Dantzig, &mut buf),
            Some(0)
        );
    }
}
