//! Per-tick kinematics: forward kinematics and the geometric Jacobian of one chain.
//!
//! The Jacobian `j_be` maps q̇ to the twist of the tip E expressed in the base frame B,
//! rows `[v; ω]` (linear velocity of E's origin, then angular velocity):
//! for a revolute joint with unit axis z_i through o_i, column i is `[z_i × (p_e − o_i); z_i]`;
//! for a prismatic joint it is `[z_i; 0]`. A mimic joint adds its column, times its
//! multiplier, to the column of the joint it follows.

use nalgebra::{DVector, Isometry3, Matrix6xX, Point3, Vector3};

use crate::error::{ControllerError, Result};
use crate::messages::{JointAtLimit, LimitSide, ReachShortfall};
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

/// What the Newton steps of inverse kinematics reached: a configuration and how far its
/// tip lies from the target.
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    /// The configuration, inside the joint limits.
    pub q: DVector<f64>,
    /// Distance of the tip from the target's position, m.
    pub position_error_m: f64,
    /// Angle between the tip's orientation and the target's, rad.
    pub angle_error_rad: f64,
}

/// A joint this close to a limit counts as at it, rad or m: the Newton steps clamp
/// 1 mm (or mrad) inside the limits, so a joint they pressed against one stops there.
const AT_LIMIT: f64 = 1.5e-3;

impl Reach {
    /// The residual the tolerances are compared with: position error in m plus
    /// orientation error in rad.
    pub fn residual(&self) -> f64 {
        self.position_error_m + self.angle_error_rad
    }

    /// The chain joints at a position limit in [`Reach::q`], in chain order (never a
    /// continuous joint: it has none).
    pub fn at_limits(&self, model: &RobotModel) -> Vec<JointAtLimit> {
        model
            .limits()
            .iter()
            .zip(model.joint_names())
            .zip(self.q.iter())
            .filter_map(|((l, name), &q)| {
                let side = if q <= l.position_min + AT_LIMIT {
                    LimitSide::Lower
                } else if q >= l.position_max - AT_LIMIT {
                    LimitSide::Upper
                } else {
                    return None;
                };
                Some(JointAtLimit {
                    joint: name.clone(),
                    side,
                    position: q,
                })
            })
            .collect()
    }

    /// This reach as the shortfall of a pose it does not get to.
    pub fn shortfall(&self, model: &RobotModel) -> ReachShortfall {
        ReachShortfall {
            position_error_m: self.position_error_m,
            angle_error_rad: self.angle_error_rad,
            at_limits: self.at_limits(model),
        }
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
    let mut best: Option<Reach> = None;
    for start in starts {
        let reach = newton_from(model, target, start, None)?;
        if best
            .as_ref()
            .is_none_or(|b| reach.residual() < b.residual())
        {
            best = Some(reach);
        }
    }
    let best = best.ok_or_else(|| ControllerError::InvalidParameter {
        name: "starts".into(),
        problem: "no start given".into(),
    })?;
    let residual = best.residual();
    Ok((best.q, residual))
}

/// Whether the Newton steps of [`inverse_kinematics`] from `start` bring the tip
/// within `tolerance` of `target` (position error in m plus orientation error in rad);
/// [`reach`] says how close they came.
pub fn reaches(
    model: &RobotModel,
    target: &Isometry3<f64>,
    start: &DVector<f64>,
    tolerance: f64,
) -> Result<bool> {
    Ok(reach(model, target, start, tolerance)?.residual() <= tolerance)
}

/// The Newton steps of [`inverse_kinematics`] from `start` towards `target`, stopped
/// as soon as they come within `tolerance` (position error in m plus orientation error
/// in rad): a reach check needs no 1e-12 solution, and the steps halve the error each
/// time, so that is about 30 steps fewer per pose. Returns the closest configuration
/// they passed through (within the tolerance when any was).
pub fn reach(
    model: &RobotModel,
    target: &Isometry3<f64>,
    start: &DVector<f64>,
    tolerance: f64,
) -> Result<Reach> {
    newton_from(model, target, start, Some(tolerance))
}

/// The tip at `x` against `target`: position error in m, orientation error in rad.
fn pose_errors(x: &Isometry3<f64>, target: &Isometry3<f64>) -> (f64, f64) {
    (
        (x.translation.vector - target.translation.vector).norm(),
        x.rotation.angle_to(&target.rotation),
    )
}

fn reach_at(q: DVector<f64>, x: &Isometry3<f64>, target: &Isometry3<f64>) -> Reach {
    let (position_error_m, angle_error_rad) = pose_errors(x, target);
    Reach {
        q,
        position_error_m,
        angle_error_rad,
    }
}

/// Damped Newton steps from `start` until converged, stalled, or (with `good_enough`)
/// within that residual. Without `good_enough`, the configuration of the last step;
/// with it, the closest one on the way.
fn newton_from(
    model: &RobotModel,
    target: &Isometry3<f64>,
    start: &DVector<f64>,
    good_enough: Option<f64>,
) -> Result<Reach> {
    // Newton converges in a handful of steps; an unreachable pose stalls at the joint
    // limits. Both end the iteration long before the cap (the supervisor asks this for
    // three poses before every bunch).
    const MAX_STEPS: usize = 300;
    const CONVERGED_ERROR: f64 = 1e-12;
    const STALLED_STEP: f64 = 1e-13;
    let mut q = start.clone();
    let mut closest: Option<Reach> = None;
    for _ in 0..MAX_STEPS {
        let k = Kinematics::new(model, &q)?;
        let x = k.x_be();
        if let Some(enough) = good_enough {
            let here = reach_at(q.clone(), x, target);
            if here.residual() <= enough {
                return Ok(here);
            }
            if closest
                .as_ref()
                .is_none_or(|c| here.residual() < c.residual())
            {
                closest = Some(here);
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
    let x = *Kinematics::new(model, &q)?.x_be();
    let last = reach_at(q, &x, target);
    Ok(match closest {
        Some(c) if c.residual() < last.residual() => c,
        _ => last,
    })
}
