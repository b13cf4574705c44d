//! Detect: the head camera's queries (a round of looks with a head), the bunches it
//! has seen, and the choice of the next bunch.

use nalgebra::{Isometry3, Vector3};

use super::machine::{Machine, Target};
use super::state::{Detecting, Motion, State};
use super::{Observation, Workspace};
use crate::gaze::{LookRound, LookStep};
use crate::head::HeadView;
use crate::messages::{
    BunchId, Detection, EventKind, HarvestPose, Look, PerceptionAnswer, PerceptionRequest,
};

impl Machine {
    /// Detect: ask the head camera; on its answer, head for the nearest bunch not yet
    /// done, or finish. With a head, a round of looks comes first ([`LookRound`]).
    pub(super) fn detect(
        &mut self,
        d: &mut Detecting,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if let Some(view) = &obs.head {
            return self.look_around(d, obs, view, perception, workspace);
        }
        match (&obs.perception, d.awaiting) {
            (Some(PerceptionAnswer::Head(found)), true) => {
                d.awaiting = false;
                self.remember(found);
                self.choose(obs, workspace, None, d.motion);
            }
            (_, false) => {
                *perception = Some(PerceptionRequest::Head);
                d.awaiting = true;
            }
            _ => {}
        }
    }

    /// Detect with a head: each look of the round turns the head, waits for it to
    /// settle and queries the head camera; when the round is over, choose.
    fn look_around(
        &mut self,
        d: &mut Detecting,
        obs: &Observation,
        view: &HeadView,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        let round = d.looking.get_or_insert_with(|| {
            let candidates: Vec<BunchId> = self
                .pending_nearest_first(&obs.x_be.translation.vector)
                .iter()
                .map(|d| d.bunch)
                .collect();
            // A later round: some bunch was harvested or given up before.
            let later = !self.done_bunches.is_empty();
            LookRound::start(&candidates, later, &self.config.head)
        });
        if d.awaiting {
            if let Some(PerceptionAnswer::Head(found)) = &obs.perception {
                d.awaiting = false;
                self.head_answered(round, found);
            }
            return;
        }
        match round.step(view, &self.known, self.now, &self.config.head) {
            LookStep::Turning(point) => self.gaze = point,
            LookStep::Query(point) => {
                self.gaze = point;
                *perception = Some(PerceptionRequest::Head);
                d.awaiting = true;
            }
            LookStep::Finished => {
                let looks = round.looks();
                d.looking = None;
                self.choose(obs, workspace, Some(looks), d.motion);
            }
        }
    }

    /// The head camera's answer to a look of the round: said (where it looked, what it
    /// saw) and remembered.
    fn head_answered(&mut self, round: &mut LookRound, found: &[Detection]) {
        let config = &self.config.head;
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

    /// Heads for the nearest known bunch not yet done, or finishes holding `motion`
    /// (after `looks` head queries, when the head looked around).
    fn choose(
        &mut self,
        obs: &Observation,
        workspace: &dyn Workspace,
        looks: Option<u32>,
        motion: Option<Motion>,
    ) {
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
                self.set_phase(State::Done(motion), &reason);
            }
        }
    }

    /// Takes bunch `d` as the target and moves the wrist camera to its view pose.
    fn approach(&mut self, obs: &Observation, d: Detection, workspace: &dyn Workspace) {
        self.target = Some(Target::new(d));
        // The head keeps the bunch in view while the arm works on it.
        self.gaze = Some(d.position);
        let view_point = d.position + Vector3::new(0.0, 0.0, self.config.peduncle_above_cluster_m);
        if !self.check_reach(obs, view_point, true, workspace) {
            return;
        }
        let view = self
            .config
            .harvest_pose(view_point, self.config.back_m(HarvestPose::View));
        let motion = self.move_to(&obs.x_be, view);
        self.set_phase(
            State::ApproachView(motion),
            &format!("head camera sees bunch {}", d.bunch),
        );
    }

    /// Back at the starting pose: ask the head camera for the next bunch.
    pub(super) fn next_bunch(&mut self, x_be: &Isometry3<f64>, reason: &str) {
        self.target = None;
        let hold = Motion::hold(x_be, self.now);
        self.enter(
            State::Detect(Detecting::holding(Some(hold))),
            reason,
            reason,
        );
    }
}
