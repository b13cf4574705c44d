//! CloseGripper, CloseScissors and Release: tool commands, their feedback, a grasp or a
//! cut that missed, and the bunch released over the container.

use nalgebra::{Isometry3, Translation3, Vector3};

use super::{GiveUp, Observation, Pending, Phase, Supervisor};
use crate::messages::{EventKind, ToolCommand, ToolFeedback};

impl Supervisor {
    /// Close gripper: command it (once); holding → scissors, nothing → ask for help.
    pub(super) fn close_gripper(&mut self, obs: &Observation, tool: &mut Option<ToolCommand>) {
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
    pub(super) fn close_scissors(&mut self, obs: &Observation, tool: &mut Option<ToolCommand>) {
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
                self.awaiting = None;
                true
            }
            Some(false) => {
                self.awaiting = None;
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
                // Sent once: the answer to this command is what is pending.
                if self.awaiting != Some(Pending::Tool(command)) {
                    *tool = Some(command);
                    self.awaiting = Some(Pending::Tool(command));
                }
                false
            }
        }
    }

    /// A grasp or cut that missed: the estimate was wrong; ask the operator.
    fn miss(&mut self, obs: &Observation, reason: &str) {
        self.tool_misses += 1;
        if self.tool_misses >= self.config.max_tool_misses {
            let misses = self.tool_misses;
            self.say("I cannot harvest this bunch; I leave it.", reason);
            let why = GiveUp::ToolMisses {
                miss: reason.to_string(),
                misses,
            };
            self.give_up(&obs.x_be, why);
            return;
        }
        self.say("I missed the peduncle. Please help me.", reason);
        self.begin_teleoperation(obs);
        self.cut_point = None;
        if self.counted_queries >= self.config.max_queries {
            self.enter(Phase::HandGuide, reason, reason);
        } else {
            self.enter(Phase::Teleoperate, reason, reason);
        }
    }

    /// Release: the open gripper waits `open_gripper_wait_s` over the container.
    pub(super) fn release(&mut self, obs: &Observation) {
        if self.now - self.since_s >= self.config.open_gripper_wait_s {
            self.released(obs);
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
}
