//! Scenario files (DESIGN.md §6): TOML holding a scene, the controller, supervisor,
//! perception and operator parameters, and the `[expect]` table a run is checked
//! against. Unknown keys are rejected; a parse error names the file, the line and the
//! key; a range error names the file and the field. Relative paths (the URDF, package
//! folders) are relative to the scenario file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use vinebench_controller::supervisor::SupervisorConfig;
use vinebench_controller::tasks::admittance::AdmittanceGains;
use vinebench_controller::tick::ControllerConfig;

use crate::closed_loop::{LoopConfig, OperatorScript};
use crate::error::SimError;
use crate::perception::PerceptionSpec;
use crate::scene::{
    Bunch, Cameras, Container, Leaf, Pergola, PhysicsSpec, PoseSpec, Scene, SensorNoise,
};
use crate::world::robot::RobotConfig;

/// `[scenario]`: what the run is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioMeta {
    /// Name for reports.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// Seed of every noise stream (overridable from the command line).
    #[serde(default)]
    pub seed: u64,
    /// Longest run, s (default 120).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
}

fn default_duration() -> f64 {
    120.0
}

/// `[controller]`: gains and limits of the on-board controller (paper defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Virtual mass diag K_M.
    pub k_m: [f64; 6],
    /// Virtual damping diag K_D.
    pub k_d: [f64; 6],
    /// Virtual stiffness diag K_P.
    pub k_p: [f64; 6],
    /// CBF gain γ, 1/s.
    pub cbf_gamma: f64,
    /// Margin inside the joint limits, rad or m.
    pub limit_margin: f64,
    /// Teleoperation position gain, 1/s.
    pub teleop_gain: f64,
    /// Teleoperation TCP speed cap, m/s.
    pub teleop_max_speed_m_s: f64,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        let c = ControllerConfig::default();
        Self {
            k_m: c.gains.k_m,
            k_d: c.gains.k_d,
            k_p: c.gains.k_p,
            cbf_gamma: c.cbf_gamma,
            limit_margin: c.limit_margin,
            teleop_gain: c.teleop_gain,
            teleop_max_speed_m_s: c.teleop_max_speed,
        }
    }
}

/// `[supervisor]`: the state machine's parameters (paper defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSpec {
    /// Queries before hand-guiding.
    pub max_queries: u32,
    /// Quiet time that ends hand-guiding, s.
    pub release_s: f64,
    /// Contact force threshold, N.
    pub contact_force_n: f64,
    /// Give up after this long in T without a press, s.
    pub teleop_timeout_s: f64,
    /// Give up after this long in G without contact, s.
    pub guide_timeout_s: f64,
    /// Trajectory speed cap, m/s.
    pub max_speed_m_s: f64,
    /// Distance of the view pose, m.
    pub view_distance_m: f64,
    /// Distance of the pre-grasp pose, m.
    pub pregrasp_distance_m: f64,
}

impl Default for SupervisorSpec {
    fn default() -> Self {
        let c = SupervisorConfig::default();
        Self {
            max_queries: c.max_queries,
            release_s: c.release_s,
            contact_force_n: c.contact_force_n,
            teleop_timeout_s: c.teleop_timeout_s,
            guide_timeout_s: c.guide_timeout_s,
            max_speed_m_s: c.max_speed_m_s,
            view_distance_m: c.view_distance_m,
            pregrasp_distance_m: c.pregrasp_distance_m,
        }
    }
}

/// `[expect]`: what the run must show for `cargo test` (and `vinebench run`'s exit status).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Expect {
    /// The sequence of modes, as letters ("A", "T", "G").
    pub modes: Option<Vec<String>>,
    /// Number of bunches in the container at the end.
    pub harvested: Option<usize>,
    /// Total wrist queries.
    pub queries: Option<u32>,
    /// The run must end before this time, s.
    pub finished_before_s: Option<f64>,
    /// The compensated force at the TCP must have reached at least this before any
    /// grasp (on the way to the bunch: brushing the canopy), N.
    pub approach_force_at_least_n: Option<f64>,
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// What the run is.
    pub scenario: ScenarioMeta,
    /// The robot (default: vinebench's own).
    #[serde(default)]
    pub robot: Option<RobotConfig>,
    /// Pose of the robot base in W.
    #[serde(default)]
    pub robot_pose: PoseSpec,
    /// Overhead wires.
    #[serde(default)]
    pub pergola: Pergola,
    /// Bunches.
    #[serde(default)]
    pub bunch: Vec<Bunch>,
    /// Leaves.
    #[serde(default)]
    pub leaf: Vec<Leaf>,
    /// The container.
    #[serde(default)]
    pub container: Container,
    /// Cameras.
    #[serde(default)]
    pub cameras: Cameras,
    /// Sensor noise.
    #[serde(default)]
    pub sensors: SensorNoise,
    /// Physics stepping.
    #[serde(default)]
    pub physics: PhysicsSpec,
    /// Initial joint positions (any movable joint), overriding the robot's.
    #[serde(default)]
    pub initial_positions: std::collections::BTreeMap<String, f64>,
    /// Controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// Supervisor.
    #[serde(default)]
    pub supervisor: SupervisorSpec,
    /// Perception.
    #[serde(default)]
    pub perception: PerceptionSpec,
    /// Operator.
    #[serde(default)]
    pub operator: OperatorScript,
    /// What the run must show.
    #[serde(default)]
    pub expect: Expect,
}

/// A loaded scenario: the run's configuration and its expectations.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from.
    pub path: PathBuf,
    /// `[scenario]`.
    pub meta: ScenarioMeta,
    /// Everything the closed loop needs.
    pub config: LoopConfig,
    /// `[expect]`.
    pub expect: Expect,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Scenario {
            path: path.into(),
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; `path` names it in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SimError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| SimError::Scenario {
            path: path.into(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut robot = file.robot.unwrap_or_else(|| Scene::default().robot);
        if robot.urdf.is_relative() {
            robot.urdf = dir.join(&robot.urdf);
        }
        for p in &mut robot.package_path {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        for (name, value) in &file.initial_positions {
            robot.initial_positions.retain(|(n, _)| n != name);
            robot.initial_positions.push((name.clone(), *value));
        }
        let scene = Scene {
            robot,
            robot_pose: file.robot_pose,
            pergola: file.pergola,
            bunch: file.bunch,
            leaf: file.leaf,
            container: file.container,
            cameras: file.cameras,
            sensors: file.sensors,
            physics: file.physics,
        };
        let in_file = |e: SimError| match e {
            SimError::Scene { field, problem } => SimError::Scenario {
                path: path.into(),
                message: format!("key `{field}`: {problem}"),
            },
            other => other,
        };
        scene.validate().map_err(in_file)?;
        let c = &file.controller;
        let controller = ControllerConfig {
            gains: AdmittanceGains {
                k_m: c.k_m,
                k_d: c.k_d,
                k_p: c.k_p,
                ts_s: scene.tick_s(),
            },
            cbf_gamma: c.cbf_gamma,
            limit_margin: c.limit_margin,
            teleop_gain: c.teleop_gain,
            teleop_max_speed: c.teleop_max_speed_m_s,
            camera_frame: Some(scene.cameras.wrist.frame.clone()),
            ..ControllerConfig::default()
        };
        let s = &file.supervisor;
        let supervisor = SupervisorConfig {
            max_queries: s.max_queries,
            release_s: s.release_s,
            contact_force_n: s.contact_force_n,
            teleop_timeout_s: s.teleop_timeout_s,
            guide_timeout_s: s.guide_timeout_s,
            max_speed_m_s: s.max_speed_m_s,
            view_distance_m: s.view_distance_m,
            pregrasp_distance_m: s.pregrasp_distance_m,
            ..SupervisorConfig::default()
        };
        let meta = file.scenario;
        let config = LoopConfig {
            scene,
            controller,
            supervisor,
            perception: file.perception,
            operator: file.operator,
            duration_s: meta.duration_s,
            seed: meta.seed,
        };
        Ok(Self {
            path: path.into(),
            meta,
            config,
            expect: file.expect,
        })
    }
}
