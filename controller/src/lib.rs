//! # vinebench-controller
//!
//! The on-board half of vinebench: everything the paper's robot would run to turn task
//! references into joint velocities. It knows nothing about simulation or logging.
//!
//! * [`model`] — an immutable serial-chain model cut from any URDF.
//! * [`kinematics`] — forward kinematics and the 6×n geometric Jacobian `j_be`
//!   (twist of the TCP E in the base B, rows `[v; ω]`), the paper's eq. (2).
//! * [`hqp`] — the strict-priority cascade of eq. (3), every level solved by an exact
//!   active-set method (no general QP solver in the tick; Clarabel only as the
//!   reference the tests compare against).
//! * [`tasks`] — level 1 (joint-limit CBFs ∩ velocity limits), admittance (eq. 12 with
//!   corrected signs), hand-guiding (eq. 14–15), teleoperation position, wrist-camera
//!   centring and posture.
//! * [`head`] — the head as a second commanded chain: its joint-limit CBFs and the
//!   pointing of the head camera at a gaze point.
//! * [`gaze`] — where the head looks while the supervisor looks for bunches.
//! * [`ft`] — wrist F/T compensation (tool and bunch payload) to the external wrench at E.
//! * [`operator_pose`] — a third AHRS on the operator's hand IMU; the hand's turn and
//!   the elbow's swivel since t0.
//! * [`teleop_pose`] — orientation and swivel teleoperation: its config, references
//!   and levels.
//! * [`ahrs`] — attitude and heading of one 9-axis IMU (complementary filter).
//! * [`imu_arm`] — the operator's wrist position from two IMUs' AHRS (eq. 13).
//! * [`supervisor`] — the A/T/G state machine of the paper's Fig. 2 and the harvest phases.
//! * [`trajectory`] — minimum-jerk / slerp segments giving x^d, v^d, a^d.
//! * [`tick`] — the paper's control tick (kinematics → stack → solve) in one call.
//! * [`onboard`] — the whole on-board side of one tick: [`onboard::Sensors`] in, a
//!   joint-velocity command, tool and perception requests out.
//! * [`messages`] — the boundary's plain data: [`messages::Sensors`], perception and
//!   tool requests and answers, bunch ids, the mode, the phase and the events.
//! * [`params`] — range checks of parameter structs, naming the offending key.
//!
//! Units are SI; frames follow docs/ARCHITECTURE.md: W world, B robot base, E TCP, S F/T sensor,
//! C wrist camera (optical: z forward, x right, y down).

#![warn(missing_docs)]

pub mod ahrs;
pub mod error;
pub mod ft;
pub mod gaze;
pub mod head;
pub mod hqp;
pub mod imu_arm;
pub mod kinematics;
pub mod linalg;
pub mod messages;
pub mod model;
pub mod onboard;
pub mod operator_pose;
pub mod params;
pub mod payload;
pub mod spatial;
pub mod supervisor;
pub mod tasks;
pub mod teleop_pose;
pub mod tick;
pub mod trajectory;

pub use error::{ControllerError, Result};
