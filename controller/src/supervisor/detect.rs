//! Detect: the head camera's queries (a round of looks with a head), the bunches it
//! has seen, and the choice of the next bunch.

use nalgebra::{Isometry3, Vector3};

use super::{Observation, Pending, Phase, Supervisor, Workspace};
use crate::gaze::{LookRound, LookStep};
use crate::head::HeadView;
use crate::messages::{BunchId, Detection, EventKind, Look, PerceptionAnswer, PerceptionRequest};
use crate::trajectory::Segment;

impl Supervisor {
    /// Detect: ask the head camera; on its answer, head for the nearest bunch not yet
    /// done, or finish. With a head, a round of looks comes first ([`LookRound`]).
    pub(super) fn detect(
        &mut self,
        obs: &Observation,
        perception: &mut Option<PerceptionRequest>,
        workspace: &dyn Workspace,
    ) {
        if let Some(view) = &obs.head {
            return self.look_around(obs, view, perception, workspace);
        }
        match (&obs.perception, self.awaiting.is_some()) {
            (Some(PerceptionAnswer::Head(found)), true) => {
                self.awaiting = None;
                self.remember(found);
                self.choose(obs, workspace, None);
            }
            (_, false) => {
                *perception = Some(PerceptionRequest::Head);
                self.awaiting = Some(Pending::Head);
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
        if self.awaiting.is_some() {
            if let Some(PerceptionAnswer::Head(found)) = &obs.perception {
                self.awaiting = None;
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
                self.awaiting = Some(Pending::Head);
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

    /// Back at the starting pose: ask the head camera for the next bunch.
    pub(super) fn next_bunch(&mut self, x_be: &Isometry3<f64>, reason: &str) {
        self.target = None;
        self.cut_point = None;
        self.queries = 0;
        self.counted_queries = 0;
        self.awaiting = None;
        self.looking = None;
        self.enter(Phase::Detect, reason, reason);
        self.segment = Some((Segment::new(*x_be, *x_be, 1.0, 1.0, 1e-3), self.now));
    }
}
