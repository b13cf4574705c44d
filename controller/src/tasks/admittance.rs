//! Admittance control (paper sec. IV-A) and hand-guiding (eq. 14–15).
//!
//! `h` is the external wrench the environment or the human applies **to** the
//! end-effector, `[f; μ]` at the TCP E, expressed in the base B. (A wrist F/T sensor
//! measures the opposite, the reaction; convert before calling.) The virtual dynamics
//!
//! ```text
//! K_M (a − a^d) + K_D (v − v^d) + K_P e = h,   e = [p − p^d; vec(o ∗ o_d⁻¹)],   a ≈ (v − v_prev)/Ts
//! ```
//!
//! solved for v give the level-2 equality
//!
//! ```text
//! (K_M/Ts + K_D) J q̇ = h + K_M a^d + (K_M/Ts) v_prev + K_D v^d − K_P e
//! ```
//!
//! so a push moves the end-effector along the push, and with h = 0, K_P = 0 the
//! end-effector tracks v^d exactly. The paper's eq. (11)–(12) write the sensor's reaction
//! wrench and the a^d term with the opposite sign; this module does not.
//!
//! Numerics: D = K_M/Ts + K_D is diagonal and positive (≈ 2253 and 327 for the paper's
//! gains), so the rows are divided by D, giving the equivalent velocity task
//! `J q̇ = v_adm`. The slack weight Q_w = D² / max(D²) keeps the paper's trade-off
//! between rows when the task is infeasible, with well-scaled numbers.

use nalgebra::{DMatrix, DVector, Isometry3, Vector6};

use super::Task;
use crate::error::{ControllerError, Result};
use crate::hqp::Rows;
use crate::kinematics::Kinematics;
use crate::spatial::{orientation_error, Twist, Wrench};

/// Diagonal admittance parameters and the control period.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct AdmittanceGains {
    /// Virtual mass diag K_M: kg (rows 1–3), kg·m² (rows 4–6).
    pub k_m: [f64; 6],
    /// Virtual damping diag K_D: N·s/m, N·m·s/rad.
    pub k_d: [f64; 6],
    /// Virtual stiffness diag K_P: N/m, N·m/rad.
    pub k_p: [f64; 6],
    /// Control period Ts, s. Not read from a scenario file: the bench sets it to the
    /// plant's control period (`physics.dt_s × physics.steps_per_tick`).
    #[serde(skip)]
    pub ts_s: f64,
}

impl Default for AdmittanceGains {
    fn default() -> Self {
        Self::PAPER
    }
}

impl AdmittanceGains {
    /// The paper's values (sec. V): Ts = 0.01 s, K_M = diag(20,20,20,3,3,3),
    /// K_D = diag(253,253,253,27,27,27), K_P = 0.
    pub const PAPER: AdmittanceGains = AdmittanceGains {
        k_m: [20.0, 20.0, 20.0, 3.0, 3.0, 3.0],
        k_d: [253.0, 253.0, 253.0, 27.0, 27.0, 27.0],
        k_p: [0.0; 6],
        ts_s: 0.01,
    };

    /// Checks every gain is finite and non-negative, with K_M/Ts + K_D > 0.
    pub fn validate(&self) -> Result<()> {
        let invalid = |name: &str, problem: String| ControllerError::InvalidParameter {
            name: name.into(),
            problem,
        };
        if !(self.ts_s.is_finite() && self.ts_s > 0.0) {
            return Err(invalid("ts_s", format!("{} must be > 0", self.ts_s)));
        }
        for (name, g) in [("k_m", &self.k_m), ("k_d", &self.k_d), ("k_p", &self.k_p)] {
            if let Some(v) = g.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(invalid(name, format!("{v} must be finite and ≥ 0")));
            }
        }
        if let Some(i) = (0..6).find(|&i| self.k_m[i] / self.ts_s + self.k_d[i] <= 0.0) {
            return Err(invalid("k_d", format!("row {i}: K_M/Ts + K_D must be > 0")));
        }
        Ok(())
    }

    /// D = K_M/Ts + K_D, the diagonal factor of the admittance rows.
    pub fn row_scale(&self) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.k_m[i] / self.ts_s + self.k_d[i])
    }
}

/// Desired end-effector motion from the trajectory generator (eq. 4), all in B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// x^d: desired pose of E.
    pub pose: Isometry3<f64>,
    /// v^d = [ṗ^d; ω^d].
    pub twist: Twist,
    /// a^d = [p̈^d; α^d].
    pub accel: Twist,
}

impl Reference {
    /// Standing still at `pose`.
    pub fn hold(pose: Isometry3<f64>) -> Self {
        Self {
            pose,
            twist: Twist::zeros(),
            accel: Twist::zeros(),
        }
    }
}

/// What the admittance task reads each tick.
#[derive(Debug, Clone, Copy)]
pub struct AdmittanceInput<'a> {
    /// Desired motion.
    pub reference: &'a Reference,
    /// External wrench h applied to E, at E, in B (compensated for tool and payload).
    pub wrench: &'a Wrench,
    /// End-effector twist at the previous tick, v(t − Ts).
    pub v_prev: &'a Twist,
}

/// The autonomous-mode admittance task: 6 equality rows.
#[derive(Debug, Clone, PartialEq)]
pub struct AdmittanceTask {
    gains: AdmittanceGains,
    scale: Vector6<f64>,
    weight: Vector6<f64>,
}

impl AdmittanceTask {
    /// A task with validated gains.
    pub fn new(gains: AdmittanceGains) -> Result<Self> {
        gains.validate()?;
        let scale = gains.row_scale();
        let d2 = scale.component_mul(&scale);
        let weight = d2 / d2.max();
        Ok(Self {
            gains,
            scale,
            weight,
        })
    }

    /// The gains in use.
    pub fn gains(&self) -> &AdmittanceGains {
        &self.gains
    }

    /// The commanded end-effector twist v_adm that the rows ask J q̇ to equal.
    pub fn commanded_twist(&self, x_be: &Isometry3<f64>, input: &AdmittanceInput<'_>) -> Twist {
        let g = &self.gains;
        let r = input.reference;
        let mut e = Vector6::zeros();
        e.fixed_rows_mut::<3>(0)
            .copy_from(&(x_be.translation.vector - r.pose.translation.vector));
        e.fixed_rows_mut::<3>(3)
            .copy_from(&orientation_error(&x_be.rotation, &r.pose.rotation));
        Twist::from_fn(|i| {
            let rhs = input.wrench[i]
                + g.k_m[i] * r.accel[i]
                + g.k_m[i] / g.ts_s * input.v_prev[i]
                + g.k_d[i] * r.twist[i]
                - g.k_p[i] * e[i];
            rhs / self.scale[i]
        })
    }
}

impl Task for AdmittanceTask {
    type Input<'a> = AdmittanceInput<'a>;

    fn dim(&self) -> usize {
        6
    }

    fn update(&self, kinematics: &Kinematics, input: AdmittanceInput<'_>) -> Rows {
        let v = self.commanded_twist(kinematics.x_be(), &input);
        Rows::equality(
            DMatrix::from_column_slice(6, kinematics.j_be().ncols(), kinematics.j_be().as_slice()),
            DVector::from_column_slice(v.as_slice()),
            DVector::from_column_slice(self.weight.as_slice()),
        )
    }
}

/// Hand-guiding (eq. 14–15): the admittance law with K_P = 0 and a^d = v^d = 0. Under a
/// constant push h the end-effector settles at v = K_D⁻¹ h (10 N → 3.95 cm/s).
#[derive(Debug, Clone, PartialEq)]
pub struct HandGuidingTask {
    inner: AdmittanceTask,
}

/// What the hand-guiding task reads each tick.
#[derive(Debug, Clone, Copy)]
pub struct HandGuidingInput<'a> {
    /// External wrench h applied to E by the human, at E, in B.
    pub wrench: &'a Wrench,
    /// End-effector twist at the previous tick.
    pub v_prev: &'a Twist,
}

impl HandGuidingTask {
    /// Hand-guiding with the mass and damping of `gains` (their K_P is ignored).
    pub fn new(gains: AdmittanceGains) -> Result<Self> {
        Ok(Self {
            inner: AdmittanceTask::new(AdmittanceGains {
                k_p: [0.0; 6],
                ..gains
            })?,
        })
    }

    /// The commanded end-effector twist.
    pub fn commanded_twist(&self, x_be: &Isometry3<f64>, input: &HandGuidingInput<'_>) -> Twist {
        let rest = Reference::hold(*x_be);
        self.inner.commanded_twist(
            x_be,
            &AdmittanceInput {
                reference: &rest,
                wrench: input.wrench,
                v_prev: input.v_prev,
            },
        )
    }
}

impl Task for HandGuidingTask {
    type Input<'a> = HandGuidingInput<'a>;

    fn dim(&self) -> usize {
        6
    }

    fn update(&self, kinematics: &Kinematics, input: HandGuidingInput<'_>) -> Rows {
        let rest = Reference::hold(*kinematics.x_be());
        self.inner.update(
            kinematics,
            AdmittanceInput {
                reference: &rest,
                wrench: input.wrench,
                v_prev: input.v_prev,
            },
        )
    }
}
