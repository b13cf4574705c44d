//! One full control tick of the paper's stack on the 9-DoF right-arm chain:
//! kinematics + level-1 box (CBF ∩ velocity limits) + 6-D admittance level + HQP solve.
//!
//! `cargo bench -p vinebench-controller --bench tick`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DVector, Vector6};
use std::hint::black_box;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::Wrench;
use vinebench_controller::tasks::admittance::Reference;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

fn model() -> RobotModel {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/robot/vinebench_dual_arm.urdf");
    RobotModel::from_urdf_file(urdf, &ChainSpec::vinebench_right_arm()).expect("URDF")
}

fn bench_tick(c: &mut Criterion) {
    let model = model();
    let q0 = DVector::from_vec(vec![0.15, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2]);
    let x0 = *Kinematics::new(&model, &q0).unwrap().x_be();
    let mut ctl = ArmController::new(model, &ControllerConfig::default()).unwrap();
    let wrench = Wrench::new(1.0, -0.5, 0.2, 0.0, 0.05, 0.0);
    // A moving reference so that every tick is a new problem, as on the robot; q follows
    // the commands so the kinematics change too.
    let mut q = q0.clone();
    let mut k = 0u64;
    c.bench_function("control tick (kinematics + CBF box + admittance HQP)", |b| {
        b.iter(|| {
            let t = (k % 400) as f64 * 0.01;
            k += 1;
            let twist = Vector6::new(0.05 * t.sin(), 0.03 * t.cos(), 0.02, 0.05 * t.cos(), 0.0, 0.0);
            let reference = Reference { pose: x0, twist, accel: Vector6::zeros() };
            let out = ctl.tick(black_box(&q), ModeCommand::Autonomous { reference: &reference, wrench: &wrench }).unwrap();
            // Stay near the start: integrate, and restart the excursion every 4 s.
            q = if k % 400 == 0 { q0.clone() } else { &q + &out.solution.qdot * 0.01 };
            black_box(out.solution.qdot[0])
        })
    });
}

/// The parts of the tick, to see where the time goes.
fn bench_parts(c: &mut Criterion) {
    use vinebench_controller::hqp::solver::{HqpSettings, HqpSolver};
    use vinebench_controller::hqp::{Level, Stack};
    use vinebench_controller::tasks::admittance::{AdmittanceGains, AdmittanceInput, AdmittanceTask};
    use vinebench_controller::tasks::joint_limits::JointLimitBox;
    use vinebench_controller::tasks::Task;
    let model = model();
    let q0 = DVector::from_vec(vec![0.15, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2]);
    c.bench_function("part: kinematics", |b| b.iter(|| Kinematics::new(&model, black_box(&q0)).unwrap()));
    let kin = Kinematics::new(&model, &q0).unwrap();
    let limits = JointLimitBox::new(&model, 20.0, 0.01, 1e-3).unwrap();
    let adm = AdmittanceTask::new(AdmittanceGains::PAPER).unwrap();
    let reference = Reference::hold(*kin.x_be());
    let wrench = Wrench::new(1.0, -0.5, 0.2, 0.0, 0.05, 0.0);
    let v_prev = Vector6::new(0.01, 0.02, 0.0, 0.0, 0.0, 0.01);
    let input = AdmittanceInput { reference: &reference, wrench: &wrench, v_prev: &v_prev };
    c.bench_function("part: box + admittance rows", |b| {
        b.iter(|| (limits.joint_box(black_box(&q0)), adm.update(&kin, input)))
    });
    let stack = Stack { joint_box: limits.joint_box(&q0), levels: vec![Level::new("adm", adm.update(&kin, input))] };
    let mut hqp = HqpSolver::new(HqpSettings::default());
    c.bench_function("part: HQP solve (box inactive)", |b| b.iter(|| hqp.solve(black_box(&stack)).unwrap()));
    // Saturate the torso lift: a fast upward TCP motion.
    let up = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
    let input = AdmittanceInput { reference: &reference, wrench: &wrench, v_prev: &up };
    let stack = Stack { joint_box: limits.joint_box(&q0), levels: vec![Level::new("adm", adm.update(&kin, input))] };
    c.bench_function("part: HQP solve (box active)", |b| b.iter(|| hqp.solve(black_box(&stack)).unwrap()));
}

criterion_group!(benches, bench_tick, bench_parts);
criterion_main!(benches);
