//! sweep.json, and the whole output of a sweep: its table, annotations and report, built
//! from the sweep's result exactly as `stickslip sweep` writes them ([`grid_outputs`],
//! [`arclength_outputs`]).

use super::annotations::{Annotations, SpecialPoint};
use super::peaks::PeakReport;
use super::spill::{Decoder, Encoder, Listed, Record};
use super::stability::{arclength_reports, grid_stability, ArclengthReport, StabilityReport};
use super::table::{Regularisation, SweepTable};
use super::write::{write_atomic, write_json};
use crate::analytic::{self, stick};
use crate::error::{InvalidInput, Result};
use crate::eval::BackendInfo;
use crate::model::units::Scales;
use crate::params::{FrictionKind, HbmSettings, OmegaRange, Params, System};
use crate::sweep::arclength::{ArclengthResult, ArclengthSettings};
use crate::sweep::{Direction, StartInfo, SweepConfig, SweepResult};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which continuation a sweep ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Continuation {
    /// Pseudo-arclength: traces folds and unstable branches.
    Arclength,
    /// The fixed Ω grid, each point from the previous one.
    Grid,
}

impl Continuation {
    /// From its command-line spelling, `arclength` or `grid`; errs on any other.
    pub fn parse(s: &str) -> std::result::Result<Self, InvalidInput> {
        match s {
            "arclength" => Ok(Continuation::Arclength),
            "grid" => Ok(Continuation::Grid),
            _ => Err(InvalidInput::new(
                "continuation",
                s,
                "one of arclength, grid",
            )),
        }
    }
}

/// A one-line description of a parameter set, for titles, logs and sweep.json's `caption`.
pub fn caption(p: &Params, s: &HbmSettings) -> String {
    let law = match p.friction {
        FrictionKind::Tanh => format!("tanh, σ = {}", p.sigma),
        FrictionKind::Decaying => format!(
            "decaying, σ = {}, μk = {}, α = {}",
            p.sigma, p.mu_k, p.alpha
        ),
        FrictionKind::Coulomb => "exact Coulomb".to_string(),
        FrictionKind::CoulombDecaying => {
            format!("exact decaying, μk = {}, α = {}", p.mu_k, p.alpha)
        }
    };
    match p.system {
        System::Torsional | System::Simplified => format!(
            "{}: I1 = {}, ζ = {}, Tm = {}, Tp = {}, {law}, nh = {}",
            p.system.as_str(),
            p.i1,
            p.zeta,
            p.tm,
            p.tp,
            s.harmonics
        ),
        System::Linear => format!(
            "linear: I1 = {}, ζ1 = {}, ζ = {}, Tm = {}, Tp = {}, nh = {}",
            p.i1, p.zeta1, p.zeta, p.tm, p.tp, s.harmonics
        ),
        System::DenHartog => format!(
            "den-hartog: ζ = {}, Tm = {}, Tp = {}, {law}, nh = {}",
            p.zeta, p.tm, p.tp, s.harmonics
        ),
        System::Duffing => format!(
            "duffing: ζ = {}, γ = {}, F = {}, nh = {}",
            p.zeta, p.gamma, p.force, s.harmonics
        ),
        System::Driveline => format!(
            "{}, nh = {}",
            p.network
                .as_ref()
                .map_or("driveline".into(), |n| n.describe()),
            s.harmonics
        ),
    }
}

/// Where a sweep's problem came from, as sweep.json records it.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// The case's title.
    pub title: Option<String>,
    /// The case file.
    pub case: Option<PathBuf>,
    /// The physical scales of a case given in physical units.
    pub scales: Option<Scales>,
}

/// A failed point, as listed in sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct FailedPoint {
    /// Ω of the point, eq. (2i).
    pub omega: f64,
    /// Its branch: "up" or "down".
    pub direction: String,
    /// Why Newton stopped: a [`StopReason`](crate::error::StopReason) in kebab case.
    pub reason: String,
    /// Newton iterations taken (eq. 29-30).
    pub iterations: usize,
    /// ‖R‖ of the last iterate.
    pub residual: f64,
}

impl Record for FailedPoint {
    fn encode(&self, out: &mut Encoder) {
        out.f64(self.omega);
        out.str(&self.direction);
        out.str(&self.reason);
        out.usize(self.iterations);
        out.f64(self.residual);
    }
    fn decode(input: &mut Decoder) -> Option<Self> {
        Some(FailedPoint {
            omega: input.f64()?,
            direction: input.string()?,
            reason: input.string()?,
            iterations: input.usize()?,
            residual: input.f64()?,
        })
    }
}

impl Record for DeviceResidual {
    fn encode(&self, out: &mut Encoder) {
        out.f64(self.omega);
        out.str(&self.direction);
        out.f64(self.device_residual);
        out.f64(self.residual);
    }
    fn decode(input: &mut Decoder) -> Option<Self> {
        Some(DeviceResidual {
            omega: input.f64()?,
            direction: input.string()?,
            device_residual: input.f64()?,
            residual: input.f64()?,
        })
    }
}

/// A point solved on a single-precision device and polished in f64.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceResidual {
    /// Ω of the point, eq. (2i).
    pub omega: f64,
    /// Its branch: "up" or "down".
    pub direction: String,
    /// ‖R‖ in f32 on the device.
    pub device_residual: f64,
    /// ‖R‖ in f64 after the polish.
    pub residual: f64,
}

/// Where continuation broke off and the point was solved afresh.
#[derive(Debug, Clone, Serialize)]
pub struct Restart {
    /// Ω of the point solved afresh.
    pub omega: f64,
    /// Its branch: "up" or "down".
    pub direction: String,
}

/// The points of a sweep and the work they took.
#[derive(Debug, Clone, Serialize)]
pub struct Counts {
    /// Rows of the table (grid points of every branch, or points of every curve).
    pub points: usize,
    /// Points where Newton converged.
    pub converged: usize,
    /// Points where it did not.
    pub failed: usize,
    /// Grid points that needed a subdivided Ω step; on an arclength sweep, refused steps.
    pub subdivided_steps: usize,
    /// Newton (or corrector) iterations over the whole sweep.
    pub newton_iterations: usize,
}

/// Wall times of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    /// Wall time of the continuation (solves), seconds.
    pub solve_s: f64,
    /// Wall time of the result columns and the writing, seconds.
    pub output_s: f64,
    /// Solve time per point, µs.
    pub us_per_point: f64,
}

/// sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// "stickslip".
    pub program: &'static str,
    /// The crate version that wrote the report.
    pub version: &'static str,
    /// The case's title, if it has one.
    pub title: Option<String>,
    /// A one-line description of the parameters ([`caption`]).
    pub caption: String,
    /// The case file the problem was read from.
    pub case: Option<PathBuf>,
    /// The system, its friction law and its dimensionless parameters (eq. 2a-h).
    pub params: Params,
    /// nh, N and the Newton settings.
    pub settings: HbmSettings,
    /// The Ω grid: start, stop, step.
    pub omega: OmegaRange,
    /// Which branches were swept: auto, up, down or both.
    pub direction: Direction,
    /// The backend that evaluated the residue.
    pub backend: BackendInfo,
    /// The physical scales of a case given in physical units.
    pub scales: Option<Scales>,
    /// How each branch (or curve) was started.
    pub starts: Vec<StartInfo>,
    /// The stick-slip boundaries and pure-stick intervals of eq. (37) on this grid (torsional,
    /// simplified and Den Hartog systems).
    pub stick_boundary: Option<stick::StickBoundary>,
    /// Den Hartog: where the non-stop closed form holds on this grid.
    pub den_hartog_non_stop_intervals: Option<Vec<[f64; 2]>>,
    /// Linear variant: the means of eq. (6).
    pub linear_means: Option<[f64; 2]>,
    /// Points, converged and failed, and the work they took.
    pub counts: Counts,
    /// Every point where Newton did not converge, with why.
    pub failed: Listed<FailedPoint>,
    /// Where continuation broke off and the point was solved afresh: a fold or a jump between
    /// branches lies just before it (possible hysteresis; compare `--direction both`).
    pub restarts: Vec<Restart>,
    /// With a single-precision (device) backend: per point, the f32 ‖R‖ the device reached
    /// and the f64 ‖R‖ after the polish (`residual`, also in the csv).
    #[serde(skip_serializing_if = "Listed::is_empty")]
    pub device_residuals: Listed<DeviceResidual>,
    /// Whether N resolves the smoothed friction reversal (see `results::summary::samples_per_reversal`).
    pub regularisation: Regularisation,
    /// Wall times of the solve and the output.
    pub timings: Timings,
    /// The csv columns, in order.
    pub columns: Vec<String>,
    /// arclength or grid.
    pub continuation: Continuation,
    /// Floquet multipliers of every point and the bifurcation labels (absent with --no-stability).
    pub stability: Option<StabilityReport>,
    /// The curves of an arclength sweep: how each ended, steps taken and refused.
    pub arclength: Option<ArclengthReport>,
    /// The peaks of d2_rms per branch and their classification (transitional at a stick-slip
    /// boundary of eq. 37, or resonant near Ω ≈ 1/n), as marked on rms.png.
    pub peaks: Option<PeakReport>,
}

/// Everything a sweep writes: sweep.csv (the table), sweep.json (the report) and what the
/// standard maps mark (the annotations).
#[derive(Debug, Clone)]
pub struct SweepOutputs {
    /// sweep.csv.
    pub table: SweepTable,
    /// The guides, stick intervals, peaks and labels the Ω maps mark.
    pub annotations: Annotations,
    /// sweep.json.
    pub report: SweepReport,
}

impl SweepOutputs {
    /// Writes DIR/sweep.csv and DIR/sweep.json (each whole or not at all).
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.write_csv(dir)?;
        self.write_json(dir)
    }

    /// Writes DIR/sweep.csv.
    pub fn write_csv(&self, dir: &Path) -> Result<()> {
        write_atomic(&dir.join("sweep.csv"), self.table.to_csv().as_bytes())
    }

    /// Writes DIR/sweep.json.
    pub fn write_json(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join("sweep.json"), &self.report)
    }
}

/// What sweep.json keeps of a streamed grid run's points as they pass (the grid and the
/// driveline streams): the counts, the failed points (spilled to a scratch file) and the
/// restarts.
#[derive(Debug)]
pub(super) struct Ledger {
    /// Points, converged, failed and Newton iterations (`subdivided_steps` is the sweep's).
    pub counts: Counts,
    /// Every point that did not converge, with why.
    pub failed: super::spill::Spill<FailedPoint>,
    /// Where continuation broke off and the point was solved afresh.
    pub restarts: Vec<Restart>,
}

impl Ledger {
    /// An empty ledger whose failed points go to the scratch file `failed`.
    pub fn create(failed: &Path) -> Result<Ledger> {
        Ok(Ledger {
            counts: Counts {
                points: 0,
                converged: 0,
                failed: 0,
                subdivided_steps: 0,
                newton_iterations: 0,
            },
            failed: super::spill::Spill::create(failed)?,
            restarts: Vec::new(),
        })
    }

    /// Counts a point, and lists it where it failed or restarted.
    pub fn account(&mut self, p: &crate::sweep::SweepPoint) -> Result<()> {
        let c = &mut self.counts;
        c.points += 1;
        c.newton_iterations += p.solution.iterations;
        if p.solution.converged() {
            c.converged += 1;
        } else {
            c.failed += 1;
            self.failed.push(&FailedPoint {
                omega: p.omega,
                direction: p.branch.as_str().into(),
                reason: p.solution.reason.as_str().into(),
                iterations: p.solution.iterations,
                residual: p.solution.residual,
            })?;
        }
        if p.restarted {
            self.restarts.push(Restart {
                omega: p.omega,
                direction: p.branch.as_str().into(),
            });
        }
        Ok(())
    }
}

/// What a [`Ledger`] collects as a stream's points pass, from a whole sweep: the counts, the
/// failed points and the restarts.
pub(super) fn whole_ledger(result: &SweepResult) -> (Counts, Vec<FailedPoint>, Vec<Restart>) {
    let failed = result
        .points
        .iter()
        .filter(|x| !x.solution.converged())
        .map(|x| FailedPoint {
            omega: x.omega,
            direction: x.branch.as_str().into(),
            reason: x.solution.reason.as_str().into(),
            iterations: x.solution.iterations,
            residual: x.solution.residual,
        })
        .collect();
    let restarts = result
        .restarts()
        .into_iter()
        .map(|(b, w)| Restart {
            omega: w,
            direction: b.as_str().into(),
        })
        .collect();
    let counts = Counts {
        points: result.points.len(),
        converged: result.converged(),
        failed: result.failed(),
        subdivided_steps: result.subdivided,
        newton_iterations: result.points.iter().map(|x| x.solution.iterations).sum(),
    };
    (counts, failed, restarts)
}

/// sweep.json's fields, its long lists (`failed`, `device`, the stability's points) held or
/// spilled: the one constructor of the whole sweep's report ([`report`]) and the streamed
/// runs' (`grid_stream`, `arclength_stream`), so that their reports cannot drift apart.
#[allow(clippy::too_many_arguments)]
pub(super) fn sweep_report(
    cfg: &SweepConfig,
    backend: BackendInfo,
    provenance: &Provenance,
    starts: Vec<crate::sweep::StartInfo>,
    counts: Counts,
    failed: Listed<FailedPoint>,
    device: Listed<DeviceResidual>,
    restarts: Vec<Restart>,
    regularisation: super::table::Regularisation,
    solve_s: f64,
    columns: Vec<String>,
    continuation: Continuation,
    stability: Option<StabilityReport>,
) -> SweepReport {
    let (range, p) = (cfg.range, &cfg.params);
    let n = counts.points;
    SweepReport {
        program: "stickslip",
        version: env!("CARGO_PKG_VERSION"),
        title: provenance.title.clone(),
        caption: caption(p, &cfg.settings),
        case: provenance.case.clone(),
        params: p.clone(),
        settings: cfg.settings,
        omega: range,
        direction: cfg.direction,
        backend,
        scales: provenance.scales,
        starts,
        stick_boundary: match p.system {
            System::Torsional | System::Simplified | System::DenHartog => {
                Some(stick::stick_boundary(p, &range))
            }
            _ => None,
        },
        den_hartog_non_stop_intervals: (p.system == System::DenHartog && p.zeta == 0.0)
            .then(|| analytic::den_hartog::valid_intervals(p.tp, &range.points())),
        linear_means: (p.system == System::Linear).then(|| {
            let (a, b) = analytic::linear_means(p);
            [a, b]
        }),
        counts,
        failed,
        restarts,
        device_residuals: device,
        regularisation,
        timings: Timings {
            solve_s,
            output_s: 0.0,
            us_per_point: solve_s * 1e6 / n.max(1) as f64,
        },
        columns,
        continuation,
        stability,
        arclength: None,
        peaks: None,
    }
}

/// The fields every sweep report shares; counts, failures and timings are the grid's.
fn report(
    cfg: &SweepConfig,
    result: &SweepResult,
    backend: BackendInfo,
    provenance: &Provenance,
    table: &SweepTable,
    regularisation: Regularisation,
    solve_s: f64,
    output_start: Instant,
) -> SweepReport {
    let device: Vec<DeviceResidual> = result
        .points
        .iter()
        .filter_map(|x| {
            x.solution.device_residual.map(|d| DeviceResidual {
                omega: x.omega,
                direction: x.branch.as_str().into(),
                device_residual: d,
                residual: x.solution.residual,
            })
        })
        .collect();
    let (counts, failed, restarts) = whole_ledger(result);
    let mut report = sweep_report(
        cfg,
        backend,
        provenance,
        result.starts.clone(),
        counts,
        failed.into(),
        device.into(),
        restarts,
        regularisation,
        solve_s,
        table.column_names(),
        Continuation::Grid,
        None,
    );
    report.timings.output_s = output_start.elapsed().as_secs_f64();
    report
}

/// Adds the annotations of the standard maps and the peaks they mark to a report.
fn finish(cfg: &SweepConfig, table: SweepTable, mut report: SweepReport) -> SweepOutputs {
    let labels = report
        .stability
        .as_ref()
        .map(|st| st.labels.iter().map(SpecialPoint::from_label).collect())
        .unwrap_or_default();
    let annotations = Annotations::for_sweep(&table, Some(&cfg.params), labels);
    report.peaks = annotations.peak_report(&table);
    SweepOutputs {
        table,
        annotations,
        report,
    }
}

/// The outputs of a grid sweep (`sweep --continuation grid`, any strategy): the table, with
/// the Floquet stability of every converged point where `stability`, its annotations and
/// sweep.json. `solve_s` is the wall time the sweep took (the stability's is added).
pub fn grid_outputs(
    cfg: &SweepConfig,
    result: &SweepResult,
    stability: bool,
    backend: BackendInfo,
    provenance: &Provenance,
    solve_s: f64,
) -> SweepOutputs {
    let t0 = Instant::now();
    let (multipliers, stability_report) = if stability {
        let (s, r) = grid_stability(&cfg.params, &cfg.settings, result);
        (Some(s), Some(r))
    } else {
        (None, None)
    };
    let solve_s = solve_s + t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (table, regularisation) =
        SweepTable::from_grid(result, &cfg.params, &cfg.settings, multipliers.as_deref());
    let mut report = report(
        cfg,
        result,
        backend,
        provenance,
        &table,
        regularisation,
        solve_s,
        t1,
    );
    report.stability = stability_report;
    finish(cfg, table, report)
}

/// The outputs of an arclength sweep (`sweep --continuation arclength`): the curves' points
/// as the rows, `s` last, the curves' labels and the arclength block of sweep.json.
pub fn arclength_outputs(
    cfg: &SweepConfig,
    result: &ArclengthResult,
    settings: &ArclengthSettings,
    backend: BackendInfo,
    provenance: &Provenance,
    solve_s: f64,
) -> SweepOutputs {
    let t1 = Instant::now();
    // The grid report of no grid points carries the shared fields.
    let empty = SweepResult {
        points: Vec::new(),
        starts: result.starts.clone(),
        subdivided: 0,
    };
    let (table, regularisation) = SweepTable::from_arclength(result, &cfg.params, &cfg.settings);
    let mut report = report(
        cfg,
        &empty,
        backend,
        provenance,
        &table,
        regularisation,
        solve_s,
        t1,
    );
    let n = result.points();
    report.counts = Counts {
        points: n,
        converged: n,
        failed: 0,
        subdivided_steps: result.curves.iter().map(|c| c.refused_steps).sum(),
        newton_iterations: result.curves.iter().map(|c| c.iterations).sum(),
    };
    report.timings.us_per_point = solve_s * 1e6 / n.max(1) as f64;
    report.continuation = Continuation::Arclength;
    let (stability, arclength) = arclength_reports(result, settings);
    report.stability = stability;
    report.arclength = Some(arclength);
    finish(cfg, table, report)
}
