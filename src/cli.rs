//! The `vinebench` command line, declared with clap: every verb and flag has its
//! `--help`, a wrong flag gets clap's error and exit status 2, and `vinebench
//! completions SHELL` prints a completion script. The binary (`src/main.rs`) only
//! dispatches.
//!
//! Exit status: 0 done, 1 an error or a run that did not meet its `[expect]` (a `check`
//! that found errors, a campaign with a trial that errored or broke an invariant), 2 a
//! usage error.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Headless test bench for human–robot shared control of a grape-harvesting dual-arm
/// robot: scenarios run end to end (supervisor in modes A/T/G, perception, HQP
/// controller, physics), judged against their `[expect]`, recorded for Rerun.
#[derive(Debug, Parser)]
#[command(name = "vinebench", version, propagate_version = true)]
#[command(
    after_help = "Exit status: 0 done, 1 an error or an [expect] not met, 2 a usage error.\n\
                        Docs: README.md and docs/ in the repository."
)]
pub struct Cli {
    /// On an error, print where in the code it arose too (its backtrace); the same as
    /// VINEBENCH_BACKTRACE=1.
    #[arg(long, global = true)]
    pub debug: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a scenario end to end and print its summary; exit status 1 if its
    /// [expect] is not met.
    Run(RunArgs),
    /// Validate scenario files: everything `run` does before the first tick
    /// (parameters, URDF and meshes, chain and frames, the world); every error found.
    Check {
        /// Scenario files.
        #[arg(required = true, value_name = "SCENARIO.toml")]
        files: Vec<PathBuf>,
    },
    /// Print a scenario with every key at its default, each with a comment (its unit
    /// and default); the output parses and runs.
    Defaults,
    /// Draw the paper's Fig. 5 / 6 from recordings: DIR/<recording name>.png and .svg.
    Figures {
        /// Recordings written by `run --rrd`.
        #[arg(required = true, value_name = "RUN.rrd")]
        recordings: Vec<PathBuf>,
        /// Folder of the figures (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Randomised trials of a base scenario on every core; `campaign merge` joins
    /// shards.
    Campaign(CampaignCommand),
    /// The HQP controller alone on the right-arm chain: an autonomous reach, then
    /// hand-guiding under a 10 N push.
    Demo {
        /// The robot's URDF (default: the bundled dual-arm robot).
        #[arg(long, value_name = "PATH")]
        urdf: Option<PathBuf>,
    },
    /// Run the on-board AHRS over raw 9-axis samples; writes t_s,q_w,q_x,q_y,q_z
    /// (body → earth, Hamilton; earth x east, y north, z up) on stdout.
    ImuReplay(ImuReplayArgs),
    /// Write a reference recording: seeded arm motion seen by one of the operator's
    /// IMUs with the documented MEMS noise model, and its true orientations.
    ImuSynth(ImuSynthArgs),
    /// RMS and largest orientation error of an estimate against a truth file, after
    /// removing the best constant heading offset.
    ImuError {
        /// True orientations (t_s,q_w,q_x,q_y,q_z).
        #[arg(value_name = "TRUTH.csv")]
        truth: PathBuf,
        /// Estimated orientations, same format.
        #[arg(value_name = "ESTIMATE.csv")]
        estimate: PathBuf,
    },
    /// Check a robot profile as a scenario would load it: the chain, tool, F/T frame,
    /// cameras, head and harvest axes in words, where bunches are reachable, and every
    /// problem with its fix (exit status 1 when there are problems). `--new NAME
    /// --urdf PATH` writes a starting profile instead.
    Robot(RobotArgs),
    /// Print a shell completion script (e.g. `vinebench completions bash >
    /// ~/.local/share/bash-completion/completions/vinebench`).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

/// `run`'s arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file.
    #[arg(value_name = "SCENARIO.toml")]
    pub scenario: PathBuf,
    /// Seed of every noise stream (default: the file's `[scenario] seed`).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Record the run for Rerun (.rrd); its folder is created if missing.
    #[arg(long, value_name = "PATH")]
    pub rrd: Option<PathBuf>,
    /// Draw the paper's Fig. 5/6 of the run into DIR (PNG and SVG, named after the
    /// scenario file and the robot).
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// Write the per-tick series (columns: docs/OUTPUTS.md); its folder is created if
    /// missing.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
}

/// `robot PROFILE [--out DIR] [grid]` or `robot --new NAME --urdf PATH [--out FILE]`.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// The profile: a bundled name (vinebench_dual_arm, tiago_dual) or a profile file's
    /// path, as a scenario's `robot` key takes it.
    #[arg(
        value_name = "PROFILE",
        required_unless_present = "new",
        conflicts_with = "new"
    )]
    pub profile: Option<String>,
    /// The doctor: folder of the reachability map, <name>-reach.png, .svg and .csv
    /// (created if missing). With --new: the profile file to write (default stdout).
    #[arg(long, value_name = "DIR|FILE")]
    pub out: Option<PathBuf>,
    /// The map's grid of bunch cut points in the base frame, forward, m (default
    /// 0.2:1.2:0.1; 0.05 for a finer map).
    #[arg(long, value_name = "FROM:TO:STEP", conflicts_with = "new")]
    pub x: Option<crate::robot_doctor::Steps>,
    /// ... left, m (default -0.8:0.8:0.1).
    #[arg(
        long,
        value_name = "FROM:TO:STEP",
        conflicts_with = "new",
        allow_hyphen_values = true
    )]
    pub y: Option<crate::robot_doctor::Steps>,
    /// ... the heights, one panel each, m (default 0.8:1.6:0.2).
    #[arg(long, value_name = "FROM:TO:STEP", conflicts_with = "new")]
    pub z: Option<crate::robot_doctor::Steps>,
    /// Write a commented starting profile called NAME, guessed from --urdf.
    #[arg(long, value_name = "NAME", requires = "urdf")]
    pub new: Option<String>,
    /// With --new: the robot's URDF.
    #[arg(long, value_name = "PATH", requires = "new")]
    pub urdf: Option<PathBuf>,
    /// With --new: overwrite an existing --out file.
    #[arg(long, requires = "new")]
    pub force: bool,
}

impl RobotArgs {
    /// What the arguments ask of [`crate::robot_doctor::run`].
    pub fn command(&self) -> crate::robot_doctor::RobotCommand {
        use crate::robot_doctor::{DoctorOptions, Grid, RobotCommand};
        if let (Some(name), Some(urdf)) = (&self.new, &self.urdf) {
            return RobotCommand::New {
                name: name.clone(),
                urdf: urdf.clone(),
                out: self.out.clone(),
                force: self.force,
            };
        }
        let defaults = Grid::default();
        RobotCommand::Doctor(DoctorOptions {
            profile: self.profile.clone().unwrap_or_default(),
            out: self.out.clone(),
            grid: Grid {
                x: self.x.unwrap_or(defaults.x),
                y: self.y.unwrap_or(defaults.y),
                z: self.z.unwrap_or(defaults.z),
            },
        })
    }
}

/// `campaign FILE [...]` or `campaign merge DIR... --out DIR`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignCommand {
    /// `merge`.
    #[command(subcommand)]
    pub merge: Option<CampaignMerge>,
    /// The campaign to run.
    #[command(flatten)]
    pub run: CampaignArgs,
}

/// `campaign merge`.
#[derive(Debug, Subcommand)]
pub enum CampaignMerge {
    /// Join the shards of one campaign into what one run writes.
    Merge {
        /// The shards' output folders.
        #[arg(required = true, value_name = "DIR")]
        shards: Vec<PathBuf>,
        /// Folder of the merged results.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// `campaign FILE`'s arguments.
#[derive(Debug, Args)]
pub struct CampaignArgs {
    /// The campaign file.
    #[arg(required = true, value_name = "CAMPAIGN.toml")]
    pub file: Option<PathBuf>,
    /// Trials per grid cell (default: the file's `trials`).
    #[arg(long, value_name = "N")]
    pub trials: Option<usize>,
    /// Worker threads (default: every core).
    #[arg(long, value_name = "J", value_parser = clap::value_parser!(u64).range(1..))]
    pub jobs: Option<u64>,
    /// Run trials K, K+N, K+2N, ... only (default: Slurm's SLURM_ARRAY_TASK_ID/COUNT,
    /// else all).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Results folder: trials.csv, timings.csv, report.md, figures (default
    /// campaign-out/<file name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print trial K as a scenario file instead of running the campaign. Its grid cell
    /// depends on the trials per cell of the run it belongs to: give that run's
    /// results (--from) or its --trials.
    #[arg(long, value_name = "K")]
    pub materialize: Option<usize>,
    /// With --materialize: the results folder of the run the trial belongs to (its
    /// manifest.toml gives the trials per cell and names the campaign file).
    #[arg(long, value_name = "DIR", requires = "materialize")]
    pub from: Option<PathBuf>,
}

/// `imu-replay`'s arguments.
#[derive(Debug, Args)]
pub struct ImuReplayArgs {
    /// Raw samples: t_s,gyr_{x,y,z}_rad_s,acc_{x,y,z}_m_s2,mag_{x,y,z}_uT.
    #[arg(value_name = "RAW.csv")]
    pub raw: PathBuf,
    /// The textbook filter's proportional gain (default 0.5).
    #[arg(long = "k-p", value_name = "X", requires = "plain")]
    pub k_p: Option<f64>,
    /// The textbook filter's integral gain (gyro bias; default 0.02).
    #[arg(long = "k-i", value_name = "X", requires = "plain")]
    pub k_i: Option<f64>,
    /// The textbook filter's magnetometer gain (default 1).
    #[arg(long = "k-m", value_name = "X", requires = "plain")]
    pub k_m: Option<f64>,
    /// The textbook Mahony filter (the baseline) instead of the on-board filter.
    #[arg(long)]
    pub plain: bool,
}

/// Which of the operator's IMUs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ImuChoice {
    /// The forearm's.
    Fore,
    /// The upper arm's.
    Upper,
}

/// `imu-synth`'s arguments.
#[derive(Debug, Args)]
pub struct ImuSynthArgs {
    /// Where to write the raw samples.
    #[arg(long, value_name = "RAW.csv")]
    pub raw: PathBuf,
    /// Where to write the true orientations.
    #[arg(long, value_name = "TRUTH.csv")]
    pub truth: PathBuf,
    /// Seed of the motion and the noise.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Length of the recording, s (default 60).
    #[arg(long = "duration-s", value_name = "S")]
    pub duration_s: Option<f64>,
    /// The IMU.
    #[arg(long, value_enum, default_value_t = ImuChoice::Fore)]
    pub imu: ImuChoice,
    /// Relative jitter of the sample interval (0: none).
    #[arg(long = "dt-jitter", value_name = "F")]
    pub dt_jitter: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// The declaration is consistent (clap's own debug checks: no clashing flags, every
    /// required argument reachable).
    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn campaign_takes_a_file_or_merge() {
        let cli = Cli::try_parse_from(["vinebench", "campaign", "c.toml", "--trials", "2"])
            .expect("a campaign file parses");
        let Command::Campaign(c) = cli.command else {
            panic!("not a campaign");
        };
        assert!(c.merge.is_none());
        assert_eq!(c.run.file, Some(PathBuf::from("c.toml")));
        assert_eq!(c.run.trials, Some(2));
        let cli = Cli::try_parse_from(["vinebench", "campaign", "merge", "a", "b", "--out", "m"])
            .expect("merge parses");
        let Command::Campaign(c) = cli.command else {
            panic!("not a campaign");
        };
        assert!(
            matches!(c.merge, Some(CampaignMerge::Merge { ref shards, .. }) if shards.len() == 2)
        );
        assert!(Cli::try_parse_from(["vinebench", "campaign"]).is_err());
        assert!(Cli::try_parse_from(["vinebench", "campaign", "merge", "a"]).is_err());
    }
}
