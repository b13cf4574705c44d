//! The whole closed loop's speed: every bundled scenario with and without a recording
//! (real-time factors), where a tick's time goes (per-stage profile), and how the cost
//! grows with the size of the scene.
//!
//! `cargo bench --bench scenarios` (add `-- --quick` for one pass without the
//! scene-size sweep). Single thread; the machine's load is printed with the results.
//! For old-vs-new binaries in one run, see `benches/compare.sh`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use vinebench::closed_loop::ClosedLoop;
use vinebench::outputs::{OutputPaths, RunOutputs};
use vinebench::profile::{Profile, Profiled};
use vinebench::record::EachTick;
use vinebench::scenario::Scenario;
use vinebench_sim::scene::{Bunch, Leaf, PoseSpec};

/// What one run measured.
struct Measured {
    simulated_s: f64,
    wall_s: f64,
    profile: Profile,
}

impl Measured {
    fn real_time_factor(&self) -> f64 {
        self.simulated_s / self.wall_s
    }
}

/// Runs `scenario` to its end; with `rrd`, records it there.
fn run(scenario: &Scenario, rrd: Option<&Path>) -> Measured {
    let started = Instant::now();
    let mut sim = ClosedLoop::new(scenario).expect("the scenario builds");
    let paths = OutputPaths {
        rrd: rrd.map(Path::to_path_buf),
        ..OutputPaths::default()
    };
    let outputs =
        RunOutputs::create(&paths, &sim.view(), scenario, &scenario.path).expect("outputs open");
    // The outputs' time per tick is the profile's recording stage.
    let mut profiled = Profiled::new(outputs);
    let mut simulated_s = 0.0;
    let mut clock = EachTick::new(|run, record| simulated_s = record.time_s + run.tick_s);
    vinebench::run::judged(&mut sim, &scenario.judge, &mut [&mut profiled, &mut clock])
        .expect("the scenario runs");
    let Profiled {
        inner: outputs,
        profile,
    } = profiled;
    outputs.finish().expect("outputs close");
    Measured {
        simulated_s,
        wall_s: started.elapsed().as_secs_f64(),
        profile,
    }
}

fn bundled() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenarios/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// Every bundled scenario, without and with a recording; the profiles of all runs of
/// each kind, tick by tick.
fn scenarios(rrd_dir: &Path) {
    println!("\nwhole closed loop, every bundled scenario (its own seed), single thread");
    println!(
        "  {:<16} {:>8} {:>12} {:>12} {:>11} {:>8}",
        "scenario", "sim s", "RTF no rec", "RTF rec", "steps/tick", "finer"
    );
    let (mut plain, mut recorded) = (Profile::default(), Profile::default());
    for path in bundled() {
        let scenario = Scenario::load(&path).expect("a bundled scenario loads");
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let without = run(&scenario, None);
        let with = run(&scenario, Some(&rrd_dir.join(format!("{name}.rrd"))));
        let (steps, finer) = without.profile.steps();
        println!(
            "  {name:<16} {:>8.1} {:>11.1}× {:>11.1}× {:>11.2} {:>7.1}%",
            without.simulated_s,
            without.real_time_factor(),
            with.real_time_factor(),
            steps,
            100.0 * finer
        );
        plain.extend(&without.profile);
        recorded.extend(&with.profile);
    }
    println!(
        "\nper-stage profile, all scenarios without recording ({} ticks)",
        plain.len()
    );
    print!("{}", plain.table());
    println!(
        "\nper-stage profile, all scenarios with recording ({} ticks)",
        recorded.len()
    );
    print!("{}", recorded.table());
}

/// `clear_view` with `bunches − 1` more bunches along the row and `leaves` leaves
/// around them, run for its first `duration_s`: what nothing touches should cost
/// nothing.
fn sized_scene(bunches: usize, leaves: usize, duration_s: f64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/clear_view.toml");
    let mut scenario = Scenario::load(&path).expect("clear_view loads");
    scenario.meta.duration_s = duration_s;
    let first = scenario.scene.bunch[0].clone();
    for i in 1..bunches {
        scenario.scene.bunch.push(Bunch {
            name: format!("extra{i}"),
            attachment_m: [0.45, -0.75 - 0.16 * i as f64, 1.62],
            ..first.clone()
        });
    }
    for i in 0..leaves {
        let along = i / 2;
        scenario.scene.leaf.push(Leaf {
            name: format!("leaf{i}"),
            pose: PoseSpec {
                xyz: [
                    0.22 + 0.04 * (i % 2) as f64,
                    -0.70 - 0.08 * along as f64,
                    1.50 + 0.05 * (i % 2) as f64,
                ],
                rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            },
            compliant: i % 2 == 0,
            ..Leaf::default()
        });
    }
    scenario
}

fn scene_sizes() {
    const DURATION_S: f64 = 20.0;
    println!("\nscene size: clear_view's first {DURATION_S} s with bunches and leaves the robot does not touch");
    println!(
        "  {:<20} {:>8} {:>12} {:>10}",
        "bunches + leaves", "RTF", "physics µs", "vs 1 + 0"
    );
    let mut first = None;
    for (bunches, leaves) in [(1, 0), (3, 10), (6, 20), (12, 40)] {
        let m = run(&sized_scene(bunches, leaves, DURATION_S), None);
        let rtf = m.real_time_factor();
        let base = *first.get_or_insert(rtf);
        println!(
            "  {:<20} {:>7.1}× {:>12.1} {:>9.0}%",
            format!("{bunches} + {leaves}"),
            rtf,
            m.profile.stage("physics").map_or(0.0, |s| s.median_us),
            100.0 * rtf / base
        );
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    println!("load average before: {}", load());
    let rrd_dir = std::env::temp_dir().join(format!("vinebench-bench-{}", std::process::id()));
    std::fs::create_dir_all(&rrd_dir).expect("temp dir");
    scenarios(&rrd_dir);
    if !quick {
        scene_sizes();
    }
    let _ = std::fs::remove_dir_all(&rrd_dir);
    println!("\nload average after: {}", load());
}
