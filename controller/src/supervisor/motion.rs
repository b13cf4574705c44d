//! The waypoint phases (ApproachView, PreGrasp, Grasp, Lift, Place, Retreat):
//! trajectories to harvest poses and whether the TCP has arrived.

use nalgebra::{Isometry3, Vector3};

use super::{Phase, Supervisor};
use crate::messages::ToolCommand;
use crate::tasks::admittance::Reference;
use crate::trajectory::Segment;

/// How far the TCP is on its way to the current waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Arrival {
    /// The trajectory runs, or the TCP is still settling onto its end.
    OnTheWay,
    /// Within tolerance of the waypoint.
    There,
    /// The trajectory ended short of the waypoint, with re-plans left.
    Short,
    /// The trajectory ended `arrival_timeout_s` ago and the TCP is still this far.
    Stuck { distance_m: f64 },
}

impl Supervisor {
    /// The phases that move the TCP to a waypoint: once it is reached, the next
    /// waypoint or step.
    pub(super) fn travel(&mut self, x_be: &Isometry3<f64>, tool: &mut Option<ToolCommand>) {
        let c = &self.config;
        let (near_m, near_rad) = (c.arrival_tolerance_m, c.arrival_tolerance_rad);
        let view_m = c.view_tolerance_m;
        // Over the container only the position matters, and loosely.
        let (drop_m, any_rad) = (c.drop_tolerance_m, std::f64::consts::PI);
        let phase = self.phase;
        match phase {
            Phase::ApproachView if self.reached(x_be, "the view pose", view_m, near_rad) => {
                self.set_phase(Phase::QueryWrist, "at the view pose");
            }
            Phase::PreGrasp if self.reached(x_be, "the pre-grasp pose", near_m, near_rad) => {
                if let Some(cut) = self.cut_point {
                    self.move_to(x_be, self.harvest_pose(cut, 0.0));
                }
                self.set_phase(Phase::Grasp, "at the pre-grasp pose");
            }
            Phase::Grasp if self.reached(x_be, "the cut point", near_m, near_rad) => {
                self.set_phase(Phase::CloseGripper, "at the cut point");
            }
            Phase::Lift if self.reached(x_be, "the lift pose", near_m, near_rad) => {
                self.move_to(x_be, self.config.drop_pose);
                self.set_phase(Phase::Place, "the bunch is clear");
            }
            Phase::Place if self.reached(x_be, "the container", drop_m, any_rad) => {
                *tool = Some(ToolCommand::OpenGripper);
                self.set_phase(Phase::Release, "above the container");
            }
            Phase::Retreat if self.reached(x_be, "the starting pose", near_m, near_rad) => {
                self.next_bunch(x_be, "back at the starting pose");
            }
            _ => {}
        }
    }

    pub(super) fn move_to(&mut self, from: &Isometry3<f64>, to: Isometry3<f64>) {
        self.replans = 0;
        self.plan(from, to);
    }

    /// A trajectory from `from` to `to`, starting now.
    fn plan(&mut self, from: &Isometry3<f64>, to: Isometry3<f64>) {
        let c = &self.config;
        self.segment = Some((
            Segment::new(
                *from,
                to,
                c.max_speed_m_s,
                c.max_rate_rad_s,
                c.min_segment_s,
            ),
            self.now,
        ));
    }

    pub(super) fn harvest_pose(&self, point: Vector3<f64>, back_m: f64) -> Isometry3<f64> {
        self.config.harvest_pose(point, back_m)
    }

    /// Hold the current segment's end (or the TCP pose if there is none).
    pub(super) fn reference(&self, x_be: &Isometry3<f64>) -> Reference {
        match &self.segment {
            Some((segment, start)) => segment.sample(self.now - start),
            None => Reference::hold(*x_be),
        }
    }

    /// How far the TCP is on its way to the current segment's end: the trajectory is
    /// over and the measured pose within `tolerance_m` and `tolerance_rad` of its end.
    fn arrival(&self, x_be: &Isometry3<f64>, tolerance_m: f64, tolerance_rad: f64) -> Arrival {
        let Some((segment, start)) = &self.segment else {
            return Arrival::There;
        };
        let elapsed = self.now - start;
        if !segment.finished(elapsed) {
            return Arrival::OnTheWay;
        }
        let distance_m = (segment.to.translation.vector - x_be.translation.vector).norm();
        let angle_rad = segment.to.rotation.angle_to(&x_be.rotation);
        if distance_m <= tolerance_m && angle_rad <= tolerance_rad {
            Arrival::There
        } else if self.replans < self.config.max_replans {
            Arrival::Short
        } else if elapsed - segment.duration_s > self.config.arrival_timeout_s {
            Arrival::Stuck { distance_m }
        } else {
            Arrival::OnTheWay
        }
    }

    /// Whether the waypoint `what` is reached. The workspace check found it reachable,
    /// so a TCP stuck short of it is held back (a leaf, the bunch): said, and the
    /// harvest goes on from where the tool is — the camera, the gripper or the
    /// container then tells whether that was good enough.
    fn reached(
        &mut self,
        x_be: &Isometry3<f64>,
        what: &str,
        tolerance_m: f64,
        tolerance_rad: f64,
    ) -> bool {
        match self.arrival(x_be, tolerance_m, tolerance_rad) {
            Arrival::There => true,
            Arrival::OnTheWay => false,
            Arrival::Short => {
                if let Some((segment, _)) = &self.segment {
                    let to = segment.to;
                    self.replans += 1;
                    self.plan(x_be, to);
                }
                false
            }
            Arrival::Stuck { distance_m } => {
                self.say(
                    &format!("Something holds me back from {what}; I go on from here."),
                    &format!("the TCP stopped {distance_m:.3} m short of {what}"),
                );
                true
            }
        }
    }
}
