//! The Rerun recording of a run (DESIGN.md §7): one `.rrd` with the timelines
//! `sim_time` (s) and `tick`.
//!
//! Entities: `world/robot/<link>` (link frames as transforms, with every URDF collision
//! primitive under them) and `world/robot/tool`,
//! `world/tcp`, the reference `world/tcp_target`, and `world/tcp_path` (coloured by mode: green A, orange T, red G, as in
//! the paper's Fig. 5–6), `world/bunch/<i>` berries and peduncle, `world/leaf/<i>`,
//! `world/container`, `world/pergola`, `world/wrist_camera` and `world/head_camera`
//! (pinholes with `depth` and `segmentation` images at the cameras' rate), the scalar
//! series under `plots/` (TCP linear speed, operator offset, wrench, mode, queries), and
//! `events`, a text log of every transition and spoken message.
//!
//! The file is written to `<path>.partial` and renamed when complete: a recording is
//! there whole or not at all.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};
use rerun::RecordingStream;
use vinebench_controller::supervisor::{EventKind, Mode};

use crate::closed_loop::{ClosedLoop, TickRecord};
use crate::error::SimError;
use crate::scene::CameraSpec;
use crate::sensors::camera::PinholeCamera;

fn mode_color(mode: Mode) -> rerun::Color {
    match mode {
        Mode::Autonomous => rerun::Color::from_rgb(60, 180, 75),
        Mode::Teleoperation => rerun::Color::from_rgb(245, 130, 48),
        Mode::HandGuiding => rerun::Color::from_rgb(230, 25, 75),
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

fn transform(x: &Isometry3<f64>) -> rerun::Transform3D {
    let q = x.rotation.coords;
    rerun::Transform3D::from_translation_rotation(
        v3(&x.translation.vector),
        rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

/// Writes one run's recording.
pub struct Recorder {
    rec: RecordingStream,
    partial: PathBuf,
    path: PathBuf,
    cameras: Vec<(String, PinholeCamera, f64)>,
    next_frame_s: Vec<f64>,
    path_points: Vec<[f32; 3]>,
    path_colors: Vec<rerun::Color>,
    queries: u32,
    ticks: i64,
}

fn rerun_error(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Recording {
        path: path.into(),
        message: e.to_string(),
    }
}

impl Recorder {
    /// Starts a recording of `run` to `path`, logging the static scene.
    pub fn create(path: &Path, run: &ClosedLoop) -> Result<Self, SimError> {
        let partial = path.with_extension("rrd.partial");
        let rec = rerun::RecordingStreamBuilder::new("vinebench")
            .save(&partial)
            .map_err(|e| rerun_error(path, e))?;
        let scene = run.world().scene();
        let camera = |name: &str, spec: &CameraSpec| {
            (name.to_string(), PinholeCamera::new(spec), spec.rate_hz)
        };
        let cameras = vec![
            camera("wrist_camera", &scene.cameras.wrist),
            camera("head_camera", &scene.cameras.head),
        ];
        let recorder = Self {
            rec,
            partial,
            path: path.into(),
            next_frame_s: vec![0.0; cameras.len()],
            cameras,
            path_points: Vec::new(),
            path_colors: Vec::new(),
            queries: 0,
            ticks: 0,
        };
        recorder.log_static(run).map_err(|e| rerun_error(path, e))?;
        Ok(recorder)
    }

    fn log_static(&self, run: &ClosedLoop) -> Result<(), rerun::RecordingStreamError> {
        let scene = run.world().scene();
        self.rec
            .log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let p = &scene.pergola;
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
            &rerun::LineStrips3D::new(wires).with_colors([rerun::Color::from_rgb(120, 90, 60)]),
        )?;
        let k = &scene.container;
        let c = k.floor_center_m;
        let s = k.inner_size_m;
        self.rec.log_static(
            "world/container",
            &rerun::Boxes3D::from_centers_and_sizes(
                [[c[0] as f32, c[1] as f32, (c[2] + 0.5 * s[2]) as f32]],
                [[s[0] as f32, s[1] as f32, s[2] as f32]],
            )
            .with_colors([rerun::Color::from_rgb(90, 90, 160)]),
        )?;
        // Robot geometry: every collision primitive of the URDF, fixed to the link entity
        // that carries it (the link entities' transforms are logged every frame).
        let robot = &run.world().robot;
        if let Ok(urdf) = urdf_rs::read_file(&scene.robot.urdf) {
            let tool = scene.robot.tool_link.as_deref();
            for link in &urdf.links {
                let (parent, offset) = if Some(link.name.as_str()) == tool {
                    ("tool".to_string(), Isometry3::identity())
                } else {
                    match robot.fused_link(&link.name) {
                        Some((fused, offset)) => (fused.to_string(), offset),
                        None => continue,
                    }
                };
                for (k, c) in link.collision.iter().enumerate() {
                    let entity = format!("world/robot/{parent}/{}/{k}", link.name);
                    let origin = offset * vinebench_controller::model::urdf_pose(&c.origin);
                    let grey = rerun::Color::from_rgb(170, 170, 180);
                    match &c.geometry {
                        urdf_rs::Geometry::Box { size } => {
                            let s = [size.0[0] as f32, size.0[1] as f32, size.0[2] as f32];
                            self.rec.log_static(entity.as_str(), &transform(&origin))?;
                            self.rec.log_static(
                                format!("{entity}/shape"),
                                &rerun::Boxes3D::from_sizes([s]).with_colors([grey]),
                            )?;
                        }
                        urdf_rs::Geometry::Cylinder { radius, length } => {
                            self.rec.log_static(entity.as_str(), &transform(&origin))?;
                            self.rec.log_static(
                                format!("{entity}/shape"),
                                &rerun::Cylinders3D::from_lengths_and_radii(
                                    [*length as f32],
                                    [*radius as f32],
                                )
                                .with_colors([grey]),
                            )?;
                        }
                        urdf_rs::Geometry::Sphere { radius } => {
                            self.rec.log_static(entity.as_str(), &transform(&origin))?;
                            self.rec.log_static(
                                format!("{entity}/shape"),
                                &rerun::Ellipsoids3D::from_radii([*radius as f32])
                                    .with_colors([grey]),
                            )?;
                        }
                        _ => {}
                    }
                }
            }
        }
        Ok(())
    }

    /// Logs one tick.
    pub fn log_tick(&mut self, run: &ClosedLoop, r: &TickRecord) -> Result<(), SimError> {
        self.log(run, r).map_err(|e| rerun_error(&self.path, e))
    }

    fn log(&mut self, run: &ClosedLoop, r: &TickRecord) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.rec;
        rec.set_time_sequence("tick", self.ticks);
        rec.set_duration_secs("sim_time", r.time_s);
        self.ticks += 1;
        // Scalars, every tick.
        let speed = r.tcp_twist.fixed_rows::<3>(0).norm();
        for mode in [Mode::Autonomous, Mode::Teleoperation, Mode::HandGuiding] {
            if mode == r.mode {
                rec.log(
                    format!("plots/tcp_speed/{}", mode.letter()),
                    &rerun::Scalars::single(speed),
                )?;
            }
        }
        rec.log("plots/mode", &rerun::Scalars::single(mode_value(r.mode)))?;
        for (axis, k) in [("x", 0), ("y", 1), ("z", 2)] {
            rec.log(
                format!("plots/wrench/f{axis}"),
                &rerun::Scalars::single(r.wrench[k]),
            )?;
            if let Some(o) = r.operator_offset {
                rec.log(
                    format!("plots/operator_offset/{axis}"),
                    &rerun::Scalars::single(o[k]),
                )?;
            }
        }
        for e in &r.events {
            if let EventKind::Query { .. } = e.kind {
                self.queries += 1;
            }
            let (text, level) = match &e.kind {
                EventKind::Say(t) => (
                    format!("SAYS: {t} ({})", e.reason),
                    rerun::TextLogLevel::WARN,
                ),
                EventKind::Mode { from, to } => (
                    format!("mode {} → {}: {}", from.letter(), to.letter(), e.reason),
                    rerun::TextLogLevel::INFO,
                ),
                EventKind::Phase { from, to } => (
                    format!("phase {from:?} → {to:?}: {}", e.reason),
                    rerun::TextLogLevel::DEBUG,
                ),
                EventKind::Query {
                    bunch,
                    count,
                    success,
                } => (
                    format!(
                        "wrist query {count} on bunch {bunch}: {} ({})",
                        if *success { "found" } else { "failed" },
                        e.reason
                    ),
                    rerun::TextLogLevel::INFO,
                ),
                EventKind::Harvested(b) => {
                    (format!("bunch {b} harvested"), rerun::TextLogLevel::INFO)
                }
                EventKind::GaveUp(b) => (
                    format!("bunch {b} given up: {}", e.reason),
                    rerun::TextLogLevel::WARN,
                ),
            };
            rec.log("events", &rerun::TextLog::new(text).with_level(level))?;
        }
        rec.log(
            "plots/queries",
            &rerun::Scalars::single(self.queries as f64),
        )?;
        // Geometry, at 20 Hz.
        if self.ticks % 5 != 1 {
            return Ok(());
        }
        let world = run.world();
        rec.log("world/tcp", &transform(&r.tcp_w))?;
        if let Some(x) = r.reference_w {
            rec.log(
                "world/tcp_target",
                &rerun::Points3D::new([v3(&x.translation.vector)])
                    .with_radii([0.008])
                    .with_colors([rerun::Color::from_rgb(250, 200, 0)]),
            )?;
        }
        self.path_points.push(v3(&r.tcp_w.translation.vector));
        self.path_colors.push(mode_color(r.mode));
        rec.log(
            "world/tcp_path",
            &rerun::Points3D::new(self.path_points.clone())
                .with_colors(self.path_colors.clone())
                .with_radii([0.003]),
        )?;
        for name in world.robot.link_names() {
            if let Some(x) = world.frame_pose(name) {
                rec.log(format!("world/robot/{name}"), &transform(&x))?;
            }
        }
        if let Some(tool) = world.robot.tool() {
            if let Some(body) = world.physics.bodies.get(tool.body) {
                rec.log(
                    "world/robot/tool",
                    &transform(&crate::adapter::from_pose(body.position())),
                )?;
            }
        }
        for (i, b) in world.bunches.iter().enumerate() {
            let x = b.pose(&world.physics);
            let berries: Vec<[f32; 3]> = b
                .berry_centres
                .iter()
                .map(|c| v3(&(x * Point3::from(*c)).coords))
                .collect();
            rec.log(
                format!("world/bunch/{i}/berries"),
                &rerun::Points3D::new(berries)
                    .with_radii([b.spec.berry_radius_m as f32])
                    .with_colors([rerun::Color::from_rgb(110, 40, 120)]),
            )?;
            let (top, bottom) = b.peduncle_w(&world.physics);
            rec.log(
                format!("world/bunch/{i}/peduncle"),
                &rerun::LineStrips3D::new([[v3(&top), v3(&bottom)]])
                    .with_colors([rerun::Color::from_rgb(60, 140, 40)]),
            )?;
        }
        for (i, spec) in world.scene().leaf.iter().enumerate() {
            if let Some(x) = world.leaf_pose(i) {
                rec.log(format!("world/leaf/{i}"), &transform(&x))?;
                rec.log(
                    format!("world/leaf/{i}/shape"),
                    &rerun::Boxes3D::from_sizes([[
                        spec.size_m[0] as f32,
                        spec.thickness_m as f32,
                        spec.size_m[1] as f32,
                    ]])
                    .with_colors([rerun::Color::from_rgb(40, 160, 60)]),
                )?;
            }
        }
        // Camera frames at their rate.
        for (k, (name, camera, rate)) in self.cameras.iter().enumerate() {
            if *rate <= 0.0 || r.time_s < self.next_frame_s[k] {
                continue;
            }
            self.next_frame_s[k] = r.time_s + 1.0 / rate;
            let Some(view) = world.camera_view(&camera.spec.frame) else {
                continue;
            };
            let base = format!("world/{name}");
            rec.log(base.as_str(), &transform(&view.x_wc))?;
            let (w, h) = (camera.spec.width_px as f32, camera.spec.height_px as f32);
            rec.log(
                format!("{base}/image"),
                &rerun::Pinhole::from_focal_length_and_resolution(
                    [camera.fx as f32, camera.fy as f32],
                    [w, h],
                )
                .with_camera_xyz(rerun::components::ViewCoordinates::RDF),
            )?;
            let frame = camera.render(&world.physics, &view);
            let size = [frame.width as u32, frame.height as u32];
            let depth: Vec<u8> = frame.depth_m.iter().flat_map(|d| d.to_le_bytes()).collect();
            rec.log(
                format!("{base}/image/depth"),
                &rerun::DepthImage::from_data_type_and_bytes(
                    depth,
                    size,
                    rerun::ChannelDatatype::F32,
                )
                .with_meter(1.0),
            )?;
            let seg: Vec<u8> = frame
                .segmentation
                .iter()
                .flat_map(|s| (s & 0xff).to_le_bytes())
                .collect();
            rec.log(
                format!("{base}/image/segmentation"),
                &rerun::SegmentationImage::new(
                    seg,
                    rerun::components::ImageFormat::segmentation(size, rerun::ChannelDatatype::U16),
                ),
            )?;
        }
        Ok(())
    }

    /// Flushes and moves the finished recording into place.
    pub fn finish(self) -> Result<PathBuf, SimError> {
        self.rec
            .flush_blocking()
            .map_err(|e| rerun_error(&self.path, e))?;
        drop(self.rec);
        std::fs::rename(&self.partial, &self.path).map_err(|e| rerun_error(&self.path, e))?;
        Ok(self.path)
    }

    /// Abandons the recording, removing the partial file.
    pub fn abandon(self) {
        let partial = self.partial.clone();
        drop(self.rec);
        let _ = std::fs::remove_file(partial);
    }
}
