//! Where the head looks while the supervisor looks for bunches: the looks of one
//! detection round, as pure logic.
//!
//! A round starts with the candidates the head camera has detected before and not yet
//! harvested: the head turns to each (nearest the TCP first) and the head camera is
//! queried there. With no candidate it queries where it looks now, then searches: it
//! turns through `search` directions until a query sees a bunch. With
//! `centre_detections`, every bunch a look detects that the round has not yet looked at
//! is looked at next, in detection order (centred, its estimate is no longer cut by the
//! image border). Each query waits for the head to settle on its gaze (or
//! `settle_timeout_s`). The round ends when nothing is left to look at, or after
//! `max_looks` queries.

use std::collections::VecDeque;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::head::HeadView;
pub use crate::messages::{BunchId, Detection, Look};
use crate::params::{Checker, ParamError};

/// How the head looks for bunches (the scenario file's `[supervisor.head]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HeadSearchConfig {
    /// Turn the head to each bunch a look detects and query again before choosing one
    /// (default true). The candidates a round starts with (bunches seen in earlier
    /// rounds) are looked at either way.
    pub centre_detections: bool,
    /// Directions the head searches when it sees no bunch: `[azimuth_deg,
    /// elevation_deg]` in B (azimuth from B's +x towards +y, elevation from the
    /// horizontal), in order (default: a row 25° below the horizon from straight ahead
    /// out to ±70°, then the same row 5° above it).
    pub search: Vec<[f64; 2]>,
    /// Distance of the gaze point along a search direction, m (default 1.0).
    pub search_distance_m: f64,
    /// A query waits at most this long for the head to settle, s (default 3).
    pub settle_timeout_s: f64,
    /// Head queries in one round at most (default 16).
    pub max_looks: u32,
    /// Search again in a later round, when every bunch seen so far is done (default
    /// true: more may hang outside the views so far). False: a later round with no
    /// candidate only queries where the head points, which ends a campaign trial
    /// about 20 s of simulated time sooner.
    pub search_again: bool,
}

impl Default for HeadSearchConfig {
    fn default() -> Self {
        let row = |elevation_deg: f64| {
            [0.0, -35.0, 35.0, -70.0, 70.0].map(|azimuth_deg| [azimuth_deg, elevation_deg])
        };
        Self {
            centre_detections: true,
            search: row(-25.0).into_iter().chain(row(5.0)).collect(),
            search_distance_m: 1.0,
            settle_timeout_s: 3.0,
            max_looks: 16,
            search_again: true,
        }
    }
}

impl HeadSearchConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        for (i, [azimuth, elevation]) in self.search.iter().enumerate() {
            c.finite(&format!("search[{i}]"), &[*azimuth, *elevation]);
            c.within(&format!("search[{i}][1]"), *elevation, -90.0, 90.0);
        }
        c.positive("search_distance_m", self.search_distance_m);
        c.positive("settle_timeout_s", self.settle_timeout_s);
        c.at_least("max_looks", self.max_looks.into(), 1);
        c.finish()
    }

    /// The gaze point of search direction `i` from a camera at `origin_b` (B).
    fn search_point(&self, i: usize, origin_b: &Vector3<f64>) -> Option<Vector3<f64>> {
        let [azimuth, elevation] = self.search.get(i)?.map(f64::to_radians);
        let direction = Vector3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        );
        Some(origin_b + self.search_distance_m * direction)
    }
}

/// What the round wants this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LookStep {
    /// Turning towards the gaze point (B, m; none: hold still).
    Turning(Option<Vector3<f64>>),
    /// Settled: query the head camera now, gazing at the point (B, m).
    Query(Option<Vector3<f64>>),
    /// Nothing left to look at.
    Finished,
}

/// The look under way: where to, since when, for how many ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Current {
    look: Look,
    point: Option<Vector3<f64>>,
    since_s: f64,
    ticks: u32,
}

/// The looks of one detection round.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LookRound {
    queue: VecDeque<Look>,
    current: Option<Current>,
    /// Bunches looked at this round.
    looked: Vec<BunchId>,
    /// Queries sent this round.
    looks: u32,
}

impl LookRound {
    /// A round over `candidates` (nearest first); none: here, then the search (unless
    /// this is a later round and `search_again` is off).
    pub fn start(candidates: &[BunchId], later: bool, config: &HeadSearchConfig) -> Self {
        let searches = if later && !config.search_again {
            0
        } else {
            config.search.len()
        };
        let queue = if candidates.is_empty() {
            std::iter::once(Look::Here)
                .chain((0..searches).map(Look::Search))
                .collect()
        } else {
            candidates.iter().copied().map(Look::Bunch).collect()
        };
        Self {
            queue,
            ..Self::default()
        }
    }

    /// Queries sent this round.
    pub fn looks(&self) -> u32 {
        self.looks
    }

    /// This tick: the next look begins when none is under way; a look queries once the
    /// head has settled on it (the head's state is a tick old, so never on its first
    /// tick) or after the settle timeout.
    pub fn step(
        &mut self,
        view: &HeadView,
        known: &[Detection],
        now_s: f64,
        config: &HeadSearchConfig,
    ) -> LookStep {
        if self.current.is_none() {
            let Some(look) = self.queue.pop_front() else {
                return LookStep::Finished;
            };
            let origin = view.camera_b.translation.vector;
            let point = match look {
                Look::Here => None,
                Look::Bunch(b) => known.iter().find(|d| d.bunch == b).map(|d| d.position),
                Look::Search(i) => config.search_point(i, &origin),
            };
            self.current = Some(Current {
                look,
                point,
                since_s: now_s,
                ticks: 0,
            });
        }
        let Some(current) = self.current.as_mut() else {
            return LookStep::Finished;
        };
        current.ticks += 1;
        let settled = current.ticks > 1 && view.settled;
        if settled || now_s - current.since_s >= config.settle_timeout_s {
            LookStep::Query(current.point)
        } else {
            LookStep::Turning(current.point)
        }
    }

    /// The head camera answered the look under way with `found`: which look it was. A
    /// search ends once it sees a bunch not in `done`; with `centre_detections`, each
    /// such bunch not yet looked at is looked at next.
    pub fn answered(
        &mut self,
        found: &[Detection],
        done: &[BunchId],
        config: &HeadSearchConfig,
    ) -> Option<Look> {
        self.looks += 1;
        let look = self.current.take().map(|c| c.look);
        if let Some(Look::Bunch(b)) = look {
            self.looked.push(b);
        }
        let fresh: Vec<BunchId> = found
            .iter()
            .map(|d| d.bunch)
            .filter(|b| !done.contains(b))
            .collect();
        if !fresh.is_empty() {
            self.queue
                .retain(|l| !matches!(l, Look::Search(_) | Look::Here));
        }
        if config.centre_detections {
            for b in fresh.into_iter().rev() {
                let queued = self.queue.contains(&Look::Bunch(b));
                if !queued && !self.looked.contains(&b) {
                    self.queue.push_front(Look::Bunch(b));
                }
            }
        }
        if self.looks >= config.max_looks {
            self.queue.clear();
        }
        look
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};

    fn view(settled: bool) -> HeadView {
        HeadView {
            camera_b: Isometry3::translation(0.0, 0.0, 1.7),
            settled,
        }
    }

    fn seen(ids: &[usize]) -> Vec<Detection> {
        ids.iter()
            .map(|&i| Detection {
                bunch: BunchId(i),
                position: Vector3::new(0.5, -0.1 * i as f64, 1.4),
            })
            .collect()
    }

    /// Runs one look to its query and answers it with `found`.
    fn look(
        round: &mut LookRound,
        known: &[Detection],
        found: &[usize],
        done: &[usize],
    ) -> Option<Look> {
        let config = HeadSearchConfig::default();
        let mut t = 0.0;
        loop {
            match round.step(&view(true), known, t, &config) {
                LookStep::Query(_) => break,
                LookStep::Turning(_) => t += 0.01,
                LookStep::Finished => return None,
            }
        }
        let done: Vec<BunchId> = done.iter().map(|&i| BunchId(i)).collect();
        round.answered(&seen(found), &done, &config)
    }

    #[test]
    fn a_round_with_candidates_looks_at_each_and_does_not_search() {
        let config = HeadSearchConfig::default();
        let known = seen(&[0, 1]);
        let mut round = LookRound::start(&[BunchId(1), BunchId(0)], false, &config);
        assert_eq!(
            look(&mut round, &known, &[1], &[]),
            Some(Look::Bunch(BunchId(1)))
        );
        // Bunch 0 is hidden now: still looked at, then the round is over.
        assert_eq!(
            look(&mut round, &known, &[], &[]),
            Some(Look::Bunch(BunchId(0)))
        );
        assert_eq!(look(&mut round, &known, &[], &[]), None);
        assert_eq!(round.looks(), 2);
    }

    #[test]
    fn a_look_gazes_at_its_bunch_and_queries_on_its_second_tick_once_settled() {
        let config = HeadSearchConfig::default();
        let known = seen(&[0, 1, 2]);
        let mut round = LookRound::start(&[BunchId(1)], false, &config);
        let at_1 = Some(known[1].position);
        // The head's state on a look's first tick is the last gaze's.
        assert_eq!(
            round.step(&view(true), &known, 0.0, &config),
            LookStep::Turning(at_1)
        );
        assert_eq!(
            round.step(&view(true), &known, 0.01, &config),
            LookStep::Query(at_1)
        );
    }

    #[test]
    fn an_unsettled_look_queries_at_the_settle_timeout() {
        let config = HeadSearchConfig::default();
        let mut round = LookRound::start(&[], false, &config);
        let since = 5.0;
        let mut t = since;
        while let LookStep::Turning(_) = round.step(&view(false), &[], t, &config) {
            t += 0.01;
        }
        assert!(
            (t - since - config.settle_timeout_s).abs() < 0.011,
            "queried at {t}"
        );
        // The search's first direction: its point from the camera.
        round.answered(&[], &[], &config);
        let origin = view(false).camera_b.translation.vector;
        let LookStep::Turning(Some(p)) = round.step(&view(false), &[], t, &config) else {
            panic!("the search turns the head");
        };
        assert_eq!(Some(p), config.search_point(0, &origin));
    }

    #[test]
    fn a_done_bunch_in_view_does_not_end_the_search() {
        let config = HeadSearchConfig::default();
        let mut round = LookRound::start(&[], false, &config);
        assert_eq!(look(&mut round, &[], &[0], &[0]), Some(Look::Here));
        assert_eq!(look(&mut round, &[], &[0], &[0]), Some(Look::Search(0)));
        // A new bunch ends the search and is looked at next.
        assert_eq!(
            look(&mut round, &seen(&[0, 2]), &[0, 2], &[0]),
            Some(Look::Search(1))
        );
        assert_eq!(
            look(&mut round, &seen(&[0, 2]), &[0, 2], &[0]),
            Some(Look::Bunch(BunchId(2)))
        );
        assert_eq!(look(&mut round, &[], &[], &[0]), None);
    }

    #[test]
    fn a_bunch_already_looked_at_is_not_looked_at_again() {
        let config = HeadSearchConfig::default();
        let known = seen(&[0, 1]);
        let mut round = LookRound::start(&[BunchId(0)], false, &config);
        // Looking at bunch 0 shows bunch 1 too: it is looked at next, and bunch 0,
        // seen again from there, is not.
        assert_eq!(
            look(&mut round, &known, &[0, 1], &[]),
            Some(Look::Bunch(BunchId(0)))
        );
        assert_eq!(
            look(&mut round, &known, &[0, 1], &[]),
            Some(Look::Bunch(BunchId(1)))
        );
        assert_eq!(look(&mut round, &known, &[0, 1], &[]), None);
    }

    #[test]
    fn without_search_again_a_later_round_only_looks_where_it_points() {
        let config = HeadSearchConfig {
            search_again: false,
            ..HeadSearchConfig::default()
        };
        let mut first = LookRound::start(&[], false, &config);
        assert_eq!(look(&mut first, &[], &[], &[]), Some(Look::Here));
        assert_eq!(look(&mut first, &[], &[], &[]), Some(Look::Search(0)));
        let mut later = LookRound::start(&[], true, &config);
        assert_eq!(look(&mut later, &[], &[], &[]), Some(Look::Here));
        assert_eq!(look(&mut later, &[], &[], &[]), None);
        // With it on (the default), a later round searches too.
        let mut again = LookRound::start(&[], true, &HeadSearchConfig::default());
        assert_eq!(look(&mut again, &[], &[], &[]), Some(Look::Here));
        assert_eq!(look(&mut again, &[], &[], &[]), Some(Look::Search(0)));
    }

    #[test]
    fn a_search_direction_is_a_point_at_its_azimuth_and_elevation() {
        let config = HeadSearchConfig {
            search: vec![[-90.0, 0.0], [0.0, -30.0]],
            search_distance_m: 2.0,
            ..HeadSearchConfig::default()
        };
        let origin = Vector3::new(0.1, 0.2, 1.7);
        let right = config.search_point(0, &origin).unwrap() - origin;
        assert!(
            (right - Vector3::new(0.0, -2.0, 0.0)).norm() < 1e-12,
            "{right}"
        );
        let down = config.search_point(1, &origin).unwrap() - origin;
        let expected = 2.0 * Vector3::new(30f64.to_radians().cos(), 0.0, -0.5);
        assert!((down - expected).norm() < 1e-12, "{down}");
        assert!(config.search_point(2, &origin).is_none());
    }

    #[test]
    fn bad_search_directions_are_named() {
        let config = HeadSearchConfig {
            search: vec![[0.0, 0.0], [10.0, 95.0]],
            ..HeadSearchConfig::default()
        };
        let e = config.validate().unwrap_err();
        assert_eq!(e.key, "search[1][1]");
    }
}
