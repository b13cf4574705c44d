//! Per-tick kinematics: forward kinematics and the geometric Jacobian of one chain.
//!
//! The Jacobian `j_be` maps q̇ to the twist of the tip E expressed in the base frame B,
//! rows `[v; ω]` (linear velocity of E's origin, then angular velocity):
//! for a revolute joint with unit axis z_i through o_i, column i is `[z_i × (p_e − o_i); z_i]`;
//! for a prismatic joint it is `[z_i; 0]`. A mimic joint adds its column, times its
//! multiplier, to the column of the joint it follows.

use nalgebra::{DVector, Isometry3, Matrix6xX, Point3, Vector3};

use crate::error::{ControllerError, Result};
use crate::model::{FrameId, JointKind, RobotModel};

/// Kinematic state of the chain at one configuration q.
#[derive(Debug, Clone)]
pub struct Kinematics {
    q: DVector<f64>,
    /// Pose in B of the child link of each segment; entry 0 is the base (identity).
    link_poses: Vec<Isometry3<f64>>,
    /// Joint axes and origins in B, one per segment.
    axes_b: Vec<Vector3<f64>>,
    origins_b: Vec<Point3<f64>>,
    x_be: Isometry3<f64>,
    j_be: Matrix6xX<f64>,
}

impl Kinematics {
    /// Forward kinematics and the tip Jacobian at q.
    pub fn new(model: &RobotModel, q: &DVector<f64>) -> Result<Self> {
        if q.len() != model.dof() {
            return Err(ControllerError::Dimension {
                what: "joint positions q".into(),
                expected: model.dof(),
                got: q.len(),
            });
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(ControllerError::InvalidParameter {
                name: format!("q[{i}] ({})", model.joint_names()[i]),
                problem: format!("{} is not finite", q[i]),
            });
        }
        let segments = &model.segments;
        let mut link_poses = Vec::with_capacity(segments.len() + 1);
        let mut axes_b = Vec::with_capacity(segments.len());
        let mut origins_b = Vec::with_capacity(segments.len());
        let mut pose = Isometry3::identity();
        link_poses.push(pose);
        for s in segments {
            pose *= s.origin;
            axes_b.push(pose.rotation * s.axis.into_inner());
            origins_b.push(Point3::from(pose.translation.vector));
            let value = s.multiplier * q[s.coordinate] + s.offset;
            pose *= s.kind.displacement(&s.axis, value);
            link_poses.push(pose);
        }
        let mut k = Self {
            q: q.clone(),
            link_poses,
            axes_b,
            origins_b,
            x_be: Isometry3::identity(),
            j_be: Matrix6xX::zeros(model.dof()),
        };
        k.x_be = k.frame_pose(model, model.tip());
        k.j_be = k.frame_jacobian(model, model.tip());
        Ok(k)
    }

    /// The configuration these kinematics were computed at.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// Pose of the tip E in the base B.
    pub fn x_be(&self) -> &Isometry3<f64> {
        &self.x_be
    }

    /// Geometric Jacobian of E in B, 6×n, rows [linear; angular].
    pub fn j_be(&self) -> &Matrix6xX<f64> {
        &self.j_be
    }

    /// Pose in B of any frame rigidly attached to the chain.
    pub fn frame_pose(&self, model: &RobotModel, frame: FrameId) -> Isometry3<f64> {
        let f = &model.frames[frame.0];
        self.link_poses[f.after_segments] * f.offset
    }

    /// Geometric Jacobian in B of any frame rigidly attached to the chain, 6×n.
    pub fn frame_jacobian(&self, model: &RobotModel, frame: FrameId) -> Matrix6xX<f64> {
        let f = &model.frames[frame.0];
        let p = (self.link_poses[f.after_segments] * f.offset)
            .translation
            .vector;
        let mut j = Matrix6xX::zeros(model.dof());
        for (i, s) in model.segments.iter().enumerate().take(f.after_segments) {
            let z = self.axes_b[i];
            let (lin, ang) = match s.kind {
                JointKind::Revolute => (z.cross(&(p - self.origins_b[i].coords)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            let mut col = j.column_mut(s.coordinate);
            col.fixed_rows_mut::<3>(0).axpy(s.multiplier, &lin, 1.0);
            col.fixed_rows_mut::<3>(3).axpy(s.multiplier, &ang, 1.0);
        }
        j
    }
}

/// Joint positions that put the tip at `target` (pose in B): damped Newton steps on the
/// full 6-D pose error, each joint kept inside its limits, from every start in
/// `starts` (the best result wins). Returns the configuration and its residual
/// (position error in m plus orientation error in rad). For setting a robot up, not
/// for control: the controller's tasks are what run on board.
pub fn inverse_kinematics(
    model: &RobotModel,
    target: &Isometry3<f64>,
    starts: &[DVector<f64>],
) -> Result<(DVector<f64>, f64)> {
    let mut best: Option<(DVector<f64>, f64)> = None;
    for start in starts {
        let (q, residual) = newton_from(model, target, start, None)?;
        if best.as_ref().is_none_or(|(_, r)| residual < *r) {
            best = Some((q, residual));
        }
    }
    best.ok_or_else(|| ControllerError::InvalidParameter {
        name: "starts".into(),
        problem: "no start given".into(),
    })
}

/// Whether the Newton steps of [`inverse_kinematics`] from `start` bring the tip
/// within `tolerance` of `target` (position error in m plus orientation error in rad).
/// They stop as soon as they do: a reach check needs no 1e-12 solution, and the steps
/// halve the error each time, so that is about 30 steps fewer per pose. (The full
/// solve judges its last step only; the two differ only if the error grows again
/// after coming within the tolerance, at the joint limits.)
pub fn reaches(
    model: &RobotModel,
    target: &Isometry3<f64>,
    start: &DVector<f64>,
    tolerance: f64,
) -> Result<bool> {
    let (_, residual) = newton_from(model, target, start, Some(tolerance))?;
    Ok(residual <= tolerance)
}

/// Position error in m plus orientation error in rad of the tip at `x` from `target`.
fn pose_residual(x: &Isometry3<f64>, target: &Isometry3<f64>) -> f64 {
    (x.translation.vector - target.translation.vector).norm()
        + x.rotation.angle_to(&target.rotation)
}

/// Damped Newton steps from `start` until converged, stalled, or (with `good_enough`)
/// within that residual; the configuration reached and its residual.
fn newton_from(
    model: &RobotModel,
    target: &Isometry3<f64>,
    start: &DVector<f64>,
    good_enough: Option<f64>,
) -> Result<(DVector<f64>, f64)> {
    // Newton converges in a handful of steps; an unreachable pose stalls at the joint
    // limits. Both end the iteration long before the cap (the supervisor asks this for
    // three poses before every bunch).
    const MAX_STEPS: usize = 300;
    const CONVERGED_ERROR: f64 = 1e-12;
    const STALLED_STEP: f64 = 1e-13;
    let mut q = start.clone();
    for _ in 0..MAX_STEPS {
        let k = Kinematics::new(model, &q)?;
        let x = k.x_be();
        if let Some(enough) = good_enough {
            let residual = pose_residual(x, target);
            if residual <= enough {
                return Ok((q, residual));
            }
        }
        let mut e = nalgebra::DVector::zeros(6);
        e.rows_mut(0, 3)
            .copy_from(&(target.translation.vector - x.translation.vector));
        let rot = crate::spatial::orientation_error(&x.rotation, &target.rotation);
        e.rows_mut(3, 3).copy_from(&(-2.0 * rot));
        if e.norm() < CONVERGED_ERROR {
            break;
        }
        let j = nalgebra::DMatrix::from_column_slice(6, model.dof(), k.j_be().as_slice());
        let before = q.clone();
        q += crate::linalg::JacobiSvd::new(&j).solve(&(e * 0.5), 1e-6);
        for (i, l) in model.limits().iter().enumerate() {
            let margin = if l.position_max - l.position_min > 2e-3 {
                1e-3
            } else {
                0.0
            };
            q[i] = q[i].clamp(l.position_min + margin, l.position_max - margin);
        }
        if (&q - &before).amax() < STALLED_STEP {
            break;
        }
    }
    let residual = pose_residual(Kinematics::new(model, &q)?.x_be(), target);
    Ok((q, residual))
}
