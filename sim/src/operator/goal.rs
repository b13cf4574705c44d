//! The goal-directed operator: in teleoperation the simulated person looks at the scene
//! from where they stand, judges where the wrist camera must go to see the peduncle past
//! what hides it, moves their hand there as a person does, and presses the button.
//!
//! One attempt, as the policy runs it:
//!
//! ```text
//! notice (reaction time) ─► choose a viewpoint ─► move the hand (min-jerk, speed,
//! endpoint error growing with distance) ─► look: the stem in sight from where the
//! camera is? press (a press can be missed) and wait for the answer; if not, correct
//! toward the viewpoint (the camera ended far from it) or pick another one, at most
//! `max_corrections` times, then press anyway
//! ```
//!
//! Viewpoints are candidates around the camera's current position, on rings in its
//! image plane, each looking at the peduncle (the robot keeps the bunch centred in T);
//! the person judges a candidate by the same visibility rays the perception uses, and
//! takes the nearest one that shows enough of the stem, trying candidates they have not
//! tried yet. The person keeps trying until the robot leaves T, or their patience ends.
//! The mapping from a tool displacement (B) to a hand displacement (earth) is the
//! person's own heading toward the robot; what the estimator assumes may differ (see
//! [`super::body::BodyMismatch`]).

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};

use crate::rng::Rng;
use crate::sensors::camera::{CameraView, PinholeCamera};
use crate::world::Truth;

/// How a person teleoperates (the scenario file's `[operator.skill]`). The defaults are
/// those of an attentive, trained operator: reaction ≈ 0.6 s, deliberate hand moves at
/// ≈ 8 cm/s, endpoint scatter of a few millimetres plus 8 % of the distance moved
/// (signal-dependent noise), physiological tremor of 0.002 rad of each segment at 9 Hz, one press in
/// twenty missed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct TeleopSkill {
    /// Median time from a cue (the robot's request, the end of a move) to acting, s
    /// (default 0.6).
    pub reaction_s: f64,
    /// Spread of the reaction time (σ of its logarithm; default 0.25).
    pub reaction_spread: f64,
    /// Mean hand speed of a deliberate move, m/s (default 0.08).
    pub hand_speed_m_s: f64,
    /// Shortest move, s (default 0.6).
    pub min_move_s: f64,
    /// Endpoint scatter of a move (σ per axis) independent of its length, m
    /// (default 0.003).
    pub endpoint_error_m: f64,
    /// Endpoint scatter growth with the distance moved, m/m (default 0.08).
    pub endpoint_error_per_m: f64,
    /// Amplitude of the tremor of each arm segment, rad (default 0.002: about a
    /// millimetre at the hand, and 0.6 g at the hand IMU, far above normal postural
    /// tremor's 0.0015–0.035 g, so the hand's unsteadiness and the estimators are
    /// tried hard; the reference recordings use 1e-4).
    pub tremor_rad: f64,
    /// Tremor frequency, Hz (default 9).
    pub tremor_hz: f64,
    /// Time spent looking at the result of a move before judging it, s (default 0.8).
    pub look_s: f64,
    /// The person corrects a move when the camera ended this far from the viewpoint
    /// they chose, m (default 0.015).
    pub correction_threshold_m: f64,
    /// Moves at most per attempt after the first one, correcting toward the viewpoint
    /// or to another viewpoint when the stem is not in sight (default 2).
    pub max_corrections: u32,
    /// Probability that a press does not register (default 0.05); the person presses
    /// again when no answer comes.
    pub missed_press_probability: f64,
    /// The person stops teleoperating after this long in one episode, s (default 90);
    /// the robot's own timeout then decides.
    pub patience_s: f64,
    /// Spacing of the candidate viewpoints' rings, m (default 0.03).
    pub search_step_m: f64,
    /// Rings of candidates around the current view (default 4: up to 12 cm away).
    pub search_rings: u32,
    /// Candidates are also tried this far back along the view, m (default 0.12).
    pub step_back_m: f64,
    /// Fraction of the peduncle the person wants to see before pressing (default 0.8).
    pub wanted_visible: f64,
    /// The person also turns their hand to aim the wrist camera at the stem, for a
    /// robot that takes the TCP orientation from the hand
    /// (`[controller.teleop_pose] orientation = true`; default false).
    pub turn_camera: bool,
    /// Mean speed of a deliberate hand turn, rad/s (default 0.5).
    pub turn_speed_rad_s: f64,
}

impl Default for TeleopSkill {
    fn default() -> Self {
        Self {
            reaction_s: 0.6,
            reaction_spread: 0.25,
            hand_speed_m_s: 0.08,
            min_move_s: 0.6,
            endpoint_error_m: 0.003,
            endpoint_error_per_m: 0.08,
            tremor_rad: 0.002,
            tremor_hz: 9.0,
            look_s: 0.8,
            correction_threshold_m: 0.015,
            max_corrections: 2,
            missed_press_probability: 0.05,
            patience_s: 90.0,
            search_step_m: 0.03,
            search_rings: 4,
            step_back_m: 0.12,
            wanted_visible: 0.8,
            turn_camera: false,
            turn_speed_rad_s: 0.5,
        }
    }
}

impl TeleopSkill {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        for (key, v) in [
            ("reaction_s", self.reaction_s),
            ("hand_speed_m_s", self.hand_speed_m_s),
            ("min_move_s", self.min_move_s),
            ("patience_s", self.patience_s),
            ("search_step_m", self.search_step_m),
            ("correction_threshold_m", self.correction_threshold_m),
            ("turn_speed_rad_s", self.turn_speed_rad_s),
        ] {
            c.positive(key, v);
        }
        for (key, v) in [
            ("reaction_spread", self.reaction_spread),
            ("endpoint_error_m", self.endpoint_error_m),
            ("endpoint_error_per_m", self.endpoint_error_per_m),
            ("tremor_rad", self.tremor_rad),
            ("tremor_hz", self.tremor_hz),
            ("look_s", self.look_s),
            ("step_back_m", self.step_back_m),
        ] {
            c.non_negative(key, v);
        }
        c.within(
            "missed_press_probability",
            self.missed_press_probability,
            0.0,
            1.0,
        );
        c.within("wanted_visible", self.wanted_visible, 0.0, 1.0);
        c.at_least("search_rings", self.search_rings.into(), 1);
        c.finish()
    }
}

/// Time from deciding to press to the button closing, s.
const PRESS_S: f64 = 0.05;

/// A hand move the policy asks the body for: from where the hand is, by `delta_earth`
/// over `duration_s`, starting at `start_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandMove {
    /// Start time, s.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Displacement of the hand, earth frame, m.
    pub delta_earth: Vector3<f64>,
    /// Turn of the hand over the same time, applied in the earth frame (identity
    /// unless the person aims the camera, `skill.turn_camera`).
    pub turn_earth: UnitQuaternion<f64>,
}

/// What the goal-directed policy is doing in a teleoperation episode.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    /// Noticing the request, or the end of a move, until this time.
    Waiting { until_s: f64, then: Next },
    /// A hand move runs until this time.
    Moving { until_s: f64 },
    /// The press has gone; the answer is awaited until this time.
    Answer { until_s: f64 },
    /// Patience is over.
    Resting,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Next {
    Choose,
    Judge,
    Press,
}

/// The outcome of one tick of the policy.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Act {
    /// A hand move to start.
    pub hand: Option<HandMove>,
    /// A button press at this time (it may be missed: then `press` is `None`).
    pub press_s: Option<f64>,
}

/// What the person looks at in this tick: the wrist camera and the stem of the bunch the
/// robot asked about (with the truth of the scene, passed alongside).
pub struct Look<'a> {
    /// The wrist camera model.
    pub camera: &'a PinholeCamera,
    /// Points along the target's peduncle, W.
    pub peduncle_w: Vec<Vector3<f64>>,
    /// The peduncle's collider (excluded from its own rays).
    pub peduncle: rapier3d::prelude::ColliderHandle,
    /// Robot base pose in W.
    pub x_wb: Isometry3<f64>,
    /// The hand's offset from rest now, earth frame.
    pub hand_offset_earth: Vector3<f64>,
    /// Where the hand can go.
    pub reach: super::Reach,
    /// The wrist camera's pose now, W (what the person sees of it).
    pub camera_w: Option<Isometry3<f64>>,
    /// The TCP's pose now, W.
    pub tcp_w: Option<Isometry3<f64>>,
}

/// The goal-directed teleoperation policy and where it is in its episode.
#[derive(Debug, Clone)]
pub struct GoalDirected {
    skill: TeleopSkill,
    /// The person's heading toward the robot (earth → B is Rz(−heading)).
    heading_rad: f64,
    rng: Rng,
    step: Step,
    episode_start_s: f64,
    in_episode: bool,
    /// Camera positions already tried in this episode, W.
    tried: Vec<Vector3<f64>>,
    /// The viewpoint of the current attempt, W, and corrections made toward it.
    goal: Option<Vector3<f64>>,
    corrections: u32,
}

impl GoalDirected {
    /// A person with `skill`, facing the robot at `heading_rad`, with their own random
    /// stream.
    pub fn new(skill: TeleopSkill, heading_rad: f64, rng: Rng) -> Self {
        Self {
            skill,
            heading_rad,
            rng,
            step: Step::Resting,
            episode_start_s: 0.0,
            in_episode: false,
            tried: Vec::new(),
            goal: None,
            corrections: 0,
        }
    }

    fn reaction(&mut self) -> f64 {
        let s = &self.skill;
        s.reaction_s * (s.reaction_spread * self.rng.normal()).exp()
    }

    /// The robot left T: the episode is over.
    pub fn end_episode(&mut self) {
        self.in_episode = false;
        self.step = Step::Resting;
        self.tried.clear();
        self.goal = None;
    }

    /// One tick in T: returns the hand move or press to start now. `answered` is true
    /// in the tick a perception answer reached the robot (the person hears the robot's
    /// reply, or sees it move).
    pub fn teleoperate(&mut self, t: f64, truth: &Truth, look: &Look, answered: bool) -> Act {
        if !self.in_episode {
            self.in_episode = true;
            self.episode_start_s = t;
            self.tried.clear();
            let until_s = t + self.reaction();
            self.step = Step::Waiting {
                until_s,
                then: Next::Choose,
            };
        }
        if t - self.episode_start_s > self.skill.patience_s {
            self.step = Step::Resting;
        }
        match self.step {
            Step::Waiting { until_s, then } if t >= until_s => match then {
                Next::Choose => self.choose_and_move(t, truth, look),
                Next::Judge => self.judge(t, truth, look),
                Next::Press => self.press(t),
            },
            Step::Moving { until_s } if t >= until_s => {
                self.step = Step::Waiting {
                    until_s: t + self.skill.look_s,
                    then: Next::Judge,
                };
                Act::default()
            }
            Step::Answer { until_s } if answered || t >= until_s => {
                // No answer (a missed press) or a failed one: try again.
                let until_s = t + self.reaction();
                self.step = Step::Waiting {
                    until_s,
                    then: if answered { Next::Choose } else { Next::Press },
                };
                Act::default()
            }
            _ => Act::default(),
        }
    }

    /// Where the camera is (W), from the truth the person sees.
    fn camera_now(truth: &Truth, look: &Look) -> Option<Isometry3<f64>> {
        truth.frame_pose(&look.camera.spec.frame)
    }

    /// Picks the viewpoint of the next attempt and starts the hand toward it.
    fn choose_and_move(&mut self, t: f64, truth: &Truth, look: &Look) -> Act {
        let Some(x_wc) = Self::camera_now(truth, look) else {
            return Act::default();
        };
        let here = x_wc.translation.vector;
        self.tried.push(here);
        let goal = self.best_viewpoint(&x_wc, truth, look).unwrap_or(here);
        self.goal = Some(goal);
        self.tried.push(goal);
        self.corrections = 0;
        self.move_toward(t, goal - here, look)
    }

    /// After looking: press if the camera sees the stem from where it is; if not,
    /// correct toward the viewpoint when the camera ended far from it, or try another
    /// viewpoint; out of corrections, press anyway.
    fn judge(&mut self, t: f64, truth: &Truth, look: &Look) -> Act {
        let (Some(x_wc), Some(goal)) = (Self::camera_now(truth, look), self.goal) else {
            return self.press(t);
        };
        let here = x_wc.translation.vector;
        let in_sight = self.seen_now(&here, &x_wc, truth, look) >= self.skill.wanted_visible;
        if in_sight || self.corrections >= self.skill.max_corrections {
            return self.press(t);
        }
        self.corrections += 1;
        let miss = goal - here;
        let hand = look.hand_offset_earth + self.to_earth(&miss, look);
        if miss.norm() > self.skill.correction_threshold_m && look.reach.reachable(&hand) {
            return self.move_toward(t, miss, look);
        }
        self.tried.push(here);
        match self.best_viewpoint(&x_wc, truth, look) {
            Some(next) => {
                self.goal = Some(next);
                self.tried.push(next);
                self.move_toward(t, next - here, look)
            }
            None => self.press(t),
        }
    }

    /// What the person judges the camera to show from where it is: a person who aims
    /// the camera looks at its real view; one who leaves the orientation to the robot
    /// expects it to turn to the stem.
    fn seen_now(
        &self,
        here: &Vector3<f64>,
        x_wc: &Isometry3<f64>,
        truth: &Truth,
        look: &Look,
    ) -> f64 {
        if !self.skill.turn_camera {
            return visible_from(here, x_wc, truth, look);
        }
        let view = truth.camera_view(&look.camera.spec.frame);
        view.map_or(0.0, |view| {
            look.camera
                .visibility(truth, &view, &look.peduncle_w, look.peduncle)
                .0
        })
    }

    fn press(&mut self, t: f64) -> Act {
        let registered = self.rng.uniform() >= self.skill.missed_press_probability;
        // The robot answers within a few ticks; the person waits a reaction time more.
        let until_s = t + 1.0 + self.reaction();
        self.step = Step::Answer { until_s };
        // The thumb reaches the button a moment after deciding to press.
        Act {
            hand: None,
            press_s: registered.then_some(t + PRESS_S),
        }
    }

    /// A hand move that should displace the camera by `delta_w` (W), with the person's
    /// endpoint scatter.
    fn move_toward(&mut self, t: f64, delta_w: Vector3<f64>, look: &Look) -> Act {
        let s = self.skill;
        let (delta_w, turn_w) = match s.turn_camera {
            true => self
                .aim(&delta_w, look)
                .unwrap_or((delta_w, UnitQuaternion::identity())),
            false => (delta_w, UnitQuaternion::identity()),
        };
        let distance = delta_w.norm();
        let sigma = s.endpoint_error_m + s.endpoint_error_per_m * distance;
        let aimed_w = delta_w + self.rng.normal3(sigma);
        let delta_earth = self.to_earth(&aimed_w, look);
        let turn_earth = self.turn_to_earth(&turn_w, look);
        let duration_s = (aimed_w.norm() / s.hand_speed_m_s)
            .max(turn_w.angle() / s.turn_speed_rad_s)
            .max(s.min_move_s);
        self.step = Step::Moving {
            until_s: t + duration_s,
        };
        Act {
            hand: Some(HandMove {
                start_s: t,
                duration_s,
                delta_earth,
                turn_earth,
            }),
            press_s: None,
        }
    }

    /// For a camera displacement `delta_w` (W): the turn that aims the camera at the
    /// stem from there and the tool displacement that puts the camera there once turned
    /// (the camera sits off the TCP, and the robot turns the tool about the TCP).
    fn aim(
        &self,
        delta_w: &Vector3<f64>,
        look: &Look,
    ) -> Option<(Vector3<f64>, UnitQuaternion<f64>)> {
        let (x_wc, x_we) = (look.camera_w?, look.tcp_w?);
        let goal = x_wc.translation.vector + delta_w;
        let mid = mean(&look.peduncle_w)?;
        let forward = x_wc.rotation * Vector3::z();
        let turn = UnitQuaternion::rotation_between(&forward, &(mid - goal))?;
        let lever = x_wc.translation.vector - x_we.translation.vector;
        let tcp_goal = goal - turn * lever;
        Some((tcp_goal - x_we.translation.vector, turn))
    }

    /// The hand turn (earth) the person makes for a tool turn (W).
    fn turn_to_earth(&self, turn_w: &UnitQuaternion<f64>, look: &Look) -> UnitQuaternion<f64> {
        let b_to_earth = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.heading_rad);
        let w_to_earth = b_to_earth * look.x_wb.rotation.inverse();
        w_to_earth * turn_w * w_to_earth.inverse()
    }

    /// The hand displacement (earth) the person makes for a tool displacement (W).
    fn to_earth(&self, delta_w: &Vector3<f64>, look: &Look) -> Vector3<f64> {
        let b_to_earth = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.heading_rad);
        b_to_earth * (look.x_wb.rotation.inverse() * delta_w)
    }

    /// The nearest untried candidate viewpoint that shows at least `wanted_visible` of
    /// the stem; failing that, the untried one that shows most.
    fn best_viewpoint(
        &self,
        x_wc: &Isometry3<f64>,
        truth: &Truth,
        look: &Look,
    ) -> Option<Vector3<f64>> {
        let s = &self.skill;
        let here = x_wc.translation.vector;
        let (right, down) = (x_wc.rotation * Vector3::x(), x_wc.rotation * Vector3::y());
        let back = -(x_wc.rotation * Vector3::z());
        let mut best: Option<(f64, f64, Vector3<f64>)> = None; // (visible, distance, p)
                                                               // A view that shows enough beats one that does not; among those that do the
                                                               // nearest wins, among the rest the one that shows most.
        let rank = |visible: f64, distance: f64| {
            if visible >= s.wanted_visible {
                (1, -distance)
            } else {
                (0, visible)
            }
        };
        for ring in 0..=s.search_rings {
            let radius = ring as f64 * s.search_step_m;
            let directions = if ring == 0 { 1 } else { 8 };
            // In the image plane, and stepped back (too close, the camera sees nothing).
            // A person who aims the camera also tries stepping in: close, turned up or
            // aside, it can look under or past a leaf that hides the stem from afar.
            let [in_plane, stepped_back, stepped_in] = [0.0, s.step_back_m, -s.step_back_m];
            let steps: &[f64] = if s.turn_camera {
                &[in_plane, stepped_back, stepped_in]
            } else {
                &[in_plane, stepped_back]
            };
            for k in 0..steps.len() * directions {
                let angle = (k % directions) as f64 * std::f64::consts::TAU / directions as f64;
                let step_back = steps[k / directions];
                let p =
                    here + (right * angle.cos() + down * angle.sin()) * radius + back * step_back;
                let radius = (p - here).norm();
                let hand = look.hand_offset_earth + self.to_earth(&(p - here), look);
                if !look.reach.reachable(&hand)
                    || self
                        .tried
                        .iter()
                        .any(|q| (q - p).norm() < 0.5 * s.search_step_m)
                {
                    continue;
                }
                let visible = visible_from(&p, x_wc, truth, look);
                if best.is_none_or(|(v, d, _)| rank(visible, radius) > rank(v, d)) {
                    best = Some((visible, radius, p));
                }
            }
            if best.is_some_and(|(v, _, _)| v >= s.wanted_visible) {
                break;
            }
        }
        best.map(|(_, _, p)| p)
    }
}

/// Fraction of the stem a camera at `p` (turned from `x_wc` to look at the stem) sees.
pub fn visible_from(p: &Vector3<f64>, x_wc: &Isometry3<f64>, truth: &Truth, look: &Look) -> f64 {
    let Some(mid) = mean(&look.peduncle_w) else {
        return 0.0;
    };
    let forward = x_wc.rotation * Vector3::z();
    let turn = UnitQuaternion::rotation_between(&forward, &(mid - p))
        .unwrap_or_else(UnitQuaternion::identity);
    let x_wc = Isometry3::from_parts((*p).into(), turn * x_wc.rotation);
    let mount = truth
        .camera_view(&look.camera.spec.frame)
        .and_then(|v| v.mount);
    let view = CameraView { x_wc, mount };
    look.camera
        .visibility(truth, &view, &look.peduncle_w, look.peduncle)
        .0
}

fn mean(points: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    (!points.is_empty())
        .then(|| points.iter().fold(Vector3::zeros(), |a, p| a + p) / points.len() as f64)
}
