//! A campaign on a real Slurm: `examples/slurm/campaign.sbatch` submitted as a job
//! array of three shards with `sbatch --wait`, its dependent merge job waited for, and
//! the merged `trials.csv` and `report.md` compared byte for byte with one local run.
//! Needs a running Slurm (`examples/slurm/local-cluster.sh up`, which `.ci/run` does);
//! skipped without one unless VINEBENCH_REQUIRE_EXTERNAL=1.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use vinebench::campaign::run::{self, RunOptions, Shard};
use vinebench::campaign::Campaign;

#[path = "support/external.rs"]
mod external;

fn slurm_is_up() -> bool {
    Command::new("sinfo")
        .args(["-h", "-o", "%t"])
        .output()
        .is_ok_and(|o| {
            let states = String::from_utf8_lossy(&o.stdout);
            o.status.success() && ["idle", "mix", "alloc"].iter().any(|s| states.contains(s))
        })
}

#[test]
fn a_slurm_job_array_gives_the_rows_of_a_local_run() {
    if !slurm_is_up() {
        external::missing(
            "a running Slurm",
            "examples/slurm/local-cluster.sh up (Debian slurm-wlm and munge)",
        );
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("tests/fixtures/campaign_small.toml");
    let dir = std::env::temp_dir().join(format!("vinebench-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("results");
    let submit = Command::new("sbatch")
        .current_dir(&root)
        .env("VINEBENCH", env!("CARGO_BIN_EXE_vinebench"))
        .arg("--wait")
        .arg("--array=0-2")
        .arg(format!("--output={}/task-%a.out", dir.display()))
        .arg("examples/slurm/campaign.sbatch")
        .arg(&file)
        .arg(&out)
        .output()
        .unwrap();
    let log = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap_or_default();
    assert!(
        submit.status.success(),
        "sbatch: {}{}\ntask 0: {}",
        String::from_utf8_lossy(&submit.stdout),
        String::from_utf8_lossy(&submit.stderr),
        log("task-0.out")
    );
    // The array is done; the merge job it submitted runs after it.
    let merged = out.join("merged");
    let start = Instant::now();
    while !(merged.join("report.md").exists() && merged.join("trials.csv").exists()) {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no merge after 300 s: {}",
            std::fs::read_to_string(out.join("merge.out")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    // The report is written last; wait until the merge job has left the queue.
    while Command::new("squeue")
        .args(["-h", "-n", "vinebench-merge"])
        .output()
        .is_ok_and(|o| !o.stdout.is_empty())
    {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "merge job still queued"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    for k in 0..3 {
        assert!(
            out.join(format!("shard-{k}/trials.csv")).exists(),
            "shard {k}"
        );
    }

    let campaign = Campaign::load(&file).unwrap();
    let local = dir.join("local");
    run::run(
        &campaign,
        &RunOptions {
            jobs: Some(2),
            shard: Shard::ALL,
            out: local.clone(),
            progress: false,
        },
    )
    .unwrap();
    for f in ["trials.csv", "report.md"] {
        let a = std::fs::read_to_string(local.join(f)).unwrap();
        let b = std::fs::read_to_string(merged.join(f)).unwrap();
        assert_eq!(a, b, "{f}: the Slurm run and the local run differ");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
