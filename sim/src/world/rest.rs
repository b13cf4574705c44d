//! Bunches and leaves at rest go to sleep, so that what nothing touches costs nothing.
//!
//! Rapier puts a body to sleep when its farthest point moved slower than a threshold at
//! every step for a while. Its default (0.05 m/s) froze real swings of a few degrees;
//! at the 1e-4 m/s that keeps swings alive, bodies that have come to rest (a swing
//! decaying to micrometres, a leaf on its spring) can take a minute to pass it, or
//! never do. This watch asks instead whether the body *left* a pose: every point of it
//! stayed within `rest_within_m` of where it was, for `sleep_after_s`. A swing leaves
//! its pose twice a period.
//!
//! Only a body that touches nothing but the fixed scene is put to sleep: a bunch lying
//! on another in the container, put to sleep while the other was simulated, was thrown
//! out of it half a metre when woken; so was one of two put to sleep together on a
//! third (2 of 20 `row_mixed` seeds). Such piles sleep by Rapier's own rule, together.
//! A sleeping body wakes as Rapier wakes it: when something starts touching it, or a
//! joint is added to or removed from it (a grasp, a cut).

use nalgebra::Isometry3;
use rapier3d::prelude::*;

use crate::adapter::from_pose;
use crate::spec::PhysicsSpec;

/// One watched body.
#[derive(Debug, Clone)]
struct Watched {
    body: RigidBodyHandle,
    /// How far its farthest collider point lies from the body's origin, m.
    extent_m: f64,
    /// Where it was when its current stay began.
    anchor: Isometry3<f64>,
    /// When its current stay began, s.
    since_s: f64,
}

/// Watches bodies for rest and puts them to sleep.
#[derive(Debug, Clone, Default)]
pub(crate) struct RestWatch {
    watched: Vec<Watched>,
}

impl RestWatch {
    /// Watches `bodies` from time `now_s`.
    pub fn new(physics: &PhysicsWorld, bodies: &[RigidBodyHandle], now_s: f64) -> Self {
        let watched = bodies
            .iter()
            .filter_map(|&body| {
                let rb = physics.bodies.get(body)?;
                Some(Watched {
                    body,
                    extent_m: extent_m(physics, rb),
                    anchor: from_pose(rb.position()),
                    since_s: now_s,
                })
            })
            .collect();
        Self { watched }
    }

    /// After a tick that ended at `now_s`: a body that has stayed within
    /// `spec.rest_within_m` of its anchor for `spec.sleep_after_s` is put to sleep; one
    /// that left it starts a new stay where it is now. `except` (a held bunch) is not
    /// put to sleep.
    pub fn after_tick(
        &mut self,
        physics: &mut PhysicsWorld,
        spec: &PhysicsSpec,
        now_s: f64,
        except: Option<RigidBodyHandle>,
    ) {
        if spec.rest_within_m < 0.0 {
            return;
        }
        for w in &mut self.watched {
            // Read-only: `get_mut` would flag the body as changed by the user, and Rapier
            // would process every watched body again at the next step.
            let Some(rb) = physics.bodies.get(w.body) else {
                continue;
            };
            let pose = from_pose(rb.position());
            if rb.is_sleeping()
                || Some(w.body) == except
                || farthest_move_m(&w.anchor, &pose, w.extent_m) > spec.rest_within_m
            {
                w.anchor = pose;
                w.since_s = now_s;
            } else if now_s - w.since_s >= spec.sleep_after_s
                && !near_a_body_that_moves(physics, w.body)
            {
                if let Some(rb) = physics.bodies.get_mut(w.body) {
                    rb.sleep();
                }
            }
        }
    }
}

/// Whether any collider of `body` is within Rapier's prediction distance of a collider
/// of another body that is not fixed (its contact pair has manifold points).
fn near_a_body_that_moves(physics: &PhysicsWorld, body: RigidBodyHandle) -> bool {
    let Some(rb) = physics.bodies.get(body) else {
        return false;
    };
    let moves = |c: ColliderHandle| {
        physics
            .colliders
            .get(c)
            .and_then(|c| c.parent())
            .is_some_and(|p| p != body && physics.bodies.get(p).is_some_and(|b| !b.is_fixed()))
    };
    rb.colliders().iter().any(|&c| {
        physics.narrow_phase.contact_pairs_with(c).any(|pair| {
            let other = if pair.collider1 == c {
                pair.collider2
            } else {
                pair.collider1
            };
            moves(other) && pair.manifolds().iter().any(|m| !m.points.is_empty())
        })
    })
}

/// An upper bound on how far any point within `extent_m` of the body's origin moved
/// between the two poses, m.
fn farthest_move_m(from: &Isometry3<f64>, to: &Isometry3<f64>, extent_m: f64) -> f64 {
    let turned_rad = from.rotation.angle_to(&to.rotation);
    (to.translation.vector - from.translation.vector).norm()
        + 2.0 * (0.5 * turned_rad).sin() * extent_m
}

/// The distance from the body's origin of its colliders' farthest points (through
/// their bounding spheres), m.
fn extent_m(physics: &PhysicsWorld, rb: &RigidBody) -> f64 {
    rb.colliders()
        .iter()
        .filter_map(|&c| physics.colliders.get(c))
        .map(|c| {
            let local = c.position_wrt_parent().copied().unwrap_or_default();
            let sphere = c.shape().compute_bounding_sphere(&local);
            f64::from(sphere.center.length() + sphere.radius)
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn the_farthest_point_bound_adds_the_turn_at_the_extent() {
        let from = Isometry3::identity();
        let shifted = Isometry3::translation(0.003, 0.0, 0.004);
        assert!((farthest_move_m(&from, &shifted, 1.0) - 0.005).abs() < 1e-15);
        // A quarter turn moves a point 0.2 m from the axis by 0.2·√2.
        let turned = Isometry3::from_parts(
            Default::default(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let expected = 0.2 * std::f64::consts::SQRT_2;
        assert!((farthest_move_m(&from, &turned, 0.2) - expected).abs() < 1e-12);
    }
}
