//! `vinebench`: the command line (declared in [`vinebench::cli`]). This file only
//! dispatches each verb to the library and reports errors in one format: `error:`,
//! the message, its causes, and the backtrace only with `--debug` or
//! `VINEBENCH_BACKTRACE=1`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{CommandFactory, Parser};
use nalgebra::{DVector, Isometry3, Translation3, Vector3};
use vinebench::campaign::report::{self, Problems};
use vinebench::cli::{
    CampaignArgs, CampaignCommand, CampaignMerge, Cli, Command, ImuChoice, ImuReplayArgs,
    ImuSynthArgs, RunArgs,
};
use vinebench::closed_loop::ClosedLoop;
use vinebench::outputs::{OutputPaths, RunOutputs};
use vinebench::progress::RunProgress;
use vinebench::scenario::Scenario;
use vinebench::BenchError;
use vinebench_controller::hqp::solver::LevelStatus;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};
use vinebench_controller::trajectory::Segment;

fn main() -> ExitCode {
    // A closed pipe (`vinebench defaults | head`) ends the program as it ends any Unix
    // tool, instead of a panic in print!.
    #[cfg(unix)]
    // SAFETY: called first, before any other thread exists; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let debug = cli.debug || std::env::var_os("VINEBENCH_BACKTRACE").is_some_and(|v| v == "1");
    // anyhow captures a backtrace when RUST_BACKTRACE is set; it is shown only on request.
    if debug && std::env::var_os("RUST_BACKTRACE").is_none() {
        // SAFETY: still single-threaded; nothing reads the environment concurrently.
        unsafe { std::env::set_var("RUST_LIB_BACKTRACE", "1") };
    }
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            report(&e, debug);
            ExitCode::FAILURE
        }
    }
}

/// Prints an error, each of several errors of one file, and their causes.
fn report(e: &anyhow::Error, debug: bool) {
    match e.downcast_ref::<BenchError>() {
        Some(BenchError::Several(errors)) => {
            for inner in errors {
                eprintln!("error: {inner}");
            }
        }
        _ => eprintln!("error: {e}"),
    }
    for cause in e.chain().skip(1) {
        eprintln!("  caused by: {cause}");
    }
    if debug {
        eprintln!("\nbacktrace:\n{}", e.backtrace());
    }
}

fn dispatch(command: Command) -> Result<ExitCode> {
    match command {
        Command::Run(args) => run(&args),
        Command::Check { files } => check(&files),
        Command::Defaults => {
            print!("{}", vinebench::defaults::annotated_defaults());
            Ok(ExitCode::SUCCESS)
        }
        Command::Figures { recordings, out } => figures(&recordings, &out),
        Command::Campaign(c) => campaign(c),
        Command::Demo { urdf } => {
            let urdf = urdf.unwrap_or_else(|| {
                vinebench_sim::bundled::path(vinebench_sim::bundled::DEFAULT_URDF)
            });
            demo(&urdf).map(|()| ExitCode::SUCCESS)
        }
        Command::ImuReplay(args) => imu_replay(&args),
        Command::ImuSynth(args) => imu_synth(&args),
        Command::ImuError { truth, estimate } => imu_error(&truth, &estimate),
        Command::Robot(args) => Ok(vinebench::robot_doctor::run(&args.command())?),
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "vinebench",
                &mut std::io::stdout(),
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Loads and builds each file as `run` would, without running it; lists every error.
fn check(paths: &[PathBuf]) -> Result<ExitCode> {
    let mut bad = 0;
    for path in paths {
        match Scenario::load(path).and_then(|s| ClosedLoop::new(&s).map(|_| s)) {
            Ok(s) => println!("ok: {}: {}", path.display(), s.meta.name),
            Err(e) => {
                bad += 1;
                report(&e.into(), false);
            }
        }
    }
    if bad > 0 {
        eprintln!("{bad} of {} file(s) have errors", paths.len());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

fn run(args: &RunArgs) -> Result<ExitCode> {
    let outputs_asked = OutputPaths {
        rrd: args.rrd.clone(),
        csv: args.csv.clone(),
        figures: args.figures.clone(),
    };
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(seed) = args.seed {
        scenario.meta.seed = seed;
    }
    let mut sim = ClosedLoop::new(&scenario)?;
    let mut outputs = RunOutputs::create(&outputs_asked, &sim.view(), &scenario, &args.scenario)?;
    let mut progress = RunProgress::new(scenario.meta.duration_s);
    let result = vinebench::run::judged(
        &mut sim,
        &scenario.judge,
        &mut [&mut outputs, &mut progress],
    );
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
        Ok(ExitCode::SUCCESS)
    } else {
        println!("\nexpect: NOT met");
        for f in &failures {
            println!("  - {f}");
        }
        Ok(ExitCode::FAILURE)
    }
}

/// `campaign FILE …`: run (or materialise) a campaign; `campaign merge …` joins shards.
fn campaign(command: CampaignCommand) -> Result<ExitCode> {
    use vinebench::campaign::run as campaign_run;
    if let Some(CampaignMerge::Merge { shards, out }) = command.merge {
        let (campaign, rows) = campaign_run::merge(&shards, &out)?;
        print!("{}", campaign_run::write_report(&campaign, &out, &rows)?);
        eprintln!("merged {} trials into {}", rows.len(), out.display());
        return Ok(problems_status(&rows));
    }
    campaign_file(command.run)
}

fn campaign_file(args: CampaignArgs) -> Result<ExitCode> {
    use vinebench::campaign::run::{self as campaign_run, RunOptions as CampaignOptions, Shard};
    use vinebench::campaign::Campaign;
    let path = args.file.context("campaign needs a campaign file")?;
    let mut campaign = Campaign::load(&path)?;
    if let Some(k) = args.materialize {
        print!(
            "{}",
            campaign_run::materialize(campaign, k, args.trials, args.from.as_deref())?
        );
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(trials) = args.trials {
        campaign = campaign.with_trials(trials);
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| anyhow::anyhow!("--shard: {e}"))?,
        None => Shard::from_env()
            .map_err(anyhow::Error::msg)?
            .unwrap_or(Shard::ALL),
    };
    let out = args.out.unwrap_or_else(|| {
        let name = path.file_stem().unwrap_or_default();
        let dir = PathBuf::from("campaign-out").join(name);
        if shard == Shard::ALL {
            dir
        } else {
            dir.join(format!("shard-{}", shard.index))
        }
    });
    let jobs = args.jobs.map(|j| j as usize);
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
    let (cells, all) = report::stats(&campaign, &rows);
    print!(
        "{}",
        report::summary_text(&cells, &all, &Problems::of(&rows))
    );
    Ok(problems_status(&rows))
}

/// Exit status 1 when a trial errored or broke an invariant (the rows are written all
/// the same).
fn problems_status(rows: &[vinebench::campaign::row::TrialRow]) -> ExitCode {
    if Problems::of(rows).any() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// `figures RUN.rrd... --out DIR`: the paper's figures of recorded runs.
fn figures(inputs: &[PathBuf], out: &Path) -> Result<ExitCode> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    for input in inputs {
        let figure = vinebench::rrd_read::figure_data(input)?;
        let stem = out.join(input.file_stem().unwrap_or_default());
        for written in figure.write(&stem)? {
            eprintln!("written: {}", written.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `imu-replay RAW.csv [gains]`: the on-board AHRS's orientations on stdout.
fn imu_replay(args: &ImuReplayArgs) -> Result<ExitCode> {
    use vinebench_controller::ahrs::AhrsGains;
    let mut gains = AhrsGains::default();
    gains.k_p = args.k_p.unwrap_or(gains.k_p);
    gains.k_i = args.k_i.unwrap_or(gains.k_i);
    gains.k_m = args.k_m.unwrap_or(gains.k_m);
    if args.plain {
        gains = AhrsGains::plain(gains.k_p, gains.k_i, gains.k_m);
    }
    gains
        .validate()
        .map_err(|e| anyhow::anyhow!("imu-replay gains: {e}"))?;
    print!("{}", vinebench::imu_data::replay_file(&args.raw, gains)?);
    Ok(ExitCode::SUCCESS)
}

/// `imu-synth --raw RAW.csv --truth TRUTH.csv [...]`: a reference recording.
fn imu_synth(args: &ImuSynthArgs) -> Result<ExitCode> {
    use vinebench::imu_data::{orientations_csv, raw_csv, write};
    use vinebench_sim::operator::reference::{self, ReferenceSpec, Segment as ImuSegment};
    let mut spec = ReferenceSpec::default();
    spec.duration_s = args.duration_s.unwrap_or(spec.duration_s);
    spec.dt_jitter = args.dt_jitter.unwrap_or(spec.dt_jitter);
    spec.segment = match args.imu {
        ImuChoice::Fore => ImuSegment::Fore,
        ImuChoice::Upper => ImuSegment::Upper,
    };
    spec.validate()
        .map_err(|e| anyhow::anyhow!("imu-synth: {e}"))?;
    let samples = reference::generate(&spec, args.seed);
    write(&args.raw, &raw_csv(&samples))?;
    write(
        &args.truth,
        &orientations_csv(samples.iter().map(|s| (s.t_s, s.truth))),
    )?;
    eprintln!(
        "written: {} and {} ({} samples, seed {})",
        args.raw.display(),
        args.truth.display(),
        samples.len(),
        args.seed
    );
    Ok(ExitCode::SUCCESS)
}

/// `imu-error TRUTH.csv ESTIMATE.csv`: the estimate's orientation error.
fn imu_error(truth: &Path, estimate: &Path) -> Result<ExitCode> {
    let e = vinebench::imu_data::compare_files(truth, estimate)?;
    println!(
        "samples {}\nrms_deg {:.4}\nmax_deg {:.4}\nheading_offset_deg {:.4}",
        e.samples,
        e.rms_rad.to_degrees(),
        e.max_rad.to_degrees(),
        e.heading_offset_rad.to_degrees()
    );
    Ok(ExitCode::SUCCESS)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn demo(urdf: &Path) -> Result<()> {
    let ts = 0.01;
    let text = vinebench_sim::bundled::read_to_string(urdf)
        .with_context(|| format!("{}: cannot read", urdf.display()))?;
    let model = RobotModel::from_urdf_str(&text, urdf, &ChainSpec::vinebench_right_arm())?;
    let limits = model.limits().to_vec();
    let mut ctl = ArmController::new(model.clone(), &ControllerConfig::default())?;
    let mut q = DVector::from_vec(vec![0.05, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2]);
    let start = *Kinematics::new(&model, &q)?.x_be();
    let reach = Vector3::new(0.25, -0.05, 0.20); // toward a bunch: forward and up
    let duration = 2.5;
    let segment = Segment {
        from: start,
        to: Isometry3::from_parts(
            Translation3::from(start.translation.vector + reach),
            start.rotation,
        ),
        duration_s: duration,
    };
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
        let reference = segment.sample(k as f64 * ts);
        let twist = reference.twist;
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
