//! The operator's hand on the tool during hand-guiding: it pulls the grip point toward a
//! target like a spring-damper, with a bounded, human-like force and reaction lag, and
//! turns the tool upright as it goes, as a person holding scissors to a hanging stem
//! does (the blades must cross the stem: the tool's up axis along it).
//!
//! `f_wanted = sat(k (target − p) − c v, F_max)`,
//! `τ_wanted = sat(k_r (u × ẑ) − c_r ω, τ_max)` for the tool's up axis u and the
//! vertical ẑ (the heading about the vertical is left as it is); both follow with a
//! first-order lag τ (human neuromuscular bandwidth ≈ 1.5 Hz for τ = 0.1 s).
//!
//! A person does not push a tool that does not move for ever ([`GuideEffort`]): after
//! `stuck_s` without it moving `stuck_m` (or turning `stuck_rad`) they pull it toward a
//! via point `detour_m` aside instead (up, or sideways when the pull is vertical), and
//! back toward the target once it got there or stopped; when the detour does not move
//! it either, or the target stalls again after `max_detours` detours, they let go.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// How the operator's hand pulls (human-like defaults).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Spring toward the target, N/m (default 300).
    pub stiffness_n_m: f64,
    /// Damping, N·s/m (default 40).
    pub damping_ns_m: f64,
    /// Largest force, N (default 30).
    pub max_force_n: f64,
    /// Reaction lag of the applied force and torque, s (default 0.1).
    pub lag_s: f64,
    /// Spring turning the tool's up axis to the vertical, N·m/rad (default 6; 0: the
    /// hand does not turn the tool, and lets go of it whatever its tilt).
    pub turn_stiffness_nm_rad: f64,
    /// Damping of the tool's turning, N·m·s/rad (default 0.5).
    pub turn_damping_nms_rad: f64,
    /// Largest torque of the wrist, N·m (default 4: a comfortable grip, well under
    /// the 8–10 N·m a wrist can give).
    pub max_torque_nm: f64,
    /// A person stops pushing one way after this long without the tool moving, s
    /// (default 5: a few seconds of a firm push, then they conclude it is stuck).
    pub stuck_s: f64,
    /// The tool counts as moving once it is this far from where it was, m (default
    /// 0.01: what a person sees of a tool in their hand).
    pub stuck_m: f64,
    /// ... or turned this much, rad (default 0.05).
    pub stuck_rad: f64,
    /// How far aside the via point of another try lies, m (default 0.10).
    pub detour_m: f64,
    /// Other tries per hand-guiding episode before the person lets go (default 1).
    pub max_detours: u32,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            stiffness_n_m: 300.0,
            damping_ns_m: 40.0,
            max_force_n: 30.0,
            lag_s: 0.1,
            turn_stiffness_nm_rad: 6.0,
            turn_damping_nms_rad: 0.5,
            max_torque_nm: 4.0,
            stuck_s: 5.0,
            stuck_m: 0.01,
            stuck_rad: 0.05,
            detour_m: 0.10,
            max_detours: 1,
        }
    }
}

impl HandParams {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.positive("stiffness_n_m", self.stiffness_n_m);
        c.non_negative("damping_ns_m", self.damping_ns_m);
        c.positive("max_force_n", self.max_force_n);
        c.non_negative("lag_s", self.lag_s);
        c.non_negative("turn_stiffness_nm_rad", self.turn_stiffness_nm_rad);
        c.non_negative("turn_damping_nms_rad", self.turn_damping_nms_rad);
        c.non_negative("max_torque_nm", self.max_torque_nm);
        c.positive("stuck_s", self.stuck_s);
        c.positive("stuck_m", self.stuck_m);
        c.positive("stuck_rad", self.stuck_rad);
        c.positive("detour_m", self.detour_m);
        c.finish()
    }
}

/// A hand pulling the tool toward a target.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    /// Where the hand wants the grip point, W, m.
    pub target_w: Vector3<f64>,
    /// How it pulls.
    pub params: HandParams,
    /// The tool's up axis (along the stem while harvesting), in the grip frame, unit.
    up_e: Vector3<f64>,
    applied: Vector3<f64>,
    applied_torque: Vector3<f64>,
}

/// What a spring-damper wants, bounded: sat(k e − c rate, max).
fn pull(error: Vector3<f64>, rate: &Vector3<f64>, k: f64, c: f64, max: f64) -> Vector3<f64> {
    let wanted = error * k - rate * c;
    let n = wanted.norm();
    if n > max {
        wanted * (max / n)
    } else {
        wanted
    }
}

/// `applied` moved toward `wanted` with a first-order lag `lag_s` over a step of `dt_s`.
fn lagged(lag_s: f64, applied: &mut Vector3<f64>, wanted: Vector3<f64>, dt_s: f64) -> Vector3<f64> {
    let alpha = if lag_s > 0.0 {
        (dt_s / lag_s).min(1.0)
    } else {
        1.0
    };
    *applied += (wanted - *applied) * alpha;
    *applied
}

impl Hand {
    /// A hand pulling toward `target_w` and turning the tool's `up_e` axis (in the grip
    /// frame) to the vertical.
    pub fn new(target_w: Vector3<f64>, params: &HandParams, up_e: Vector3<f64>) -> Self {
        Self {
            target_w,
            params: *params,
            up_e: up_e.normalize(),
            applied: Vector3::zeros(),
            applied_torque: Vector3::zeros(),
        }
    }

    /// Whether the hand turns the tool upright (and waits for it to be).
    pub fn turns(&self) -> bool {
        self.params.turn_stiffness_nm_rad > 0.0
    }

    /// The angle between the tool's up axis and the vertical, for the grip frame's
    /// orientation `r_we`, rad.
    pub fn tilt_rad(&self, r_we: &UnitQuaternion<f64>) -> f64 {
        (r_we * self.up_e).angle(&Vector3::z())
    }

    /// The torque applied this step (W), given the grip frame's orientation and the
    /// tool's angular velocity (W).
    pub fn torque(
        &mut self,
        r_we: &UnitQuaternion<f64>,
        angular_velocity_w: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let tilt = (r_we * self.up_e).cross(&Vector3::z());
        let wanted = pull(
            tilt,
            angular_velocity_w,
            p.turn_stiffness_nm_rad,
            p.turn_damping_nms_rad,
            p.max_torque_nm,
        );
        lagged(p.lag_s, &mut self.applied_torque, wanted, dt_s)
    }

    /// The force applied this step, given the grip point's position and velocity.
    pub fn force(
        &mut self,
        point_w: &Vector3<f64>,
        velocity_w: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let error = self.target_w - point_w;
        let wanted = pull(
            error,
            velocity_w,
            p.stiffness_n_m,
            p.damping_ns_m,
            p.max_force_n,
        );
        lagged(p.lag_s, &mut self.applied, wanted, dt_s)
    }

    /// The force being applied now.
    pub fn applied(&self) -> Vector3<f64> {
        self.applied
    }
}

/// Where the person pulls the tool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pull {
    /// Toward the target.
    Target,
    /// Toward a via point (W, m): another direction.
    Via(Vector3<f64>),
    /// Nowhere: they let go.
    LetGo,
}

/// A person's persistence in one hand-guiding episode: whether the tool follows, and
/// what they do when it does not (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct GuideEffort {
    params: HandParams,
    pull: Pull,
    /// When the tool last moved, and where it was then (W).
    since_s: f64,
    at: Isometry3<f64>,
    /// Whether the tool moved since the current pull began.
    moved: bool,
    detours: u32,
}

impl GuideEffort {
    /// The start of an episode at `t`, with the tool at `tcp` (W).
    pub fn new(t: f64, tcp: &Isometry3<f64>, params: &HandParams) -> Self {
        Self {
            params: *params,
            pull: Pull::Target,
            since_s: t,
            at: *tcp,
            moved: false,
            detours: 0,
        }
    }

    /// What the person pulls toward now.
    pub fn pull(&self) -> Pull {
        self.pull
    }

    /// Detours tried so far.
    pub fn detours(&self) -> u32 {
        self.detours
    }

    /// One look at the tool at `t` (its pose `tcp`, W) while pulling toward `target_w`:
    /// the point the hand pulls toward now, or none once the person has let go.
    pub fn update(
        &mut self,
        t: f64,
        tcp: &Isometry3<f64>,
        target_w: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        let p = self.params;
        let here = tcp.translation.vector;
        let moved_m = (here - self.at.translation.vector).norm();
        if moved_m > p.stuck_m || self.at.rotation.angle_to(&tcp.rotation) > p.stuck_rad {
            self.still_from(t, tcp);
            self.moved = true;
        }
        if let Pull::Via(via) = self.pull {
            if (via - here).norm() <= p.stuck_m {
                // There: back toward the target from here.
                self.begin(Pull::Target, t, tcp);
            }
        }
        if t - self.since_s >= p.stuck_s {
            let next = match self.pull {
                Pull::Target if self.detours < p.max_detours => {
                    self.detours += 1;
                    Pull::Via(here + detour_direction(&(target_w - here)) * p.detour_m)
                }
                // The detour moved the tool, then it stopped short: try the target
                // from where it is.
                Pull::Via(_) if self.moved => Pull::Target,
                _ => Pull::LetGo,
            };
            self.begin(next, t, tcp);
        }
        match self.pull {
            Pull::Target => Some(*target_w),
            Pull::Via(via) => Some(via),
            Pull::LetGo => None,
        }
    }

    fn still_from(&mut self, t: f64, tcp: &Isometry3<f64>) {
        self.since_s = t;
        self.at = *tcp;
    }

    fn begin(&mut self, pull: Pull, t: f64, tcp: &Isometry3<f64>) {
        self.pull = pull;
        self.moved = false;
        self.still_from(t, tcp);
    }
}

/// Another way for a pull along `toward` (W): up, across it; sideways (horizontal,
/// across it) when the pull is nearly vertical.
fn detour_direction(toward: &Vector3<f64>) -> Vector3<f64> {
    let up = Vector3::z();
    let Some(d) = toward.try_normalize(1e-9) else {
        return up;
    };
    if d.dot(&up).abs() > 0.9 {
        up.cross(&d).try_normalize(1e-9).unwrap_or_else(Vector3::x)
    } else {
        (up - d * d.dot(&up)).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tool that does not move: after `stuck_s` the person pulls toward a via point
    /// 10 cm up; when that does not move it either, after `stuck_s` more, they let go.
    /// A tool that follows is pulled to the target all along; a detour that moves the
    /// tool ends at the via point, and the target is pulled again.
    #[test]
    fn a_person_tries_another_way_then_lets_go_of_a_tool_that_does_not_move() {
        let params = HandParams::default();
        let target = Vector3::new(1.0, 0.0, 1.0);
        let stuck = Isometry3::translation(0.5, 0.0, 1.0);
        let mut effort = GuideEffort::new(0.0, &stuck, &params);
        let mut pulls = Vec::new();
        for k in 0..1200 {
            let t = k as f64 * 0.01;
            pulls.push((t, effort.update(t, &stuck, &target)));
        }
        let at = |t: f64| pulls[(t / 0.01).round() as usize].1;
        assert_eq!(at(4.9), Some(target), "pushes for 5 s");
        let via = Vector3::new(0.5, 0.0, 1.1);
        assert!(
            at(5.1).is_some_and(|p| (p - via).norm() < 1e-12),
            "{:?}",
            at(5.1)
        );
        assert!(at(9.9).is_some_and(|p| (p - via).norm() < 1e-12));
        assert_eq!(at(10.1), None, "lets go after the detour did not move it");
        assert_eq!(at(11.9), None, "and does not take hold again");
        assert_eq!(effort.pull(), Pull::LetGo);

        // A tool that follows (1 cm every 0.2 s) is pulled to the target throughout.
        let mut effort = GuideEffort::new(0.0, &stuck, &params);
        for k in 0..2000 {
            let t = k as f64 * 0.01;
            let tcp = Isometry3::translation(0.5 + 0.05 * t, 0.0, 1.0);
            assert_eq!(effort.update(t, &tcp, &target), Some(target), "at {t} s");
        }

        // Stuck toward the target, free upward: the detour reaches the via point and
        // the person pulls to the target again; stuck once more with no detour left,
        // they let go 5 s later.
        let mut effort = GuideEffort::new(0.0, &stuck, &params);
        let mut tcp = stuck;
        let mut let_go_s = None;
        for k in 0..3000 {
            let t = k as f64 * 0.01;
            match effort.update(t, &tcp, &target) {
                Some(p) if p != target => {
                    // Only the upward pull moves it, 5 cm/s.
                    let step = (p - tcp.translation.vector).cap_magnitude(0.0005);
                    tcp.translation.vector += step;
                }
                Some(_) => {}
                None => {
                    let_go_s.get_or_insert(t);
                }
            }
        }
        assert_eq!(effort.detours(), 1);
        assert!(
            (tcp.translation.z - 1.09).abs() < 0.002,
            "{}",
            tcp.translation
        );
        // 5 s stuck, ≈ 1.8 s up to within 1 cm of the via point, 5 s stuck again.
        let let_go_s = let_go_s.expect("lets go");
        assert!((let_go_s - 11.8).abs() < 0.05, "let go at {let_go_s} s");
    }

    /// The wrist turns a tilted tool back upright, with a bounded torque, and leaves an
    /// upright one (and its heading about the vertical) alone.
    #[test]
    fn the_hand_turns_the_tool_upright_with_a_bounded_torque() {
        let params = HandParams {
            lag_s: 0.0,
            ..HandParams::default()
        };
        let mut hand = Hand::new(Vector3::zeros(), &params, Vector3::y());
        // Grip frame with its y axis up: upright, whatever the heading.
        let upright =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0) * upright;
        for r in [upright, turned] {
            assert!(hand.tilt_rad(&r) < 1e-12);
            assert!(hand.torque(&r, &Vector3::zeros(), 0.01).norm() < 1e-12);
        }
        // Tilted 0.3 rad about x: the torque turns it back (about −x), k_r sin 0.3.
        let tilted = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3) * upright;
        assert!((hand.tilt_rad(&tilted) - 0.3).abs() < 1e-12);
        let torque = hand.torque(&tilted, &Vector3::zeros(), 0.01);
        let expected = -6.0 * 0.3f64.sin();
        assert!(
            (torque - Vector3::new(expected, 0.0, 0.0)).norm() < 1e-12,
            "{torque}"
        );
        // Tilted a radian and a half: the wrist gives at most its 4 N·m.
        let far = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1.5) * upright;
        assert!((hand.torque(&far, &Vector3::zeros(), 0.01).norm() - 4.0).abs() < 1e-12);
        // Turning toward upright is damped.
        let damped = hand.torque(&tilted, &Vector3::new(-1.0, 0.0, 0.0), 0.01);
        assert!((damped.x - (expected + 0.5)).abs() < 1e-12, "{damped}");
        assert!(hand.turns());
        // No turning spring: no torque at rest, and the operator does not wait for it.
        let still = HandParams {
            turn_stiffness_nm_rad: 0.0,
            ..params
        };
        let mut hand = Hand::new(Vector3::zeros(), &still, Vector3::y());
        assert!(!hand.turns());
        assert!(hand.torque(&far, &Vector3::zeros(), 0.01).norm() < 1e-12);
    }
}
