//! The run's judge: what happened to each bunch, the mode timeline, time in each mode,
//! human intervention time, the worst joint-limit margin, peak speed and wrench, and
//! the real-time factor — whether the run kept the invariants every run must keep
//! (`[judge]`), and whether it meets the scenario's `[expect]`.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use vinebench_controller::model::{JointKind, JointLimits};
use vinebench_controller::params::{Checker, ParamError};
use vinebench_controller::supervisor::{BunchId, Event, EventKind, GiveUp, Mode, Phase};
use vinebench_sim::scene::tick_time_s;

use crate::error::BenchError;
use crate::record::{LoopView, Observer, TickRecord};

pub use crate::record::RunEnd;

/// `[judge]`: the invariants every run must keep, and how the summary measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct JudgeConfig {
    /// How far a joint may be found past its limit before it counts as a violation,
    /// rad or m (default 1e-6: round-off of the integration).
    pub limit_tolerance: f64,
    /// How far a command may exceed its velocity limit, relative (default 1e-9).
    pub speed_tolerance: f64,
    /// Largest compensated force at the TCP a sane run shows, N (default 5000: beyond,
    /// rigid bodies are fighting).
    pub max_force_n: f64,
    /// The approach force (`expect.approach_force_at_least_n`) is measured from this
    /// time on, s (default 0.1: the sensor settles).
    pub approach_force_from_s: f64,
    /// Ticks with a failed HQP level the run may show (default 0: any failure fails
    /// the run).
    pub hqp_failures_allowed: usize,
}

impl Default for JudgeConfig {
    fn default() -> Self {
        Self {
            limit_tolerance: 1e-6,
            speed_tolerance: 1e-9,
            max_force_n: 5000.0,
            approach_force_from_s: 0.1,
            hqp_failures_allowed: 0,
        }
    }
}

impl JudgeConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.non_negative("limit_tolerance", self.limit_tolerance);
        c.non_negative("speed_tolerance", self.speed_tolerance);
        c.positive("max_force_n", self.max_force_n);
        c.non_negative("approach_force_from_s", self.approach_force_from_s);
        c.finish()
    }
}

/// `[expect]`: what the run must show for `cargo test` (and `vinebench run`'s exit
/// status). Every key is optional; unset keys are not checked.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Expect {
    /// The sequence of modes, as letters ("A", "T", "G").
    pub modes: Option<Vec<String>>,
    /// Number of bunches in the container at the end.
    pub harvested: Option<usize>,
    /// Total wrist queries.
    pub queries: Option<u32>,
    /// At most this many wrist queries.
    pub queries_at_most: Option<u32>,
    /// The mode sequence is one of these (letters, e.g. "ATA").
    pub modes_one_of: Option<Vec<String>>,
    /// Number of bunches given up.
    pub given_up: Option<usize>,
    /// Texts that must appear in the events (what the robot said, or a reason).
    pub events_include: Option<Vec<String>>,
    /// The run must end before this time, s.
    pub finished_before_s: Option<f64>,
    /// The compensated force at the TCP must have reached at least this before any
    /// grasp (on the way to the bunch: brushing the canopy), N.
    pub approach_force_at_least_n: Option<f64>,
}

impl Expect {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        if let Some(modes) = &self.modes {
            for (i, m) in modes.iter().enumerate() {
                if !matches!(m.trim(), "A" | "T" | "G") {
                    c.fail(
                        format!("modes[{i}]"),
                        format!("`{m}` must be \"A\", \"T\" or \"G\""),
                    );
                }
            }
        }
        if let Some(t) = self.finished_before_s {
            c.positive("finished_before_s", t);
        }
        if let Some(f) = self.approach_force_at_least_n {
            c.non_negative("approach_force_at_least_n", f);
        }
        c.finish()
    }
}

/// What became of a bunch, and why: every outcome carries its reason, taken from what
/// the run recorded (the supervisor's events, where it was when the run ended and what
/// it waited for, and the world's truth of where the bunch is).
#[derive(Debug, Clone, PartialEq)]
pub enum BunchOutcome {
    /// Released over the container at this time, s, and found in it.
    Harvested(f64),
    /// Given up at `time_s` for the supervisor's `reason`.
    GaveUp {
        /// When, s.
        time_s: f64,
        /// The supervisor's reason (the text of `why`).
        reason: String,
        /// Why, with the numbers (an unreachable pose: which, where, how close the arm
        /// came and the joints at their limits).
        why: GiveUp,
    },
    /// Cut, but not in the container at the end (`reason` says what the run saw).
    Dropped(String),
    /// Not finished when the run ended, and why (until [`Summary::finish`]: that the
    /// run has not ended yet).
    Unfinished(String),
}

impl BunchOutcome {
    /// The short outcome of the summary's table ("harvested at 12.30 s").
    pub fn label(&self) -> String {
        match self {
            BunchOutcome::Harvested(t) => format!("harvested at {t:.2} s"),
            BunchOutcome::GaveUp { time_s, .. } => format!("given up at {time_s:.2} s"),
            BunchOutcome::Dropped(_) => "dropped".into(),
            BunchOutcome::Unfinished(_) => "not finished".into(),
        }
    }

    /// Why.
    pub fn reason(&self) -> String {
        match self {
            BunchOutcome::Harvested(t) => {
                format!("released over the container at {t:.2} s, found in it")
            }
            BunchOutcome::GaveUp { reason, .. } => format!("given up: {reason}"),
            BunchOutcome::Dropped(reason) | BunchOutcome::Unfinished(reason) => reason.clone(),
        }
    }
}

/// The slot of a mode in per-mode counts.
fn mode_index(mode: Mode) -> usize {
    match mode {
        Mode::Autonomous => 0,
        Mode::Teleoperation => 1,
        Mode::HandGuiding => 2,
    }
}

/// What happened while the robot worked on one bunch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BunchReport {
    /// Modes in order while this bunch was the target (e.g. "ATA").
    pub modes: String,
    /// Wrist queries on it.
    pub queries: u32,
    /// Time in T and G on it, s.
    pub human_s: f64,
    /// Time worked on it, s.
    pub time_s: f64,
    /// Ticks worked on it, and of those in T or G (the times are derived from them).
    ticks: (u64, u64),
}

/// A joint counts as at its position limit within this of it, rad or m: twice the
/// margin the controller keeps off the limits by default (`controller.limit_margin`,
/// 1e-3), so a joint the controller holds at its bound counts.
pub const AT_LIMIT_RAD_OR_M: f64 = 2e-3;

/// A commanded joint speed counts as at its limit from this fraction of it on.
pub const AT_SPEED_LIMIT: f64 = 0.99;

/// One joint over the run: how close to its limits it came, how long it stayed at
/// them, how fast it was commanded.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRecord {
    /// URDF name (`q[i]` when the summary was not told the names).
    pub name: String,
    /// "rad" or "m" ("rad|m" when not told).
    pub unit: &'static str,
    /// Smallest distance to a position limit (negative: past it), rad or m.
    pub closest_margin: f64,
    /// Whether that was the upper limit.
    pub closest_upper: bool,
    /// When, s.
    pub closest_at_s: f64,
    /// Time within [`AT_LIMIT_RAD_OR_M`] of the lower and of the upper limit, s.
    pub at_limit_s: [f64; 2],
    /// Largest commanded |q̇| over the velocity limit, and when (s).
    pub peak_speed_ratio: f64,
    /// See `peak_speed_ratio`.
    pub peak_speed_at_s: f64,
    /// Time commanded at ≥ [`AT_SPEED_LIMIT`] of the velocity limit, s.
    pub at_speed_limit_s: f64,
}

impl JointRecord {
    fn new(name: String, unit: &'static str) -> Self {
        Self {
            name,
            unit,
            closest_margin: f64::INFINITY,
            closest_upper: false,
            closest_at_s: 0.0,
            at_limit_s: [0.0; 2],
            peak_speed_ratio: 0.0,
            peak_speed_at_s: 0.0,
            at_speed_limit_s: 0.0,
        }
    }

    fn add(&mut self, q: f64, qdot: f64, l: &JointLimits, time_s: f64, tick_s: f64) {
        let (lower, upper) = (q - l.position_min, l.position_max - q);
        let (margin, is_upper) = if upper < lower {
            (upper, true)
        } else {
            (lower, false)
        };
        if margin < self.closest_margin {
            (self.closest_margin, self.closest_upper, self.closest_at_s) =
                (margin, is_upper, time_s);
        }
        for (side, m) in [lower, upper].into_iter().enumerate() {
            if m <= AT_LIMIT_RAD_OR_M {
                self.at_limit_s[side] += tick_s;
            }
        }
        if l.velocity_max.is_finite() {
            let ratio = qdot.abs() / l.velocity_max;
            if ratio > self.peak_speed_ratio {
                (self.peak_speed_ratio, self.peak_speed_at_s) = (ratio, time_s);
            }
            if ratio >= AT_SPEED_LIMIT {
                self.at_speed_limit_s += tick_s;
            }
        }
    }
}

/// Accumulates tick records into a summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// Per bunch.
    pub bunches: Vec<BunchOutcome>,
    /// Per bunch: modes, queries, human time.
    pub reports: Vec<BunchReport>,
    /// Bunches found in the container at the end (world truth).
    pub in_container: usize,
    /// Mode segments: mode, start, end.
    pub timeline: Vec<(Mode, f64, f64)>,
    /// Wrist queries answered.
    pub queries: u32,
    /// Smallest distance of any joint to its limit over the run (negative: violated).
    pub worst_limit_margin: f64,
    /// Smallest distance to its limit of where any commanded joint velocity, held for
    /// one tick, takes its joint (q + Ts q̇; negative: the controller commanded past
    /// the box, before any clamp of the plant).
    pub worst_commanded_margin: f64,
    /// Largest commanded joint speed over its limit (≤ 1 when respected).
    pub worst_speed_ratio: f64,
    /// Per joint of q: limits and speeds ([`Summary::with_joints`] names them).
    pub joints: Vec<JointRecord>,
    /// Time with at least one joint at a position limit, s.
    pub at_a_limit_s: f64,
    /// Time with at least one joint commanded at its speed limit, s.
    pub at_a_speed_limit_s: f64,
    /// Peak commanded TCP linear speed ‖J q̇‖, m/s.
    pub peak_tcp_speed_m_s: f64,
    /// Peak measured TCP linear speed (from the TCP's motion in the world), m/s.
    pub peak_tcp_speed_measured_m_s: f64,
    /// Teleoperation: RMS and largest error of the on-board operator offset against the
    /// person's true hand displacement, m (0 when there was no teleoperation).
    pub teleop_offset_error_rms_m: f64,
    /// See `teleop_offset_error_rms_m`.
    pub teleop_offset_error_max_m: f64,
    teleop_error_sum_sq: f64,
    teleop_error_ticks: usize,
    /// Ticks added, the control period and the ticks in A, T and G: times derive from
    /// tick counts, never from sums of periods.
    ticks: u64,
    tick_s: f64,
    mode_ticks: [u64; 3],
    /// Peak compensated force at the TCP, N.
    pub peak_force_n: f64,
    /// Peak compensated force on the way to a bunch (before the pre-grasp pose), N.
    pub peak_approach_force_n: f64,
    /// Ticks in which the robot's force limit overrode the command.
    pub force_limited_ticks: usize,
    /// Ticks where an HQP level failed.
    pub hqp_failures: usize,
    /// Whether any number went NaN.
    pub saw_nan: bool,
    /// All supervisor events.
    pub events: Vec<Event>,
}

impl Summary {
    /// An empty summary for a scenario with `bunches` bunches.
    pub fn new(name: &str, bunches: usize) -> Self {
        Self {
            name: name.into(),
            sim_time_s: 0.0,
            wall_time_s: 0.0,
            bunches: vec![BunchOutcome::Unfinished("the run has not ended".into()); bunches],
            reports: vec![BunchReport::default(); bunches],
            in_container: 0,
            timeline: Vec::new(),
            queries: 0,
            worst_limit_margin: f64::INFINITY,
            worst_commanded_margin: f64::INFINITY,
            worst_speed_ratio: 0.0,
            joints: Vec::new(),
            at_a_limit_s: 0.0,
            at_a_speed_limit_s: 0.0,
            peak_tcp_speed_m_s: 0.0,
            peak_tcp_speed_measured_m_s: 0.0,
            teleop_offset_error_rms_m: 0.0,
            teleop_offset_error_max_m: 0.0,
            teleop_error_sum_sq: 0.0,
            teleop_error_ticks: 0,
            ticks: 0,
            tick_s: 0.0,
            mode_ticks: [0; 3],
            peak_force_n: 0.0,
            peak_approach_force_n: 0.0,
            force_limited_ticks: 0,
            hqp_failures: 0,
            saw_nan: false,
            events: Vec::new(),
        }
    }

    /// The same summary, its joints named (`names` and `kinds` in the order of q).
    pub fn with_joints(mut self, names: &[String], kinds: &[JointKind]) -> Self {
        self.joints = names
            .iter()
            .zip(kinds)
            .map(|(name, kind)| {
                let unit = match kind {
                    JointKind::Revolute => "rad",
                    JointKind::Prismatic => "m",
                };
                JointRecord::new(name.clone(), unit)
            })
            .collect();
        self
    }

    /// Adds one tick.
    pub fn add(
        &mut self,
        r: &TickRecord,
        limits: &[JointLimits],
        tick_s: f64,
        judge: &JudgeConfig,
    ) {
        self.ticks += 1;
        self.tick_s = tick_s;
        self.mode_ticks[mode_index(r.mode)] += 1;
        let end = tick_time_s(self.ticks, tick_s);
        match self.timeline.last_mut() {
            Some((mode, _, until)) if *mode == r.mode => *until = end,
            _ => self.timeline.push((r.mode, r.time_s, end)),
        }
        while self.joints.len() < limits.len() {
            let name = format!("q[{}]", self.joints.len());
            self.joints.push(JointRecord::new(name, "rad|m"));
        }
        let (mut at_limit, mut at_speed_limit) = (false, false);
        for (i, l) in limits.iter().enumerate() {
            let j = &mut self.joints[i];
            j.add(r.q[i], r.qdot[i], l, r.time_s, tick_s);
            at_limit |= r.q[i] - l.position_min <= AT_LIMIT_RAD_OR_M
                || l.position_max - r.q[i] <= AT_LIMIT_RAD_OR_M;
            at_speed_limit |= r.qdot[i].abs() >= AT_SPEED_LIMIT * l.velocity_max;
            self.worst_limit_margin = self
                .worst_limit_margin
                .min(r.q[i] - l.position_min)
                .min(l.position_max - r.q[i]);
            let commanded = r.q[i] + tick_s * r.qdot[i];
            self.worst_commanded_margin = self
                .worst_commanded_margin
                .min(commanded - l.position_min)
                .min(l.position_max - commanded);
            if l.velocity_max.is_finite() {
                self.worst_speed_ratio =
                    self.worst_speed_ratio.max(r.qdot[i].abs() / l.velocity_max);
            }
        }
        self.at_a_limit_s += if at_limit { tick_s } else { 0.0 };
        self.at_a_speed_limit_s += if at_speed_limit { tick_s } else { 0.0 };
        self.peak_tcp_speed_m_s = self
            .peak_tcp_speed_m_s
            .max(r.tcp_twist.fixed_rows::<3>(0).norm());
        self.peak_tcp_speed_measured_m_s = self
            .peak_tcp_speed_measured_m_s
            .max(r.tcp_speed_measured_m_s);
        if let (Mode::Teleoperation, Some(estimated)) = (r.mode, r.operator_offset) {
            let e = (estimated - r.operator_offset_true).norm();
            self.teleop_error_sum_sq += e * e;
            self.teleop_error_ticks += 1;
            self.teleop_offset_error_max_m = self.teleop_offset_error_max_m.max(e);
            self.teleop_offset_error_rms_m =
                (self.teleop_error_sum_sq / self.teleop_error_ticks as f64).sqrt();
        }
        let force = r.wrench.fixed_rows::<3>(0).norm();
        self.peak_force_n = self.peak_force_n.max(force);
        if matches!(r.phase, Phase::ApproachView | Phase::QueryWrist)
            && r.time_s > judge.approach_force_from_s
        {
            self.peak_approach_force_n = self.peak_approach_force_n.max(force);
        }
        self.hqp_failures += usize::from(!r.hqp_ok);
        self.force_limited_ticks += usize::from(r.force_limited);
        self.saw_nan |=
            r.q.iter()
                .chain(r.qdot.iter())
                .chain(r.wrench.iter())
                .any(|v| !v.is_finite());
        if let Some(report) = r.target.and_then(|b| self.reports.get_mut(b.0)) {
            if !report.modes.ends_with(r.mode.letter()) {
                report.modes.push(r.mode.letter());
            }
            report.ticks.0 += 1;
            report.ticks.1 += u64::from(r.mode != Mode::Autonomous);
            report.time_s = tick_time_s(report.ticks.0, tick_s);
            report.human_s = tick_time_s(report.ticks.1, tick_s);
        }
        for e in &r.events {
            if let EventKind::Query { bunch, .. } = e.kind {
                if let Some(report) = self.reports.get_mut(bunch.0) {
                    report.queries += 1;
                }
            }
            match e.kind {
                EventKind::Harvested(b) if b.0 < self.bunches.len() => {
                    self.bunches[b.0] = BunchOutcome::Harvested(e.time_s)
                }
                EventKind::GaveUp(b, ref why) if b.0 < self.bunches.len() => {
                    self.bunches[b.0] = BunchOutcome::GaveUp {
                        time_s: e.time_s,
                        reason: e.reason.clone(),
                        why: why.clone(),
                    }
                }
                EventKind::Query { .. } => self.queries += 1,
                _ => {}
            }
        }
        self.events.extend(r.events.iter().cloned());
        self.sim_time_s = end;
    }

    /// The run is over: the bunches in the container counted and every outcome
    /// explained from how the run ended (`end`) and its events.
    pub fn finish(&mut self, end: &RunEnd) {
        self.in_container = end.in_container.iter().filter(|&&c| c).count();
        let finished = self
            .events
            .iter()
            .rev()
            .find(|e| {
                matches!(
                    e.kind,
                    EventKind::Phase {
                        to: Phase::Done,
                        ..
                    }
                )
            })
            .map(|e| e.reason.clone());
        let at_end = match &finished {
            Some(reason) => format!("the robot finished ({reason})"),
            None => format!("the time limit of {:.0} s was reached", end.duration_s),
        };
        for (i, outcome) in self.bunches.iter_mut().enumerate() {
            let in_container = end.in_container.get(i).copied().unwrap_or(false);
            let attached = end.attached.get(i).copied().unwrap_or(true);
            let bunch = BunchId(i);
            *outcome = match outcome.clone() {
                BunchOutcome::Harvested(t) if !in_container => BunchOutcome::Dropped(format!(
                    "released over the container at {t:.2} s, but not in it at the end"
                )),
                BunchOutcome::Unfinished(_) if end.target == Some(bunch) => {
                    let pending = end.pending.as_deref().unwrap_or("nothing");
                    BunchOutcome::Unfinished(format!(
                        "{at_end} in phase {:?}, mode {} (pending: {pending})",
                        end.phase,
                        end.mode.letter()
                    ))
                }
                BunchOutcome::Unfinished(_) if !attached && !in_container => {
                    BunchOutcome::Dropped(format!("cut, but not in the container when {at_end}"))
                }
                BunchOutcome::Unfinished(_) if !end.known.contains(&bunch) => {
                    BunchOutcome::Unfinished(format!("never seen by the head camera; {at_end}"))
                }
                BunchOutcome::Unfinished(_) => {
                    let busy = match end.target {
                        Some(b) => format!(" while the robot worked on bunch {b}"),
                        None => String::new(),
                    };
                    BunchOutcome::Unfinished(format!(
                        "seen by the head camera, not begun: {at_end}{busy}"
                    ))
                }
                done => done,
            };
        }
    }

    /// Time spent in a mode, s.
    pub fn time_in(&self, mode: Mode) -> f64 {
        tick_time_s(self.mode_ticks[mode_index(mode)], self.tick_s)
    }

    /// The mode letters in order (e.g. "ATA").
    pub fn mode_sequence(&self) -> String {
        self.timeline.iter().map(|(m, _, _)| m.letter()).collect()
    }

    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 {
            self.sim_time_s / self.wall_time_s
        } else {
            f64::INFINITY
        }
    }

    /// Everything `[expect]` asks that this run did not show, plus the invariants every
    /// run must keep (limits, no NaN, bounded wrench).
    pub fn failures(&self, expect: &Expect, judge: &JudgeConfig) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(modes) = &expect.modes {
            let want: String = modes
                .iter()
                .map(|m| m.trim().chars().next().unwrap_or('?'))
                .collect();
            if want != self.mode_sequence() {
                out.push(format!(
                    "modes: expected {want}, got {}",
                    self.mode_sequence()
                ));
            }
        }
        if let Some(n) = expect.harvested {
            if n != self.in_container {
                out.push(format!(
                    "harvested: expected {n} bunch(es) in the container, found {}",
                    self.in_container
                ));
            }
        }
        if let Some(q) = expect.queries {
            if q != self.queries {
                out.push(format!("queries: expected {q}, got {}", self.queries));
            }
        }
        if let Some(q) = expect.queries_at_most {
            if self.queries > q {
                out.push(format!(
                    "queries_at_most: expected ≤ {q}, got {}",
                    self.queries
                ));
            }
        }
        if let Some(any) = &expect.modes_one_of {
            let got = self.mode_sequence();
            if !any.iter().any(|m| m.trim() == got) {
                out.push(format!("modes_one_of: expected one of {any:?}, got {got}"));
            }
        }
        if let Some(n) = expect.given_up {
            let given_up = self
                .bunches
                .iter()
                .filter(|b| matches!(b, BunchOutcome::GaveUp { .. }))
                .count();
            if n != given_up {
                out.push(format!("given_up: expected {n}, got {given_up}"));
            }
        }
        for text in expect.events_include.iter().flatten() {
            if !self
                .events
                .iter()
                .any(|e| event_text(e).contains(text.as_str()))
            {
                out.push(format!("events_include: no event mentions \"{text}\""));
            }
        }
        if let Some(t) = expect.finished_before_s {
            if self.sim_time_s > t {
                out.push(format!(
                    "finished_before_s: still running at {:.1} s",
                    self.sim_time_s
                ));
            }
        }
        if let Some(f) = expect.approach_force_at_least_n {
            if self.peak_approach_force_n < f {
                out.push(format!(
                    "approach_force_at_least_n: the force peaked at {:.2} N",
                    self.peak_approach_force_n
                ));
            }
        }
        if self.worst_limit_margin < -judge.limit_tolerance {
            out.push(format!(
                "a joint left its limits by {:.2e}",
                -self.worst_limit_margin
            ));
        }
        if self.worst_commanded_margin < -judge.limit_tolerance {
            out.push(format!(
                "the controller commanded a joint {:.2e} past its limit (q + Ts q̇)",
                -self.worst_commanded_margin
            ));
        }
        if self.hqp_failures > judge.hqp_failures_allowed {
            out.push(format!(
                "{} tick(s) with a failed HQP level (allowed: {})",
                self.hqp_failures, judge.hqp_failures_allowed
            ));
        }
        if self.worst_speed_ratio > 1.0 + judge.speed_tolerance {
            out.push(format!(
                "a command exceeded its velocity limit ({:.3}×)",
                self.worst_speed_ratio
            ));
        }
        if self.saw_nan {
            out.push("a NaN appeared".into());
        }
        if self.peak_force_n > judge.max_force_n {
            out.push(format!("the wrench reached {:.0} N", self.peak_force_n));
        }
        out
    }

    /// Which joint came closest to a position limit, which limit, how close, when.
    fn closest_limit_text(&self) -> String {
        let closest = self
            .joints
            .iter()
            .filter(|j| j.closest_margin.is_finite())
            .min_by(|a, b| a.closest_margin.total_cmp(&b.closest_margin));
        match closest {
            Some(j) => format!(
                "{:.4} {} from the {} limit of {}, at {:.2} s",
                j.closest_margin,
                j.unit,
                if j.closest_upper { "upper" } else { "lower" },
                j.name,
                j.closest_at_s
            ),
            None => "no joint has a position limit".into(),
        }
    }

    /// How long some joint was at a position limit, and which joints (longest first).
    fn time_at_limits_text(&self) -> String {
        let mut at: Vec<(String, f64)> = Vec::new();
        for j in &self.joints {
            for (side, &t) in ["lower", "upper"].iter().zip(&j.at_limit_s) {
                if t > 0.0 {
                    at.push((format!("{} {side}", j.name), t));
                }
            }
        }
        let what = format!(
            "{:.2} s of {:.2} s within {} mm|mrad",
            self.at_a_limit_s,
            self.sim_time_s,
            AT_LIMIT_RAD_OR_M * 1e3
        );
        with_longest(what, at)
    }

    /// The joint commanded fastest relative to its velocity limit, and when.
    fn fastest_joint_text(&self) -> String {
        let fastest = self
            .joints
            .iter()
            .filter(|j| j.peak_speed_ratio > 0.0)
            .max_by(|a, b| a.peak_speed_ratio.total_cmp(&b.peak_speed_ratio));
        match fastest {
            Some(j) => format!(
                "{:.3} × its velocity limit: {}, at {:.2} s",
                j.peak_speed_ratio, j.name, j.peak_speed_at_s
            ),
            None => "no joint commanded".into(),
        }
    }

    /// How long some joint was commanded at its velocity limit, and which joints.
    fn time_at_speed_limits_text(&self) -> String {
        let at: Vec<(String, f64)> = self
            .joints
            .iter()
            .filter(|j| j.at_speed_limit_s > 0.0)
            .map(|j| (j.name.clone(), j.at_speed_limit_s))
            .collect();
        let what = format!(
            "{:.2} s at ≥ {:.0} % of a velocity limit",
            self.at_a_speed_limit_s,
            AT_SPEED_LIMIT * 100.0
        );
        with_longest(what, at)
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "scenario: {}", self.name);
        let _ = writeln!(
            s,
            "\n bunch | outcome               | modes | queries | worked  | human"
        );
        for (i, b) in self.bunches.iter().enumerate() {
            let r = &self.reports[i];
            let _ = writeln!(
                s,
                " {i:5} | {:21} | {:5} | {:7} | {:5.1} s | {:4.1} s",
                b.label(),
                r.modes,
                r.queries,
                r.time_s,
                r.human_s
            );
            let _ = writeln!(s, "       why: {}", b.reason());
        }
        let _ = writeln!(s, "\nmode timeline:");
        for (m, a, b) in &self.timeline {
            let _ = writeln!(s, "  {} {a:8.2} – {b:8.2} s", m.letter());
        }
        let human = self.time_in(Mode::Teleoperation) + self.time_in(Mode::HandGuiding);
        let rows = [
            ("simulated time", format!("{:.2} s", self.sim_time_s)),
            (
                "time in A / T / G",
                format!(
                    "{:.2} / {:.2} / {:.2} s",
                    self.time_in(Mode::Autonomous),
                    self.time_in(Mode::Teleoperation),
                    self.time_in(Mode::HandGuiding)
                ),
            ),
            ("human intervention", format!("{human:.2} s")),
            ("wrist queries", self.queries.to_string()),
            ("bunches in the container", self.in_container.to_string()),
            ("closest to a joint limit", self.closest_limit_text()),
            ("time at a joint limit", self.time_at_limits_text()),
            (
                "worst commanded margin",
                format!("{:.4} rad|m (q + Ts q̇)", self.worst_commanded_margin),
            ),
            ("fastest joint command", self.fastest_joint_text()),
            ("time at a speed limit", self.time_at_speed_limits_text()),
            (
                "peak TCP speed, measured",
                format!("{:.1} cm/s", self.peak_tcp_speed_measured_m_s * 100.0),
            ),
            (
                "  commanded (J q̇)",
                format!("{:.1} cm/s", self.peak_tcp_speed_m_s * 100.0),
            ),
            (
                "teleop offset error",
                format!(
                    "{:.1} mm RMS, {:.1} mm max",
                    self.teleop_offset_error_rms_m * 1e3,
                    self.teleop_offset_error_max_m * 1e3
                ),
            ),
            (
                "peak force at the TCP",
                format!("{:.1} N", self.peak_force_n),
            ),
            (
                "  on the way to a bunch",
                format!("{:.1} N", self.peak_approach_force_n),
            ),
            (
                "  force limit engaged",
                format!("{} ticks", self.force_limited_ticks),
            ),
            ("HQP failures", self.hqp_failures.to_string()),
            (
                "real-time factor",
                format!("{:.1}×", self.real_time_factor()),
            ),
        ];
        let _ = writeln!(s);
        for (k, v) in rows {
            let _ = writeln!(s, "  {k:26} {v}");
        }
        let _ = writeln!(s, "\nevents:");
        for e in &self.events {
            let _ = writeln!(s, "  {:8.2} s  {}", e.time_s, event_text(e));
        }
        s
    }
}

/// `what`, then the (at most four) longest of `times` ("name 1.20 s"), longest first.
fn with_longest(what: String, mut times: Vec<(String, f64)>) -> String {
    times.sort_by(|a, b| b.1.total_cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    let mut out = what;
    for (k, (name, t)) in times.iter().take(4).enumerate() {
        out += if k == 0 { ": " } else { ", " };
        out += &format!("{name} {t:.2} s");
    }
    if times.len() > 4 {
        out += &format!(" and {} more", times.len() - 4);
    }
    out
}

/// Bunch ids as a list ("bunches 0, 2"; "no bunch").
fn bunch_list(bunches: &[vinebench_controller::supervisor::BunchId]) -> String {
    let ids: Vec<String> = bunches.iter().map(|b| b.to_string()).collect();
    match ids.len() {
        0 => "no bunch".into(),
        1 => format!("bunch {}", ids[0]),
        _ => format!("bunches {}", ids.join(", ")),
    }
}

/// One event as a line of text: what happened, and why.
pub fn event_text(e: &Event) -> String {
    let what = match &e.kind {
        EventKind::Mode { from, to } => format!("mode {} → {}", from.letter(), to.letter()),
        EventKind::Phase { from, to } => format!("phase {from:?} → {to:?}"),
        EventKind::Say(text) => format!("says \"{text}\""),
        EventKind::Query {
            bunch,
            count,
            success,
        } => {
            format!(
                "wrist query {count} on bunch {bunch}: {}",
                if *success { "found" } else { "failed" }
            )
        }
        EventKind::Harvested(b) => format!("bunch {b} harvested"),
        EventKind::GaveUp(b, _) => format!("bunch {b} given up"),
        EventKind::HeadView { look, count, seen } => {
            format!("head view {count} {look}: sees {}", bunch_list(seen))
        }
    };
    format!("{what}  ({})", e.reason)
}

/// The judge as an observer of a run: it builds the run's [`Summary`] tick by tick.
pub struct Judging {
    summary: Summary,
    limits: Vec<JointLimits>,
    config: JudgeConfig,
    start: std::time::Instant,
}

impl Judging {
    /// Ready to judge the run `run` shows (its bunches, joints and limits), with
    /// `config`; the run's wall time counts from here.
    pub fn new(run: &LoopView<'_>, config: JudgeConfig) -> Self {
        let start = std::time::Instant::now();
        let summary = Summary::new("", run.truth.bunch_count())
            .with_joints(run.model.joint_names(), &run.model.coordinate_kinds());
        Self {
            summary,
            limits: run.model.limits().to_vec(),
            config,
            start,
        }
    }

    /// The summary (complete once the run finished).
    pub fn into_summary(self) -> Summary {
        self.summary
    }
}

impl Observer for Judging {
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        self.summary
            .add(record, &self.limits, run.tick_s, &self.config);
        Ok(())
    }

    fn finish(&mut self, _run: &LoopView<'_>, end: &RunEnd) -> Result<(), BenchError> {
        self.summary.finish(end);
        self.summary.wall_time_s = self.start.elapsed().as_secs_f64();
        Ok(())
    }
}
