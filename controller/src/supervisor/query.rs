//! QueryWrist and Teleoperate: the wrist camera's queries, the operator's button
//! presses that send them again, and the hand-over to T or G when they fail.

use nalgebra::Vector3;

use super::machine::Machine;
use super::state::{Guiding, Querying, State, Teleoperating};
use super::{GiveUp, Observation, Workspace};
use crate::messages::{
    BunchId, EventKind, HarvestPose, Mode, PerceptionAnswer, PerceptionRequest, WristRequest,
};

impl Machine {
    /// QueryWrist: asks the wrist camera (once) and acts on its answer.
    pub(super) fn query_wrist(
        &mut self,
        q: &mut Querying,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        let wrist = WristQuery {
            mode: Mode::Autonomous,
            obs,
            workspace,
        };
        self.wrist_query(&mut q.awaiting, &wrist, perception);
    }

    /// Teleoperate: each button press is a new wrist query; no press for
    /// `teleop_timeout_s` gives the bunch up.
    pub(super) fn teleoperate(
        &mut self,
        t: &mut Teleoperating,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if obs.button && t.awaiting.is_none() {
            if let Some(bunch) = self.target.as_ref().map(|t| t.detection.bunch) {
                *perception = Some(self.wrist_request(bunch));
                t.awaiting = Some(bunch);
                t.since_s = self.now;
            }
        } else if t.awaiting.is_some() {
            let wrist = WristQuery {
                mode: Mode::Teleoperation,
                obs,
                workspace,
            };
            self.wrist_query(&mut t.awaiting, &wrist, perception);
        } else if self.now - t.since_s > self.config.teleop_timeout_s {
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

    /// A wrist query on the target: the request sent when none is out (`awaiting`),
    /// the answer to the one out acted on.
    fn wrist_query(
        &mut self,
        awaiting: &mut Option<BunchId>,
        wrist: &WristQuery,
        perception: &mut Option<PerceptionRequest>,
    ) {
        let Some(target) = self.target.as_ref().map(|t| t.detection.bunch) else {
            return;
        };
        match &wrist.obs.perception {
            Some(PerceptionAnswer::Wrist {
                bunch,
                cut_point,
                reason,
            }) if *awaiting == Some(*bunch) => {
                *awaiting = None;
                let counts = self.count_query(*bunch, cut_point.is_some(), reason, wrist.mode);
                self.on_wrist_answer(wrist, *cut_point, reason, counts);
            }
            _ if awaiting.is_none() => {
                *perception = Some(self.wrist_request(target));
                *awaiting = Some(target);
            }
            _ => {}
        }
    }

    /// An answered wrist query on `bunch` in `mode`, counted and recorded: the queries
    /// on the target so far, all of them and those that count toward `max_queries`.
    fn count_query(
        &mut self,
        bunch: BunchId,
        success: bool,
        reason: &str,
        mode: Mode,
    ) -> (u32, u32) {
        let count_autonomous = self.config.count_autonomous_query;
        let Some(target) = self.target.as_mut() else {
            return (0, 0);
        };
        target.queries += 1;
        if count_autonomous || mode == Mode::Teleoperation {
            target.counted_queries += 1;
        }
        let (count, counted) = (target.queries, target.counted_queries);
        self.event(
            EventKind::Query {
                bunch,
                count,
                success,
            },
            reason,
        );
        (count, counted)
    }

    /// Acts on a wrist answer: a reachable cut point → pre-grasp in A; none → T, or G
    /// once `max_queries` counted queries have failed.
    fn on_wrist_answer(
        &mut self,
        wrist: &WristQuery,
        cut_point: Option<Vector3<f64>>,
        reason: &str,
        counts: (u32, u32),
    ) {
        match cut_point {
            Some(cut) if !self.check_reach(wrist.obs, cut, false, wrist.workspace) => {}
            Some(cut) => {
                if let Some(target) = self.target.as_mut() {
                    target.cut_point = Some(cut);
                }
                self.gaze = Some(cut);
                let pre = self
                    .config
                    .harvest_pose(cut, self.config.back_m(HarvestPose::PreGrasp));
                let motion = self.move_to(&wrist.obs.x_be, pre);
                let found = "the wrist camera found the cut point";
                self.enter(State::PreGrasp(motion), found, found);
            }
            None => self.ask_for_help(wrist, reason, counts),
        }
    }

    /// No cut point: the operator is asked to move the camera (T), or to guide the
    /// hand (G) once `max_queries` counted queries have failed.
    fn ask_for_help(&mut self, wrist: &WristQuery, reason: &str, (count, counted): (u32, u32)) {
        if counted >= self.config.max_queries {
            self.say(
                "I cannot find the cut point. Please guide my hand to it.",
                reason,
            );
            let failed = format!("{count} queries failed");
            let guiding = Guiding::begin(self.now);
            self.enter(State::HandGuide(guiding), &failed, &failed);
        } else if wrist.mode != Mode::Teleoperation {
            self.say(
                "I cannot see the cut point. Please move my camera and press the button.",
                reason,
            );
            let teleoperating = Teleoperating::begin(wrist.obs, self.now);
            self.enter(
                State::Teleoperate(teleoperating),
                &format!("wrist query {count} failed: {reason}"),
                &format!("wrist query {count} failed"),
            );
        }
        // Already in T: the episode goes on, waiting for the next press.
    }

    /// The wrist request on `bunch`, with the cut points known to be wrong.
    fn wrist_request(&self, bunch: BunchId) -> PerceptionRequest {
        PerceptionRequest::Wrist(WristRequest {
            bunch,
            missed_b: self
                .target
                .as_ref()
                .map(|t| t.missed_b.clone())
                .unwrap_or_default(),
            missed_radius_m: self.config.missed_radius_m,
        })
    }
}

/// What a wrist answer is acted on with: the mode it came in, the tick's observation,
/// the arm's workspace.
struct WristQuery<'a> {
    mode: Mode,
    obs: &'a Observation,
    workspace: &'a dyn Workspace,
}
