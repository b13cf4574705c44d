//! The waypoint phases (ApproachView, PreGrasp, Grasp, Lift, Place, Retreat):
//! trajectories to harvest poses and whether the TCP has arrived.

use nalgebra::Isometry3;

use super::config::SupervisorConfig;
use super::machine::Machine;
use super::state::{Motion, Querying, Releasing, State, ToolWait};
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

impl Motion {
    /// A trajectory from `from` to `to` starting at `now_s`, at the config's speeds.
    fn plan(c: &SupervisorConfig, from: &Isometry3<f64>, to: Isometry3<f64>, now_s: f64) -> Self {
        let segment = Segment::new(
            *from,
            to,
            c.max_speed_m_s,
            c.max_rate_rad_s,
            c.min_segment_s,
        );
        Self {
            segment,
            start_s: now_s,
            replans: 0,
        }
    }

    /// Holding `at` from `now_s` (a trajectory that stays there).
    pub(super) fn hold(at: &Isometry3<f64>, now_s: f64) -> Self {
        Self {
            segment: Segment::new(*at, *at, 1.0, 1.0, 1e-3),
            start_s: now_s,
            replans: 0,
        }
    }

    /// The reference at `now_s`.
    pub(super) fn reference(&self, now_s: f64) -> Reference {
        self.segment.sample(now_s - self.start_s)
    }

    /// How far the TCP at `x_be` is on its way to the segment's end at `now_s`: the
    /// trajectory is over and the measured pose within `tolerance_m` and
    /// `tolerance_rad` of its end.
    fn arrival(
        &self,
        c: &SupervisorConfig,
        x_be: &Isometry3<f64>,
        now_s: f64,
        (tolerance_m, tolerance_rad): (f64, f64),
    ) -> Arrival {
        let elapsed = now_s - self.start_s;
        if !self.segment.finished(elapsed) {
            return Arrival::OnTheWay;
        }
        let segment = &self.segment;
        let distance_m = (segment.to.translation.vector - x_be.translation.vector).norm();
        let angle_rad = segment.to.rotation.angle_to(&x_be.rotation);
        if distance_m <= tolerance_m && angle_rad <= tolerance_rad {
            Arrival::There
        } else if self.replans < c.max_replans {
            Arrival::Short
        } else if elapsed - segment.duration_s > c.arrival_timeout_s {
            Arrival::Stuck { distance_m }
        } else {
            Arrival::OnTheWay
        }
    }
}

impl Machine {
    /// ApproachView: at the view pose, ask the wrist camera.
    pub(super) fn at_view(&mut self, motion: &mut Motion, x_be: &Isometry3<f64>) {
        let tolerance = (
            self.config.view_tolerance_m,
            self.config.arrival_tolerance_rad,
        );
        if self.reached(motion, x_be, "the view pose", tolerance) {
            let querying = Querying {
                motion: *motion,
                awaiting: None,
            };
            self.set_phase(State::QueryWrist(querying), "at the view pose");
        }
    }

    /// PreGrasp: at the pre-grasp pose, onto the cut point.
    pub(super) fn at_pregrasp(&mut self, motion: &mut Motion, x_be: &Isometry3<f64>) {
        if self.reached(motion, x_be, "the pre-grasp pose", self.near()) {
            let cut_point = self.target.as_ref().and_then(|t| t.cut_point);
            let grasp = match cut_point {
                Some(cut) => self.move_to(x_be, self.config.harvest_pose(cut, 0.0)),
                None => *motion,
            };
            self.set_phase(State::Grasp(grasp), "at the pre-grasp pose");
        }
    }

    /// Grasp: at the cut point, close the gripper.
    pub(super) fn at_cut(&mut self, motion: &mut Motion, x_be: &Isometry3<f64>) {
        if self.reached(motion, x_be, "the cut point", self.near()) {
            let wait = ToolWait {
                motion: *motion,
                sent: false,
            };
            self.set_phase(State::CloseGripper(wait), "at the cut point");
        }
    }

    /// Lift: clear of the vine, to the container.
    pub(super) fn lifted(&mut self, motion: &mut Motion, x_be: &Isometry3<f64>) {
        if self.reached(motion, x_be, "the lift pose", self.near()) {
            let place = self.move_to(x_be, self.config.drop_pose);
            self.set_phase(State::Place(place), "the bunch is clear");
        }
    }

    /// Place: over the container, open the gripper.
    pub(super) fn over_container(
        &mut self,
        motion: &mut Motion,
        x_be: &Isometry3<f64>,
        tool: &mut Option<ToolCommand>,
    ) {
        // Over the container only the position matters, and loosely.
        let tolerance = (self.config.drop_tolerance_m, std::f64::consts::PI);
        if self.reached(motion, x_be, "the container", tolerance) {
            *tool = Some(ToolCommand::OpenGripper);
            let releasing = Releasing {
                motion: *motion,
                since_s: self.now,
            };
            self.set_phase(State::Release(releasing), "above the container");
        }
    }

    /// Retreat: back home, look for the next bunch.
    pub(super) fn home_again(&mut self, motion: &mut Motion, x_be: &Isometry3<f64>) {
        if self.reached(motion, x_be, "the starting pose", self.near()) {
            self.next_bunch(x_be, "back at the starting pose");
        }
    }

    /// A waypoint's tolerance, m and rad.
    fn near(&self) -> (f64, f64) {
        (
            self.config.arrival_tolerance_m,
            self.config.arrival_tolerance_rad,
        )
    }

    /// A fresh trajectory from `from` to `to`, starting now.
    pub(super) fn move_to(&self, from: &Isometry3<f64>, to: Isometry3<f64>) -> Motion {
        Motion::plan(&self.config, from, to, self.now)
    }

    /// Whether the waypoint `what` is reached. The workspace check found it reachable,
    /// so a TCP stuck short of it is held back (a leaf, the bunch): said, and the
    /// harvest goes on from where the tool is — the camera, the gripper or the
    /// container then tells whether that was good enough.
    fn reached(
        &mut self,
        motion: &mut Motion,
        x_be: &Isometry3<f64>,
        what: &str,
        tolerance: (f64, f64),
    ) -> bool {
        match motion.arrival(&self.config, x_be, self.now, tolerance) {
            Arrival::There => true,
            Arrival::OnTheWay => false,
            Arrival::Short => {
                // Again from the measured pose, to the same end.
                let replans = motion.replans + 1;
                *motion = Motion {
                    replans,
                    ..self.move_to(x_be, motion.segment.to)
                };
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
