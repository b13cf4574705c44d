//! The supervisor's parameters (the scenario file's `[supervisor]`) and their range
//! checks, apart from the machine that applies them.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::gaze::HeadSearchConfig;
use crate::messages::HarvestPose;

/// Parameters of the state machine (the scenario file's `[supervisor]`; paper values
/// where it gives them). Positions are in B.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Wrist queries before hand-guiding (paper: 4).
    pub max_queries: u32,
    /// Quiet time that ends hand-guiding, s (paper: 2).
    pub release_s: f64,
    /// Force above which the operator is touching the tool, N (default 3).
    pub contact_force_n: f64,
    /// Moment above which the operator is touching the tool, N·m (default 0.5).
    pub contact_torque_nm: f64,
    /// Distance of the view pose before the bunch, m (default 0.25).
    pub view_distance_m: f64,
    /// Distance of the pre-grasp pose before the cut point, m (default 0.10).
    pub pregrasp_distance_m: f64,
    /// How far the cut bunch is lifted (and backed off), m (default 0.08).
    pub lift_m: f64,
    /// Height of the cut point above the head camera's bunch estimate, m (default 0.11).
    pub peduncle_above_cluster_m: f64,
    /// Tool orientation for harvesting in B. Not read from a scenario file: the bench
    /// derives it from the robot profile's harvest axes (default: vinebench's robot,
    /// E's z forward and its y up).
    #[serde(skip)]
    pub harvest_orientation: UnitQuaternion<f64>,
    /// The TCP axis that points along the approach, in E (unit). Not read from a
    /// scenario file: the robot profile's `harvest.approach_axis` (default z).
    #[serde(skip, default = "Vector3::z")]
    pub approach_axis_tcp: Vector3<f64>,
    /// Height above the container floor (`container.floor_center_m`) at which the
    /// gripper opens, m (default 0.55).
    pub drop_height_m: f64,
    /// Where the tool opens over the container (B). Not read from a scenario file: the
    /// bench computes it from the container, `drop_height_m` and `harvest_orientation`.
    #[serde(skip)]
    pub drop_pose: Isometry3<f64>,
    /// Time the opened gripper waits over the container before the bunch counts as
    /// harvested, s (default 1).
    pub open_gripper_wait_s: f64,
    /// Trajectory speed cap, m/s (default 0.15).
    pub max_speed_m_s: f64,
    /// Trajectory angular-rate cap, rad/s (default 0.6).
    pub max_rate_rad_s: f64,
    /// Shortest trajectory segment, s (default 0.5).
    pub min_segment_s: f64,
    /// Give up a bunch after this long in T without a button press, s (default 60).
    pub teleop_timeout_s: f64,
    /// Give up a bunch after this long in G without contact, s (default 60).
    pub guide_timeout_s: f64,
    /// Give up a bunch when, in G, the wrench has stayed above the contact threshold
    /// (gaps shorter than `release_s` included) this long while the TCP stayed within
    /// `guide_stall_m` and `guide_stall_rad` of where it was: someone pushes and the
    /// arm does not follow (a joint limit, a collision), s (default 8: longer than a
    /// person pushes one way before trying another, the operator model's
    /// `hand.stuck_s`, so the robot speaks before they give up).
    pub guide_stall_s: f64,
    /// ... the distance the TCP must move to count as following, m (default 0.01: a
    /// free push of `contact_force_n` moves it that far in under a second).
    pub guide_stall_m: f64,
    /// ... and the angle it must turn, rad (default 0.05: turning the tool upright
    /// counts as following).
    pub guide_stall_rad: f64,
    /// A waypoint is reached when the TCP is this close to it, m (default 0.01).
    pub arrival_tolerance_m: f64,
    /// The view pose is reached when the TCP is this close to it, m (default 0.05: the
    /// camera need not be exact, and a leaf the arm brushes may hold it back).
    pub view_tolerance_m: f64,
    /// ... and its orientation this close, rad (default 0.05).
    pub arrival_tolerance_rad: f64,
    /// The gripper opens once the TCP is this close to the drop pose, in any
    /// orientation, m (default 0.2: anywhere above the container's opening will do; the
    /// default drop pose lies beyond the arm's reach with the harvesting orientation).
    pub drop_tolerance_m: f64,
    /// Time after a trajectory's end within which the TCP should reach the waypoint, s;
    /// later it counts as held back and the harvest goes on from where it is
    /// (default 4). Counted from the end of the last re-planned trajectory.
    pub arrival_timeout_s: f64,
    /// A waypoint the TCP is not within tolerance of when its trajectory ends is
    /// re-planned from the measured pose, up to this many times, before the arrival
    /// timeout runs (default 2). With the paper's K_P = 0 the admittance tracks the
    /// reference's velocity, not its position: a contact that pushed the tool back on
    /// the way leaves it short for good unless the supervisor plans again.
    pub max_replans: u32,
    /// A harvest pose counts as reachable when the arm's inverse kinematics, inside
    /// the joint limits, gets within this of it (position error in m plus orientation
    /// error in rad; default 0.02).
    pub reach_tolerance: f64,
    /// A bunch is given up after this many grasps or cuts that missed (default 2).
    pub max_tool_misses: u32,
    /// After a grasp closed on nothing, the wrist camera is told not to take a stem
    /// whose cut point lies this close to the missed one horizontally, at any height,
    /// for the peduncle, m (default 0.02: the gripper's reach; a real detector would
    /// suppress that stem, and stems hang: from another viewpoint the same stem's cut
    /// point is estimated higher or lower on it).
    pub missed_radius_m: f64,
    /// Whether the autonomous wrist query counts toward `max_queries` (default true:
    /// the paper's experiment 2 reaches four with one autonomous and three operator
    /// queries; false counts only the queries the operator sends).
    pub count_autonomous_query: bool,
    /// How the head looks for bunches (a robot with a head chain).
    pub head: HeadSearchConfig,
}

impl SupervisorConfig {
    /// How far `pose` lies back from its point along the approach axis, m.
    pub fn back_m(&self, pose: HarvestPose) -> f64 {
        match pose {
            HarvestPose::View => self.view_distance_m,
            HarvestPose::PreGrasp => self.pregrasp_distance_m,
            HarvestPose::Cut => 0.0,
        }
    }

    /// The TCP pose (B) `back_m` before `point` along the approach axis, in the harvest
    /// orientation.
    pub fn harvest_pose(&self, point: Vector3<f64>, back_m: f64) -> Isometry3<f64> {
        let approach = self.harvest_orientation * self.approach_axis_tcp;
        Isometry3::from_parts(
            Translation3::from(point - approach * back_m),
            self.harvest_orientation,
        )
    }

    /// Range checks of every field; the error names the key.
    pub fn validate(&self) -> Result<(), crate::params::ParamError> {
        let mut c = crate::params::Checker::new();
        c.at_least("max_queries", self.max_queries.into(), 1);
        c.at_least("max_tool_misses", self.max_tool_misses.into(), 1);
        for (key, v) in [
            ("release_s", self.release_s),
            ("view_distance_m", self.view_distance_m),
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_rate_rad_s", self.max_rate_rad_s),
            ("min_segment_s", self.min_segment_s),
            ("teleop_timeout_s", self.teleop_timeout_s),
            ("guide_timeout_s", self.guide_timeout_s),
            ("guide_stall_s", self.guide_stall_s),
            ("guide_stall_m", self.guide_stall_m),
            ("guide_stall_rad", self.guide_stall_rad),
            ("arrival_tolerance_m", self.arrival_tolerance_m),
            ("arrival_tolerance_rad", self.arrival_tolerance_rad),
            ("drop_tolerance_m", self.drop_tolerance_m),
            ("view_tolerance_m", self.view_tolerance_m),
            ("reach_tolerance", self.reach_tolerance),
            ("missed_radius_m", self.missed_radius_m),
            ("arrival_timeout_s", self.arrival_timeout_s),
            ("open_gripper_wait_s", self.open_gripper_wait_s),
            ("contact_force_n", self.contact_force_n),
            ("contact_torque_nm", self.contact_torque_nm),
        ] {
            c.positive(key, v);
        }
        for (key, v) in [
            ("pregrasp_distance_m", self.pregrasp_distance_m),
            ("lift_m", self.lift_m),
        ] {
            c.non_negative(key, v);
        }
        c.finite("peduncle_above_cluster_m", &[self.peduncle_above_cluster_m]);
        c.finite("drop_height_m", &[self.drop_height_m]);
        let q = self.harvest_orientation.coords;
        c.finite("harvest_orientation", q.as_slice());
        c.nested("head", self.head.validate());
        c.finish()
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        let half_pi = std::f64::consts::FRAC_PI_2;
        Self {
            max_queries: 4,
            release_s: 2.0,
            contact_force_n: 3.0,
            contact_torque_nm: 0.5,
            view_distance_m: 0.25,
            pregrasp_distance_m: 0.10,
            lift_m: 0.08,
            peduncle_above_cluster_m: 0.11,
            harvest_orientation: UnitQuaternion::from_axis_angle(&Vector3::y_axis(), half_pi)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half_pi),
            approach_axis_tcp: Vector3::z(),
            drop_height_m: 0.55,
            drop_pose: Isometry3::from_parts(
                Translation3::new(0.2, -0.6, 0.9),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
            ),
            open_gripper_wait_s: 1.0,
            max_speed_m_s: 0.15,
            max_rate_rad_s: 0.6,
            min_segment_s: 0.5,
            teleop_timeout_s: 60.0,
            guide_timeout_s: 60.0,
            guide_stall_s: 8.0,
            guide_stall_m: 0.01,
            guide_stall_rad: 0.05,
            arrival_tolerance_m: 0.01,
            arrival_tolerance_rad: 0.05,
            drop_tolerance_m: 0.2,
            view_tolerance_m: 0.05,
            arrival_timeout_s: 4.0,
            max_replans: 2,
            count_autonomous_query: true,
            max_tool_misses: 2,
            missed_radius_m: 0.02,
            reach_tolerance: 0.02,
            head: HeadSearchConfig::default(),
        }
    }
}
