//! The third IMU (issue 12): the on-board hand filter and the operator's swivel
//! (controller::operator_pose) against the synthetic operator's ground truth. Noiseless,
//! the hand stream integrates to the true orientation (< 0.01 rad) and a swivel step is
//! seen to 0.02 rad. With the default IMU noise, a body that departs from the
//! estimator's model, the skill's 0.002 rad, 9 Hz tremor (0.6 g at the hand) and the
//! default AHRS gains, a swivel step is seen within 0.15 rad (measured ≤ 0.10), and the
//! hand's turn since t0 within 0.35 rad (the test runs seeds 1–8 and also holds their
//! median under 0.1; measured 0.030–0.068 rad with the low-passed filter, where the
//! complementary filter before it gave 0.02–0.31 rad over seeds 1–40, median 0.06).
//!
//! The turn test used to be ignored: the tremor's tilted first sample and an
//! accelerometer weight that followed ‖a‖ sample by sample made the filter drift by up
//! to 0.5 rad (seed 3). `controller::ahrs` low-passes the specific force in the gyro's
//! frame (a running mean at the start) and takes heading only from the magnetometer;
//! `a_tremor_does_not_tilt_the_hand_filter` holds the first.

use nalgebra::{UnitQuaternion, Vector3};
use vinebench_controller::imu_arm::{AhrsGains, ArmEstimator, ArmGeometry};
use vinebench_controller::operator_pose::OperatorPose;
use vinebench_sim::operator::arm::HumanArm;
use vinebench_sim::operator::body::BodyMismatch;
use vinebench_sim::operator::{HandScript, ImuNoise, Operator};

const DT: f64 = 0.01;
/// t0: the filters have aligned (0.5 s) and corrected for half a second, and the arm
/// hangs.
const T0_S: f64 = 1.0;

fn person(seed: u64) -> Operator {
    Operator::new(
        HumanArm::default(),
        ImuNoise::default(),
        HandScript::default(),
        seed,
    )
    .with_body(BodyMismatch::default(), 0.002, 9.0, seed)
}

/// Runs the person to `until_s`, the estimator calibrated at T0_S; `each` sees time,
/// the sample's truth and the estimator after each tick.
fn run(
    op: &mut Operator,
    until_s: f64,
    each: &mut dyn FnMut(
        f64,
        &vinebench_sim::operator::OperatorSample,
        &ArmEstimator,
        &OperatorPose,
    ),
) {
    let geometry = ArmGeometry::default();
    let mut arm = ArmEstimator::new(geometry, AhrsGains::default()).unwrap();
    let mut hand = OperatorPose::new(AhrsGains::default());
    let ticks = (until_s / DT).round() as usize;
    for k in 0..=ticks {
        let t = k as f64 * DT;
        let s = op.sample(t, DT);
        arm.update(&s.upper, &s.fore, DT).unwrap();
        hand.update(&s.hand, DT).unwrap();
        if k == (T0_S / DT).round() as usize {
            assert!(arm.calibrate() && hand.calibrate(&arm));
        }
        each(t, &s, &arm, &hand);
    }
}

#[test]
fn the_hands_turn_since_t0_matches_the_truth() {
    let mut worsts = Vec::new();
    for seed in 1..=8u64 {
        let mut op = person(seed);
        // Reach forward and up while turning the hand 0.6 rad about a tilted axis, hold,
        // turn back part way.
        op.push_move(1.0, 2.0, &Vector3::new(0.05, 0.25, 0.15));
        let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, -0.4, 0.6));
        op.push_turn(1.0, 2.0, &UnitQuaternion::from_axis_angle(&axis, 0.6), 0.0);
        op.push_turn(
            5.0,
            1.5,
            &UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.3),
            0.0,
        );
        let mut worst: f64 = 0.0;
        let mut at_t0 = UnitQuaternion::identity();
        run(&mut op, 10.0, &mut |t, s, _, hand| {
            if (t - T0_S).abs() < 0.5 * DT {
                at_t0 = s.hand_turn_true;
            }
            if t > T0_S {
                let truth = s.hand_turn_true * at_t0.inverse();
                let estimate = hand.hand_turn_earth().unwrap();
                worst = worst.max(estimate.angle_to(&truth));
            }
        });
        eprintln!("seed {seed}: hand turn error ≤ {worst:.4} rad over 9 s");
        assert!(worst < 0.35, "seed {seed}: {worst} rad");
        worsts.push(worst);
    }
    worsts.sort_by(f64::total_cmp);
    let median = worsts[worsts.len() / 2];
    assert!(
        median < 0.1,
        "median of the seeds' worst errors {median} rad"
    );
}

/// Without noise and with the filter's corrections off (pure gyro integration), the
/// hand IMU's stream reproduces the hand's true orientation through the moves.
#[test]
fn the_noiseless_hand_stream_is_consistent_with_the_motion() {
    let noise = ImuNoise::none();
    let mut op = Operator::new(HumanArm::default(), noise, HandScript::default(), 1);
    op.push_move(1.0, 2.0, &Vector3::new(0.05, 0.25, 0.15));
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, -0.4, 0.6));
    op.push_turn(1.0, 2.0, &UnitQuaternion::from_axis_angle(&axis, 0.6), 0.3);
    let mut hand = vinebench_controller::imu_arm::Ahrs::new(AhrsGains::plain(0.0, 0.0, 0.0));
    let mut worst: f64 = 0.0;
    for k in 0..500 {
        let t = k as f64 * DT;
        let s = op.sample(t, DT);
        let estimate = hand.update(&s.hand, DT).unwrap();
        worst = worst.max(estimate.angle_to(&op.hand_imu_orientation(t)));
    }
    assert!(
        worst < 0.01,
        "gyro integration drifts {worst} rad from the truth"
    );
}

#[test]
fn a_step_of_the_operators_swivel_is_seen_on_board() {
    let geometry = ArmGeometry::default();
    let min_bend_rad = 0.35;
    for (seed, step_rad) in [(1u64, 0.4), (2, -0.4), (3, 0.3), (4, -0.3), (5, 0.5)] {
        let mut op = person(seed);
        // Hand forward and up (the elbow bends), then the elbow swivels.
        op.push_move(1.0, 2.0, &Vector3::new(0.0, 0.30, 0.25));
        op.push_turn(4.0, 1.0, &UnitQuaternion::identity(), step_rad);
        let (mut before, mut after) = (None, None);
        run(&mut op, 7.0, &mut |t, _, arm, hand| {
            let phi = hand.swivel_rad(arm, &geometry, min_bend_rad);
            if (t - 3.9).abs() < 0.5 * DT {
                before = phi;
            }
            if (t - 6.5).abs() < 0.5 * DT {
                after = phi;
            }
        });
        let (before, after) = (before.expect("bent arm"), after.expect("bent arm"));
        let seen = after - before;
        eprintln!("seed {seed}: swivel step {step_rad} rad seen as {seen:.3} rad");
        assert!(
            (seen - step_rad).abs() < 0.15,
            "seed {seed}: {seen} for {step_rad}"
        );
    }
}

#[test]
fn a_noiseless_swivel_step_is_seen_exactly() {
    let geometry = ArmGeometry::default();
    let noise = ImuNoise::none();
    for step_rad in [0.4, -0.3, 0.5] {
        let arm = HumanArm {
            upper_arm_m: geometry.upper_arm_m,
            forearm_m: geometry.forearm_m,
            ..HumanArm::default()
        };
        let mut op = Operator::new(arm, noise, HandScript::default(), 1);
        op.push_move(1.0, 2.0, &Vector3::new(0.0, 0.30, 0.25));
        op.push_turn(4.0, 1.0, &UnitQuaternion::identity(), step_rad);
        let (mut before, mut after) = (None, None);
        run(&mut op, 7.0, &mut |t, _, arm, hand| {
            let phi = hand.swivel_rad(arm, &geometry, 0.35);
            if (t - 3.9).abs() < 0.5 * DT {
                before = phi;
            }
            if (t - 6.5).abs() < 0.5 * DT {
                after = phi;
            }
        });
        let seen = after.expect("bent") - before.expect("bent");
        assert!((seen - step_rad).abs() < 0.02, "{seen} for {step_rad}");
    }
}

/// The hand at rest under the skill's tremor (0.6 g at the hand IMU, no sensor noise):
/// the filter's tilt settles within 0.03 rad of the truth. The tremor swings the hand
/// on an arc, so ‖a‖ and the reading's tilt oscillate in phase: a filter that corrects
/// toward each reading's direction (the textbook one) averages the directions, which
/// lean; the on-board filter low-passes the readings themselves in the gyro's frame.
#[test]
fn a_tremor_does_not_tilt_the_hand_filter() {
    let mean_tilt = |gains: AhrsGains, seed: u64| {
        let mut op = Operator::new(
            HumanArm::default(),
            ImuNoise::none(),
            HandScript::default(),
            seed,
        )
        .with_body(BodyMismatch::default(), 0.002, 9.0, seed);
        let mut ahrs = vinebench_controller::imu_arm::Ahrs::new(gains);
        let (mut sum, mut n) = (0.0, 0);
        for k in 0..3000 {
            let t = k as f64 * DT;
            let estimate = ahrs.update(&op.sample(t, DT).hand, DT).unwrap();
            if t >= 10.0 {
                let up = |q: UnitQuaternion<f64>| q.inverse() * Vector3::z();
                sum += up(estimate).angle(&up(op.hand_imu_orientation(t)));
                n += 1;
            }
        }
        sum / n as f64
    };
    let d = AhrsGains::default();
    for seed in 1..=3 {
        let low_passed = mean_tilt(d, seed);
        let textbook = mean_tilt(AhrsGains::plain(d.k_p, d.k_i, d.k_m), seed);
        eprintln!("seed {seed}: tilt {low_passed:.4} rad low-passed, {textbook:.4} textbook");
        assert!(low_passed < 0.03, "seed {seed}: {low_passed} rad");
        assert!(textbook > 2.0 * low_passed, "seed {seed}: {textbook} rad");
    }
}
