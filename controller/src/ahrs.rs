//! Attitude and heading of one 9-axis IMU: an explicit complementary filter (Mahony et
//! al. 2008) with gyro-bias estimation. R̂ is IMU body → earth; the earth frame is
//! x east, y north, z up; quaternions are Hamilton (w, x, y, z).
//!
//! ```text
//! û    = R̂ᵀ e_z                                    (estimated up, body frame)
//! e    = w_a · â × û + k_m · sin(ψ̃) û                (measured vs. predicted directions, body frame)
//! ḃ    = −k_i e                                      (gyro bias)
//! q̇    = ½ q ⊗ (ω − b̂ + k_p e)                      (k_p_rest at rest)
//! ```
//!
//! with â, m̂ the normalised accelerometer and magnetometer readings and ψ̃ the angle
//! from north of the field's horizontal part as the estimate sees it (R̂ m̂). Five
//! additions to the textbook filter, each for what a strapped-on
//! MEMS IMU sees on a moving arm (without them it misses 1° RMS on the reference
//! recordings of `sim::operator::reference`, with them it meets it; docs/OUTPUTS.md):
//!
//! * **Start-up alignment.** For `startup_s` after the first sample the filter does not
//!   correct: it averages the accelerometer and magnetometer readings, each turned
//!   into the first sample's frame by the integrated gyro, and its attitude is the
//!   TRIAD of the two means, carried to the present by the gyro. One sample would do
//!   (and did, with a gain ramp), but a tremor tilts it: 0.6 rad for a 0.6 g tremor at
//!   the hand, which the magnetometer's dip turns into a radian of heading that a
//!   moving-arm gain takes many seconds to undo, learning a false gyro bias meanwhile.
//!   The bias integral waits for the end of the alignment, and the gyro is carried
//!   with no bias removed (a 0.01 rad/s turn-on bias costs 5 mrad over 0.5 s, which
//!   the corrections then remove).
//! * **Bias learnt at rest.** A turn-on gyro bias of 0.5 °/s left to the integral
//!   (time constant k_p/k_i = 25 s) costs degrees for half a minute. When the IMU
//!   rests — its smoothed gyro steady, near the bias estimate, ‖a‖ ≈ g, for
//!   `rest_min_s` — the gyro reads its bias (tremor averages out): the estimate follows
//!   it with time constant `bias_rest_s`, and k_p rises to `k_p_rest`. Once learnt, a
//!   rest must read within `rest_rate_learnt_rad_s` of it, so a slow turn is not taken
//!   for a bias.
//! * **Accelerometer trust.** Arm accelerations make the accelerometer a disturbed
//!   gravity reference: its weight w_a falls linearly from 1 at d = 0 to 0 at
//!   d = `accel_gate_m_s2`, where d is |‖a‖ − g| smoothed over
//!   `accel_trust_smoothing_s`. Smoothed, because a tremor swings the hand on an arc:
//!   ‖a‖ and the reading's tilt then oscillate in phase, and a weight that follows ‖a‖
//!   sample by sample averages the tilts unevenly (0.03–0.17 rad of bias for a 0.6 g,
//!   9 Hz tremor at the hand; 0.007–0.024 rad with the smoothed weight).
//! * **Heading-only magnetometer.** The magnetometer's error is the heading error
//!   about the estimated vertical, not Mahony's m̂ × R̂ᵀb: that cross product also
//!   tilts the estimate while the heading is far off, which a strong tremor's tilted
//!   first sample makes it (a radian, for 0.6 g at the hand), and it weakens the
//!   heading correction by cos²(dip).
//! * **Each sample's own dt**, so irregular rates are integrated as they came.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::error::{ControllerError, Result};
use crate::params::{Checker, ParamError};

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

/// Gains of the complementary filter (the scenario file's `[estimator.ahrs]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct AhrsGains {
    /// Proportional correction gain k_p, rad/s per unit error (default 0.5: arm motion
    /// accelerates the IMUs, so the gyro must carry the short term).
    pub k_p: f64,
    /// Integral (gyro-bias) gain k_i, rad/s² per unit error (default 0.02).
    pub k_i: f64,
    /// Relative weight of the magnetometer error k_m (default 1).
    pub k_m: f64,
    /// Whether the magnetometer corrects heading only (default true; false: Mahony's
    /// m̂ × R̂ᵀb, the textbook filter's).
    pub heading_only_magnetometer: bool,
    /// Length of the start-up alignment, s after the first sample (default 0.5; 0:
    /// the first sample's attitude).
    pub startup_s: f64,
    /// The accelerometer's weight is 0 from this distance of ‖a‖ to g on, m/s²
    /// (default 3; 0: always trusted).
    pub accel_gate_m_s2: f64,
    /// Time constant of the smoothing of |‖a‖ − g| that sets the accelerometer's
    /// weight, s (default 0.2: two periods of a 9 Hz tremor, under an arm move's).
    pub accel_trust_smoothing_s: f64,
    /// Gravity, for the accelerometer gate and the rest detector, m/s² (default 9.81).
    pub gravity_m_s2: f64,
    /// At rest the accelerometer is a clean reference: proportional gain then, rad/s
    /// per unit error (default 2).
    pub k_p_rest: f64,
    /// At rest the gyro reads its bias (a person's tremor averages out): the bias
    /// estimate follows the gyro with this time constant then, s (default 1).
    pub bias_rest_s: f64,
    /// Rest: the gyro, smoothed over `rest_smoothing_s`, stays within this of its
    /// mean over `rest_min_s`, rad/s (default 0.02) ...
    pub rest_gyro_rad_s: f64,
    /// Time constant of that smoothing, s (default 0.05: a 9 Hz tremor is damped,
    /// the turn of a reach is not).
    pub rest_smoothing_s: f64,
    /// ... that mean within this of the bias estimate (the IMU does not turn), rad/s
    /// (default 0.05 ≈ 3 °/s: a turn-on bias fits) ...
    pub rest_rate_rad_s: f64,
    /// ... or within this once the bias has been learnt (3 `bias_rest_s` of rest),
    /// rad/s (default 0.01: a slow turn is not taken for a bias) ...
    pub rest_rate_learnt_rad_s: f64,
    /// ... ‖a‖ within this of g, m/s² (default 0.5) ...
    pub rest_accel_m_s2: f64,
    /// ... for at least this long, s (default 0.3; `inf`: never at rest).
    pub rest_min_s: f64,
}

impl Default for AhrsGains {
    fn default() -> Self {
        Self {
            k_p: 0.5,
            k_i: 0.02,
            k_m: 1.0,
            heading_only_magnetometer: true,
            startup_s: 0.5,
            accel_gate_m_s2: 3.0,
            accel_trust_smoothing_s: 0.2,
            gravity_m_s2: 9.81,
            k_p_rest: 2.0,
            bias_rest_s: 1.0,
            rest_gyro_rad_s: 0.02,
            rest_smoothing_s: 0.05,
            rest_rate_rad_s: 0.05,
            rest_rate_learnt_rad_s: 0.01,
            rest_accel_m_s2: 0.5,
            rest_min_s: 0.3,
        }
    }
}

impl AhrsGains {
    /// The textbook filter: constant gains from the first sample, the accelerometer
    /// always trusted, no rest detection, Mahony's magnetometer error.
    pub fn plain(k_p: f64, k_i: f64, k_m: f64) -> Self {
        Self {
            k_p,
            k_i,
            k_m,
            heading_only_magnetometer: false,
            startup_s: 0.0,
            accel_gate_m_s2: 0.0,
            k_p_rest: k_p,
            rest_min_s: f64::INFINITY,
            ..Self::default()
        }
    }

    /// Range checks; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), ParamError> {
        let mut c = Checker::new();
        for (key, v) in [
            ("k_p", self.k_p),
            ("k_i", self.k_i),
            ("k_m", self.k_m),
            ("startup_s", self.startup_s),
            ("accel_gate_m_s2", self.accel_gate_m_s2),
            ("k_p_rest", self.k_p_rest),
            ("rest_gyro_rad_s", self.rest_gyro_rad_s),
            ("rest_rate_rad_s", self.rest_rate_rad_s),
            ("rest_rate_learnt_rad_s", self.rest_rate_learnt_rad_s),
            ("rest_accel_m_s2", self.rest_accel_m_s2),
        ] {
            c.non_negative(key, v);
        }
        c.positive("bias_rest_s", self.bias_rest_s);
        c.non_negative("accel_trust_smoothing_s", self.accel_trust_smoothing_s);
        c.positive("rest_smoothing_s", self.rest_smoothing_s);
        // Infinite: never at rest.
        if self.rest_min_s.is_nan() || self.rest_min_s < 0.0 {
            c.fail(
                "rest_min_s",
                format!("{} must be a number ≥ 0", self.rest_min_s),
            );
        }
        c.positive("gravity_m_s2", self.gravity_m_s2);
        c.finish()
    }

    /// The accelerometer's weight for a smoothed distance `disturbance_m_s2` of ‖a‖
    /// to g.
    fn accel_weight(&self, disturbance_m_s2: f64) -> f64 {
        if self.accel_gate_m_s2 == 0.0 {
            return 1.0;
        }
        (1.0 - disturbance_m_s2 / self.accel_gate_m_s2).max(0.0)
    }
}

/// Attitude and heading estimator of one IMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Ahrs {
    gains: AhrsGains,
    orientation: Option<UnitQuaternion<f64>>,
    gyro_bias: Vector3<f64>,
    /// Time since the first sample while the alignment runs, s.
    elapsed_s: f64,
    /// |‖a‖ − g|, smoothed (sets the accelerometer's weight), m/s².
    accel_disturbance_m_s2: f64,
    /// While the start-up alignment runs.
    alignment: Option<Alignment>,
    rest: RestDetector,
}

/// The start-up alignment's state (module doc).
#[derive(Debug, Clone, PartialEq)]
struct Alignment {
    /// The body's rotation since the first sample (body now → body then), from the
    /// gyro.
    to_first: UnitQuaternion<f64>,
    /// Sums of the accelerometer and magnetometer readings in the first sample's frame.
    accel_sum: Vector3<f64>,
    mag_sum: Vector3<f64>,
}

impl Alignment {
    /// Adds a sample taken `dt_s` after the previous one; the attitude now.
    fn add(&mut self, sample: &ImuSample, dt_s: f64) -> Result<UnitQuaternion<f64>> {
        self.to_first *= UnitQuaternion::from_scaled_axis(sample.gyro * dt_s);
        self.accel_sum += self.to_first * sample.accel;
        self.mag_sum += self.to_first * sample.mag;
        let mean = |sum: &Vector3<f64>, what: &str| {
            sum.try_normalize(1e-12)
                .ok_or_else(|| invalid(&format!("the start-up's mean {what} is zero")))
        };
        let first = attitude_from_vectors(
            &mean(&self.accel_sum, "acceleration")?,
            &mean(&self.mag_sum, "field")?,
        )?;
        Ok(first * self.to_first)
    }
}

/// Whether the IMU rests: its gyro steady (no angular acceleration to disturb the
/// accelerometer) and ‖a‖ ≈ g, for a while.
#[derive(Debug, Clone, PartialEq)]
struct RestDetector {
    /// The gyro smoothed over `rest_smoothing_s` and its mean over `rest_min_s`
    /// (exponential), rad/s.
    gyro_smooth_and_mean: Option<(Vector3<f64>, Vector3<f64>)>,
    /// How long the conditions have held, s.
    held_s: f64,
    /// Time at rest so far, s (the bias is learnt after 3 `bias_rest_s` of it).
    rested_s: f64,
}

impl RestDetector {
    /// Feeds one sample; whether the IMU has rested for `rest_min_s`.
    fn update(
        &mut self,
        gains: &AhrsGains,
        sample: &ImuSample,
        bias: &Vector3<f64>,
        dt_s: f64,
    ) -> bool {
        let (smooth, mean) = self
            .gyro_smooth_and_mean
            .get_or_insert((sample.gyro, sample.gyro));
        let blend = |tau_s: f64| (dt_s / tau_s.max(dt_s)).min(1.0);
        *smooth += (sample.gyro - *smooth) * blend(gains.rest_smoothing_s);
        *mean += (*smooth - *mean) * blend(gains.rest_min_s);
        // Three time constants: the bias is 95 % learnt.
        let rate_tolerance = if self.rested_s >= 3.0 * gains.bias_rest_s {
            gains.rest_rate_learnt_rad_s
        } else {
            gains.rest_rate_rad_s
        };
        let steady = (*smooth - *mean).norm() <= gains.rest_gyro_rad_s
            && (*mean - bias).norm() <= rate_tolerance;
        let at_g = (sample.accel.norm() - gains.gravity_m_s2).abs() <= gains.rest_accel_m_s2;
        self.held_s = if steady && at_g {
            self.held_s + dt_s
        } else {
            0.0
        };
        let resting = self.held_s >= gains.rest_min_s;
        if resting {
            self.rested_s += dt_s;
        }
        resting
    }
}

impl Ahrs {
    /// A filter that initialises on its first sample.
    pub fn new(gains: AhrsGains) -> Self {
        Self {
            gains,
            orientation: None,
            gyro_bias: Vector3::zeros(),
            elapsed_s: 0.0,
            accel_disturbance_m_s2: 0.0,
            alignment: None,
            rest: RestDetector {
                gyro_smooth_and_mean: None,
                held_s: 0.0,
                rested_s: 0.0,
            },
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

    /// The gains it runs with.
    pub fn gains(&self) -> &AhrsGains {
        &self.gains
    }

    /// Processes one sample taken `dt_s` after the previous one (ignored on the first).
    pub fn update(&mut self, sample: &ImuSample, dt_s: f64) -> Result<UnitQuaternion<f64>> {
        let a = sample
            .accel
            .try_normalize(1e-9)
            .ok_or_else(|| invalid("accelerometer reads zero"))?;
        let m = sample
            .mag
            .try_normalize(1e-12)
            .ok_or_else(|| invalid("magnetometer reads zero"))?;
        for (what, v) in [
            ("gyro", &sample.gyro),
            ("accelerometer", &sample.accel),
            ("magnetometer", &sample.mag),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(invalid(&format!("non-finite {what} sample")));
            }
        }
        let disturbance_m_s2 = (sample.accel.norm() - self.gains.gravity_m_s2).abs();
        let Some(q) = self.orientation else {
            let q0 = attitude_from_vectors(&a, &m)?;
            self.orientation = Some(q0);
            self.accel_disturbance_m_s2 = disturbance_m_s2;
            if self.gains.startup_s > 0.0 {
                self.alignment = Some(Alignment {
                    to_first: UnitQuaternion::identity(),
                    accel_sum: sample.accel,
                    mag_sum: sample.mag,
                });
            }
            return Ok(q0);
        };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(invalid("time step must be a finite number > 0"));
        }
        let smoothing = (dt_s / self.gains.accel_trust_smoothing_s.max(dt_s)).min(1.0);
        self.accel_disturbance_m_s2 += (disturbance_m_s2 - self.accel_disturbance_m_s2) * smoothing;
        if let Some(mut alignment) = self.alignment.take() {
            self.elapsed_s += dt_s;
            let now = alignment.add(sample, dt_s);
            // It ends on time even if this last sample's mean is degenerate.
            if self.elapsed_s < self.gains.startup_s {
                self.alignment = Some(alignment);
            }
            let now = now?;
            self.orientation = Some(now);
            return Ok(now);
        }
        // The rest detector starts with the corrections (its time at rest would
        // otherwise count the alignment, when no bias is learnt).
        let resting = self.rest.update(&self.gains, sample, &self.gyro_bias, dt_s);
        let e = self.direction_error(&q, &a, &m, self.accel_disturbance_m_s2);
        let (k_p, k_i) = self.gains_now(resting);
        self.gyro_bias -= k_i * e * dt_s;
        if resting {
            let blend = (dt_s / self.gains.bias_rest_s).min(1.0);
            self.gyro_bias += (sample.gyro - self.gyro_bias) * blend;
        }
        let omega = sample.gyro - self.gyro_bias + k_p * e;
        let next = q * UnitQuaternion::from_scaled_axis(omega * dt_s);
        self.orientation = Some(next);
        Ok(next)
    }

    /// (k_p, k_i) now: at rest k_p_rest (the bias then follows the gyro), else the
    /// moving gains.
    fn gains_now(&self, resting: bool) -> (f64, f64) {
        let g = &self.gains;
        if resting {
            (g.k_p_rest, g.k_i)
        } else {
            (g.k_p, g.k_i)
        }
    }

    /// Whether the last sample found the IMU at rest.
    pub fn at_rest(&self) -> bool {
        self.rest.held_s >= self.gains.rest_min_s
    }

    /// e: measured × predicted directions of gravity (weighted by the accelerometer's
    /// trust) and of the field's horizontal part, in the body frame.
    fn direction_error(
        &self,
        q: &UnitQuaternion<f64>,
        a: &Vector3<f64>,
        m: &Vector3<f64>,
        accel_disturbance_m_s2: f64,
    ) -> Vector3<f64> {
        let up_body = q.inverse() * Vector3::z();
        // The magnetometer corrects heading only, about the estimated vertical, by the
        // sine of the angle between the field's horizontal part (as the estimate sees
        // it) and north. Mahony's m̂ × R̂ᵀb instead has a horizontal part of order
        // sin(dip)·cos(dip)·(heading error), which tilts the estimate while the
        // heading is far off (a tremor-tilted first sample puts it a radian off), and
        // its vertical part is scaled by cos²(dip), 0.28 at a 58° dip.
        let h = q * m;
        let horizontal = (h.x * h.x + h.y * h.y).sqrt();
        let heading_error = if !self.gains.heading_only_magnetometer {
            m.cross(&(q.inverse() * Vector3::new(0.0, horizontal, h.z)))
        } else if horizontal > 1e-6 {
            up_body * (h.x / horizontal)
        } else {
            Vector3::zeros() // a vertical field says nothing of heading
        };
        self.gains.accel_weight(accel_disturbance_m_s2) * a.cross(&up_body)
            + self.gains.k_m * heading_error
    }
}

/// Runs a fresh filter over timed samples `(t_s, sample)`, each integrated over its
/// own interval. Errors name the sample (0-based) whose time does not increase or whose
/// reading is unusable.
pub fn replay(gains: AhrsGains, samples: &[(f64, ImuSample)]) -> Result<Vec<UnitQuaternion<f64>>> {
    let mut ahrs = Ahrs::new(gains);
    let mut previous_s = None;
    samples
        .iter()
        .enumerate()
        .map(|(i, (t_s, sample))| {
            let dt_s = previous_s.map_or(0.0, |p| t_s - p);
            // NaN-safe: a NaN interval is refused too.
            if previous_s.is_some() && dt_s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return Err(invalid(&format!(
                    "sample {i}: time {t_s} s does not increase"
                )));
            }
            previous_s = Some(*t_s);
            ahrs.update(sample, dt_s).map_err(|e| match e {
                ControllerError::InvalidParameter { problem, .. } => {
                    invalid(&format!("sample {i}: {problem}"))
                }
                other => other,
            })
        })
        .collect()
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
    let r_earth_to_body_t = Matrix3::from_columns(&[east, north, *up_body]);
    let body_to_earth = Rotation3::from_matrix_unchecked(r_earth_to_body_t.transpose());
    Ok(UnitQuaternion::from_rotation_matrix(&body_to_earth))
}
