//! Every scenario in `scenarios/` runs end to end and meets its own `[expect]`, keeping
//! the invariants every run must keep (joint position and velocity limits, no NaN, a
//! bounded wrench); the same seed twice gives an identical summary.

use std::path::PathBuf;

use vinebench::closed_loop::ClosedLoop;
use vinebench::judge::Summary;
use vinebench::record::EachTick;
use vinebench::run::judged;
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::Mode;

#[path = "support/external.rs"]
mod external;

/// The scenario files of `scenarios/` (`sub` = "") or of a folder below it.
fn scenario_files_in(sub: &str) -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(sub);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn scenario_files() -> Vec<PathBuf> {
    scenario_files_in("")
}

fn run(scenario: &Scenario) -> Summary {
    let mut sim = ClosedLoop::new(scenario).unwrap();
    let mut summary = judged(&mut sim, &scenario.judge, &mut []).unwrap();
    summary.name = scenario.meta.name.clone();
    summary
}

/// The parts of a summary that must not depend on the machine (not the wall time).
fn fingerprint(s: &Summary) -> String {
    format!(
        "{:?} {:?} {} {:e} {:e} {:e} {:?}",
        s.bunches,
        s.timeline,
        s.queries,
        s.worst_limit_margin,
        s.peak_tcp_speed_m_s,
        s.peak_force_n,
        s.events
    )
}

/// Seeds every bundled scenario is run at: a scenario that passes at one seed only is a
/// demo, not a test (the note of issue 8 gives the pass rate over seeds 1–20).
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// Runs `jobs` on both cores (scenarios are independent and deterministic).
/// A scenario run to do on a worker thread.
type Job<T> = Box<dyn FnOnce() -> T + Send>;

fn in_parallel<T: Send>(jobs: Vec<Job<T>>) -> Vec<T> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(4);
    let queue = std::sync::Mutex::new(jobs.into_iter().enumerate().collect::<Vec<_>>());
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let Some((i, job)) = queue.lock().unwrap().pop() else {
                    break;
                };
                let out = job();
                results.lock().unwrap().push((i, out));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

#[test]
fn every_bundled_scenario_meets_its_expectations_at_every_seed() {
    meet_their_expectations(&scenario_files());
}

/// TIAGo++ (example-robot-data's URDF and meshes) harvests in clear view, in the
/// paper's experiment 1 and in its experiment 2 (`scenarios/tiago_dual/`).
#[test]
fn tiago_dual_scenarios_meet_their_expectations_at_every_seed() {
    if std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA").is_none() {
        external::missing(
            "example-robot-data",
            "set VINEBENCH_EXAMPLE_ROBOT_DATA to its share/example-robot-data",
        );
        return;
    }
    let files = scenario_files_in("tiago_dual");
    assert_eq!(files.len(), 3, "clear view, experiment 1, experiment 2");
    meet_their_expectations(&files);
}

/// Runs every file at every seed of [`SEEDS`] and checks its `[expect]`.
fn meet_their_expectations(files: &[PathBuf]) {
    assert!(!files.is_empty(), "no scenarios found");
    let mut jobs: Vec<Job<(String, Vec<String>, String)>> = Vec::new();
    for path in files {
        for seed in SEEDS {
            let path = path.clone();
            jobs.push(Box::new(move || {
                let mut scenario = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                scenario.meta.seed = seed;
                let summary = run(&scenario);
                let failures = summary.failures(&scenario.expect, &scenario.judge);
                let line = format!(
                    "{} seed {seed}: modes {}, {} harvested, {} queries, {:.1}× real time",
                    path.display(),
                    summary.mode_sequence(),
                    summary.in_container,
                    summary.queries,
                    summary.real_time_factor(),
                );
                (line, failures, summary.table())
            }));
        }
    }
    let mut failed = 0;
    for (line, failures, table) in in_parallel(jobs) {
        eprintln!("{line}");
        if !failures.is_empty() {
            failed += 1;
            eprintln!("  FAILED: {failures:?}\n{table}");
        }
    }
    assert_eq!(failed, 0, "{failed} scenario run(s) failed");
}

/// Each teleoperation episode starts from its own origin: when the second begins, the
/// hand still holds the offset of the first, and the tool must not jump by it. Within
/// the person's reaction time after T is entered, the tool stays where it was.
#[test]
fn a_second_teleoperation_episode_starts_without_a_jump() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/two_occluded.toml");
    let jobs: Vec<Job<Vec<(f64, f64)>>> = SEEDS
        .iter()
        .map(|&seed| {
            let path = path.clone();
            Box::new(move || {
                let mut scenario = Scenario::load(&path).unwrap();
                scenario.meta.seed = seed;
                let mut sim = ClosedLoop::new(&scenario).unwrap();
                // (entry time, peak commanded TCP speed in the 0.3 s after it)
                let mut entries: Vec<(f64, f64)> = Vec::new();
                let mut last = Mode::Autonomous;
                let mut watch = EachTick::new(|_, r| {
                    if r.mode == Mode::Teleoperation && last != Mode::Teleoperation {
                        entries.push((r.time_s, 0.0));
                    }
                    last = r.mode;
                    if let Some((t0, peak)) = entries.last_mut() {
                        if r.time_s - *t0 <= 0.3 {
                            *peak = peak.max(r.tcp_twist.fixed_rows::<3>(0).norm());
                        }
                    }
                });
                judged(&mut sim, &scenario.judge, &mut [&mut watch]).unwrap();
                entries
            }) as Job<Vec<(f64, f64)>>
        })
        .collect();
    for (seed, entries) in SEEDS.iter().zip(in_parallel(jobs)) {
        assert!(
            entries.len() >= 2,
            "seed {seed}: {} T episode(s)",
            entries.len()
        );
        for (t0, peak) in entries {
            assert!(
                peak < 0.02,
                "seed {seed}: the tool moved at {:.3} m/s right after T began at {t0:.2} s",
                peak
            );
        }
    }
}

/// `head_search.toml`'s bunch hangs outside the head camera's first view: at every
/// seed the first head view sees nothing, a search direction finds the bunch, the head
/// turns to it and the robot harvests it. With the head frozen (`[robot.head] joints =
/// []`) the same scene ends at once: the moving head is what finds the bunch.
#[test]
fn the_moving_head_finds_a_bunch_outside_its_first_view() {
    use vinebench_controller::gaze::Look;
    use vinebench_controller::supervisor::EventKind;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/head_search.toml");
    let mut jobs: Vec<Job<(u64, bool, Summary)>> = Vec::new();
    for seed in SEEDS {
        for frozen in [false, true] {
            let path = path.clone();
            jobs.push(Box::new(move || {
                // The frozen head through the file, as a user would write it.
                let path = if frozen {
                    let text = std::fs::read_to_string(&path).unwrap();
                    let frozen = std::env::temp_dir().join(format!(
                        "vinebench-frozen-head-{}-{seed}.toml",
                        std::process::id()
                    ));
                    std::fs::write(&frozen, format!("{text}\n[robot.head]\njoints = []\n"))
                        .unwrap();
                    frozen
                } else {
                    path
                };
                let mut scenario = Scenario::load(&path).unwrap();
                assert_eq!(scenario.scene.robot.head.joints.is_empty(), frozen);
                scenario.meta.seed = seed;
                (seed, frozen, run(&scenario))
            }));
        }
    }
    for (seed, frozen, summary) in in_parallel(jobs) {
        let views: Vec<(Look, bool)> = summary
            .events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::HeadView { look, seen, .. } => Some((*look, !seen.is_empty())),
                _ => None,
            })
            .collect();
        if frozen {
            assert_eq!(summary.in_container, 0, "seed {seed}, frozen head");
            assert!(views.is_empty(), "seed {seed}: a frozen head has no looks");
            assert!(
                summary
                    .events
                    .iter()
                    .any(|e| e.reason.contains("the head camera sees no bunch")),
                "seed {seed}: {}",
                summary.table()
            );
            continue;
        }
        assert_eq!(summary.in_container, 1, "seed {seed}\n{}", summary.table());
        assert_eq!(views.first(), Some(&(Look::Here, false)), "seed {seed}");
        let found = views.iter().position(|(_, seen)| *seen).unwrap();
        assert!(
            matches!(views[found].0, Look::Search(_)),
            "seed {seed}: {views:?}"
        );
        assert_eq!(
            views.get(found + 1),
            Some(&(
                Look::Bunch(vinebench_controller::supervisor::BunchId(0)),
                true
            ))
        );
    }
}

/// What a run of `look_around.toml` shows of the orientation teleoperation in T.
struct LookAround {
    summary: Summary,
    /// Largest angle of the TCP from its orientation when T began, rad.
    turned_rad: f64,
    /// The commanded-vs-achieved TCP orientation error of every T tick that has one.
    errors_rad: Vec<f64>,
}

fn look_around(path: &std::path::Path, seed: u64) -> LookAround {
    let mut scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
    scenario.meta.seed = seed;
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let (mut at_t, mut turned_rad, mut errors_rad) = (None, 0.0_f64, Vec::new());
    let mut watch = EachTick::new(|_, r| {
        if r.mode != Mode::Teleoperation {
            return;
        }
        let start = *at_t.get_or_insert(r.tcp_w.rotation);
        turned_rad = turned_rad.max(r.tcp_w.rotation.angle_to(&start));
        errors_rad.extend(r.orientation_error_rad);
    });
    let summary = judged(&mut sim, &scenario.judge, &mut [&mut watch]).unwrap();
    LookAround {
        summary,
        turned_rad,
        errors_rad,
    }
}

/// Orientation teleoperation (issue 12, the paper's sec. VI): in `look_around.toml`
/// the operator turns the wrist camera up a stem that no view the camera centring
/// allows shows; the TCP follows the hand's turn, and the robot takes control back
/// after T alone. The same file without orientation teleoperation needs hand-guiding.
#[test]
fn turning_the_camera_by_hand_finds_a_stem_no_centred_view_shows() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/look_around.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let position_only = text
        .replace("orientation = true", "orientation = false")
        .replace("turn_camera = true", "turn_camera = false");
    assert_eq!(position_only.matches("= false").count(), 2);
    let position_only_path =
        std::env::temp_dir().join(format!("vinebench-look-around-{}.toml", std::process::id()));
    std::fs::write(&position_only_path, position_only).unwrap();
    let mut jobs: Vec<Job<(u64, bool, LookAround)>> = Vec::new();
    for seed in SEEDS {
        for (orientation, file) in [(true, path.clone()), (false, position_only_path.clone())] {
            jobs.push(Box::new(move || {
                (seed, orientation, look_around(&file, seed))
            }));
        }
    }
    for (seed, orientation, run) in in_parallel(jobs) {
        let modes = run.summary.mode_sequence();
        let mut errors = run.errors_rad.clone();
        errors.sort_by(f64::total_cmp);
        let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
        eprintln!(
            "seed {seed}, orientation {orientation}: {modes}, turned {:.3} rad, error median {median:.4} max {:.4} rad over {} ticks",
            run.turned_rad,
            errors.last().copied().unwrap_or(f64::NAN),
            errors.len()
        );
        assert_eq!(
            run.summary.in_container,
            1,
            "seed {seed}\n{}",
            run.summary.table()
        );
        if !orientation {
            assert_eq!(modes, "ATGA", "seed {seed}");
            assert!(errors.is_empty(), "seed {seed}: no orientation command");
            assert!(
                run.turned_rad < 0.8,
                "seed {seed}: centring turned {}",
                run.turned_rad
            );
            continue;
        }
        assert_eq!(modes, "ATA", "seed {seed}\n{}", run.summary.table());
        // The camera turned by the hand, further than the centring turns it (measured
        // 1.05–1.25 rad at seeds 1–5; without orientation teleoperation 0.2–0.6 rad).
        assert!(
            run.turned_rad > 0.8,
            "seed {seed}: turned {}",
            run.turned_rad
        );
        // The TCP tracks the commanded orientation (measured median 0.010–0.019 rad,
        // largest 0.14–0.23 rad while the hand turns at 0.5 rad/s).
        assert!(median < 0.04, "seed {seed}: median error {median} rad");
        assert!(errors[errors.len() - 1] < 0.4, "seed {seed}: {errors:?}");
    }
    let _ = std::fs::remove_file(&position_only_path);
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let path = scenario_files().into_iter().next().unwrap();
    let scenario = Scenario::load(&path).unwrap();
    let (a, b) = (run(&scenario), run(&scenario));
    assert_eq!(fingerprint(&a), fingerprint(&b));
}

/// Bad scenario files are errors naming the file, the line and the key.
#[test]
fn bad_scenarios_name_file_line_and_key() {
    let path = std::path::Path::new("scenarios/broken.toml");
    let unknown = "[scenario]\nname = \"x\"\n\n[[bunch]]\nattachment_m = [0.4, -0.3, 1.6]\nmass_kilos = 0.5\n";
    let e = Scenario::parse(unknown, path).unwrap_err().to_string();
    assert!(
        e.contains("broken.toml") && e.contains("line 6") && e.contains("mass_kilos"),
        "{e}"
    );
    let range = "[scenario]\nname = \"x\"\n\n[[bunch]]\nmass_kg = -1.0\n";
    let e = Scenario::parse(range, path).unwrap_err().to_string();
    assert!(
        e.contains("broken.toml") && e.contains("bunch[0].mass_kg"),
        "{e}"
    );
    let syntax = "[scenario\nname = 1\n";
    let e = Scenario::parse(syntax, path).unwrap_err().to_string();
    assert!(e.contains("broken.toml") && e.contains("line 1"), "{e}");
}

/// A bad head chain is a clear error naming the scenario and the key, at load (a joint
/// of the arm chain, a search direction past the zenith) or when the loop is built (a
/// joint the URDF lacks; a mount that moves with the head).
#[test]
fn bad_head_chains_name_file_and_key() {
    let path = std::path::Path::new("scenarios/broken.toml");
    let base = "[scenario]\nname = \"x\"\n\n[[bunch]]\nattachment_m = [0.4, -0.3, 1.62]\n";
    let at_load = [
        (
            "[robot.head]\njoints = [\"torso_yaw_joint\"]\n",
            "robot.head.joints",
        ),
        (
            "[supervisor.head]\nsearch = [[0.0, 100.0]]\n",
            "supervisor.head.search[0][1]",
        ),
    ];
    for (extra, key) in at_load {
        let e = Scenario::parse(&format!("{base}{extra}"), path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.toml") && e.contains(key), "{e}");
    }
    let at_build = [
        (
            "[robot.head]\njoints = [\"nope_joint\"]\n",
            "robot.head.joints",
        ),
        (
            "[robot.head]\nbase_link = \"head_pan_link\"\njoints = [\"head_tilt_joint\"]\n",
            "robot.head",
        ),
    ];
    for (extra, key) in at_build {
        let scenario = Scenario::parse(&format!("{base}{extra}"), path).unwrap();
        let e = ClosedLoop::new(&scenario).err().unwrap().to_string();
        assert!(e.contains("broken.toml") && e.contains(key), "{e}");
    }
}
