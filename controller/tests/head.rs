//! The head as a second commanded chain: its pointing converges, its joint-limit CBFs
//! hold whatever it is asked to look at, its camera pose is the whole chain's, and the
//! supervisor's look round turns it, queries only once it has settled, and searches.

mod common;

use common::{right_arm, robot_urdf, Rng};
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use vinebench_controller::gaze::HeadSearchConfig;
use vinebench_controller::head::{gaze_error_rad, HeadConfig, HeadController, HeadView};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::Wrench;
use vinebench_controller::supervisor::{
    BunchId, Detection, EventKind, Observation, PerceptionAnswer, PerceptionRequest, Phase,
    Supervisor, SupervisorConfig,
};

const TS: f64 = 0.01;
const GAMMA: f64 = 20.0;
const MARGIN: f64 = 1e-3;

fn head_spec() -> ChainSpec {
    ChainSpec {
        base_link: "torso_yaw_link".into(),
        tip_link: "head_camera".into(),
        joints: vec!["head_pan_joint".into(), "head_tilt_joint".into()],
    }
}

fn head_model() -> RobotModel {
    RobotModel::from_urdf_file(robot_urdf(), &head_spec()).unwrap()
}

fn head(config: &HeadConfig) -> HeadController {
    HeadController::new(&right_arm(), head_model(), config, GAMMA, TS, MARGIN).unwrap()
}

/// Runs the head towards `gaze` for `seconds`, integrating its command like the plant
/// (clamped to the limits): the final joints, the last output's error and settledness,
/// and the worst breach of the commanded box or of the limits seen on the way.
struct Run {
    q: DVector<f64>,
    error_rad: Option<f64>,
    settled: bool,
    worst_limit_breach: f64,
    worst_speed_ratio: f64,
}

fn run(
    head: &mut HeadController,
    arm_q: &DVector<f64>,
    mut q: DVector<f64>,
    gaze: Option<Vector3<f64>>,
    seconds: f64,
    max_speed_rad_s: f64,
) -> Run {
    let arm = right_arm();
    let kinematics = Kinematics::new(&arm, arm_q).unwrap();
    let limits = head.model().limits().to_vec();
    let (mut worst_limit_breach, mut worst_speed_ratio) = (f64::NEG_INFINITY, 0.0_f64);
    let mut last = None;
    for _ in 0..(seconds / TS).round() as usize {
        let out = head.tick(&arm, &kinematics, &q, gaze.as_ref()).unwrap();
        assert!(out.hqp_ok);
        for (i, l) in limits.iter().enumerate() {
            let v = out.qdot[i];
            let cap = l.velocity_max.min(max_speed_rad_s);
            worst_speed_ratio = worst_speed_ratio.max(v.abs() / cap);
            q[i] += v * TS;
            worst_limit_breach = worst_limit_breach
                .max(l.position_min - q[i])
                .max(q[i] - l.position_max);
        }
        last = Some(out);
    }
    let last = last.unwrap();
    Run {
        q,
        error_rad: last.gaze_error_rad,
        settled: last.view.settled,
        worst_limit_breach,
        worst_speed_ratio,
    }
}

/// A random torso posture (lift and yaw), the arm at zero.
fn arm_posture(rng: &mut Rng) -> DVector<f64> {
    let mut q = DVector::zeros(9);
    q[0] = rng.uniform(0.0, 0.35);
    q[1] = rng.uniform(-1.0, 1.0);
    q
}

#[test]
fn the_head_turns_its_camera_onto_any_point_inside_its_range() {
    let config = HeadConfig::default();
    let mut rng = Rng(12);
    let arm = right_arm();
    let model = head_model();
    for trial in 0..20 {
        let arm_q = arm_posture(&mut rng);
        let kinematics = Kinematics::new(&arm, &arm_q).unwrap();
        let mut h = head(&config);
        // A point the camera sees dead centre at some head posture well inside the range.
        let aim = DVector::from_vec(vec![rng.uniform(-1.1, 1.1), rng.uniform(-0.9, 0.6)]);
        let camera = h.camera_pose(&arm, &kinematics, &aim).unwrap();
        let gaze = camera * nalgebra::Point3::new(0.0, 0.0, rng.uniform(0.6, 2.5));
        let start = rng.config(&model);
        let r = run(&mut h, &arm_q, start, Some(gaze.coords), 3.0, 1.0);
        let error = r.error_rad.unwrap();
        assert!(
            error <= config.on_target_rad && r.settled,
            "trial {trial}: gaze error {error:.4} rad after 3 s (aim {aim:?}, reached {:?})",
            r.q
        );
        assert!(r.worst_speed_ratio <= 1.0 + 1e-9, "trial {trial}: too fast");
    }
}

#[test]
fn the_head_keeps_its_joint_limits_whatever_it_is_asked_to_look_at() {
    let config = HeadConfig::default();
    let mut rng = Rng(7);
    let model = head_model();
    for trial in 0..30 {
        let arm_q = arm_posture(&mut rng);
        let mut h = head(&config);
        // Anywhere around the robot: behind it, straight above, at the floor.
        let gaze = Vector3::new(
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(-1.0, 4.0),
        );
        let start = rng.config(&model);
        let r = run(&mut h, &arm_q, start, Some(gaze), 4.0, 1.0);
        assert!(
            r.worst_limit_breach <= -MARGIN + 1e-9,
            "trial {trial}: a head joint came {:.2e} past its margin",
            r.worst_limit_breach + MARGIN
        );
        assert!(r.worst_speed_ratio <= 1.0 + 1e-9, "trial {trial}: too fast");
        // On target, or stopped at a limit: either way it says it has settled.
        assert!(
            r.settled,
            "trial {trial}: not settled after 4 s at {:?}",
            r.q
        );
    }
}

#[test]
fn a_target_beyond_the_pan_range_stops_the_head_at_its_limit_off_target() {
    let config = HeadConfig::default();
    let mut h = head(&config);
    let arm_q = DVector::zeros(9);
    // Straight behind the robot's head, level with it.
    let behind = Vector3::new(-3.0, -0.2, 1.7);
    let r = run(&mut h, &arm_q, DVector::zeros(2), Some(behind), 5.0, 1.0);
    let pan_max = head_model().limits()[0].position_max;
    let pan_min = head_model().limits()[0].position_min;
    let at_limit = (r.q[0] - (pan_min + MARGIN))
        .abs()
        .min((r.q[0] - (pan_max - MARGIN)).abs());
    assert!(at_limit < 0.01, "pan {:.3} is not at a limit", r.q[0]);
    assert!(r.error_rad.unwrap() > 1.0 && r.settled);
}

#[test]
fn a_slow_head_far_from_its_target_and_its_limits_has_not_settled() {
    // A low gain turns slower than `settled_speed_rad_s` from the first tick: that is
    // not a head a limit holds, and it must not count as settled.
    let config = HeadConfig {
        gain_per_s: 0.01,
        ..HeadConfig::default()
    };
    let mut h = head(&config);
    let arm = right_arm();
    let kinematics = Kinematics::new(&arm, &DVector::zeros(9)).unwrap();
    let q = DVector::zeros(2);
    let camera = h.camera_pose(&arm, &kinematics, &q).unwrap();
    let aside = camera * nalgebra::Point3::new(0.6, 0.0, 1.0);
    let out = h.tick(&arm, &kinematics, &q, Some(&aside.coords)).unwrap();
    assert!(out.qdot.amax() < config.settled_speed_rad_s);
    assert!(out.gaze_error_rad.unwrap() > 0.4);
    assert!(!out.view.settled);
    // Next to a limit but turning away from it (the target lies the other way): the
    // limit does not hold it either.
    let pan = head_model().limits()[0];
    // At the upper (left) limit the target is to the right; at the lower, to the left.
    for (q_pan, right_m) in [
        (pan.position_max - MARGIN, 0.6),
        (pan.position_min + MARGIN, -0.6),
    ] {
        let q = DVector::from_vec(vec![q_pan, 0.0]);
        let camera = h.camera_pose(&arm, &kinematics, &q).unwrap();
        let away = camera * nalgebra::Point3::new(right_m, 0.0, 1.0);
        let out = h.tick(&arm, &kinematics, &q, Some(&away.coords)).unwrap();
        assert!(
            out.qdot[0] * right_m < 0.0,
            "pan at {q_pan} should turn away from its limit"
        );
        assert!(!out.view.settled, "pan at {q_pan}");
    }
}

#[test]
fn with_no_gaze_the_head_holds_still() {
    let mut h = head(&HeadConfig::default());
    let arm = right_arm();
    let kinematics = Kinematics::new(&arm, &DVector::zeros(9)).unwrap();
    let q = DVector::from_vec(vec![0.3, 0.2]);
    let out = h.tick(&arm, &kinematics, &q, None).unwrap();
    assert_eq!(out.qdot, DVector::zeros(2));
    assert!(out.view.settled && out.gaze_error_rad.is_none());
}

#[test]
fn the_head_camera_pose_is_the_whole_chains_from_the_base() {
    // The mount from the arm's kinematics times the head's own: the same as one chain
    // from the base through the torso and the head.
    let whole = RobotModel::from_urdf_file(
        robot_urdf(),
        &ChainSpec {
            base_link: "base_link".into(),
            tip_link: "head_camera".into(),
            joints: vec![
                "torso_lift_joint".into(),
                "torso_yaw_joint".into(),
                "head_pan_joint".into(),
                "head_tilt_joint".into(),
            ],
        },
    )
    .unwrap();
    let arm = right_arm();
    let h = head(&HeadConfig::default());
    let mut rng = Rng(3);
    for _ in 0..20 {
        let arm_q = rng.config(&arm);
        let head_q = rng.config(&head_model());
        let kinematics = Kinematics::new(&arm, &arm_q).unwrap();
        let split = h.camera_pose(&arm, &kinematics, &head_q).unwrap();
        let q = DVector::from_vec(vec![arm_q[0], arm_q[1], head_q[0], head_q[1]]);
        let one = *Kinematics::new(&whole, &q).unwrap().x_be();
        let d = split.inverse() * one;
        assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-12);
    }
}

#[test]
fn a_head_whose_mount_is_not_on_the_arm_chain_is_refused() {
    let mut spec = head_spec();
    spec.base_link = "head_pan_link".into();
    spec.joints = vec!["head_tilt_joint".into()];
    let model = RobotModel::from_urdf_file(robot_urdf(), &spec).unwrap();
    let e = HeadController::new(
        &right_arm(),
        model,
        &HeadConfig::default(),
        GAMMA,
        TS,
        MARGIN,
    )
    .err()
    .expect("head_pan_link moves with the head, not with the arm");
    assert!(e.to_string().contains("head_pan_link"), "{e}");
}

#[test]
fn bad_head_parameters_are_named() {
    let config = HeadConfig {
        on_target_rad: -1.0,
        ..HeadConfig::default()
    };
    let e = HeadController::new(&right_arm(), head_model(), &config, GAMMA, TS, MARGIN)
        .err()
        .unwrap();
    assert!(e.to_string().contains("head.on_target_rad"), "{e}");
}

/// A world for the supervisor's look round: a head that settles `settle_ticks` after
/// each new gaze, pointing exactly at it, and a head camera that detects each bunch
/// within `half_fov_rad` of its optical axis.
struct LookWorld {
    bunches: Vec<Vector3<f64>>,
    half_fov_rad: f64,
    settle_ticks: u32,
    camera_origin_b: Vector3<f64>,
}

/// Where the head camera sits in the look-round tests (B).
const HEAD_ORIGIN_B: Vector3<f64> = Vector3::new(-0.15, 0.0, 1.75);

impl LookWorld {
    /// Bunches at `offsets` from the head camera, a ±0.6 rad view, a head that settles
    /// `settle_ticks` after each new gaze.
    fn new(offsets: &[Vector3<f64>], settle_ticks: u32) -> Self {
        Self {
            bunches: offsets.iter().map(|o| HEAD_ORIGIN_B + o).collect(),
            half_fov_rad: 0.6,
            settle_ticks,
            camera_origin_b: HEAD_ORIGIN_B,
        }
    }

    fn camera_looking_at(&self, point: &Vector3<f64>) -> Isometry3<f64> {
        let z = (point - self.camera_origin_b).normalize();
        let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &z).unwrap();
        Isometry3::from_parts(Translation3::from(self.camera_origin_b), rotation)
    }

    fn detect(&self, camera: &Isometry3<f64>) -> Vec<Detection> {
        self.bunches
            .iter()
            .enumerate()
            .filter(|(_, p)| gaze_error_rad(camera, p) <= self.half_fov_rad)
            .map(|(i, p)| Detection {
                bunch: BunchId(i),
                position: *p,
            })
            .collect()
    }
}

/// Runs the supervisor from t = 0 until it leaves Detect (or `max_s`): the head
/// events, how many head queries came before the head settled, and the phase.
fn look_round(
    world: &LookWorld,
    config: SupervisorConfig,
    max_s: f64,
) -> (Vec<EventKind>, u32, Phase) {
    let mut sup = Supervisor::new(config);
    let start_gaze = world.camera_origin_b + Vector3::new(1.0, 0.0, -0.4);
    let mut camera = world.camera_looking_at(&start_gaze);
    let mut gaze: Option<Vector3<f64>> = None;
    let mut ticks_on_gaze = 0;
    let mut answer = None;
    let mut events = Vec::new();
    let mut unsettled_queries = 0;
    let x_be = Isometry3::translation(0.3, -0.3, 1.2);
    for k in 0..(max_s / TS) as usize {
        let settled = ticks_on_gaze >= world.settle_ticks;
        let obs = Observation {
            time_s: k as f64 * TS,
            x_be,
            wrench: Wrench::zeros(),
            button: false,
            operator_offset: None,
            operator_reanchored: false,
            perception: answer.take(),
            tool: None,
            head: Some(HeadView {
                camera_b: camera,
                settled,
            }),
        };
        let d = sup.step(&obs);
        events.extend(
            d.events
                .into_iter()
                .map(|e| e.kind)
                .filter(|k| matches!(k, EventKind::HeadView { .. })),
        );
        if d.phase != Phase::Detect {
            return (events, unsettled_queries, d.phase);
        }
        if d.perception == Some(PerceptionRequest::Head) {
            // Settled on the gaze it asks for now: a gaze that changed this very tick
            // has not been reached, whatever the head reported for the last one.
            if !settled || d.gaze != gaze {
                unsettled_queries += 1;
            }
            answer = Some(PerceptionAnswer::Head(world.detect(&camera)));
        }
        // The head: a new gaze point restarts its settling; it then points there.
        if d.gaze != gaze {
            gaze = d.gaze;
            ticks_on_gaze = 0;
        }
        ticks_on_gaze += 1;
        if let (Some(g), true) = (gaze, ticks_on_gaze >= world.settle_ticks) {
            camera = world.camera_looking_at(&g);
        }
    }
    (events, unsettled_queries, sup.phase())
}

fn looks(events: &[EventKind]) -> Vec<(String, Vec<usize>)> {
    events
        .iter()
        .filter_map(|e| match e {
            EventKind::HeadView { look, seen, .. } => {
                Some((look.to_string(), seen.iter().map(|b| b.0).collect()))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn the_head_searches_for_a_bunch_outside_its_first_view_then_centres_it() {
    // 60° to the right of straight ahead, below the head.
    let world = LookWorld::new(&[0.8 * Vector3::new(0.5, -0.866, -0.5)], 30);
    let (events, unsettled, phase) = look_round(&world, SupervisorConfig::default(), 60.0);
    assert_eq!(phase, Phase::ApproachView);
    assert_eq!(unsettled, 0, "a head query before the head settled");
    let seen = looks(&events);
    // Here and straight ahead see nothing; the search goes on until a direction sees
    // the bunch, stops there, and the head turns to the bunch itself.
    assert_eq!(seen.first(), Some(&("where it points".to_string(), vec![])));
    let found = seen.iter().position(|(_, s)| s == &vec![0]).unwrap();
    assert!(seen[..found].iter().all(|(_, s)| s.is_empty()));
    assert!(seen[found].0.starts_with("search direction"));
    assert_eq!(seen[found + 1..], [("at bunch 0".to_string(), vec![0])]);
}

#[test]
fn a_head_that_sees_nothing_anywhere_ends_the_round_after_the_whole_search() {
    let world = LookWorld::new(&[], 5);
    let config = SupervisorConfig::default();
    let directions = config.head.search.len();
    let (events, unsettled, phase) = look_round(&world, config, 120.0);
    assert_eq!(phase, Phase::Done);
    assert_eq!(unsettled, 0);
    assert_eq!(looks(&events).len(), 1 + directions);
    let counts: Vec<u32> = events
        .iter()
        .filter_map(|e| match e {
            EventKind::HeadView { count, .. } => Some(*count),
            _ => None,
        })
        .collect();
    assert_eq!(counts, (1..=1 + directions as u32).collect::<Vec<_>>());
}

#[test]
fn max_looks_bounds_a_round() {
    let world = LookWorld::new(&[], 5);
    let config = SupervisorConfig {
        head: HeadSearchConfig {
            max_looks: 3,
            ..HeadSearchConfig::default()
        },
        ..SupervisorConfig::default()
    };
    let (events, _, phase) = look_round(&world, config, 120.0);
    assert_eq!(phase, Phase::Done);
    assert_eq!(looks(&events).len(), 3);
}

#[test]
fn a_head_that_never_settles_is_queried_at_the_settle_timeout() {
    let world = LookWorld::new(&[Vector3::new(0.8, -0.2, -0.4)], u32::MAX);
    let (events, unsettled, phase) = look_round(&world, SupervisorConfig::default(), 60.0);
    // It sees the bunch where it points; the turn to the bunch never settles, so that
    // query waits the timeout, and the harvest goes on.
    assert_eq!(phase, Phase::ApproachView);
    assert_eq!(
        looks(&events),
        [
            ("where it points".to_string(), vec![0]),
            ("at bunch 0".to_string(), vec![0])
        ]
    );
    assert_eq!(unsettled, 2);
}

#[test]
fn without_centring_the_first_view_that_sees_a_bunch_ends_the_round() {
    let world = LookWorld::new(&[Vector3::new(0.8, -0.2, -0.4)], 5);
    let config = SupervisorConfig {
        head: HeadSearchConfig {
            centre_detections: false,
            ..HeadSearchConfig::default()
        },
        ..SupervisorConfig::default()
    };
    let (events, _, phase) = look_round(&world, config, 60.0);
    assert_eq!(phase, Phase::ApproachView);
    assert_eq!(looks(&events), [("where it points".to_string(), vec![0])]);
}
