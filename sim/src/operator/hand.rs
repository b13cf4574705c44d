//! The operator's hand on the tool during hand-guiding: it pulls the grip point toward a
//! target like a spring-damper, with a bounded, human-like force and reaction lag.
//!
//! `f_wanted = sat(k (target − p) − c v, F_max)`; the applied force follows it with a
//! first-order lag τ (human neuromuscular bandwidth ≈ 1.5 Hz for τ = 0.1 s).

use nalgebra::Vector3;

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
    /// Reaction lag of the applied force, s (default 0.1).
    pub lag_s: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            stiffness_n_m: 300.0,
            damping_ns_m: 40.0,
            max_force_n: 30.0,
            lag_s: 0.1,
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
    applied: Vector3<f64>,
}

impl Hand {
    /// A hand pulling toward `target_w`.
    pub fn new(target_w: Vector3<f64>, params: &HandParams) -> Self {
        Self {
            target_w,
            params: *params,
            applied: Vector3::zeros(),
        }
    }

    /// The force applied this step, given the grip point's position and velocity.
    pub fn force(
        &mut self,
        point_w: &Vector3<f64>,
        velocity_w: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let mut wanted = (self.target_w - point_w) * p.stiffness_n_m - velocity_w * p.damping_ns_m;
        let n = wanted.norm();
        if n > p.max_force_n {
            wanted *= p.max_force_n / n;
        }
        let alpha = if p.lag_s > 0.0 {
            (dt_s / p.lag_s).min(1.0)
        } else {
            1.0
        };
        self.applied += (wanted - self.applied) * alpha;
        self.applied
    }

    /// The force being applied now.
    pub fn applied(&self) -> Vector3<f64> {
        self.applied
    }
}
