//! The operator's hand on the tool during hand-guiding, as the physics feels it: it
//! pulls the grip point toward a target like a spring-damper, with a bounded,
//! human-like force and reaction lag, and turns the tool upright as it goes, as a person
//! holding scissors to a hanging stem does (the blades must cross the stem: the tool's up
//! axis along it). The world applies it every physics step; where it pulls is the
//! operator model's choice (`operator::hand`).
//!
//! `f_wanted = sat(k (target − p) − c v, F_max)`,
//! `τ_wanted = sat(k_r (u × ẑ) − c_r ω, τ_max)` for the tool's up axis u and the
//! vertical ẑ (the heading about the vertical is left as it is); both follow with a
//! first-order lag τ (human neuromuscular bandwidth ≈ 1.5 Hz for τ = 0.1 s).

use nalgebra::{UnitQuaternion, Vector3};

use crate::spec::HandParams;

/// A hand pulling the tool toward a target.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    /// Where the hand wants the grip point, W, m.
    pub target_w: Vector3<f64>,
    /// How it pulls.
    pub params: HandParams,
    /// The tool's up axis (along the stem while harvesting), in the grip frame, unit.
    up_e: Vector3<f64>,
    applied: Vector3<f64>,
    applied_torque: Vector3<f64>,
}

/// What a spring-damper wants, bounded: sat(k e − c rate, max).
fn pull(error: Vector3<f64>, rate: &Vector3<f64>, k: f64, c: f64, max: f64) -> Vector3<f64> {
    let wanted = error * k - rate * c;
    let n = wanted.norm();
    if n > max {
        wanted * (max / n)
    } else {
        wanted
    }
}

/// `applied` moved toward `wanted` with a first-order lag `lag_s` over a step of `dt_s`.
fn lagged(lag_s: f64, applied: &mut Vector3<f64>, wanted: Vector3<f64>, dt_s: f64) -> Vector3<f64> {
    let alpha = if lag_s > 0.0 {
        (dt_s / lag_s).min(1.0)
    } else {
        1.0
    };
    *applied += (wanted - *applied) * alpha;
    *applied
}

impl Hand {
    /// A hand pulling toward `target_w` and turning the tool's `up_e` axis (in the grip
    /// frame) to the vertical.
    pub fn new(target_w: Vector3<f64>, params: &HandParams, up_e: Vector3<f64>) -> Self {
        Self {
            target_w,
            params: *params,
            up_e: up_e.normalize(),
            applied: Vector3::zeros(),
            applied_torque: Vector3::zeros(),
        }
    }

    /// Whether the hand turns the tool upright (and waits for it to be).
    pub fn turns(&self) -> bool {
        self.params.turn_stiffness_nm_rad > 0.0
    }

    /// The angle between the tool's up axis and the vertical, for the grip frame's
    /// orientation `r_we`, rad.
    pub fn tilt_rad(&self, r_we: &UnitQuaternion<f64>) -> f64 {
        (r_we * self.up_e).angle(&Vector3::z())
    }

    /// The torque applied this step (W), given the grip frame's orientation and the
    /// tool's angular velocity (W).
    pub fn torque(
        &mut self,
        r_we: &UnitQuaternion<f64>,
        angular_velocity_w: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let tilt = (r_we * self.up_e).cross(&Vector3::z());
        let wanted = pull(
            tilt,
            angular_velocity_w,
            p.turn_stiffness_nm_rad,
            p.turn_damping_nms_rad,
            p.max_torque_nm,
        );
        lagged(p.lag_s, &mut self.applied_torque, wanted, dt_s)
    }

    /// The force applied this step, given the grip point's position and velocity.
    pub fn force(
        &mut self,
        point_w: &Vector3<f64>,
        velocity_w: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let error = self.target_w - point_w;
        let wanted = pull(
            error,
            velocity_w,
            p.stiffness_n_m,
            p.damping_ns_m,
            p.max_force_n,
        );
        lagged(p.lag_s, &mut self.applied, wanted, dt_s)
    }

    /// The force being applied now.
    pub fn applied(&self) -> Vector3<f64> {
        self.applied
    }
}
