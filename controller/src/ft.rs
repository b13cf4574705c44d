//! Wrist F/T compensation: from what the sensor reads to the external wrench h the
//! admittance law needs.
//!
//! Convention: the sensor reports the wrench the tool side exerts **on the wrist**, at
//! the sensor origin S, in S (a tool hanging still reads its own weight, pointing
//! down). For a tool of mass m with centre of mass c (in S), quasi-static, with
//! external forces f_i applied at points r_i:
//!
//! ```text
//! F = m g + Σ f_i          T = c × m g + Σ r_i × f_i        (about S)
//! ```
//!
//! so the external wrench, moved to the TCP E and expressed in B, is
//! `f = F − m g`, `μ_E = (T − c × m g) − (p_E − p_S) × f`. The payload is the tool, plus
//! a grasped bunch after a grasp (re-zero then: [`Payload::with`]). Inertial forces of
//! the tool are not compensated (they are small at harvesting speeds and show up as
//! noise).

use nalgebra::{Isometry3, Vector3};

use crate::spatial::Wrench;

/// A rigid load carried by the sensor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Payload {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the sensor frame S, m.
    pub com_s: Vector3<f64>,
}

impl Payload {
    /// No load.
    pub const NONE: Payload = Payload {
        mass_kg: 0.0,
        com_s: Vector3::new(0.0, 0.0, 0.0),
    };

    /// This payload with `other` added (e.g. the tool plus a grasped bunch).
    pub fn with(&self, other: &Payload) -> Payload {
        let mass_kg = self.mass_kg + other.mass_kg;
        if mass_kg <= 0.0 {
            return Payload::NONE;
        }
        let com_s = (self.com_s * self.mass_kg + other.com_s * other.mass_kg) / mass_kg;
        Payload { mass_kg, com_s }
    }
}

/// The external wrench h applied to the end-effector, at E, in B, from a sensor reading
/// (`reading_s`, see the module docs), the sensor and TCP poses in B, the payload and
/// gravity in B (m/s², e.g. (0, 0, −9.81) for an upright base).
pub fn external_wrench_at_tcp(
    reading_s: &Wrench,
    x_bs: &Isometry3<f64>,
    x_be: &Isometry3<f64>,
    payload: &Payload,
    gravity_b: &Vector3<f64>,
) -> Wrench {
    let r = x_bs.rotation;
    let force_b = r * reading_s.fixed_rows::<3>(0).into_owned();
    let torque_b = r * reading_s.fixed_rows::<3>(3).into_owned();
    let weight = gravity_b * payload.mass_kg;
    let com_b = r * payload.com_s;
    let f = force_b - weight;
    let torque_s = torque_b - com_b.cross(&weight);
    let lever = x_be.translation.vector - x_bs.translation.vector;
    let mu = torque_s - lever.cross(&f);
    Wrench::new(f.x, f.y, f.z, mu.x, mu.y, mu.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reading synthesised from a known external force at the TCP and a known tool
    /// weight compensates back to that force and its (zero) moment at E.
    #[test]
    fn compensation_inverts_the_reading_model() {
        let x_bs = Isometry3::new(Vector3::new(0.4, -0.3, 1.2), Vector3::new(0.3, -1.0, 0.4));
        let x_be = x_bs * Isometry3::translation(0.0, 0.0, 0.16);
        let payload = Payload {
            mass_kg: 0.6,
            com_s: Vector3::new(0.0, 0.01, 0.07),
        };
        let g = Vector3::new(0.0, 0.0, -9.81);
        let f_ext = Vector3::new(3.0, -10.0, 2.0);
        let p_e_rel = x_be.translation.vector - x_bs.translation.vector;
        let com_b = x_bs.rotation * payload.com_s;
        let force_b = g * payload.mass_kg + f_ext;
        let torque_b = com_b.cross(&(g * payload.mass_kg)) + p_e_rel.cross(&f_ext);
        let inv = x_bs.rotation.inverse();
        let (fs, ts) = (inv * force_b, inv * torque_b);
        let reading = Wrench::new(fs.x, fs.y, fs.z, ts.x, ts.y, ts.z);
        let h = external_wrench_at_tcp(&reading, &x_bs, &x_be, &payload, &g);
        assert!(
            (h - Wrench::new(3.0, -10.0, 2.0, 0.0, 0.0, 0.0)).norm() < 1e-12,
            "{h}"
        );
    }
}
