//! Trajectory generation for the harvest waypoints: minimum-jerk position and slerp
//! orientation on a common time law, giving x^d, v^d and a^d (eq. 4) for the
//! admittance task.
//!
//! With s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T: p(t) = p₀ + s Δp, and the orientation turns by
//! s θ about the fixed world axis k of o₁ ∗ o₀⁻¹ (the short way), so v = [Δp ṡ; θ k ṡ]
//! and a = [Δp s̈; θ k s̈]. The duration respects a linear and an angular speed cap: the
//! peak of ṡ is 1.875/T.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::spatial::Twist;
use crate::tasks::admittance::Reference;

/// One straight-line, minimum-jerk segment between two poses (in B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start pose.
    pub from: Isometry3<f64>,
    /// End pose.
    pub to: Isometry3<f64>,
    /// Duration, s (> 0).
    pub duration_s: f64,
}

impl Segment {
    /// A segment whose duration keeps the peak speeds under `max_speed_m_s` and
    /// `max_rate_rad_s`, and lasts at least `min_duration_s`.
    pub fn new(
        from: Isometry3<f64>,
        to: Isometry3<f64>,
        max_speed_m_s: f64,
        max_rate_rad_s: f64,
        min_duration_s: f64,
    ) -> Self {
        let distance = (to.translation.vector - from.translation.vector).norm();
        let angle = from.rotation.angle_to(&to.rotation);
        let duration_s = (1.875 * distance / max_speed_m_s.max(1e-9))
            .max(1.875 * angle / max_rate_rad_s.max(1e-9))
            .max(min_duration_s)
            .max(1e-3);
        Self {
            from,
            to,
            duration_s,
        }
    }

    /// The reference at time `t` from the segment's start (held at the ends).
    pub fn sample(&self, t: f64) -> Reference {
        let tau = (t / self.duration_s).clamp(0.0, 1.0);
        let s = min_jerk(tau);
        let (ds, dds) = if (0.0..1.0).contains(&tau) {
            let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / self.duration_s;
            let dds =
                60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (self.duration_s * self.duration_s);
            (ds, dds)
        } else {
            (0.0, 0.0)
        };
        let dp = self.to.translation.vector - self.from.translation.vector;
        let mut rel = self.to.rotation * self.from.rotation.inverse();
        if rel.w < 0.0 {
            rel = UnitQuaternion::new_unchecked(-rel.into_inner());
        }
        let axis_angle = rel.scaled_axis(); // θ k, short way
        let rotation = UnitQuaternion::from_scaled_axis(axis_angle * s) * self.from.rotation;
        let pose = Isometry3::from_parts(
            Translation3::from(self.from.translation.vector + dp * s),
            rotation,
        );
        let twist = stack(&(dp * ds), &(axis_angle * ds));
        let accel = stack(&(dp * dds), &(axis_angle * dds));
        Reference { pose, twist, accel }
    }

    /// Whether `t` (from the start) is past the end.
    pub fn finished(&self, t: f64) -> bool {
        t >= self.duration_s
    }
}

/// The minimum-jerk blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1] (clamped outside).
pub fn min_jerk(tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
}

fn stack(linear: &Vector3<f64>, angular: &Vector3<f64>) -> Twist {
    Twist::new(
        linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ends exact, speeds bounded, and v, a the time derivatives of the pose.
    #[test]
    fn minimum_jerk_segment_is_consistent() {
        let from = Isometry3::new(Vector3::new(0.3, -0.2, 1.2), Vector3::new(0.0, 1.5, 0.0));
        let to = Isometry3::new(Vector3::new(0.5, -0.3, 1.4), Vector3::new(0.4, 1.2, -0.3));
        let seg = Segment::new(from, to, 0.1, 0.5, 0.5);
        let end = seg.sample(seg.duration_s);
        assert!((end.pose.translation.vector - to.translation.vector).norm() < 1e-12);
        assert!(end.pose.rotation.angle_to(&to.rotation) < 1e-12);
        let h = 1e-5;
        let mut peak: f64 = 0.0;
        for k in 1..100 {
            let t = seg.duration_s * k as f64 / 100.0;
            let (a, b, c) = (seg.sample(t - h), seg.sample(t), seg.sample(t + h));
            let v_fd = (c.pose.translation.vector - a.pose.translation.vector) / (2.0 * h);
            let w_fd = (c.pose.rotation * a.pose.rotation.inverse()).scaled_axis() / (2.0 * h);
            let acc_fd = (c.twist - a.twist) / (2.0 * h);
            assert!((v_fd - b.twist.fixed_rows::<3>(0)).norm() < 1e-6);
            assert!((w_fd - b.twist.fixed_rows::<3>(3)).norm() < 1e-6);
            assert!((acc_fd - b.accel).norm() < 1e-4);
            peak = peak.max(b.twist.fixed_rows::<3>(0).norm());
        }
        assert!(peak <= 0.1 + 1e-9, "peak speed {peak}");
    }
}
