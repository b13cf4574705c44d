//! The shared-control supervisor (paper Fig. 2), as pure logic.
//!
//! Each tick it reads an [`Observation`] (TCP pose, compensated wrench, the operator's
//! button and hand offset, answers to its perception requests, tool feedback) and
//! returns a [`Decision`]: the mode (A/T/G), the harvest phase, what level 2 should do,
//! tool and perception commands, and the events of the tick (transitions with their
//! reasons, spoken messages standing in for text-to-speech).
//!
//! Autonomous harvest of one bunch: head detection → view pose in front of the bunch →
//! wrist query → pre-grasp → grasp → close gripper → close scissors → lift → above the
//! container → open → back to the starting pose (out of the head camera's way) → next
//! bunch. A failed wrist query hands over to teleoperation;
//! each button press is a new query; success returns to A at pre-grasp; after
//! `max_queries` failures, hand-guiding; once the wrench stays below threshold for
//! `release_s`, A resumes at "close gripper". What the paper leaves open: no bunch
//! seen (done, with the reason), no button press for `teleop_timeout_s` or no guidance
//! for `guide_timeout_s` (the bunch is given up), a hand-guiding contact that does not
//! move the tool for `guide_stall_s` (the bunch is given up), a grasp or a cut that misses (the
//! gripper opens and the operator is asked to help; after `max_tool_misses` the bunch
//! is given up), several bunches in a row (a bunch given up sends the arm home and the
//! harvest goes on with the next), a bunch the arm cannot reach (checked against the
//! on-board [`Workspace`] before moving: said, skipped). A waypoint is reached when the
//! measured TCP is within tolerance of it; a TCP stuck short of it is held back, and
//! the harvest goes on from where it is.
//!
//! Positions are in the robot base B.
//!
//! The machine is one struct, [`Supervisor`]; its phase (which also gives the mode)
//! picks the handler of each tick, one file per group of phases:
//!
//! ```text
//! mod.rs      the machine: state, step, dispatch, transitions, events
//!   ├─ detect.rs   Detect: head queries, looks, choosing the next bunch
//!   ├─ query.rs    QueryWrist, Teleoperate: wrist queries, the operator's presses
//!   ├─ guide.rs    HandGuide: contact, release, stall
//!   ├─ tool.rs     CloseGripper, CloseScissors, Release: tool commands and misses
//!   ├─ motion.rs   the waypoint phases: trajectories and arrival
//!   ├─ leave.rs    leaving a bunch: out of reach, given up
//!   └─ config.rs   SupervisorConfig and its validation
//! ```

mod config;
mod detect;
mod guide;
mod leave;
mod motion;
mod query;
mod tool;

use nalgebra::{Isometry3, Vector3};

pub use self::config::SupervisorConfig;
use crate::gaze::LookRound;
use crate::head::HeadView;
pub use crate::messages::{
    BunchId, Detection, Event, EventKind, GiveUp, Mode, PerceptionAnswer, PerceptionRequest, Phase,
    ReachShortfall, ToolCommand, ToolFeedback, Unreachable, WristRequest,
};
use crate::spatial::Wrench;
use crate::tasks::admittance::Reference;
use crate::tasks::teleoperation::TeleopInput;
use crate::trajectory::Segment;

/// What the supervisor sees this tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time, s.
    pub time_s: f64,
    /// TCP pose, B.
    pub x_be: Isometry3<f64>,
    /// External wrench at E in B (compensated).
    pub wrench: Wrench,
    /// The IMU button was pressed this tick.
    pub button: bool,
    /// The operator's hand offset (eq. 13), B, when the IMU estimator is calibrated.
    pub operator_offset: Option<Vector3<f64>>,
    /// The estimator set a new t0 this tick (the start of a teleoperation episode):
    /// the offset starts again from here.
    pub operator_reanchored: bool,
    /// Answer to the last perception request, if it arrived this tick.
    pub perception: Option<PerceptionAnswer>,
    /// Tool feedback, if a tool command completed this tick.
    pub tool: Option<ToolFeedback>,
    /// The head camera's pose and whether the head has settled on the last gaze (a
    /// robot with a head chain; without one the head camera is queried where it is).
    pub head: Option<HeadView>,
}

/// What the arm can reach: the on-board stack answers with its kinematic model (joint
/// limits included); the supervisor asks before it heads for a bunch.
pub trait Workspace {
    /// Whether the TCP can be put at `pose` (B); if not, how close the arm comes and
    /// which joints stop it.
    fn check(&self, pose: &Isometry3<f64>) -> Result<(), ReachShortfall>;

    /// Whether the TCP can be put at `pose` (B).
    fn reachable(&self, pose: &Isometry3<f64>) -> bool {
        self.check(pose).is_ok()
    }
}

/// A workspace that reaches everywhere (for tests of the logic alone).
#[derive(Debug, Clone, Copy, Default)]
pub struct Everywhere;

impl Workspace for Everywhere {
    fn check(&self, _: &Isometry3<f64>) -> Result<(), ReachShortfall> {
        Ok(())
    }
}

/// What level 2 should do this tick.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Admittance around a reference (A).
    Track(Reference),
    /// TCP position from the operator; keep `look_at` centred in the wrist camera (T).
    Teleop {
        /// Position reference.
        input: TeleopInput,
        /// Point to keep in the image centre.
        look_at: Option<Vector3<f64>>,
    },
    /// Pure admittance to the human's wrench (G).
    HandGuide,
}

/// The supervisor's answer for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Current mode.
    pub mode: Mode,
    /// Current phase.
    pub phase: Phase,
    /// What level 2 does.
    pub command: Command,
    /// A tool command to execute now.
    pub tool: Option<ToolCommand>,
    /// A perception request to answer (by the next tick's observation).
    pub perception: Option<PerceptionRequest>,
    /// Where the head should look: a point in B, m (none: hold still; always none for a
    /// robot without a head chain).
    pub gaze: Option<Vector3<f64>>,
    /// What happened this tick.
    pub events: Vec<Event>,
}

/// What the supervisor has asked for and waits to hear back about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pending {
    /// A head-camera answer.
    Head,
    /// A wrist-camera answer on this bunch.
    Wrist(BunchId),
    /// The feedback of this tool command.
    Tool(ToolCommand),
}

/// A hand-guiding contact since the tool last moved: when it began, where the TCP was,
/// and the force felt.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StallWindow {
    since_s: f64,
    at: Isometry3<f64>,
    force_sum_n: f64,
    ticks: u32,
    /// Farthest the TCP has been from `at`, m.
    moved_m: f64,
}

impl StallWindow {
    fn new(now: f64, at: Isometry3<f64>) -> Self {
        Self {
            since_s: now,
            at,
            force_sum_n: 0.0,
            ticks: 0,
            moved_m: 0.0,
        }
    }
}

/// The state machine.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    phase: Phase,
    /// Current motion and when it started.
    segment: Option<(Segment, f64)>,
    /// Times the current waypoint was re-planned from the measured pose.
    replans: u32,
    /// The bunch being harvested and what is known of it.
    target: Option<Detection>,
    cut_point: Option<Vector3<f64>>,
    /// Wrist queries answered on the target: all of them, and those that count toward
    /// `max_queries`.
    queries: u32,
    counted_queries: u32,
    /// Grasps and cuts on the target that missed, and where the grasps were (B).
    tool_misses: u32,
    missed_b: Vec<Vector3<f64>>,
    done_bunches: Vec<BunchId>,
    /// Every bunch the head camera has detected so far (latest position of each): a
    /// bunch the arm hides from the head later is not forgotten.
    known: Vec<Detection>,
    /// The request or command issued and not yet answered (none: nothing pending).
    awaiting: Option<Pending>,
    /// The head's looks of this detection round (none: not begun).
    looking: Option<LookRound>,
    /// Where the head looks (B, m): in Detect the round's look, then the target bunch
    /// and, once the wrist camera has found it, its cut point.
    gaze: Option<Vector3<f64>>,
    /// Phase-entry time (timeouts).
    since_s: f64,
    /// Teleoperation: the TCP position and the operator offset when the episode began
    /// (each episode starts from its own origin, so the offset an earlier episode left
    /// does not make the tool jump).
    anchor: Vector3<f64>,
    offset_origin: Vector3<f64>,
    /// Hand-guiding: last time a contact was felt, and whether one was at all.
    last_contact_s: Option<f64>,
    /// Hand-guiding: the contact since the tool last moved (none before the first
    /// contact of the phase).
    stall: Option<StallWindow>,
    /// The TCP pose of the last tick (what is pending, in words).
    last_x_be: Option<Isometry3<f64>>,
    events: Vec<Event>,
    now: f64,
    /// The TCP pose at the first tick: where the arm retreats between bunches.
    home: Option<Isometry3<f64>>,
    /// Open the gripper with this tick's decision (a bunch given up while the gripper
    /// may hold).
    release_tool: bool,
}

impl Supervisor {
    /// A supervisor in A, about to ask the head camera.
    pub fn new(config: SupervisorConfig) -> Self {
        Self {
            config,
            phase: Phase::Detect,
            segment: None,
            replans: 0,
            target: None,
            cut_point: None,
            queries: 0,
            counted_queries: 0,
            tool_misses: 0,
            missed_b: Vec::new(),
            done_bunches: Vec::new(),
            known: Vec::new(),
            awaiting: None,
            looking: None,
            gaze: None,
            since_s: 0.0,
            anchor: Vector3::zeros(),
            offset_origin: Vector3::zeros(),
            last_contact_s: None,
            stall: None,
            last_x_be: None,
            events: Vec::new(),
            now: 0.0,
            home: None,
            release_tool: false,
        }
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.phase.mode()
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The bunch being worked on, if any.
    pub fn target_bunch(&self) -> Option<BunchId> {
        self.target.map(|t| t.bunch)
    }

    /// Bunches harvested or given up so far.
    pub fn finished_bunches(&self) -> &[BunchId] {
        &self.done_bunches
    }

    /// Every bunch the head camera has detected so far.
    pub fn known_bunches(&self) -> Vec<BunchId> {
        self.known.iter().map(|d| d.bunch).collect()
    }

    /// What the supervisor waits for now, in words (none when it is done): an answer,
    /// a tool's feedback, the TCP on its way to a waypoint, the operator.
    pub fn pending(&self) -> Option<String> {
        let c = &self.config;
        let left = |timeout_s: f64| (timeout_s - (self.now - self.since_s)).max(0.0);
        let waypoint = || match (&self.segment, &self.last_x_be) {
            (Some((segment, _)), Some(x_be)) => format!(
                "the TCP to reach its waypoint, {:.3} m away",
                (segment.to.translation.vector - x_be.translation.vector).norm()
            ),
            _ => "the TCP to reach its waypoint".to_string(),
        };
        Some(match self.phase {
            Phase::Done => return None,
            Phase::Detect if self.awaiting.is_some() => "a head-camera answer".into(),
            Phase::Detect => "the next head-camera query".into(),
            Phase::QueryWrist if self.awaiting.is_some() => "a wrist-camera answer".into(),
            Phase::QueryWrist => "a wrist query to be sent".into(),
            Phase::Teleoperate if self.awaiting.is_some() => {
                "the wrist-camera answer to the operator's press".into()
            }
            Phase::Teleoperate => format!(
                "a button press (teleoperation timeout in {:.1} s)",
                left(c.teleop_timeout_s)
            ),
            Phase::HandGuide => match (self.last_contact_s, &self.stall) {
                (None, _) => format!(
                    "the operator's hand on the tool (hand-guiding timeout in {:.1} s)",
                    left(c.guide_timeout_s)
                ),
                (Some(_), Some(w)) => format!(
                    "the operator to let go (in contact; the tool within {:.0} mm of where \
                     it was {:.1} s ago)",
                    w.moved_m * 1e3,
                    self.now - w.since_s
                ),
                (Some(_), None) => "the operator to let go".into(),
            },
            Phase::CloseGripper if self.awaiting.is_some() => "the gripper's feedback".into(),
            Phase::CloseScissors if self.awaiting.is_some() => "the scissors' feedback".into(),
            Phase::CloseGripper | Phase::CloseScissors => "a tool command to be sent".into(),
            Phase::Release => format!(
                "the open gripper's wait ({:.1} s left)",
                left(c.open_gripper_wait_s)
            ),
            Phase::ApproachView
            | Phase::PreGrasp
            | Phase::Grasp
            | Phase::Lift
            | Phase::Place
            | Phase::Retreat => waypoint(),
        })
    }

    fn event(&mut self, kind: EventKind, reason: impl Into<String>) {
        self.events.push(Event {
            time_s: self.now,
            kind,
            reason: reason.into(),
        });
    }

    fn say(&mut self, text: &str, reason: &str) {
        self.event(EventKind::Say(text.into()), reason);
    }

    /// Enters `phase` (the reason for both the mode and the phase).
    fn set_phase(&mut self, phase: Phase, reason: &str) {
        self.enter(phase, reason, reason);
    }

    /// Enters `phase` and the mode it runs in: first the mode's change, if any, with
    /// `mode_reason`, then the phase's with `phase_reason`.
    fn enter(&mut self, phase: Phase, mode_reason: &str, phase_reason: &str) {
        let (from_mode, to_mode) = (self.phase.mode(), phase.mode());
        if to_mode != from_mode {
            self.event(
                EventKind::Mode {
                    from: from_mode,
                    to: to_mode,
                },
                mode_reason,
            );
        }
        if phase != self.phase {
            let from = self.phase;
            self.phase = phase;
            self.since_s = self.now;
            // A stall is counted within one hand-guiding phase.
            self.stall = None;
            self.event(EventKind::Phase { from, to: phase }, phase_reason);
        }
    }

    /// One tick: the current phase's step, then the level-2 command of the mode.
    pub fn step(&mut self, obs: &Observation) -> Decision {
        self.step_in(obs, &Everywhere)
    }

    /// One tick, with the arm's `workspace` to check a bunch's poses against before
    /// heading for it.
    pub fn step_in(&mut self, obs: &Observation, workspace: &dyn Workspace) -> Decision {
        self.now = obs.time_s;
        self.last_x_be = Some(obs.x_be);
        if self.home.is_none() {
            self.home = Some(obs.x_be);
        }
        let mut tool = None;
        let mut perception = None;
        if obs.operator_reanchored && self.mode() == Mode::Teleoperation {
            // A new t0: the tool stays where it is and follows the offset from here.
            self.begin_teleoperation(obs);
        }
        match self.phase {
            Phase::Detect => self.detect(obs, &mut perception, workspace),
            Phase::QueryWrist => self.query_wrist(obs, &mut perception, workspace),
            Phase::Teleoperate => self.teleoperate(obs, &mut perception, workspace),
            Phase::HandGuide => self.hand_guide(obs),
            Phase::CloseGripper => self.close_gripper(obs, &mut tool),
            Phase::CloseScissors => self.close_scissors(obs, &mut tool),
            Phase::Release => self.release(obs),
            Phase::ApproachView
            | Phase::PreGrasp
            | Phase::Grasp
            | Phase::Lift
            | Phase::Place
            | Phase::Retreat => self.travel(&obs.x_be, &mut tool),
            Phase::Done => {}
        }
        if std::mem::take(&mut self.release_tool) && tool.is_none() {
            tool = Some(ToolCommand::OpenGripper);
        }
        Decision {
            mode: self.mode(),
            phase: self.phase,
            command: self.command(obs),
            tool,
            perception,
            // A robot without a head chain has nothing to point.
            gaze: self.gaze.filter(|_| obs.head.is_some()),
            events: std::mem::take(&mut self.events),
        }
    }

    /// What level 2 does in the current mode.
    fn command(&self, obs: &Observation) -> Command {
        match self.mode() {
            Mode::Autonomous => Command::Track(self.reference(&obs.x_be)),
            Mode::Teleoperation => {
                let offset = obs.operator_offset.unwrap_or_else(Vector3::zeros);
                let above = Vector3::new(0.0, 0.0, self.config.peduncle_above_cluster_m);
                Command::Teleop {
                    input: TeleopInput {
                        position: self.anchor + offset - self.offset_origin,
                        velocity: Vector3::zeros(),
                    },
                    look_at: self.target.map(|t| t.position + above),
                }
            }
            Mode::HandGuiding => Command::HandGuide,
        }
    }
}
