//! Attitude and heading of one 9-axis IMU. R̂ is IMU body → earth; the earth frame is
//! x east, y north, z up; quaternions are Hamilton (w, x, y, z).
//!
//! The on-board filter follows the method of Laidig & Seel (VQF, Information Fusion 91,
//! 2023), in its own code: the estimate is split into three parts,
//!
//! ```text
//! R̂ = Rz(δ) · Q_inc · Q_gyr
//! Q_gyr : body → I       the gyro alone, bias removed (I: an almost-inertial frame)
//! Q_inc : I → E'         tilt correction: takes the low-passed accelerometer, in I, to up
//! δ     : E' → earth     heading about up, from the magnetometer
//! ```
//!
//! and each part sees only what it can trust:
//!
//! * **Accelerometer low-passed in I.** Gravity is constant in I (up to the slow drift
//!   of the gyro), the arm's accelerations average out: a second-order low pass
//!   (two first-order stages of `accel_tau_s`/2) of the specific force in I, and Q_inc
//!   turns that direction fully to up each sample. A fast translation or a tap moves
//!   the low-passed vector little, where a complementary filter on the raw reading
//!   either tilts or, gated, goes blind. (`accel_reject_m_s2` can leave out readings
//!   far from g; off by default, as a norm gate biases the mean of brisk moves.)
//!   For the first `accel_tau_s` the stages are running means (start-up alignment on
//!   the mean reading, carried by the gyro).
//! * **Gyro bias in motion and at rest.** Q_inc's and δ's corrections are what the
//!   gyro got wrong: turned into the body frame and divided by `bias_motion_s` they
//!   move the bias estimate (δ's only while the field is the earth's; not in the
//!   start's running means, which align rather than correct). At rest — the gyro, smoothed over `rest_smoothing_s`, steady near the
//!   bias estimate and ‖a‖ ≈ g, for `rest_min_s` — the gyro reads its bias (a tremor
//!   averages out) and the estimate follows it with time constant `bias_rest_s`.
//!   Once learnt, a rest must read within `rest_rate_learnt_rad_s` of it, so a slow
//!   turn is not taken for a bias.
//! * **Magnetometer for heading only, and only when the field is the earth's.** The
//!   field in E' gives δ (the angle of its horizontal part from north) with time
//!   constant `mag_tau_s`; it cannot tilt the estimate. The field's norm and dip
//!   (smoothed over `mag_smoothing_s`) are compared with a reference learnt while
//!   undisturbed (time constant `mag_ref_tau_s`): off by more than
//!   `mag_norm_tolerance` (relative) or `mag_dip_tolerance_rad`, the field is
//!   disturbed (steel, a magnet) and δ is held while the gyro carries the heading.
//!   When the field is back, δ converges again at the same rate: no jump. A new
//!   field that stays steady for `mag_new_s` while the IMU turns faster than
//!   `mag_new_min_rate_rad_s` (so it is homogeneous, not a magnet the IMU rests
//!   next to) becomes the reference; after `mag_reject_max_s` of disturbance the
//!   heading is corrected anyway (a gyro alone drifts without bound).
//! * **Each sample's own dt**, so irregular rates are integrated as they came.
//!
//! `textbook` is the baseline: Mahony et al. (2008), the explicit complementary filter
//! with constant gains k_p, k_i, k_m, started on the first sample's TRIAD:
//!
//! ```text
//! e = â × R̂ᵀ e_z + k_m · m̂ × R̂ᵀ b        (b: the field's direction as the estimate sees it)
//! ḃ = −k_i e,   q̇ = ½ q ⊗ (ω − b̂ + k_p e)
//! ```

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
    /// Magnetic field, any unit (its direction gives heading; its norm and dip,
    /// against a learnt reference, tell a disturbed field).
    pub mag: Vector3<f64>,
}

/// Parameters of the filter (the scenario file's `[estimator.ahrs]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct AhrsGains {
    /// Time constant of the accelerometer's low pass in the almost-inertial frame, s
    /// (default 3: arm and hand accelerations average out, the gyro's drift does not
    /// build up).
    pub accel_tau_s: f64,
    /// A reading farther than this from g is left out of the low pass, m/s²
    /// (default `inf`: none. A gate does not tell a knock from a brisk move: BROAD's
    /// fast translations read up to 9 g, and a gate at 2 g, leaving out one side of
    /// their swings, took the mean error over its 30 trials from 2.15° to 6.75°.)
    pub accel_reject_m_s2: f64,
    /// Time constant of the heading correction from the magnetometer, s (default 15:
    /// a slow heading rides out what the disturbance test lets through).
    pub mag_tau_s: f64,
    /// Time constant of the gyro bias learnt in motion from the tilt and heading
    /// corrections, s (default 300: slow, as what they see in motion is mostly the
    /// arm's accelerations; `inf`: not learnt in motion).
    pub bias_motion_s: f64,
    /// Largest gyro bias the estimate takes, rad/s (default 0.1 ≈ 6 °/s).
    pub bias_max_rad_s: f64,
    /// The field is disturbed when its norm differs from the reference's by more than
    /// this fraction of it (default 0.1).
    pub mag_norm_tolerance: f64,
    /// ... or its dip differs by more than this, rad (default 0.175 ≈ 10°).
    pub mag_dip_tolerance_rad: f64,
    /// Time constant of the smoothing of the field's norm and dip before that test, s
    /// (default 0.05).
    pub mag_smoothing_s: f64,
    /// Time constant with which the reference norm and dip follow an undisturbed
    /// field, s (default 20).
    pub mag_ref_tau_s: f64,
    /// A new field steady this long while the IMU turns becomes the reference, s
    /// (default 20).
    pub mag_new_s: f64,
    /// ... turning at least this fast, rad/s (default 0.35 ≈ 20 °/s).
    pub mag_new_min_rate_rad_s: f64,
    /// After this long disturbed the heading is corrected anyway, s (default 60).
    pub mag_reject_max_s: f64,
    /// Gravity, for the rest detector, m/s² (default 9.81).
    pub gravity_m_s2: f64,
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
    /// The textbook filter instead (Mahony et al. 2008 with k_p, k_i, k_m; default
    /// false): the baseline `imu-replay --plain` runs.
    pub textbook: bool,
    /// The textbook filter's proportional gain k_p, rad/s per unit error (default 0.5).
    pub k_p: f64,
    /// The textbook filter's integral (gyro-bias) gain k_i, rad/s² per unit error
    /// (default 0.02).
    pub k_i: f64,
    /// The textbook filter's relative weight of the magnetometer error k_m (default 1).
    pub k_m: f64,
}

impl Default for AhrsGains {
    fn default() -> Self {
        Self {
            accel_tau_s: 3.0,
            accel_reject_m_s2: f64::INFINITY,
            mag_tau_s: 15.0,
            bias_motion_s: 300.0,
            bias_max_rad_s: 0.1,
            mag_norm_tolerance: 0.1,
            mag_dip_tolerance_rad: 10f64.to_radians(),
            mag_smoothing_s: 0.05,
            mag_ref_tau_s: 20.0,
            mag_new_s: 20.0,
            mag_new_min_rate_rad_s: 20f64.to_radians(),
            mag_reject_max_s: 60.0,
            gravity_m_s2: 9.81,
            bias_rest_s: 1.0,
            rest_gyro_rad_s: 0.02,
            rest_smoothing_s: 0.05,
            rest_rate_rad_s: 0.05,
            rest_rate_learnt_rad_s: 0.01,
            rest_accel_m_s2: 0.5,
            rest_min_s: 0.3,
            textbook: false,
            k_p: 0.5,
            k_i: 0.02,
            k_m: 1.0,
        }
    }
}

impl AhrsGains {
    /// The textbook filter: Mahony's with constant gains from the first sample.
    pub fn plain(k_p: f64, k_i: f64, k_m: f64) -> Self {
        Self {
            textbook: true,
            k_p,
            k_i,
            k_m,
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
            ("bias_max_rad_s", self.bias_max_rad_s),
            ("mag_norm_tolerance", self.mag_norm_tolerance),
            ("mag_dip_tolerance_rad", self.mag_dip_tolerance_rad),
            ("mag_new_min_rate_rad_s", self.mag_new_min_rate_rad_s),
            ("rest_gyro_rad_s", self.rest_gyro_rad_s),
            ("rest_rate_rad_s", self.rest_rate_rad_s),
            ("rest_rate_learnt_rad_s", self.rest_rate_learnt_rad_s),
            ("rest_accel_m_s2", self.rest_accel_m_s2),
        ] {
            c.non_negative(key, v);
        }
        for (key, v) in [
            ("accel_tau_s", self.accel_tau_s),
            ("mag_tau_s", self.mag_tau_s),
            ("mag_smoothing_s", self.mag_smoothing_s),
            ("mag_ref_tau_s", self.mag_ref_tau_s),
            ("mag_new_s", self.mag_new_s),
            ("mag_reject_max_s", self.mag_reject_max_s),
            ("bias_rest_s", self.bias_rest_s),
            ("rest_smoothing_s", self.rest_smoothing_s),
            ("gravity_m_s2", self.gravity_m_s2),
        ] {
            c.positive(key, v);
        }
        // Infinite: never at rest, no bias learnt in motion.
        if self.rest_min_s.is_nan() || self.rest_min_s < 0.0 {
            c.fail(
                "rest_min_s",
                format!("{} must be a number ≥ 0", self.rest_min_s),
            );
        }
        if self.accel_reject_m_s2.is_nan() || self.accel_reject_m_s2 <= 0.0 {
            c.fail(
                "accel_reject_m_s2",
                format!("{} must be a number > 0", self.accel_reject_m_s2),
            );
        }
        if self.bias_motion_s.is_nan() || self.bias_motion_s <= 0.0 {
            c.fail(
                "bias_motion_s",
                format!("{} must be a number > 0", self.bias_motion_s),
            );
        }
        c.finish()
    }
}

/// The gain of a first-order low pass of time constant `tau_s` over `dt_s`, or of a
/// running mean if that is larger (the first samples: `n` of them so far).
fn blend(dt_s: f64, tau_s: f64, n: u64) -> f64 {
    let low_pass = 1.0 - (-dt_s / tau_s).exp();
    low_pass.max(1.0 / n.max(1) as f64)
}

/// Attitude and heading estimator of one IMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Ahrs {
    gains: AhrsGains,
    orientation: Option<UnitQuaternion<f64>>,
    gyro_bias: Vector3<f64>,
    /// The on-board filter's parts (module doc), once a sample has arrived.
    parts: Option<Parts>,
    rest: RestDetector,
}

/// R̂ = Rz(δ) · Q_inc · Q_gyr and what each part filters (module doc).
#[derive(Debug, Clone, PartialEq)]
struct Parts {
    /// Body → I, the gyro alone.
    q_gyr: UnitQuaternion<f64>,
    /// I → E', the tilt correction.
    q_inc: UnitQuaternion<f64>,
    /// E' → earth about up, rad.
    heading_rad: f64,
    /// The two low-pass stages of the specific force in I, m/s².
    accel_stages: [Vector3<f64>; 2],
    /// Samples so far (running means at the start).
    samples: u64,
    mag: MagState,
}

/// What the filter knows of the magnetic field.
#[derive(Debug, Clone, PartialEq)]
struct MagState {
    /// The field's norm and dip (rad, positive down), smoothed.
    norm_dip: (f64, f64),
    /// The undisturbed field's norm and dip.
    reference: (f64, f64),
    /// A candidate new reference and how long (turning) it has held, s.
    candidate: ((f64, f64), f64),
    /// How long the field has been disturbed, s (0: not disturbed).
    disturbed_s: f64,
    /// Undisturbed heading corrections so far (running mean at the start).
    corrections: u64,
}

impl MagState {
    fn new(norm_dip: (f64, f64)) -> Self {
        Self {
            norm_dip,
            reference: norm_dip,
            candidate: (norm_dip, 0.0),
            disturbed_s: 0.0,
            corrections: 0,
        }
    }

    /// Whether `norm_dip` is within the tolerances of `of`.
    fn matches(gains: &AhrsGains, norm_dip: (f64, f64), of: (f64, f64)) -> bool {
        (norm_dip.0 - of.0).abs() <= gains.mag_norm_tolerance * of.0
            && (norm_dip.1 - of.1).abs() <= gains.mag_dip_tolerance_rad
    }

    /// Feeds the field's norm and dip now; whether the heading may be corrected.
    fn update(
        &mut self,
        gains: &AhrsGains,
        norm_dip: (f64, f64),
        rate_rad_s: f64,
        dt_s: f64,
    ) -> bool {
        let k = blend(dt_s, gains.mag_smoothing_s, 1);
        self.norm_dip.0 += (norm_dip.0 - self.norm_dip.0) * k;
        self.norm_dip.1 += (norm_dip.1 - self.norm_dip.1) * k;
        let now = self.norm_dip;
        if Self::matches(gains, now, self.reference) {
            self.disturbed_s = 0.0;
            let k = blend(dt_s, gains.mag_ref_tau_s, self.corrections + 1);
            self.reference.0 += (now.0 - self.reference.0) * k;
            self.reference.1 += (now.1 - self.reference.1) * k;
            self.candidate = (now, 0.0);
            return true;
        }
        self.disturbed_s += dt_s;
        // A new field: it must hold while the IMU turns to be the earth's.
        let (candidate, held_s) = &mut self.candidate;
        if Self::matches(gains, now, *candidate) {
            if rate_rad_s >= gains.mag_new_min_rate_rad_s {
                *held_s += dt_s;
            }
        } else {
            *candidate = now;
            *held_s = 0.0;
        }
        if *held_s >= gains.mag_new_s {
            self.reference = *candidate;
            self.disturbed_s = 0.0;
            return true;
        }
        self.disturbed_s >= gains.mag_reject_max_s
    }

    /// Whether the last sample found the field disturbed.
    fn disturbed(&self) -> bool {
        self.disturbed_s > 0.0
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

/// The field's norm and dip (rad, positive when it points down) for a field `h` in a
/// frame whose z is up.
fn norm_and_dip(h: &Vector3<f64>) -> (f64, f64) {
    let norm = h.norm();
    (norm, (-h.z / norm).clamp(-1.0, 1.0).asin())
}

/// The rotation about up that takes the horizontal part of `h` (a frame with z up) to
/// north (+y), rad; `None` for a vertical field.
fn heading_to_north(h: &Vector3<f64>) -> Option<f64> {
    let horizontal = (h.x * h.x + h.y * h.y).sqrt();
    (horizontal > 1e-9 * h.norm()).then(|| std::f64::consts::FRAC_PI_2 - h.y.atan2(h.x))
}

/// `a − b` wrapped into (−π, π].
fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI {
        d - std::f64::consts::TAU
    } else {
        d
    }
}

/// The smallest rotation taking the unit vector `v` to up.
fn rotation_to_up(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(v, &Vector3::z())
        // Pointing down: half a turn about x.
        .unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        })
}

impl Ahrs {
    /// A filter that initialises on its first sample.
    pub fn new(gains: AhrsGains) -> Self {
        Self {
            gains,
            orientation: None,
            gyro_bias: Vector3::zeros(),
            parts: None,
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

    /// Whether the last sample found the IMU at rest.
    pub fn at_rest(&self) -> bool {
        self.rest.held_s >= self.gains.rest_min_s
    }

    /// Whether the last sample found the magnetic field disturbed (its heading held
    /// on the gyro); always false for the textbook filter.
    pub fn field_disturbed(&self) -> bool {
        self.parts.as_ref().is_some_and(|p| p.mag.disturbed())
    }

    /// Processes one sample taken `dt_s` after the previous one (ignored on the first).
    pub fn update(&mut self, sample: &ImuSample, dt_s: f64) -> Result<UnitQuaternion<f64>> {
        for (what, v) in [
            ("gyro", &sample.gyro),
            ("accelerometer", &sample.accel),
            ("magnetometer", &sample.mag),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(invalid(&format!("non-finite {what} sample")));
            }
        }
        let a = sample
            .accel
            .try_normalize(1e-9)
            .ok_or_else(|| invalid("accelerometer reads zero"))?;
        let m = sample
            .mag
            .try_normalize(1e-12)
            .ok_or_else(|| invalid("magnetometer reads zero"))?;
        let Some(q) = self.orientation else {
            let q0 = attitude_from_vectors(&a, &m)?;
            self.orientation = Some(q0);
            if !self.gains.textbook {
                self.parts = Some(Parts::first(sample, &q0));
            }
            return Ok(q0);
        };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(invalid("time step must be a finite number > 0"));
        }
        let next = if self.gains.textbook {
            self.textbook_step(&q, sample, &a, &m, dt_s)
        } else {
            self.step(sample, dt_s)
        };
        self.orientation = Some(next);
        Ok(next)
    }

    /// The on-board filter's step (module doc).
    fn step(&mut self, sample: &ImuSample, dt_s: f64) -> UnitQuaternion<f64> {
        let gains = self.gains;
        let resting = self.rest.update(&gains, sample, &self.gyro_bias, dt_s);
        if resting {
            let k = (dt_s / gains.bias_rest_s).min(1.0);
            self.gyro_bias += (sample.gyro - self.gyro_bias) * k;
        }
        let Some(p) = self.parts.as_mut() else {
            return self.orientation.unwrap_or_default();
        };
        p.samples += 1;
        let rate = sample.gyro - self.gyro_bias;
        p.q_gyr = UnitQuaternion::new_normalize(
            (p.q_gyr * UnitQuaternion::from_scaled_axis(rate * dt_s)).into_inner(),
        );
        let correction = p.tilt_step(&gains, sample, dt_s);
        // In motion the tilt correction is the gyro's error (its bias, seen through
        // the low pass); after the start-up's running mean only.
        let started = 1.0 / p.samples as f64 <= 1.0 - (-dt_s / (0.5 * gains.accel_tau_s)).exp();
        if !resting && started && gains.bias_motion_s.is_finite() {
            let body = (p.q_inc * p.q_gyr).inverse() * correction.scaled_axis();
            self.gyro_bias -= body / gains.bias_motion_s;
            let norm = self.gyro_bias.norm();
            if norm > gains.bias_max_rad_s {
                self.gyro_bias *= gains.bias_max_rad_s / norm;
            }
        }
        let heading_correction_rad = p.heading_step(&gains, sample, rate.norm(), dt_s);
        if !resting && started && gains.bias_motion_s.is_finite() {
            // The heading correction likewise, about up (the tilt's does not see the
            // bias's vertical part while the IMU holds its attitude).
            let body =
                (p.q_inc * p.q_gyr).inverse() * Vector3::new(0.0, 0.0, heading_correction_rad);
            self.gyro_bias -= body / gains.bias_motion_s;
        }
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.heading_rad) * p.q_inc * p.q_gyr
    }

    /// The textbook filter's step (module doc).
    fn textbook_step(
        &mut self,
        q: &UnitQuaternion<f64>,
        sample: &ImuSample,
        a: &Vector3<f64>,
        m: &Vector3<f64>,
        dt_s: f64,
    ) -> UnitQuaternion<f64> {
        let g = &self.gains;
        let up_body = q.inverse() * Vector3::z();
        let h = q * m;
        let horizontal = (h.x * h.x + h.y * h.y).sqrt();
        let field_body = q.inverse() * Vector3::new(0.0, horizontal, h.z);
        let e = a.cross(&up_body) + g.k_m * m.cross(&field_body);
        self.gyro_bias -= g.k_i * e * dt_s;
        let omega = sample.gyro - self.gyro_bias + g.k_p * e;
        q * UnitQuaternion::from_scaled_axis(omega * dt_s)
    }
}

impl Parts {
    /// The parts after the first sample, whose TRIAD attitude is `q0`.
    fn first(sample: &ImuSample, q0: &UnitQuaternion<f64>) -> Self {
        let q_inc = rotation_to_up(&sample.accel.normalize());
        let h = q_inc * sample.mag;
        Self {
            q_gyr: UnitQuaternion::identity(),
            q_inc,
            heading_rad: (q0 * q_inc.inverse()).scaled_axis().z,
            accel_stages: [sample.accel; 2],
            samples: 1,
            mag: MagState::new(norm_and_dip(&h)),
        }
    }

    /// Low-passes the specific force in I and turns its direction to up; the
    /// correction applied to Q_inc (in E').
    fn tilt_step(
        &mut self,
        gains: &AhrsGains,
        sample: &ImuSample,
        dt_s: f64,
    ) -> UnitQuaternion<f64> {
        let low_pass = 1.0 - (-dt_s / (0.5 * gains.accel_tau_s)).exp();
        let k = blend(dt_s, 0.5 * gains.accel_tau_s, self.samples);
        let accel_i = self.q_gyr * sample.accel;
        let [first, second] = &mut self.accel_stages;
        // A knock: its reading is left out (the mean of what is left is still gravity's).
        let knock = (sample.accel.norm() - gains.gravity_m_s2).abs() > gains.accel_reject_m_s2;
        if !knock {
            *first += (accel_i - *first) * k;
        }
        if k > low_pass {
            // The start: both stages are the running mean (a mean of means would lag).
            *second = *first;
        } else {
            *second += (*first - *second) * k;
        }
        let Some(direction) = (self.q_inc * *second).try_normalize(1e-9) else {
            return UnitQuaternion::identity();
        };
        let correction = rotation_to_up(&direction);
        self.q_inc = UnitQuaternion::new_normalize((correction * self.q_inc).into_inner());
        correction
    }

    /// Corrects the heading from the field when it is the earth's; the correction,
    /// rad (0 while the field is disturbed, and in the start's running mean, which is
    /// an alignment, not a gyro error).
    fn heading_step(
        &mut self,
        gains: &AhrsGains,
        sample: &ImuSample,
        rate_rad_s: f64,
        dt_s: f64,
    ) -> f64 {
        let h = self.q_inc * self.q_gyr * sample.mag;
        if !self.mag.update(gains, norm_and_dip(&h), rate_rad_s, dt_s) {
            return 0.0;
        }
        let Some(measured) = heading_to_north(&h) else {
            return 0.0;
        };
        self.mag.corrections += 1;
        let low_pass = 1.0 - (-dt_s / gains.mag_tau_s).exp();
        let k = blend(dt_s, gains.mag_tau_s, self.mag.corrections);
        let correction = k * angle_difference(measured, self.heading_rad);
        self.heading_rad = angle_difference(self.heading_rad + correction, 0.0);
        if k > low_pass {
            0.0
        } else {
            correction
        }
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
