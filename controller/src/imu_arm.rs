//! Operator arm from two 9-axis IMUs (paper sec. IV-B, eq. 13).
//!
//! **AHRS.** Each IMU's orientation R_i (IMU body → earth; earth frame x east, y north,
//! z up) is estimated from raw gyroscope, accelerometer and magnetometer samples by an
//! explicit complementary filter (Mahony et al. 2008) with gyro-bias estimation:
//!
//! ```text
//! e    = â × (R̂ᵀ e_z) + k_m · m̂ × (R̂ᵀ b)         (measured vs. predicted directions, body frame)
//! ḃ    = −k_i e                                      (gyro bias)
//! q̇    = ½ q ⊗ (ω − b̂ + k_p e)
//! ```
//!
//! with â, m̂ the normalised accelerometer and magnetometer readings and b the earth
//! field rotated to have no east component (so the magnetometer only corrects heading
//! and never tilt). It starts from the attitude of the first accelerometer and
//! magnetometer sample (no convergence transient).
//!
//! **Arm.** With the arm hanging straight down at t0, eq. 13 gives the wrist position
//! p_w = R̄_1 r_1 + R̄_2 r_2 with R̄_i = R_i(t0)ᵀ R_i(t) and r_i = l_i [0 1 0]ᵀ — each
//! IMU's y axis runs along its segment, pointing away from the shoulder. This module
//! evaluates the same sum in the earth frame, p_w = Σ R_i(t) R_i(t0)ᵀ (−l_i e_z): it is
//! eq. 13 rotated by R_i(t0) (the same rotation for both IMUs when they are mounted
//! alike), and gravity-aligned, so that a fixed heading (yaw) maps it into the robot
//! base. The operator offset is p_w(t) − p_w(t0).

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::error::{ControllerError, Result};

/// One raw 9-axis sample, in the IMU's body frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImuSample {
    /// Angular velocity, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force (reads +9.81 m/s² up at rest), m/s².
    pub accel: Vector3<f64>,
    /// Magnetic field, any unit (only its direction is used).
    pub mag: Vector3<f64>,
}

/// Gains of the complementary filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct AhrsGains {
    /// Proportional correction gain k_p, rad/s per unit error.
    pub k_p: f64,
    /// Integral (gyro-bias) gain k_i, rad/s² per unit error.
    pub k_i: f64,
    /// Relative weight of the magnetometer error k_m.
    pub k_m: f64,
}

impl Default for AhrsGains {
    /// Low gains: arm motion accelerates the IMUs, so the accelerometer is a noisy
    /// gravity reference and the gyro must carry the short term.
    fn default() -> Self {
        Self {
            k_p: 0.5,
            k_i: 0.02,
            k_m: 1.0,
        }
    }
}

/// Attitude and heading estimator of one IMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Ahrs {
    gains: AhrsGains,
    orientation: Option<UnitQuaternion<f64>>,
    gyro_bias: Vector3<f64>,
}

impl Ahrs {
    /// A filter that initialises on its first sample.
    pub fn new(gains: AhrsGains) -> Self {
        Self {
            gains,
            orientation: None,
            gyro_bias: Vector3::zeros(),
        }
    }

    /// The current estimate R̂ (body → earth), once a sample has arrived.
    pub fn orientation(&self) -> Option<UnitQuaternion<f64>> {
        self.orientation
    }

    /// The current gyro-bias estimate, rad/s.
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.gyro_bias
    }

    /// Processes one sample taken `dt_s` after the previous one.
    pub fn update(&mut self, sample: &ImuSample, dt_s: f64) -> Result<UnitQuaternion<f64>> {
        let a = sample
            .accel
            .try_normalize(1e-9)
            .ok_or_else(|| invalid("accelerometer reads zero"))?;
        let m = sample
            .mag
            .try_normalize(1e-12)
            .ok_or_else(|| invalid("magnetometer reads zero"))?;
        if !(dt_s.is_finite() && dt_s > 0.0) || sample.gyro.iter().any(|v| !v.is_finite()) {
            return Err(invalid("non-finite gyro sample or time step"));
        }
        let Some(q) = self.orientation else {
            let q0 = attitude_from_vectors(&a, &m)?;
            self.orientation = Some(q0);
            return Ok(q0);
        };
        let r_t = q.inverse();
        let up_body = r_t * Vector3::z();
        // Earth field as seen now, with its horizontal part turned to north: the
        // reference keeps the measured dip, so only heading is corrected.
        let h = q * m;
        let b = Vector3::new(0.0, (h.x * h.x + h.y * h.y).sqrt(), h.z);
        let mag_body = r_t * b;
        let e = a.cross(&up_body) + self.gains.k_m * m.cross(&mag_body);
        self.gyro_bias -= self.gains.k_i * e * dt_s;
        let omega = sample.gyro - self.gyro_bias + self.gains.k_p * e;
        let next = q * UnitQuaternion::from_scaled_axis(omega * dt_s);
        self.orientation = Some(next);
        Ok(next)
    }
}

fn invalid(problem: &str) -> ControllerError {
    ControllerError::InvalidParameter {
        name: "IMU sample".into(),
        problem: problem.into(),
    }
}

/// The body → earth rotation whose up axis is the accelerometer's and whose north lies
/// in the plane of up and the magnetometer reading (TRIAD).
fn attitude_from_vectors(
    up_body: &Vector3<f64>,
    mag_body: &Vector3<f64>,
) -> Result<UnitQuaternion<f64>> {
    let east = mag_body
        .cross(up_body)
        .try_normalize(1e-9)
        .ok_or_else(|| invalid("magnetometer parallel to gravity"))?;
    let north = up_body.cross(&east);
    // Rows of R (earth → body transposed): body coordinates of east, north, up.
    let r_earth_to_body_t = nalgebra::Matrix3::from_columns(&[east, north, *up_body]);
    let body_to_earth = Rotation3::from_matrix_unchecked(r_earth_to_body_t.transpose());
    Ok(UnitQuaternion::from_rotation_matrix(&body_to_earth))
}

/// Geometry of the operator's arm and how its frame maps into the robot base.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ArmGeometry {
    /// Upper-arm length l_1, m (paper: 0.28).
    pub upper_arm_m: f64,
    /// Forearm length l_2, m (paper: 0.23).
    pub forearm_m: f64,
    /// Yaw of the robot base B in the earth frame, rad: B = Rz(heading)ᵀ · earth.
    pub heading_rad: f64,
}

impl Default for ArmGeometry {
    fn default() -> Self {
        Self {
            upper_arm_m: 0.28,
            forearm_m: 0.23,
            heading_rad: 0.0,
        }
    }
}

/// Eq. 13 on two AHRS filters: the operator's wrist position and hand offset.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmEstimator {
    geometry: ArmGeometry,
    upper: Ahrs,
    fore: Ahrs,
    /// R_i(t0), captured by [`ArmEstimator::calibrate`].
    reference: Option<(UnitQuaternion<f64>, UnitQuaternion<f64>)>,
}

impl ArmEstimator {
    /// An estimator with the given arm and filter gains.
    pub fn new(geometry: ArmGeometry, gains: AhrsGains) -> Result<Self> {
        for (name, v) in [
            ("upper_arm_m", geometry.upper_arm_m),
            ("forearm_m", geometry.forearm_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControllerError::InvalidParameter {
                    name: name.into(),
                    problem: format!("{v} must be > 0"),
                });
            }
        }
        Ok(Self {
            geometry,
            upper: Ahrs::new(gains),
            fore: Ahrs::new(gains),
            reference: None,
        })
    }

    /// Feeds one sample of each IMU (upper arm, forearm).
    pub fn update(&mut self, upper: &ImuSample, fore: &ImuSample, dt_s: f64) -> Result<()> {
        self.upper.update(upper, dt_s)?;
        self.fore.update(fore, dt_s)?;
        Ok(())
    }

    /// Declares "now" to be t0: the arm hangs straight down. Returns false (and keeps
    /// the previous calibration) if no sample has arrived yet.
    pub fn calibrate(&mut self) -> bool {
        match (self.upper.orientation(), self.fore.orientation()) {
            (Some(a), Some(b)) => {
                self.reference = Some((a, b));
                true
            }
            _ => false,
        }
    }

    /// Whether t0 has been set.
    pub fn is_calibrated(&self) -> bool {
        self.reference.is_some()
    }

    /// Wrist position relative to the shoulder in the earth frame (eq. 13), m.
    pub fn wrist_earth(&self) -> Option<Vector3<f64>> {
        let (r1_0, r2_0) = self.reference?;
        let (r1, r2) = (self.upper.orientation()?, self.fore.orientation()?);
        let down = -Vector3::z();
        Some(
            (r1 * r1_0.inverse()) * (down * self.geometry.upper_arm_m)
                + (r2 * r2_0.inverse()) * (down * self.geometry.forearm_m),
        )
    }

    /// The operator's hand offset p_w(t) − p_w(t0), in the robot base B, m.
    pub fn offset_base(&self) -> Option<Vector3<f64>> {
        let straight = -Vector3::z() * (self.geometry.upper_arm_m + self.geometry.forearm_m);
        let offset_earth = self.wrist_earth()? - straight;
        let earth_to_base =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -self.geometry.heading_rad);
        Some(earth_to_base * offset_earth)
    }

    /// The two filters (upper arm, forearm), for inspection.
    pub fn filters(&self) -> (&Ahrs, &Ahrs) {
        (&self.upper, &self.fore)
    }
}
