//! Orientation and swivel teleoperation (issue 12): the TCP follows a commanded
//! orientation, the arm's swivel follows a step, the swivel level never changes what
//! the joint box and level 2 get, and the camera centring yields as configured.

mod common;

use common::{ready_pose, right_arm, Rng};
use nalgebra::{DVector, Unit, UnitQuaternion, Vector3};
use vinebench_controller::hqp::solver::{HqpSettings, HqpSolver};
use vinebench_controller::hqp::Stack;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::spatial::orientation_error;
use vinebench_controller::tasks::joint_limits::JointLimitBox;
use vinebench_controller::tasks::teleoperation::{TeleopInput, TeleopPositionTask};
use vinebench_controller::tasks::Task;
use vinebench_controller::teleop_pose::{
    CenteringYield, PoseCommand, TeleopPoseConfig, TeleopTasks,
};
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

const TS: f64 = 0.01;

fn config(orientation: bool, swivel: bool, centering: CenteringYield) -> ControllerConfig {
    ControllerConfig {
        camera_frame: Some("right_wrist_camera".into()),
        teleop_pose: TeleopPoseConfig {
            orientation,
            swivel,
            centering,
            ..TeleopPoseConfig::default()
        },
        ..ControllerConfig::default()
    }
}

fn random_turn(rng: &mut Rng, max_rad: f64) -> UnitQuaternion<f64> {
    let axis = Vector3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    );
    UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), rng.uniform(0.1, max_rad))
}

/// Runs `ticks` ticks holding the TCP position where it starts, with `pose` and a
/// point to centre; returns the joint trajectory's last q and each tick's (orientation
/// error angle, TCP position drift, commanded angular speed).
fn hold_position(
    controller: &mut ArmController,
    q0: &DVector<f64>,
    pose: impl Fn(&Kinematics) -> PoseCommand,
    ticks: usize,
    each: &mut dyn FnMut(&Kinematics, &DVector<f64>),
) -> DVector<f64> {
    let model = right_arm();
    let p0 = Kinematics::new(&model, q0)
        .unwrap()
        .x_be()
        .translation
        .vector;
    let look_at = p0 + Vector3::new(0.3, 0.0, 0.0);
    let mut q = q0.clone();
    for _ in 0..ticks {
        let k = Kinematics::new(&model, &q).unwrap();
        let command = ModeCommand::Teleoperation {
            input: TeleopInput {
                position: p0,
                velocity: Vector3::zeros(),
            },
            look_at: Some(look_at),
            pose: pose(&k),
        };
        let out = controller.tick(&q, command).unwrap();
        assert!(out.solution.solved_exactly(), "{:?}", out.solution.levels);
        each(&out.kinematics, &out.solution.qdot);
        q += &out.solution.qdot * TS;
    }
    q
}

#[test]
fn the_tcp_reaches_a_commanded_orientation_and_keeps_its_position() {
    let model = right_arm();
    let cfg = config(true, false, CenteringYield::Off);
    let max_rate = cfg.teleop_pose.orientation_max_rate_rad_s;
    for seed in 1..=5u64 {
        let mut rng = Rng(seed);
        let mut controller = ArmController::new(model.clone(), &cfg).unwrap();
        let q0 = ready_pose();
        let k0 = Kinematics::new(&model, &q0).unwrap();
        let (p0, r0) = (k0.x_be().translation.vector, k0.x_be().rotation);
        let turn = random_turn(&mut rng, 0.5);
        let desired = turn * r0;
        let mut worst_drift_m: f64 = 0.0;
        let mut fastest_rad_s: f64 = 0.0;
        let q = hold_position(
            &mut controller,
            &q0,
            |_| PoseCommand {
                orientation: Some(desired),
                swivel_rad: None,
            },
            300,
            &mut |k, qdot| {
                worst_drift_m = worst_drift_m.max((k.x_be().translation.vector - p0).norm());
                let omega = (k.j_be() * qdot).fixed_rows::<3>(3).into_owned();
                fastest_rad_s = fastest_rad_s.max(omega.norm());
            },
        );
        let k = Kinematics::new(&model, &q).unwrap();
        let error_rad = 2.0 * orientation_error(&k.x_be().rotation, &desired).norm();
        eprintln!(
            "seed {seed}: turn {:.3} rad → error {error_rad:.2e} rad after 3 s, drift {worst_drift_m:.2e} m, peak rate {fastest_rad_s:.3} rad/s",
            turn.angle()
        );
        // Rate-limited then first order at 3/s: 3 s is ample for 0.5 rad.
        assert!(error_rad < 2e-3, "seed {seed}: {error_rad} rad left");
        assert!(
            worst_drift_m < 2e-3,
            "seed {seed}: the TCP moved {worst_drift_m} m"
        );
        assert!(
            fastest_rad_s <= max_rate + 1e-6,
            "seed {seed}: {fastest_rad_s} rad/s"
        );
    }
}

#[test]
fn the_robot_swivel_follows_a_step_without_moving_the_tcp() {
    let model = right_arm();
    let cfg = config(true, true, CenteringYield::Off);
    for (seed, step_rad) in [(1u64, 0.3), (2, -0.3), (3, 0.15), (4, -0.2), (5, 0.25)] {
        let mut controller = ArmController::new(model.clone(), &cfg).unwrap();
        let swivel = controller.teleop_tasks().swivel().unwrap().clone();
        let mut rng = Rng(seed);
        // A ready pose nudged per seed, so the test is not one configuration.
        let q0 = ready_pose() + DVector::from_fn(model.dof(), |_, _| rng.uniform(-0.05, 0.05));
        let k0 = Kinematics::new(&model, &q0).unwrap();
        let (p0, r0) = (k0.x_be().translation.vector, k0.x_be().rotation);
        let phi0 = swivel.angle(&model, &k0).expect("the ready pose is bent");
        let desired = phi0 + step_rad;
        let (mut settled_s, mut tick) = (None, 0usize);
        let (mut worst_drift_m, mut worst_turn_rad): (f64, f64) = (0.0, 0.0);
        hold_position(
            &mut controller,
            &q0,
            |_| PoseCommand {
                orientation: Some(r0),
                swivel_rad: Some(desired),
            },
            400,
            &mut |k, _| {
                tick += 1;
                let phi = swivel.angle(&model, k).unwrap();
                let within = (phi - desired).abs() <= 0.05 * step_rad.abs();
                match (within, settled_s) {
                    (true, None) => settled_s = Some(tick as f64 * TS),
                    (false, Some(_)) => settled_s = None,
                    _ => {}
                }
                worst_drift_m = worst_drift_m.max((k.x_be().translation.vector - p0).norm());
                worst_turn_rad =
                    worst_turn_rad.max(2.0 * orientation_error(&k.x_be().rotation, &r0).norm());
            },
        );
        eprintln!(
            "seed {seed}: swivel step {step_rad} rad settled (5 %) at {settled_s:?} s; TCP drift {worst_drift_m:.2e} m, turn {worst_turn_rad:.2e} rad"
        );
        // 0.5 rad/s cap, then first order at 2/s: ≈ 0.6 + 1.5 s for 0.3 rad.
        let settled_s = settled_s.expect("the swivel settles within 4 s");
        assert!(settled_s < 2.5, "seed {seed}: settled at {settled_s} s");
        assert!(
            worst_drift_m < 2e-3,
            "seed {seed}: TCP moved {worst_drift_m} m"
        );
        assert!(
            worst_turn_rad < 5e-3,
            "seed {seed}: TCP turned {worst_turn_rad} rad"
        );
    }
}

/// The T stack at `q` with and without the swivel level: level 2 (position +
/// orientation) gets the same residual, and both commands stay in the joint box.
#[test]
fn the_swivel_level_changes_neither_the_joint_box_nor_level_two() {
    let model = right_arm();
    let cfg = config(true, true, CenteringYield::Below);
    let tasks = TeleopTasks::new(&model, &cfg.teleop_pose).unwrap();
    let swivel = tasks.swivel().unwrap();
    let position = TeleopPositionTask::new(cfg.teleop_gain, cfg.teleop_max_speed_m_s, 1.0).unwrap();
    let limits = JointLimitBox::new(&model, cfg.cbf_gamma, TS, cfg.limit_margin).unwrap();
    let centering = vinebench_controller::tasks::camera_centering::CameraCenteringTask::new(
        &model,
        "right_wrist_camera",
        cfg.centering_gain,
        1.0,
    )
    .unwrap();
    let mut rng = Rng(12);
    let mut compared = 0;
    for case in 0..200 {
        let q = rng.config(&model);
        let k = Kinematics::new(&model, &q).unwrap();
        let Some(phi) = swivel.angle(&model, &k) else {
            continue;
        };
        let x = *k.x_be();
        let input = TeleopInput {
            position: x.translation.vector
                + Vector3::new(
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                ),
            velocity: Vector3::zeros(),
        };
        let orientation = random_turn(&mut rng, 0.6) * x.rotation;
        let look_at = x.translation.vector + Vector3::new(0.3, 0.1, -0.1);
        let stack_with = |swivel_rad: Option<f64>| Stack {
            joint_box: limits.joint_box(&q),
            levels: tasks.levels(
                &model,
                &k,
                position.update(&k, input),
                Some(centering.rows(&model, &k, &look_at)),
                &PoseCommand {
                    orientation: Some(orientation),
                    swivel_rad,
                },
            ),
        };
        let (with, without) = (
            stack_with(Some(phi + rng.uniform(-1.0, 1.0))),
            stack_with(None),
        );
        let names: Vec<_> = with.levels.iter().map(|l| &*l.name).collect();
        assert_eq!(names, ["teleoperation", "swivel", "camera centering"]);
        let solve = |stack: &Stack| {
            let s = HqpSolver::new(HqpSettings::default()).solve(stack).unwrap();
            assert!(s.solved_exactly(), "case {case}: {:?}", s.levels);
            s.qdot
        };
        let (qdot_with, qdot_without) = (solve(&with), solve(&without));
        let level2 = &with.levels[0].rows;
        let (cost_with, cost_without) = (
            level2.violation_cost(&qdot_with),
            level2.violation_cost(&qdot_without),
        );
        assert!(
            (cost_with - cost_without).abs() <= 1e-9 * (1.0 + cost_without),
            "case {case}: level 2 cost {cost_with} with the swivel, {cost_without} without"
        );
        let b = &with.joint_box;
        for i in 0..q.len() {
            assert!(
                qdot_with[i] >= b.lower[i] - 1e-9 && qdot_with[i] <= b.upper[i] + 1e-9,
                "case {case}: joint {i} leaves the box"
            );
        }
        compared += 1;
    }
    assert!(compared > 50, "only {compared} configurations had a swivel");
}

#[test]
fn the_camera_centring_yields_as_configured() {
    let model = right_arm();
    let q = ready_pose();
    let k = Kinematics::new(&model, &q).unwrap();
    let rows = |n: usize| {
        vinebench_controller::hqp::Rows::equality(
            nalgebra::DMatrix::zeros(n, model.dof()),
            DVector::zeros(n),
            DVector::from_element(n, 1.0),
        )
    };
    let swivel_rad = TeleopTasks::new(
        &model,
        &config(false, true, CenteringYield::Off).teleop_pose,
    )
    .unwrap()
    .swivel()
    .unwrap()
    .angle(&model, &k);
    let names = |centering: CenteringYield, orientation: bool| {
        let tasks =
            TeleopTasks::new(&model, &config(orientation, true, centering).teleop_pose).unwrap();
        let pose = PoseCommand {
            orientation: orientation.then_some(k.x_be().rotation),
            swivel_rad,
        };
        tasks
            .levels(&model, &k, rows(3), Some(rows(2)), &pose)
            .into_iter()
            .map(|l| (l.name.into_owned(), l.rows.dim()))
            .collect::<Vec<_>>()
    };
    let named = |v: &[(&str, usize)]| {
        v.iter()
            .map(|(n, d)| (n.to_string(), *d))
            .collect::<Vec<_>>()
    };
    // The paper's teleoperation: position, then centring; the swivel below both.
    let paper = named(&[("teleoperation", 3), ("camera centering", 2), ("swivel", 1)]);
    assert_eq!(names(CenteringYield::Off, false), paper);
    assert_eq!(names(CenteringYield::Below, false), paper);
    // The operator's orientation joins level 2; centring off or last.
    assert_eq!(
        names(CenteringYield::Off, true),
        named(&[("teleoperation", 6), ("swivel", 1)])
    );
    assert_eq!(
        names(CenteringYield::Below, true),
        named(&[("teleoperation", 6), ("swivel", 1), ("camera centering", 2)])
    );
}
