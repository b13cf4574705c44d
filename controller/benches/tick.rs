//! One full control tick of the paper's stack on the 9-DoF right-arm chain:
//! kinematics + level-1 box (CBF ∩ velocity limits) + 6-D admittance level + HQP solve.
//!
//! `cargo bench -p vinebench-controller --bench tick`
//!
//! Criterion measures the tick on a moving reference in the two regimes (box free, and
//! joints at bounds), then a latency run times every tick of a harvesting reach
//! (min-jerk, 32 cm in 2.5 s, which drives the 0.07 m/s torso lift and other joints
//! into their bounds on two thirds of the ticks) and prints median, p90, p99 and max.

use criterion::Criterion;
use nalgebra::{DVector, Isometry3, Translation3, Vector3};
use std::hint::black_box;
use std::time::Instant;
use vinebench_controller::hqp::solver::{LevelStatus, MinimumNorm};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::tasks::admittance::Reference;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

const TS: f64 = 0.01;

fn model() -> RobotModel {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/robot/vinebench_dual_arm.urdf"
    );
    RobotModel::from_urdf_file(urdf, &ChainSpec::vinebench_right_arm()).expect("URDF")
}

fn start_pose() -> DVector<f64> {
    DVector::from_vec(vec![0.05, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2])
}

/// The reference of a min-jerk reach by `reach` over `duration`, at tick k.
fn reach_reference(
    start: &Isometry3<f64>,
    reach: Vector3<f64>,
    duration: f64,
    k: usize,
) -> Reference {
    let tau = (k as f64 * TS / duration).clamp(0.0, 1.0);
    let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau).powi(2) / duration;
    let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (duration * duration);
    let mut twist = Twist::zeros();
    let mut accel = Twist::zeros();
    twist.fixed_rows_mut::<3>(0).copy_from(&(reach * ds));
    accel.fixed_rows_mut::<3>(0).copy_from(&(reach * dds));
    let pose = Isometry3::from_parts(
        Translation3::from(start.translation.vector + reach * s),
        start.rotation,
    );
    Reference { pose, twist, accel }
}

/// Criterion: a slow reach (box free) and a fast one (joints at bounds), looping.
fn criterion_ticks(c: &mut Criterion) {
    let model = model();
    let q0 = start_pose();
    let x0 = *Kinematics::new(&model, &q0).unwrap().x_be();
    let zero = Wrench::zeros();
    for (name, reach, duration) in [
        (
            "tick, box free (8 cm reach in 4 s)",
            Vector3::new(0.06, -0.02, 0.05),
            4.0,
        ),
        (
            "tick, joints at bounds (32 cm reach in 2.5 s)",
            Vector3::new(0.25, -0.05, 0.20),
            2.5,
        ),
    ] {
        let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
        let ticks = (duration / TS) as usize;
        let mut q = q0.clone();
        let mut k = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                let reference = reach_reference(&x0, reach, duration, k % ticks);
                let out = ctl
                    .tick(
                        black_box(&q),
                        ModeCommand::Autonomous {
                            reference: &reference,
                            wrench: &zero,
                        },
                    )
                    .unwrap();
                k += 1;
                q = if k % ticks == 0 {
                    q0.clone()
                } else {
                    &q + &out.solution.qdot * TS
                };
                black_box(out.solution.qdot[0])
            })
        });
    }
}

/// Times every tick of 30 repetitions of the fast reach and prints the distribution.
fn latency_run() {
    let model = model();
    let q0 = start_pose();
    let x0 = *Kinematics::new(&model, &q0).unwrap().x_be();
    let (reach, duration) = (Vector3::new(0.25, -0.05, 0.20), 2.5);
    let zero = Wrench::zeros();
    let mut samples = Vec::new();
    let (mut free, mut pinned, mut qp) = (0, 0, 0);
    for _ in 0..30 {
        let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
        let mut q = q0.clone();
        for k in 0..=((duration + 0.5) / TS) as usize {
            let reference = reach_reference(&x0, reach, duration, k);
            let t0 = Instant::now();
            let out = ctl
                .tick(
                    &q,
                    ModeCommand::Autonomous {
                        reference: &reference,
                        wrench: &zero,
                    },
                )
                .unwrap();
            samples.push(t0.elapsed().as_secs_f64() * 1e6);
            match (&out.solution.levels[0].status, &out.solution.min_norm) {
                (_, MinimumNorm::Qp) => qp += 1,
                (LevelStatus::ActiveSet { pinned_joints: 0 }, _) => free += 1,
                (LevelStatus::ActiveSet { .. }, _) => pinned += 1,
                _ => qp += 1,
            }
            q += &out.solution.qdot * TS;
        }
    }
    samples.sort_by(f64::total_cmp);
    let at = |p: f64| samples[((samples.len() - 1) as f64 * p).round() as usize];
    println!("\nlatency of {} ticks of the fast reach (µs): median {:.1}, p90 {:.1}, p99 {:.1}, max {:.1}",
        samples.len(), at(0.5), at(0.9), at(0.99), at(1.0));
    println!("  {free} ticks with the box free, {pinned} with joints at bounds (active set), {qp} needing a Clarabel QP");
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    criterion_ticks(&mut criterion);
    criterion.final_summary();
    latency_run();
}
