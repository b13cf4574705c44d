//! Level 1: joint position limits as control barrier functions, intersected with the
//! joint velocity limits.
//!
//! For each joint, h_lo = q − q_min and h_hi = q_max − q. Requiring ḣ ≥ −γ h gives
//! `−γ (q − q_min) ≤ q̇ ≤ γ (q_max − q)`. In discrete time with q_{k+1} = q_k + Ts q̇,
//! `h_{k+1} ≥ (1 − γ Ts) h_k`, so the limit is never crossed when γ·Ts ≤ 1; the limits
//! are moreover shrunk by a small margin to absorb the plant's integration error.
//! Intersected with |q̇| ≤ q̇_max, the box is kept non-empty: if a joint is so far out of
//! its range that the barrier asks for more than the velocity limit, it returns at the
//! velocity limit.

use nalgebra::DVector;

use crate::error::{ControllerError, Result};
use crate::hqp::JointBox;
use crate::model::RobotModel;

/// A barrier that bounds joint velocities given joint positions.
pub trait Barrier {
    /// Velocity bounds (lower, upper) the barrier allows at q.
    fn velocity_bounds(&self, q: &DVector<f64>) -> (DVector<f64>, DVector<f64>);
}

/// Position-limit CBF of every joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPositionBarrier {
    q_min: DVector<f64>,
    q_max: DVector<f64>,
    gamma: f64,
}

impl JointPositionBarrier {
    /// Barrier with class-K gain `gamma` (1/s) on limits shrunk by `margin` (rad or m).
    /// Requires γ·Ts ≤ 1 for the control period `ts_s`.
    pub fn new(model: &RobotModel, gamma: f64, ts_s: f64, margin: f64) -> Result<Self> {
        let invalid = |name: &str, problem: String| ControllerError::InvalidParameter {
            name: name.into(),
            problem,
        };
        if !(ts_s.is_finite() && ts_s > 0.0) {
            return Err(invalid("ts_s", format!("{ts_s} must be > 0")));
        }
        if !(gamma.is_finite() && gamma > 0.0 && gamma * ts_s <= 1.0) {
            return Err(invalid(
                "gamma",
                format!("{gamma} must be > 0 with gamma·Ts ≤ 1 (Ts = {ts_s} s), or the limit is overshot"),
            ));
        }
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(invalid("margin", format!("{margin} must be ≥ 0")));
        }
        let n = model.dof();
        let mut q_min = DVector::zeros(n);
        let mut q_max = DVector::zeros(n);
        for (i, l) in model.limits().iter().enumerate() {
            // A range narrower than two margins keeps its midpoint only.
            let m = margin.min(0.5 * (l.position_max - l.position_min));
            q_min[i] = l.position_min + m;
            q_max[i] = l.position_max - m;
        }
        Ok(Self {
            q_min,
            q_max,
            gamma,
        })
    }
}

impl Barrier for JointPositionBarrier {
    fn velocity_bounds(&self, q: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let mut lower = q.zip_map(&self.q_min, |q, lo| -self.gamma * (q - lo));
        let mut upper = q.zip_map(&self.q_max, |q, hi| self.gamma * (hi - q));
        // Unlimited joints: −∞·… would give NaN when q is also infinite; keep ±∞.
        let or = |fallback: f64| {
            move |v: &mut f64| {
                if v.is_nan() {
                    *v = fallback
                }
            }
        };
        lower.apply(or(f64::NEG_INFINITY));
        upper.apply(or(f64::INFINITY));
        (lower, upper)
    }
}

/// Builds the level-1 box from a barrier and the velocity limits.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimitBox<B: Barrier = JointPositionBarrier> {
    barrier: B,
    velocity_max: DVector<f64>,
}

impl JointLimitBox<JointPositionBarrier> {
    /// The paper's level 1 for `model`: position CBFs and the URDF velocity limits.
    pub fn new(model: &RobotModel, gamma: f64, ts_s: f64, margin: f64) -> Result<Self> {
        let barrier = JointPositionBarrier::new(model, gamma, ts_s, margin)?;
        let velocity_max =
            DVector::from_iterator(model.dof(), model.limits().iter().map(|l| l.velocity_max));
        Ok(Self {
            barrier,
            velocity_max,
        })
    }
}

impl<B: Barrier> JointLimitBox<B> {
    /// A box from any barrier and per-joint velocity limits.
    pub fn with_barrier(barrier: B, velocity_max: DVector<f64>) -> Self {
        Self {
            barrier,
            velocity_max,
        }
    }

    /// The velocity limits in use.
    pub fn velocity_max(&self) -> &DVector<f64> {
        &self.velocity_max
    }

    /// This tick's box at joint positions q.
    pub fn joint_box(&self, q: &DVector<f64>) -> JointBox {
        // The barrier's bounds, narrowed in place to the box.
        let (mut lower, mut upper) = self.barrier.velocity_bounds(q);
        for i in 0..q.len() {
            let vmax = self.velocity_max[i];
            let up = upper[i].min(vmax);
            let lo = lower[i].max(-vmax);
            // Keep it non-empty: a joint out of range by more than the barrier can undo at
            // full speed gets the box [vmax, vmax] (or [−vmax, −vmax]): back at the limit speed.
            lower[i] = lo.min(vmax);
            upper[i] = up.max(-vmax);
        }
        JointBox { lower, upper }
    }
}
