//! Every scenario in `scenarios/` runs end to end and meets its own `[expect]`, keeping
//! the invariants every run must keep (joint position and velocity limits, no NaN, a
//! bounded wrench); the same seed twice gives an identical summary.

use std::path::PathBuf;

use vinebench::closed_loop::ClosedLoop;
use vinebench::judge::Summary;
use vinebench::scenario::Scenario;

fn scenario_files() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn run(scenario: &Scenario) -> Summary {
    let mut sim = ClosedLoop::new(scenario).unwrap();
    let mut summary = sim.run(|_| {}).unwrap();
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

#[test]
fn every_bundled_scenario_meets_its_expectations() {
    let files = scenario_files();
    assert!(!files.is_empty(), "no scenarios found");
    let mut failed = Vec::new();
    for path in &files {
        let scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
        let summary = run(&scenario);
        let failures = summary.failures(&scenario.expect, &scenario.judge);
        eprintln!(
            "{}: modes {}, {} harvested, {} queries, {:.1}× real time{}",
            path.display(),
            summary.mode_sequence(),
            summary.in_container,
            summary.queries,
            summary.real_time_factor(),
            if failures.is_empty() {
                String::new()
            } else {
                format!(" — FAILED: {failures:?}")
            }
        );
        if !failures.is_empty() {
            failed.push((path.clone(), failures, summary.table()));
        }
    }
    for (path, failures, table) in &failed {
        eprintln!("\n{}: {failures:?}\n{table}", path.display());
    }
    assert!(failed.is_empty(), "{} scenario(s) failed", failed.len());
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
