//! The messages across the on-board boundary, as plain data: what the robot's sensors
//! and the perception module report ([`Sensors`], [`PerceptionAnswer`],
//! [`ToolFeedback`]), what the on-board side sends each tick ([`OnBoardOutput`]: the
//! [`OnBoardCommand`] the robot acts on — joint velocities, [`ToolCommand`],
//! [`PerceptionRequest`] — and the [`OnBoardTelemetry`] that tells about it: [`Mode`],
//! [`Phase`], [`Event`]s, poses, wrench).
//!
//! A leaf: it imports nothing of the supervisor, the HQP or the estimator, so a
//! binding (Python, a live operator) can take these types alone. Units are SI; positions
//! are in the robot base B unless a field says otherwise.

use nalgebra::{DVector, Isometry3, UnitQuaternion, Vector3};

use crate::ahrs::ImuSample;
use crate::ft::Payload;
use crate::spatial::{Twist, Wrench};

/// Everything the robot's sensors report in one tick: the on-board side's only input.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    /// The robot's clock, s.
    pub time_s: f64,
    /// Encoder positions of the chain, rad or m.
    pub q: DVector<f64>,
    /// Encoder velocities of the chain, rad/s or m/s.
    pub qdot: DVector<f64>,
    /// Encoder positions of the head chain, rad (empty without one).
    pub head_q: DVector<f64>,
    /// The wrist F/T reading: the wrench the tool side exerts on the wrist, at S, in S
    /// (rows `[f; τ]`, N and N·m).
    pub ft_s: Wrench,
    /// The tool's own payload on the F/T sensor (its datasheet). What the gripper holds
    /// is identified on board from the reading.
    pub payload: Payload,
    /// The operator's upper-arm IMU (its own sensor frame).
    pub imu_upper: ImuSample,
    /// The operator's forearm IMU (its own sensor frame).
    pub imu_fore: ImuSample,
    /// The operator's hand IMU (orientation and swivel teleoperation).
    pub imu_hand: ImuSample,
    /// The IMU's button was pressed during this tick (the operator asks for a new
    /// wrist query in T).
    pub button: bool,
    /// The perception module's answer to the last request, when it arrived this tick.
    pub perception: Option<PerceptionAnswer>,
    /// Gripper or scissors feedback, when a tool command completed this tick.
    pub tool: Option<ToolFeedback>,
}

/// What the on-board side sends in one tick: the command the robot acts on and the
/// telemetry that tells what it decided and why.
#[derive(Debug, Clone, PartialEq)]
pub struct OnBoardOutput {
    /// What the robot acts on.
    pub command: OnBoardCommand,
    /// What the on-board side tells about this tick.
    pub telemetry: OnBoardTelemetry,
}

/// What the robot acts on this tick: the joints' velocities, the tool, the perception
/// module's request, the head's gaze.
#[derive(Debug, Clone, PartialEq)]
pub struct OnBoardCommand {
    /// Joint-velocity command of the chain, rad/s (revolute) or m/s (prismatic), in the
    /// chain's joint order, inside the joint box.
    pub qdot: DVector<f64>,
    /// Joint-velocity command of the head chain, rad/s, inside its joint box (empty
    /// without a head).
    pub head_qdot: DVector<f64>,
    /// A gripper or scissors command to execute now.
    pub tool: Option<ToolCommand>,
    /// A perception request, answered in a later tick's [`Sensors::perception`].
    pub perception: Option<PerceptionRequest>,
    /// The point the head camera should look at, m, in B (none: hold still; always none
    /// without a head chain).
    pub gaze_b: Option<Vector3<f64>>,
}

/// What the on-board side tells about one tick: its decision, what it estimated and
/// how the controller fared. Nothing here moves the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct OnBoardTelemetry {
    /// The harvest phase after this tick's decision (the control mode is the phase's:
    /// [`OnBoardTelemetry::mode`]).
    pub phase: Phase,
    /// The bunch being worked on, if any.
    pub target: Option<BunchId>,
    /// What happened this tick (transitions with their reasons, spoken messages), in
    /// order.
    pub events: Vec<Event>,
    /// The TCP pose the autonomous level-2 task tracks this tick, B (none in T and G).
    pub reference_b: Option<Isometry3<f64>>,
    /// The TCP position the operator's hand asks for, m, in B (T only).
    pub teleop_position_b: Option<Vector3<f64>>,
    /// The TCP orientation commanded from the operator's hand, B (T with
    /// `controller.teleop_pose` on).
    pub orientation_reference_b: Option<UnitQuaternion<f64>>,
    /// The robot arm's swivel commanded from the operator's arm, rad (T with the swivel
    /// on, when defined).
    pub swivel_reference_rad: Option<f64>,
    /// The robot arm's swivel now, rad (when the swivel is commanded and defined).
    pub robot_swivel_rad: Option<f64>,
    /// TCP pose E from the encoders, in B.
    pub x_be: Isometry3<f64>,
    /// Commanded TCP twist J q̇ at E, in B (rows `[v; ω]`, m/s and rad/s).
    pub tcp_twist: Twist,
    /// External wrench on the tool at E, in B, compensated for the tool's and the held
    /// bunch's weight (rows `[f; τ]`, N and N·m).
    pub wrench: Wrench,
    /// The operator's hand offset estimated from the IMUs (eq. 13), m, in B (none until
    /// the estimator is calibrated).
    pub operator_offset: Option<Vector3<f64>>,
    /// What the gripper holds, as identified from the F/T reading (mass, kg; centre of
    /// mass in the sensor frame S, m).
    pub held_payload: Option<Payload>,
    /// Angle between the head camera's optical axis and the gaze point, rad (none
    /// without a head or a gaze point).
    pub gaze_error_rad: Option<f64>,
    /// Whether every HQP level solved, the arm's and the head's.
    pub hqp_ok: bool,
}

impl OnBoardTelemetry {
    /// The control mode after this tick's decision: the one its phase runs in.
    pub fn mode(&self) -> Mode {
        self.phase.mode()
    }
}

/// The three control modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Autonomous (A).
    Autonomous,
    /// Teleoperation from the IMUs (T).
    Teleoperation,
    /// Hand-guiding (G).
    HandGuiding,
}

impl Mode {
    /// The paper's letter.
    pub fn letter(&self) -> char {
        match self {
            Mode::Autonomous => 'A',
            Mode::Teleoperation => 'T',
            Mode::HandGuiding => 'G',
        }
    }
}

/// Where in the harvest the supervisor is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// Waiting for the head camera.
    Detect,
    /// Moving the wrist camera in front of the bunch.
    ApproachView,
    /// Waiting for the wrist camera's estimate.
    QueryWrist,
    /// Moving to the pre-grasp pose.
    PreGrasp,
    /// Moving onto the cut point.
    Grasp,
    /// Closing the gripper.
    CloseGripper,
    /// Closing the scissors.
    CloseScissors,
    /// Lifting the cut bunch clear.
    Lift,
    /// Carrying it above the container.
    Place,
    /// Opening the gripper.
    Release,
    /// Back to the starting pose, clear of the head camera's view.
    Retreat,
    /// The operator moves the tool (T).
    Teleoperate,
    /// The operator guides the tool (G).
    HandGuide,
    /// Nothing left to do.
    Done,
}

impl Phase {
    /// The control mode this phase runs in: T while the operator moves the tool, G while
    /// they guide it, A in every other phase. The supervisor derives its mode from its
    /// phase, so a phase cannot run in the wrong mode.
    pub fn mode(&self) -> Mode {
        match self {
            Phase::Teleoperate => Mode::Teleoperation,
            Phase::HandGuide => Mode::HandGuiding,
            Phase::Detect
            | Phase::ApproachView
            | Phase::QueryWrist
            | Phase::PreGrasp
            | Phase::Grasp
            | Phase::CloseGripper
            | Phase::CloseScissors
            | Phase::Lift
            | Phase::Place
            | Phase::Release
            | Phase::Retreat
            | Phase::Done => Mode::Autonomous,
        }
    }
}

/// Which bunch: the perception module's identifier of a detected bunch (vinebench's
/// perception model numbers them in scene order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BunchId(pub usize);

impl std::fmt::Display for BunchId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A head-camera detection: which bunch (the perception module's id) and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Bunch id.
    pub bunch: BunchId,
    /// Rough position of the bunch (the head camera's estimate), m, in B.
    pub position: Vector3<f64>,
}

/// The answer to a perception request.
#[derive(Debug, Clone, PartialEq)]
pub enum PerceptionAnswer {
    /// Head camera: every bunch it detects.
    Head(Vec<Detection>),
    /// Wrist camera on a bunch: the cut point, or `None` (and why).
    Wrist {
        /// Bunch id.
        bunch: BunchId,
        /// Estimated cut point on the peduncle, m, in B.
        cut_point: Option<Vector3<f64>>,
        /// Why it failed, for the record.
        reason: String,
    },
}

/// What the gripper and scissors reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToolFeedback {
    /// The gripper closed; whether it holds a bunch.
    Gripper(bool),
    /// The scissors closed; whether they cut.
    Scissors(bool),
}

/// Gripper and scissors commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToolCommand {
    /// Close the gripper.
    CloseGripper,
    /// Close the scissors.
    CloseScissors,
    /// Open the gripper.
    OpenGripper,
}

/// Perception requests.
#[derive(Debug, Clone, PartialEq)]
pub enum PerceptionRequest {
    /// Head camera detection.
    Head,
    /// Wrist camera estimate of a bunch's cut point.
    Wrist(WristRequest),
}

/// A wrist query: which bunch, and where its peduncle is known not to be.
#[derive(Debug, Clone, PartialEq)]
pub struct WristRequest {
    /// The bunch asked about.
    pub bunch: BunchId,
    /// Cut points where the gripper closed on nothing on this bunch, m, in B: what the
    /// camera took for the peduncle there was something else.
    pub missed_b: Vec<Vector3<f64>>,
    /// A stem-like group whose cut point lies this close to a missed one is not taken
    /// for the peduncle, m.
    pub missed_radius_m: f64,
}

/// Something that happened, with its reason.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// The mode changed.
    Mode {
        /// From.
        from: Mode,
        /// To.
        to: Mode,
    },
    /// The phase changed.
    Phase {
        /// From.
        from: Phase,
        /// To.
        to: Phase,
    },
    /// A spoken message (text-to-speech).
    Say(String),
    /// A wrist query was answered.
    Query {
        /// Bunch id.
        bunch: BunchId,
        /// Wrist queries on this bunch so far (this one included).
        count: u32,
        /// Whether it gave a cut point.
        success: bool,
    },
    /// A bunch was placed in the container.
    Harvested(BunchId),
    /// A bunch was given up, and why (with the numbers; the event's reason is its
    /// text).
    GaveUp(BunchId, GiveUp),
    /// The head camera answered a look of the head.
    HeadView {
        /// Where the head looked.
        look: Look,
        /// Head queries this round so far (this one included).
        count: u32,
        /// The bunches it detected.
        seen: Vec<BunchId>,
    },
}

/// An event at a time, with the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// The robot's clock when it happened, s.
    pub time_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// Why.
    pub reason: String,
}

/// The three poses of a harvest, each checked against the arm's workspace before the arm
/// heads for a bunch: the view pose in front of it, the pre-grasp pose and the cut
/// point, all in the harvest orientation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HarvestPose {
    /// `view_distance_m` before the bunch, where the wrist camera looks at it.
    View,
    /// `pregrasp_distance_m` before the cut point.
    PreGrasp,
    /// The cut point itself.
    Cut,
}

impl HarvestPose {
    /// The three, in the order the arm meets them.
    pub const ALL: [HarvestPose; 3] = [HarvestPose::View, HarvestPose::PreGrasp, HarvestPose::Cut];

    /// How the reasons name it ("the view pose").
    pub fn name(self) -> &'static str {
        match self {
            HarvestPose::View => "the view pose",
            HarvestPose::PreGrasp => "the pre-grasp pose",
            HarvestPose::Cut => "the cut point",
        }
    }
}

/// Which of a joint's two position limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimitSide {
    /// `position_min`.
    Lower,
    /// `position_max`.
    Upper,
}

impl LimitSide {
    /// "lower" or "upper".
    pub fn name(self) -> &'static str {
        match self {
            LimitSide::Lower => "lower",
            LimitSide::Upper => "upper",
        }
    }
}

/// A chain joint at one of its position limits.
#[derive(Debug, Clone, PartialEq)]
pub struct JointAtLimit {
    /// The joint's URDF name.
    pub joint: String,
    /// Which limit.
    pub side: LimitSide,
    /// Its position there, rad or m.
    pub position: f64,
}

/// How close the arm's inverse kinematics came to a pose it could not reach: the
/// best residual over its starts, and the chain joints at a position limit there (what
/// stopped it, when any did).
#[derive(Debug, Clone, PartialEq)]
pub struct ReachShortfall {
    /// Distance of the TCP from the pose's position, m (infinite when the inverse
    /// kinematics could not run at all).
    pub position_error_m: f64,
    /// Angle between the TCP's orientation and the pose's, rad.
    pub angle_error_rad: f64,
    /// The joints at a limit in that best configuration, in chain order.
    pub at_limits: Vec<JointAtLimit>,
}

impl std::fmt::Display for ReachShortfall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.position_error_m.is_finite() {
            return write!(f, "its inverse kinematics could not run");
        }
        write!(
            f,
            "its inverse kinematics came within {:.3} m and {:.1} deg of it",
            self.position_error_m,
            self.angle_error_rad.to_degrees()
        )?;
        if self.at_limits.is_empty() {
            return write!(f, ", no joint at a limit");
        }
        let joints: Vec<String> = self
            .at_limits
            .iter()
            .map(|j| {
                format!(
                    "{} at its {} limit ({:.3})",
                    j.joint,
                    j.side.name(),
                    j.position
                )
            })
            .collect();
        write!(f, ", with {}", joints.join(", "))
    }
}

/// A harvest pose out of the arm's reach: which, where, and how close the arm came.
#[derive(Debug, Clone, PartialEq)]
pub struct Unreachable {
    /// Which of the three poses.
    pub pose: HarvestPose,
    /// Where the TCP would have to be, m, in B.
    pub position_b: Vector3<f64>,
    /// The best the inverse kinematics did.
    pub shortfall: ReachShortfall,
}

/// Why a bunch was given up, with the numbers a user acts on. The text (its
/// `Display`) is the reason of the [`EventKind::GaveUp`] event; [`GiveUp::summary`] is
/// the shorter one the transitions it causes give.
#[derive(Debug, Clone, PartialEq)]
pub enum GiveUp {
    /// A harvest pose the arm cannot reach.
    OutOfReach(Unreachable),
    /// No button press in teleoperation for `timeout_s`.
    TeleopTimeout {
        /// `teleop_timeout_s`, s.
        timeout_s: f64,
    },
    /// No contact in hand-guiding for `timeout_s`.
    GuideTimeout {
        /// `guide_timeout_s`, s.
        timeout_s: f64,
    },
    /// A hand-guiding contact that did not move the tool.
    GuideStalled {
        /// Mean contact force over the stall, N.
        force_n: f64,
        /// How long the contact lasted without the tool moving, s.
        held_s: f64,
        /// How far the tool moved meanwhile, m.
        moved_m: f64,
    },
    /// Grasps or cuts that missed, `misses` times.
    ToolMisses {
        /// What the last miss was.
        miss: String,
        /// How many times.
        misses: u32,
    },
}

impl GiveUp {
    /// The reason without the numbers the event adds (what the mode and phase changes
    /// it causes say).
    pub fn summary(&self) -> String {
        match self {
            GiveUp::OutOfReach(u) => {
                format!("out of reach: the arm cannot reach {}", u.pose.name())
            }
            GiveUp::TeleopTimeout { .. } => {
                "no button press within the teleoperation timeout".into()
            }
            GiveUp::GuideTimeout { .. } => "no contact within the hand-guiding timeout".into(),
            GiveUp::GuideStalled { .. } | GiveUp::ToolMisses { .. } => self.to_string(),
        }
    }
}

impl std::fmt::Display for GiveUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GiveUp::OutOfReach(u) => {
                let p = u.position_b;
                write!(
                    f,
                    "{} at ({:.3}, {:.3}, {:.3}) m in the base frame; {}",
                    self.summary(),
                    p.x,
                    p.y,
                    p.z,
                    u.shortfall
                )
            }
            GiveUp::TeleopTimeout { timeout_s } | GiveUp::GuideTimeout { timeout_s } => {
                write!(f, "{} ({timeout_s} s)", self.summary())
            }
            GiveUp::GuideStalled {
                force_n,
                held_s,
                moved_m,
            } => write!(
                f,
                "hand-guiding stalled: {force_n:.0} N of contact for {held_s:.0} s, the tool moved {:.0} mm",
                moved_m * 1e3
            ),
            GiveUp::ToolMisses { miss, misses } => write!(f, "{miss}, {misses} times"),
        }
    }
}

/// One look of the head in a detection round (a robot with a head chain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Look {
    /// Wherever the head points now.
    Here,
    /// At a detected bunch.
    Bunch(BunchId),
    /// Along search direction `i`: the index into `supervisor.head.search`
    /// (`[azimuth_deg, elevation_deg]` in B).
    Search(usize),
}

impl std::fmt::Display for Look {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Look::Here => write!(f, "where it points"),
            Look::Bunch(b) => write!(f, "at bunch {b}"),
            Look::Search(i) => write!(f, "search direction {i}"),
        }
    }
}
