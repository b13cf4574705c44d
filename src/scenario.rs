//! Scenario files: TOML holding the run's meta and every subsystem's own parameter
//! struct, deserialised directly (no mirror structs). The top-level keys are the
//! plant's scene (`robot` — a robot profile, see [`crate::robot_profile`] —,
//! `robot_pose`, `pergola`, `[[bunch]]`, `[[leaf]]`, `container`, `sensors`,
//! `physics`), the on-board stack's `controller`,
//! `supervisor` and `estimator`, the plant's `perception` and `operator`, and the
//! bench's `recording`, `judge` and `expect`. Unknown keys are rejected; a parse error
//! names the file, the line and the key; a range error names the file and the key.
//! Relative paths (the URDF, package folders) are relative to the scenario file.
//!
//! Four parameters are derived, not read: the controller's Ts is the plant's control
//! period, its wrist-camera frame is the robot's, the supervisor's harvesting
//! orientation follows from the robot's harvest axes and its drop pose from the
//! container.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::onboard::EstimatorConfig;
use vinebench_controller::params::{Checker, ParamError};
use vinebench_controller::supervisor::SupervisorConfig;
use vinebench_controller::tick::ControllerConfig;
use vinebench_sim::operator::behaviour::OperatorConfig;
use vinebench_sim::perception::PerceptionSpec;
use vinebench_sim::scene::{
    Bunch, Container, Leaf, Pergola, PhysicsSpec, PoseSpec, Scene, SensorNoise, Tendril,
};

use crate::error::BenchError;
use crate::judge::{Expect, JudgeConfig};
use crate::recorder::RecordingConfig;
use crate::robot_profile::{RobotChoice, RobotKeys};

/// `[scenario]`: what the run is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioMeta {
    /// Name for reports.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Seed of every noise stream (overridden by `vinebench run --seed`; default 0).
    #[serde(default)]
    pub seed: u64,
    /// Longest run, s (default 120).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
}

fn default_duration() -> f64 {
    120.0
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// What the run is.
    pub scenario: ScenarioMeta,
    /// The robot: a profile's name (`assets/robots/<name>.toml`) or path, or a table
    /// naming one (`profile`) and overriding its keys (default: vinebench_dual_arm).
    #[serde(default)]
    #[schemars(with = "RobotKeys")]
    pub robot: RobotChoice,
    /// Pose of the robot base B in the world W.
    #[serde(default)]
    pub robot_pose: PoseSpec,
    /// Overhead wires and canes.
    #[serde(default)]
    pub pergola: Pergola,
    /// Grape bunches (none unless listed).
    #[serde(default)]
    pub bunch: Vec<Bunch>,
    /// Leaves (none unless listed).
    #[serde(default)]
    pub leaf: Vec<Leaf>,
    /// Tendrils and thin stems near the bunches (none unless listed).
    #[serde(default)]
    pub tendril: Vec<Tendril>,
    /// The container the bunches go into.
    #[serde(default)]
    pub container: Container,
    /// Noise of the emulated sensors.
    #[serde(default)]
    pub sensors: SensorNoise,
    /// Physics stepping.
    #[serde(default)]
    pub physics: PhysicsSpec,
    /// Initial joint positions by joint name, rad or m (override the profile's
    /// `robot.initial_positions`).
    #[serde(default)]
    pub initial_positions: BTreeMap<String, f64>,
    /// The on-board controller: admittance gains, CBF, teleoperation, HQP.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// The on-board state machine (paper Fig. 2).
    #[serde(default)]
    pub supervisor: SupervisorConfig,
    /// The on-board IMU arm estimator (eq. 13).
    #[serde(default)]
    pub estimator: EstimatorConfig,
    /// The perception model.
    #[serde(default)]
    pub perception: PerceptionSpec,
    /// The synthetic operator.
    #[serde(default)]
    pub operator: OperatorConfig,
    /// What the Rerun recording holds.
    #[serde(default)]
    pub recording: RecordingConfig,
    /// How a run is judged: the invariants every run must keep.
    #[serde(default)]
    pub judge: JudgeConfig,
    /// What this run must show (`cargo test`, `vinebench run`'s exit status).
    #[serde(default)]
    pub expect: Expect,
}

impl ScenarioFile {
    /// A complete scenario with every default, one bunch and one leaf (so that their
    /// keys show), the robot's profile written out: what `vinebench defaults` prints.
    /// The robot is named by its profile; the URDF is left to the profile (bundled),
    /// so that the file names no path and runs from any folder.
    pub fn example() -> Self {
        let robot = RobotChoice::default()
            .resolve(Path::new("defaults.toml"))
            .ok()
            .and_then(|r| toml::Table::try_from(r).ok())
            .map_or_else(RobotChoice::default, |mut table| {
                table.remove("urdf");
                let profile = crate::robot_profile::DEFAULT_PROFILE.into();
                table.insert("profile".into(), toml::Value::String(profile));
                RobotChoice::Overridden(table)
            });
        Self {
            scenario: ScenarioMeta {
                name: "defaults".into(),
                description: "every key at its default".into(),
                seed: 0,
                duration_s: default_duration(),
            },
            robot,
            robot_pose: PoseSpec::default(),
            pergola: Pergola::default(),
            bunch: vec![Bunch::default()],
            leaf: vec![Leaf::default()],
            tendril: Vec::new(),
            container: Container::default(),
            sensors: SensorNoise::default(),
            physics: PhysicsSpec::default(),
            initial_positions: BTreeMap::new(),
            controller: ControllerConfig::default(),
            supervisor: SupervisorConfig::default(),
            estimator: EstimatorConfig::default(),
            perception: PerceptionSpec::default(),
            operator: OperatorConfig::default(),
            recording: RecordingConfig::default(),
            judge: JudgeConfig::default(),
            expect: Expect::default(),
        }
    }
}

/// A loaded, validated scenario: the file's parameters with paths resolved and the
/// derived parameters filled in.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from (named first in every error).
    pub path: PathBuf,
    /// `[scenario]`.
    pub meta: ScenarioMeta,
    /// The plant's scene.
    pub scene: Scene,
    /// On-board controller (Ts set to the plant's control period).
    pub controller: ControllerConfig,
    /// On-board supervisor (drop pose set from the container).
    pub supervisor: SupervisorConfig,
    /// On-board IMU arm estimator.
    pub estimator: EstimatorConfig,
    /// Perception model.
    pub perception: PerceptionSpec,
    /// Synthetic operator.
    pub operator: OperatorConfig,
    /// Recording contents.
    pub recording: RecordingConfig,
    /// Invariants.
    pub judge: JudgeConfig,
    /// Expectations.
    pub expect: Expect,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BenchError::scenario(path, format!("cannot read: {e}")))?;
        Self::parse(&text, path)
    }

    /// Parses and validates scenario text; `path` names it in errors and anchors
    /// relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, BenchError> {
        let file: ScenarioFile =
            toml::from_str(text).map_err(|e| every_parse_error(text, path, e))?;
        Self::from_file(file, path)
    }

    /// Validates a parsed file; `path` names it in errors and anchors relative paths.
    pub fn from_file(file: ScenarioFile, path: &Path) -> Result<Self, BenchError> {
        let scene = scene_of(&file, path)?;
        let scene_error = scene.validate().err();
        let mut controller = file.controller;
        controller.gains.ts_s = scene.tick_s();
        controller.camera_frame = Some(scene.robot.cameras.wrist.frame.clone());
        let mut supervisor = file.supervisor;
        supervisor.harvest_orientation = scene.robot.harvest.orientation_in_base();
        supervisor.approach_axis_tcp = Vector3::from(scene.robot.harvest.approach_axis).normalize();
        supervisor.drop_pose = drop_pose(&scene, &supervisor);
        let mut c = Checker::new();
        c.nested("scenario", validate_meta(&file.scenario));
        c.nested("controller", controller.validate());
        c.nested("supervisor", supervisor.validate());
        c.nested("estimator", file.estimator.validate());
        c.nested("perception", file.perception.validate());
        c.nested("operator", file.operator.validate());
        c.nested("recording", file.recording.validate());
        c.nested("judge", file.judge.validate());
        c.nested("expect", file.expect.validate());
        let errors: Vec<BenchError> = scene_error
            .map(|e| BenchError::scenario(path, e))
            .into_iter()
            .chain(
                c.finish()
                    .err()
                    .into_iter()
                    .flat_map(ParamError::each)
                    .map(|e| BenchError::scenario(path, e)),
            )
            .collect();
        if let Some(e) = BenchError::from_several(errors) {
            return Err(e);
        }
        Ok(Self {
            path: path.into(),
            meta: file.scenario,
            scene,
            controller,
            supervisor,
            estimator: file.estimator,
            perception: file.perception,
            operator: file.operator,
            recording: file.recording,
            judge: file.judge,
            expect: file.expect,
        })
    }

    /// The control period Ts, s.
    pub fn tick_s(&self) -> f64 {
        self.scene.tick_s()
    }
}

/// Every deserialisation error of a file that does not parse as a whole. Serde stops at
/// the first error, so each top-level entry (and each table of an array of tables) is
/// read again on its own as a whole file: one bad section does not hide the errors of
/// another. A syntax error stops the reading at once and is the only error.
fn every_parse_error(text: &str, path: &Path, whole: toml::de::Error) -> BenchError {
    use toml::de::{DeArray, DeTable, DeValue, Deserializer};
    use toml::Spanned;
    let Ok(root) = DeTable::parse(text) else {
        return BenchError::scenario(path, whole);
    };
    let document = root.span();
    // The error of a file holding only `key = value`; every key but `scenario` has a
    // default, so its absence is no error of this entry.
    let alone = |key: &Spanned<toml::de::DeString<'_>>, value: Spanned<DeValue<'_>>| {
        let mut table = DeTable::new();
        table.insert(key.clone(), value);
        ScenarioFile::deserialize(Deserializer::from(Spanned::new(document.clone(), table)))
            .err()
            .filter(|e| e.message() != "missing field `scenario`")
    };
    let mut found = vec![whole];
    for (key, value) in root.get_ref() {
        match value.get_ref() {
            DeValue::Array(items) if items.len() > 1 => {
                for item in items {
                    let one: DeArray<'_> = std::iter::once(item.clone()).collect();
                    found.extend(alone(key, Spanned::new(value.span(), DeValue::Array(one))));
                }
            }
            _ => found.extend(alone(key, value.clone())),
        }
    }
    let mut seen = Vec::new();
    found.retain(|e| {
        let id = (e.message().to_string(), e.span());
        let new = !seen.contains(&id);
        seen.push(id);
        new
    });
    found.sort_by_key(|e| e.span().map_or(0, |s| s.start));
    let errors = found
        .into_iter()
        .map(|mut e| {
            e.set_input(Some(text));
            BenchError::scenario(path, e)
        })
        .collect();
    BenchError::from_several(errors).unwrap_or_else(|| BenchError::scenario(path, "cannot parse"))
}

fn validate_meta(meta: &ScenarioMeta) -> Result<(), ParamError> {
    let mut c = Checker::new();
    c.positive("duration_s", meta.duration_s);
    c.finish()
}

/// The plant's scene from the file: the robot's profile read with the file's
/// overrides, the `[initial_positions]` table merged into the robot's.
fn scene_of(file: &ScenarioFile, path: &Path) -> Result<Scene, BenchError> {
    let mut robot = file.robot.resolve(path)?;
    for (name, value) in &file.initial_positions {
        robot.initial_positions.insert(name.clone(), *value);
    }
    Ok(Scene {
        robot,
        robot_pose: file.robot_pose,
        pergola: file.pergola.clone(),
        bunch: file.bunch.clone(),
        leaf: file.leaf.clone(),
        tendril: file.tendril.clone(),
        container: file.container.clone(),
        sensors: file.sensors.clone(),
        physics: file.physics.clone(),
    })
}

/// Where the gripper opens: `drop_height_m` above the container's floor, in B, with
/// the harvesting orientation.
fn drop_pose(scene: &Scene, supervisor: &SupervisorConfig) -> Isometry3<f64> {
    let x_wb = scene.robot_pose.isometry();
    let floor_w = Vector3::from(scene.container.floor_center_m);
    let drop_w = floor_w + Vector3::new(0.0, 0.0, supervisor.drop_height_m);
    let drop_b = x_wb.inverse_transform_point(&Point3::from(drop_w)).coords;
    Isometry3::from_parts(drop_b.into(), supervisor.harvest_orientation)
}
