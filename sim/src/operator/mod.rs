//! The synthetic human operator: an arm that follows a scripted hand motion, three
//! 9-axis IMUs strapped to it (upper arm, forearm, hand — the hand's turns and the
//! elbow's swivel follow their own script, [`turn`]), a button, and a hand that can
//! push the robot's tool.
//!
//! IMU samples are synthesised from the arm's exact motion: the gyro reads the IMU's
//! body angular velocity averaged over the sample interval (as an oversampling MEMS gyro
//! does: integrating the samples reproduces the true rotation), the accelerometer the specific force `Rᵀ (p̈ + g e_z)` at the
//! IMU's mounting point (so arm accelerations disturb it as they would a real one), the
//! magnetometer the earth field in the body frame; each with the noise, bias and
//! calibration error of [`ImuNoise`]. Everything is seeded. [`reference`] turns one IMU
//! of a seeded arm motion into a recording with ground truth, to compare filters on.

pub mod arm;
pub mod behaviour;
pub mod body;
pub mod goal;
pub mod hand;
pub mod reference;
pub mod turn;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::imu_arm::ImuSample;

use crate::rng::{Rng, Stream};
use arm::{imu_mount, ArmPose, HumanArm};
use body::BodyMismatch;
use turn::TurnScript;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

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

/// One key position of the hand: at `t_s`, the wrist is `offset_m` away from where it
/// is with the arm hanging straight (earth frame). Between keyframes the hand moves
/// along a minimum-jerk path; before the first it hangs, after the last it holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct HandKeyframe {
    /// Time, s.
    pub t_s: f64,
    /// Wrist offset from the hanging position, m.
    pub offset_m: [f64; 3],
}

/// A scripted hand motion and button presses.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct HandScript {
    /// Keyframes in increasing time.
    pub keyframes: Vec<HandKeyframe>,
    /// Times the operator presses the IMU's button (a new perception request), s.
    #[serde(default)]
    pub button_presses_s: Vec<f64>,
}

impl HandScript {
    /// Wrist offset at time t.
    pub fn offset(&self, t: f64) -> Vector3<f64> {
        let k = &self.keyframes;
        let at = |i: usize| Vector3::from(k[i].offset_m);
        match k.iter().position(|f| f.t_s > t) {
            None => k
                .last()
                .map(|_| at(k.len() - 1))
                .unwrap_or_else(Vector3::zeros),
            Some(0) => Vector3::zeros().lerp(&at(0), min_jerk(t / k[0].t_s.max(1e-9))),
            Some(i) => {
                let (t0, t1) = (k[i - 1].t_s, k[i].t_s);
                at(i - 1).lerp(&at(i), min_jerk((t - t0) / (t1 - t0)))
            }
        }
    }

    /// Checks times increase and offsets are finite; `Err` names the keyframe.
    pub fn validate(&self) -> Result<(), String> {
        let mut last = 0.0;
        for (i, f) in self.keyframes.iter().enumerate() {
            if !(f.t_s.is_finite() && f.t_s > last) || f.offset_m.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "keyframes[{i}]: times must increase from 0 and offsets be finite"
                ));
            }
            last = f.t_s;
        }
        if let Some(i) = self
            .button_presses_s
            .iter()
            .position(|t| !(t.is_finite() && *t >= 0.0))
        {
            return Err(format!("button_presses_s[{i}]: must be a finite time ≥ 0"));
        }
        Ok(())
    }
}

/// The first keyframe of a move sits this long after the move's start, so that
/// keyframe times strictly increase (s).
pub const KEYFRAME_GAP_S: f64 = 1e-3;

/// The operator's reaches blend with the robot's own minimum-jerk law.
pub(crate) use vinebench_controller::trajectory::min_jerk;

/// The state of one simulated IMU: biases, calibration errors and noise stream.
#[derive(Debug, Clone)]
struct ImuState {
    /// Gyro bias now (turn-on plus its random walk), rad/s.
    bias: Vector3<f64>,
    /// Accelerometer bias, m/s².
    accel_bias: Vector3<f64>,
    /// Accelerometer per-axis scale factor (1 + error).
    accel_scale: Vector3<f64>,
    /// Magnetometer hard-iron offset, µT.
    hard_iron: Vector3<f64>,
    rng: Rng,
}

impl ImuState {
    /// Turn-on draws. The gyro bias comes first from the noise stream (as it always
    /// has); the calibration errors from their own stream, so adding them left every
    /// earlier noise sequence as it was.
    fn turn_on(noise: &ImuNoise, seed: u64, stream: Stream, turn_on: Stream) -> Self {
        let mut rng = Rng::new(seed, stream);
        let bias = rng.normal3(noise.gyro_bias_rad_s);
        let mut constants = Rng::new(seed, turn_on);
        Self {
            bias,
            accel_bias: constants.normal3(noise.accel_bias_m_s2),
            accel_scale: Vector3::repeat(1.0) + constants.normal3(noise.accel_scale_error),
            hard_iron: constants.normal3(noise.mag_hard_iron_ut),
            rng,
        }
    }
}

/// A segment's motion around one sample: orientations at t − dt and t, its IMU's
/// position at t − h, t, t + h.
struct SegmentMotion {
    previous: UnitQuaternion<f64>,
    now: UnitQuaternion<f64>,
    positions: [Vector3<f64>; 3],
}

/// The arm and the hand at one instant: what the IMU samples of that instant read.
#[derive(Debug, Clone, Copy)]
struct ArmInstant {
    pose: ArmPose,
    hand: UnitQuaternion<f64>,
}

impl ArmInstant {
    fn at(operator: &Operator, t: f64) -> Self {
        let wobble = operator.tremor.wobble(t);
        Self {
            pose: Tremor::apply(&wobble, operator.pose_meant(t)),
            hand: operator.hand_orientation_with(t, &wobble),
        }
    }

    /// Segment `k`'s orientation (upper arm, forearm, hand).
    fn orientation(&self, k: usize) -> UnitQuaternion<f64> {
        match k {
            0 => self.pose.upper,
            1 => self.pose.fore,
            _ => self.hand,
        }
    }

    /// Where segment `k`'s IMU sits, relative to the shoulder.
    fn imu_position(&self, arm: &HumanArm, k: usize) -> Vector3<f64> {
        match k {
            0 => arm.imu_positions(&self.pose).0,
            1 => arm.imu_positions(&self.pose).1,
            _ => arm.hand_imu_position(&self.pose, &self.hand),
        }
    }
}

/// What the operator produces in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorSample {
    /// Upper-arm IMU.
    pub upper: ImuSample,
    /// Forearm IMU.
    pub fore: ImuSample,
    /// Hand IMU.
    pub hand: ImuSample,
    /// Ground truth: the hand's rotation from rest as the person means it, earth frame.
    pub hand_turn_true: UnitQuaternion<f64>,
    /// Ground truth: the elbow's swivel the person adds to the body's, rad.
    pub swivel_true_rad: f64,
    /// Ground truth: wrist relative to the shoulder, earth frame, m.
    pub wrist_true: Vector3<f64>,
    /// Ground truth: the hand's displacement in space from its rest position (what the
    /// person means the robot to follow), earth frame, m.
    pub hand_offset_true: Vector3<f64>,
    /// Whether the button was pressed during the sample interval (t − dt, t].
    pub button: bool,
}

/// The synthetic operator's arm and IMUs.
#[derive(Debug, Clone)]
pub struct Operator {
    arm: HumanArm,
    noise: ImuNoise,
    script: HandScript,
    turns: TurnScript,
    imus: [ImuState; 3],
    body: BodyMismatch,
    /// The wrist at rest (t0), relative to the shoulder, earth frame.
    rest_wrist: Vector3<f64>,
    /// The forearm's orientation at rest: the hand's, before any turn.
    rest_fore: UnitQuaternion<f64>,
    tremor: Tremor,
}

/// Where a person's hand can go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    rest_wrist: Vector3<f64>,
    shoulder_follow: f64,
    length_m: f64,
}

impl Reach {
    /// Whether the hand can be displaced by `offset` (earth frame) from its rest
    /// position: the arm, with the shoulder's share of the move, still reaches, with a
    /// little slack (a person does not stretch to the limit).
    pub fn reachable(&self, offset: &Vector3<f64>) -> bool {
        let wrist = self.rest_wrist + offset * (1.0 - self.shoulder_follow);
        wrist.norm() <= 0.97 * self.length_m
    }
}

/// Physiological tremor: a small oscillation of each arm segment about two horizontal
/// axes (a rotation of the segments, not of the hand through the arm's inverse
/// kinematics, which near the straight arm would turn a millimetre into degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tremor {
    amplitude_rad: f64,
    omega_rad_s: f64,
    /// Phases: upper arm about x, y; forearm about x, y.
    phase_rad: [f64; 4],
}

/// The tremor's rotations of the upper arm and the forearm at one instant (none: no
/// tremor).
type Wobble = Option<(UnitQuaternion<f64>, UnitQuaternion<f64>)>;

impl Tremor {
    /// The rotations at time t (computed once per instant: the arm's pose and the
    /// hand's orientation both take them).
    fn wobble(&self, t: f64) -> Wobble {
        if self.amplitude_rad == 0.0 {
            return None;
        }
        let wobble = |k: usize| {
            let a =
                |j: usize| self.amplitude_rad * (self.omega_rad_s * t + self.phase_rad[j]).sin();
            UnitQuaternion::from_scaled_axis(Vector3::new(a(k), a(k + 1), 0.0))
        };
        Some((wobble(0), wobble(2)))
    }

    /// `pose` with the rotations `wobble` applied to its segments.
    fn apply(wobble: &Wobble, pose: ArmPose) -> ArmPose {
        let Some((upper_wobble, fore_wobble)) = wobble else {
            return pose;
        };
        let upper = upper_wobble * pose.upper;
        ArmPose {
            upper,
            fore: upper * pose.upper.inverse() * fore_wobble * pose.fore,
        }
    }
}

impl Operator {
    /// An operator with the given arm, IMU noise, hand script and seed.
    pub fn new(arm: HumanArm, noise: ImuNoise, script: HandScript, seed: u64) -> Self {
        let imus = [
            ImuState::turn_on(&noise, seed, Stream::UpperArmImu, Stream::UpperArmImuTurnOn),
            ImuState::turn_on(&noise, seed, Stream::ForearmImu, Stream::ForearmImuTurnOn),
            ImuState::turn_on(&noise, seed, Stream::HandImu, Stream::HandImuTurnOn),
        ];
        let hanging = Vector3::new(0.0, 0.0, -(arm.upper_arm_m + arm.forearm_m));
        Self {
            arm,
            noise,
            script,
            turns: TurnScript::default(),
            imus,
            body: BodyMismatch::none(),
            rest_wrist: hanging,
            rest_fore: UnitQuaternion::identity(),
            tremor: Tremor {
                amplitude_rad: 0.0,
                omega_rad_s: 0.0,
                phase_rad: [0.0; 4],
            },
        }
    }

    /// The same operator with a real body that departs from the estimator's model by
    /// `body`, and a segment tremor of `tremor_rad` at `tremor_hz` (phases drawn from
    /// `seed`).
    pub fn with_body(
        mut self,
        body: BodyMismatch,
        tremor_rad: f64,
        tremor_hz: f64,
        seed: u64,
    ) -> Self {
        let rest = ArmPose {
            upper: UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                body.rest_upper_pitch_deg.to_radians(),
            ),
            fore: UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                (body.rest_upper_pitch_deg + body.rest_elbow_deg).to_radians(),
            ),
        };
        self.rest_wrist = self.arm.elbow_and_wrist(&rest).1;
        self.rest_fore = rest.fore;
        self.body = body;
        let mut rng = Rng::new(seed, Stream::OperatorBody);
        self.tremor = Tremor {
            amplitude_rad: tremor_rad,
            omega_rad_s: std::f64::consts::TAU * tremor_hz,
            phase_rad: [0, 1, 2, 3].map(|_| std::f64::consts::TAU * rng.uniform()),
        };
        self
    }

    /// Starts a hand move (the policy's decision) at `start_s`: from the hand's scripted
    /// offset then, by `delta_m` (earth), over `duration_s`.
    pub fn push_move(&mut self, start_s: f64, duration_s: f64, delta_m: &Vector3<f64>) {
        let from = self.script.offset(start_s);
        let keyframes = &mut self.script.keyframes;
        keyframes.retain(|k| k.t_s <= start_s);
        keyframes.push(HandKeyframe {
            t_s: start_s + KEYFRAME_GAP_S,
            offset_m: from.into(),
        });
        keyframes.push(HandKeyframe {
            t_s: start_s + duration_s.max(2.0 * KEYFRAME_GAP_S),
            offset_m: (from + delta_m).into(),
        });
    }

    /// Starts a turn of the hand (applied in the earth frame) and a swivel of the elbow
    /// at `start_s`, over `duration_s`.
    pub fn push_turn(
        &mut self,
        start_s: f64,
        duration_s: f64,
        turn_earth: &UnitQuaternion<f64>,
        swivel_rad: f64,
    ) {
        self.turns
            .push_move(start_s, duration_s, turn_earth, swivel_rad);
    }

    /// The hand's turn from rest (earth) and the swivel added to the body's, as the
    /// person means them at time t.
    pub fn turn_and_swivel(&self, t: f64) -> (UnitQuaternion<f64>, f64) {
        let (turn, swivel) = self.turns.at(t);
        (UnitQuaternion::from_scaled_axis(turn), swivel)
    }

    /// The hand segment's orientation at time t (segment frame → earth): the turn the
    /// person means applied to the rest orientation, with the forearm's tremor.
    pub fn hand_orientation(&self, t: f64) -> UnitQuaternion<f64> {
        self.hand_orientation_with(t, &self.tremor.wobble(t))
    }

    /// [`Self::hand_orientation`] with the tremor at t already known.
    fn hand_orientation_with(&self, t: f64, wobble: &Wobble) -> UnitQuaternion<f64> {
        let tremor = Tremor::apply(wobble, ArmPose::hanging());
        tremor.fore * self.turns.turn(t) * self.rest_fore
    }

    /// A button press at `t_s`.
    pub fn press_at(&mut self, t_s: f64) {
        self.script.button_presses_s.push(t_s);
    }
    /// The hand script, to extend while running (an event-reactive operator plans its
    /// next moves when the robot asks for help).
    pub fn script_mut(&mut self) -> &mut HandScript {
        &mut self.script
    }

    /// The hand's current scripted offset from the hanging wrist (earth frame).
    pub fn hand_offset(&self, t: f64) -> Vector3<f64> {
        self.script.offset(t)
    }

    /// Where the person's hand can go.
    pub fn reach(&self) -> Reach {
        Reach {
            rest_wrist: self.rest_wrist,
            shoulder_follow: self.body.shoulder_follow,
            length_m: self.arm.upper_arm_m + self.arm.forearm_m,
        }
    }

    /// The displacement the person means at time t, earth frame: where the hand goes
    /// when the arm reaches.
    fn hand_offset_meant(&self, t: f64) -> Vector3<f64> {
        self.script.offset(t)
    }

    /// The hand's real displacement in space from its rest position at time t, earth
    /// frame: the wrist the arm reaches, plus the shoulder's share of the move.
    pub fn hand_offset_true(&self, t: f64) -> Vector3<f64> {
        self.hand_offset_at(t, &self.pose(t))
    }

    /// [`Self::hand_offset_true`] with the arm's pose at t already known.
    fn hand_offset_at(&self, t: f64, pose: &ArmPose) -> Vector3<f64> {
        let (_, wrist) = self.arm.elbow_and_wrist(pose);
        wrist - self.rest_wrist + self.hand_offset_meant(t) * self.body.shoulder_follow
    }

    /// The arm pose at time t (exact): the wrist, relative to the shoulder that follows
    /// a part of the hand's displacement, reached with the body's elbow swivel.
    pub fn pose(&self, t: f64) -> ArmPose {
        Tremor::apply(&self.tremor.wobble(t), self.pose_meant(t))
    }

    /// The arm pose without tremor.
    fn pose_meant(&self, t: f64) -> ArmPose {
        let offset = self.hand_offset_meant(t);
        if offset.norm() == 0.0 && self.body == BodyMismatch::none() && self.turns.at(t).1 == 0.0 {
            return ArmPose::hanging();
        }
        let wrist = self.rest_wrist + offset * (1.0 - self.body.shoulder_follow);
        let pose = self.arm.inverse_kinematics(&wrist);
        let swivel_rad = self.body.swivel_rad + self.turns.at(t).1;
        if swivel_rad == 0.0 {
            return pose;
        }
        let swivel =
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(wrist), swivel_rad);
        ArmPose {
            upper: swivel * pose.upper,
            fore: swivel * pose.fore,
        }
    }

    /// The samples of the three IMUs at time t, taken `dt_s` (> 0) after the previous
    /// ones.
    pub fn sample(&mut self, t: f64, dt_s: f64) -> OperatorSample {
        let h = 1e-3;
        // The arm at the four instants the samples need (each pose is an inverse
        // kinematics solve and a tremor; evaluated once, not once per segment).
        let [previous, before, now, after] =
            [t - dt_s, t - h, t, t + h].map(|s| ArmInstant::at(self, s));
        let segments = [0, 1, 2].map(|k| SegmentMotion {
            previous: previous.orientation(k),
            now: now.orientation(k),
            positions: [before, now, after].map(|i| i.imu_position(&self.arm, k)),
        });
        let [upper, fore, hand] = [0, 1, 2].map(|k| self.synthesise(k, &segments[k], dt_s, h));
        // A press shows in the one sample whose interval (t − dt, t] holds it.
        let button = self
            .script
            .button_presses_s
            .iter()
            .any(|&p| p > t - dt_s && p <= t);
        let (hand_turn_true, swivel_true_rad) = self.turn_and_swivel(t);
        OperatorSample {
            upper,
            fore,
            hand,
            hand_turn_true,
            swivel_true_rad,
            wrist_true: self.arm.elbow_and_wrist(&now.pose).1,
            hand_offset_true: self.hand_offset_at(t, &now.pose),
            button,
        }
    }

    /// One IMU's sample from its segment's motion, with its bias and noise.
    fn synthesise(&mut self, k: usize, motion: &SegmentMotion, dt_s: f64, h: f64) -> ImuSample {
        let mount = imu_mount();
        let field = Vector3::from(self.noise.magnetic_field_ut);
        let noise = self.noise;
        let (rp, rn) = (motion.previous * mount, motion.now * mount);
        let [xb, xn, xa] = motion.positions;
        let omega_body = (rp.inverse() * rn).scaled_axis() / dt_s;
        let accel_earth = (xa - 2.0 * xn + xb) / (h * h);
        let specific_force = rn.inverse() * (accel_earth + Vector3::new(0.0, 0.0, GRAVITY));
        let imu = &mut self.imus[k];
        imu.bias += imu
            .rng
            .normal3(noise.gyro_bias_walk_rad_s * dt_s.max(0.0).sqrt());
        ImuSample {
            gyro: omega_body + imu.bias + imu.rng.normal3(noise.gyro_noise_rad_s),
            accel: specific_force.component_mul(&imu.accel_scale)
                + imu.accel_bias
                + imu.rng.normal3(noise.accel_noise_m_s2),
            mag: rn.inverse() * field + imu.hard_iron + imu.rng.normal3(noise.mag_noise_ut),
        }
    }

    /// Exact orientation of the hand IMU at time t (IMU body → earth), for checks.
    pub fn hand_imu_orientation(&self, t: f64) -> UnitQuaternion<f64> {
        self.hand_orientation(t) * imu_mount()
    }

    /// Exact orientations of the two IMUs at time t (IMU body → earth), for checks.
    pub fn imu_orientations(&self, t: f64) -> (UnitQuaternion<f64>, UnitQuaternion<f64>) {
        let p = self.pose(t);
        (p.upper * imu_mount(), p.fore * imu_mount())
    }
}
