//! The Rerun recording of a run: one `.rrd` with the timelines `sim_time` (s) and
//! `tick`, written with Rerun's SDK (`re_sdk` 0.36.3, the crate `rerun` re-exports,
//! without the `rerun` crate's viewer-side dependencies).
//!
//! Entities: `world/robot/<link>` (link frames as transforms, with every URDF collision
//! primitive under them) and `world/robot/tool`, `world/tcp`, the reference
//! `world/tcp_target`, the head's gaze point `world/gaze`, and `world/tcp_path` (coloured by mode: green A, orange T, red
//! G, as in the paper's Fig. 5–6), `world/bunch/<i>` berries and peduncle,
//! `world/leaf/<i>`, `world/container`, `world/pergola`, `world/wrist_camera` and
//! `world/head_camera` (pinholes with `depth` and `segmentation` images at the cameras'
//! rate, and a `colour` image at `colour_rate_hz`), the scalar series under `plots/` (TCP linear speed, operator offset, wrench,
//! mode, queries), `events`, a text log of every transition and spoken message, and
//! `run_info`, the scenario's name, seed and contact threshold (TOML; what `vinebench
//! figures` reads back besides the series).
//!
//! The recording carries a blueprint, so the viewer opens on the experiment: the 3-D
//! scene over the wrist and head camera images on the left; on the right the paper's
//! Fig. 5–6 panels (TCP speed, operator offset, F/T force) on one time axis, the mode,
//! and the event log.
//!
//! The file is written to `<path>.partial` and renamed when complete: a recording is
//! there whole or not at all.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};
use vinebench_controller::supervisor::{BunchId, Event, EventKind, GiveUp, Mode, Unreachable};
use vinebench_sim::scene::CameraSpec;
use vinebench_sim::sensors::camera::PinholeCamera;
use vinebench_sim::world::Truth;

use crate::camera_frames::{CameraFrames, FrameJob};
use crate::error::BenchError;
use crate::record::{LoopView, Observer, TickRecord};

/// The Rerun names the recorder uses, as `rerun::…` would give them.
pub(crate) mod rr {
    pub use re_sdk::{AsComponents, RecordingStream, RecordingStreamBuilder, RecordingStreamError};
    pub use re_sdk_types::archetypes::*;
    pub use re_sdk_types::components;
    pub use re_sdk_types::components::{Color, TextLogLevel};
    pub use re_sdk_types::datatypes::{ChannelDatatype, Quaternion};
}

/// What `vinebench figures` needs of a run besides its series (entity `run_info`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The scenario's name.
    pub name: String,
    /// The run's seed.
    pub seed: u64,
    /// The supervisor's contact threshold, N (the figure marks contacts above it).
    pub contact_force_n: f64,
}

/// `[recording]`: what the `.rrd` holds (cameras log at their own `rate_hz`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingConfig {
    /// Rate of the 3-D geometry (robot links, tool, bunches, leaves, TCP path), Hz
    /// (default 20; rounded to a whole number of control ticks, at most one per tick).
    pub geometry_rate_hz: f64,
    /// Rate of each camera's colour image (class colours, Lambert-shaded), Hz; at most
    /// the camera's own rate, 0 for none (default 2).
    pub colour_rate_hz: f64,
}

impl Default for RecordingConfig {
    fn default() -> Self {
        Self {
            geometry_rate_hz: 20.0,
            colour_rate_hz: 2.0,
        }
    }
}

impl RecordingConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("geometry_rate_hz", self.geometry_rate_hz);
        c.non_negative("colour_rate_hz", self.colour_rate_hz);
        c.finish()
    }

    /// Control ticks between two geometry frames (≥ 1).
    pub fn geometry_stride(&self, tick_s: f64) -> i64 {
        ((1.0 / (self.geometry_rate_hz * tick_s)).round() as i64).max(1)
    }
}

fn mode_color(mode: Mode) -> rr::Color {
    match mode {
        Mode::Autonomous => rr::Color::from_rgb(60, 180, 75),
        Mode::Teleoperation => rr::Color::from_rgb(245, 130, 48),
        Mode::HandGuiding => rr::Color::from_rgb(230, 25, 75),
    }
}

fn mode_value(mode: Mode) -> f64 {
    match mode {
        Mode::Autonomous => 0.0,
        Mode::Teleoperation => 1.0,
        Mode::HandGuiding => 2.0,
    }
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn transform(x: &Isometry3<f64>) -> rr::Transform3D {
    let q = x.rotation.coords;
    rr::Transform3D::from_translation_rotation(
        v3(&x.translation.vector),
        rr::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

/// A pose as the f32 values its transform is logged with.
fn pose_key(x: &Isometry3<f64>) -> [f32; 7] {
    let (t, q) = (x.translation.vector, x.rotation.coords);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|v| v as f32)
}

type LogResult = Result<(), rr::RecordingStreamError>;

/// Writes one run's recording.
pub struct Recorder {
    rec: rr::RecordingStream,
    partial: PathBuf,
    path: PathBuf,
    /// Shared with the camera thread (a camera holds every pixel's ray).
    cameras: Vec<(String, Arc<PinholeCamera>, f64)>,
    next_frame_s: Vec<f64>,
    /// When each camera's next colour image is due, s.
    next_colour_s: Vec<f64>,
    colour_rate_hz: f64,
    geometry_stride: i64,
    /// The TCP path's current chunk (earlier chunks are their own entities).
    path_points: Vec<[f32; 3]>,
    path_colors: Vec<rr::Color>,
    path_chunk: usize,
    scalars: ScalarColumns,
    /// Camera images, rendered and logged on their own thread.
    frames: CameraFrames,
    /// The first error the camera thread met.
    frames_error: Option<String>,
    queries: u32,
    ticks: i64,
    /// Simulated time of the tick being logged, s.
    time_s: f64,
    /// What each geometry entity last showed (see [`Recorder::log_if_changed`]).
    shown: std::collections::HashMap<String, Vec<f32>>,
    /// Poses of moving frames, buffered and sent in columns.
    transforms: TransformColumns,
}

/// Points of the TCP path per entity `world/tcp_path/<k>`: each geometry frame re-logs
/// only the current chunk, so a long run's path costs O(n), not O(n²). Latest-at
/// keeps every earlier chunk on screen.
const PATH_CHUNK_POINTS: usize = 100;

/// Ticks of scalar series buffered before they are sent as columns.
const SCALAR_FLUSH_TICKS: usize = 500;

/// The per-tick scalar series, buffered and sent with `send_columns` (one chunk per
/// series and flush instead of one log call per value and tick).
#[derive(Default)]
struct ScalarColumns {
    /// Entity path → (tick, sim time s, value) rows, in order.
    series: std::collections::BTreeMap<String, Vec<(i64, f64, f64)>>,
    buffered_ticks: usize,
}

impl ScalarColumns {
    fn push(&mut self, entity: &str, tick: i64, time_s: f64, value: f64) {
        match self.series.get_mut(entity) {
            Some(rows) => rows.push((tick, time_s, value)),
            None => {
                self.series
                    .insert(entity.to_owned(), vec![(tick, time_s, value)]);
            }
        }
    }

    /// Sends every buffered row and empties the buffer.
    fn flush(&mut self, rec: &rr::RecordingStream) -> LogResult {
        for (entity, rows) in &mut self.series {
            if rows.is_empty() {
                continue;
            }
            let times = time_columns(rows.iter().map(|r| (r.0, r.1)));
            let values = rr::Scalars::update_fields()
                .with_scalars(rows.iter().map(|r| r.2))
                .columns_of_unit_batches()?;
            rec.send_columns(entity.as_str(), times, values)?;
            rows.clear();
        }
        self.buffered_ticks = 0;
        Ok(())
    }
}

/// The recording's two timelines for rows of (tick, sim time s).
fn time_columns(rows: impl Iterator<Item = (i64, f64)> + Clone) -> [re_sdk::log::TimeColumn; 2] {
    [
        re_sdk::log::TimeColumn::new_sequence("tick", rows.clone().map(|r| r.0)),
        re_sdk::log::TimeColumn::new_duration_secs("sim_time", rows.map(|r| r.1)),
    ]
}

/// Geometry frames of poses buffered before they are sent as columns.
const TRANSFORM_FLUSH_FRAMES: usize = 50;

/// One logged pose: tick, sim time s, translation, quaternion (x, y, z, w).
type PoseRow = (i64, f64, [f32; 3], [f32; 4]);

/// The poses of the moving frames (links, tool, TCP, leaves, cameras), buffered and
/// sent with `send_columns`: a `Transform3D` logged row by row cost about 15 k
/// instructions on this thread (every one of its fields serialised, cleared) and as
/// much again in Rerun's batcher, a third of a recorded run's CPU.
#[derive(Default)]
struct TransformColumns {
    /// Entity path → its rows, in order.
    rows: std::collections::BTreeMap<String, Vec<PoseRow>>,
    buffered_frames: usize,
}

impl TransformColumns {
    fn push(&mut self, entity: String, row: PoseRow) {
        self.rows.entry(entity).or_default().push(row);
    }

    /// Sends every buffered row and empties the buffer.
    fn flush(&mut self, rec: &rr::RecordingStream) -> LogResult {
        for (entity, rows) in &mut self.rows {
            if rows.is_empty() {
                continue;
            }
            let times = time_columns(rows.iter().map(|r| (r.0, r.1)));
            let poses = rr::Transform3D::update_fields()
                .with_many_translation(rows.iter().map(|r| r.2))
                .with_many_quaternion(rows.iter().map(|r| rr::Quaternion::from_xyzw(r.3)))
                .columns_of_unit_batches()?;
            rec.send_columns(entity.as_str(), times, poses)?;
            rows.clear();
        }
        self.buffered_frames = 0;
        Ok(())
    }
}

impl Recorder {
    /// Starts a recording of the run whose world is `truth` to `path`, logging the
    /// static scene.
    pub fn create(
        path: &Path,
        truth: &Truth,
        config: &RecordingConfig,
    ) -> Result<Self, BenchError> {
        let partial = path.with_extension("rrd.partial");
        let rec = rr::RecordingStreamBuilder::new("vinebench")
            .save(&partial)
            .map_err(|e| BenchError::output(path, e))?;
        let scene = truth.scene();
        let camera = |name: &str, spec: &CameraSpec| {
            (
                name.to_string(),
                Arc::new(PinholeCamera::new(spec)),
                spec.rate_hz,
            )
        };
        let cameras = vec![
            camera("wrist_camera", &scene.robot.cameras.wrist),
            camera("head_camera", &scene.robot.cameras.head),
        ];
        let frames = CameraFrames::start(rec.clone()).map_err(|e| BenchError::output(path, e))?;
        let recorder = Self {
            rec,
            partial,
            path: path.into(),
            next_frame_s: vec![0.0; cameras.len()],
            next_colour_s: vec![0.0; cameras.len()],
            colour_rate_hz: config.colour_rate_hz,
            cameras,
            geometry_stride: config.geometry_stride(scene.tick_s()),
            path_points: Vec::new(),
            path_colors: Vec::new(),
            path_chunk: 0,
            scalars: ScalarColumns::default(),
            frames,
            frames_error: None,
            queries: 0,
            ticks: 0,
            time_s: 0.0,
            shown: std::collections::HashMap::new(),
            transforms: TransformColumns::default(),
        };
        recorder
            .log_static(truth)
            .and_then(|()| recorder.send_blueprint())
            .map_err(|e| BenchError::output(path, e))?;
        Ok(recorder)
    }

    /// Logs the run's name, seed and contact threshold (static).
    pub fn log_run_info(&self, info: &RunInfo) -> Result<(), BenchError> {
        let text = toml::to_string(info).map_err(|e| BenchError::output(&self.path, e))?;
        self.rec
            .log_static("run_info", &rr::TextDocument::new(text))
            .map_err(|e| BenchError::output(&self.path, e))
    }

    /// The layout the viewer opens with (see the module documentation).
    fn send_blueprint(&self) -> LogResult {
        use re_sdk::blueprint::{
            Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial2DView,
            Spatial3DView, TextLogView, TimeSeriesView, Vertical,
        };
        let camera = |name: &str, label: &str| -> ContainerLike {
            Spatial2DView::new(label)
                .with_origin(format!("/world/{name}/image"))
                .into()
        };
        let left = Vertical::new([
            Spatial3DView::new("scene").with_origin("/world").into(),
            Horizontal::new([
                camera("wrist_camera", "wrist camera"),
                camera("head_camera", "head camera"),
            ])
            .into(),
        ])
        .with_row_shares([0.62, 0.38]);
        let plot = |label: &str, contents: &[&str]| -> ContainerLike {
            TimeSeriesView::new(label)
                .with_contents(contents.iter().copied())
                .into()
        };
        let right = Vertical::new([
            plot(
                "TCP linear speed [m/s] (measured; commanded per mode)",
                &["/plots/tcp_speed_measured", "/plots/tcp_speed/**"],
            ),
            plot(
                "operator offset [m]; orientation error, swivel [rad]",
                &["/plots/operator_offset/**", "/plots/teleop_pose/**"],
            ),
            plot("F/T force at the TCP [N]", &["/plots/wrench/**"]),
            plot(
                "mode (0 A, 1 T, 2 G) and queries",
                &["/plots/mode", "/plots/queries"],
            ),
            TextLogView::new("events").with_origin("/events").into(),
        ])
        .with_row_shares([0.22, 0.2, 0.2, 0.13, 0.25]);
        Blueprint::new(
            Horizontal::new([left.into(), right.into()]).with_column_shares([0.55, 0.45]),
        )
        .with_auto_views(false)
        .send(&self.rec, BlueprintActivation::default())
    }

    fn log_static(&self, truth: &Truth) -> LogResult {
        self.rec
            .log_static("world", &rr::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        self.log_pergola(truth)?;
        self.log_container(truth)?;
        self.log_leaf_shapes(truth)?;
        self.log_pinholes()?;
        self.log_robot_shapes(truth)
    }

    /// Each leaf's box, in the leaf's frame (its pose is logged with the geometry).
    fn log_leaf_shapes(&self, truth: &Truth) -> LogResult {
        for (i, spec) in truth.scene().leaf.iter().enumerate() {
            self.rec.log_static(
                format!("world/leaf/{i}/shape"),
                &rr::Boxes3D::from_sizes([[
                    spec.size_m[0] as f32,
                    spec.thickness_m as f32,
                    spec.size_m[1] as f32,
                ]])
                .with_colors([rr::Color::from_rgb(40, 160, 60)]),
            )?;
        }
        Ok(())
    }

    /// Each recorded camera's intrinsics, under its image entity (its pose is logged
    /// with its frames; a camera that records nothing shows no frustum).
    fn log_pinholes(&self) -> LogResult {
        for (name, camera, _) in self.cameras.iter().filter(|(_, _, rate)| *rate > 0.0) {
            let (w, h) = (camera.spec.width_px as f32, camera.spec.height_px as f32);
            self.rec.log_static(
                format!("world/{name}/image"),
                &rr::Pinhole::from_focal_length_and_resolution(
                    [camera.fx as f32, camera.fy as f32],
                    [w, h],
                )
                .with_camera_xyz(rr::components::ViewCoordinates::RDF),
            )?;
        }
        Ok(())
    }

    fn log_pergola(&self, truth: &Truth) -> LogResult {
        let p = &truth.scene().pergola;
        let wires: Vec<Vec<[f32; 3]>> = p
            .wires_y_m
            .iter()
            .map(|&y| {
                vec![
                    [p.x_min_m as f32, y as f32, p.height_m as f32],
                    [p.x_max_m as f32, y as f32, p.height_m as f32],
                ]
            })
            .collect();
        self.rec.log_static(
            "world/pergola",
            &rr::LineStrips3D::new(wires).with_colors([rr::Color::from_rgb(120, 90, 60)]),
        )
    }

    fn log_container(&self, truth: &Truth) -> LogResult {
        let k = &truth.scene().container;
        let c = k.floor_center_m;
        let s = k.inner_size_m;
        self.rec.log_static(
            "world/container",
            &rr::Boxes3D::from_centers_and_sizes(
                [[c[0] as f32, c[1] as f32, (c[2] + 0.5 * s[2]) as f32]],
                [[s[0] as f32, s[1] as f32, s[2] as f32]],
            )
            .with_colors([rr::Color::from_rgb(90, 90, 160)]),
        )
    }

    /// Every collision primitive of the URDF, fixed to the link entity that carries it
    /// (the link entities' transforms are logged with the geometry).
    fn log_robot_shapes(&self, truth: &Truth) -> LogResult {
        let scene = truth.scene();
        // The URDF may be bundled in the binary: read through the bundle.
        let text = vinebench_sim::bundled::read_to_string(&scene.robot.urdf);
        let Some(urdf) = text.ok().and_then(|t| urdf_rs::read_from_string(&t).ok()) else {
            return Ok(());
        };
        let tool = scene.robot.tool_root_link.as_deref();
        // Envelope links' shapes are planning volumes, not the robot's surface.
        let envelopes = &scene.robot.envelope_links;
        for link in urdf.links.iter().filter(|l| !envelopes.contains(&l.name)) {
            let (parent, offset) = if Some(link.name.as_str()) == tool {
                ("tool".to_string(), Isometry3::identity())
            } else {
                match truth.fused_link(&link.name) {
                    Some((fused, offset)) => (fused.to_string(), offset),
                    None => continue,
                }
            };
            for (k, c) in link.collision.iter().enumerate() {
                let entity = format!("world/robot/{parent}/{}/{k}", link.name);
                let origin = offset * vinebench_controller::model::urdf_pose(&c.origin);
                self.log_shape(&entity, &origin, &c.geometry)?;
            }
        }
        Ok(())
    }

    fn log_shape(
        &self,
        entity: &str,
        origin: &Isometry3<f64>,
        geometry: &urdf_rs::Geometry,
    ) -> LogResult {
        let grey = rr::Color::from_rgb(170, 170, 180);
        let shape = format!("{entity}/shape");
        match geometry {
            urdf_rs::Geometry::Box { size } => {
                let s = [size.0[0] as f32, size.0[1] as f32, size.0[2] as f32];
                self.rec.log_static(entity, &transform(origin))?;
                self.rec
                    .log_static(shape, &rr::Boxes3D::from_sizes([s]).with_colors([grey]))
            }
            urdf_rs::Geometry::Cylinder { radius, length } => {
                self.rec.log_static(entity, &transform(origin))?;
                self.rec.log_static(
                    shape,
                    &rr::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                        .with_colors([grey]),
                )
            }
            urdf_rs::Geometry::Sphere { radius } => {
                self.rec.log_static(entity, &transform(origin))?;
                self.rec.log_static(
                    shape,
                    &rr::Ellipsoids3D::from_radii([*radius as f32]).with_colors([grey]),
                )
            }
            _ => Ok(()),
        }
    }

    /// Logs one tick: scalars and events every tick, geometry at its rate, camera
    /// frames at theirs.
    pub fn log_tick(&mut self, truth: &Truth, r: &TickRecord) -> Result<(), BenchError> {
        self.log(truth, r)
            .map_err(|e| BenchError::output(&self.path, e))
    }

    fn log(&mut self, truth: &Truth, r: &TickRecord) -> LogResult {
        self.rec.set_time_sequence("tick", self.ticks);
        self.rec.set_duration_secs("sim_time", r.time_s);
        self.ticks += 1;
        self.time_s = r.time_s;
        for e in &r.events {
            self.log_event(e)?;
            if let EventKind::GaveUp(bunch, GiveUp::OutOfReach(u)) = &e.kind {
                self.log_unreachable(truth, *bunch, u)?;
            }
        }
        self.buffer_scalars(r);
        if self.scalars.buffered_ticks >= SCALAR_FLUSH_TICKS {
            self.scalars.flush(&self.rec)?;
        }
        if (self.ticks - 1) % self.geometry_stride != 0 {
            return Ok(());
        }
        self.log_tcp(r)?;
        self.log_robot(truth);
        self.log_bunches_and_leaves(truth)?;
        self.log_cameras(truth, r.time_s)?;
        self.transforms.buffered_frames += 1;
        if self.transforms.buffered_frames >= TRANSFORM_FLUSH_FRAMES {
            self.transforms.flush(&self.rec)?;
        }
        Ok(())
    }

    /// This tick's values of every plotted series (sent in columns, see
    /// [`ScalarColumns`]).
    fn buffer_scalars(&mut self, r: &TickRecord) {
        let (tick, t) = (self.ticks - 1, r.time_s);
        let columns = &mut self.scalars;
        let speed = r.tcp_twist.fixed_rows::<3>(0).norm();
        let speed_entity = match r.mode {
            Mode::Autonomous => "plots/tcp_speed/A",
            Mode::Teleoperation => "plots/tcp_speed/T",
            Mode::HandGuiding => "plots/tcp_speed/G",
        };
        columns.push(speed_entity, tick, t, speed);
        columns.push(
            "plots/tcp_speed_measured",
            tick,
            t,
            r.tcp_speed_measured_m_s,
        );
        columns.push("plots/mode", tick, t, mode_value(r.mode));
        const WRENCH: [&str; 3] = ["plots/wrench/fx", "plots/wrench/fy", "plots/wrench/fz"];
        const OFFSET: [&str; 3] = [
            "plots/operator_offset/x",
            "plots/operator_offset/y",
            "plots/operator_offset/z",
        ];
        for k in 0..3 {
            columns.push(WRENCH[k], tick, t, r.wrench[k]);
            if let Some(o) = r.operator_offset {
                columns.push(OFFSET[k], tick, t, o[k]);
            }
        }
        if let Some(e) = r.orientation_error_rad {
            columns.push("plots/teleop_pose/orientation_error", tick, t, e);
        }
        if let Some((desired, actual)) = r.swivel_rad {
            columns.push("plots/teleop_pose/swivel_desired", tick, t, desired);
            columns.push("plots/teleop_pose/swivel", tick, t, actual);
        }
        columns.push("plots/queries", tick, t, self.queries as f64);
        columns.buffered_ticks += 1;
    }

    fn log_event(&mut self, e: &Event) -> LogResult {
        let (text, level) = match &e.kind {
            EventKind::Say(t) => (format!("SAYS: {t} ({})", e.reason), rr::TextLogLevel::WARN),
            EventKind::Mode { from, to } => (
                format!("mode {} → {}: {}", from.letter(), to.letter(), e.reason),
                rr::TextLogLevel::INFO,
            ),
            EventKind::Phase { from, to } => (
                format!("phase {from:?} → {to:?}: {}", e.reason),
                rr::TextLogLevel::DEBUG,
            ),
            EventKind::Query {
                bunch,
                count,
                success,
            } => {
                self.queries += 1;
                (
                    format!(
                        "wrist query {count} on bunch {bunch}: {} ({})",
                        if *success { "found" } else { "failed" },
                        e.reason
                    ),
                    rr::TextLogLevel::INFO,
                )
            }
            EventKind::Harvested(b) => (format!("bunch {b} harvested"), rr::TextLogLevel::INFO),
            EventKind::GaveUp(b, _) => (
                format!("bunch {b} given up: {}", e.reason),
                rr::TextLogLevel::WARN,
            ),
            EventKind::HeadView { .. } => (crate::judge::event_text(e), rr::TextLogLevel::DEBUG),
        };
        self.rec
            .log("events", &rr::TextLog::new(text).with_level(level))
    }

    /// A harvest pose the arm could not reach: a red point where the TCP would have had
    /// to be (W), labelled with the pose and how close the arm came, at
    /// `world/out_of_reach/<bunch>`.
    fn log_unreachable(&mut self, truth: &Truth, bunch: BunchId, u: &Unreachable) -> LogResult {
        let base = &truth.scene().robot.chain.base_link;
        let Some(x_wb) = truth.frame_pose(base) else {
            return Ok(());
        };
        let at = v3(&(x_wb * nalgebra::Point3::from(u.position_b)).coords);
        let label = format!(
            "{}: {:.3} m, {:.1} deg short",
            u.pose.name(),
            u.shortfall.position_error_m,
            u.shortfall.angle_error_rad.to_degrees()
        );
        self.rec.log(
            format!("world/out_of_reach/{bunch}"),
            &rr::Points3D::new([at])
                .with_radii([0.015])
                .with_colors([rr::Color::from_rgb(230, 40, 40)])
                .with_labels([label]),
        )
    }

    fn log_tcp(&mut self, r: &TickRecord) -> LogResult {
        self.log_pose_if_moved("world/tcp".into(), &r.tcp_w);
        if let Some(x) = r.reference_w {
            let target = v3(&x.translation.vector);
            self.log_if_changed("world/tcp_target".into(), &target, || {
                rr::Points3D::new([target])
                    .with_radii([0.008])
                    .with_colors([rr::Color::from_rgb(250, 200, 0)])
            })?;
        }
        if let Some(g) = r.gaze_w {
            let gaze = v3(&g);
            self.log_if_changed("world/gaze".into(), &gaze, || {
                rr::Points3D::new([gaze])
                    .with_radii([0.012])
                    .with_colors([rr::Color::from_rgb(80, 160, 255)])
            })?;
        }
        if self.path_points.len() == PATH_CHUNK_POINTS {
            // The next chunk starts where this one ended, so the path has no gap.
            self.path_chunk += 1;
            self.path_points.drain(..PATH_CHUNK_POINTS - 1);
            self.path_colors.drain(..PATH_CHUNK_POINTS - 1);
        }
        self.path_points.push(v3(&r.tcp_w.translation.vector));
        self.path_colors.push(mode_color(r.mode));
        self.rec.log(
            format!("world/tcp_path/{}", self.path_chunk),
            &rr::Points3D::new(self.path_points.iter().copied())
                .with_colors(self.path_colors.iter().copied())
                .with_radii([0.003]),
        )
    }

    /// Logs `archetype` at `entity` unless the entity already shows `key` (what it
    /// was made from): the idle arm, the head at rest and sleeping bunches and leaves
    /// are not re-logged every geometry frame (latest-at keeps them on screen).
    fn log_if_changed<A: rr::AsComponents>(
        &mut self,
        entity: String,
        key: &[f32],
        archetype: impl FnOnce() -> A,
    ) -> LogResult {
        if !self.now_shows(&entity, key) {
            return Ok(());
        }
        self.rec.log(entity.as_str(), &archetype())
    }

    /// Records that `entity` shows `key`; false if it already did (nothing to log).
    fn now_shows(&mut self, entity: &str, key: &[f32]) -> bool {
        match self.shown.get_mut(entity) {
            Some(shown) if shown[..] == key[..] => false,
            Some(shown) => {
                shown.clear();
                shown.extend_from_slice(key);
                true
            }
            None => {
                self.shown.insert(entity.to_owned(), key.to_vec());
                true
            }
        }
    }

    /// Buffers the pose of `entity` unless it already shows it (see
    /// [`TransformColumns`]).
    fn log_pose_if_moved(&mut self, entity: String, x: &Isometry3<f64>) {
        let key = pose_key(x);
        if !self.now_shows(&entity, &key) {
            return;
        }
        let (t, q) = (&key[..3], &key[3..]);
        let row = (
            self.ticks - 1,
            self.time_s,
            [t[0], t[1], t[2]],
            [q[0], q[1], q[2], q[3]],
        );
        self.transforms.push(entity, row);
    }

    fn log_robot(&mut self, truth: &Truth) {
        for name in truth.link_names() {
            if let Some(x) = truth.frame_pose(name) {
                self.log_pose_if_moved(format!("world/robot/{name}"), &x);
            }
        }
        if let Some(x) = truth.tool_pose() {
            self.log_pose_if_moved("world/robot/tool".into(), &x);
        }
    }

    fn log_bunches_and_leaves(&mut self, truth: &Truth) -> LogResult {
        for (i, b) in truth.bunches().enumerate() {
            let berries: Vec<[f32; 3]> = b.berry_centres_w().iter().map(v3).collect();
            let radius = b.spec().berry_radius_m as f32;
            let key: Vec<f32> = berries.iter().flatten().copied().collect();
            self.log_if_changed(format!("world/bunch/{i}/berries"), &key, || {
                rr::Points3D::new(berries.iter().copied())
                    .with_radii([radius])
                    .with_colors([rr::Color::from_rgb(110, 40, 120)])
            })?;
            let (top, bottom) = b.peduncle_w();
            let (top, bottom) = (v3(&top), v3(&bottom));
            let key: Vec<f32> = top.iter().chain(&bottom).copied().collect();
            self.log_if_changed(format!("world/bunch/{i}/peduncle"), &key, || {
                rr::LineStrips3D::new([[top, bottom]])
                    .with_colors([rr::Color::from_rgb(60, 140, 40)])
            })?;
        }
        for i in 0..truth.scene().leaf.len() {
            if let Some(x) = truth.leaf_pose(i) {
                self.log_pose_if_moved(format!("world/leaf/{i}"), &x);
            }
        }
        Ok(())
    }

    /// Camera frames at each camera's rate: pose, pinhole, depth and segmentation; the
    /// colour image at its own rate, from the same render when both are due.
    fn log_cameras(&mut self, truth: &Truth, time_s: f64) -> LogResult {
        for k in 0..self.cameras.len() {
            let rate = self.cameras[k].2;
            if rate <= 0.0 || time_s < self.next_frame_s[k] {
                continue;
            }
            let (name, camera) = (self.cameras[k].0.clone(), Arc::clone(&self.cameras[k].1));
            self.next_frame_s[k] = time_s + 1.0 / rate;
            let colour = self.colour_rate_hz > 0.0 && time_s >= self.next_colour_s[k];
            if colour {
                self.next_colour_s[k] = time_s + 1.0 / self.colour_rate_hz;
            }
            let Some(view) = truth.camera_view(&camera.spec.frame) else {
                continue;
            };
            let base = format!("world/{name}");
            self.log_pose_if_moved(base.clone(), &view.x_wc);
            let job = FrameJob {
                tick: self.ticks - 1,
                time_s,
                image_entity: format!("{base}/image"),
                snapshot: camera.snapshot(truth, &view),
                camera,
                colour,
            };
            if let Err(e) = self.frames.submit(job) {
                self.frames_error.get_or_insert(e);
            }
        }
        Ok(())
    }

    /// Flushes and moves the finished recording into place.
    pub fn finish(mut self) -> Result<PathBuf, BenchError> {
        self.scalars
            .flush(&self.rec)
            .and_then(|()| self.transforms.flush(&self.rec))
            .map_err(|e| BenchError::output(&self.path, e))?;
        let frames = self.frames.finish();
        if let Some(e) = self.frames_error.take().or(frames.err()) {
            return Err(BenchError::output(&self.path, e));
        }
        self.rec
            .flush_blocking()
            .map_err(|e| BenchError::output(&self.path, e))?;
        drop(self.rec);
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| BenchError::output(&self.path, e))?;
        Ok(self.path)
    }

    /// Abandons the recording, removing the partial file.
    pub fn abandon(self) {
        let partial = self.partial.clone();
        drop(self.rec);
        let _ = std::fs::remove_file(partial);
    }
}

impl Observer for Recorder {
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        self.log_tick(&run.truth, record)
    }
}
