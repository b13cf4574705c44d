//! Small spatial-algebra helpers shared by the tasks.
//!
//! Twists are `[v; ω]` and wrenches `[f; μ]`, both 6-vectors with the linear part first.

use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};

/// An end-effector twist `[v; ω]` (m/s, rad/s).
pub type Twist = Vector6<f64>;
/// A wrench `[f; μ]` (N, N·m).
pub type Wrench = Vector6<f64>;

/// Orientation error of `o` with respect to the desired `o_d`: the vector part of
/// `o ∗ o_d⁻¹` after forcing its scalar part ≥ 0, so that q and −q (the same rotation)
/// give the same error and the error never asks for the long way round.
/// For a small rotation by angle θ about unit axis k (in the base frame), it is ≈ (θ/2)·k.
pub fn orientation_error(o: &UnitQuaternion<f64>, o_d: &UnitQuaternion<f64>) -> Vector3<f64> {
    let e = o.quaternion() * o_d.quaternion().conjugate();
    if e.w < 0.0 {
        -e.imag()
    } else {
        e.imag()
    }
}

/// The cross-product matrix: `skew(a) * b == a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}
