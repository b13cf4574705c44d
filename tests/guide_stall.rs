//! The paper's experiment 1 with the bunch (and the leaf that hangs with it) moved 40 cm
//! to the left, hand-guiding asked for after the first failed query, and an arm that
//! barely yields to a push in G (translational damping 1e5 N·s/m: 30 N move the tool
//! 0.3 mm/s, as an arm pinned at its joint limits does not follow either). The person
//! pushes, tries another way, and the supervisor notices the contact without motion: it
//! gives the bunch up with that reason, long before the time limit, and the summary
//! says why. (With the arm's own damping this scene does not stall at seeds 1–10: the
//! arm follows and the bunch is harvested.)

use std::path::{Path, PathBuf};

use vinebench::closed_loop::ClosedLoop;
use vinebench::judge::BunchOutcome;
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::EventKind;

/// `scenarios/teleoperation.toml` with the bunch at y = +0.10 and its leaf with it, G
/// after one failed query, and the stiff arm.
fn stalling_scene() -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/teleoperation.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text.matches("-0.30,").count(),
        2,
        "the bunch's and the leaf's y"
    );
    let moved = text.replace("-0.30,", "0.10,");
    let stiff = "\n[supervisor]\nmax_queries = 1\n\n[controller.gains]\n\
                 k_d = [1e5, 1e5, 1e5, 27.0, 27.0, 27.0]\n";
    (moved + stiff, path)
}

/// A few seeds (it stalls at every seed of 1–20).
const SEEDS: [u64; 3] = [1, 7, 8];

#[test]
fn a_stalled_hand_guiding_gives_the_bunch_up_with_the_reason_before_the_time_limit() {
    let (text, path) = stalling_scene();
    for seed in SEEDS {
        let mut scenario = Scenario::parse(&text, &path).unwrap();
        scenario.meta.seed = seed;
        let mut sim = ClosedLoop::new(&scenario).unwrap();
        let summary = vinebench::run::judged(&mut sim, &scenario.judge, &mut []).unwrap();
        let stalled = summary
            .events
            .iter()
            .find(|e| {
                matches!(e.kind, EventKind::GaveUp(..))
                    && e.reason.starts_with("hand-guiding stalled: ")
            })
            .unwrap_or_else(|| panic!("seed {seed}: no stall\n{}", summary.table()));
        // 8 s of contact (the default guide_stall_s), the tool within 1 cm.
        assert!(
            stalled
                .reason
                .contains("of contact for 8 s, the tool moved "),
            "seed {seed}: {}",
            stalled.reason
        );
        assert!(
            summary.sim_time_s < scenario.meta.duration_s - 10.0,
            "seed {seed}: ran to {} s",
            summary.sim_time_s
        );
        match &summary.bunches[0] {
            BunchOutcome::GaveUp { reason, .. } => assert_eq!(reason, &stalled.reason),
            other => panic!("seed {seed}: {other:?}"),
        }
        let table = summary.table();
        assert!(
            table.contains("why: given up: hand-guiding stalled"),
            "seed {seed}: {table}"
        );
        assert!(!table.contains("not finished"), "{table}");
        assert!(
            summary.events.iter().any(|e| e.time_s == stalled.time_s
                && matches!(&e.kind, EventKind::Say(t) if t.contains("cannot be guided"))),
            "seed {seed}: the robot says so"
        );
    }
}
