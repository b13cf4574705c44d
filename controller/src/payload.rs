//! Identification of what the gripper holds, from the F/T reading alone.
//!
//! Once the scissors have cut, the bunch hangs on the tool: the sensor reads the tool's
//! weight (known from its datasheet) plus the bunch's. The residual r_f = f_s − m_t g_s,
//! r_τ = τ_s − c_t × m_t g_s is the bunch's weight m g_s acting at its centre of mass c:
//! m = r_f · g_s / |g|², and from τ = c × F, c⊥ = (F × τ) / |F|² — the part of c across
//! gravity; the part along it makes no moment in this attitude and is left at zero. The
//! estimate is the running mean over `window_s` after the cut (it compensates from the
//! first tick on, so the admittance does not yield to the bunch's weight), then frozen
//! until the gripper opens. The bunch's swing averages out over the window.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::ft::Payload;
use crate::spatial::Wrench;

/// Parameters of the payload identification (the scenario file's `[estimator.payload]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct PayloadIdConfig {
    /// Averaging window after the cut, s (default 1.5: a few periods of the bunch's
    /// swing).
    pub window_s: f64,
}

impl Default for PayloadIdConfig {
    fn default() -> Self {
        Self { window_s: 1.5 }
    }
}

/// The running identification.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PayloadId {
    /// Sum of residual forces and torques (sensor frame) and of gravity in S, and count.
    sum_force: Vector3<f64>,
    sum_torque: Vector3<f64>,
    sum_gravity: Vector3<f64>,
    samples: usize,
    holding: bool,
}

impl PayloadId {
    /// The gripper holds a cut bunch from now on: start identifying.
    pub fn start(&mut self) {
        *self = Self {
            holding: true,
            ..Self::default()
        };
    }

    /// The gripper opened: nothing held.
    pub fn release(&mut self) {
        *self = Self::default();
    }

    /// Adds one reading (until `window_ticks` readings were taken): `reading_s` the F/T
    /// reading, `tool` the tool's own payload, `gravity_s` gravity in S.
    pub fn add(
        &mut self,
        reading_s: &Wrench,
        tool: &Payload,
        gravity_s: &Vector3<f64>,
        window_ticks: usize,
    ) {
        if !self.holding || self.samples >= window_ticks {
            return;
        }
        let tool_weight = gravity_s * tool.mass_kg;
        self.sum_force += reading_s.fixed_rows::<3>(0) - tool_weight;
        self.sum_torque += reading_s.fixed_rows::<3>(3) - tool.com_s.cross(&tool_weight);
        self.sum_gravity += gravity_s;
        self.samples += 1;
    }

    /// The identified payload, once a reading was taken.
    pub fn payload(&self) -> Option<Payload> {
        if !self.holding || self.samples == 0 {
            return None;
        }
        let n = self.samples as f64;
        let (force, torque, gravity) = (
            self.sum_force / n,
            self.sum_torque / n,
            self.sum_gravity / n,
        );
        let g2 = gravity.norm_squared();
        let mass_kg = (force.dot(&gravity) / g2).max(0.0);
        let f2 = force.norm_squared();
        let com_s = if f2 > 1e-12 {
            force.cross(&torque) / f2
        } else {
            Vector3::zeros()
        };
        Some(Payload { mass_kg, com_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    /// The reading of a sensor carrying `tool` and `held` at rest, gravity `g_s` in S.
    fn reading(tool: &Payload, held: &Payload, g_s: &Vector3<f64>) -> Wrench {
        let load = tool.with(held);
        let f = g_s * load.mass_kg;
        let t = load.com_s.cross(&f);
        Wrench::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }

    #[test]
    fn a_held_payload_is_identified_from_readings_at_rest() {
        let tool = Payload {
            mass_kg: 0.8,
            com_s: Vector3::new(0.0, 0.01, 0.06),
        };
        let held = Payload {
            mass_kg: 0.45,
            com_s: Vector3::new(0.03, -0.02, 0.2),
        };
        let g_s = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1) * Vector3::new(0.0, 0.0, -9.81);
        let mut id = PayloadId::default();
        id.add(&reading(&tool, &held, &g_s), &tool, &g_s, 10);
        assert_eq!(id.payload(), None, "nothing is identified before the cut");
        id.start();
        assert_eq!(id.payload(), None, "nor before the first reading after it");
        for _ in 0..20 {
            id.add(&reading(&tool, &held, &g_s), &tool, &g_s, 10);
        }
        let p = id.payload().expect("identified");
        assert!((p.mass_kg - held.mass_kg).abs() < 1e-12, "{}", p.mass_kg);
        // Only the part of the centre of mass across gravity is observable in one attitude.
        let g = g_s.normalize();
        let across = held.com_s - g * g.dot(&held.com_s);
        assert!(
            (p.com_s - across).norm() < 1e-12,
            "{:?} vs {across:?}",
            p.com_s
        );
        // Once the window is full, later readings (the arm accelerating) do not count.
        id.add(&(reading(&tool, &held, &g_s) * 2.0), &tool, &g_s, 10);
        assert_eq!(id.payload(), Some(p));
        id.release();
        assert_eq!(id.payload(), None);
    }

    #[test]
    fn the_mass_is_the_mean_over_the_window() {
        let tool = Payload::NONE;
        let g_s = Vector3::new(0.0, 0.0, -9.81);
        let mut id = PayloadId::default();
        id.start();
        for m in [0.4, 0.6] {
            let held = Payload {
                mass_kg: m,
                com_s: Vector3::new(0.01, 0.0, 0.1),
            };
            id.add(&reading(&tool, &held, &g_s), &tool, &g_s, 2);
        }
        let p = id.payload().unwrap();
        assert!((p.mass_kg - 0.5).abs() < 1e-12, "{}", p.mass_kg);
        assert!(
            (p.com_s - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-12,
            "{:?}",
            p.com_s
        );
    }
}
