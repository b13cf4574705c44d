//! Small spatial-algebra helpers shared by the tasks.
//!
//! Twists are `[v; ω]` and wrenches `[f; μ]`, both 6-vectors with the linear part first.

use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};

/// A 6-vector with a meaning: two of them cannot be mixed up (a wrench is not a
/// twist), yet each reads like the `Vector6` it wraps (`Deref`), and adds, subtracts
/// and scales with its own kind.
macro_rules! spatial_vector {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name(pub Vector6<f64>);

        impl $name {
            /// All zeros.
            pub fn zeros() -> Self {
                Self(Vector6::zeros())
            }

            /// From its six components, linear part first.
            pub fn new(x: f64, y: f64, z: f64, rx: f64, ry: f64, rz: f64) -> Self {
                Self(Vector6::new(x, y, z, rx, ry, rz))
            }

            /// From its linear and angular parts.
            pub fn from_parts(linear: &Vector3<f64>, angular: &Vector3<f64>) -> Self {
                Self(Vector6::new(
                    linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
                ))
            }

            /// Component `i` from `f(i)`.
            pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
                Self(Vector6::from_fn(|i, _| f(i)))
            }

            /// The linear part (rows 1–3).
            pub fn linear(&self) -> Vector3<f64> {
                self.0.fixed_rows::<3>(0).into_owned()
            }

            /// The angular part (rows 4–6).
            pub fn angular(&self) -> Vector3<f64> {
                self.0.fixed_rows::<3>(3).into_owned()
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                std::fmt::Display::fmt(&self.0, f)
            }
        }

        impl From<Vector6<f64>> for $name {
            fn from(v: Vector6<f64>) -> Self {
                Self(v)
            }
        }

        impl std::ops::Deref for $name {
            type Target = Vector6<f64>;
            fn deref(&self) -> &Vector6<f64> {
                &self.0
            }
        }

        impl std::ops::DerefMut for $name {
            fn deref_mut(&mut self) -> &mut Vector6<f64> {
                &mut self.0
            }
        }

        impl std::ops::Add for $name {
            type Output = Self;
            fn add(self, other: Self) -> Self {
                Self(self.0 + other.0)
            }
        }

        impl std::ops::Sub for $name {
            type Output = Self;
            fn sub(self, other: Self) -> Self {
                Self(self.0 - other.0)
            }
        }

        impl std::ops::Neg for $name {
            type Output = Self;
            fn neg(self) -> Self {
                Self(-self.0)
            }
        }

        impl std::ops::Mul<f64> for $name {
            type Output = Self;
            fn mul(self, k: f64) -> Self {
                Self(self.0 * k)
            }
        }

        impl std::ops::Div<f64> for $name {
            type Output = Self;
            fn div(self, k: f64) -> Self {
                Self(self.0 / k)
            }
        }

        impl std::ops::AddAssign for $name {
            fn add_assign(&mut self, other: Self) {
                self.0 += other.0;
            }
        }

        impl std::ops::SubAssign for $name {
            fn sub_assign(&mut self, other: Self) {
                self.0 -= other.0;
            }
        }
    };
}

spatial_vector!(
    /// An end-effector twist `[v; ω]` (m/s, rad/s).
    Twist
);
spatial_vector!(
    /// A wrench `[f; μ]` (N, N·m).
    Wrench
);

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
