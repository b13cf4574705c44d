//! What every state of the supervisor shares: the config, the bunch being harvested,
//! the bunches known and done, the home pose, the tick's events, and the transition a
//! handler asks for.

use nalgebra::{Isometry3, Vector3};

use super::config::SupervisorConfig;
use super::state::State;
use crate::messages::{BunchId, Detection, Event, EventKind};

/// The bunch being harvested and what is known of it: born when the arm heads for it,
/// gone once it is harvested or given up.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Target {
    /// The head camera's detection the arm headed for.
    pub(super) detection: Detection,
    /// The wrist camera's cut point, while the arm works on it (B, m).
    pub(super) cut_point: Option<Vector3<f64>>,
    /// Wrist queries answered on it: all of them, and those that count toward
    /// `max_queries`.
    pub(super) queries: u32,
    pub(super) counted_queries: u32,
    /// Grasps and cuts on it that missed, and where the grasps were (B, m).
    pub(super) tool_misses: u32,
    pub(super) missed_b: Vec<Vector3<f64>>,
}

impl Target {
    /// A bunch just chosen: nothing asked or tried on it yet.
    pub(super) fn new(detection: Detection) -> Self {
        Self {
            detection,
            cut_point: None,
            queries: 0,
            counted_queries: 0,
            tool_misses: 0,
            missed_b: Vec::new(),
        }
    }
}

/// A transition a handler asks for: the state to enter, the reason for the mode's
/// change (if the mode changes) and the phase's.
#[derive(Debug, Clone)]
pub(super) struct Next {
    pub(super) state: State,
    pub(super) mode_reason: String,
    pub(super) phase_reason: String,
}

/// The data that outlives a state.
#[derive(Debug, Clone)]
pub(super) struct Machine {
    pub(super) config: SupervisorConfig,
    /// The bunch being harvested.
    pub(super) target: Option<Target>,
    pub(super) done_bunches: Vec<BunchId>,
    /// Every bunch the head camera has detected so far (latest position of each): a
    /// bunch the arm hides from the head later is not forgotten.
    pub(super) known: Vec<Detection>,
    /// Where the head looks (B, m): in Detect the round's look, then the target bunch
    /// and, once the wrist camera has found it, its cut point (kept after a miss).
    pub(super) gaze: Option<Vector3<f64>>,
    /// The TCP pose at the first tick: where the arm retreats between bunches.
    pub(super) home: Option<Isometry3<f64>>,
    /// The time and TCP pose of the last tick (s; B).
    pub(super) now: f64,
    pub(super) last_x_be: Option<Isometry3<f64>>,
    /// This tick's events, in order.
    pub(super) events: Vec<Event>,
    /// This tick's transition, once a handler asked for it.
    pub(super) next: Option<Next>,
    /// Open the gripper with this tick's decision (a bunch given up while the gripper
    /// may hold).
    pub(super) release_tool: bool,
}

impl Machine {
    pub(super) fn new(config: SupervisorConfig) -> Self {
        Self {
            config,
            target: None,
            done_bunches: Vec::new(),
            known: Vec::new(),
            gaze: None,
            home: None,
            now: 0.0,
            last_x_be: None,
            events: Vec::new(),
            next: None,
            release_tool: false,
        }
    }

    pub(super) fn event(&mut self, kind: EventKind, reason: impl Into<String>) {
        self.events.push(Event {
            time_s: self.now,
            kind,
            reason: reason.into(),
        });
    }

    pub(super) fn say(&mut self, text: &str, reason: &str) {
        self.event(EventKind::Say(text.into()), reason);
    }

    /// Asks for `state` at the end of this tick's handler (the reason for both the mode
    /// and the phase).
    pub(super) fn set_phase(&mut self, state: State, reason: &str) {
        self.enter(state, reason, reason);
    }

    /// Asks for `state` at the end of this tick's handler: its events come after the
    /// handler's (a handler asks once, as its last act).
    pub(super) fn enter(&mut self, state: State, mode_reason: &str, phase_reason: &str) {
        self.next = Some(Next {
            state,
            mode_reason: mode_reason.into(),
            phase_reason: phase_reason.into(),
        });
    }
}
