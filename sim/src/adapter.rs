//! The one place where Rapier's glam types (f32) meet the controller's nalgebra types (f64).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// nalgebra → glam vector.
pub fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// glam → nalgebra vector.
pub fn from_vec(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra → glam rotation.
pub fn to_rot(q: &UnitQuaternion<f64>) -> Rotation {
    let c = q.coords;
    Rotation::from_xyzw(c.x as f32, c.y as f32, c.z as f32, c.w as f32).normalize()
}

/// glam → nalgebra rotation.
pub fn from_rot(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

/// nalgebra → glam pose.
pub fn to_pose(x: &Isometry3<f64>) -> Pose {
    Pose::from_parts(to_vec(&x.translation.vector), to_rot(&x.rotation))
}

/// glam → nalgebra pose.
pub fn from_pose(x: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(from_vec(x.translation)),
        from_rot(x.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let x = Isometry3::new(Vector3::new(0.1, -2.0, 3.5), Vector3::new(0.3, -0.2, 1.1));
        let back = from_pose(&to_pose(&x));
        assert!((back.translation.vector - x.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&x.rotation) < 1e-6);
        let p = Vector3::new(0.2, 0.4, -0.7);
        let moved = from_vec(to_pose(&x).transform_point(to_vec(&p)));
        assert!((moved - (x * nalgebra::Point3::from(p)).coords).norm() < 1e-6);
    }
}
