//! The paper's experiment 1 with the bunch (and the leaf that hangs with it) moved 40 cm
//! to the left: at some seeds hand-guiding pins the arm at joint limits and the
//! person's push does not move the tool. The supervisor notices the contact without
//! motion and gives the bunch up with that reason, long before the time limit, and the
//! summary says why.

use std::path::{Path, PathBuf};

use vinebench::closed_loop::ClosedLoop;
use vinebench::judge::BunchOutcome;
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::EventKind;

/// `scenarios/teleoperation.toml` with the bunch at y = +0.10 and its leaf with it.
pub fn moved_left() -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/teleoperation.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text.matches("-0.30,").count(),
        2,
        "the bunch's and the leaf's y"
    );
    (text.replace("-0.30,", "0.10,"), path)
}

/// Seeds at which the scene stalls in G (measured: see docs/ARCHITECTURE.md, the FSM).
const STALLING_SEEDS: [u64; 3] = [7, 8, 0];

#[test]
fn a_stalled_hand_guiding_gives_the_bunch_up_with_the_reason_before_the_time_limit() {
    let (text, path) = moved_left();
    for seed in STALLING_SEEDS {
        let mut scenario = Scenario::parse(&text, &path).unwrap();
        scenario.meta.seed = seed;
        let mut sim = ClosedLoop::new(&scenario).unwrap();
        let summary = sim.run(|_| {}).unwrap();
        let stalled = summary
            .events
            .iter()
            .find(|e| {
                matches!(e.kind, EventKind::GaveUp(_))
                    && e.reason.starts_with("hand-guiding stalled: ")
            })
            .unwrap_or_else(|| panic!("seed {seed}: no stall\n{}", summary.table()));
        // 8 s of contact (the default guide_stall_s), the tool within 1 cm.
        assert!(
            stalled.reason.contains("of contact for 8 s, the tool moved "),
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
    }
}
