//! Every tick record of every bundled scenario, at two seeds, hashes to the value in
//! `tests/fingerprints.txt`: a refactor that claims to change no behaviour proves it
//! here, bit for bit (times, joint states, commands, wrenches, events and their
//! reasons). A change that is meant to alter behaviour rewrites the file with
//! `VINEBENCH_BLESS_FINGERPRINTS=1 cargo test --test fingerprints` and says why in its
//! commit message.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use vinebench::closed_loop::ClosedLoop;
use vinebench::record::EachTick;
use vinebench::scenario::Scenario;

/// The seeds each scenario is fingerprinted at.
const SEEDS: [u64; 2] = [1, 2];

/// 64-bit FNV-1a: small, fixed for all time and the same on every machine (std's
/// hasher promises neither).
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `scenarios/*.toml` (the robots of the sub-folders need third-party files).
fn bundled_scenarios() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(manifest_dir().join("scenarios"))
        .expect("scenarios/ is readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// One line of the fingerprint file: `FILE seed N ticks T hash H`. A record's `Debug`
/// text prints every float in its shortest round-trip form, so equal text means equal
/// bits.
fn fingerprint(path: &Path, seed: u64) -> String {
    let mut scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
    scenario.meta.seed = seed;
    let mut sim = ClosedLoop::new(&scenario).unwrap_or_else(|e| panic!("{e}"));
    let mut hash = Fnv1a::new();
    let mut ticks = 0_u64;
    let mut text = String::new();
    let mut hashing = EachTick::new(|_, record| {
        text.clear();
        write!(text, "{record:?}").expect("writing to a String");
        hash.write(text.as_bytes());
        ticks += 1;
    });
    sim.run(&mut [&mut hashing])
        .unwrap_or_else(|e| panic!("{e}"));
    let name = path.file_name().expect("a file").to_string_lossy();
    format!("{name} seed {seed} ticks {ticks} hash {:016x}", hash.0)
}

#[test]
fn every_tick_record_of_every_bundled_scenario_matches_its_fingerprint() {
    let runs: Vec<(PathBuf, u64)> = bundled_scenarios()
        .into_iter()
        .flat_map(|p| SEEDS.map(|s| (p.clone(), s)))
        .collect();
    assert!(runs.len() >= 2 * 11, "the bundled scenarios are missing");
    let next = std::sync::atomic::AtomicUsize::new(0);
    let lines = std::sync::Mutex::new(vec![String::new(); runs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..std::thread::available_parallelism().map_or(1, |n| n.get()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((path, seed)) = runs.get(i) else {
                    break;
                };
                let line = fingerprint(path, *seed);
                lines.lock().expect("no worker panicked")[i] = line;
            });
        }
    });
    let mut got = lines.into_inner().expect("no worker panicked").join("\n");
    got.push('\n');
    let file = manifest_dir().join("tests/fingerprints.txt");
    if std::env::var_os("VINEBENCH_BLESS_FINGERPRINTS").is_some() {
        std::fs::write(&file, &got).expect("writing tests/fingerprints.txt");
        return;
    }
    let want = std::fs::read_to_string(&file).unwrap_or_default();
    let differing: Vec<&str> = got
        .lines()
        .filter(|line| !want.lines().any(|w| w == *line))
        .collect();
    assert!(
        differing.is_empty() && want.lines().count() == got.lines().count(),
        "tick records changed (or tests/fingerprints.txt is stale) in:\n{}\n\
         If the change is meant to alter behaviour, rewrite the file with \
         VINEBENCH_BLESS_FINGERPRINTS=1 cargo test --test fingerprints and say why \
         in the commit message.",
        differing.join("\n")
    );
}
