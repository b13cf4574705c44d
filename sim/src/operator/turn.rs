//! The operator's hand turn and elbow swivel over time: what the person means
//! the camera's orientation and the robot's elbow to do, as keyframes like the hand's
//! offset ([`super::HandScript`]).
//!
//! The turn is the hand's rotation from its rest orientation in the earth frame, kept
//! as a rotation vector and blended between keyframes along a minimum-jerk path (the
//! person holds the hand's orientation in space while the arm moves it, so a hand
//! offset alone does not turn the tool). The swivel is added to the body's own
//! ([`super::body::BodyMismatch::swivel_rad`]).

use nalgebra::{UnitQuaternion, Vector3};

use super::{min_jerk, KEYFRAME_GAP_S};

/// One key pose of the hand's turn and the elbow's swivel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnKeyframe {
    /// Time, s.
    pub t_s: f64,
    /// Hand rotation from rest (earth frame), as a rotation vector, rad.
    pub turn_rad: Vector3<f64>,
    /// Elbow swivel added to the body's, rad.
    pub swivel_rad: f64,
}

/// The hand's turn and the elbow's swivel: before the first keyframe none, after the
/// last it holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TurnScript {
    keyframes: Vec<TurnKeyframe>,
}

impl TurnScript {
    /// Turn (rotation vector, earth) and swivel at time t.
    pub fn at(&self, t: f64) -> (Vector3<f64>, f64) {
        let k = &self.keyframes;
        let blend = |a: &TurnKeyframe, b: &TurnKeyframe, s: f64| {
            (
                a.turn_rad.lerp(&b.turn_rad, s),
                a.swivel_rad + (b.swivel_rad - a.swivel_rad) * s,
            )
        };
        match k.iter().position(|f| f.t_s > t) {
            None => k
                .last()
                .map_or((Vector3::zeros(), 0.0), |f| (f.turn_rad, f.swivel_rad)),
            Some(0) => {
                let rest = TurnKeyframe {
                    t_s: 0.0,
                    turn_rad: Vector3::zeros(),
                    swivel_rad: 0.0,
                };
                blend(&rest, &k[0], min_jerk(t / k[0].t_s.max(1e-9)))
            }
            Some(i) => {
                let (a, b) = (&k[i - 1], &k[i]);
                blend(a, b, min_jerk((t - a.t_s) / (b.t_s - a.t_s)))
            }
        }
    }

    /// The hand's rotation from rest at time t (earth frame).
    pub fn turn(&self, t: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(self.at(t).0)
    }

    /// From the turn and swivel at `start_s`, turn the hand further by `turn_earth`
    /// (applied in the earth frame) and swivel by `swivel_rad`, over `duration_s`.
    pub fn push_move(
        &mut self,
        start_s: f64,
        duration_s: f64,
        turn_earth: &UnitQuaternion<f64>,
        swivel_rad: f64,
    ) {
        let (turn, swivel) = self.at(start_s);
        let to = (turn_earth * UnitQuaternion::from_scaled_axis(turn)).scaled_axis();
        self.keyframes.retain(|k| k.t_s <= start_s);
        self.keyframes.push(TurnKeyframe {
            t_s: start_s + KEYFRAME_GAP_S,
            turn_rad: turn,
            swivel_rad: swivel,
        });
        self.keyframes.push(TurnKeyframe {
            t_s: start_s + duration_s.max(2.0 * KEYFRAME_GAP_S),
            turn_rad: to,
            swivel_rad: swivel + swivel_rad,
        });
    }
}
