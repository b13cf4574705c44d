//! TCP orientation from the operator's hand in teleoperation: the hand's
//! rotation since t0, mapped into B, applied to the TCP orientation at t0.
//!
//! Rows: `J_ω q̇ = sat(−2k e, ω_max)` with e the orientation error of
//! docs/ARCHITECTURE.md §4 (vector part of o ∗ o_d⁻¹, scalar part ≥ 0; 2e is the
//! rotation vector for small errors, so k is per radian): a first-order
//! closed loop on the TCP orientation, its rate bounded so that a sudden turn of the
//! hand cannot whip the tool.

use nalgebra::{DMatrix, DVector, UnitQuaternion};

use super::{require_positive, saturate, Task};
use crate::error::Result;
use crate::hqp::Rows;
use crate::kinematics::Kinematics;
use crate::spatial::orientation_error;

/// TCP orientation tracking: 3 equality rows on the angular velocity.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationTask {
    gain: f64,
    max_rate_rad_s: f64,
    weight: f64,
}

impl OrientationTask {
    /// Closed-loop gain `gain` (1/s), rate cap `max_rate_rad_s`, slack weight `weight`.
    pub fn new(gain: f64, max_rate_rad_s: f64, weight: f64) -> Result<Self> {
        require_positive(
            "teleoperation orientation",
            &[
                ("gain", gain),
                ("max_rate_rad_s", max_rate_rad_s),
                ("weight", weight),
            ],
        )?;
        Ok(Self {
            gain,
            max_rate_rad_s,
            weight,
        })
    }

    /// The TCP angular velocity these rows command toward `desired` (B).
    pub fn commanded_rate(
        &self,
        kinematics: &Kinematics,
        desired: &UnitQuaternion<f64>,
    ) -> nalgebra::Vector3<f64> {
        let e = orientation_error(&kinematics.x_be().rotation, desired);
        saturate(-2.0 * self.gain * e, self.max_rate_rad_s)
    }
}

impl Task for OrientationTask {
    type Input<'a> = UnitQuaternion<f64>;

    fn dim(&self) -> usize {
        3
    }

    fn update(&self, kinematics: &Kinematics, desired: UnitQuaternion<f64>) -> Rows {
        let w = self.commanded_rate(kinematics, &desired);
        let j = kinematics.j_be();
        Rows::equality(
            DMatrix::from_fn(3, j.ncols(), |r, c| j[(r + 3, c)]),
            DVector::from_column_slice(w.as_slice()),
            DVector::from_element(3, self.weight),
        )
    }
}
