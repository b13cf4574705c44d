//! The operator's hand orientation and elbow swivel from a third IMU (paper
//! sec. VI): what the robot needs, besides eq. 13's hand offset, to take the TCP
//! orientation and the arm's swivel from the operator in teleoperation.
//!
//! A third AHRS runs on the hand IMU. At t0 (the moments [`ArmEstimator::calibrate`]
//! runs) the three filters' orientations are kept; then
//!
//! * the hand's turn since t0 is R_h(t) R_h(t0)ᵀ in the earth frame, mapped into B
//!   through the operator's heading: Rz(−heading) · R_h(t) R_h(t0)ᵀ · Rz(heading);
//! * the swivel is [`swivel_angle`] of eq. 13's elbow R_1 R_1(t0)ᵀ (−l_1 e_z) and
//!   wrist (+ R_2 R_2(t0)ᵀ (−l_2 e_z)) about the shoulder, against gravity (−e_z).
//!   A yaw does not change it, so it needs no heading.
//!
//! Only the public API of [`crate::imu_arm`] is used.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::Result;
use crate::imu_arm::{Ahrs, AhrsGains, ArmEstimator, ArmGeometry, ImuSample};
use crate::tasks::swivel::swivel_angle;

/// The three filters' orientations at t0: upper arm, forearm, hand.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AtT0 {
    upper: UnitQuaternion<f64>,
    fore: UnitQuaternion<f64>,
    hand: UnitQuaternion<f64>,
}

/// The hand IMU's filter and the t0 orientations of all three.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatorPose {
    hand: Ahrs,
    reference: Option<AtT0>,
}

impl OperatorPose {
    /// A hand filter with the arm filters' gains.
    pub fn new(gains: AhrsGains) -> Self {
        Self {
            hand: Ahrs::new(gains),
            reference: None,
        }
    }

    /// Feeds one hand IMU sample taken `dt_s` after the previous one.
    pub fn update(&mut self, hand: &ImuSample, dt_s: f64) -> Result<()> {
        self.hand.update(hand, dt_s)?;
        Ok(())
    }

    /// Declares "now" t0, with the arm filters of `arm`. Returns false (and keeps the
    /// previous t0) until every filter has a sample.
    pub fn calibrate(&mut self, arm: &ArmEstimator) -> bool {
        let (upper, fore) = arm.filters();
        match (
            upper.orientation(),
            fore.orientation(),
            self.hand.orientation(),
        ) {
            (Some(upper), Some(fore), Some(hand)) => {
                self.reference = Some(AtT0 { upper, fore, hand });
                true
            }
            _ => false,
        }
    }

    /// The hand filter's estimate R̂_h (IMU body → earth), once a sample has arrived.
    pub fn hand_orientation(&self) -> Option<UnitQuaternion<f64>> {
        self.hand.orientation()
    }

    /// The hand's rotation since t0 in the earth frame, R_h(t) R_h(t0)ᵀ.
    pub fn hand_turn_earth(&self) -> Option<UnitQuaternion<f64>> {
        Some(self.hand.orientation()? * self.reference?.hand.inverse())
    }

    /// The hand's rotation since t0 in the robot base B (heading of `geometry`).
    pub fn hand_turn_base(&self, geometry: &ArmGeometry) -> Option<UnitQuaternion<f64>> {
        let earth_to_base =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -geometry.heading_rad);
        Some(earth_to_base * self.hand_turn_earth()? * earth_to_base.inverse())
    }

    /// Elbow and wrist relative to the shoulder in the earth frame (eq. 13), m.
    pub fn elbow_and_wrist(
        &self,
        arm: &ArmEstimator,
        geometry: &ArmGeometry,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let t0 = self.reference?;
        let (upper, fore) = arm.filters();
        let down = -Vector3::z();
        let elbow = (upper.orientation()? * t0.upper.inverse()) * (down * geometry.upper_arm_m);
        let wrist = elbow + (fore.orientation()? * t0.fore.inverse()) * (down * geometry.forearm_m);
        Some((elbow, wrist))
    }

    /// The operator's swivel, rad: `None` before t0 or with the arm straighter than
    /// `min_bend_rad`.
    pub fn swivel_rad(
        &self,
        arm: &ArmEstimator,
        geometry: &ArmGeometry,
        min_bend_rad: f64,
    ) -> Option<f64> {
        let (elbow, wrist) = self.elbow_and_wrist(arm, geometry)?;
        swivel_angle(
            &Vector3::zeros(),
            &elbow,
            &wrist,
            &-Vector3::z(),
            min_bend_rad,
        )
    }
}
