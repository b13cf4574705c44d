//! QueryWrist and Teleoperate: the wrist camera's queries, the operator's button
//! presses that send them again, and the hand-over to T or G when they fail.

use nalgebra::Vector3;

use super::{GiveUp, Observation, Pending, Phase, Supervisor, Workspace};
use crate::messages::{
    BunchId, EventKind, Mode, PerceptionAnswer, PerceptionRequest, WristRequest,
};

impl Supervisor {
    /// Asks the wrist camera (once) and acts on its answer.
    pub(super) fn query_wrist(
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
            }) if self.awaiting == Some(Pending::Wrist(*bunch)) => {
                self.awaiting = None;
                let (count, counted) = self.count_query(*bunch, cut_point.is_some(), reason);
                self.on_wrist_answer(obs, *cut_point, reason, (count, counted), workspace);
            }
            _ if self.awaiting.is_none() => {
                *perception = Some(self.wrist_request(target.bunch));
                self.awaiting = Some(Pending::Wrist(target.bunch));
            }
            _ => {}
        }
    }

    /// An answered wrist query on `bunch`, counted and recorded: the queries on the
    /// target so far, all of them and those that count toward `max_queries`.
    fn count_query(&mut self, bunch: BunchId, success: bool, reason: &str) -> (u32, u32) {
        self.queries += 1;
        if self.config.count_autonomous_query || self.mode() == Mode::Teleoperation {
            self.counted_queries += 1;
        }
        let count = self.queries;
        self.event(
            EventKind::Query {
                bunch,
                count,
                success,
            },
            reason,
        );
        (count, self.counted_queries)
    }

    /// Acts on a wrist answer: a reachable cut point → pre-grasp in A; none → T, or G
    /// once `max_queries` counted queries have failed.
    fn on_wrist_answer(
        &mut self,
        obs: &Observation,
        cut_point: Option<Vector3<f64>>,
        reason: &str,
        (count, counted): (u32, u32),
        workspace: &dyn Workspace,
    ) {
        match cut_point {
            Some(cut) if !self.check_reach(obs, cut, false, workspace) => {}
            Some(cut) => {
                self.cut_point = Some(cut);
                self.gaze = Some(cut);
                let pre = self.harvest_pose(cut, self.config.pregrasp_distance_m);
                self.move_to(&obs.x_be, pre);
                let found = "the wrist camera found the cut point";
                self.enter(Phase::PreGrasp, found, found);
            }
            None if counted >= self.config.max_queries => {
                self.say(
                    "I cannot find the cut point. Please guide my hand to it.",
                    reason,
                );
                let failed = format!("{count} queries failed");
                self.enter(Phase::HandGuide, &failed, &failed);
                self.last_contact_s = None;
            }
            None => {
                if self.mode() != Mode::Teleoperation {
                    self.say(
                        "I cannot see the cut point. Please move my camera and press the button.",
                        reason,
                    );
                    self.begin_teleoperation(obs);
                }
                self.enter(
                    Phase::Teleoperate,
                    &format!("wrist query {count} failed: {reason}"),
                    &format!("wrist query {count} failed"),
                );
            }
        }
    }

    /// The wrist request on `bunch`, with the cut points known to be wrong.
    fn wrist_request(&self, bunch: BunchId) -> PerceptionRequest {
        PerceptionRequest::Wrist(WristRequest {
            bunch,
            missed_b: self.missed_b.clone(),
            missed_radius_m: self.config.missed_radius_m,
        })
    }

    /// Teleoperate: each button press is a new wrist query; no press for
    /// `teleop_timeout_s` gives the bunch up.
    pub(super) fn teleoperate(
        &mut self,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if obs.button && self.awaiting.is_none() {
            if let Some(t) = self.target {
                *perception = Some(self.wrist_request(t.bunch));
                self.awaiting = Some(Pending::Wrist(t.bunch));
                self.since_s = self.now;
            }
        } else if self.awaiting.is_some() {
            self.query_wrist(obs, perception, workspace);
        } else if self.now - self.since_s > self.config.teleop_timeout_s {
            self.say(
                "Nobody answered; I leave this bunch.",
                "teleoperation timed out",
            );
            let why = GiveUp::TeleopTimeout {
                timeout_s: self.config.teleop_timeout_s,
            };
            self.give_up(&obs.x_be, why);
        }
    }

    /// A teleoperation episode starts here: the tool stays where it is until the
    /// operator's hand moves from where it is now.
    pub(super) fn begin_teleoperation(&mut self, obs: &Observation) {
        self.anchor = obs.x_be.translation.vector;
        self.offset_origin = obs.operator_offset.unwrap_or_else(Vector3::zeros);
    }
}
