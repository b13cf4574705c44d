//! What the synthetic operator decides: a scripted, event-reactive policy.
//!
//! In teleoperation (the robot announces mode T) the operator does the next move of
//! the script whenever the previous one is over, as long as the robot still asks; the
//! rest of the list waits for the next request. In hand-guiding (mode G) the operator
//! pulls the tool to the true cut point of the first bunch still on its cane, holds it
//! there, and lets go. The person's body — arm, IMUs, hand — is [`super::Operator`] and
//! [`super::hand::Hand`]; this module only chooses what they do.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};
use vinebench_controller::supervisor::Mode;

use super::arm::HumanArm;
use super::hand::{Hand, HandParams};
use super::{HandKeyframe, Operator};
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
    /// Press the button at the end (default true).
    #[serde(default = "yes")]
    pub press: bool,
}

fn yes() -> bool {
    true
}

/// The synthetic operator (the scenario file's `[operator]`): the person's arm and
/// hand, and what they do when the robot asks for help.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// The person's arm.
    pub arm: HumanArm,
    /// How the hand pulls the tool in hand-guiding.
    pub hand: HandParams,
    /// Moves done one after the other while the robot asks for teleoperation.
    pub teleop: Vec<TeleopMove>,
    /// In hand-guiding: take the tool to the true cut point, hold it there this long,
    /// let go, s (unset: the operator never comes).
    pub guide_hold_s: Option<f64>,
    /// Distance from the cut point at which the operator considers the tool there, m
    /// (default 0.004).
    pub guide_reach_tolerance_m: f64,
    /// Time from the end of a move to the button press, s (default 0.1).
    pub press_delay_s: f64,
    /// Time the operator leaves the robot to answer a press before the next move, s
    /// (default 0.5).
    pub answer_wait_s: f64,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        Self {
            arm: HumanArm::default(),
            hand: HandParams::default(),
            teleop: Vec::new(),
            guide_hold_s: None,
            guide_reach_tolerance_m: 0.004,
            press_delay_s: 0.1,
            answer_wait_s: 0.5,
        }
    }
}

impl OperatorConfig {
    /// Range checks; the error names the key (`teleop[1].over_s`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("arm.upper_arm_m", self.arm.upper_arm_m);
        c.positive("arm.forearm_m", self.arm.forearm_m);
        c.nested("hand", self.hand.validate());
        for (i, m) in self.teleop.iter().enumerate() {
            c.non_negative(&format!("teleop[{i}].wait_s"), m.wait_s);
            c.finite(&format!("teleop[{i}].move_m"), &m.move_m);
            c.positive(&format!("teleop[{i}].over_s"), m.over_s);
        }
        if let Some(hold) = self.guide_hold_s {
            c.non_negative("guide_hold_s", hold);
        }
        c.positive("guide_reach_tolerance_m", self.guide_reach_tolerance_m);
        c.non_negative("press_delay_s", self.press_delay_s);
        c.non_negative("answer_wait_s", self.answer_wait_s);
        c.finish()
    }
}

/// The first keyframe of a move sits this long after the move's start, so that
/// keyframe times strictly increase (s).
const KEYFRAME_GAP_S: f64 = 1e-3;

/// The scripted policy and where it is in its script.
#[derive(Debug, Clone)]
pub struct ScriptedOperator {
    config: OperatorConfig,
    next_move: usize,
    busy_until_s: f64,
    guide_reached_s: Option<f64>,
    last_mode: Mode,
}

impl ScriptedOperator {
    /// The policy at the start of a run.
    pub fn new(config: OperatorConfig) -> Self {
        Self {
            config,
            next_move: 0,
            busy_until_s: 0.0,
            guide_reached_s: None,
            last_mode: Mode::Autonomous,
        }
    }

    /// Reacts at time `t` to the mode the robot announces: plans teleoperation moves on
    /// the person's hand script, and puts the hand on the tool or takes it off.
    pub fn react(&mut self, mode: Mode, t: f64, person: &mut Operator, world: &mut VineyardWorld) {
        if mode != self.last_mode {
            if mode == Mode::HandGuiding {
                self.guide_reached_s = None;
            }
            self.last_mode = mode;
        }
        self.teleoperate(mode, t, person);
        self.guide(mode, t, world);
    }

    fn teleoperate(&mut self, mode: Mode, t: f64, person: &mut Operator) {
        if mode != Mode::Teleoperation || t < self.busy_until_s {
            return;
        }
        let Some(m) = self.config.teleop.get(self.next_move).cloned() else {
            return;
        };
        self.next_move += 1;
        let mut at = t + m.wait_s.max(0.0);
        let offset = person.hand_offset(t);
        let script = person.script_mut();
        script.keyframes.push(HandKeyframe {
            t_s: at + KEYFRAME_GAP_S,
            offset_m: offset.into(),
        });
        at += m.over_s.max(0.01);
        script.keyframes.push(HandKeyframe {
            t_s: at,
            offset_m: (offset + Vector3::from(m.move_m)).into(),
        });
        if m.press {
            at += self.config.press_delay_s;
            script.button_presses_s.push(at);
        }
        self.busy_until_s = at + self.config.answer_wait_s;
    }

    fn guide(&mut self, mode: Mode, t: f64, world: &mut VineyardWorld) {
        let Some(hold_s) = self.config.guide_hold_s else {
            return;
        };
        if mode != Mode::HandGuiding {
            world.set_hand(None);
            return;
        }
        let truth = world.truth();
        let target = truth
            .bunches()
            .find(|b| b.attached())
            .map(|b| b.cut_point_w());
        let (Some(target), Some(tcp)) = (target, truth.tcp_pose()) else {
            return;
        };
        let there = (tcp.translation.vector - target).norm() < self.config.guide_reach_tolerance_m;
        match self.guide_reached_s {
            Some(since) if t - since >= hold_s => world.set_hand(None),
            None if there => self.guide_reached_s = Some(t),
            None if world.hand().is_none() => {
                world.set_hand(Some(Hand::new(target, &self.config.hand)))
            }
            _ => {}
        }
    }
}
