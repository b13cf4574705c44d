//! The operator's hand on the tool during hand-guiding: it pulls the grip point toward a
//! target like a spring-damper, with a bounded, human-like force and reaction lag, and
//! turns the tool upright as it goes, as a person holding scissors to a hanging stem
//! does (the blades must cross the stem: the tool's up axis along it).
//!
//! `f_wanted = sat(k (target − p) − c v, F_max)`,
//! `τ_wanted = sat(k_r (u × ẑ) − c_r ω, τ_max)` for the tool's up axis u and the
//! vertical ẑ (the heading about the vertical is left as it is); both follow with a
//! first-order lag τ (human neuromuscular bandwidth ≈ 1.5 Hz for τ = 0.1 s).

use nalgebra::{UnitQuaternion, Vector3};

/// How the operator's hand pulls (human-like defaults).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Spring toward the target, N/m (default 300).
    pub stiffness_n_m: f64,
    /// Damping, N·s/m (default 40).
    pub damping_ns_m: f64,
    /// Largest force, N (default 30).
    pub max_force_n: f64,
    /// Reaction lag of the applied force and torque, s (default 0.1).
    pub lag_s: f64,
    /// Spring turning the tool's up axis to the vertical, N·m/rad (default 6; 0: the
    /// hand does not turn the tool, and lets go of it whatever its tilt).
    pub turn_stiffness_nm_rad: f64,
    /// Damping of the tool's turning, N·m·s/rad (default 0.5).
    pub turn_damping_nms_rad: f64,
    /// Largest torque of the wrist, N·m (default 4: a comfortable grip, well under
    /// the 8–10 N·m a wrist can give).
    pub max_torque_nm: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            stiffness_n_m: 300.0,
            damping_ns_m: 40.0,
            max_force_n: 30.0,
            lag_s: 0.1,
            turn_stiffness_nm_rad: 6.0,
            turn_damping_nms_rad: 0.5,
            max_torque_nm: 4.0,
        }
    }
}

impl HandParams {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.positive("stiffness_n_m", self.stiffness_n_m);
        c.non_negative("damping_ns_m", self.damping_ns_m);
        c.positive("max_force_n", self.max_force_n);
        c.non_negative("lag_s", self.lag_s);
        c.non_negative("turn_stiffness_nm_rad", self.turn_stiffness_nm_rad);
        c.non_negative("turn_damping_nms_rad", self.turn_damping_nms_rad);
        c.non_negative("max_torque_nm", self.max_torque_nm);
        c.finish()
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The wrist turns a tilted tool back upright, with a bounded torque, and leaves an
    /// upright one (and its heading about the vertical) alone.
    #[test]
    fn the_hand_turns_the_tool_upright_with_a_bounded_torque() {
        let params = HandParams {
            lag_s: 0.0,
            ..HandParams::default()
        };
        let mut hand = Hand::new(Vector3::zeros(), &params, Vector3::y());
        // Grip frame with its y axis up: upright, whatever the heading.
        let upright =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0) * upright;
        for r in [upright, turned] {
            assert!(hand.tilt_rad(&r) < 1e-12);
            assert!(hand.torque(&r, &Vector3::zeros(), 0.01).norm() < 1e-12);
        }
        // Tilted 0.3 rad about x: the torque turns it back (about −x), k_r sin 0.3.
        let tilted = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3) * upright;
        assert!((hand.tilt_rad(&tilted) - 0.3).abs() < 1e-12);
        let torque = hand.torque(&tilted, &Vector3::zeros(), 0.01);
        let expected = -6.0 * 0.3f64.sin();
        assert!(
            (torque - Vector3::new(expected, 0.0, 0.0)).norm() < 1e-12,
            "{torque}"
        );
        // Tilted a radian and a half: the wrist gives at most its 4 N·m.
        let far = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1.5) * upright;
        assert!((hand.torque(&far, &Vector3::zeros(), 0.01).norm() - 4.0).abs() < 1e-12);
        // Turning toward upright is damped.
        let damped = hand.torque(&tilted, &Vector3::new(-1.0, 0.0, 0.0), 0.01);
        assert!((damped.x - (expected + 0.5)).abs() < 1e-12, "{damped}");
        assert!(hand.turns());
        // No turning spring: no torque at rest, and the operator does not wait for it.
        let still = HandParams {
            turn_stiffness_nm_rad: 0.0,
            ..params
        };
        let mut hand = Hand::new(Vector3::zeros(), &still, Vector3::y());
        assert!(!hand.turns());
        assert!(hand.torque(&far, &Vector3::zeros(), 0.01).norm() < 1e-12);
    }
}
