//! Helpers shared by the controller's integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use nalgebra::{DVector, Matrix6xX, UnitQuaternion};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, FrameId, RobotModel};

/// vinebench's own dual-arm URDF.
pub fn robot_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/vinebench_dual_arm.urdf")
}

/// The paper's 9-DoF harvesting chain on our robot.
pub fn right_arm() -> RobotModel {
    RobotModel::from_urdf_file(robot_urdf(), &ChainSpec::vinebench_right_arm())
        .expect("our URDF loads")
}

/// A reachable harvesting posture: arm raised forward, elbow bent, wrist pitched.
pub fn ready_pose() -> DVector<f64> {
    DVector::from_vec(vec![0.15, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2])
}

/// Small deterministic generator (SplitMix64) so tests need no RNG crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// A configuration inside the joint limits (±π where unlimited).
    pub fn config(&mut self, model: &RobotModel) -> DVector<f64> {
        DVector::from_iterator(
            model.dof(),
            model.limits().iter().map(|l| {
                let lo = if l.position_min.is_finite() {
                    l.position_min
                } else {
                    -std::f64::consts::PI
                };
                let hi = if l.position_max.is_finite() {
                    l.position_max
                } else {
                    std::f64::consts::PI
                };
                self.uniform(lo, hi)
            }),
        )
    }
}

/// Jacobian of `frame` by central finite differences of forward kinematics:
/// linear rows from positions, angular rows from log(R(q+h) R(q−h)ᵀ) / 2h.
pub fn finite_difference_jacobian(
    model: &RobotModel,
    frame: FrameId,
    q: &DVector<f64>,
    h: f64,
) -> Matrix6xX<f64> {
    let mut j = Matrix6xX::zeros(model.dof());
    for i in 0..model.dof() {
        let mut qp = q.clone();
        let mut qm = q.clone();
        qp[i] += h;
        qm[i] -= h;
        let xp = Kinematics::new(model, &qp)
            .unwrap()
            .frame_pose(model, frame);
        let xm = Kinematics::new(model, &qm)
            .unwrap()
            .frame_pose(model, frame);
        let v = (xp.translation.vector - xm.translation.vector) / (2.0 * h);
        let dr: UnitQuaternion<f64> = xp.rotation * xm.rotation.inverse();
        let w = dr.scaled_axis() / (2.0 * h);
        for r in 0..3 {
            j[(r, i)] = v[r];
            j[(r + 3, i)] = w[r];
        }
    }
    j
}

/// Largest entry-wise difference between the analytic and finite-difference Jacobians
/// of `frame` at `q`.
pub fn jacobian_error(model: &RobotModel, frame: FrameId, q: &DVector<f64>) -> f64 {
    let k = Kinematics::new(model, q).unwrap();
    let analytic = k.frame_jacobian(model, frame);
    let numeric = finite_difference_jacobian(model, frame, q, 1e-6);
    (analytic - numeric).abs().max()
}

/// The robots directory of the `example-robot-data` package (PyPI), if installed.
/// `.ci/run` installs it and sets VINEBENCH_EXAMPLE_ROBOT_DATA; without it the tests
/// that need third-party URDFs say that they skipped.
pub fn example_robot_data() -> Option<PathBuf> {
    let dir = PathBuf::from(std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA")?);
    dir.join("robots").is_dir().then_some(dir)
}
