//! `vinebench` command line: `run` a scenario end to end, `check` scenario files
//! (everything `run` does before the first tick), print the annotated `defaults`,
//! `demo` the on-board controller alone, or replay, synthesise and score IMU data
//! (`imu-replay`, `imu-synth`, `imu-error`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use nalgebra::{DVector, Isometry3, Translation3, Vector3};
use vinebench::closed_loop::ClosedLoop;
use vinebench::outputs::{OutputPaths, RunOutputs};
use vinebench::progress::RunProgress;
use vinebench::scenario::Scenario;
use vinebench_controller::hqp::solver::LevelStatus;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::tasks::admittance::Reference;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

const USAGE: &str =
    "usage: vinebench run SCENARIO.toml [--seed N] [--rrd PATH] [--figures DIR] [--csv PATH]
       vinebench figures RUN.rrd... --out DIR
       vinebench campaign CAMPAIGN.toml [--trials N] [--jobs J] [--shard K/N] [--out DIR]
       vinebench campaign CAMPAIGN.toml --materialize K
       vinebench campaign merge DIR... --out DIR
       vinebench check SCENARIO.toml...
       vinebench defaults
       vinebench demo [--urdf PATH]
       vinebench imu-replay RAW.csv [--k-p X] [--k-i X] [--k-m X] [--plain] > OUT.csv
       vinebench imu-synth --raw RAW.csv --truth TRUTH.csv [--seed N] [--duration-s S]
                           [--imu fore|upper] [--dt-jitter F]
       vinebench imu-error TRUTH.csv ESTIMATE.csv

  run       simulate a scenario end to end (supervisor, perception, HQP controller,
            physics), print its summary; exit status 1 if its [expect] is not met.
            --rrd PATH      record it (Rerun .rrd)
            --figures DIR   the paper's Fig. 5/6 of the run: DIR/<scenario>.png and .svg
            --csv PATH      the per-tick series (columns: docs/OUTPUTS.md)
  figures   the same figures from recordings: DIR/<recording name>.png and .svg
  campaign  randomised trials of a base scenario on every core (--jobs to limit),
            --trials per grid cell; results in DIR (default campaign-out/<name>):
            trials.csv, timings.csv, report.md, figures. --shard K/N (or Slurm's
            SLURM_ARRAY_TASK_ID/COUNT) runs trials K, K+N, ...; merge joins shards.
            --materialize K prints trial K as a scenario file
  check     validate scenario files: everything `run` does before the first tick
            (parameters, URDF and meshes, chain and frames, the world)
  defaults  print a scenario with every key at its default, each with a comment
  demo      the HQP controller alone on the right-arm chain: an autonomous reach, then
            hand-guiding under a 10 N push
  imu-replay  the on-board AHRS over raw 9-axis samples: t_s,q_w,q_x,q_y,q_z (body →
            earth, Hamilton; earth x east, y north, z up) on stdout; --k-p/--k-i/--k-m
            override its gains, --plain runs the textbook filter (formats:
            docs/OUTPUTS.md)
  imu-synth   a reference recording: 60 s (default) of seeded arm motion seen by one
            of the operator's IMUs (default the forearm's) with the documented MEMS
            noise model, and its true orientations
  imu-error   RMS and largest orientation error of an estimate against a truth file,
            after removing the best constant heading offset";

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("demo") => {
            let urdf = match args.get(1).map(String::as_str) {
                Some("--urdf") => args.get(2).context("--urdf needs a path")?.clone(),
                Some(other) => bail!("unknown argument `{other}`\n{USAGE}"),
                None => vinebench_sim::bundled::path(vinebench_sim::bundled::DEFAULT_URDF)
                    .to_string_lossy()
                    .into_owned(),
            };
            demo(&urdf)
        }
        Some("run") => {
            let path = args
                .get(1)
                .filter(|a| !a.starts_with("--"))
                .context(format!("run needs a scenario file\n{USAGE}"))?;
            let options = RunOptions::parse(&args[2..])?;
            run(Path::new(path), &options)
        }
        Some("figures") => figures(&args[1..]),
        Some("campaign") => campaign(&args[1..]),
        Some("check") => {
            if args.len() < 2 {
                bail!("check needs scenario files\n{USAGE}");
            }
            check(&args[1..])
        }
        Some("defaults") => {
            print!("{}", vinebench::defaults::annotated_defaults());
            Ok(())
        }
        Some("imu-replay") => imu_replay(&args[1..]),
        Some("imu-synth") => imu_synth(&args[1..]),
        Some("imu-error") => imu_error(&args[1..]),
        Some("-h" | "--help") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => bail!("unknown command `{other}`\n{USAGE}"),
    }
}

/// Loads and builds each file as `run` would, without running it.
fn check(paths: &[String]) -> Result<()> {
    let mut bad = 0;
    for path in paths {
        let built = Scenario::load(Path::new(path)).and_then(|s| ClosedLoop::new(&s).map(|_| s));
        match built {
            Ok(s) => println!("ok    {path}: {}", s.meta.name),
            Err(e) => {
                bad += 1;
                eprintln!("error {e}");
            }
        }
    }
    if bad > 0 {
        std::process::exit(1);
    }
    Ok(())
}

/// `run`'s flags.
#[derive(Debug, Default)]
struct RunOptions {
    seed: Option<u64>,
    outputs: OutputPaths,
}

impl RunOptions {
    fn parse(args: &[String]) -> Result<Self> {
        let mut options = Self::default();
        let mut rest = args.iter();
        while let Some(flag) = rest.next() {
            let mut value = || {
                rest.next()
                    .map(String::as_str)
                    .with_context(|| format!("{flag} needs a value\n{USAGE}"))
            };
            match flag.as_str() {
                "--seed" => {
                    options.seed = Some(value()?.parse::<u64>().context("--seed needs an integer")?)
                }
                "--rrd" => options.outputs.rrd = Some(PathBuf::from(value()?)),
                "--csv" => options.outputs.csv = Some(PathBuf::from(value()?)),
                "--figures" => options.outputs.figures = Some(PathBuf::from(value()?)),
                other => bail!("unknown argument `{other}`\n{USAGE}"),
            }
        }
        Ok(options)
    }
}

fn run(path: &Path, options: &RunOptions) -> Result<()> {
    let mut scenario = Scenario::load(path)?;
    if let Some(seed) = options.seed {
        scenario.meta.seed = seed;
    }
    let mut sim = ClosedLoop::new(&scenario)?;
    let mut outputs = RunOutputs::create(&options.outputs, &sim, &scenario, path)?;
    let mut progress = RunProgress::new(scenario.meta.duration_s);
    let result = sim.run_with(|sim, r| {
        outputs.tick(sim, r);
        progress.tick(r);
    });
    progress.finish();
    let mut summary = match result {
        Ok(summary) => summary,
        Err(e) => {
            outputs.abandon();
            return Err(e.into());
        }
    };
    for written in outputs.finish()? {
        eprintln!("written: {}", written.display());
    }
    summary.name = scenario.meta.name.clone();
    print!("{}", summary.table());
    let failures = summary.failures(&scenario.expect, &scenario.judge);
    if failures.is_empty() {
        println!("\nexpect: met");
        Ok(())
    } else {
        println!("\nexpect: NOT met");
        for f in &failures {
            println!("  - {f}");
        }
        std::process::exit(1);
    }
}

/// The input paths and the `--out DIR` of `figures` and `campaign merge`.
fn inputs_and_out(args: &[String], command: &str) -> Result<(Vec<PathBuf>, PathBuf)> {
    let mut inputs = Vec::new();
    let mut out = None;
    let mut rest = args.iter();
    while let Some(a) = rest.next() {
        match a.as_str() {
            "--out" => {
                out = Some(PathBuf::from(
                    rest.next().context("--out needs a directory")?,
                ))
            }
            flag if flag.starts_with("--") => bail!("unknown argument `{flag}`\n{USAGE}"),
            path => inputs.push(PathBuf::from(path)),
        }
    }
    let out = out.context(format!("{command} needs --out DIR\n{USAGE}"))?;
    Ok((inputs, out))
}

/// `campaign merge DIR... --out DIR`: shards joined into what one run writes.
fn campaign_merge(args: &[String]) -> Result<()> {
    use vinebench::campaign::run as campaign_run;
    let (dirs, out) = inputs_and_out(args, "campaign merge")?;
    let (campaign, rows) = campaign_run::merge(&dirs, &out)?;
    print!("{}", campaign_run::write_report(&campaign, &out, &rows)?);
    eprintln!("merged {} trials into {}", rows.len(), out.display());
    Ok(())
}

/// `campaign FILE …`: run (or materialise) a campaign; `campaign merge …` joins shards.
fn campaign(args: &[String]) -> Result<()> {
    use vinebench::campaign::run::{self as campaign_run, RunOptions as CampaignOptions, Shard};
    use vinebench::campaign::Campaign;
    if args.first().map(String::as_str) == Some("merge") {
        return campaign_merge(&args[1..]);
    }
    let path = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .context(format!("campaign needs a campaign file\n{USAGE}"))?;
    let mut campaign = Campaign::load(Path::new(path))?;
    let (mut jobs, mut shard, mut out, mut materialize) = (None, None, None, None);
    let mut rest = args[1..].iter();
    while let Some(flag) = rest.next() {
        let mut value = || {
            rest.next()
                .map(String::as_str)
                .with_context(|| format!("{flag} needs a value\n{USAGE}"))
        };
        let whole = |v: &str, what: &str| {
            v.parse::<usize>()
                .with_context(|| format!("{what} needs a whole number"))
        };
        match flag.as_str() {
            "--trials" => campaign = campaign.with_trials(whole(value()?, "--trials")?),
            "--jobs" => jobs = Some(whole(value()?, "--jobs")?.max(1)),
            "--shard" => shard = Some(Shard::parse(value()?).map_err(anyhow::Error::msg)?),
            "--out" => out = Some(PathBuf::from(value()?)),
            "--materialize" => materialize = Some(whole(value()?, "--materialize")?),
            other => bail!("unknown argument `{other}`\n{USAGE}"),
        }
    }
    if let Some(k) = materialize {
        if k >= campaign.total() {
            bail!(
                "--materialize {k}: the campaign has {} trials",
                campaign.total()
            );
        }
        print!("{}", campaign.materialize(k)?);
        return Ok(());
    }
    let shard = match shard {
        Some(s) => s,
        None => Shard::from_env()
            .map_err(anyhow::Error::msg)?
            .unwrap_or(Shard::ALL),
    };
    let out = out.unwrap_or_else(|| {
        let name = Path::new(path).file_stem().unwrap_or_default();
        let dir = PathBuf::from("campaign-out").join(name);
        if shard == Shard::ALL {
            dir
        } else {
            dir.join(format!("shard-{}", shard.index))
        }
    });
    let options = CampaignOptions {
        jobs,
        shard,
        out: out.clone(),
        progress: true,
    };
    let trials = shard.trials(campaign.total()).count();
    eprintln!(
        "campaign {}: {trials} of {} trials (shard {}/{}) into {}",
        campaign.file.campaign.name,
        campaign.total(),
        shard.index,
        shard.count,
        out.display()
    );
    let start = Instant::now();
    let rows = campaign_run::run(&campaign, &options)?;
    let wall_s = start.elapsed().as_secs_f64();
    eprintln!(
        "{} trials in {wall_s:.1} s: {:.1} trials/min on {} thread(s)",
        rows.len(),
        rows.len() as f64 / wall_s * 60.0,
        jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
    );
    let (cells, all) = vinebench::campaign::report::stats(&campaign, &rows);
    print!(
        "{}",
        vinebench::campaign::report::summary_text(&cells, &all)
    );
    Ok(())
}

/// `figures RUN.rrd... --out DIR`: the paper's figures of recorded runs.
fn figures(args: &[String]) -> Result<()> {
    let (inputs, out) = inputs_and_out(args, "figures")?;
    if inputs.is_empty() {
        bail!("figures needs recordings\n{USAGE}");
    }
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    for input in &inputs {
        let figure = vinebench::rrd_read::figure_data(input)?;
        let stem = out.join(input.file_stem().unwrap_or_default());
        for written in figure.write(&stem)? {
            eprintln!("written: {}", written.display());
        }
    }
    Ok(())
}

/// `imu-replay RAW.csv [gains]`: the on-board AHRS's orientations on stdout.
fn imu_replay(args: &[String]) -> Result<()> {
    use vinebench_controller::ahrs::AhrsGains;
    let path = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .context(format!("imu-replay needs a raw sample file\n{USAGE}"))?;
    let mut gains = AhrsGains::default();
    let mut rest = args[1..].iter();
    while let Some(flag) = rest.next() {
        let mut number = || -> Result<f64> {
            let v = rest
                .next()
                .with_context(|| format!("{flag} needs a value\n{USAGE}"))?;
            v.parse::<f64>()
                .with_context(|| format!("{flag}: `{v}` is not a number"))
        };
        match flag.as_str() {
            "--k-p" => gains.k_p = number()?,
            "--k-i" => gains.k_i = number()?,
            "--k-m" => gains.k_m = number()?,
            "--plain" => gains = AhrsGains::plain(gains.k_p, gains.k_i, gains.k_m),
            other => bail!("unknown argument `{other}`\n{USAGE}"),
        }
    }
    gains
        .validate()
        .map_err(|e| anyhow::anyhow!("imu-replay gains: {e}"))?;
    print!(
        "{}",
        vinebench::imu_data::replay_file(Path::new(path), gains)?
    );
    Ok(())
}

/// `imu-synth --raw RAW.csv --truth TRUTH.csv [...]`: a reference recording.
fn imu_synth(args: &[String]) -> Result<()> {
    use vinebench_sim::operator::reference::{self, ReferenceSpec, Segment};
    let (mut spec, mut seed) = (ReferenceSpec::default(), 1u64);
    let (mut raw, mut truth) = (None, None);
    let mut rest = args.iter();
    while let Some(flag) = rest.next() {
        let mut value = || {
            rest.next()
                .map(String::as_str)
                .with_context(|| format!("{flag} needs a value\n{USAGE}"))
        };
        let number = |v: &str| {
            v.parse::<f64>()
                .with_context(|| format!("{flag}: `{v}` is not a number"))
        };
        match flag.as_str() {
            "--raw" => raw = Some(PathBuf::from(value()?)),
            "--truth" => truth = Some(PathBuf::from(value()?)),
            "--seed" => seed = value()?.parse().context("--seed needs an integer")?,
            "--duration-s" => spec.duration_s = number(value()?)?,
            "--dt-jitter" => spec.dt_jitter = number(value()?)?,
            "--imu" => {
                spec.segment = match value()? {
                    "fore" => Segment::Fore,
                    "upper" => Segment::Upper,
                    other => bail!("--imu: `{other}` is neither `fore` nor `upper`"),
                }
            }
            other => bail!("unknown argument `{other}`\n{USAGE}"),
        }
    }
    let (raw, truth) = (
        raw.context(format!("imu-synth needs --raw PATH\n{USAGE}"))?,
        truth.context(format!("imu-synth needs --truth PATH\n{USAGE}"))?,
    );
    spec.validate()
        .map_err(|e| anyhow::anyhow!("imu-synth: {e}"))?;
    let samples = reference::generate(&spec, seed);
    use vinebench::imu_data::{orientations_csv, raw_csv, write};
    write(&raw, &raw_csv(&samples))?;
    write(
        &truth,
        &orientations_csv(samples.iter().map(|s| (s.t_s, s.truth))),
    )?;
    eprintln!(
        "written: {} and {} ({} samples, seed {seed})",
        raw.display(),
        truth.display(),
        samples.len()
    );
    Ok(())
}

/// `imu-error TRUTH.csv ESTIMATE.csv`: the estimate's orientation error.
fn imu_error(args: &[String]) -> Result<()> {
    let [truth, estimate] = args else {
        bail!("imu-error needs a truth file and an estimate file\n{USAGE}");
    };
    let e = vinebench::imu_data::compare_files(Path::new(truth), Path::new(estimate))?;
    println!(
        "samples {}\nrms_deg {:.4}\nmax_deg {:.4}\nheading_offset_deg {:.4}",
        e.samples,
        e.rms_rad.to_degrees(),
        e.max_rad.to_degrees(),
        e.heading_offset_rad.to_degrees()
    );
    Ok(())
}

/// Quintic (minimum-jerk) blend s(τ), ṡ, s̈ for τ = t/T ∈ [0, 1].
fn min_jerk(t: f64, duration: f64) -> (f64, f64, f64) {
    let tau = (t / duration).clamp(0.0, 1.0);
    let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau).powi(2) / duration;
    let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (duration * duration);
    (s, ds, dds)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn demo(urdf: &str) -> Result<()> {
    let ts = 0.01;
    let text = vinebench_sim::bundled::read_to_string(Path::new(urdf))
        .with_context(|| format!("{urdf}: cannot read"))?;
    let model = RobotModel::from_urdf_str(&text, urdf, &ChainSpec::vinebench_right_arm())?;
    let limits = model.limits().to_vec();
    let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default())?;
    let mut q = DVector::from_vec(vec![0.05, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2]);
    let start = *Kinematics::new(&model, &q)?.x_be();
    let reach = Vector3::new(0.25, -0.05, 0.20); // toward a bunch: forward and up
    let duration = 2.5;

    println!(
        "vinebench controller demo — {} ({} DoF chain {} → {})",
        model.robot_name(),
        model.dof(),
        model.chain().base_link,
        model.chain().tip_link
    );
    println!("paper gains: K_M = diag(20,20,20,3,3,3), K_D = diag(253,253,253,27,27,27), K_P = 0, Ts = 10 ms\n");

    let mut tick_us = Vec::new();
    let (mut peak_speed, mut worst_tracking) = (0.0f64, 0.0f64);
    let mut how = std::collections::BTreeMap::<String, usize>::new();
    let mut worst_margin = f64::INFINITY;
    let zero = Wrench::zeros();
    let mut last = (start, Twist::zeros());
    for k in 0..=((duration + 0.5) / ts) as usize {
        let (s, ds, dds) = min_jerk(k as f64 * ts, duration);
        let pose = Isometry3::from_parts(
            Translation3::from(start.translation.vector + reach * s),
            start.rotation,
        );
        let mut twist = Twist::zeros();
        let mut accel = Twist::zeros();
        twist.fixed_rows_mut::<3>(0).copy_from(&(reach * ds));
        accel.fixed_rows_mut::<3>(0).copy_from(&(reach * dds));
        let reference = Reference { pose, twist, accel };
        let t0 = Instant::now();
        let out = ctl.tick(
            &q,
            ModeCommand::Autonomous {
                reference: &reference,
                wrench: &zero,
            },
        )?;
        tick_us.push(t0.elapsed().as_secs_f64() * 1e6);
        let v = Twist::from(out.kinematics.j_be() * &out.solution.qdot);
        peak_speed = peak_speed.max(v.fixed_rows::<3>(0).norm());
        worst_tracking = worst_tracking.max((v - twist).fixed_rows::<3>(0).norm());
        let level = match &out.solution.levels[0].status {
            LevelStatus::ActiveSet { pinned_joints: 0 } => "active set, box free".to_string(),
            LevelStatus::ActiveSet { pinned_joints } => {
                format!("active set, {pinned_joints} joint(s) at a bound")
            }
            other => format!("Clarabel QP ({other:?})"),
        };
        *how.entry(format!("{level}; min-norm {:?}", out.solution.min_norm))
            .or_default() += 1;
        q += &out.solution.qdot * ts;
        for (i, l) in limits.iter().enumerate() {
            worst_margin = worst_margin
                .min(q[i] - l.position_min)
                .min(l.position_max - q[i]);
        }
        last = (reference.pose, v);
    }
    let reached = Kinematics::new(&model, &q)?.x_be().translation.vector;
    tick_us.sort_by(f64::total_cmp);
    println!(
        "autonomous reach of {:.0} cm in {duration} s (min-jerk reference, admittance level):",
        reach.norm() * 100.0
    );
    println!(
        "  final TCP error            {:8.3} mm",
        (reached - last.0.translation.vector).norm() * 1e3
    );
    println!(
        "  peak TCP speed             {:8.1} cm/s",
        peak_speed * 100.0
    );
    println!(
        "  worst |v − v^d| (linear)   {:8.2} cm/s  (non-zero only where the joint box binds)",
        worst_tracking * 100.0
    );
    println!("  how the ticks were solved:");
    for (what, count) in &how {
        println!("    {count:4} × {what}");
    }
    println!("  worst joint-limit margin   {:8.4} rad|m", worst_margin);
    println!("  tick time                  median {:.1} µs, p99 {:.1} µs (debug timing, not a benchmark)\n",
        percentile(&tick_us, 0.5), percentile(&tick_us, 0.99));

    let push = Wrench::new(0.0, 10.0, 0.0, 0.0, 0.0, 0.0);
    let mut v = last.1;
    for _ in 0..200 {
        let out = ctl.tick(&q, ModeCommand::HandGuiding { wrench: &push })?;
        v = Twist::from(out.kinematics.j_be() * &out.solution.qdot);
        q += &out.solution.qdot * ts;
    }
    println!("hand-guiding, 10 N push along +y for 2 s:");
    println!(
        "  settled TCP velocity       ({:.2}, {:.2}, {:.2}) cm/s",
        v[0] * 100.0,
        v[1] * 100.0,
        v[2] * 100.0
    );
    println!(
        "  expected K_D⁻¹ h           (0.00, {:.2}, 0.00) cm/s",
        10.0 / 253.0 * 100.0
    );
    Ok(())
}
