//! How the real person differs from the arm the on-board estimator models (eq. 13
//! assumes segment lengths, an arm hanging straight down at t0, a fixed shoulder and
//! the operator's heading). The defaults are a few centimetres and a few degrees, as
//! between a real operator and a nominal model; `BodyMismatch::none()` is the exact
//! person of the paper's derivation.

use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};

/// The person's departures from the estimator's model (the scenario file's
/// `[operator.body]`; the real segment lengths are `[operator.arm]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct BodyMismatch {
    /// The rest pose (t0) is not straight down: the upper arm is pitched forward by
    /// this much, deg (default 4).
    pub rest_upper_pitch_deg: f64,
    /// ... and the elbow bent by this much, deg (default 8).
    pub rest_elbow_deg: f64,
    /// Elbow swivel about the shoulder–wrist axis (the elbow drops outward), rad
    /// (default 0.25).
    pub swivel_rad: f64,
    /// The shoulder follows the hand by this fraction of its displacement (the trunk
    /// leans into a reach; the IMUs on the arm do not see it; default 0.1).
    pub shoulder_follow: f64,
    /// The person's heading toward the robot differs from the estimator's
    /// `[estimator.arm].heading_rad` by this much, deg (default 3).
    pub heading_error_deg: f64,
}

impl Default for BodyMismatch {
    fn default() -> Self {
        Self {
            rest_upper_pitch_deg: 4.0,
            rest_elbow_deg: 8.0,
            swivel_rad: 0.25,
            shoulder_follow: 0.1,
            heading_error_deg: 3.0,
        }
    }
}

impl BodyMismatch {
    /// The person of eq. 13's derivation: hanging straight at t0, no swivel, a fixed
    /// shoulder, the heading the estimator assumes.
    pub fn none() -> Self {
        Self {
            rest_upper_pitch_deg: 0.0,
            rest_elbow_deg: 0.0,
            swivel_rad: 0.0,
            shoulder_follow: 0.0,
            heading_error_deg: 0.0,
        }
    }

    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.within(
            "rest_upper_pitch_deg",
            self.rest_upper_pitch_deg,
            -45.0,
            45.0,
        );
        c.within("rest_elbow_deg", self.rest_elbow_deg, 0.0, 90.0);
        c.finite("swivel_rad", &[self.swivel_rad]);
        c.within("shoulder_follow", self.shoulder_follow, 0.0, 0.9);
        c.within("heading_error_deg", self.heading_error_deg, -45.0, 45.0);
        c.finish()
    }
}
