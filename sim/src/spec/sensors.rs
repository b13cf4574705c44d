//! The emulated sensors' specs: the robot's pinhole RGB-D cameras, the noise of the
//! wrist F/T sensor and of the operator's IMUs.

use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};

/// Noise, bias and bandwidth of the sensor (defaults like an ATI Mini45 on a robot).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct FtNoise {
    /// White noise per force axis, N (default 0.05).
    pub force_noise_n: f64,
    /// White noise per torque axis, N·m (default 0.002).
    pub torque_noise_nm: f64,
    /// Constant force bias, N (default 0).
    pub force_bias_n: [f64; 3],
    /// Constant torque bias, N·m (default 0).
    pub torque_bias_nm: [f64; 3],
    /// First-order low-pass cut-off, Hz (default 30; ≤ 0 disables it).
    pub cutoff_hz: f64,
}

impl Default for FtNoise {
    fn default() -> Self {
        Self {
            force_noise_n: 0.05,
            torque_noise_nm: 0.002,
            force_bias_n: [0.0; 3],
            torque_bias_nm: [0.0; 3],
            cutoff_hz: 30.0,
        }
    }
}

/// Noise model of one 9-axis IMU, sampled at the control rate (100 Hz). Defaults are an
/// ICM-20948 / MPU-9250-class MEMS part after the usual user calibration (power-on
/// gyro zero-rate, six-position accelerometer, ellipsoid magnetometer): what is left is
/// the white noise of the datasheets and the residual of those calibrations.
/// docs/OUTPUTS.md (`vinebench imu-synth`) states the datasheet values behind each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ImuNoise {
    /// White noise on each gyro axis per sample, rad/s (default 0.002 ≈ 0.11 °/s: a
    /// density of 0.0115 °/s/√Hz at 100 Hz; MPU-9250 0.01, ICM-20948 0.015).
    pub gyro_noise_rad_s: f64,
    /// Standard deviation of each axis's constant turn-on bias, rad/s (default 0.01 ≈
    /// 0.57 °/s, left after a power-on zero-rate calibration; raw parts ±5 °/s).
    pub gyro_bias_rad_s: f64,
    /// Bias random walk, rad/s per √s (default 1e-4).
    pub gyro_bias_walk_rad_s: f64,
    /// White noise on each accelerometer axis, m/s² (default 0.02: 204 µg/√Hz at
    /// 100 Hz; ICM-20948 230, BMI088 175).
    pub accel_noise_m_s2: f64,
    /// Standard deviation of each accelerometer axis's constant bias, m/s² (default
    /// 0.03 ≈ 3 mg, left after a six-position calibration; raw zero-g offset ±60 mg).
    pub accel_bias_m_s2: f64,
    /// Standard deviation of each accelerometer axis's scale-factor error, as a
    /// fraction (default 0.003; raw sensitivity tolerance ±3 %).
    pub accel_scale_error: f64,
    /// White noise on each magnetometer axis, µT (default 0.5; AK09916 / AK8963 LSB
    /// 0.15 µT).
    pub mag_noise_ut: f64,
    /// Standard deviation of each magnetometer axis's hard-iron offset (a field fixed
    /// to the sensor: the strap's and the board's), µT (default 0.3, left after an
    /// ellipsoid calibration).
    pub mag_hard_iron_ut: f64,
    /// Earth magnetic field in the earth frame (x east, y north, z up), µT
    /// (default: central Italy, 47 µT with a 58° dip).
    pub magnetic_field_ut: [f64; 3],
}

impl Default for ImuNoise {
    fn default() -> Self {
        Self {
            gyro_noise_rad_s: 0.002,
            gyro_bias_rad_s: 0.01,
            gyro_bias_walk_rad_s: 1e-4,
            accel_noise_m_s2: 0.02,
            accel_bias_m_s2: 0.03,
            accel_scale_error: 0.003,
            mag_noise_ut: 0.5,
            mag_hard_iron_ut: 0.3,
            magnetic_field_ut: [0.0, 24.9, -39.9],
        }
    }
}

impl ImuNoise {
    /// No noise, bias or calibration error at all (the same earth field).
    pub fn none() -> Self {
        Self {
            gyro_noise_rad_s: 0.0,
            gyro_bias_rad_s: 0.0,
            gyro_bias_walk_rad_s: 0.0,
            accel_noise_m_s2: 0.0,
            accel_bias_m_s2: 0.0,
            accel_scale_error: 0.0,
            mag_noise_ut: 0.0,
            mag_hard_iron_ut: 0.0,
            ..Self::default()
        }
    }
}

/// A pinhole RGB-D camera on a robot frame (optical convention: z forward, x right,
/// y down); part of the robot's profile (`[robot.cameras.wrist]` in a scenario). Defaults: RealSense D435 depth stream (87° × 58°, 0.2–3 m useful range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// The robot frame the camera is (URDF link name).
    pub frame: String,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees.
    pub vfov_deg: f64,
    /// Nearest depth, m.
    pub min_range_m: f64,
    /// Farthest depth, m.
    pub max_range_m: f64,
    /// Image width for depth/segmentation frames, px.
    pub width_px: usize,
    /// Image height, px.
    pub height_px: usize,
    /// Frames per second rendered for the recording (0: only on perception queries).
    pub rate_hz: f64,
}

impl CameraSpec {
    fn with_frame(frame: &str) -> Self {
        Self {
            frame: frame.into(),
            hfov_deg: 87.0,
            vfov_deg: 58.0,
            min_range_m: 0.2,
            max_range_m: 3.0,
            width_px: 160,
            height_px: 120,
            rate_hz: 2.0,
        }
    }
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self::with_frame("right_wrist_camera")
    }
}

/// The head and wrist cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Cameras {
    /// Head camera.
    pub head: CameraSpec,
    /// Wrist camera of the harvesting arm.
    pub wrist: CameraSpec,
}

impl Default for Cameras {
    fn default() -> Self {
        Self {
            head: CameraSpec::with_frame("head_camera"),
            wrist: CameraSpec::with_frame("right_wrist_camera"),
        }
    }
}

impl CameraSpec {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        for (key, fov) in [("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)] {
            if !(fov > 1.0 && fov < 170.0) {
                c.fail(key, format!("{fov} must be between 1 and 170"));
            }
        }
        c.positive("min_range_m", self.min_range_m);
        if self.max_range_m.partial_cmp(&self.min_range_m) != Some(std::cmp::Ordering::Greater) {
            c.fail(
                "max_range_m",
                format!("{} must exceed min_range_m", self.max_range_m),
            );
        }
        if self.width_px == 0 || self.height_px == 0 || self.width_px * self.height_px > 4_000_000 {
            c.fail("width_px", "image size must be between 1 px and 4 Mpx");
        }
        c.non_negative("rate_hz", self.rate_hz);
        c.finish()
    }
}
