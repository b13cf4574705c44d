//! One full control tick of the paper's stack on the 9-DoF right-arm chain:
//! kinematics + level-1 box (CBF ∩ velocity limits) + 6-D admittance level + HQP solve.
//!
//! `cargo bench -p vinebench-controller --bench tick`
//!
//! Criterion measures the tick on a moving reference in the two autonomous regimes (box
//! free, and joints at bounds), then a latency run times every tick of 30 closed loops
//! of each regime of [`regimes`] — box free, the fast harvesting reach (32 cm in 2.5 s,
//! which drives the 0.07 m/s torso lift and other joints into their bounds on two thirds
//! of the ticks), hand-guiding, teleoperation with camera centring — and prints median,
//! p90, p99 and max, and how many ticks the exact path did not solve (it must be 0),
//! then the same for the head's own 2-joint HQP. Each line ends with a checksum of
//! every command's bits: two builds that print the same one computed the same commands.
//!
//! Only the latency run, 3 runs per regime, one regime (e.g. under callgrind):
//! `TICK_RUNS=3 TICK_REGIME=hand <bench binary> latency-only` (a Criterion filter that
//! matches no benchmark).

mod regimes;

use criterion::Criterion;
use nalgebra::Vector3;
use regimes::{head_model, head_run, model, reach_reference, run, start_pose, Regime, TS};
use std::hint::black_box;
use vinebench_controller::hqp::solver::LevelStatus;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::spatial::Wrench;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand, TickOutput};

/// Criterion: a slow reach (box free) and a fast one (joints at bounds), looping.
fn criterion_ticks(c: &mut Criterion) {
    let model = model();
    let q0 = start_pose();
    let x0 = *Kinematics::new(&model, &q0).unwrap().x_be();
    let zero = Wrench::zeros();
    for (name, reach, duration) in [
        (
            "tick, box free (8 cm reach in 4 s)",
            Vector3::new(0.06, -0.02, 0.05),
            4.0,
        ),
        (
            "tick, joints at bounds (32 cm reach in 2.5 s)",
            Vector3::new(0.25, -0.05, 0.20),
            2.5,
        ),
    ] {
        let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
        let ticks = (duration / TS) as usize;
        let mut q = q0.clone();
        let mut k = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                let reference = reach_reference(&x0, reach, duration, k % ticks);
                let out = ctl
                    .tick(
                        black_box(&q),
                        ModeCommand::Autonomous {
                            reference: &reference,
                            wrench: &zero,
                        },
                    )
                    .unwrap();
                k += 1;
                q = if k % ticks == 0 {
                    q0.clone()
                } else {
                    &q + &out.solution.qdot * TS
                };
                black_box(out.solution.qdot[0])
            })
        });
    }
}

/// What a latency run saw in one regime.
#[derive(Default)]
struct Tally {
    samples_us: Vec<f64>,
    /// Ticks whose levels all kept every joint inside its box.
    free: usize,
    /// Ticks with a joint at a bound of the box.
    pinned: usize,
    /// Ticks some part of which was not solved by the exact path (a QP or a failure).
    not_exact: usize,
    /// Levels solved from the last tick's active set.
    warm_levels: usize,
    levels: usize,
    /// FNV-1a of every command's bits: equal across two builds iff their commands are
    /// bit-identical.
    checksum: Checksum,
}

/// FNV-1a over f64 bit patterns.
struct Checksum(u64);

impl Default for Checksum {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Checksum {
    fn add(&mut self, values: &[f64]) {
        for v in values {
            for byte in v.to_bits().to_le_bytes() {
                self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
}

impl Tally {
    fn add(&mut self, out: &TickOutput, took: std::time::Duration) {
        self.samples_us.push(took.as_secs_f64() * 1e6);
        let s = &out.solution;
        self.checksum.add(s.qdot.as_slice());
        if !s.solved_exactly() {
            self.not_exact += 1;
        } else if s
            .levels
            .iter()
            .all(|l| matches!(l.status, LevelStatus::ActiveSet { pinned_joints: 0 }))
        {
            self.free += 1;
        } else {
            self.pinned += 1;
        }
        self.levels += s.levels.len();
        self.warm_levels += s.levels.iter().filter(|l| l.warm_started).count();
    }

    fn print(&mut self, name: &str) {
        self.samples_us.sort_by(f64::total_cmp);
        let s = &self.samples_us;
        let at = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
        println!(
            "  {name:40} median {:5.1}, p90 {:5.1}, p99 {:5.1}, max {:6.1}  ({} ticks: {} box free, {} at bounds, {} not exact; {}/{} levels warm-started; commands #{:016x})",
            at(0.5), at(0.9), at(0.99), at(1.0), s.len(), self.free, self.pinned, self.not_exact,
            self.warm_levels, self.levels, self.checksum.0
        );
    }
}

/// Times every tick of 30 closed-loop runs of each regime (the fast reach is the one
/// the target is stated on), and of the head's own HQP, and prints the distributions.
fn latency_run() {
    let model = model();
    // TICK_RUNS=<k> runs each regime k times instead (fewer under callgrind).
    let runs: usize = std::env::var("TICK_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30);
    println!("\nlatency per tick (µs), {runs} runs of each regime:");
    // TICK_REGIME=<part of a name> times only the matching regimes (for profiling).
    let only = std::env::var("TICK_REGIME").unwrap_or_default();
    for regime in Regime::ALL.into_iter().filter(|r| r.name().contains(&only)) {
        let mut tally = Tally::default();
        for _ in 0..runs {
            run(&model, regime, |_, out, took| tally.add(out, took));
        }
        tally.print(regime.name());
    }
    const HEAD: &str = "head pointing (2 joints, own HQP)";
    if HEAD.contains(&only) {
        let head_model = head_model();
        let mut tally = Tally::default();
        for _ in 0..runs {
            head_run(&model, &head_model, |_, out, took| {
                tally.samples_us.push(took.as_secs_f64() * 1e6);
                tally.checksum.add(out.qdot.as_slice());
                tally.not_exact += usize::from(!out.hqp_ok);
            });
        }
        tally.print(HEAD);
    }
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    criterion_ticks(&mut criterion);
    criterion.final_summary();
    latency_run();
}
