//! `stickslip atlas`: Ω × up to four parameters, every cell a converged MHBM solution; and
//! `stickslip atlas merge`, the shards of one atlas into the unsharded result.
//!
//! Writes `DIR/atlas.csv` (long format), one `DIR/<column>.npy` grid per column (`[axes...,
//! Ω]`), `DIR/axis_omega.npy`, `DIR/axis_<name>.npy` per axis and `DIR/atlas.json`. See
//! [`stickslip::sweep::atlas`] and [`stickslip::results::atlas_merge`].

use super::case::{CaseFile, Problem, ProblemArgs};
use clap::{ArgAction, Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::ops::ControlFlow;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::results::atlas_files::{calibrate, disk_estimate, write_atlas_with};
use stickslip::results::budget::human;
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Shard, Vary, MAX_AXES};

#[derive(Debug, Clone, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct AtlasArgs {
    #[command(subcommand)]
    pub action: Option<AtlasAction>,
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// An axis besides Omega, NAME=START:STOP:STEP, with NAME one of tm, tp, i1, zeta, zeta1,
    /// mu-k, alpha, sigma (any ELEMENT.KEY of a driveline case); up to 4 times, the grid is
    /// their product, the first varying slowest (or `vary` in the case file: one or a list)
    #[arg(long, allow_hyphen_values = true, action = ArgAction::Append)]
    pub vary: Vec<String>,
    /// Output folder: DIR/atlas.csv, DIR/COLUMN.npy, DIR/atlas.json
    #[arg(long, required_unless_present = "dry_run")]
    pub out: Option<PathBuf>,
    /// Computes shard K of N (1-based) only: the lanes l with l % N = K - 1, into its own
    /// folder; `stickslip atlas merge` joins the N folders into the unsharded result
    #[arg(long)]
    pub shard: Option<String>,
    /// Prints the grid size, the lanes per shard, the estimated time per shard (from a short
    /// calibration run on this machine) and the disk the run will write; writes nothing
    #[arg(long = "dry-run")]
    pub dry_run: bool,
    /// The Floquet stability of every converged cell: the columns stable (true/false/nan) and
    /// max_multiplier
    #[arg(long)]
    pub stability: bool,
    /// Continue an interrupted atlas (or shard) in DIR made with the same settings: the lanes
    /// already written are kept
    #[arg(long)]
    pub resume: bool,
    /// Lanes per group: each group is solved as one batch per Omega step and written before
    /// the next (default: as many as make about 16,384 cells, so that a kill loses little)
    #[arg(long = "group-lanes")]
    pub group_lanes: Option<usize>,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
    /// Skip the figure (a 1-parameter atlas draws DIR/atlas.png, the d2_rms map with the
    /// stick-slip boundary; an atlas of several parameters is drawn plane by plane with
    /// `stickslip plot DIR/atlas.csv --kind atlas --at NAME=VALUE`)
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
}

#[derive(Debug, Clone, Subcommand)]
pub enum AtlasAction {
    /// Joins the shard folders of one atlas (`atlas --shard K/N`) into OUT, byte for byte the
    /// unsharded run's files (atlas.json apart from its timings)
    Merge(MergeArgs),
}

#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The merged atlas's folder
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// The shard folders, in any order: every shard of the split once
    #[arg(value_name = "SHARD_DIR", required = true, num_args = 1..)]
    pub shards: Vec<PathBuf>,
    /// No summary line
    #[arg(long)]
    pub quiet: bool,
    /// Skip the figure of a 1-parameter atlas (as `atlas --no-plots`; the merged set equals
    /// the unsharded one when both draw it with the same figure flags, or neither does)
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
}

/// Resolves and validates the flags into an atlas configuration (no output yet).
pub fn config(args: &AtlasArgs) -> Result<(AtlasConfig, Problem)> {
    let problem = args.problem.resolve()?;
    let omega = problem.range()?;
    let from_case = match &problem.case {
        Some(p) => CaseFile::read(p)?.vary.map(|v| v.specs()),
        None => None,
    };
    let specs = if args.vary.is_empty() {
        from_case.unwrap_or_default()
    } else {
        args.vary.clone()
    };
    if specs.is_empty() {
        return Err(InvalidInput::new(
            "vary",
            "missing",
            "--vary NAME=START:STOP:STEP (up to 4 times) or `vary` in the case file",
        )
        .into());
    }
    if specs.len() > MAX_AXES {
        return Err(InvalidInput::new(
            "vary",
            format!("{} axes ({})", specs.len(), specs.join(" ")),
            format!("at most {MAX_AXES} --vary"),
        )
        .into());
    }
    let vary = specs
        .iter()
        .map(|s| Vary::parse(s, &problem.params))
        .collect::<Result<Vec<_>, _>>()?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let out_dir = match (&args.out, args.dry_run) {
        (Some(o), _) => o.clone(),
        (None, true) => PathBuf::from("."),
        (None, false) => {
            return Err(InvalidInput::new("out", "missing", "--out DIR").into());
        }
    };
    let cfg = AtlasConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        omega,
        direction: problem.direction,
        vary,
        shard,
        stability: args.stability,
        out_dir,
        resume: args.resume,
        group_lanes: args.group_lanes,
    };
    cfg.validate()?;
    Ok((cfg, problem))
}

/// The axes as `tm 0:0.8:0.01 (81) x tp 1:2:0.1 (11)`.
fn axes_text(cfg: &AtlasConfig) -> String {
    cfg.vary
        .iter()
        .map(|v| {
            format!(
                "{} {}:{}:{} ({})",
                v.name,
                v.start,
                v.stop,
                v.step,
                v.values().len()
            )
        })
        .collect::<Vec<_>>()
        .join(" x ")
}

pub fn run(args: &AtlasArgs) -> Result<()> {
    if let Some(AtlasAction::Merge(m)) = &args.action {
        return merge(m);
    }
    let (cfg, problem) = config(args)?;
    let figure = args.figure.options()?;
    // Before any output: a backend that cannot start is refused here.
    let evaluator = super::make_evaluator(problem.backend, &problem.settings)?;
    if args.dry_run {
        return dry_run(&cfg, evaluator);
    }
    let n_omega = cfg.omega.points().len();
    let lanes = cfg.run_lanes();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let shard = cfg
            .shard
            .map(|s| {
                format!(
                    " | shard {} ({} of {} lanes)",
                    s.label(),
                    lanes,
                    cfg.lane_count()
                )
            })
            .unwrap_or_default();
        eprintln!(
            "atlas: {} | Omega {} ({n_omega}) x {}{shard} | {} lanes per group | backend {}",
            problem.caption(),
            cfg.omega,
            axes_text(&cfg),
            cfg.lanes_per_group(),
            evaluator.info().name
        );
        let b = ProgressBar::with_draw_target(
            Some((n_omega * lanes) as u64),
            ProgressDrawTarget::stderr(),
        );
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} cells ({per_sec}, eta {eta}) {msg}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b
    };
    let mut solver = stickslip::solver::Solver::new(evaluator, cfg.settings);
    let mut before_commit = atlas_figure(args.no_plots, figure);
    let outcome = write_atlas_with(&mut solver, &cfg, &mut before_commit, &mut |p| {
        bar.set_position(p.cells_done as u64);
        if p.group_written {
            bar.set_message(format!(
                "{}/{} lanes written",
                p.lanes_written, p.lanes_total
            ));
        }
        ControlFlow::Continue(())
    })?;
    super::warn_if_fell_back(&solver.info());
    bar.finish_and_clear();
    match outcome {
        AtlasOutcome::Finished { counts, timings } => {
            if !args.quiet {
                eprintln!(
                    "atlas: {} cells, {} converged, {} failed ({} lanes resumed) in {:.3} s (solve {:.3} s, columns {:.3} s, write {:.3} s) -> {}",
                    counts.cells,
                    counts.converged,
                    counts.failed,
                    counts.lanes_resumed,
                    timings.total_s,
                    timings.solve_s,
                    timings.columns_s,
                    timings.write_s,
                    cfg.out_dir.display()
                );
                if counts.restarts > 0 {
                    eprintln!(
                        "atlas: {} steps restarted after a failed continuation (folds: the response may be multi-valued there)",
                        counts.restarts
                    );
                }
            }
            converged_check(counts.cells, counts.converged, &cfg.out_dir)
        }
        AtlasOutcome::Complete { cells, converged } => {
            eprintln!(
                "atlas: {} already holds this atlas complete ({cells} cells, {converged} converged): nothing to resume",
                cfg.out_dir.display()
            );
            Ok(())
        }
        AtlasOutcome::Interrupted { .. } => Ok(()),
    }
}

/// `atlas --dry-run`: the grid, the split, and the time and disk of each shard, from a
/// calibration run of a few lanes on this machine. Writes nothing.
fn dry_run(cfg: &AtlasConfig, evaluator: Box<dyn stickslip::eval::Evaluator>) -> Result<()> {
    let n_omega = cfg.omega.points().len();
    let lanes = cfg.lane_count();
    let split = cfg.shard.map_or(1, |s| s.count);
    println!(
        "grid: {} x omega {} ({n_omega}) = {lanes} lanes x {n_omega} = {} cells",
        axes_text(cfg),
        cfg.omega,
        lanes * n_omega
    );
    let per_shard = |k: usize| {
        Shard {
            index: k,
            count: split,
        }
        .lanes(lanes)
    };
    let (most, fewest) = (per_shard(1), per_shard(split));
    println!(
        "shards: {split} (lanes dealt round-robin: shard K holds lanes K-1, K-1+{split}, ...): {} lanes each",
        if most == fewest { most.to_string() } else { format!("{fewest} to {most}") }
    );
    let whole = AtlasConfig {
        shard: None,
        ..cfg.clone()
    };
    let largest = AtlasConfig {
        shard: Some(Shard {
            index: 1,
            count: split,
        }),
        ..cfg.clone()
    };
    let threads = rayon::current_num_threads();
    let samples = (2 * threads).clamp(4, 16);
    let mut solver = stickslip::solver::Solver::new(evaluator, cfg.settings);
    let cal = calibrate(&mut solver, &whole, samples)?;
    let shard_s = cal.estimate(most);
    println!(
        "calibration: {} lanes ({} cells, {} converged) in {:.3} s on this machine's {threads} threads (backend {})",
        cal.lanes,
        cal.cells,
        cal.converged,
        cal.seconds,
        solver.info().name
    );
    println!(
        "estimated time: {} per shard of {most} lanes, {} in all (on {threads} threads like these; scale by the cores a task gets)",
        duration(shard_s),
        duration(cal.estimate(lanes))
    );
    let disk_shard = disk_estimate(if split > 1 { &largest } else { &whole });
    let disk_all = disk_estimate(&whole);
    println!(
        "disk: {} per shard, {} for all shards, and as much again for the merged atlas",
        human(disk_shard),
        human(disk_all)
    );
    println!("nothing was written (--dry-run)");
    Ok(())
}

/// Seconds as `12.3 s`, `4.5 min` or `2.1 h`.
fn duration(s: f64) -> String {
    if s < 1.0 {
        format!("{s:.3} s")
    } else if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// The figure of a 1-parameter atlas of a built-in system (the d2_rms map with its stick-slip
/// boundary, as `plot atlas.csv --kind atlas` draws it), added to the atlas's set before its
/// commit; nothing for an atlas of several parameters, a shard or a driveline (no d2_rms).
fn atlas_figure(
    no_plots: bool,
    figure: stickslip::render::FigureOptions,
) -> impl FnMut(&std::path::Path, &std::path::Path, &AtlasConfig) -> Result<()> {
    move |staging, csv, cfg| {
        if no_plots || cfg.vary.len() != 1 || cfg.shard.is_some() || cfg.params.network.is_some() {
            return Ok(());
        }
        let cells = cfg.run_lanes() * cfg.omega.points().len();
        if cells > super::figure::MAX_FIGURE_ROWS {
            eprintln!(
                "atlas: note: {cells} cells are more than a figure draws ({}); no atlas figure written (draw it with `stickslip plot`)",
                super::figure::MAX_FIGURE_ROWS
            );
            return Ok(());
        }
        use stickslip::render;
        let table = stickslip::results::write::Table::read(csv)?;
        let a = render::AtlasData::from_table(&table, csv, "d2_rms")?;
        let boundary = render::atlas::boundary_points(&cfg.params, &a);
        let title = render::style::params_title(&cfg.params, 0);
        render::atlas::render(
            &render::FigureFile::new(staging.join("atlas"), figure),
            &a,
            &boundary,
            &title,
            false,
        )?;
        Ok(())
    }
}

/// `atlas merge OUT SHARD_DIR...`.
fn merge(args: &MergeArgs) -> Result<()> {
    let figure = args.figure.options()?;
    let m = stickslip::results::atlas_merge::merge_atlas_with(
        &args.out,
        &args.shards,
        &mut atlas_figure(args.no_plots, figure),
    )?;
    if !args.quiet {
        eprintln!(
            "atlas merge: {} shards, {} lanes, {} cells ({} converged), {} in {:.3} s -> {}",
            m.shards,
            m.lanes,
            m.cells,
            m.converged,
            human(m.bytes),
            m.seconds,
            args.out.display()
        );
    }
    converged_check(m.cells, m.converged, &args.out)
}

/// A warning line where some cells failed; [`Error::NothingConverged`] (exit code 3) where none
/// converged (the files are written either way).
fn converged_check(cells: usize, converged: usize, out: &std::path::Path) -> Result<()> {
    if cells > 0 && converged == 0 {
        return Err(Error::NothingConverged {
            command: "atlas",
            points: cells,
            path: out.display().to_string(),
        });
    }
    if converged < cells {
        eprintln!(
            "atlas: warning: {} of {cells} cells did not converge (converged = false in atlas.csv)",
            cells - converged
        );
    }
    Ok(())
}
