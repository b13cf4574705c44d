//! `vinebench robot`: the profile doctor, the reachability map and the profile
//! template.
//!
//! The doctor loads a robot profile as a scenario naming it would ([`load`]), builds
//! the on-board models and the simulated robot from it, and prints for a newcomer, top
//! to bottom: the chain, the tool, the F/T frame, the cameras, the head chain, the
//! harvest axes in words ([`describe`]), where bunches are reachable ([`reach`]), and
//! every problem found with its fix ([`checks`]). With an output folder it writes the
//! reachability map ([`plot`], CSV). [`template`] writes a starting profile from a
//! URDF.
//!
//! * [`tree`] — the URDF's links and joints as a tree (paths, carriers, subtrees).

mod checks;
mod describe;
pub mod load;
mod plot;
pub mod reach;
pub mod template;
pub mod tree;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::DVector;
use vinebench_controller::model::RobotModel;
use vinebench_sim::world::robot::RobotConfig;
use vinebench_sim::world::urdf_prep::{self, PreparedUrdf};

use crate::atomic::AtomicFile;
use crate::error::BenchError;
pub use reach::{Grid, ReachMap, Steps};
use tree::UrdfTree;

/// The largest grid swept (a few minutes on one core).
pub const MAX_CELLS: usize = 100_000;

/// A problem the doctor found, and what to do about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// What is wrong, naming the key or the URDF element.
    pub what: String,
    /// How to fix it.
    pub fix: String,
}

impl Problem {
    fn new(what: impl Into<String>, fix: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            fix: fix.into(),
        }
    }
}

/// What `vinebench robot PROFILE` was asked.
#[derive(Debug, Clone, Default)]
pub struct DoctorOptions {
    /// A bundled profile's name or a profile file's path.
    pub profile: String,
    /// Where to write the reachability map (none: printed only).
    pub out: Option<PathBuf>,
    /// The grid of the map.
    pub grid: Grid,
}

/// The doctor's findings.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    /// The report, to print.
    pub text: String,
    /// Every problem found (also in `text`).
    pub problems: Vec<Problem>,
    /// The reachability map, when the arm's model could be built.
    pub map: Option<ReachMap>,
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Wall time of the map's sweep, s.
    pub sweep_s: f64,
}

/// Everything the doctor looked at.
pub(crate) struct Examined<'a> {
    pub robot: &'a RobotConfig,
    pub tree: UrdfTree<'a>,
    pub supervisor: &'a vinebench_controller::supervisor::SupervisorConfig,
    pub limit_margin: f64,
    /// The on-board arm model, or why it cannot be built.
    pub arm: Result<RobotModel, String>,
    /// The on-board head model (None: no head chain), or why it cannot be built.
    pub head: Option<Result<RobotModel, String>>,
    /// The sim's prepared URDF (tool detached), or why it cannot be prepared.
    pub prepared: Result<PreparedUrdf, String>,
    /// Whether the whole simulated world builds, or why not.
    pub sim: Result<(), String>,
}

impl Examined<'_> {
    /// The initial position of a joint as the plant starts it: the profile's value,
    /// else 0, clamped into the joint's range.
    pub fn initial(&self, joint: &str) -> f64 {
        let q = self
            .robot
            .initial_positions
            .get(joint)
            .copied()
            .unwrap_or(0.0);
        match self
            .tree
            .joint(joint)
            .map(vinebench_controller::model::joint_limits)
        {
            Some(Ok(l)) => q.clamp(l.position_min, l.position_max),
            _ => q,
        }
    }

    /// The arm's initial posture q (chain order).
    pub fn q0(&self, model: &RobotModel) -> DVector<f64> {
        DVector::from_iterator(
            model.dof(),
            model.joint_names().iter().map(|j| self.initial(j)),
        )
    }
}

/// Runs the doctor: loads `options.profile`, describes it, sweeps the map, writes it
/// into `options.out` (created if missing) when given. A profile that does not load
/// is a problem like any other (the load error names the file, line and key).
pub fn diagnose(options: &DoctorOptions) -> Result<Diagnosis, BenchError> {
    let g = &options.grid;
    let cells = g.x.values().len() * g.y.values().len() * g.z.values().len();
    if cells > MAX_CELLS {
        return Err(BenchError::scenario(
            "vinebench robot",
            format!("the grid --x {} --y {} --z {} has {cells} cells, more than {MAX_CELLS}: take larger steps", g.x, g.y, g.z),
        ));
    }
    let loaded = match load::load(&options.profile) {
        Ok(l) => l,
        Err(e) => {
            let problem = Problem::new(
                format!("the profile does not load: {}", load::without_anchor(&e)),
                "correct the key or file the message names (`vinebench defaults` documents every key under [robot])",
            );
            let text = format!(
                "robot profile {}\n\n{}",
                options.profile,
                checks::problems_text(std::slice::from_ref(&problem))
            );
            return Ok(Diagnosis {
                text,
                problems: vec![problem],
                map: None,
                written: Vec::new(),
                sweep_s: 0.0,
            });
        }
    };
    let scenario = &loaded.scenario;
    let robot = &scenario.scene.robot;
    let examined = examine(robot, &loaded.urdf, scenario);
    let mut problems = checks::all(&examined);
    let mut text = describe::all(&examined, &options.profile);
    let started = std::time::Instant::now();
    let map = examined.arm.as_ref().ok().map(|model| {
        ReachMap::sweep(
            model,
            &examined.q0(model),
            examined.supervisor,
            &options.grid,
        )
    });
    let sweep_s = started.elapsed().as_secs_f64();
    if let (Some(map), Ok(model)) = (&map, &examined.arm) {
        let _ = writeln!(
            text,
            "\nreachability (bunch cut points on the grid x {}, y {}, z {} m in B; {} cells in {:.1} s)",
            map.grid.x,
            map.grid.y,
            map.grid.z,
            map.cells.len(),
            sweep_s
        );
        text += &map.region_text();
        problems.extend(checks::reach(&examined, model, map));
    }
    let mut written = Vec::new();
    if let (Some(dir), Some(map)) = (&options.out, &map) {
        written = write_map(dir, &robot.name, map)?;
    }
    text.push('\n');
    text += &checks::problems_text(&problems);
    Ok(Diagnosis {
        text,
        problems,
        map,
        written,
        sweep_s,
    })
}

/// Builds what the doctor examines: the on-board models, the sim's preparation of the
/// URDF and the simulated world (with no bunch in it).
fn examine<'a>(
    robot: &'a RobotConfig,
    urdf: &'a urdf_rs::Robot,
    scenario: &'a crate::scenario::Scenario,
) -> Examined<'a> {
    let models = robot.models().map_err(|e| e.to_string());
    let (arm, head) = match models {
        Ok((arm, head)) => (Ok(arm), head.map(|h| h.map_err(|e| e.to_string()))),
        Err(e) => (Err(e), None),
    };
    let initial = |name: &str| robot.initial_positions.get(name).copied().unwrap_or(0.0);
    let detach: Vec<&str> = robot.tool_root_link.iter().map(String::as_str).collect();
    let in_chains = |name: &str| {
        robot.chain.joints.iter().any(|j| j == name) || robot.head.joints.iter().any(|j| j == name)
    };
    let prepared = urdf_prep::prepare(
        &robot.urdf,
        &urdf_prep::Additions {
            frames: &robot.frames,
            envelope_links: &robot.envelope_links,
        },
        &urdf_prep::package_search_path(&robot.package_path),
        &detach,
        in_chains,
        initial,
    )
    .map_err(|e| e.to_string());
    let mut scene = scenario.scene.clone();
    scene.bunch.clear();
    scene.leaf.clear();
    scene.tendril.clear();
    let sim = vinebench_sim::world::VineyardWorld::new(&scene, 0)
        .map(|_| ())
        .map_err(|e| e.to_string());
    Examined {
        robot,
        tree: UrdfTree::new(urdf),
        supervisor: &scenario.supervisor,
        limit_margin: scenario.controller.limit_margin,
        arm,
        head,
        prepared,
        sim,
    }
}

/// Writes DIR/<name>-reach.png, .svg and .csv.
fn write_map(dir: &Path, name: &str, map: &ReachMap) -> Result<Vec<PathBuf>, BenchError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| BenchError::output(dir, format!("cannot create: {e}")))?;
    let stem = dir.join(format!("{name}-reach"));
    let title = format!(
        "{name}: where a bunch (its cut point) can be harvested, top views at each height (B)"
    );
    let files = [
        stem.with_extension("png"),
        stem.with_extension("svg"),
        stem.with_extension("csv"),
    ];
    let (png, svg) = plot::render(map, &title, &files[0])?;
    // All three or none: each is committed once every one is written.
    let pending = [
        AtomicFile::write_all(&files[0], &png)?,
        AtomicFile::write_all(&files[1], svg.as_bytes())?,
        AtomicFile::write_all(&files[2], map.csv().as_bytes())?,
    ];
    let mut written = Vec::new();
    for file in pending {
        written.push(file.commit()?);
    }
    Ok(written)
}

/// What `vinebench robot` was asked: the doctor, or a starting profile.
#[derive(Debug, Clone)]
pub enum RobotCommand {
    /// `robot PROFILE [--out DIR] [grid]`.
    Doctor(DoctorOptions),
    /// `robot --new NAME --urdf PATH [--out FILE] [--force]`.
    New {
        /// The profile's name.
        name: String,
        /// The robot's URDF.
        urdf: PathBuf,
        /// Where to write it (None: stdout).
        out: Option<PathBuf>,
        /// Overwrite an existing `out`.
        force: bool,
    },
}

/// `vinebench robot …`: the doctor (exit status 1 with problems) or the template.
pub fn run(command: &RobotCommand) -> Result<std::process::ExitCode, BenchError> {
    use std::process::ExitCode;
    let options = match command {
        RobotCommand::Doctor(options) => options,
        RobotCommand::New {
            name,
            urdf,
            out,
            force,
        } => {
            write_template(name, urdf, out.as_deref(), *force)?;
            return Ok(ExitCode::SUCCESS);
        }
    };
    let diagnosis = diagnose(options)?;
    print!("{}", diagnosis.text);
    for written in &diagnosis.written {
        eprintln!("written: {}", written.display());
    }
    Ok(if diagnosis.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The starting profile on stdout or in `out` (an existing file only with `force`,
/// and then said).
fn write_template(
    name: &str,
    urdf: &Path,
    out: Option<&Path>,
    force: bool,
) -> Result<(), BenchError> {
    let text = template::new_profile(name, urdf)?;
    let Some(path) = out else {
        print!("{text}");
        return Ok(());
    };
    let existed = path.exists();
    if existed && !force {
        return Err(BenchError::output(
            path,
            "exists; not overwritten (pass --force to overwrite it)",
        ));
    }
    AtomicFile::write_all(path, text.as_bytes())?.commit()?;
    let how = if existed { "overwritten" } else { "written" };
    eprintln!(
        "{how}: {} (check it: vinebench robot {})",
        path.display(),
        path.display()
    );
    Ok(())
}
