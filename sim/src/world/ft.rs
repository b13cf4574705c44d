//! The emulated wrist F/T sensor: the constraint wrench of the fixed joint that holds
//! the (dynamic) tool to the (kinematic) wrist.
//!
//! Rapier's joint impulses are per solver substep and only the last one's are kept, so
//! the sensor samples them after every physics step (impulse / substep length) and averages over the control
//! tick — the anti-aliasing a real sensor's electronics do — then applies a first-order
//! low-pass, a constant bias and white noise. The reading follows the controller's
//! convention ([`vinebench_controller::ft`]): the wrench the tool side exerts on the
//! wrist, at the sensor origin S, in S. Whatever touches the tool — gravity, a grasped
//! bunch, a leaf, the operator's hand — reaches it through the physics.

use nalgebra::Vector3;
use rapier3d::prelude::*;
use vinebench_controller::spatial::Wrench;

use crate::rng::Rng;
pub use crate::spec::FtNoise;

/// The dynamic tool and the joint that weighs it.
#[derive(Debug, Clone)]
pub struct ToolBody {
    /// The tool's rigid body.
    pub body: RigidBodyHandle,
    /// The fixed impulse joint from the wrist (body 1) to the tool (body 2), anchored at
    /// the F/T sensor frame on both sides.
    pub joint: ImpulseJointHandle,
    /// Tool mass, kg.
    pub mass_kg: f64,
    /// Tool centre of mass in the sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
}

/// The sensor's state.
#[derive(Debug, Clone)]
pub struct FtSensor {
    noise: FtNoise,
    rng: Rng,
    sum: Wrench,
    samples: usize,
    filtered: Option<Wrench>,
}

impl FtSensor {
    /// A sensor with its own noise stream.
    pub fn new(noise: FtNoise, seed: u64) -> Self {
        Self {
            noise,
            rng: Rng::new(seed, crate::rng::Stream::FtSensor),
            sum: Wrench::zeros(),
            samples: 0,
            filtered: None,
        }
    }

    /// The ideal constraint wrench of the last solver substep (no noise, no filter), in S.
    pub fn raw(world: &PhysicsWorld, tool: &ToolBody) -> Wrench {
        let Some(joint) = world.impulse_joints.get(tool.joint) else {
            return Wrench::zeros();
        };
        let i = joint.impulses;
        // The impulses are those of the solver's last substep, which lasts
        // dt / num_solver_iterations; Rapier reports the impulse applied to the
        // wrist-side body (body 1), in the joint frame (S): the tool's action on the
        // wrist, as the convention wants. Rapier orthogonalises the joint's rows
        // (linear against angular, in the tool's inverse-mass metric), which makes
        // the linear rows a pure force through the tool's centre of mass: the impulses
        // are the wrench at the tool's COM. The sensor measures it at S. The angular
        // rows act on half-angles (quaternion vector parts), so their impulses are
        // twice the torque impulse. Both held by the tests that weigh the tool at
        // tilted poses and read back pushes at the TCP (`sim/tests/ft_sensor.rs`).
        let p = &world.integration_parameters;
        let substep = p.dt as f64 / p.num_solver_iterations.max(1) as f64;
        let force = Vector3::new(i[0] as f64, i[1] as f64, i[2] as f64) / substep;
        let torque_at_com = Vector3::new(i[3] as f64, i[4] as f64, i[5] as f64) * (0.5 / substep);
        let torque = torque_at_com + tool.com_in_sensor.cross(&force);
        Wrench::new(force.x, force.y, force.z, torque.x, torque.y, torque.z)
    }

    /// Call after every physics step.
    pub fn sample(&mut self, world: &PhysicsWorld, tool: &ToolBody) {
        self.sum += Self::raw(world, tool);
        self.samples += 1;
    }

    /// The reading at the end of a control tick of length `tick_s`.
    pub fn read(&mut self, tick_s: f64) -> Wrench {
        let mean = if self.samples > 0 {
            self.sum / self.samples as f64
        } else {
            Wrench::zeros()
        };
        self.sum = Wrench::zeros();
        self.samples = 0;
        let filtered = match (self.filtered, self.noise.cutoff_hz > 0.0) {
            (Some(previous), true) => {
                let alpha = 1.0 - (-std::f64::consts::TAU * self.noise.cutoff_hz * tick_s).exp();
                previous + (mean - previous) * alpha
            }
            _ => mean,
        };
        self.filtered = Some(filtered);
        let n = &self.noise;
        let f = self.rng.normal3(n.force_noise_n);
        let t = self.rng.normal3(n.torque_noise_nm);
        filtered
            + Wrench::new(
                n.force_bias_n[0] + f.x,
                n.force_bias_n[1] + f.y,
                n.force_bias_n[2] + f.z,
                n.torque_bias_nm[0] + t.x,
                n.torque_bias_nm[1] + t.y,
                n.torque_bias_nm[2] + t.z,
            )
    }
}
