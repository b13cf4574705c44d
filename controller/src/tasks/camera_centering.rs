//! Keep a point (the bunch) at the centre of the wrist camera image (paper sec. V:
//! during teleoperation "the orientation … is controlled by the robot … to keep the
//! grape at the center of the image view").
//!
//! Task variable: the point's normalised image coordinates s = (x/z, y/z) in the
//! optical frame C (z forward, x right, y down). For a point fixed in B,
//! ṡ = L(s, Z) · [v_c; ω_c] with the classic interaction matrix
//!
//! ```text
//! L = | −1/Z   0    x/Z   x·y     −(1+x²)   y |
//!     |  0    −1/Z  y/Z   1+y²    −x·y     −x |
//! ```
//!
//! and [v_c; ω_c] the camera twist in C = diag(R_bcᵀ, R_bcᵀ) · J_c q̇. The rows ask
//! ṡ = −k s. When the point is behind or too close to the camera, s is meaningless; the
//! rows then turn the optical axis toward the point instead, ω ∝ z_c × d.

use nalgebra::{DMatrix, DVector, Matrix2x6, Matrix6xX, Vector3};

use super::{require_positive, saturate, Task};
use crate::error::Result;
use crate::hqp::Rows;
use crate::kinematics::Kinematics;
use crate::model::{FrameId, RobotModel};

/// Image-centring of a point in the wrist camera: 2 equality rows.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCenteringTask {
    camera: FrameId,
    gain: f64,
    weight: f64,
    min_depth_m: f64,
}

impl CameraCenteringTask {
    /// Centres points in `camera_frame` (a frame of `model`, optical convention).
    pub fn new(model: &RobotModel, camera_frame: &str, gain: f64, weight: f64) -> Result<Self> {
        let camera = model.frame(camera_frame)?;
        require_positive("camera centering", &[("gain", gain), ("weight", weight)])?;
        Ok(Self {
            camera,
            gain,
            weight,
            min_depth_m: 0.05,
        })
    }

    /// Normalised image coordinates (x/z, y/z) and depth of `target_b` (a point in B),
    /// or `None` when it is behind or nearer than the minimum depth.
    pub fn image_point(
        &self,
        model: &RobotModel,
        kinematics: &Kinematics,
        target_b: &Vector3<f64>,
    ) -> Option<(f64, f64, f64)> {
        let x_bc = kinematics.frame_pose(model, self.camera);
        let p = x_bc.inverse_transform_point(&(*target_b).into());
        (p.z > self.min_depth_m).then(|| (p.x / p.z, p.y / p.z, p.z))
    }

    /// This tick's rows for the point `target_b` (in B).
    pub fn rows(
        &self,
        model: &RobotModel,
        kinematics: &Kinematics,
        target_b: &Vector3<f64>,
    ) -> Rows {
        let x_bc = kinematics.frame_pose(model, self.camera);
        let r_cb = x_bc.rotation.inverse().to_rotation_matrix();
        let j_b = kinematics.frame_jacobian(model, self.camera);
        let n = j_b.ncols();
        // Camera twist in C: rotate both halves of the Jacobian into the optical frame.
        // (Products written in place: the same gemm as `r_cb * J`, without temporaries.)
        let mut j_c = Matrix6xX::zeros(n);
        j_c.fixed_rows_mut::<3>(0)
            .gemm(1.0, r_cb.matrix(), &j_b.fixed_rows::<3>(0), 0.0);
        j_c.fixed_rows_mut::<3>(3)
            .gemm(1.0, r_cb.matrix(), &j_b.fixed_rows::<3>(3), 0.0);

        let (l, target) = match self.image_point(model, kinematics, target_b) {
            Some((x, y, z)) => {
                let l = Matrix2x6::new(
                    -1.0 / z,
                    0.0,
                    x / z,
                    x * y,
                    -(1.0 + x * x),
                    y,
                    0.0,
                    -1.0 / z,
                    y / z,
                    1.0 + y * y,
                    -x * y,
                    -x,
                );
                (l, [-self.gain * x, -self.gain * y])
            }
            None => {
                // Rotate the optical axis toward the point: ω_c = k (z × d) in C, and
                // constrain only its x/y components (rotation about z is free).
                let d = x_bc.inverse_transform_point(&(*target_b).into()).coords;
                let w = saturate(Vector3::z().cross(&d.normalize()) * self.gain, self.gain);
                let mut l = Matrix2x6::zeros();
                l[(0, 3)] = 1.0;
                l[(1, 4)] = 1.0;
                (l, [w.x, w.y])
            }
        };
        let mut jacobian = DMatrix::zeros(2, n);
        jacobian.gemm(1.0, &l, &j_c, 0.0); // L J_c
        Rows::equality(
            jacobian,
            DVector::from_column_slice(&target),
            DVector::from_element(2, self.weight),
        )
    }
}

/// Input of [`CameraCenteringTask`] as a [`Task`].
#[derive(Debug, Clone, Copy)]
pub struct CenteringInput<'a> {
    /// The robot model (to find the camera frame).
    pub model: &'a RobotModel,
    /// The point to centre, in B.
    pub target_b: Vector3<f64>,
}

impl Task for CameraCenteringTask {
    type Input<'a> = CenteringInput<'a>;

    fn dim(&self) -> usize {
        2
    }

    fn update(&self, kinematics: &Kinematics, input: CenteringInput<'_>) -> Rows {
        self.rows(input.model, kinematics, &input.target_b)
    }
}
