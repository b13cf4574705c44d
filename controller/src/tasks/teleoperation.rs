//! Teleoperation position task (paper sec. IV-B and V): the operator's hand offset moves
//! the TCP position; orientation is left to lower-priority tasks (camera centring).
//!
//! Rows: `J_v q̇ = sat(v_ff + k (p_ref − p), v_max)` — a first-order closed loop on the
//! TCP position with the reference's feed-forward velocity, its speed bounded so that a
//! sudden jump of the operator's hand cannot command a violent motion.

use nalgebra::{DMatrix, DVector, Vector3};

use super::{require_positive, saturate, Task};
use crate::error::Result;
use crate::hqp::Rows;
use crate::kinematics::Kinematics;

/// TCP position tracking for teleoperation: 3 equality rows.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopPositionTask {
    gain: f64,
    max_speed: f64,
    weight: f64,
}

/// Reference for [`TeleopPositionTask`], in B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopInput {
    /// Where the TCP should be: anchor + operator offset.
    pub position: Vector3<f64>,
    /// Feed-forward velocity of that point (the rate of the operator offset).
    pub velocity: Vector3<f64>,
}

impl TeleopPositionTask {
    /// Closed-loop gain `gain` (1/s), speed cap `max_speed` (m/s), slack weight `weight`.
    pub fn new(gain: f64, max_speed: f64, weight: f64) -> Result<Self> {
        require_positive(
            "teleoperation",
            &[("gain", gain), ("max_speed", max_speed), ("weight", weight)],
        )?;
        Ok(Self {
            gain,
            max_speed,
            weight,
        })
    }

    /// The TCP velocity these rows command.
    pub fn commanded_velocity(&self, kinematics: &Kinematics, input: &TeleopInput) -> Vector3<f64> {
        let p = kinematics.x_be().translation.vector;
        saturate(
            input.velocity + self.gain * (input.position - p),
            self.max_speed,
        )
    }
}

impl Task for TeleopPositionTask {
    type Input<'a> = TeleopInput;

    fn dim(&self) -> usize {
        3
    }

    fn update(&self, kinematics: &Kinematics, input: TeleopInput) -> Rows {
        let v = self.commanded_velocity(kinematics, &input);
        let j = kinematics.j_be();
        Rows::equality(
            DMatrix::from_fn(3, j.ncols(), |r, c| j[(r, c)]),
            DVector::from_column_slice(v.as_slice()),
            DVector::from_element(3, self.weight),
        )
    }
}
