//! The supervisor's states: one variant per phase, each with the data that only means
//! something there. Entering a state makes its data; leaving it drops it. The phase
//! (and with it the mode) is the variant.

use nalgebra::{Isometry3, Vector3};

use super::config::SupervisorConfig;
use super::Observation;
use crate::gaze::LookRound;
use crate::messages::{BunchId, Phase};
use crate::trajectory::Segment;

/// A state of the machine and its data.
#[derive(Debug, Clone)]
pub(super) enum State {
    /// Asking the head camera for bunches.
    Detect(Detecting),
    /// On the way to the view pose in front of the bunch.
    ApproachView(Motion),
    /// At the view pose, asking the wrist camera (holding the view pose).
    QueryWrist(Querying),
    /// On the way to the pre-grasp pose.
    PreGrasp(Motion),
    /// On the way onto the cut point.
    Grasp(Motion),
    /// Closing the gripper (holding the cut point).
    CloseGripper(ToolWait),
    /// Closing the scissors (holding the cut point).
    CloseScissors(ToolWait),
    /// Lifting the cut bunch clear.
    Lift(Motion),
    /// Carrying it above the container.
    Place(Motion),
    /// The gripper open over the container.
    Release(Releasing),
    /// Back to the starting pose.
    Retreat(Motion),
    /// The operator moves the tool (T).
    Teleoperate(Teleoperating),
    /// The operator guides the tool (G).
    HandGuide(Guiding),
    /// Nothing left to do (holding where Detect held).
    Done(Option<Motion>),
}

/// A trajectory the TCP follows in A, or whose end it holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Motion {
    pub(super) segment: Segment,
    /// When the segment started, s.
    pub(super) start_s: f64,
    /// Times the segment was re-planned from the measured pose.
    pub(super) replans: u32,
}

/// Detect: the head camera's round.
#[derive(Debug, Clone)]
pub(super) struct Detecting {
    /// What the arm holds (none at the very start: the measured pose).
    pub(super) motion: Option<Motion>,
    /// A head-camera request is out.
    pub(super) awaiting: bool,
    /// The head's looks of this round (none: not begun, or a robot without a head).
    pub(super) looking: Option<LookRound>,
}

impl Detecting {
    /// The first Detect: the arm holds wherever it is measured.
    pub(super) fn first() -> Self {
        Self::holding(None)
    }

    pub(super) fn holding(motion: Option<Motion>) -> Self {
        Self {
            motion,
            awaiting: false,
            looking: None,
        }
    }
}

/// QueryWrist: the view pose held, a wrist request perhaps out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Querying {
    pub(super) motion: Motion,
    /// The bunch a wrist request is out on.
    pub(super) awaiting: Option<BunchId>,
}

/// CloseGripper or CloseScissors: the pose held, the command perhaps sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ToolWait {
    pub(super) motion: Motion,
    /// The command was sent and its feedback is awaited.
    pub(super) sent: bool,
}

/// Release: the open gripper's wait over the container.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Releasing {
    pub(super) motion: Motion,
    /// When the gripper opened, s.
    pub(super) since_s: f64,
}

/// Teleoperate: the episode's origin and the operator's presses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Teleoperating {
    /// Entry time, or the last button press: the timeout counts from it, s.
    pub(super) since_s: f64,
    /// The TCP position and the operator offset when the episode (or its latest t0)
    /// began, B, m: each episode starts from its own origin, so the offset an earlier
    /// one left does not make the tool jump.
    pub(super) anchor_b: Vector3<f64>,
    pub(super) offset_origin_b: Vector3<f64>,
    /// The bunch a wrist request (the answer to a press) is out on.
    pub(super) awaiting: Option<BunchId>,
}

impl Teleoperating {
    /// An episode beginning now: the tool stays where it is until the operator's hand
    /// moves from where it is now.
    pub(super) fn begin(obs: &Observation, now_s: f64) -> Self {
        let mut t = Self {
            since_s: now_s,
            anchor_b: Vector3::zeros(),
            offset_origin_b: Vector3::zeros(),
            awaiting: None,
        };
        t.anchor(obs);
        t
    }

    /// The origin moves here (a new episode or a new t0 of the estimator).
    pub(super) fn anchor(&mut self, obs: &Observation) {
        self.anchor_b = obs.x_be.translation.vector;
        self.offset_origin_b = obs.operator_offset.unwrap_or_else(Vector3::zeros);
    }
}

/// HandGuide: the operator's contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Guiding {
    /// Entry time (the timeout), s.
    pub(super) since_s: f64,
    /// Last time a contact was felt, s (none: none yet).
    pub(super) last_contact_s: Option<f64>,
    /// The contact since the tool last moved (none before the first contact).
    pub(super) stall: Option<StallWindow>,
}

impl Guiding {
    /// Hand-guiding entered at `now_s`, before any contact: a contact felt in an earlier
    /// hand-guiding is not this one's (it would read as a release).
    pub(super) fn begin(now_s: f64) -> Self {
        Self {
            since_s: now_s,
            last_contact_s: None,
            stall: None,
        }
    }
}

/// A hand-guiding contact since the tool last moved: when it began, where the TCP was,
/// and the force felt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StallWindow {
    pub(super) since_s: f64,
    pub(super) at: Isometry3<f64>,
    pub(super) force_sum_n: f64,
    pub(super) ticks: u32,
    /// Farthest the TCP has been from `at`, m.
    pub(super) moved_m: f64,
}

impl StallWindow {
    pub(super) fn new(now: f64, at: Isometry3<f64>) -> Self {
        Self {
            since_s: now,
            at,
            force_sum_n: 0.0,
            ticks: 0,
            moved_m: 0.0,
        }
    }
}

impl State {
    /// The phase this state is.
    pub(super) fn phase(&self) -> Phase {
        match self {
            State::Detect(_) => Phase::Detect,
            State::ApproachView(_) => Phase::ApproachView,
            State::QueryWrist(_) => Phase::QueryWrist,
            State::PreGrasp(_) => Phase::PreGrasp,
            State::Grasp(_) => Phase::Grasp,
            State::CloseGripper(_) => Phase::CloseGripper,
            State::CloseScissors(_) => Phase::CloseScissors,
            State::Lift(_) => Phase::Lift,
            State::Place(_) => Phase::Place,
            State::Release(_) => Phase::Release,
            State::Retreat(_) => Phase::Retreat,
            State::Teleoperate(_) => Phase::Teleoperate,
            State::HandGuide(_) => Phase::HandGuide,
            State::Done(_) => Phase::Done,
        }
    }

    /// The trajectory the TCP follows or holds in A (none in T and G, and in Detect and
    /// Done before the first bunch: the measured pose is held).
    pub(super) fn motion(&self) -> Option<&Motion> {
        match self {
            State::Detect(d) => d.motion.as_ref(),
            State::Done(motion) => motion.as_ref(),
            State::ApproachView(m)
            | State::PreGrasp(m)
            | State::Grasp(m)
            | State::Lift(m)
            | State::Place(m)
            | State::Retreat(m) => Some(m),
            State::QueryWrist(Querying { motion, .. })
            | State::CloseGripper(ToolWait { motion, .. })
            | State::CloseScissors(ToolWait { motion, .. })
            | State::Release(Releasing { motion, .. }) => Some(motion),
            State::Teleoperate(_) | State::HandGuide(_) => None,
        }
    }

    /// What the state waits for at `now_s`, in words (none when it is done), with the
    /// TCP at `x_be` (B).
    pub(super) fn pending(
        &self,
        c: &SupervisorConfig,
        now_s: f64,
        x_be: Option<&Isometry3<f64>>,
    ) -> Option<String> {
        let left = |since_s: f64, timeout_s: f64| (timeout_s - (now_s - since_s)).max(0.0);
        Some(match self {
            State::Done(_) => return None,
            State::Detect(d) if d.awaiting => "a head-camera answer".into(),
            State::Detect(_) => "the next head-camera query".into(),
            State::QueryWrist(q) if q.awaiting.is_some() => "a wrist-camera answer".into(),
            State::QueryWrist(_) => "a wrist query to be sent".into(),
            State::Teleoperate(t) if t.awaiting.is_some() => {
                "the wrist-camera answer to the operator's press".into()
            }
            State::Teleoperate(t) => format!(
                "a button press (teleoperation timeout in {:.1} s)",
                left(t.since_s, c.teleop_timeout_s)
            ),
            State::HandGuide(g) => g.pending(c, now_s),
            State::CloseGripper(w) if w.sent => "the gripper's feedback".into(),
            State::CloseScissors(w) if w.sent => "the scissors' feedback".into(),
            State::CloseGripper(_) | State::CloseScissors(_) => "a tool command to be sent".into(),
            State::Release(r) => format!(
                "the open gripper's wait ({:.1} s left)",
                left(r.since_s, c.open_gripper_wait_s)
            ),
            State::ApproachView(motion)
            | State::PreGrasp(motion)
            | State::Grasp(motion)
            | State::Lift(motion)
            | State::Place(motion)
            | State::Retreat(motion) => motion.pending(x_be),
        })
    }
}

impl Guiding {
    /// What hand-guiding waits for, in words.
    fn pending(&self, c: &SupervisorConfig, now_s: f64) -> String {
        match (self.last_contact_s, &self.stall) {
            (None, _) => format!(
                "the operator's hand on the tool (hand-guiding timeout in {:.1} s)",
                (c.guide_timeout_s - (now_s - self.since_s)).max(0.0)
            ),
            (Some(_), Some(w)) => format!(
                "the operator to let go (in contact; the tool within {:.0} mm of where \
                 it was {:.1} s ago)",
                w.moved_m * 1e3,
                now_s - w.since_s
            ),
            (Some(_), None) => "the operator to let go".into(),
        }
    }
}

impl Motion {
    /// The TCP on its way, in words.
    fn pending(&self, x_be: Option<&Isometry3<f64>>) -> String {
        match x_be {
            Some(x_be) => format!(
                "the TCP to reach its waypoint, {:.3} m away",
                (self.segment.to.translation.vector - x_be.translation.vector).norm()
            ),
            None => "the TCP to reach its waypoint".to_string(),
        }
    }
}
