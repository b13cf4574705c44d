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

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::gaze::{HeadSearchConfig, LookRound, LookStep};
use crate::head::HeadView;
pub use crate::messages::{
    BunchId, Detection, Event, EventKind, Mode, PerceptionAnswer, PerceptionRequest, Phase,
    ToolCommand, ToolFeedback, WristRequest,
};
use crate::messages::Look;
use crate::spatial::Wrench;
use crate::tasks::admittance::Reference;
use crate::tasks::teleoperation::TeleopInput;
use crate::trajectory::Segment;


/// Parameters of the state machine (the scenario file's `[supervisor]`; paper values
/// where it gives them). Positions are in B.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Wrist queries before hand-guiding (paper: 4).
    pub max_queries: u32,
    /// Quiet time that ends hand-guiding, s (paper: 2).
    pub release_s: f64,
    /// Force above which the operator is touching the tool, N (default 3).
    pub contact_force_n: f64,
    /// Moment above which the operator is touching the tool, N·m (default 0.5).
    pub contact_torque_nm: f64,
    /// Distance of the view pose before the bunch, m (default 0.25).
    pub view_distance_m: f64,
    /// Distance of the pre-grasp pose before the cut point, m (default 0.10).
    pub pregrasp_distance_m: f64,
    /// How far the cut bunch is lifted (and backed off), m (default 0.08).
    pub lift_m: f64,
    /// Height of the cut point above the head camera's bunch estimate, m (default 0.11).
    pub peduncle_above_cluster_m: f64,
    /// Tool orientation for harvesting in B. Not read from a scenario file: the bench
    /// derives it from the robot profile's harvest axes (default: vinebench's robot,
    /// E's z forward and its y up).
    #[serde(skip)]
    pub harvest_orientation: UnitQuaternion<f64>,
    /// The TCP axis that points along the approach, in E (unit). Not read from a
    /// scenario file: the robot profile's `harvest.approach_axis` (default z).
    #[serde(skip, default = "Vector3::z")]
    pub approach_axis_tcp: Vector3<f64>,
    /// Height above the container floor (`container.floor_center_m`) at which the
    /// gripper opens, m (default 0.55).
    pub drop_height_m: f64,
    /// Where the tool opens over the container (B). Not read from a scenario file: the
    /// bench computes it from the container, `drop_height_m` and `harvest_orientation`.
    #[serde(skip)]
    pub drop_pose: Isometry3<f64>,
    /// Time the opened gripper waits over the container before the bunch counts as
    /// harvested, s (default 1).
    pub open_gripper_wait_s: f64,
    /// Trajectory speed cap, m/s (default 0.15).
    pub max_speed_m_s: f64,
    /// Trajectory angular-rate cap, rad/s (default 0.6).
    pub max_rate_rad_s: f64,
    /// Shortest trajectory segment, s (default 0.5).
    pub min_segment_s: f64,
    /// Give up a bunch after this long in T without a button press, s (default 60).
    pub teleop_timeout_s: f64,
    /// Give up a bunch after this long in G without contact, s (default 60).
    pub guide_timeout_s: f64,
    /// Give up a bunch when, in G, the wrench has stayed above the contact threshold
    /// (gaps shorter than `release_s` included) this long while the TCP stayed within
    /// `guide_stall_m` and `guide_stall_rad` of where it was: someone pushes and the
    /// arm does not follow (a joint limit, a collision), s (default 8: longer than a
    /// person pushes one way before trying another, the operator model's
    /// `hand.stuck_s`, so the robot speaks before they give up).
    pub guide_stall_s: f64,
    /// ... the distance the TCP must move to count as following, m (default 0.01: a
    /// free push of `contact_force_n` moves it that far in under a second).
    pub guide_stall_m: f64,
    /// ... and the angle it must turn, rad (default 0.05: turning the tool upright
    /// counts as following).
    pub guide_stall_rad: f64,
    /// A waypoint is reached when the TCP is this close to it, m (default 0.01).
    pub arrival_tolerance_m: f64,
    /// The view pose is reached when the TCP is this close to it, m (default 0.05: the
    /// camera need not be exact, and a leaf the arm brushes may hold it back).
    pub view_tolerance_m: f64,
    /// ... and its orientation this close, rad (default 0.05).
    pub arrival_tolerance_rad: f64,
    /// The gripper opens once the TCP is this close to the drop pose, in any
    /// orientation, m (default 0.2: anywhere above the container's opening will do; the
    /// default drop pose lies beyond the arm's reach with the harvesting orientation).
    pub drop_tolerance_m: f64,
    /// Time after a trajectory's end within which the TCP should reach the waypoint, s;
    /// later it counts as held back and the harvest goes on from where it is
    /// (default 4). Counted from the end of the last re-planned trajectory.
    pub arrival_timeout_s: f64,
    /// A waypoint the TCP is not within tolerance of when its trajectory ends is
    /// re-planned from the measured pose, up to this many times, before the arrival
    /// timeout runs (default 2). With the paper's K_P = 0 the admittance tracks the
    /// reference's velocity, not its position: a contact that pushed the tool back on
    /// the way leaves it short for good unless the supervisor plans again.
    pub max_replans: u32,
    /// A harvest pose counts as reachable when the arm's inverse kinematics, inside
    /// the joint limits, gets within this of it (position error in m plus orientation
    /// error in rad; default 0.02).
    pub reach_tolerance: f64,
    /// A bunch is given up after this many grasps or cuts that missed (default 2).
    pub max_tool_misses: u32,
    /// After a grasp closed on nothing, the wrist camera is told not to take a stem
    /// whose cut point lies this close to the missed one horizontally, at any height,
    /// for the peduncle, m (default 0.02: the gripper's reach; a real detector would
    /// suppress that stem, and stems hang: from another viewpoint the same stem's cut
    /// point is estimated higher or lower on it).
    pub missed_radius_m: f64,
    /// Whether the autonomous wrist query counts toward `max_queries` (default true:
    /// the paper's experiment 2 reaches four with one autonomous and three operator
    /// queries; false counts only the queries the operator sends).
    pub count_autonomous_query: bool,
    /// How the head looks for bunches (a robot with a head chain).
    pub head: HeadSearchConfig,
}

impl SupervisorConfig {
    /// Range checks of every field; the error names the key.
    pub fn validate(&self) -> Result<(), crate::params::ParamError> {
        let mut c = crate::params::Checker::new();
        c.at_least("max_queries", self.max_queries.into(), 1);
        c.at_least("max_tool_misses", self.max_tool_misses.into(), 1);
        for (key, v) in [
            ("release_s", self.release_s),
            ("view_distance_m", self.view_distance_m),
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_rate_rad_s", self.max_rate_rad_s),
            ("min_segment_s", self.min_segment_s),
            ("teleop_timeout_s", self.teleop_timeout_s),
            ("guide_timeout_s", self.guide_timeout_s),
            ("guide_stall_s", self.guide_stall_s),
            ("guide_stall_m", self.guide_stall_m),
            ("guide_stall_rad", self.guide_stall_rad),
            ("arrival_tolerance_m", self.arrival_tolerance_m),
            ("arrival_tolerance_rad", self.arrival_tolerance_rad),
            ("drop_tolerance_m", self.drop_tolerance_m),
            ("view_tolerance_m", self.view_tolerance_m),
            ("reach_tolerance", self.reach_tolerance),
            ("missed_radius_m", self.missed_radius_m),
            ("arrival_timeout_s", self.arrival_timeout_s),
            ("open_gripper_wait_s", self.open_gripper_wait_s),
            ("contact_force_n", self.contact_force_n),
            ("contact_torque_nm", self.contact_torque_nm),
        ] {
            c.positive(key, v);
        }
        for (key, v) in [
            ("pregrasp_distance_m", self.pregrasp_distance_m),
            ("lift_m", self.lift_m),
        ] {
            c.non_negative(key, v);
        }
        c.finite("peduncle_above_cluster_m", &[self.peduncle_above_cluster_m]);
        c.finite("drop_height_m", &[self.drop_height_m]);
        let q = self.harvest_orientation.coords;
        c.finite("harvest_orientation", q.as_slice());
        c.nested("head", self.head.validate());
        c.finish()
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        let half_pi = std::f64::consts::FRAC_PI_2;
        Self {
            max_queries: 4,
            release_s: 2.0,
            contact_force_n: 3.0,
            contact_torque_nm: 0.5,
            view_distance_m: 0.25,
            pregrasp_distance_m: 0.10,
            lift_m: 0.08,
            peduncle_above_cluster_m: 0.11,
            harvest_orientation: UnitQuaternion::from_axis_angle(&Vector3::y_axis(), half_pi)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half_pi),
            approach_axis_tcp: Vector3::z(),
            drop_height_m: 0.55,
            drop_pose: Isometry3::from_parts(
                Translation3::new(0.2, -0.6, 0.9),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
            ),
            open_gripper_wait_s: 1.0,
            max_speed_m_s: 0.15,
            max_rate_rad_s: 0.6,
            min_segment_s: 0.5,
            teleop_timeout_s: 60.0,
            guide_timeout_s: 60.0,
            guide_stall_s: 8.0,
            guide_stall_m: 0.01,
            guide_stall_rad: 0.05,
            arrival_tolerance_m: 0.01,
            arrival_tolerance_rad: 0.05,
            drop_tolerance_m: 0.2,
            view_tolerance_m: 0.05,
            arrival_timeout_s: 4.0,
            max_replans: 2,
            count_autonomous_query: true,
            max_tool_misses: 2,
            missed_radius_m: 0.02,
            reach_tolerance: 0.02,
            head: HeadSearchConfig::default(),
        }
    }
}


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
    /// Whether the TCP can be put at `pose` (B).
    fn reachable(&self, pose: &Isometry3<f64>) -> bool;
}

/// A workspace that reaches everywhere (for tests of the logic alone).
#[derive(Debug, Clone, Copy, Default)]
pub struct Everywhere;

impl Workspace for Everywhere {
    fn reachable(&self, _: &Isometry3<f64>) -> bool {
        true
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

/// The state machine.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    mode: Mode,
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
    /// Requests issued and not yet answered.
    waiting: bool,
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

/// How far the TCP is on its way to the current waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Arrival {
    /// The trajectory runs, or the TCP is still settling onto its end.
    OnTheWay,
    /// Within tolerance of the waypoint.
    There,
    /// The trajectory ended short of the waypoint, with re-plans left.
    Short,
    /// The trajectory ended `arrival_timeout_s` ago and the TCP is still this far.
    Stuck { distance_m: f64 },
}

impl Supervisor {
    /// A supervisor in A, about to ask the head camera.
    pub fn new(config: SupervisorConfig) -> Self {
        Self {
            config,
            mode: Mode::Autonomous,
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
            waiting: false,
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
        self.mode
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
            Phase::Detect if self.waiting => "a head-camera answer".into(),
            Phase::Detect => "the next head-camera query".into(),
            Phase::QueryWrist if self.waiting => "a wrist-camera answer".into(),
            Phase::QueryWrist => "a wrist query to be sent".into(),
            Phase::Teleoperate if self.waiting => {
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
            Phase::CloseGripper if self.waiting => "the gripper's feedback".into(),
            Phase::CloseScissors if self.waiting => "the scissors' feedback".into(),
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

    fn set_mode(&mut self, mode: Mode, reason: &str) {
        if mode != self.mode {
            let from = self.mode;
            self.mode = mode;
            self.event(EventKind::Mode { from, to: mode }, reason);
        }
    }

    fn set_phase(&mut self, phase: Phase, reason: &str) {
        if phase != self.phase {
            let from = self.phase;
            self.phase = phase;
            self.since_s = self.now;
            // A stall is counted within one hand-guiding phase.
            self.stall = None;
            self.event(EventKind::Phase { from, to: phase }, reason);
        }
    }

    fn move_to(&mut self, from: &Isometry3<f64>, to: Isometry3<f64>) {
        self.replans = 0;
        self.plan(from, to);
    }

    /// A trajectory from `from` to `to`, starting now.
    fn plan(&mut self, from: &Isometry3<f64>, to: Isometry3<f64>) {
        let c = &self.config;
        self.segment = Some((
            Segment::new(
                *from,
                to,
                c.max_speed_m_s,
                c.max_rate_rad_s,
                c.min_segment_s,
            ),
            self.now,
        ));
    }

    fn harvest_pose(&self, point: Vector3<f64>, back_m: f64) -> Isometry3<f64> {
        let approach = self.config.harvest_orientation * self.config.approach_axis_tcp;
        Isometry3::from_parts(
            Translation3::from(point - approach * back_m),
            self.config.harvest_orientation,
        )
    }

    /// Hold the current segment's end (or the TCP pose if there is none).
    fn reference(&self, x_be: &Isometry3<f64>) -> Reference {
        match &self.segment {
            Some((segment, start)) => segment.sample(self.now - start),
            None => Reference::hold(*x_be),
        }
    }

    /// How far the TCP is on its way to the current segment's end: the trajectory is
    /// over and the measured pose within `tolerance_m` and `tolerance_rad` of its end.
    fn arrival(&self, x_be: &Isometry3<f64>, tolerance_m: f64, tolerance_rad: f64) -> Arrival {
        let Some((segment, start)) = &self.segment else {
            return Arrival::There;
        };
        let elapsed = self.now - start;
        if !segment.finished(elapsed) {
            return Arrival::OnTheWay;
        }
        let distance_m = (segment.to.translation.vector - x_be.translation.vector).norm();
        let angle_rad = segment.to.rotation.angle_to(&x_be.rotation);
        if distance_m <= tolerance_m && angle_rad <= tolerance_rad {
            Arrival::There
        } else if self.replans < self.config.max_replans {
            Arrival::Short
        } else if elapsed - segment.duration_s > self.config.arrival_timeout_s {
            Arrival::Stuck { distance_m }
        } else {
            Arrival::OnTheWay
        }
    }

    /// Whether the waypoint `what` is reached. The workspace check found it reachable,
    /// so a TCP stuck short of it is held back (a leaf, the bunch): said, and the
    /// harvest goes on from where the tool is — the camera, the gripper or the
    /// container then tells whether that was good enough.
    fn reached(
        &mut self,
        x_be: &Isometry3<f64>,
        what: &str,
        tolerance_m: f64,
        tolerance_rad: f64,
    ) -> bool {
        match self.arrival(x_be, tolerance_m, tolerance_rad) {
            Arrival::There => true,
            Arrival::OnTheWay => false,
            Arrival::Short => {
                if let Some((segment, _)) = &self.segment {
                    let to = segment.to;
                    self.replans += 1;
                    self.plan(x_be, to);
                }
                false
            }
            Arrival::Stuck { distance_m } => {
                self.say(
                    &format!("Something holds me back from {what}; I go on from here."),
                    &format!("the TCP stopped {distance_m:.3} m short of {what}"),
                );
                true
            }
        }
    }

    /// Whether the poses of a harvest at `cut` still ahead are reachable — the view pose
    /// (when `with_view`), the pre-grasp pose and the cut point; if not, the bunch is
    /// said to be out of reach and given up.
    fn check_reach(
        &mut self,
        obs: &Observation,
        cut: Vector3<f64>,
        with_view: bool,
        workspace: &dyn Workspace,
    ) -> bool {
        let c = &self.config;
        let poses = [
            ("the view pose", c.view_distance_m),
            ("the pre-grasp pose", c.pregrasp_distance_m),
            ("the cut point", 0.0),
        ];
        let Some(what) = poses
            .iter()
            .skip(usize::from(!with_view))
            .find(|(_, back)| !workspace.reachable(&self.harvest_pose(cut, *back)))
            .map(|(what, _)| *what)
        else {
            return true;
        };
        let bunch = self.target.map(|t| t.bunch.to_string()).unwrap_or_default();
        let reason = format!("out of reach: the arm cannot reach {what}");
        self.say(&format!("Bunch {bunch} is out of reach."), &reason);
        self.give_up(&obs.x_be, &reason);
        false
    }

    /// Gives the target up: said, recorded, the gripper opened, and back to the starting
    /// pose before looking for the next bunch (from there the head camera sees the row).
    fn give_up(&mut self, x_be: &Isometry3<f64>, reason: &str) {
        if let Some(t) = self.target.take() {
            self.done_bunches.push(t.bunch);
            self.event(EventKind::GaveUp(t.bunch), reason);
        }
        self.gaze = None;
        self.release_tool = true;
        self.waiting = false;
        self.set_mode(Mode::Autonomous, reason);
        let home = self.home.unwrap_or(*x_be);
        self.move_to(x_be, home);
        self.set_phase(Phase::Retreat, reason);
    }

    /// Back at the starting pose: ask the head camera for the next bunch.
    fn next_bunch(&mut self, x_be: &Isometry3<f64>, reason: &str) {
        self.target = None;
        self.cut_point = None;
        self.queries = 0;
        self.counted_queries = 0;
        self.waiting = false;
        self.looking = None;
        self.set_mode(Mode::Autonomous, reason);
        self.set_phase(Phase::Detect, reason);
        self.segment = Some((Segment::new(*x_be, *x_be, 1.0, 1.0, 1e-3), self.now));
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
        if obs.operator_reanchored && self.mode == Mode::Teleoperation {
            // A new t0: the tool stays where it is and follows the offset from here.
            self.begin_teleoperation(obs);
        }
        let x_be = obs.x_be;
        let phase = self.phase;
        let c = &self.config;
        let (near_m, near_rad) = (c.arrival_tolerance_m, c.arrival_tolerance_rad);
        let view_m = c.view_tolerance_m;
        // Over the container only the position matters, and loosely.
        let (drop_m, any_rad) = (c.drop_tolerance_m, std::f64::consts::PI);
        match phase {
            Phase::Detect => self.detect(obs, &mut perception, workspace),
            Phase::ApproachView if self.reached(&x_be, "the view pose", view_m, near_rad) => {
                self.set_phase(Phase::QueryWrist, "at the view pose");
            }
            Phase::QueryWrist => self.query_wrist(obs, &mut perception, workspace),
            Phase::Teleoperate => self.teleoperate(obs, &mut perception, workspace),
            Phase::HandGuide => self.hand_guide(obs),
            Phase::PreGrasp if self.reached(&x_be, "the pre-grasp pose", near_m, near_rad) => {
                if let Some(cut) = self.cut_point {
                    self.move_to(&x_be, self.harvest_pose(cut, 0.0));
                }
                self.set_phase(Phase::Grasp, "at the pre-grasp pose");
            }
            Phase::Grasp if self.reached(&x_be, "the cut point", near_m, near_rad) => {
                self.set_phase(Phase::CloseGripper, "at the cut point");
            }
            Phase::CloseGripper => self.close_gripper(obs, &mut tool),
            Phase::CloseScissors => self.close_scissors(obs, &mut tool),
            Phase::Lift if self.reached(&x_be, "the lift pose", near_m, near_rad) => {
                self.move_to(&x_be, self.config.drop_pose);
                self.set_phase(Phase::Place, "the bunch is clear");
            }
            Phase::Place if self.reached(&x_be, "the container", drop_m, any_rad) => {
                tool = Some(ToolCommand::OpenGripper);
                self.set_phase(Phase::Release, "above the container");
            }
            Phase::Release if self.now - self.since_s >= self.config.open_gripper_wait_s => {
                self.released(obs);
            }
            Phase::Retreat if self.reached(&x_be, "the starting pose", near_m, near_rad) => {
                self.next_bunch(&x_be, "back at the starting pose");
            }
            _ => {}
        }
        if std::mem::take(&mut self.release_tool) && tool.is_none() {
            tool = Some(ToolCommand::OpenGripper);
        }
        Decision {
            mode: self.mode,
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
        match self.mode {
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

    /// Detect: ask the head camera; on its answer, head for the nearest bunch not yet
    /// done, or finish. With a head, a round of looks comes first ([`LookRound`]).
    fn detect(
        &mut self,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if let Some(view) = &obs.head {
            return self.look_around(obs, view, perception, workspace);
        }
        match (&obs.perception, self.waiting) {
            (Some(PerceptionAnswer::Head(found)), true) => {
                self.waiting = false;
                self.remember(found);
                self.choose(obs, workspace, None);
            }
            (_, false) => {
                *perception = Some(PerceptionRequest::Head);
                self.waiting = true;
            }
            _ => {}
        }
    }

    /// Detect with a head: each look of the round turns the head, waits for it to
    /// settle and queries the head camera; when the round is over, choose.
    fn look_around(
        &mut self,
        obs: &Observation,
        view: &HeadView,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        let config = &self.config.head;
        if self.looking.is_none() {
            let candidates: Vec<BunchId> = self
                .pending_nearest_first(&obs.x_be.translation.vector)
                .iter()
                .map(|d| d.bunch)
                .collect();
            // A later round: some bunch was harvested or given up before.
            let later = !self.done_bunches.is_empty();
            self.looking = Some(LookRound::start(&candidates, later, config));
        }
        let Some(round) = self.looking.as_mut() else {
            return;
        };
        if self.waiting {
            if let Some(PerceptionAnswer::Head(found)) = &obs.perception {
                self.waiting = false;
                let look = round.answered(found, &self.done_bunches, config);
                let count = round.looks();
                if let Some(look) = look {
                    let seen: Vec<BunchId> = found.iter().map(|d| d.bunch).collect();
                    let reason = match look {
                        Look::Here => "where the head pointed".to_string(),
                        Look::Bunch(_) => "turned to its last position".to_string(),
                        Look::Search(i) => {
                            let [az, el] = config.search.get(i).copied().unwrap_or_default();
                            format!("azimuth {az:.0}°, elevation {el:.0}° in B")
                        }
                    };
                    self.event(EventKind::HeadView { look, count, seen }, reason);
                }
                self.remember(found);
            }
            return;
        }
        match round.step(view, &self.known, self.now, config) {
            LookStep::Turning(point) => self.gaze = point,
            LookStep::Query(point) => {
                self.gaze = point;
                *perception = Some(PerceptionRequest::Head);
                self.waiting = true;
            }
            LookStep::Finished => {
                let looks = round.looks();
                self.looking = None;
                self.choose(obs, workspace, Some(looks));
            }
        }
    }

    /// The known bunches not yet done, nearest to `tcp` (B) first.
    fn pending_nearest_first(&self, tcp: &Vector3<f64>) -> Vec<Detection> {
        let mut pending: Vec<Detection> = self
            .known
            .iter()
            .filter(|d| !self.done_bunches.contains(&d.bunch))
            .copied()
            .collect();
        pending.sort_by(|a, b| {
            (a.position - tcp)
                .norm()
                .total_cmp(&(b.position - tcp).norm())
        });
        pending
    }

    /// Keeps the latest position of every bunch the head camera has detected.
    fn remember(&mut self, found: &[Detection]) {
        for d in found {
            match self.known.iter_mut().find(|k| k.bunch == d.bunch) {
                Some(k) => *k = *d,
                None => self.known.push(*d),
            }
        }
    }

    /// Heads for the nearest known bunch not yet done, or finishes (after `looks` head
    /// queries, when the head looked around).
    fn choose(&mut self, obs: &Observation, workspace: &dyn Workspace, looks: Option<u32>) {
        let next = self
            .pending_nearest_first(&obs.x_be.translation.vector)
            .first()
            .copied();
        match next {
            Some(d) => self.approach(obs, d, workspace),
            None => {
                let mut reason = if self.known.is_empty() {
                    "the head camera sees no bunch".to_string()
                } else {
                    "every bunch the head camera sees is done".to_string()
                };
                if let Some(looks) = looks {
                    reason += &format!(" (after {looks} head views)");
                }
                self.gaze = None;
                self.say("I see no more grapes to harvest.", &reason);
                self.set_phase(Phase::Done, &reason);
            }
        }
    }

    /// Takes bunch `d` as the target and moves the wrist camera to its view pose.
    fn approach(&mut self, obs: &Observation, d: Detection, workspace: &dyn Workspace) {
        self.target = Some(d);
        // The head keeps the bunch in view while the arm works on it.
        self.gaze = Some(d.position);
        self.queries = 0;
        self.counted_queries = 0;
        self.tool_misses = 0;
        self.missed_b.clear();
        let view_point = d.position + Vector3::new(0.0, 0.0, self.config.peduncle_above_cluster_m);
        if !self.check_reach(obs, view_point, true, workspace) {
            return;
        }
        let view = self.harvest_pose(view_point, self.config.view_distance_m);
        self.move_to(&obs.x_be, view);
        self.set_phase(
            Phase::ApproachView,
            &format!("head camera sees bunch {}", d.bunch),
        );
    }

    /// Teleoperate: each button press is a new wrist query; no press for
    /// `teleop_timeout_s` gives the bunch up.
    fn teleoperate(
        &mut self,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if obs.button && !self.waiting {
            if let Some(t) = self.target {
                *perception = Some(self.wrist_request(t.bunch));
                self.waiting = true;
                self.since_s = self.now;
            }
        } else if self.waiting {
            self.query_wrist(obs, perception, workspace);
        } else if self.now - self.since_s > self.config.teleop_timeout_s {
            self.say(
                "Nobody answered; I leave this bunch.",
                "teleoperation timed out",
            );
            self.give_up(
                &obs.x_be,
                "no button press within the teleoperation timeout",
            );
        }
    }

    /// Hand-guide: once the wrench has stayed below threshold for `release_s` after a
    /// contact, A resumes at "close gripper"; no contact for `guide_timeout_s` gives up,
    /// and so does a contact that has not moved the tool for `guide_stall_s`.
    fn hand_guide(&mut self, obs: &Observation) {
        let c = &self.config;
        let force_n = obs.wrench.fixed_rows::<3>(0).norm();
        let contact = force_n > c.contact_force_n
            || obs.wrench.fixed_rows::<3>(3).norm() > c.contact_torque_nm;
        let (release_s, guide_timeout_s) = (c.release_s, c.guide_timeout_s);
        if contact {
            self.last_contact_s = Some(self.now);
            if let Some(reason) = self.stalled(&obs.x_be, force_n) {
                self.say("I cannot be guided there; I leave this bunch.", &reason);
                self.give_up(&obs.x_be, &reason);
                return;
            }
        }
        match self.last_contact_s {
            Some(t) if self.now - t >= release_s => {
                self.last_contact_s = None;
                self.set_mode(
                    Mode::Autonomous,
                    &format!("no wrench above threshold for {release_s} s"),
                );
                self.set_phase(Phase::CloseGripper, "the operator let go at the cut point");
                self.segment = Some((Segment::new(obs.x_be, obs.x_be, 1.0, 1.0, 1e-3), self.now));
                self.waiting = false;
            }
            None if self.now - self.since_s > guide_timeout_s => {
                self.say(
                    "Nobody guided me; I leave this bunch.",
                    "hand-guiding timed out",
                );
                self.give_up(&obs.x_be, "no contact within the hand-guiding timeout");
            }
            _ => {}
        }
    }

    /// A contact this tick (with `force_n`): the reason, once the wrench has stayed
    /// above threshold for `guide_stall_s` while the TCP at `x_be` stayed within
    /// `guide_stall_m` and `guide_stall_rad` of where it was. Moving farther starts the
    /// count again from there; gaps in the contact shorter than `release_s` (longer ones
    /// end G) do not.
    fn stalled(&mut self, x_be: &Isometry3<f64>, force_n: f64) -> Option<String> {
        let c = &self.config;
        let now = self.now;
        let w = self
            .stall
            .get_or_insert_with(|| StallWindow::new(now, *x_be));
        let moved_m = (x_be.translation.vector - w.at.translation.vector).norm();
        let turned_rad = w.at.rotation.angle_to(&x_be.rotation);
        if moved_m > c.guide_stall_m || turned_rad > c.guide_stall_rad {
            *w = StallWindow::new(now, *x_be);
        } else {
            w.moved_m = w.moved_m.max(moved_m);
        }
        w.force_sum_n += force_n;
        w.ticks += 1;
        let held_s = now - w.since_s;
        (held_s >= c.guide_stall_s).then(|| {
            format!(
                "hand-guiding stalled: {:.0} N of contact for {held_s:.0} s, the tool moved {:.0} mm",
                w.force_sum_n / f64::from(w.ticks),
                w.moved_m * 1e3
            )
        })
    }

    /// Close gripper: command it (once); holding → scissors, nothing → ask for help.
    fn close_gripper(&mut self, obs: &Observation, tool: &mut Option<ToolCommand>) {
        let result = match obs.tool {
            Some(ToolFeedback::Gripper(ok)) => Some(ok),
            _ => None,
        };
        let miss = "the gripper closed on nothing";
        if self.tool_done(obs, ToolCommand::CloseGripper, result, miss, tool) {
            self.set_phase(Phase::CloseScissors, "the gripper holds the bunch");
        }
    }

    /// Close scissors: command them (once); cut → lift, nothing → ask for help.
    fn close_scissors(&mut self, obs: &Observation, tool: &mut Option<ToolCommand>) {
        let result = match obs.tool {
            Some(ToolFeedback::Scissors(ok)) => Some(ok),
            _ => None,
        };
        let miss = "the scissors cut nothing";
        if self.tool_done(obs, ToolCommand::CloseScissors, result, miss, tool) {
            let lift_m = self.config.lift_m;
            let lift = Isometry3::from_parts(
                Translation3::from(
                    obs.x_be.translation.vector
                        - Vector3::new(0.0, 0.0, lift_m)
                        - (obs.x_be.rotation * self.config.approach_axis_tcp) * lift_m,
                ),
                obs.x_be.rotation,
            );
            self.move_to(&obs.x_be, lift);
            self.set_phase(Phase::Lift, "the peduncle is cut");
        }
    }

    /// Sends `command` once and waits for its `result`: true once it succeeded; a
    /// failure opens the gripper and asks the operator for help (`miss_reason`).
    fn tool_done(
        &mut self,
        obs: &Observation,
        command: ToolCommand,
        result: Option<bool>,
        miss_reason: &str,
        tool: &mut Option<ToolCommand>,
    ) -> bool {
        match result {
            Some(true) => {
                self.waiting = false;
                true
            }
            Some(false) => {
                self.waiting = false;
                *tool = Some(ToolCommand::OpenGripper);
                if command == ToolCommand::CloseGripper {
                    // Nothing between the jaws: the camera took something else for the
                    // peduncle there. (Scissors that miss a held stem say nothing of it.)
                    self.missed_b.extend(self.cut_point);
                }
                self.miss(obs, miss_reason);
                false
            }
            None => {
                if !self.waiting {
                    *tool = Some(command);
                    self.waiting = true;
                }
                false
            }
        }
    }

    /// Released over the container: the bunch counts as harvested; back home.
    fn released(&mut self, obs: &Observation) {
        if let Some(t) = self.target.take() {
            self.done_bunches.push(t.bunch);
            self.event(EventKind::Harvested(t.bunch), "released over the container");
        }
        self.gaze = None;
        let home = self.home.unwrap_or(obs.x_be);
        self.move_to(&obs.x_be, home);
        self.set_phase(Phase::Retreat, "released over the container");
    }

    /// Asks the wrist camera (once) and acts on its answer.
    fn query_wrist(
        &mut self,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        let Some(target) = self.target else { return };
        match &obs.perception {
            Some(PerceptionAnswer::Wrist {
                bunch,
                cut_point,
                reason,
            }) if self.waiting && *bunch == target.bunch => {
                self.waiting = false;
                self.queries += 1;
                if self.config.count_autonomous_query || self.mode == Mode::Teleoperation {
                    self.counted_queries += 1;
                }
                let count = self.queries;
                let counted = self.counted_queries;
                self.event(
                    EventKind::Query {
                        bunch: *bunch,
                        count,
                        success: cut_point.is_some(),
                    },
                    reason.clone(),
                );
                match cut_point {
                    Some(cut) if !self.check_reach(obs, *cut, false, workspace) => {}
                    Some(cut) => {
                        self.cut_point = Some(*cut);
                        self.gaze = Some(*cut);
                        let pre = self.harvest_pose(*cut, self.config.pregrasp_distance_m);
                        self.move_to(&obs.x_be, pre);
                        self.set_mode(Mode::Autonomous, "the wrist camera found the cut point");
                        self.set_phase(Phase::PreGrasp, "the wrist camera found the cut point");
                    }
                    None if counted >= self.config.max_queries => {
                        self.say(
                            "I cannot find the cut point. Please guide my hand to it.",
                            reason,
                        );
                        self.set_mode(Mode::HandGuiding, &format!("{count} queries failed"));
                        self.set_phase(Phase::HandGuide, &format!("{count} queries failed"));
                        self.last_contact_s = None;
                    }
                    None => {
                        if self.mode != Mode::Teleoperation {
                            self.say("I cannot see the cut point. Please move my camera and press the button.", reason);
                            self.begin_teleoperation(obs);
                        }
                        self.set_mode(
                            Mode::Teleoperation,
                            &format!("wrist query {count} failed: {reason}"),
                        );
                        self.set_phase(Phase::Teleoperate, &format!("wrist query {count} failed"));
                    }
                }
            }
            _ if !self.waiting => {
                *perception = Some(self.wrist_request(target.bunch));
                self.waiting = true;
            }
            _ => {}
        }
    }

    fn wrist_request(&self, bunch: BunchId) -> PerceptionRequest {
        PerceptionRequest::Wrist(WristRequest {
            bunch,
            missed_b: self.missed_b.clone(),
            missed_radius_m: self.config.missed_radius_m,
        })
    }

    /// A teleoperation episode starts here: the tool stays where it is until the
    /// operator's hand moves from where it is now.
    fn begin_teleoperation(&mut self, obs: &Observation) {
        self.anchor = obs.x_be.translation.vector;
        self.offset_origin = obs.operator_offset.unwrap_or_else(Vector3::zeros);
    }

    /// A grasp or cut that missed: the estimate was wrong; ask the operator.
    fn miss(&mut self, obs: &Observation, reason: &str) {
        self.tool_misses += 1;
        if self.tool_misses >= self.config.max_tool_misses {
            let misses = self.tool_misses;
            self.say("I cannot harvest this bunch; I leave it.", reason);
            self.give_up(&obs.x_be, &format!("{reason}, {misses} times"));
            return;
        }
        self.say("I missed the peduncle. Please help me.", reason);
        self.begin_teleoperation(obs);
        self.cut_point = None;
        if self.counted_queries >= self.config.max_queries {
            self.set_mode(Mode::HandGuiding, reason);
            self.set_phase(Phase::HandGuide, reason);
        } else {
            self.set_mode(Mode::Teleoperation, reason);
            self.set_phase(Phase::Teleoperate, reason);
        }
    }
}
