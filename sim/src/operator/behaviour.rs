//! What the synthetic operator decides, and the `[operator]` section that configures it.
//!
//! Three policies:
//! * `goal` (the default): a person with a goal ([`super::goal`]) — in teleoperation they
//!   look for a viewpoint that shows the peduncle and move the camera there with human
//!   imperfection; in hand-guiding they pull the tool to the cut point of the bunch the
//!   robot asked about, hold it, and let go (a tool that does not follow: another way,
//!   then they let go, [`super::hand::GuideEffort`]).
//! * `script`: the paper's experiments replayed exactly — whenever the robot asks for
//!   teleoperation and the previous move is over, the next move of `teleop` is done; in
//!   hand-guiding the same pull as `goal`.
//! * `absent`: nobody answers (the robot's timeouts decide).
//!
//! The person's body — arm, IMUs, hand — is [`super::Operator`] and
//! [`super::hand::Hand`]; this module only chooses what they do.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::messages::{BunchId, Mode};
use vinebench_controller::params::{Checker, ParamError};

use super::arm::HumanArm;
use super::body::BodyMismatch;
use super::goal::{GoalDirected, Look, TeleopSkill};
use super::hand::{GuideEffort, Hand, HandParams};
use super::Operator;
use crate::rng::{Rng, Stream};
use crate::world::VineyardWorld;

/// One move of the operator in teleoperation: after `wait_s`, move the hand by `move_m`
/// (earth frame: x east, y north = toward the robot's front, z up) over `over_s`, then
/// press the button if `press`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct TeleopMove {
    /// Pause before moving, s.
    #[serde(default)]
    pub wait_s: f64,
    /// Hand displacement (earth frame: x east, y north, z up), m.
    pub move_m: [f64; 3],
    /// Duration of the move, s.
    pub over_s: f64,
    /// Turn of the hand over the same time (earth frame rotation vector), rad (default
    /// none; orientation teleoperation, `[controller.teleop_pose]`).
    #[serde(default)]
    pub turn_rad: [f64; 3],
    /// Swivel of the elbow over the same time, rad (default 0).
    #[serde(default)]
    pub swivel_rad: f64,
    /// Press the button at the end (default true).
    #[serde(default = "yes")]
    pub press: bool,
}

fn yes() -> bool {
    true
}

/// Which policy the operator follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// A person with a goal: looks for a viewpoint that shows the peduncle (default).
    #[default]
    Goal,
    /// Replays the `teleop` moves (the paper's experiments).
    Script,
    /// Nobody answers.
    Absent,
}

/// The synthetic operator (the scenario file's `[operator]`): the person's arm, body
/// and hand, and what they do when the robot asks for help.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// The policy: "goal" (default), "script" or "absent".
    pub policy: PolicyKind,
    /// The person's real arm (the estimator has its own model in `[estimator.arm]`;
    /// default 2 cm longer segments than it: 0.30 and 0.25 m).
    pub arm: HumanArm,
    /// How the person's body departs from the estimator's model.
    pub body: BodyMismatch,
    /// How the person teleoperates (policy "goal"; its tremor applies to every policy).
    pub skill: TeleopSkill,
    /// How the hand pulls the tool in hand-guiding.
    pub hand: HandParams,
    /// Moves done one after the other while the robot asks for teleoperation (policy
    /// "script").
    pub teleop: Vec<TeleopMove>,
    /// In hand-guiding: take the tool to the cut point, upright, hold it there this
    /// long, let go, s (default 1).
    pub guide_hold_s: f64,
    /// Distance from the cut point at which the operator considers the tool there, m
    /// (default 0.004).
    pub guide_reach_tolerance_m: f64,
    /// Tilt of the tool's up axis from the vertical at which the operator considers the
    /// blades across the stem, rad (default 0.05, 3°).
    pub guide_tilt_tolerance_rad: f64,
    /// Script: time from the end of a move to the button press, s (default 0.1).
    pub press_delay_s: f64,
    /// Script: time the operator leaves the robot to answer a press before the next
    /// move, s (default 0.5).
    pub answer_wait_s: f64,
    /// The person's heading toward the robot, rad: earth north is the robot's +x when
    /// it is π/2 (default π/2 plus `body.heading_error_deg`).
    pub heading_rad: f64,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        Self {
            policy: PolicyKind::Goal,
            arm: HumanArm {
                upper_arm_m: 0.30,
                forearm_m: 0.25,
                ..HumanArm::default()
            },
            body: BodyMismatch::default(),
            skill: TeleopSkill::default(),
            hand: HandParams::default(),
            teleop: Vec::new(),
            guide_hold_s: 1.0,
            guide_reach_tolerance_m: 0.004,
            guide_tilt_tolerance_rad: 0.05,
            press_delay_s: 0.1,
            answer_wait_s: 0.5,
            heading_rad: std::f64::consts::FRAC_PI_2,
        }
    }
}

impl OperatorConfig {
    /// Range checks; the error names the key (`teleop[1].over_s`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("arm.upper_arm_m", self.arm.upper_arm_m);
        c.positive("arm.forearm_m", self.arm.forearm_m);
        c.non_negative("arm.hand_imu_m", self.arm.hand_imu_m);
        c.nested("body", self.body.validate());
        c.nested("skill", self.skill.validate());
        c.nested("hand", self.hand.validate());
        for (i, m) in self.teleop.iter().enumerate() {
            c.non_negative(&format!("teleop[{i}].wait_s"), m.wait_s);
            c.finite(&format!("teleop[{i}].move_m"), &m.move_m);
            c.finite(&format!("teleop[{i}].turn_rad"), &m.turn_rad);
            c.finite(&format!("teleop[{i}].swivel_rad"), &[m.swivel_rad]);
            c.positive(&format!("teleop[{i}].over_s"), m.over_s);
        }
        if self.policy == PolicyKind::Script && self.teleop.is_empty() {
            c.fail("teleop", "policy \"script\" needs at least one move");
        }
        if self.policy != PolicyKind::Script && !self.teleop.is_empty() {
            c.fail("teleop", "moves are only replayed with policy = \"script\"");
        }
        c.non_negative("guide_hold_s", self.guide_hold_s);
        c.positive("guide_reach_tolerance_m", self.guide_reach_tolerance_m);
        c.positive("guide_tilt_tolerance_rad", self.guide_tilt_tolerance_rad);
        c.non_negative("press_delay_s", self.press_delay_s);
        c.non_negative("answer_wait_s", self.answer_wait_s);
        c.finite("heading_rad", &[self.heading_rad]);
        c.finish()
    }

    /// The person's true heading toward the robot, rad.
    pub fn true_heading_rad(&self) -> f64 {
        self.heading_rad + self.body.heading_error_deg.to_radians()
    }
}

/// What the robot announces this tick (by voice and lights) and hears back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Announcement {
    /// The robot's mode.
    pub mode: Mode,
    /// The bunch it works on (it names it when it asks for help).
    pub target: Option<BunchId>,
    /// A perception request left the robot this tick (the person hears an answer).
    pub answered: bool,
}

/// The operator's policy and where it is.
#[derive(Debug, Clone)]
pub struct Behaviour {
    config: OperatorConfig,
    goal: GoalDirected,
    /// Script: the next move, and when the operator is free again.
    next_move: usize,
    busy_until_s: f64,
    guide_reached_s: Option<f64>,
    /// Hand-guiding: whether the tool follows, and what the person does if not.
    /// and where they aim (W).
    effort: Option<(GuideEffort, Vector3<f64>)>,
    last_mode: Mode,
}

impl Behaviour {
    /// The policy at the start of a run, with its own random stream.
    pub fn new(config: OperatorConfig, seed: u64) -> Self {
        let rng = Rng::new(seed, Stream::OperatorPolicy);
        Self {
            goal: GoalDirected::new(config.skill, config.true_heading_rad(), rng),
            config,
            next_move: 0,
            busy_until_s: 0.0,
            guide_reached_s: None,
            effort: None,
            last_mode: Mode::Autonomous,
        }
    }

    /// Whether the policy looks at the scene in teleoperation (only the goal-directed
    /// person does: the plant builds their view only then).
    pub fn looks(&self) -> bool {
        self.config.policy == PolicyKind::Goal
    }

    /// Reacts at time `t` to what the robot announces: moves the hand and presses in
    /// teleoperation, puts the hand on the tool or takes it off in hand-guiding.
    pub fn react(
        &mut self,
        said: &Announcement,
        t: f64,
        person: &mut Operator,
        world: &mut VineyardWorld,
        look: Option<Look>,
    ) {
        if said.mode != self.last_mode {
            if said.mode == Mode::HandGuiding {
                self.guide_reached_s = None;
                self.effort = None;
            }
            if self.last_mode == Mode::Teleoperation && self.config.policy == PolicyKind::Goal {
                self.goal.end_episode();
                self.rest_arm(t, person);
            }
            self.last_mode = said.mode;
        }
        match self.config.policy {
            PolicyKind::Absent => return,
            PolicyKind::Script => self.scripted_teleop(said.mode, t, person),
            PolicyKind::Goal if said.mode == Mode::Teleoperation => {
                if let Some(look) = look {
                    let act = self
                        .goal
                        .teleoperate(t, &world.truth(), &look, said.answered);
                    if let Some(m) = act.hand {
                        person.push_move(m.start_s, m.duration_s, &m.delta_earth);
                        if m.turn_earth.angle() > 0.0 {
                            person.push_turn(m.start_s, m.duration_s, &m.turn_earth, 0.0);
                        }
                    }
                    if let Some(p) = act.press_s {
                        person.press_at(p);
                    }
                }
            }
            PolicyKind::Goal => {}
        }
        self.guide(said, t, world);
    }

    /// After an episode the person lets the arm hang again (the reference pose the next
    /// episode starts from), after a reaction time and at their own pace.
    fn rest_arm(&mut self, t: f64, person: &mut Operator) {
        let skill = &self.config.skill;
        let start = t + skill.reaction_s;
        let back = -person.hand_offset(start);
        let duration = (back.norm() / skill.hand_speed_m_s).max(skill.min_move_s);
        person.push_move(start, duration, &back);
        let (turn, swivel) = person.turn_and_swivel(start);
        if turn.angle() > 0.0 || swivel != 0.0 {
            person.push_turn(start, duration, &turn.inverse(), -swivel);
        }
    }

    fn scripted_teleop(&mut self, mode: Mode, t: f64, person: &mut Operator) {
        if mode != Mode::Teleoperation || t < self.busy_until_s {
            return;
        }
        let Some(m) = self.config.teleop.get(self.next_move).cloned() else {
            return;
        };
        self.next_move += 1;
        let start = t + m.wait_s.max(0.0);
        let over = m.over_s.max(0.01);
        person.push_move(start, over, &Vector3::from(m.move_m));
        if m.turn_rad != [0.0; 3] || m.swivel_rad != 0.0 {
            let turn = UnitQuaternion::from_scaled_axis(Vector3::from(m.turn_rad));
            person.push_turn(start, over, &turn, m.swivel_rad);
        }
        let mut at = start + over;
        if m.press {
            at += self.config.press_delay_s;
            person.press_at(at);
        }
        self.busy_until_s = at + self.config.answer_wait_s;
    }

    /// Hand-guiding: pull the tool to the cut point of the bunch the robot asked about
    /// (or, if it named none, the first still on its cane) and turn it upright, hold,
    /// let go; a tool that does not follow is pulled another way, then let go.
    fn guide(&mut self, said: &Announcement, t: f64, world: &mut VineyardWorld) {
        if said.mode != Mode::HandGuiding {
            world.set_hand(None);
            return;
        }
        let truth = world.truth();
        let target = said
            .target
            .and_then(|b| truth.bunch(b.0))
            .filter(|b| b.attached())
            .or_else(|| truth.bunches().find(|b| b.attached()))
            .map(|b| b.cut_point_w());
        let (Some(target), Some(tcp)) = (target, truth.tcp_pose()) else {
            return;
        };
        let near = (tcp.translation.vector - target).norm() < self.config.guide_reach_tolerance_m;
        let upright = world.hand().is_some_and(|hand| {
            !hand.turns() || hand.tilt_rad(&tcp.rotation) < self.config.guide_tilt_tolerance_rad
        });
        match self.guide_reached_s {
            Some(since) if t - since >= self.config.guide_hold_s => world.set_hand(None),
            None if near && upright => self.guide_reached_s = Some(t),
            None => self.pull(t, &tcp, target, world),
            _ => {}
        }
    }

    /// Puts the hand on the tool (once an episode) and pulls it where the person's
    /// persistence says; takes it off when they give up.
    fn pull(
        &mut self,
        t: f64,
        tcp: &nalgebra::Isometry3<f64>,
        target: Vector3<f64>,
        world: &mut VineyardWorld,
    ) {
        let params = &self.config.hand;
        // The person aims at where the cut point was when they took hold.
        let (effort, goal_w) = self
            .effort
            .get_or_insert_with(|| (GuideEffort::new(t, tcp, params), target));
        match effort.update(t, tcp, goal_w) {
            None => world.set_hand(None),
            Some(toward) => match world.hand_mut() {
                Some(hand) => hand.target_w = toward,
                None => {
                    let hand = Hand::new(toward, params, world.tool_up_axis());
                    world.set_hand(Some(hand))
                }
            },
        }
    }
}
