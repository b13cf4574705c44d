//! The supervisor (paper Fig. 2) driven by a scripted world: a clear view is harvested
//! in A alone; an occluded peduncle goes A → T → A after button presses; four failed
//! queries go to G and, once the operator lets go for 2 s, A resumes at "close
//! gripper"; no bunch, an idle operator and several bunches are handled; every
//! transition carries a reason.

use nalgebra::{Isometry3, Vector3};
use vinebench_controller::messages::{HarvestPose, JointAtLimit, LimitSide};
use vinebench_controller::spatial::Wrench;
use vinebench_controller::supervisor::*;

const TS: f64 = 0.01;

/// A world where the TCP goes exactly where it is told, bunches hang at known cut
/// points, and the wrist camera answers from a script.
struct World {
    x_be: Isometry3<f64>,
    cut_points: Vec<Vector3<f64>>,
    harvested: Vec<usize>,
    held: Option<usize>,
    /// Whether the wrist query number n (1-based) on a bunch succeeds.
    wrist_succeeds: Box<dyn Fn(usize, u32) -> bool>,
    queries: Vec<u32>,
    /// Operator: button presses (times), hand offset, and a hand-guiding script.
    presses: Vec<f64>,
    guide: Option<(f64, f64)>, // contact from..to (s) moving the TCP to the true cut point
    /// In contact, the TCP moves at this velocity (B, m/s) instead of toward the cut
    /// point: zero for an arm that does not follow the push.
    guide_velocity: Option<Vector3<f64>>,
    /// Error of the wrist camera's cut-point estimate (a wrong estimate misses).
    estimate_error: Vector3<f64>,
    /// The arm reaches poses up to this far forward (x in B), m.
    reach_x_m: f64,
    /// Something holds the tool back beyond this x (B), m: it stops there.
    held_back_x_m: f64,
    /// The head camera sees bunches only at its first query (later the arm hides them).
    head_sees_once: bool,
    head_queries: u32,
    /// The operator's hand offset jumps by this at `offset_jump.0` s, when the estimator
    /// re-anchors.
    offset_jump: Option<(f64, Vector3<f64>)>,
    /// The TCP follows the reference's velocity, not its pose (the admittance with
    /// K_P = 0): a push is never made up by the tracking itself.
    velocity_tracking: bool,
    /// A contact shoves the TCP by `.1` (B) once, half a second into phase `.0`.
    push: Option<(Phase, Vector3<f64>)>,
    /// Every wrist request, in order.
    wrist_requests: Vec<WristRequest>,
    /// Whether the scissors cut a held stem.
    scissors_cut: bool,
}

/// The arm reaches every pose up to `.0` forward; beyond, it falls short by the
/// difference, stopped by a joint `reach_x` at its upper limit.
struct ReachUpTo(f64);

impl Workspace for ReachUpTo {
    fn check(&self, pose: &Isometry3<f64>) -> Result<(), ReachShortfall> {
        if pose.translation.x <= self.0 {
            return Ok(());
        }
        Err(ReachShortfall {
            position_error_m: pose.translation.x - self.0,
            angle_error_rad: 0.0,
            at_limits: vec![JointAtLimit {
                joint: "reach_x".into(),
                side: LimitSide::Upper,
                position: self.0,
            }],
        })
    }
}

struct Trace {
    modes: Vec<Mode>,
    tools: Vec<ToolCommand>,
    events: Vec<Event>,
    end: Phase,
    /// Each phase entered, with the TCP pose at that moment.
    entered: Vec<(Phase, Isometry3<f64>)>,
    /// Largest TCP move in one tick while tracking a reference (A), m.
    max_track_step_m: f64,
    /// In T: time, commanded position, the operator offset fed in.
    teleop: Vec<(f64, Vector3<f64>, Vector3<f64>)>,
    /// Bunches the supervisor reports finished, at the end.
    finished: Vec<BunchId>,
}

fn run(world: &mut World, config: SupervisorConfig, seconds: f64) -> Trace {
    let mut sup = Supervisor::new(config);
    let mut answer: Option<PerceptionAnswer> = None;
    let mut feedback: Option<ToolFeedback> = None;
    let mut trace = Trace {
        modes: vec![Mode::Autonomous],
        tools: vec![],
        events: vec![],
        end: Phase::Detect,
        entered: vec![],
        max_track_step_m: 0.0,
        teleop: vec![],
        finished: vec![],
    };
    let mut phase_ticks = 0;
    for k in 0..(seconds / TS) as usize {
        let t = k as f64 * TS;
        let guiding =
            world.guide.is_some_and(|(a, b)| t >= a && t < b) && sup.mode() == Mode::HandGuiding;
        let wrench = if guiding {
            Wrench::new(8.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        } else {
            Wrench::zeros()
        };
        let obs = Observation {
            time_s: t,
            x_be: world.x_be,
            wrench,
            button: world.presses.iter().any(|&p| p > t - TS && p <= t),
            operator_offset: Some(offset(world, t)),
            operator_reanchored: world
                .offset_jump
                .is_some_and(|(at, _)| t >= at && t < at + 0.5 * TS),
            perception: answer.take(),
            tool: feedback.take(),
            head: None,
        };
        let d = sup.step_in(&obs, &ReachUpTo(world.reach_x_m));
        if trace.modes.last() != Some(&d.mode()) {
            trace.modes.push(d.mode());
        }
        trace.events.extend(d.events.iter().cloned());
        for e in &d.events {
            if let EventKind::Phase { to, .. } = e.kind {
                trace.entered.push((to, world.x_be));
            }
        }
        // The world reacts.
        match &d.command {
            Command::Track(r) => {
                let step = (r.pose.translation.vector - world.x_be.translation.vector).norm();
                trace.max_track_step_m = trace.max_track_step_m.max(step);
                if world.velocity_tracking {
                    world.x_be.translation.vector += r.twist.linear() * TS;
                    world.x_be.rotation = r.pose.rotation;
                } else {
                    world.x_be = r.pose;
                }
                if let Some((phase, by)) = world.push {
                    let since = trace.entered.iter().rev().find(|(p, _)| *p == phase);
                    if d.phase == phase && since.is_some() {
                        phase_ticks += 1;
                        if phase_ticks == 50 {
                            world.x_be.translation.vector += by;
                        }
                    }
                }
                let x = &mut world.x_be.translation.vector.x;
                *x = x.min(world.held_back_x_m);
            }
            Command::Teleop { input, .. } => {
                trace.teleop.push((t, input.position, offset(world, t)));
                world.x_be.translation.vector = input.position;
            }
            Command::HandGuide => {
                if let (true, Some(v)) = (guiding, world.guide_velocity) {
                    world.x_be.translation.vector += v * TS;
                } else if guiding {
                    // The operator drags the tool onto the target bunch's cut point.
                    let goal = world.cut_points[0];
                    let p = world.x_be.translation.vector;
                    world.x_be.translation.vector = p + (goal - p) * 0.05;
                }
            }
        }
        let near = |w: &World| {
            w.cut_points.iter().position(|c| {
                (c - w.x_be.translation.vector).norm() < 0.015
                    && !w
                        .harvested
                        .contains(&w.cut_points.iter().position(|x| x == c).unwrap())
            })
        };
        if let Some(cmd) = d.tool {
            trace.tools.push(cmd);
            feedback = match cmd {
                ToolCommand::CloseGripper => {
                    world.held = near(world);
                    Some(ToolFeedback::Gripper(world.held.is_some()))
                }
                ToolCommand::CloseScissors => Some(ToolFeedback::Scissors(
                    world.held.is_some() && world.scissors_cut,
                )),
                ToolCommand::OpenGripper => {
                    if let Some(b) = world.held.take() {
                        world.harvested.push(b);
                    }
                    None
                }
            };
        }
        answer = d.perception.map(|req| match req {
            PerceptionRequest::Head => PerceptionAnswer::Head({
                world.head_queries += 1;
                let blind = world.head_sees_once && world.head_queries > 1;
                (0..world.cut_points.len())
                    .filter(|b| !world.harvested.contains(b) && !blind)
                    .map(|b| Detection {
                        bunch: BunchId(b),
                        position: world.cut_points[b] - Vector3::new(0.0, 0.0, 0.11),
                    })
                    .collect()
            }),
            PerceptionRequest::Wrist(request) => {
                world.wrist_requests.push(request.clone());
                let BunchId(b) = request.bunch;
                world.queries[b] += 1;
                let ok = (world.wrist_succeeds)(b, world.queries[b]);
                PerceptionAnswer::Wrist {
                    bunch: BunchId(b),
                    cut_point: ok.then_some(world.cut_points[b] + world.estimate_error),
                    reason: if ok {
                        "peduncle visible".into()
                    } else {
                        "peduncle occluded".into()
                    },
                }
            }
        });
        trace.end = d.phase;
        trace.finished = sup.finished_bunches().to_vec();
        if d.phase == Phase::Done {
            break;
        }
    }
    trace
}

/// The operator's hand offset the estimator reports at `t`.
fn offset(world: &World, t: f64) -> Vector3<f64> {
    let jump = match world.offset_jump {
        Some((at, by)) if t >= at => by,
        _ => Vector3::zeros(),
    };
    Vector3::new(0.0, 0.02 * t.sin(), 0.0) + jump
}

fn world(cut_points: Vec<Vector3<f64>>, wrist: impl Fn(usize, u32) -> bool + 'static) -> World {
    let n = cut_points.len();
    World {
        x_be: Isometry3::translation(0.2, -0.3, 1.2),
        cut_points,
        harvested: vec![],
        held: None,
        wrist_succeeds: Box::new(wrist),
        queries: vec![0; n],
        presses: vec![],
        guide: None,
        guide_velocity: None,
        estimate_error: Vector3::zeros(),
        reach_x_m: f64::INFINITY,
        held_back_x_m: f64::INFINITY,
        head_sees_once: false,
        head_queries: 0,
        offset_jump: None,
        velocity_tracking: false,
        push: None,
        wrist_requests: vec![],
        scissors_cut: true,
    }
}

/// Time of the first event matching `f`.
fn first(events: &[Event], f: impl Fn(&EventKind) -> bool) -> f64 {
    events
        .iter()
        .find(|e| f(&e.kind))
        .map(|e| e.time_s)
        .expect("no such event")
}

/// Whether the event is entering `mode`.
fn entered(kind: &EventKind, mode: Mode) -> bool {
    matches!(kind, EventKind::Mode { to, .. } if *to == mode)
}

fn count(events: &[Event], f: impl Fn(&EventKind) -> bool) -> usize {
    events.iter().filter(|e| f(&e.kind)).count()
}

#[test]
fn a_clear_view_is_harvested_autonomously() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| true);
    let trace = run(&mut w, SupervisorConfig::default(), 60.0);
    assert_eq!(trace.modes, vec![Mode::Autonomous]);
    assert_eq!(
        trace.tools,
        vec![
            ToolCommand::CloseGripper,
            ToolCommand::CloseScissors,
            ToolCommand::OpenGripper
        ]
    );
    assert_eq!(w.harvested, vec![0]);
    assert_eq!(trace.end, Phase::Done);
    assert!(
        trace.events.iter().all(|e| !e.reason.is_empty()),
        "every event has a reason"
    );
}

/// The harvest's waypoints, where each phase begins: the view pose `view_distance_m`
/// behind the cut point along the approach axis, the pre-grasp pose
/// `pregrasp_distance_m` behind it, the cut point itself, the drop pose, the starting
/// pose; and the TCP gets there at the trajectory's speed cap, never faster.
#[test]
fn phases_begin_at_their_waypoints_reached_at_capped_speed() {
    let cut = Vector3::new(0.4, -0.3, 1.59);
    let mut w = world(vec![cut], |_, _| true);
    let start = w.x_be;
    let config = SupervisorConfig::default();
    let trace = run(&mut w, config.clone(), 60.0);
    let approach = config.harvest_orientation * Vector3::z();
    let at = |phase: Phase| {
        trace
            .entered
            .iter()
            .find(|(p, _)| *p == phase)
            .map(|(_, x)| *x)
            .unwrap_or_else(|| panic!("{phase:?} never entered"))
    };
    let close = |phase: Phase, want: Vector3<f64>| {
        let got = at(phase).translation.vector;
        assert!(
            (got - want).norm() < 1e-6,
            "{phase:?} began at {got:?}, not {want:?}"
        );
    };
    close(Phase::QueryWrist, cut - approach * config.view_distance_m);
    close(Phase::Grasp, cut - approach * config.pregrasp_distance_m);
    close(Phase::CloseGripper, cut);
    // Placing begins at the lift pose: down and back from the cut by `lift_m` each.
    let lift = cut - Vector3::new(0.0, 0.0, config.lift_m) - approach * config.lift_m;
    close(Phase::Place, lift);
    close(Phase::Release, config.drop_pose.translation.vector);
    let home = trace
        .entered
        .iter()
        .rev()
        .find(|(p, _)| *p == Phase::Detect)
        .unwrap()
        .1;
    assert!((home.translation.vector - start.translation.vector).norm() < 1e-6);
    assert!(
        at(Phase::CloseGripper)
            .rotation
            .angle_to(&config.harvest_orientation)
            < 1e-6
    );
    let cap = config.max_speed_m_s * TS;
    assert!(
        trace.max_track_step_m <= cap * (1.0 + 1e-6) && trace.max_track_step_m > 0.5 * cap,
        "largest step {} m against a cap of {cap} m per tick",
        trace.max_track_step_m
    );
}

/// A wrong estimate makes the gripper close on nothing: it opens again, the robot says
/// so and hands over to teleoperation; with nobody pressing, T times out, and with
/// nobody guiding, G times out too — each gives the bunch up, once.
#[test]
fn a_missed_grasp_asks_for_help_and_idle_operators_time_out() {
    let cut = Vector3::new(0.4, -0.3, 1.59);
    let mut w = world(vec![cut], |_, _| true);
    w.estimate_error = Vector3::new(0.0, 0.05, 0.0);
    let config = SupervisorConfig {
        teleop_timeout_s: 5.0,
        ..SupervisorConfig::default()
    };
    let trace = run(&mut w, config, 60.0);
    assert_eq!(
        &trace.tools[..2],
        &[ToolCommand::CloseGripper, ToolCommand::OpenGripper],
        "{:?}",
        trace.tools
    );
    assert_eq!(
        trace.modes,
        vec![Mode::Autonomous, Mode::Teleoperation, Mode::Autonomous]
    );
    assert!(trace.events.iter().any(
        |e| matches!(&e.kind, EventKind::Say(t) if t.contains("missed"))
            && e.reason.contains("closed on nothing")
    ));
    assert_eq!(
        count(&trace.events, |k| matches!(k, EventKind::GaveUp(..))),
        1
    );
    let gave_up = first(&trace.events, |k| matches!(k, EventKind::GaveUp(..)));
    let teleop_since = first(&trace.events, |k| entered(k, Mode::Teleoperation));
    let waited = gave_up - teleop_since;
    assert!(
        waited > 5.0 && waited < 5.0 + 2.0 * TS,
        "gave up after {waited} s in T"
    );
    assert!(w.harvested.is_empty());

    // Four failed queries lead to G; nobody comes; after guide_timeout_s it gives up.
    let mut w = world(vec![cut], |_, _| false);
    w.presses = vec![10.0, 12.0, 14.0];
    let config = SupervisorConfig {
        guide_timeout_s: 4.0,
        ..SupervisorConfig::default()
    };
    let trace = run(&mut w, config, 60.0);
    assert_eq!(
        trace.modes,
        vec![
            Mode::Autonomous,
            Mode::Teleoperation,
            Mode::HandGuiding,
            Mode::Autonomous
        ]
    );
    let g = first(&trace.events, |k| entered(k, Mode::HandGuiding));
    let gave_up = first(&trace.events, |k| matches!(k, EventKind::GaveUp(..)));
    assert!(
        gave_up - g > 4.0 && gave_up - g < 4.0 + 2.0 * TS,
        "gave up {} s after G",
        gave_up - g
    );
    assert!(!trace.events.iter().any(|e| e.reason.contains("stalled")));
}

/// The trace of experiment 2's setup (four failed queries, then G from 20 s) with the
/// operator in contact from 30 s to `until_s`, the TCP moving at `velocity` (B) meanwhile.
fn guided(velocity: Vector3<f64>, until_s: f64, config: SupervisorConfig) -> Trace {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| false);
    w.presses = vec![10.0, 15.0, 20.0];
    w.guide = Some((30.0, until_s));
    w.guide_velocity = Some(velocity);
    run(&mut w, config, 120.0)
}

/// Contact without motion: 8 N on a tool that does not move gives the bunch up after
/// `guide_stall_s`, said and with the reason, and the arm goes back to A (and home);
/// the teleoperation and hand-guiding timeouts are not what ends it.
#[test]
fn a_push_that_does_not_move_the_tool_gives_the_bunch_up() {
    let trace = guided(Vector3::zeros(), 100.0, SupervisorConfig::default());
    assert_eq!(
        trace.modes,
        vec![
            Mode::Autonomous,
            Mode::Teleoperation,
            Mode::HandGuiding,
            Mode::Autonomous
        ]
    );
    let gave_up = trace
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::GaveUp(..)))
        .expect("the bunch is given up");
    assert!(
        (gave_up.time_s - 38.0).abs() < 2.0 * TS,
        "gave up at {} s, 8 s after the contact began at 30 s",
        gave_up.time_s
    );
    assert_eq!(
        gave_up.reason,
        "hand-guiding stalled: 8 N of contact for 8 s, the tool moved 0 mm"
    );
    assert!(trace.events.iter().any(|e| e.time_s == gave_up.time_s
        && matches!(&e.kind, EventKind::Say(t) if t.contains("cannot be guided"))));
    assert!(trace.events.iter().any(|e| e.time_s == gave_up.time_s
        && e.kind
            == EventKind::Phase {
                from: Phase::HandGuide,
                to: Phase::Retreat
            }));
    // A creep of 0.5 mm/s is no progress either: 4 mm in the 8 s.
    let creep = guided(
        Vector3::new(5e-4, 0.0, 0.0),
        100.0,
        SupervisorConfig::default(),
    );
    let stalled = creep
        .events
        .iter()
        .find(|e| e.reason.starts_with("hand-guiding stalled"))
        .expect("a creep stalls");
    assert!(
        stalled.reason.ends_with("the tool moved 4 mm"),
        "{}",
        stalled.reason
    );
}

/// Contact with motion does not stall: the tool dragged at 2 cm/s for 20 s (much longer
/// than `guide_stall_s`) stays in G until the operator lets go, and A resumes at
/// "close gripper" as before; a shorter stall time than the push does not fire either
/// while the tool moves.
#[test]
fn a_push_that_moves_the_tool_or_no_push_does_not_stall() {
    for stall_s in [8.0, 1.0] {
        let config = SupervisorConfig {
            guide_stall_s: stall_s,
            ..SupervisorConfig::default()
        };
        let trace = guided(Vector3::new(0.02, 0.0, 0.0), 50.0, config);
        assert!(
            !trace.events.iter().any(|e| e.reason.contains("stalled")),
            "stall {stall_s} s: {:?}",
            trace.events
        );
        let resumed = trace
            .events
            .iter()
            .find(|e| {
                e.kind
                    == EventKind::Phase {
                        from: Phase::HandGuide,
                        to: Phase::CloseGripper,
                    }
            })
            .expect("A resumes at close gripper");
        assert!(
            (resumed.time_s - 52.0).abs() < 2.0 * TS,
            "{}",
            resumed.time_s
        );
    }
    // No contact at all, however short the stall time: only the guide timeout ends G.
    let config = SupervisorConfig {
        guide_stall_s: 0.5,
        guide_timeout_s: 10.0,
        ..SupervisorConfig::default()
    };
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| false);
    w.presses = vec![10.0, 15.0, 20.0];
    let trace = run(&mut w, config, 60.0);
    assert!(!trace.events.iter().any(|e| e.reason.contains("stalled")));
    let gave_up = trace
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::GaveUp(..)))
        .expect("given up");
    assert_eq!(
        gave_up.reason,
        "no contact within the hand-guiding timeout (10 s)"
    );
}

/// What the supervisor waits for is said in words, and a bad stall parameter is an
/// error naming its key.
#[test]
fn pending_in_words_and_stall_parameters_checked() {
    let sup = Supervisor::new(SupervisorConfig::default());
    assert_eq!(sup.pending().as_deref(), Some("the next head-camera query"));
    for (key, config) in [
        (
            "guide_stall_s",
            SupervisorConfig {
                guide_stall_s: 0.0,
                ..SupervisorConfig::default()
            },
        ),
        (
            "guide_stall_m",
            SupervisorConfig {
                guide_stall_m: -0.01,
                ..SupervisorConfig::default()
            },
        ),
        (
            "guide_stall_rad",
            SupervisorConfig {
                guide_stall_rad: f64::NAN,
                ..SupervisorConfig::default()
            },
        ),
    ] {
        let e = config.validate().expect_err(key).to_string();
        assert!(e.contains(key), "{e}");
    }
}

#[test]
fn experiment_1_two_moves_and_presses_then_autonomy() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, n| n >= 3);
    w.presses = vec![20.0, 30.0];
    let trace = run(&mut w, SupervisorConfig::default(), 120.0);
    assert_eq!(
        trace.modes,
        vec![Mode::Autonomous, Mode::Teleoperation, Mode::Autonomous]
    );
    assert_eq!(
        w.queries[0], 3,
        "one autonomous query and two button presses"
    );
    let requests = count(
        &trace.events,
        |k| matches!(k, EventKind::Say(text) if text.contains("Please")),
    );
    assert_eq!(requests, 1, "one spoken request for help");
    assert_eq!(w.harvested, vec![0]);
}

#[test]
fn experiment_2_four_failures_hand_guiding_then_autonomy_at_close_gripper() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| false);
    w.presses = vec![15.0, 20.0, 25.0];
    w.guide = Some((30.0, 36.0));
    let trace = run(&mut w, SupervisorConfig::default(), 120.0);
    assert_eq!(
        trace.modes,
        vec![
            Mode::Autonomous,
            Mode::Teleoperation,
            Mode::HandGuiding,
            Mode::Autonomous
        ]
    );
    assert_eq!(w.queries[0], 4);
    // Back in A two seconds after the last contact, straight at "close gripper".
    let back = trace
        .events
        .iter()
        .find(|e| {
            e.kind
                == EventKind::Mode {
                    from: Mode::HandGuiding,
                    to: Mode::Autonomous,
                }
        })
        .unwrap();
    assert!(
        (back.time_s - 38.0).abs() < 0.05,
        "resumed at {}",
        back.time_s
    );
    let resumed = trace
        .events
        .iter()
        .find(|e| e.time_s == back.time_s && matches!(e.kind, EventKind::Phase { .. }))
        .unwrap();
    assert_eq!(
        resumed.kind,
        EventKind::Phase {
            from: Phase::HandGuide,
            to: Phase::CloseGripper
        }
    );
    assert_eq!(w.harvested, vec![0]);
}

#[test]
fn no_bunch_idle_operator_and_several_bunches() {
    let mut none = world(vec![], |_, _| true);
    let trace = run(&mut none, SupervisorConfig::default(), 5.0);
    assert_eq!(trace.end, Phase::Done);
    assert!(trace
        .events
        .iter()
        .any(|e| e.reason.contains("sees no bunch")));

    let mut idle = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| false);
    let config = SupervisorConfig {
        teleop_timeout_s: 10.0,
        ..SupervisorConfig::default()
    };
    let trace = run(&mut idle, config, 60.0);
    assert_eq!(
        count(&trace.events, |k| matches!(
            k,
            EventKind::GaveUp(BunchId(0), _)
        )),
        1
    );
    assert_eq!(trace.end, Phase::Done);

    let mut row = world(
        vec![
            Vector3::new(0.4, -0.45, 1.59),
            Vector3::new(0.4, -0.3, 1.59),
            Vector3::new(0.4, -0.15, 1.62),
        ],
        |_, _| true,
    );
    let trace = run(&mut row, SupervisorConfig::default(), 200.0);
    assert_eq!(row.harvested.len(), 3, "{:?}", row.harvested);
    assert_eq!(
        count(&trace.events, |k| matches!(k, EventKind::Harvested(_))),
        3
    );
}

/// A bunch whose harvest poses the arm cannot reach is said to be out of reach and
/// skipped before the arm moves; giving it up does not end the run: the bunch beside it
/// is harvested.
#[test]
fn an_unreachable_bunch_is_skipped_and_the_next_harvested() {
    let mut w = world(
        vec![
            Vector3::new(0.9, -0.3, 1.59),
            Vector3::new(0.4, -0.45, 1.59),
        ],
        |_, _| true,
    );
    w.reach_x_m = 0.6;
    let trace = run(&mut w, SupervisorConfig::default(), 120.0);
    assert_eq!(w.harvested, vec![1]);
    let gave_up = trace
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::GaveUp(BunchId(0), _)))
        .expect("bunch 0 given up");
    assert!(
        gave_up.reason.contains("out of reach"),
        "{}",
        gave_up.reason
    );
    assert!(trace
        .events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Say(t) if t.contains("out of reach"))));
    assert_eq!(trace.end, Phase::Done);
    assert_eq!(trace.modes, vec![Mode::Autonomous]);
}

/// Counting only the operator's queries toward `max_queries` gives them the full
/// allowance: four presses before hand-guiding instead of three.
#[test]
fn the_autonomous_query_counts_only_when_configured() {
    for (count_autonomous, queries_before_g) in [(true, 4), (false, 5)] {
        let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| false);
        w.presses = (1..=8).map(|k| 10.0 + 4.0 * k as f64).collect();
        let config = SupervisorConfig {
            count_autonomous_query: count_autonomous,
            guide_timeout_s: 5.0,
            ..SupervisorConfig::default()
        };
        let trace = run(&mut w, config, 60.0);
        let to_g = first(&trace.events, |k| entered(k, Mode::HandGuiding));
        let before = count(
            &trace
                .events
                .iter()
                .filter(|e| e.time_s <= to_g)
                .cloned()
                .collect::<Vec<_>>(),
            |k| matches!(k, EventKind::Query { .. }),
        );
        assert_eq!(
            before, queries_before_g,
            "count_autonomous_query = {count_autonomous}"
        );
    }
}

/// Names and ids print as the paper and the perception module write them; the logic-only
/// workspace reaches everywhere.
#[test]
fn letters_ids_and_the_open_workspace() {
    let letters: String = [Mode::Autonomous, Mode::Teleoperation, Mode::HandGuiding]
        .iter()
        .map(Mode::letter)
        .collect();
    assert_eq!(letters, "ATG");
    assert_eq!(BunchId(3).to_string(), "3");
    assert!(Everywhere.reachable(&Isometry3::translation(9.0, 9.0, 9.0)));
}

/// Bunches are taken nearest first from where the arm starts, and a bunch the head
/// camera saw once is remembered when the arm later hides it.
#[test]
fn nearest_first_and_remembered() {
    let cuts = vec![
        Vector3::new(0.4, -0.45, 1.59),
        Vector3::new(0.4, -0.3, 1.59),
        Vector3::new(0.4, -0.15, 1.62),
    ];
    let mut w = world(cuts.clone(), |_, _| true);
    let trace = run(&mut w, SupervisorConfig::default(), 200.0);
    assert_eq!(w.harvested, vec![1, 0, 2], "nearest first");
    assert_eq!(trace.finished, vec![BunchId(1), BunchId(0), BunchId(2)]);

    let mut w = world(cuts, |_, _| true);
    w.head_sees_once = true;
    run(&mut w, SupervisorConfig::default(), 200.0);
    assert_eq!(w.harvested, vec![1, 0, 2], "remembered from the first look");
}

/// A waypoint counts as reached only within tolerance; a TCP held back short of it is
/// waited for `arrival_timeout_s` after the trajectory's end, then the harvest goes on
/// from there (said, with the shortfall).
#[test]
fn a_tool_held_back_waits_then_goes_on() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| true);
    w.held_back_x_m = 0.37; // 3 cm short of the cut point, past the pre-grasp pose
    let config = SupervisorConfig::default();
    // Re-planned first (each re-plan is a shortest segment), then waited for.
    let replanning = f64::from(config.max_replans) * config.min_segment_s;
    let timeout = config.arrival_timeout_s + replanning;
    let config_min_segment_s = config.min_segment_s;
    let trace = run(&mut w, config, 120.0);
    let grasp = first(&trace.events, |k| {
        matches!(
            k,
            EventKind::Phase {
                to: Phase::Grasp,
                ..
            }
        )
    });
    let said = trace
        .events
        .iter()
        .find(|e| matches!(&e.kind, EventKind::Say(t) if t.contains("holds me back from the cut point")))
        .expect("said it is held back");
    assert!(said.reason.contains("0.030 m short"), "{}", said.reason);
    // The grasp segment (10 cm at the speed cap) lasts well under 2 s; the wait is the
    // re-plans and the timeout after them, not less.
    let waited = said.time_s - grasp;
    // At least the grasp segment (a shortest segment or longer) before the re-plans.
    let at_least = timeout + config_min_segment_s;
    assert!(
        waited > at_least && waited < timeout + 2.0,
        "waited {waited} s, expected over {at_least} s"
    );
    let closed = first(&trace.events, |k| {
        matches!(
            k,
            EventKind::Phase {
                to: Phase::CloseGripper,
                ..
            }
        )
    });
    assert!((closed - said.time_s).abs() < 1e-9);
    // Held back short of the jaws' reach, the gripper closes on nothing.
    assert!(trace
        .events
        .iter()
        .any(|e| e.reason.contains("closed on nothing")));
}

/// Over the container the gripper opens and the bunch counts as harvested only after
/// `open_gripper_wait_s`.
#[test]
fn the_bunch_counts_after_the_release_wait() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| true);
    let config = SupervisorConfig::default();
    let wait = config.open_gripper_wait_s;
    let trace = run(&mut w, config, 90.0);
    let release = first(&trace.events, |k| {
        matches!(
            k,
            EventKind::Phase {
                to: Phase::Release,
                ..
            }
        )
    });
    let harvested = first(&trace.events, |k| matches!(k, EventKind::Harvested(_)));
    let waited = harvested - release;
    assert!(
        waited >= wait - 1e-9 && waited < wait + 2.0 * TS,
        "waited {waited} s"
    );
}

/// In T the tool follows the operator's offset from where the episode began: at entry
/// it stays where it is, whatever offset the hand already holds; it then moves by the
/// offset's change; when the estimator re-anchors (a new t0) the offset's jump does not
/// reach the tool.
#[test]
fn teleoperation_follows_the_offset_from_its_origin() {
    let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, n| n > 1);
    w.presses = vec![30.0];
    w.offset_jump = Some((20.0, Vector3::new(0.05, -0.04, 0.03)));
    let trace = run(&mut w, SupervisorConfig::default(), 60.0);
    let (t0, p0, o0) = trace.teleop[0];
    let entered = first(&trace.events, |k| entered(k, Mode::Teleoperation));
    assert!((t0 - entered).abs() < 1e-9);
    let x_entry = trace
        .entered
        .iter()
        .find(|(phase, _)| *phase == Phase::Teleoperate)
        .unwrap()
        .1
        .translation
        .vector;
    assert!(
        (p0 - x_entry).norm() < 1e-12,
        "the tool jumped at entry: {p0} vs {x_entry}"
    );
    // The first tick at or after the re-anchoring, and where the tool was just before.
    let r = trace
        .teleop
        .iter()
        .position(|(t, _, _)| *t >= 20.0 - 1e-9)
        .unwrap();
    let (t_r, x_r, o_r) = (trace.teleop[r].0, trace.teleop[r - 1].1, trace.teleop[r].2);
    for &(t, p, o) in &trace.teleop {
        let expected = if t < t_r {
            x_entry + (o - o0)
        } else {
            x_r + (o - o_r)
        };
        assert!((p - expected).norm() < 1e-9, "t = {t}: {p} vs {expected}");
    }
    assert!(trace.teleop.len() > 100 && r > 10);
}

/// The admittance tracks the reference's velocity (K_P = 0), so a shove on the way to
/// the pre-grasp pose leaves the tool short when the trajectory ends; the supervisor
/// plans again from where the tool is and gets there, without saying it is held back.
/// With no re-plans allowed the same shove leaves it short, said so (the next segment,
/// planned from the measured pose, then makes it up).
#[test]
fn a_shove_on_the_way_is_made_up_by_planning_again() {
    let shoved = |max_replans: u32| {
        let mut w = world(vec![Vector3::new(0.4, -0.3, 1.59)], |_, _| true);
        w.velocity_tracking = true;
        // On the way to the pre-grasp pose (its segment lasts over a second).
        w.push = Some((Phase::PreGrasp, Vector3::new(0.0, 0.05, 0.0)));
        let config = SupervisorConfig {
            max_replans,
            ..SupervisorConfig::default()
        };
        let trace = run(&mut w, config, 120.0);
        let held_back = trace
            .events
            .iter()
            .filter(|e| matches!(&e.kind, EventKind::Say(t) if t.contains("holds me back")))
            .count();
        let at_pregrasp = trace
            .entered
            .iter()
            .find(|(p, _)| *p == Phase::Grasp)
            .map(|(_, x)| x.translation.vector)
            .expect("reached the pre-grasp pose");
        (w.harvested.clone(), held_back, at_pregrasp)
    };
    // The pre-grasp pose lies behind the cut point along the approach axis (x).
    let cut_y = -0.3;
    let (harvested, held_back, at_pregrasp) = shoved(2);
    assert_eq!(harvested, vec![0]);
    assert_eq!(held_back, 0, "re-planned, never held back");
    let tolerance = SupervisorConfig::default().arrival_tolerance_m;
    assert!(
        (at_pregrasp.y - cut_y).abs() <= tolerance,
        "at the pre-grasp pose within tolerance: y {}",
        at_pregrasp.y
    );
    let (_, held_back, at_pregrasp) = shoved(0);
    assert!(held_back >= 1, "without re-plans the shove is not made up");
    assert!(
        (at_pregrasp.y - cut_y - 0.05).abs() < 1e-6,
        "{}",
        at_pregrasp.y
    );
}

/// After the gripper closed on nothing, later wrist queries on the bunch tell the
/// camera where that was, so the same wrong stem is not taken again; a new bunch starts
/// with nothing excluded. Scissors that cut nothing exclude nothing: the gripper held
/// the stem, so the camera was right about it.
#[test]
fn a_missed_grasp_tells_the_camera_where_the_stem_is_not() {
    let cuts = vec![Vector3::new(0.4, -0.3, 1.59), Vector3::new(0.4, 0.1, 1.59)];
    let mut w = world(cuts.clone(), |_, _| true);
    w.estimate_error = Vector3::new(0.0, 0.04, 0.0); // every estimate 4 cm off: misses
    w.presses = vec![30.0, 60.0];
    let config = SupervisorConfig::default();
    let radius = config.missed_radius_m;
    run(&mut w, config, 200.0);
    let on = |b: usize| -> Vec<&WristRequest> {
        w.wrist_requests
            .iter()
            .filter(|r| r.bunch == BunchId(b))
            .collect()
    };
    let first_bunch = on(0);
    assert!(first_bunch.len() >= 2, "asked again after the miss");
    assert!(first_bunch[0].missed_b.is_empty());
    let missed = &first_bunch[1].missed_b;
    assert_eq!(missed.len(), 1);
    assert!((missed[0] - (cuts[0] + w.estimate_error)).norm() < 1e-9);
    assert!((first_bunch[1].missed_radius_m - radius).abs() < 1e-12);
    let second_bunch = on(1);
    assert!(!second_bunch.is_empty(), "went on to the next bunch");
    assert!(
        second_bunch[0].missed_b.is_empty(),
        "a new bunch excludes nothing"
    );

    let mut w = world(vec![cuts[0]], |_, _| true);
    w.scissors_cut = false;
    w.presses = vec![30.0];
    run(&mut w, SupervisorConfig::default(), 100.0);
    assert!(
        w.wrist_requests.len() >= 2,
        "asked again after the cut missed"
    );
    assert!(w.wrist_requests.iter().all(|r| r.missed_b.is_empty()));
}

/// Every way of giving a bunch up — out of reach, the teleoperation and hand-guiding
/// timeouts, a stalled push, tool misses — carries why, with numbers: the event's
/// reason is that text, it has the numbers of the case, and the transitions it causes
/// keep the short summary (their texts are what they were).
#[test]
fn every_give_up_carries_a_reason_with_numbers() {
    let cut = Vector3::new(0.4, -0.3, 1.59);
    let mut far = world(vec![Vector3::new(0.9, -0.3, 1.59)], |_, _| true);
    far.reach_x_m = 0.6;
    let mut idle = world(vec![cut], |_, _| false);
    let mut unguided = world(vec![cut], |_, _| false);
    unguided.presses = vec![10.0, 12.0, 14.0];
    let mut blunt = world(vec![cut], |_, _| true);
    blunt.scissors_cut = false;
    blunt.presses = (1..=20).map(|k| 5.0 * k as f64).collect();
    let config = SupervisorConfig {
        teleop_timeout_s: 5.0,
        guide_timeout_s: 4.0,
        ..SupervisorConfig::default()
    };
    let cases: Vec<(&str, Trace, Vec<&str>)> = vec![
        (
            "out of reach",
            run(&mut far, config.clone(), 30.0),
            vec![
                "the view pose at (0.", // where, m
                " m in the base frame",
                "came within 0.",
                " deg of it",
                "reach_x at its upper limit (0.600)",
            ],
        ),
        (
            "teleoperation timeout",
            run(&mut idle, config.clone(), 60.0),
            vec!["teleoperation timeout (5 s)"],
        ),
        (
            "hand-guiding timeout",
            run(&mut unguided, config.clone(), 60.0),
            vec!["hand-guiding timeout (4 s)"],
        ),
        (
            "stall",
            guided(Vector3::zeros(), 100.0, SupervisorConfig::default()),
            vec!["8 N of contact for 8 s, the tool moved 0 mm"],
        ),
        (
            "tool misses",
            run(&mut blunt, config, 200.0),
            vec![", 2 times"],
        ),
    ];
    for (case, trace, expected) in cases {
        let gave_up: Vec<&Event> = trace
            .events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::GaveUp(..)))
            .collect();
        assert_eq!(gave_up.len(), 1, "{case}: {:?}", trace.events);
        let e = gave_up[0];
        let EventKind::GaveUp(_, why) = &e.kind else {
            unreachable!()
        };
        assert_eq!(e.reason, why.to_string(), "{case}");
        assert!(
            e.reason.chars().any(|c| c.is_ascii_digit()),
            "{case}: no number in {:?}",
            e.reason
        );
        for text in expected {
            assert!(
                e.reason.contains(text),
                "{case}: {text:?} not in {:?}",
                e.reason
            );
        }
        let retreat = trace
            .events
            .iter()
            .find(|x| {
                x.time_s == e.time_s
                    && matches!(
                        x.kind,
                        EventKind::Phase {
                            to: Phase::Retreat,
                            ..
                        }
                    )
            })
            .expect("the retreat that follows");
        assert_eq!(retreat.reason, why.summary(), "{case}");
        if let GiveUp::OutOfReach(u) = why {
            assert_eq!(u.pose, HarvestPose::View);
            // The view pose lies `view_distance_m` before the bunch, along B's x.
            assert!(
                (u.position_b.x - (0.9 - 0.25)).abs() < 1e-9,
                "{:?}",
                u.position_b
            );
            assert!((u.shortfall.position_error_m - 0.05).abs() < 1e-9);
        }
    }
}

/// A hand-guiding entered after a missed grasp starts afresh: the contact of an earlier
/// hand-guiding that stalled (on another bunch) is not taken for this one's, so nobody
/// touching the tool is not read as "the operator let go at the cut point". Bunch 0:
/// four failed queries, G, a push that does not move the tool, given up. Bunch 1: the
/// fourth query succeeds, the grasp misses (the estimate is 5 cm off), so the queries
/// are spent and the miss hands over to G at once, where nobody comes.
#[test]
fn a_hand_guiding_after_a_miss_does_not_inherit_a_stalled_contact() {
    let trace_with = |contact_until_s: f64| {
        let mut w = world(
            vec![Vector3::new(0.4, -0.3, 1.59), Vector3::new(0.4, -0.1, 1.59)],
            |bunch, query| bunch == 1 && query >= 4,
        );
        w.presses = (0..150).map(|k| 10.0 + 2.0 * f64::from(k)).collect();
        w.guide = Some((0.0, contact_until_s));
        w.guide_velocity = Some(Vector3::zeros());
        w.estimate_error = Vector3::new(0.0, 0.05, 0.0);
        let config = SupervisorConfig {
            guide_timeout_s: 4.0,
            ..SupervisorConfig::default()
        };
        run(&mut w, config, 300.0)
    };
    // Where bunch 0's push stalls (every hand-guiding is pushed in this run).
    let stalled_s = first(&trace_with(f64::INFINITY).events, |k| {
        matches!(k, EventKind::GaveUp(BunchId(0), _))
    });
    // The same run, with the push over a second after that stall.
    let trace = trace_with(stalled_s + 1.0);
    let gave_up_0 = trace
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::GaveUp(BunchId(0), _)))
        .expect("bunch 0 is given up");
    assert!(
        gave_up_0.reason.starts_with("hand-guiding stalled"),
        "{}",
        gave_up_0.reason
    );
    let guided: Vec<f64> = trace
        .events
        .iter()
        .filter(|e| entered(&e.kind, Mode::HandGuiding))
        .map(|e| e.time_s)
        .collect();
    assert_eq!(guided.len(), 2, "two hand-guidings: {:?}", trace.modes);
    assert!(
        trace.events.iter().any(|e| e.time_s == guided[1]
            && matches!(&e.kind, EventKind::Say(t) if t.contains("missed"))),
        "the second hand-guiding follows a miss"
    );
    let let_go = trace.events.iter().find(|e| {
        e.time_s >= guided[1]
            && e.kind
                == EventKind::Phase {
                    from: Phase::HandGuide,
                    to: Phase::CloseGripper,
                }
    });
    assert!(
        let_go.is_none(),
        "nobody touched the tool, yet at {:?} s it was read as let go",
        let_go.map(|e| e.time_s)
    );
    let gave_up_1 = trace
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::GaveUp(BunchId(1), _)))
        .expect("bunch 1 is given up");
    assert_eq!(
        gave_up_1.reason,
        "no contact within the hand-guiding timeout (4 s)"
    );
    assert!(
        (gave_up_1.time_s - guided[1] - 4.0).abs() < 2.0 * TS,
        "gave up {} s after G",
        gave_up_1.time_s - guided[1]
    );
}
