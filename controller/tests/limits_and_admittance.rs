//! Closed-loop invariants of the paper's stack on the 9-DoF right-arm chain:
//! * the joint-limit CBFs never let a joint cross its limit, however hard a task drives
//!   it, and no command exceeds its velocity limit;
//! * with h = 0 and K_P = 0 the end-effector tracks v^d (unconstrained: relative error
//!   < 1e-6) with the minimum-norm joint velocity J⁺ v^d;
//! * a constant 10 N push in hand-guiding settles at v = K_D⁻¹ h (3.95 cm/s), along the push;
//! * the quaternion double cover never makes the orientation error take the long way.

mod common;

use common::*;
use nalgebra::{DMatrix, DVector, Isometry3, UnitQuaternion, Vector3, Vector6};
use vinebench_controller::hqp::solver::{HqpSettings, HqpSolver, MinimumNorm};
use vinebench_controller::hqp::{Level, Rows, Stack};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::linalg::JacobiSvd;
use vinebench_controller::spatial::{orientation_error, Twist, Wrench};
use vinebench_controller::tasks::admittance::{AdmittanceGains, Reference};
use vinebench_controller::tasks::joint_limits::JointLimitBox;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

const TS: f64 = 0.01;

/// 10 s of 100 Hz ticks with a level asking every joint for 10× its velocity limit,
/// toward its upper limit for even joints and its lower limit for odd ones, then the
/// reverse: positions stay inside the limits and commands inside the velocity limits.
#[test]
fn cbf_never_lets_a_joint_cross_its_limit() {
    let model = right_arm();
    let n = model.dof();
    let limits = JointLimitBox::new(&model, 20.0, TS, 1e-3).unwrap();
    let mut hqp = HqpSolver::new(HqpSettings::default());
    let mut q = ready_pose();
    let mut closest: f64 = f64::INFINITY;
    for tick in 0..1000 {
        let sign = if tick < 500 { 1.0 } else { -1.0 };
        let push = DVector::from_fn(n, |i, _| {
            let dir = if i % 2 == 0 { sign } else { -sign };
            10.0 * dir * model.limits()[i].velocity_max
        });
        let stack = Stack {
            joint_box: limits.joint_box(&q),
            levels: vec![Level::new(
                "drive",
                Rows::equality(DMatrix::identity(n, n), push, DVector::from_element(n, 1.0)),
            )],
        };
        let sol = hqp.solve(&stack).unwrap();
        assert!(sol.ok());
        for i in 0..n {
            let l = model.limits()[i];
            assert!(
                sol.qdot[i].abs() <= l.velocity_max,
                "tick {tick}: joint {i} at {} > {}",
                sol.qdot[i],
                l.velocity_max
            );
        }
        q += &sol.qdot * TS;
        for i in 0..n {
            let l = model.limits()[i];
            assert!(
                q[i] >= l.position_min && q[i] <= l.position_max,
                "tick {tick}: joint {i} at {} outside [{}, {}]",
                q[i],
                l.position_min,
                l.position_max
            );
            closest = closest
                .min(q[i] - l.position_min)
                .min(l.position_max - q[i]);
        }
    }
    eprintln!("closest approach to a limit over 10 s: {closest:e}");
    // The drive really reached the limits (the test would be empty otherwise).
    assert!(closest < 2e-3, "closest approach {closest}");
}

/// Same invariant through the real controller: a 300 N hand-guiding push for 10 s
/// drives the arm into its limits; the admittance level is relaxed, never the limits.
#[test]
fn a_hard_push_cannot_drive_the_arm_through_its_limits() {
    let model = right_arm();
    let limits: Vec<_> = model.limits().to_vec();
    let mut ctl = ArmController::new(model, &ControllerConfig::default()).unwrap();
    let mut q = ready_pose();
    let wrench = Wrench::new(300.0, -200.0, 250.0, 0.0, 20.0, 0.0);
    for tick in 0..1000 {
        let out = ctl
            .tick(&q, ModeCommand::HandGuiding { wrench: &wrench })
            .unwrap();
        assert!(out.solution.ok(), "tick {tick}: {:?}", out.solution.levels);
        q += &out.solution.qdot * TS;
        for (i, l) in limits.iter().enumerate() {
            assert!(out.solution.qdot[i].abs() <= l.velocity_max);
            assert!(
                q[i] >= l.position_min && q[i] <= l.position_max,
                "tick {tick}: joint {i} at {}",
                q[i]
            );
        }
    }
}

/// A joint that starts outside its range is brought back inside (the box excludes
/// q̇ = 0 and the command points back), never pushed further out.
#[test]
fn a_joint_outside_its_range_is_brought_back() {
    let model = right_arm();
    let limits = JointLimitBox::new(&model, 20.0, TS, 1e-3).unwrap();
    let mut q = ready_pose();
    q[3] = model.limits()[3].position_max + 0.5; // arm_right_2_joint, well beyond
    let b = limits.joint_box(&q);
    assert!(b.upper[3] < 0.0, "box {:?}", (b.lower[3], b.upper[3]));
    assert!((b.lower[3] + model.limits()[3].velocity_max).abs() < 1e-12);
}

fn sinusoid(t: f64) -> Twist {
    Twist::new(
        0.05 * (1.3 * t).sin(),
        0.04 * (0.9 * t).cos() - 0.04,
        0.03 * (1.1 * t).sin(),
        0.10 * (0.7 * t).sin(),
        -0.08 * (1.2 * t).sin(),
        0.06 * (0.5 * t).cos() - 0.06,
    )
}

/// h = 0, K_P = 0: J q̇ equals v^d at every tick within 1e-6 relative, and q̇ is the
/// minimum-norm solution J⁺ v^d (the redundant arm has no spurious self-motion).
#[test]
fn admittance_tracks_the_reference_velocity_exactly() {
    let model = right_arm();
    let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
    let mut q = ready_pose();
    let x0 = *Kinematics::new(&model, &q).unwrap().x_be();
    let zero = Wrench::zeros();
    let mut v_prev_d = Twist::zeros();
    let mut worst: f64 = 0.0;
    for k in 0..300 {
        let v_d = sinusoid(k as f64 * TS);
        // a^d consistent with the law's own discretisation (eq. 8).
        let reference = Reference {
            pose: x0,
            twist: v_d,
            accel: (v_d - v_prev_d) / TS,
        };
        let out = ctl
            .tick(
                &q,
                ModeCommand::Autonomous {
                    reference: &reference,
                    wrench: &zero,
                },
            )
            .unwrap();
        assert!(out.solution.ok());
        assert_eq!(out.solution.min_norm, MinimumNorm::ClosedForm);
        let v = out.kinematics.j_be() * &out.solution.qdot;
        worst = worst.max((v - *v_d).norm() / v_d.norm().max(1e-3));
        let j = DMatrix::from_column_slice(6, 9, out.kinematics.j_be().as_slice());
        let qdot_min_norm =
            JacobiSvd::new(&j).solve(&DVector::from_column_slice(v_d.as_slice()), 1e-12);
        assert!(
            (&qdot_min_norm - &out.solution.qdot).amax() < 1e-6,
            "tick {k}"
        );
        q += &out.solution.qdot * TS;
        v_prev_d = v_d;
    }
    eprintln!("worst relative tracking error over 300 ticks: {worst:e}");
    assert!(worst < 1e-6, "worst relative tracking error {worst:e}");
}

/// Hand-guiding under a constant 10 N push settles at v = K_D⁻¹ h = 3.95 cm/s within 1 %,
/// moving along the push, and a 1 N·m twist at ω = 1/27 rad/s.
#[test]
fn hand_guiding_push_settles_at_the_damping_velocity() {
    let model = right_arm();
    for (wrench, expected) in [
        (
            Wrench::new(6.0, -8.0, 0.0, 0.0, 0.0, 0.0),
            Vector6::new(6.0, -8.0, 0.0, 0.0, 0.0, 0.0) / 253.0,
        ),
        (
            Wrench::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0),
            Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0) / 253.0,
        ),
        (
            Wrench::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
            Vector6::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.0) / 27.0,
        ),
    ] {
        let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
        let mut q = ready_pose();
        let mut v = Twist::zeros();
        for _ in 0..150 {
            let out = ctl
                .tick(&q, ModeCommand::HandGuiding { wrench: &wrench })
                .unwrap();
            v = Twist::from(out.kinematics.j_be() * &out.solution.qdot);
            q += &out.solution.qdot * TS;
        }
        let rel = (*v - expected).norm() / expected.norm();
        eprintln!(
            "h = {:?}: settled relative error {rel:e}",
            wrench.as_slice()
        );
        assert!(
            rel < 0.01,
            "h = {wrench:?}: v = {v:?}, expected {expected:?} ({rel:e})"
        );
        assert!(v.dot(&expected) > 0.0, "moves against the push");
    }
    assert!((10.0f64 / 253.0 - 0.0395).abs() < 1e-4);
}

/// The orientation error of o and of −o (the same rotation) is the same, and an
/// orientation regulation from 150° away, with the desired quaternion handed over with
/// the "wrong" sign, turns the short way: the angle to the goal only decreases.
#[test]
fn quaternion_double_cover_does_not_unwind() {
    let o_d = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    let o = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4) * o_d;
    let neg = |q: UnitQuaternion<f64>| UnitQuaternion::new_unchecked(-q.into_inner());
    let e = orientation_error(&o, &o_d);
    assert!((e - orientation_error(&neg(o), &o_d)).norm() < 1e-15);
    assert!((e - orientation_error(&o, &neg(o_d))).norm() < 1e-15);
    assert!((e - Vector3::y() * (0.2f64).sin()).norm() < 1e-12, "{e:?}");

    let model = right_arm();
    let config = ControllerConfig {
        gains: AdmittanceGains {
            k_p: [400.0, 400.0, 400.0, 60.0, 60.0, 60.0],
            ..AdmittanceGains::PAPER
        },
        ..ControllerConfig::default()
    };
    let mut ctl = ArmController::new(model.clone(), &config).unwrap();
    let mut q = ready_pose();
    let x0 = *Kinematics::new(&model, &q).unwrap().x_be();
    // 150° about the tool's own approach axis: reachable with the wrist rolls.
    let goal_rot =
        x0.rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 150f64.to_radians());
    let reference = Reference::hold(Isometry3::from_parts(x0.translation, neg(goal_rot)));
    let zero = Wrench::zeros();
    let mut last_angle = f64::INFINITY;
    for tick in 0..1500 {
        let out = ctl
            .tick(
                &q,
                ModeCommand::Autonomous {
                    reference: &reference,
                    wrench: &zero,
                },
            )
            .unwrap();
        let angle = out.kinematics.x_be().rotation.angle_to(&goal_rot);
        assert!(
            angle <= last_angle + 1e-6,
            "tick {tick}: angle grew {last_angle} → {angle}"
        );
        last_angle = angle;
        q += &out.solution.qdot * TS;
    }
    assert!(last_angle < 1e-3, "did not converge: {last_angle}");
}
