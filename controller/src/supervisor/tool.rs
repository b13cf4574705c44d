//! CloseGripper, CloseScissors and Release: tool commands, their feedback, a grasp or a
//! cut that missed, and the bunch released over the container.

use nalgebra::{Isometry3, Translation3, Vector3};

use super::machine::Machine;
use super::state::{Guiding, Releasing, State, Teleoperating, ToolWait};
use super::{GiveUp, Observation};
use crate::messages::{EventKind, ToolCommand, ToolFeedback};

impl Machine {
    /// Close gripper: command it (once); holding → scissors, nothing → ask for help.
    pub(super) fn close_gripper(
        &mut self,
        w: &mut ToolWait,
        obs: &Observation,
        tool: &mut Option<ToolCommand>,
    ) {
        let result = match obs.tool {
            Some(ToolFeedback::Gripper(ok)) => Some(ok),
            _ => None,
        };
        let miss = "the gripper closed on nothing";
        if self.tool_done(w, obs, ToolCommand::CloseGripper, result, miss, tool) {
            let scissors = ToolWait {
                motion: w.motion,
                sent: false,
            };
            self.set_phase(
                State::CloseScissors(scissors),
                "the gripper holds the bunch",
            );
        }
    }

    /// Close scissors: command them (once); cut → lift, nothing → ask for help.
    pub(super) fn close_scissors(
        &mut self,
        w: &mut ToolWait,
        obs: &Observation,
        tool: &mut Option<ToolCommand>,
    ) {
        let result = match obs.tool {
            Some(ToolFeedback::Scissors(ok)) => Some(ok),
            _ => None,
        };
        let miss = "the scissors cut nothing";
        if self.tool_done(w, obs, ToolCommand::CloseScissors, result, miss, tool) {
            let lift_m = self.config.lift_m;
            let lift = Isometry3::from_parts(
                Translation3::from(
                    obs.x_be.translation.vector
                        - Vector3::new(0.0, 0.0, lift_m)
                        - (obs.x_be.rotation * self.config.approach_axis_tcp) * lift_m,
                ),
                obs.x_be.rotation,
            );
            let motion = self.move_to(&obs.x_be, lift);
            self.set_phase(State::Lift(motion), "the peduncle is cut");
        }
    }

    /// Sends `command` once and waits for its `result`: true once it succeeded; a
    /// failure opens the gripper and asks the operator for help (`miss_reason`).
    fn tool_done(
        &mut self,
        w: &mut ToolWait,
        obs: &Observation,
        command: ToolCommand,
        result: Option<bool>,
        miss_reason: &str,
        tool: &mut Option<ToolCommand>,
    ) -> bool {
        match result {
            Some(true) => true,
            Some(false) => {
                *tool = Some(ToolCommand::OpenGripper);
                if let (ToolCommand::CloseGripper, Some(target)) = (command, self.target.as_mut()) {
                    // Nothing between the jaws: the camera took something else for the
                    // peduncle there. (Scissors that miss a held stem say nothing of it.)
                    target.missed_b.extend(target.cut_point);
                }
                self.miss(obs, miss_reason);
                false
            }
            None => {
                // Sent once: the answer to this command is what is pending.
                if !w.sent {
                    *tool = Some(command);
                    w.sent = true;
                }
                false
            }
        }
    }

    /// A grasp or cut that missed: the estimate was wrong; ask the operator.
    fn miss(&mut self, obs: &Observation, reason: &str) {
        let (misses, counted_queries) = match self.target.as_mut() {
            Some(target) => {
                target.tool_misses += 1;
                (target.tool_misses, target.counted_queries)
            }
            None => (0, 0),
        };
        if misses >= self.config.max_tool_misses {
            self.say("I cannot harvest this bunch; I leave it.", reason);
            let why = GiveUp::ToolMisses {
                miss: reason.to_string(),
                misses,
            };
            self.give_up(&obs.x_be, why);
            return;
        }
        self.say("I missed the peduncle. Please help me.", reason);
        if let Some(target) = self.target.as_mut() {
            target.cut_point = None;
        }
        if counted_queries >= self.config.max_queries {
            let guiding = Guiding::begin(self.now);
            self.enter(State::HandGuide(guiding), reason, reason);
        } else {
            let teleoperating = Teleoperating::begin(obs, self.now);
            self.enter(State::Teleoperate(teleoperating), reason, reason);
        }
    }

    /// Release: the open gripper waits `open_gripper_wait_s` over the container.
    pub(super) fn release(&mut self, r: &mut Releasing, obs: &Observation) {
        if self.now - r.since_s >= self.config.open_gripper_wait_s {
            self.released(obs);
        }
    }

    /// Released over the container: the bunch counts as harvested; back home.
    fn released(&mut self, obs: &Observation) {
        if let Some(t) = self.target.take() {
            self.done_bunches.push(t.detection.bunch);
            self.event(
                EventKind::Harvested(t.detection.bunch),
                "released over the container",
            );
        }
        self.gaze = None;
        let home = self.home.unwrap_or(obs.x_be);
        let motion = self.move_to(&obs.x_be, home);
        self.set_phase(State::Retreat(motion), "released over the container");
    }
}
