//! Where the head looks while the supervisor looks for bunches: the looks of one
//! detection round, as pure logic.
//!
//! A round starts with the candidates the head camera has detected before and not yet
//! harvested: the head turns to each (nearest first) and the head camera is queried
//! there. With no candidate it queries where it looks now, then searches: it turns
//! through `search` directions until a query sees a bunch. A bunch the round's first
//! look detects off-centre is looked at too before the harvest goes on (centred, its
//! estimate is no longer cut by the image border). Each query waits for the head to
//! settle on its gaze (or `settle_timeout_s`). The round ends when nothing is left to
//! look at, or after `max_looks` queries.

use std::collections::VecDeque;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::head::HeadView;
use crate::params::{Checker, ParamError};
use crate::supervisor::{BunchId, Detection};

/// How the head looks for bunches (the scenario file's `[supervisor.head]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HeadSearchConfig {
    /// Turn the head to each detected bunch and query again before choosing one
    /// (default true).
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

/// One look of a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Look {
    /// Wherever the head points now.
    Here,
    /// At a detected bunch.
    Bunch(BunchId),
    /// Along search direction `i`.
    Search(usize),
}

impl std::fmt::Display for Look {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Look::Here => write!(f, "where it points"),
            Look::Bunch(b) => write!(f, "at bunch {b}"),
            Look::Search(i) => write!(f, "search direction {i}"),
        }
    }
}

/// What the round wants this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LookStep {
    /// Turning towards the gaze point (B; none: hold still).
    Turning(Option<Vector3<f64>>),
    /// Settled: query the head camera now, gazing at the point.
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
    /// A round over `candidates` (nearest first); none: here, then the search.
    pub fn start(candidates: &[BunchId], config: &HeadSearchConfig) -> Self {
        let queue = if candidates.is_empty() {
            std::iter::once(Look::Here)
                .chain((0..config.search.len()).map(Look::Search))
                .collect()
        } else {
            candidates.iter().copied().map(Look::Bunch).collect()
        };
        Self {
            queue,
            ..Self::default()
        }
    }

    /// The gaze point of the look under way (B), if it has one.
    pub fn gaze(&self) -> Option<Vector3<f64>> {
        self.current.and_then(|c| c.point)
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
