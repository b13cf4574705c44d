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
//! The machine is one `State` — an enum whose variants carry the data that
//! only means something in that phase (a state's data is born when it is entered and
//! dies when it is left) — and the data every state shares (the config, the target
//! bunch, the bunches known and done, the home pose). The phase, and with it the mode,
//! is derived from the state. Each state has its handler, one file per group of phases:
//!
//! ```text
//! mod.rs      the public face: Observation, Decision, Supervisor::step, the command
//!   ├─ state.rs    State: the enum of states and their data, the phase, "pending" words
//!   ├─ machine.rs  Machine: what the states share, events, transitions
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
mod machine;
mod motion;
mod query;
mod state;
mod tool;

use nalgebra::{Isometry3, Vector3};

pub use self::config::SupervisorConfig;
use self::machine::Machine;
use self::state::{Detecting, State};
use crate::head::HeadView;
pub use crate::messages::{
    BunchId, Detection, Event, EventKind, GiveUp, Mode, PerceptionAnswer, PerceptionRequest, Phase,
    ReachShortfall, ToolCommand, ToolFeedback, Unreachable, WristRequest,
};
use crate::spatial::Wrench;
use crate::tasks::admittance::Reference;
use crate::tasks::teleoperation::TeleopInput;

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
    /// Current phase (its mode: [`Decision::mode`]).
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

impl Decision {
    /// Current mode: the phase's.
    pub fn mode(&self) -> Mode {
        self.phase.mode()
    }
}

/// The state machine: its state and what the states share.
#[derive(Debug, Clone)]
pub struct Supervisor {
    /// The phase and the data only it needs.
    state: State,
    /// What every state reads and writes: the config, the target, the bunches.
    machine: Machine,
}

impl Supervisor {
    /// A supervisor in A, about to ask the head camera.
    pub fn new(config: SupervisorConfig) -> Self {
        Self {
            state: State::Detect(Detecting::first()),
            machine: Machine::new(config),
        }
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.state.phase().mode()
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.state.phase()
    }

    /// The bunch being worked on, if any.
    pub fn target_bunch(&self) -> Option<BunchId> {
        self.machine.target.as_ref().map(|t| t.detection.bunch)
    }

    /// Bunches harvested or given up so far.
    pub fn finished_bunches(&self) -> &[BunchId] {
        &self.machine.done_bunches
    }

    /// Every bunch the head camera has detected so far.
    pub fn known_bunches(&self) -> Vec<BunchId> {
        self.machine.known.iter().map(|d| d.bunch).collect()
    }

    /// What the supervisor waits for now, in words (none when it is done): an answer,
    /// a tool's feedback, the TCP on its way to a waypoint, the operator.
    pub fn pending(&self) -> Option<String> {
        let m = &self.machine;
        self.state.pending(&m.config, m.now, m.last_x_be.as_ref())
    }

    /// One tick: the current phase's step, then the level-2 command of the mode.
    pub fn step(&mut self, obs: &Observation) -> Decision {
        self.step_in(obs, &Everywhere)
    }

    /// One tick, with the arm's `workspace` to check a bunch's poses against before
    /// heading for it.
    pub fn step_in(&mut self, obs: &Observation, workspace: &dyn Workspace) -> Decision {
        let m = &mut self.machine;
        m.now = obs.time_s;
        m.last_x_be = Some(obs.x_be);
        if m.home.is_none() {
            m.home = Some(obs.x_be);
        }
        let mut tool = None;
        let mut perception = None;
        if let (true, State::Teleoperate(t)) = (obs.operator_reanchored, &mut self.state) {
            // A new t0: the tool stays where it is and follows the offset from here.
            t.anchor(obs);
        }
        self.handle(obs, &mut tool, &mut perception, workspace);
        if let Some(next) = self.machine.next.take() {
            self.enter(next);
        }
        if std::mem::take(&mut self.machine.release_tool) && tool.is_none() {
            tool = Some(ToolCommand::OpenGripper);
        }
        Decision {
            phase: self.phase(),
            command: self.command(obs),
            tool,
            perception,
            // A robot without a head chain has nothing to point.
            gaze: self.machine.gaze.filter(|_| obs.head.is_some()),
            events: std::mem::take(&mut self.machine.events),
        }
    }

    /// The current state's handler: it changes its own data and may ask for the next
    /// state (`Machine::go`).
    fn handle(
        &mut self,
        obs: &Observation,
        tool: &mut Option<ToolCommand>,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        let m = &mut self.machine;
        match &mut self.state {
            State::Detect(d) => m.detect(d, obs, perception, workspace),
            State::QueryWrist(q) => m.query_wrist(q, obs, perception, workspace),
            State::Teleoperate(t) => m.teleoperate(t, obs, perception, workspace),
            State::HandGuide(g) => m.hand_guide(g, obs),
            State::CloseGripper(w) => m.close_gripper(w, obs, tool),
            State::CloseScissors(w) => m.close_scissors(w, obs, tool),
            State::Release(r) => m.release(r, obs),
            State::ApproachView(motion) => m.at_view(motion, &obs.x_be),
            State::PreGrasp(motion) => m.at_pregrasp(motion, &obs.x_be),
            State::Grasp(motion) => m.at_cut(motion, &obs.x_be),
            State::Lift(motion) => m.lifted(motion, &obs.x_be),
            State::Place(motion) => m.over_container(motion, &obs.x_be, tool),
            State::Retreat(motion) => m.home_again(motion, &obs.x_be),
            State::Done(_) => {}
        }
    }

    /// Enters the next state and the mode it runs in: first the mode's change, if any,
    /// with its reason, then the phase's. A state asked for in the phase it is in
    /// changes nothing (its data goes on).
    fn enter(&mut self, next: machine::Next) {
        let (from, to) = (self.state.phase(), next.state.phase());
        if to.mode() != from.mode() {
            let kind = EventKind::Mode {
                from: from.mode(),
                to: to.mode(),
            };
            self.machine.event(kind, next.mode_reason);
        }
        if to != from {
            self.state = next.state;
            self.machine
                .event(EventKind::Phase { from, to }, next.phase_reason);
        }
    }

    /// What level 2 does in the current state's mode.
    fn command(&self, obs: &Observation) -> Command {
        let m = &self.machine;
        match &self.state {
            State::Teleoperate(t) => {
                let offset = obs.operator_offset.unwrap_or_else(Vector3::zeros);
                let above = Vector3::new(0.0, 0.0, m.config.peduncle_above_cluster_m);
                Command::Teleop {
                    input: TeleopInput {
                        position: t.anchor_b + offset - t.offset_origin_b,
                        velocity: Vector3::zeros(),
                    },
                    look_at: m.target.as_ref().map(|t| t.detection.position + above),
                }
            }
            State::HandGuide(_) => Command::HandGuide,
            autonomous => Command::Track(match autonomous.motion() {
                Some(motion) => motion.reference(m.now),
                None => Reference::hold(obs.x_be),
            }),
        }
    }
}
