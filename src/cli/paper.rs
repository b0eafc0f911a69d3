//! `stickslip paper`: regenerates every computational figure of the paper from the case files
//! in `cases/` — Figs. 3, 6-10 and 12-19, plus a generic map like Fig. 11 drawn from a real
//! case and an Ω × T_m atlas — as `figNN.png` with the data behind each (CSV), and an
//! `index.md` that sets the paper's claims beside what was computed.
//!
//! Time-domain series (Figs. 6, 10, 13, 15 and the "numerical solution" markers of Figs. 7, 9,
//! 12) come from an [`Integrator`]; until the time-domain issue lands, [`NoIntegrator`] says so
//! in the index and the figures show the MHBM and the closed forms.

use super::case::{Problem, ProblemArgs};
use crate::analytic::{self, one_term::one_term};
use crate::error::{Error, Result};
use crate::eval::cpu::CpuEvaluator;
use crate::integrate::models::Coulomb;
use crate::integrate::{steady_state, Initial, IntegrationSettings, Method};
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::render::data::{TimeHistoryData, TimeSeries};
use crate::render::harmonic_map::HarmonicMap;
use crate::render::omega_plot::{self, Curve, CurveStyle, LegendAt, Marker, OmegaPlot};
use crate::render::style::{self, g};
use crate::render::{self as rd, render_png, spectrum, time_history};
use crate::results::peaks::{data_boundaries, find_peaks, Peak, PeakKind, PeakSettings};
use crate::results::write::{write_atomic, write_json};
use crate::results::{Annotations, Column, Signal, SweepTable, Waveforms};
use crate::sweep::{sweep, Direction, SweepConfig};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Output folder for figNN.png, the CSV data and index.md
    #[arg(long, default_value = "outputs/paper")]
    pub out: PathBuf,
    /// Folder of the case files figNN.toml
    #[arg(long, default_value = "cases")]
    pub cases: PathBuf,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

/// A time-domain solver for the figures' "numerical solution" series.
pub trait Integrator {
    /// The method's name in legends ("tanh RK45", "exact Coulomb").
    fn name(&self) -> String;
    /// One steady-state period at Ω, sampled (τ from the start of the period); None where this
    /// integrator is not available.
    fn steady_period(&self, params: &Params, omega: f64) -> Option<Result<TimeSeries>>;
}

/// No time integration yet: the figures say what is pending.
pub struct NoIntegrator;

impl Integrator for NoIntegrator {
    fn name(&self) -> String {
        "time integration".into()
    }
    fn steady_period(&self, _: &Params, _: f64) -> Option<Result<TimeSeries>> {
        None
    }
}

/// The time-domain issue's integrators: DOPRI5 on the smoothed law, or exact Coulomb (event
/// driven, torsional and den-hartog only), from the MHBM state, to a periodic steady state.
pub struct TimeDomain {
    pub method: Method,
}

impl Integrator for TimeDomain {
    fn name(&self) -> String {
        match self.method {
            Method::Smooth => "tanh integration (DOPRI5)".into(),
            Method::Coulomb => "exact Coulomb (event-driven)".into(),
        }
    }
    fn steady_period(&self, params: &Params, omega: f64) -> Option<Result<TimeSeries>> {
        if self.method == Method::Coulomb && !Coulomb::supports(params.system) {
            return None;
        }
        let settings = HbmSettings::default();
        let r = steady_state(
            params,
            omega,
            &settings,
            self.method,
            &Initial::Mhbm,
            &IntegrationSettings::default(),
        );
        Some(r.and_then(|s| {
            if !s.is_periodic() {
                return Err(Error::Other(format!(
                    "no periodic steady state within {} periods ({:?}): not drawn",
                    s.periods, s.periodicity
                )));
            }
            let w = &s.waveforms;
            let n = w.d1p.len();
            let period = std::f64::consts::TAU / omega;
            let mut t = TimeSeries {
                method: self.name(),
                tau: (0..=n).map(|k| period * k as f64 / n as f64).collect(),
                excitation: w.excitation.clone(),
                d1p: w.d1p.clone(),
                tf: w.tf.clone(),
                d2: w.d2.clone(),
            };
            // Close the period (the samples are periodic) so the series spans a whole period.
            t.excitation.push(w.excitation[0]);
            t.d1p.push(w.d1p[0]);
            t.tf.push(w.tf[0]);
            t.d2.push(w.d2[0]);
            Ok(t)
        }))
    }
}

/// rms over one closed period (the closing sample repeats the first and is left out).
fn rms_of_period(x: &[f64]) -> f64 {
    let n = x.len().saturating_sub(1).max(1);
    (x[..n].iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt()
}

/// One claim of the paper beside what was computed.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    pub paper: String,
    pub computed: String,
    /// true: agrees; false: disagrees (said plainly); None: not checkable here.
    pub agrees: Option<bool>,
}

/// One figure of the index.
#[derive(Debug, Clone, Serialize)]
pub struct FigureEntry {
    pub id: String,
    pub title: String,
    pub parameters: String,
    pub shows: String,
    pub images: Vec<String>,
    pub data: Vec<String>,
    pub claims: Vec<Claim>,
    /// Series not drawn yet, and why.
    pub pending: Vec<String>,
    pub seconds: f64,
}

struct Ctx<'a> {
    out: PathBuf,
    cases: PathBuf,
    /// The integrator of the "numerical solution" markers (the paper's RK on the smoothed law).
    integrator: &'a dyn Integrator,
    /// Every integrator drawn in the time histories (tanh, exact Coulomb).
    all: &'a [&'a dyn Integrator],
    quiet: bool,
}

impl Ctx<'_> {
    fn problem(&self, id: &str) -> Result<Problem> {
        let path = self.cases.join(format!("{id}.toml"));
        ProblemArgs {
            case: Some(path),
            ..Default::default()
        }
        .resolve()
    }
    fn path(&self, name: &str) -> PathBuf {
        self.out.join(name)
    }
    /// Adds every integrator's steady period at Ω = `w` to `th` (or says in `pending` why
    /// one is missing) and writes `th` as `{id}_omega{w}.csv`; returns that file's name.
    fn add_integrations(
        &self,
        id: &str,
        p: &Params,
        w: f64,
        th: &mut TimeHistoryData,
        pending: &mut Vec<String>,
    ) -> Result<String> {
        for ig in self.all {
            match ig.steady_period(p, w) {
                Some(Ok(s)) => th.series.push(s),
                Some(Err(e)) => pending.push(format!("Ω = {w}: {}: {e}", ig.name())),
                None => pending.push(self.pending_integration(&format!("Ω = {w}"))),
            }
        }
        let csv = format!("{id}_omega{w}.csv");
        write_atomic(&self.path(&csv), th.to_csv().as_bytes())?;
        Ok(csv)
    }

    fn pending_integration(&self, what: &str) -> String {
        format!(
            "{what}: the {} series are not drawn — the time-domain integrator (issue 5) is not \
             available in this build; they plug in through `cli::paper::Integrator`",
            self.integrator.name()
        )
    }
}

/// Solves a sweep through the library and returns its columns.
fn solve(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<SweepTable> {
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    let cfg = SweepConfig {
        params: *params,
        settings: *settings,
        range,
        direction,
    };
    let r = sweep(&mut ev, &cfg)?;
    Ok(SweepTable::from_sweep(&r, params, settings))
}

/// The largest N tried when points fail (see [`solve_resolved`]).
const MAX_SAMPLES: usize = 8192;

/// Like [`solve`], but where points fail it doubles the AFT samples N (up to 8192) and keeps
/// the run with the most converged points. Why: in continuous slip (Figs. 6-8) |δ1'| reaches
/// 10^3, so tanh(σ·δ1') switches within ~1/(σ·|δ1'|) of a period and 256 samples miss the
/// switch; Newton then has no friction Jacobian to work with. Returns the data, the settings
/// used and a note for the index when N was raised.
fn solve_resolved(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<(SweepTable, HbmSettings, Option<String>)> {
    let failed = |d: &SweepTable| d.converged.iter().filter(|c| !**c).count();
    let mut best = (solve(params, settings, range, direction)?, *settings);
    let first_failed = failed(&best.0);
    let mut s = *settings;
    while failed(&best.0) > 0 && s.samples < MAX_SAMPLES {
        s.samples *= 2;
        let d = solve(params, &s, range, direction)?;
        if failed(&d) < failed(&best.0) {
            best = (d, s);
        }
    }
    let note = (best.1.samples != settings.samples).then(|| {
        format!(
            "with the case's N = {} samples {first_failed} of {} points did not converge (the switch of tanh(σδ₁′) falls between samples); N = {} was used: {} failed",
            settings.samples,
            best.0.omega.len(),
            best.1.samples,
            failed(&best.0)
        )
    });
    Ok((best.0, best.1, note))
}

/// One point's waveforms on the branch of the figure's sweep: a sweep in the figure's direction
/// that ends at Ω (from pure stick where the paper starts there), else a robust start at Ω.
fn point(
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    range: Option<OmegaRange>,
    direction: Direction,
) -> Result<(Waveforms, bool)> {
    if let Some(r) = range {
        if r.start < omega && omega < r.stop {
            let (sub, dir) = match direction {
                Direction::Up => {
                    let k = ((omega - r.start) / r.step).floor();
                    (
                        OmegaRange::new(omega - k * r.step, omega, r.step),
                        Direction::Up,
                    )
                }
                _ => (OmegaRange::new(omega, r.stop, r.step), Direction::Down),
            };
            if let Ok(sub) = sub {
                let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
                let cfg = SweepConfig {
                    params: *params,
                    settings: *settings,
                    range: sub,
                    direction: dir,
                };
                let res = sweep(&mut ev, &cfg)?;
                if let Some(p) = res.points.iter().find(|p| (p.omega - omega).abs() < 1e-9) {
                    if p.solution.converged() {
                        return Ok((
                            Waveforms::from_coeffs(params, omega, settings, &p.solution.coeffs),
                            true,
                        ));
                    }
                }
            }
        }
    }
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    let mut newton = crate::newton::Newton::new(*settings);
    let (s, _) = crate::sweep::robust_start(&mut newton, &mut ev, params, omega)?;
    Ok((
        Waveforms::from_coeffs(params, omega, settings, &s.coeffs),
        s.converged(),
    ))
}

/// A few decimals for CSV data (7 significant digits keeps the gallery small).
fn short(x: f64) -> String {
    if x.is_finite() {
        let s = format!("{x:.7e}");
        // 1.2345670e-1 → parse back for the shortest text of that rounded value.
        s.parse::<f64>().map(|v| format!("{v}")).unwrap_or(s)
    } else {
        "nan".into()
    }
}

/// Writes the drawn columns of a sweep (sweep.csv names, 7 significant digits).
fn write_columns(path: &Path, d: &SweepTable, cols: &[&str]) -> Result<()> {
    let mut s = String::from("omega,direction,converged");
    for c in cols {
        s.push(',');
        s.push_str(c);
    }
    s.push('\n');
    let data: Vec<&[f64]> = cols
        .iter()
        .map(|c| d.column_named(c))
        .collect::<Result<_>>()?;
    for i in 0..d.omega.len() {
        s.push_str(&format!(
            "{},{},{}",
            short(d.omega[i]),
            d.branch[i],
            d.converged[i]
        ));
        for c in &data {
            s.push(',');
            s.push_str(&short(c[i]));
        }
        s.push('\n');
    }
    write_atomic(path, s.as_bytes())
}

fn amp_cols(nh: usize) -> Vec<String> {
    (0..=nh).map(|n| format!("d2_amp_{n}")).collect()
}

fn sub(label: &str, s: &str) -> String {
    format!("({label}) {s}")
}

/// Peaks of a sweep's d2_rms (or another column), per branch, with the boundaries of eq. (37)
/// where the system has a stick state, else those seen in the data.
fn peaks_of(d: &SweepTable, column: &str, params: &Params) -> Vec<Peak> {
    let (lo, hi) = d.omega_span();
    let mut boundaries = Vec::new();
    if params.system.has_friction() {
        if let Ok(r) = OmegaRange::new(lo, hi, (hi - lo) / 4000.0) {
            boundaries = analytic::stick::stick_boundary(params, &r).boundaries;
        }
    }
    let Ok(col) = d.column_named(column) else {
        return vec![];
    };
    let mut out: Vec<Peak> = Vec::new();
    for (_, idx) in d.branches() {
        let w: Vec<f64> = idx.iter().map(|&i| d.omega[i]).collect();
        let v: Vec<f64> = idx.iter().map(|&i| col[i]).collect();
        let ok: Vec<bool> = idx.iter().map(|&i| d.converged[i]).collect();
        for p in find_peaks(&w, &v, &ok, &boundaries, &PeakSettings::default()) {
            if !out.iter().any(|q| (q.omega - p.omega).abs() < 1e-9) {
                out.push(p);
            }
        }
    }
    out.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    out
}

fn describe_peaks(p: &[Peak]) -> String {
    if p.is_empty() {
        return "no peak".into();
    }
    p.iter()
        .map(|p| {
            let k = match p.kind {
                PeakKind::Transitional { boundary } => {
                    format!("transitional, boundary Ω_b = {:.4}", boundary)
                }
                PeakKind::SuperHarmonic { order, .. } => format!("super-harmonic 1/{order}"),
                PeakKind::Primary { .. } => "primary".into(),
                PeakKind::Unclassified => "unclassified".into(),
            };
            format!("Ω = {:.3} ({k})", p.omega)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn orders(p: &[Peak]) -> Vec<usize> {
    p.iter()
        .filter_map(|p| match p.kind {
            PeakKind::SuperHarmonic { order, .. } => Some(order),
            PeakKind::Primary { .. } => Some(1),
            _ => None,
        })
        .collect()
}

fn failed_note(d: &SweepTable) -> String {
    let n = d.converged.iter().filter(|c| !**c).count();
    if n == 0 {
        format!("all {} points converged", d.omega.len())
    } else {
        format!(
            "{n} of {} points did not converge (marked ×, not drawn)",
            d.omega.len()
        )
    }
}

/// Two panels stacked: (a) and (b).
fn two_panels(path: &Path, a: &OmegaPlot, b: &OmegaPlot) -> Result<()> {
    render_png(path, (1200, 1400), |area| {
        let (top, bottom) = area.split_vertically(700);
        Ok(vec![
            omega_plot::draw(&top, a)?,
            omega_plot::draw(&bottom, b)?,
        ])
    })?;
    Ok(())
}

fn ann_for(d: &SweepTable, params: &Params) -> Annotations {
    Annotations::for_sweep(d, Some(params), Vec::new())
}

/// Extreme curves (max and min in one style, mean dashed when asked).
fn extremes(
    d: &SweepTable,
    signal: Signal,
    label: &str,
    st: CurveStyle,
    mean: bool,
) -> Result<Vec<Curve>> {
    rd::velocity_band::extreme_curves(d, signal, label, st, mean)
}

fn analytic_extremes(
    p: &Params,
    omegas: &[f64],
    which: &str,
    terms: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut mx = Vec::new();
    let mut mn = Vec::new();
    let mut me = Vec::new();
    for &w in omegas {
        match one_term(p, w) {
            Ok(s) if which == "d1p" => {
                mx.push(s.mean_velocity + s.amplitude);
                mn.push(s.mean_velocity - s.amplitude);
                me.push(s.mean_velocity);
            }
            Ok(s) => {
                let (a, b) = s.d2_max_min(p.zeta, p.tm, terms, 512);
                mx.push(a);
                mn.push(b);
                me.push(p.tm);
            }
            Err(_) => {
                mx.push(f64::NAN);
                mn.push(f64::NAN);
                me.push(f64::NAN);
            }
        }
    }
    (mx, mn, me)
}

/// The "max / min" pair of curves over `w` (one legend entry, the same style).
fn max_min_curves(
    label: &str,
    w: &[f64],
    max: Vec<f64>,
    min: Vec<f64>,
    st: CurveStyle,
) -> [Curve; 2] {
    [
        Curve::solved(format!("{label} max / min"), w.to_vec(), max, st),
        Curve::solved("", w.to_vec(), min, st),
    ]
}

fn analytic_curves(
    label: &str,
    w: &[f64],
    v: (Vec<f64>, Vec<f64>, Vec<f64>),
    st: CurveStyle,
    mean: bool,
) -> Vec<Curve> {
    let mut out = max_min_curves(label, w, v.0, v.1, st).to_vec();
    if mean {
        let mut m = st;
        m.dashed = true;
        out.push(Curve::solved(format!("{label} mean"), w.to_vec(), v.2, m));
    }
    out
}

/// Max relative difference |a − b| / max|b| over converged points where both exist.
fn rel_diff(a: &[f64], b: &[f64], ok: &[bool]) -> f64 {
    let scale = b
        .iter()
        .zip(ok)
        .filter(|(v, &o)| o && v.is_finite())
        .map(|(v, _)| v.abs())
        .fold(0.0f64, f64::max);
    a.iter()
        .zip(b)
        .zip(ok)
        .filter(|((x, y), &o)| o && x.is_finite() && y.is_finite())
        .map(|((x, y), _)| (x - y).abs())
        .fold(0.0f64, f64::max)
        / scale.max(1e-300)
}

// ---------------------------------------------------------------------------------------------
// The figures.

fn fig03(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig03")?;
    let p = pb.params;
    let d = solve(&p, &pb.settings, pb.range()?, Direction::Up)?;
    let (m1, m2) = analytic::linear_means(&p);
    let (lo, hi) = d.omega_span();
    let ann = Annotations {
        guides: Annotations::guides_in(lo, hi),
        ..Default::default()
    };
    let mut a = rd::velocity_band::plot(
        &d,
        &ann,
        &sub("a", &style::params_title(&p, pb.settings.harmonics)),
    )?;
    a.curves.push(Curve::solved(
        "⟨δ₁′⟩ = T_m/(2ζ₁), eq. (6a)",
        vec![lo, hi],
        vec![m1, m1],
        CurveStyle::dashed(2).with_width(2),
    ));
    let mut b = rd::displacement_band::plot(&d, &ann, &sub("b", "max–min of δ₂"))?;
    b.curves.push(Curve::solved(
        "⟨δ₂⟩ = T_m, eq. (6b)",
        vec![lo, hi],
        vec![m2, m2],
        CurveStyle::dashed(1).with_width(2),
    ));
    two_panels(&c.path("fig03.png"), &a, &b)?;
    write_columns(
        &c.path("fig03.csv"),
        &d,
        &[
            "d1p_max", "d1p_mean", "d1p_min", "d2_max", "d2_mean", "d2_min",
        ],
    )?;
    let dev1 = d
        .column_named("d1p_mean")?
        .iter()
        .map(|v| (v - m1).abs())
        .fold(0.0f64, f64::max);
    let dev2 = d
        .column_named("d2_mean")?
        .iter()
        .map(|v| (v - m2).abs())
        .fold(0.0f64, f64::max);
    let peaks = peaks_of(&d, "d2_max", &p);
    Ok(FigureEntry {
        id: "fig03".into(),
        title: "Fig. 3: the linear variant (friction replaced by a viscous coupling 2ζ₁δ₁′)".into(),
        parameters: style::params_title(&p, pb.settings.harmonics),
        shows: "(a) max–mean–min of δ₁′ and (b) max–min of δ₂ against Ω, MHBM (exact for a linear system), with the closed-form means of eq. (6).".into(),
        images: vec!["fig03.png".into()],
        data: vec!["fig03.csv".into()],
        claims: vec![
            Claim {
                paper: format!("The means are constant in Ω: ⟨δ₁′⟩ = T_m/(2ζ₁) = {}, ⟨δ₂⟩ = T_m = {}", g(m1), g(m2)),
                computed: format!("largest deviation over the grid: {dev1:.2e} (δ₁′), {dev2:.2e} (δ₂)"),
                agrees: Some(dev1 < 1e-6 && dev2 < 1e-6),
            },
            Claim {
                paper: "Only the primary resonance (Ω ≈ 1) appears in δ₂".into(),
                computed: format!("peaks of δ₂ max: {}", describe_peaks(&peaks)),
                agrees: Some(orders(&peaks).iter().all(|&n| n == 1) && !peaks.is_empty()),
            },
        ],
        pending: vec![],
        seconds: 0.0,
    })
}

/// Figs. 6 and 10: δ1' and T_f at two Ω, the one-term closed form (where it holds) against the
/// MHBM (and time integration when available).
fn fig_simplified_time(c: &Ctx, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params;
    let omegas = if pb.omega_list.is_empty() {
        vec![0.5, 0.9]
    } else {
        pb.omega_list.clone()
    };
    let mut datas = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let mut pending = Vec::new();
    for &w in &omegas {
        let mut used = pb.settings;
        let (mut wf, mut ok) = point(&p, &used, w, pb.range().ok(), Direction::Up)?;
        // As in `solve_resolved`: raise N where the switch of tanh falls between samples.
        while !ok && used.samples < MAX_SAMPLES {
            used.samples *= 2;
            (wf, ok) = point(&p, &used, w, pb.range().ok(), Direction::Up)?;
        }
        if used.samples != pb.settings.samples {
            claims.push(Claim {
                paper: "—".into(),
                computed: format!(
                    "Ω = {w}: N = {} samples used (the case's N = {} did not converge)",
                    used.samples, pb.settings.samples
                ),
                agrees: None,
            });
        }
        let mhbm =
            TimeSeries::from_waveforms(&format!("MHBM, nh = {}", pb.settings.harmonics), w, &wf, 1);
        let mut th = TimeHistoryData {
            omega: Some(w),
            series: vec![],
        };
        match one_term(&p, w) {
            Ok(s) => {
                let n = 1024;
                let period = std::f64::consts::TAU / w;
                let tau: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
                let an = TimeSeries {
                    method: "one-term closed form, eq. (17)".into(),
                    excitation: tau.iter().map(|t| p.tm + p.tp * (w * t).sin()).collect(),
                    d1p: tau.iter().map(|&t| s.velocity(t)).collect(),
                    tf: tau.iter().map(|&t| s.friction(t)).collect(),
                    d2: tau.iter().map(|&t| s.d2(t, p.zeta, p.tm, 60)).collect(),
                    tau,
                };
                // Compare δ1' at the MHBM samples.
                let per = std::f64::consts::TAU / w;
                let n = wf.d1p.len();
                let scale = wf.d1p.iter().map(|v| v.abs()).fold(0.0f64, f64::max);
                let diff = (0..n)
                    .map(|k| (s.velocity(per * k as f64 / n as f64) - wf.d1p[k]).abs())
                    .fold(0.0f64, f64::max);
                claims.push(Claim {
                    paper: format!(
                        "Ω = {w}: the analytic δ₁′ matches the numerical solution closely"
                    ),
                    computed: format!(
                        "max |δ₁′(eq. 17) − δ₁′(MHBM)| = {:.3} = {:.1}% of max |δ₁′|",
                        diff,
                        100.0 * diff / scale
                    ),
                    agrees: Some(diff / scale < 0.1),
                });
                th.series.push(an);
            }
            Err(e) => claims.push(Claim {
                paper: format!("Ω = {w}: the analytic solution is drawn against the numerical one"),
                computed: format!("eq. (17) is refused here — {e} — so only the MHBM is drawn"),
                agrees: None,
            }),
        }
        th.series.insert(0, mhbm);
        if !ok {
            claims.push(Claim {
                paper: String::new(),
                computed: format!(
                    "the MHBM did not converge at Ω = {w}: its curve is not a solution"
                ),
                agrees: Some(false),
            });
        }
        files.push(c.add_integrations(id, &p, w, &mut th, &mut pending)?);
        datas.push(th);
    }
    let path = c.path(&format!("{id}.png"));
    let q = [time_history::Quantity::D1p, time_history::Quantity::Tf];
    render_png(&path, (1200 * datas.len() as u32 / 2 + 600, 1000), |area| {
        let cols = area.split_evenly((1, datas.len()));
        let mut maps = Vec::new();
        for (k, (a, th)) in cols.iter().zip(&datas).enumerate() {
            let label = (b'a' + k as u8) as char;
            let t = format!("({label}) Ω = {}", g(th.omega.unwrap_or(0.0)));
            maps.extend(time_history::draw(a, th, &q, &t)?);
        }
        Ok(maps)
    })?;
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: style::params_title(&p, pb.settings.harmonics),
        shows: format!("δ₁′ and T_f over one period at Ω = {}: MHBM against the one-term closed form (eq. 17) where it holds.", omegas.iter().map(|w| g(*w)).collect::<Vec<_>>().join(" and ")),
        images: vec![format!("{id}.png")],
        data: files,
        claims,
        pending,
        seconds: 0.0,
    })
}

/// Figs. 7 and 9: frequency responses of the simplified system, analytic against MHBM.
fn fig_simplified_freq(c: &Ctx, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params;
    // Down from the top of the range: continuous slip converges there and the continuation
    // carries it to low Ω, where |δ1'| grows as 1/Ω.
    let (d, used, note) = solve_resolved(&p, &pb.settings, pb.range()?, Direction::Down)?;
    let ann = ann_for(&d, &p);
    let w = d.omega.clone();
    let an1 = analytic_extremes(&p, &w, "d1p", 60);
    let an2 = analytic_extremes(&p, &w, "d2", 60);
    let applies = an1.0.iter().filter(|v| v.is_finite()).count();
    let mut mhbm1 = extremes(&d, Signal::D1p, "MHBM", CurveStyle::line(1), true)?;
    let mut mhbm2 = extremes(&d, Signal::D2, "MHBM", CurveStyle::line(1), false)?;
    let mut a_curves = analytic_curves(
        "one-term eq. (17)",
        &w,
        an1.clone(),
        CurveStyle::line(2).with_marker(Marker::Circle),
        true,
    );
    let mut b_curves = analytic_curves(
        "one-term eq. (17–18)",
        &w,
        an2.clone(),
        CurveStyle::line(2).with_marker(Marker::Circle),
        false,
    );
    for c in a_curves.iter_mut().chain(b_curves.iter_mut()) {
        c.style.marker_size = 4;
        c.style.width = 1;
        c.style.marker_every = 12;
    }
    if applies == 0 {
        // Eq. (17) holds nowhere here: no empty analytic series in the legend.
        a_curves.clear();
        b_curves.clear();
    }
    a_curves.append(&mut mhbm1);
    b_curves.append(&mut mhbm2);
    let mut pending = vec![c.pending_integration("the numerical-solution markers (xxx)")];
    let markers_at = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1];
    let mut num = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &x in &markers_at {
        if let Some(s) = c.integrator.steady_period(&p, x) {
            let Ok(s) = s.map_err(|e| pending.push(format!("Ω = {x}: {e}"))) else {
                continue;
            };
            num.0.push(x);
            num.1
                .push(s.d1p.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            num.2
                .push(s.d1p.iter().copied().fold(f64::INFINITY, f64::min));
            num.3
                .push(s.d2.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            num.4
                .push(s.d2.iter().copied().fold(f64::INFINITY, f64::min));
        }
    }
    if !num.0.is_empty() {
        pending.retain(|p| !p.contains("not available"));
        let st = CurveStyle::markers(0, Marker::Cross);
        let name = c.integrator.name();
        a_curves.extend(max_min_curves(&name, &num.0, num.1, num.2, st));
        b_curves.extend(max_min_curves(&name, &num.0, num.3, num.4, st));
    }
    let a = OmegaPlot {
        title: sub("a", &style::params_title(&p, pb.settings.harmonics)),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        annotations: ann.clone(),
        legend_pos: Some(LegendAt::UpperRight),
        ..Default::default()
    };
    let b = OmegaPlot {
        title: sub("b", "max–min of δ₂"),
        y_label: style::column_label("d2"),
        curves: b_curves,
        annotations: ann.clone(),
        ..Default::default()
    };
    two_panels(&c.path(&format!("{id}.png")), &a, &b)?;
    write_columns(
        &c.path(&format!("{id}.csv")),
        &d,
        &[
            "d1p_max",
            "d1p_mean",
            "d1p_min",
            "d2_max",
            "d2_min",
            "stick_fraction",
        ],
    )?;
    // The analytic series as their own CSV.
    let mut s = String::from("omega,d1p_max,d1p_mean,d1p_min,d2_max,d2_min\n");
    for (i, wi) in w.iter().enumerate() {
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            short(*wi),
            short(an1.0[i]),
            short(an1.2[i]),
            short(an1.1[i]),
            short(an2.0[i]),
            short(an2.1[i])
        ));
    }
    write_atomic(&c.path(&format!("{id}_one_term.csv")), s.as_bytes())?;
    let mut claims = Vec::new();
    let peaks = peaks_of(&d, "d2_max", &p);
    if id == "fig07" {
        let ok: Vec<bool> = an2
            .0
            .iter()
            .map(|v| v.is_finite())
            .zip(&d.converged)
            .map(|(a, b)| a && *b)
            .collect();
        let rd2 = rel_diff(&an2.0, d.column_named("d2_max")?, &ok);
        let rd1 = rel_diff(&an1.0, d.column_named("d1p_max")?, &ok);
        let o = orders(&peaks);
        claims.push(Claim {
            paper: "Super-harmonic resonances of δ₂ at Ω = 1/3 and 1/2 (and the primary at 1), absent from the linear system".into(),
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: Some(o.contains(&2) && o.contains(&3)),
        });
        claims.push(Claim {
            paper: "Excellent match of the analytic and numerical solutions; minor differences of δ₁′ at Ω = 1.0 and 0.5".into(),
            computed: format!("largest difference, relative to the largest value: δ₁′ max {:.1}%, δ₂ max {:.1}% (MHBM as the numerical solution)", 100.0 * rd1, 100.0 * rd2),
            agrees: Some(rd2 < 0.1),
        });
    } else {
        let sf = d.column_named("stick_fraction")?;
        let max_sf = sf
            .iter()
            .zip(&d.converged)
            .filter(|(_, &o)| o)
            .map(|(v, _)| *v)
            .fold(0.0f64, f64::max);
        claims.push(Claim {
            paper: "The one-term analytic solution is not accurate here: significant stick-slip occurs".into(),
            computed: format!(
                "eq. (17) holds at {applies} of {} grid points (T_p = {} < 1 + |T_m| = {}: the motion sticks); the MHBM sticks for up to {:.0}% of a period",
                w.len(),
                g(p.tp),
                g(1.0 + p.tm.abs()),
                100.0 * max_sf
            ),
            agrees: Some(applies < w.len()),
        });
        claims.push(Claim {
            paper: "(the paper draws eq. 17 anyway, to show its error)".into(),
            computed: "stickslip refuses eq. (17) where its continuous-slip assumption fails, so no analytic curve is drawn there: the disagreement is shown as absence, not as a wrong curve".into(),
            agrees: None,
        });
        claims.push(Claim {
            paper: "—".into(),
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: None,
        });
    }
    claims.push(Claim {
        paper: "—".into(),
        computed: match &note {
            Some(n) => format!("{}; {n}", failed_note(&d)),
            None => failed_note(&d),
        },
        agrees: None,
    });
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: format!("{}, N = {}", style::params_title(&p, used.harmonics), used.samples),
        shows: "(a) max–mean–min of δ₁′ and (b) max–min of δ₂ against Ω: MHBM (lines) against the one-term closed form (circles) where it holds.".into(),
        images: vec![format!("{id}.png")],
        data: vec![format!("{id}.csv"), format!("{id}_one_term.csv")],
        claims,
        pending,
        seconds: 0.0,
    })
}

fn fig08(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig08")?;
    let mut a_curves = Vec::new();
    let mut b_curves = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let mut first_ann = None;
    for (k, (label, p, s)) in pb.series.iter().enumerate() {
        let (d, used, note) = solve_resolved(p, s, pb.range()?, Direction::Down)?;
        if let Some(n) = note {
            claims.push(Claim {
                paper: format!("({label})"),
                computed: n,
                agrees: None,
            });
        }
        let _ = used;
        let w = d.omega.clone();
        let an1 = analytic_extremes(p, &w, "d1p", 60);
        let an2 = analytic_extremes(p, &w, "d2", 60);
        let st_an = CurveStyle::line(2 * k + 1).with_marker(if k == 0 {
            Marker::Circle
        } else {
            Marker::Plus
        });
        let mut st_an = st_an.every(12);
        st_an.width = 1;
        st_an.marker_size = 4;
        a_curves.extend(analytic_curves(
            &format!("{label}, eq. (17)"),
            &w,
            an1,
            st_an,
            false,
        ));
        b_curves.extend(analytic_curves(
            &format!("{label}, eq. (18)"),
            &w,
            an2.clone(),
            st_an,
            false,
        ));
        let st = CurveStyle::line(2 * k + 2);
        a_curves.extend(extremes(
            &d,
            Signal::D1p,
            &format!("{label}, MHBM"),
            st,
            false,
        )?);
        b_curves.extend(extremes(
            &d,
            Signal::D2,
            &format!("{label}, MHBM"),
            st,
            false,
        )?);
        let peaks = peaks_of(&d, "d2_max", p);
        let o = orders(&peaks);
        let even = o.iter().any(|n| n % 2 == 0 && *n > 1);
        claims.push(Claim {
            paper: if p.tm == 0.0 {
                "T_m = 0: symmetric slip, only odd super-harmonic orders (1/3, 1/5, …)".into()
            } else {
                format!(
                    "T_m = {}: even orders appear, e.g. the 1/2 resonance at Ω = 0.5",
                    g(p.tm)
                )
            },
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: Some(if p.tm == 0.0 { !even } else { o.contains(&2) }),
        });
        let f = format!(
            "fig08_{}.csv",
            label.replace([' ', '='], "").replace('.', "p")
        );
        write_columns(&c.path(&f), &d, &["d1p_max", "d1p_min", "d2_max", "d2_min"])?;
        files.push(f);
        if first_ann.is_none() {
            first_ann = Some(ann_for(&d, p));
        }
    }
    let ann = first_ann.unwrap_or_default();
    let p0 = pb.params;
    let a = OmegaPlot {
        title: sub(
            "a",
            &format!(
                "simplified: I₁ = {}, ζ = {}, T_p = {}, T_m = 0 and 0.2",
                g(p0.i1),
                g(p0.zeta),
                g(p0.tp)
            ),
        ),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        annotations: ann.clone(),
        ..Default::default()
    };
    let b = OmegaPlot {
        title: sub("b", "max–min of δ₂"),
        y_label: style::column_label("d2"),
        curves: b_curves,
        annotations: ann,
        ..Default::default()
    };
    two_panels(&c.path("fig08.png"), &a, &b)?;
    Ok(FigureEntry {
        id: "fig08".into(),
        title: "Fig. 8: the effect of the mean torque on the simplified system".into(),
        parameters: format!("simplified: I₁ = {}, ζ = {}, T_p = {}; T_m = 0 and 0.2", g(p0.i1), g(p0.zeta), g(p0.tp)),
        shows: "(a) max–min of δ₁′ and (b) max–min of δ₂ against Ω for T_m = 0 and 0.2: closed form (markers) and MHBM (lines).".into(),
        images: vec!["fig08.png".into()],
        data: files,
        claims,
        pending: vec![],
        seconds: 0.0,
    })
}

fn fig_time(
    c: &Ctx,
    id: &str,
    pb: &Problem,
    omegas: &[f64],
    quantities: &[time_history::Quantity],
    title: &str,
    spectra: bool,
) -> Result<(FigureEntry, Vec<TimeHistoryData>)> {
    let p = pb.params;
    let mut datas = Vec::new();
    let mut files = Vec::new();
    let mut pending = Vec::new();
    for &w in omegas {
        // On the branch the frequency response shows (its own sweep direction).
        let (wf, ok) = point(&p, &pb.settings, w, pb.range().ok(), pb.direction)?;
        let mut th = TimeHistoryData {
            omega: Some(w),
            series: vec![TimeSeries::from_waveforms(
                &format!("MHBM, nh = {}", pb.settings.harmonics),
                w,
                &wf,
                2,
            )],
        };
        if !ok {
            return Err(Error::Other(format!(
                "{id}: the MHBM did not converge at Omega = {w}"
            )));
        }
        files.push(c.add_integrations(id, &p, w, &mut th, &mut pending)?);
        datas.push(th);
    }
    let path = c.path(&format!("{id}.png"));
    if spectra {
        let n = datas.len() as u32;
        render_png(&path, (1100 * n, 1050), |area| {
            let cols = area.split_evenly((1, datas.len()));
            let mut maps = Vec::new();
            for (k, (a, th)) in cols.iter().zip(&datas).enumerate() {
                let label = (b'a' + k as u8) as char;
                maps.extend(spectrum::draw(
                    a,
                    th,
                    &format!(
                        "({label}) δ₂ at Ω = {}: last period and spectrum",
                        g(th.omega.unwrap_or(0.0))
                    ),
                    12,
                )?);
            }
            Ok(maps)
        })?;
    } else {
        let th = &datas[0];
        let h = 120 + 380 * quantities.len() as u32;
        render_png(&path, (1200, h), |a| {
            time_history::draw(
                a,
                th,
                quantities,
                &format!(
                    "{}, Ω = {}",
                    style::params_title(&p, pb.settings.harmonics),
                    g(omegas[0])
                ),
            )
        })?;
    }
    Ok((
        FigureEntry {
            id: id.into(),
            title: title.into(),
            parameters: style::params_title(&p, pb.settings.harmonics),
            shows: String::new(),
            images: vec![format!("{id}.png")],
            data: files,
            claims: vec![],
            pending,
            seconds: 0.0,
        },
        datas,
    ))
}

/// Figs. 12, 14, 17: the driveline's (a) max–min of δ1' and (b) rms of δ2, several series.
/// The solved series of a figure: (label, parameters, data).
type Solved = Vec<(String, Params, SweepTable)>;

/// A parameter of a series, by its title prefix.
type Getter = fn(&Params, &HbmSettings) -> f64;

/// The parameter line of a figure whose series vary some parameters: each varied one lists the
/// series' values ("μk = 1, 0.95, 0.9") instead of claiming the base case's value.
fn series_title(
    base: &Params,
    harmonics: usize,
    series: &[(String, Params, HbmSettings)],
) -> String {
    let mut t = style::params_title(base, harmonics);
    let fields: [(&str, Getter); 8] = [
        ("μk = ", |p, _| p.mu_k),
        ("T_m = ", |p, _| p.tm),
        ("T_p = ", |p, _| p.tp),
        ("I₁ = ", |p, _| p.i1),
        ("ζ = ", |p, _| p.zeta),
        ("σ = ", |p, _| p.sigma),
        ("α = ", |p, _| p.alpha),
        ("nh = ", |_, s| s.harmonics as f64),
    ];
    let base_settings = HbmSettings {
        harmonics,
        ..HbmSettings::default()
    };
    for (prefix, get) in fields {
        let mut values: Vec<f64> = Vec::new();
        for (_, p, s) in series {
            let v = get(p, s);
            if !values.contains(&v) {
                values.push(v);
            }
        }
        if values.len() < 2 {
            continue;
        }
        let one = format!("{prefix}{}", style::g(get(base, &base_settings)));
        let all = format!(
            "{prefix}{}",
            values
                .iter()
                .map(|&v| style::g(v))
                .collect::<Vec<_>>()
                .join(", ")
        );
        t = t.replacen(&one, &all, 1);
    }
    t
}

fn fig_driveline(c: &Ctx, id: &str, title: &str) -> Result<(FigureEntry, Solved)> {
    let pb = c.problem(id)?;
    let series: Vec<(String, Params, HbmSettings)> = if pb.series.is_empty() {
        vec![(
            format!("MHBM, nh = {}", pb.settings.harmonics),
            pb.params,
            pb.settings,
        )]
    } else {
        pb.series.clone()
    };
    let mut solved = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    let mut checks: Vec<Claim> = Vec::new();
    let mut a_curves = Vec::new();
    let mut b_curves = Vec::new();
    let mut files = Vec::new();
    for (k, (label, p, s)) in series.iter().enumerate() {
        let (d, _, note) = solve_resolved(p, s, pb.range()?, pb.direction)?;
        if let Some(n) = note {
            notes.push(format!("{label}: {n}"));
        }
        let mut st = CurveStyle::line(k);
        if k > 0 {
            st = CurveStyle::dashed(k);
            st.width = 2;
        }
        let lab = if label.starts_with("MHBM") {
            label.clone()
        } else {
            format!("MHBM, {label}")
        };
        a_curves.extend(extremes(&d, Signal::D1p, &lab, st, false)?);
        b_curves.extend(Curve::from_sweep(&d, Column::D2Rms, &lab, st)?);
        let f = format!(
            "{id}_{}.csv",
            label
                .replace([' ', '='], "")
                .replace(',', "_")
                .replace('.', "p")
        );
        let mut cols: Vec<String> = ["d1p_max", "d1p_min", "d2_rms", "stick_fraction"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        cols.extend(amp_cols(s.harmonics));
        let cols: Vec<&str> = cols.iter().map(|s| s.as_str()).collect();
        write_columns(&c.path(&f), &d, &cols)?;
        files.push(f);
        solved.push((label.clone(), *p, d));
    }
    let mut pending = Vec::new();
    if id == "fig12" {
        let markers_at = [0.15, 0.2, 0.23, 0.25, 0.3, 0.32, 0.4, 0.5, 0.6, 0.8, 1.0];
        let mut num = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &x in &markers_at {
            if let Some(s) = c.integrator.steady_period(&pb.params, x) {
                let Ok(s) = s.map_err(|e| pending.push(format!("Ω = {x}: {e}"))) else {
                    continue;
                };
                num.0.push(x);
                num.1
                    .push(s.d1p.iter().copied().fold(f64::NEG_INFINITY, f64::max));
                num.2
                    .push(s.d1p.iter().copied().fold(f64::INFINITY, f64::min));
                num.3.push(rms_of_period(&s.d2));
            }
        }
        if num.0.is_empty() {
            pending.push(c.pending_integration("the numerical-solution markers (xxx)"));
        } else {
            let st = CurveStyle::markers(2, Marker::Cross);
            let name = c.integrator.name();
            a_curves.extend(max_min_curves(&name, &num.0, num.1, num.2, st));
            // MHBM (first series) against the integration at the marker frequencies.
            let (_, _, d) = &solved[0];
            let rms = d.column_named("d2_rms")?;
            let mut worst = (0.0f64, 0.0);
            for (k, &x) in num.0.iter().enumerate() {
                if let Some(i) = d.omega.iter().position(|w| (w - x).abs() < 1e-9) {
                    if d.converged[i] {
                        let r = (rms[i] - num.3[k]).abs() / num.3[k];
                        if r > worst.0 {
                            worst = (r, x);
                        }
                    }
                }
            }
            checks.push(Claim {
                paper:
                    "The semi-analytical (MHBM, nh = 12) solution matches the numerical solution"
                        .into(),
                computed: format!(
                    "δ₂ rms, MHBM against {name} at {} Ω: largest difference {:.2}% (at Ω = {})",
                    num.0.len(),
                    100.0 * worst.0,
                    worst.1
                ),
                agrees: Some(worst.0 < 0.01),
            });
            b_curves.push(Curve::solved(name, num.0, num.3, st));
        }
    }
    let (_, p0, d0) = &solved[0];
    let ann = ann_for(d0, p0);
    let mut a_ann = ann.clone();
    a_ann.peaks.clear();
    let parameters = series_title(&pb.params, pb.settings.harmonics, &series);
    let a = OmegaPlot {
        title: sub("a", &parameters),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        annotations: a_ann,
        ..Default::default()
    };
    let b = OmegaPlot {
        title: sub("b", "rms of δ₂ (peaks of the first series marked)"),
        y_label: style::column_label("d2_rms"),
        curves: b_curves,
        annotations: ann,
        peaks_on_curve: true,
        ..Default::default()
    };
    two_panels(&c.path(&format!("{id}.png")), &a, &b)?;
    Ok((
        FigureEntry {
            id: id.into(),
            title: title.into(),
            parameters,
            shows: "(a) max–min of δ₁′ and (b) rms of δ₂ against Ω, with pure stick shaded (eq. 37), Ω = 1/n guides and the classified peaks of d2_rms.".into(),
            images: vec![format!("{id}.png")],
            data: files,
            claims: checks
                .into_iter()
                .chain(notes.into_iter().map(|n| Claim {
                    paper: "—".into(),
                    computed: n,
                    agrees: None,
                }))
                .collect(),
            pending,
            seconds: 0.0,
        },
        solved,
    ))
}

fn fig12(c: &Ctx) -> Result<(FigureEntry, Solved)> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig12",
        "Fig. 12: the driveline under significant stick-slip, 12 against 3 harmonics",
    )?;
    let (_, p, d12) = &solved[0];
    let peaks = peaks_of(d12, "d2_rms", p);
    let o = orders(&peaks);
    let want = [3usize, 4, 5, 7];
    let found: Vec<usize> = want.iter().copied().filter(|n| o.contains(n)).collect();
    let near_half = peaks.iter().find(|q| (q.omega - 0.5).abs() < 0.04);
    e.claims.push(Claim {
        paper: "Super-harmonic peaks of δ₂ rms at Ω ≈ 1/3, 1/4, 1/5, 1/7".into(),
        computed: format!("found: {}", describe_peaks(&peaks)),
        agrees: Some(found.len() == want.len()),
    });
    if found.len() != want.len() {
        let missing: Vec<String> = want
            .iter()
            .filter(|n| !o.contains(n))
            .map(|n| format!("1/{n}"))
            .collect();
        e.claims.push(Claim {
            paper: "(the same list)".into(),
            computed: format!("not found as a separate peak: {}", missing.join(", ")),
            agrees: Some(false),
        });
    }
    e.claims.push(Claim {
        paper:
            "The peak at Ω ≈ 1/2 is transitional (a stick-to-slip transition), not super-harmonic"
                .into(),
        computed: match near_half {
            Some(q) => format!(
                "peak at Ω = {:.3}: {}",
                q.omega,
                describe_peaks(std::slice::from_ref(q))
            ),
            None => "no peak within 0.04 of Ω = 0.5".into(),
        },
        agrees: Some(near_half.is_some_and(|q| matches!(q.kind, PeakKind::Transitional { .. }))),
    });
    if solved.len() > 1 {
        let d3 = &solved[1].2;
        // Same grid and direction: compare point by point.
        let ok: Vec<bool> = d12
            .converged
            .iter()
            .zip(&d3.converged)
            .map(|(a, b)| *a && *b)
            .collect();
        let r = rel_diff(d3.column_named("d2_rms")?, d12.column_named("d2_rms")?, &ok);
        e.claims.push(Claim {
            paper: "Three harmonic terms are not sufficient under significant stick-slip".into(),
            computed: format!("nh = 3 against nh = 12: largest difference in δ₂ rms = {:.1}% of the largest δ₂ rms", 100.0 * r),
            agrees: Some(r > 0.02),
        });
    }
    e.claims.push(Claim {
        paper: "The primary resonance (Ω ≈ 1) is not excited: the interface sticks there".into(),
        computed: format!(
            "stick fraction at the top of the range: {:.2}; {}",
            d12.column_named("stick_fraction")?
                .iter()
                .zip(&d12.omega)
                .filter(|(_, w)| **w > 0.95)
                .map(|(v, _)| *v)
                .fold(1.0f64, f64::min),
            failed_note(d12)
        ),
        agrees: Some(!o.contains(&1)),
    });
    Ok((e, solved))
}

fn fig11(c: &Ctx, solved: &[(String, Params, SweepTable)]) -> Result<FigureEntry> {
    let (_, p, d) = &solved[0];
    let ann = ann_for(d, p);
    let curves = Curve::from_sweep(
        d,
        Column::D2Rms,
        "δ₂ rms, MHBM nh = 12",
        CurveStyle::line(0).with_width(3),
    )?;
    let plot = OmegaPlot {
        title: format!(
            "A generic map like Fig. 11, from the Fig. 12 case ({})",
            style::params_title(p, 0)
        ),
        y_label: style::column_label("d2_rms"),
        curves,
        annotations: ann.clone(),
        peaks_on_curve: true,
        ..Default::default()
    };
    render_png(&c.path("fig11.png"), style::PANEL, |a| {
        Ok(vec![omega_plot::draw(a, &plot)?])
    })?;
    write_json(&c.path("fig11_peaks.json"), &ann.peaks)?;
    let nt = ann
        .peaks
        .iter()
        .filter(|q| matches!(q.kind, PeakKind::Transitional { .. }))
        .count();
    let nr = ann
        .peaks
        .iter()
        .filter(|q| matches!(q.kind, PeakKind::SuperHarmonic { .. }))
        .count();
    Ok(FigureEntry {
        id: "fig11".into(),
        title: "Fig. 11: the generic map of δ₂ under stick-slip, drawn from a real case".into(),
        parameters: style::params_title(p, 12),
        shows: "δ₂ rms with the two kinds of peak the paper names: transitional (T, at a stick-slip boundary of eq. 37) and resonant (at Ω ≈ 1/n); pure stick shaded.".into(),
        images: vec!["fig11.png".into()],
        data: vec!["fig11_peaks.json".into(), "fig12_nh12.csv".into()],
        claims: vec![Claim {
            paper: "Two types of peak: transitional at the stick-slip transition, resonant at Ω ≈ 1/n".into(),
            computed: format!("{nt} transitional and {nr} super-harmonic peaks classified: {}", describe_peaks(&ann.peaks)),
            agrees: Some(nt >= 1 && nr >= 1),
        }],
        pending: vec![],
        seconds: 0.0,
    })
}

fn fig13(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig13")?;
    let w = pb.omega_list.first().copied().unwrap_or(0.23);
    let q = [
        time_history::Quantity::Excitation,
        time_history::Quantity::D1p,
        time_history::Quantity::Tf,
    ];
    let (mut e, datas) = fig_time(
        c,
        "fig13",
        &pb,
        &[w],
        &q,
        "Fig. 13: time histories of the driveline at Ω = 0.23",
        false,
    )?;
    let s = &datas[0].series[0];
    let stuck = s.d1p.iter().filter(|v| v.abs() < 1e-2).count() as f64 / s.d1p.len() as f64;
    e.shows =
        format!("(a) the excitation torque, (b) δ₁′ and (c) T_f over two periods at Ω = {w}.");
    e.claims.push(Claim {
        paper: "The semi-analytical (MHBM) solution matches the numerical one; T_f shows the Gibbs phenomenon".into(),
        computed: format!(
            "the MHBM T_f (the friction law applied to the 12-harmonic δ₁′) ripples where the integrations are smooth — the truncation the paper calls the Gibbs phenomenon; max |T_f| = {:.3}; |δ₁′| < 0.01 for {:.0}% of the period (stick phases); see the figure for the tanh and exact-Coulomb curves",
            s.tf.iter().map(|v| v.abs()).fold(0.0f64, f64::max),
            100.0 * stuck
        ),
        agrees: None,
    });
    Ok(e)
}

fn fig15(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig15")?;
    let omegas = if pb.omega_list.is_empty() {
        vec![0.32, 0.23]
    } else {
        pb.omega_list.clone()
    };
    let (mut e, datas) = fig_time(
        c,
        "fig15",
        &pb,
        &omegas,
        &[],
        "Fig. 15: δ₂ and its spectrum at the 1/3 and 1/4 peaks",
        true,
    )?;
    e.shows = "δ₂ over its last period and the FFT amplitude of each harmonic (rustfft, 1024 samples of the period).".into();
    let paper = [
        "dictated by the first four harmonics and the mean (n = 0)",
        "dictated by the first five harmonics and the mean",
    ];
    for (k, th) in datas.iter().enumerate() {
        let s = &th.series[0];
        let w = th.omega.unwrap_or(0.0);
        let a = spectrum::harmonic_amplitudes(&s.tau, &s.d2, w, 12)?;
        let top = a.iter().copied().fold(0.0f64, f64::max);
        let sig: Vec<String> = a
            .iter()
            .enumerate()
            .filter(|(_, v)| **v >= 0.1 * top)
            .map(|(n, _)| n.to_string())
            .collect();
        let highest = a
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, v)| **v >= 0.1 * top)
            .map(|(n, _)| n)
            .max()
            .unwrap_or(0);
        let expect = if k == 0 { 4 } else { 5 };
        e.claims.push(Claim {
            paper: format!("Ω = {w}: {}", paper.get(k).unwrap_or(&"")),
            computed: format!(
                "harmonics with |b_n| ≥ 10% of the largest: n = {}; |b_0..4| = {}",
                sig.join(", "),
                a.iter()
                    .take(5)
                    .map(|v| format!("{v:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            agrees: Some(highest <= expect + 1 && highest + 1 >= expect),
        });
    }
    Ok(e)
}

fn fig_map(c: &Ctx, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params;
    let (d, _, note) = solve_resolved(&p, &pb.settings, pb.range()?, pb.direction)?;
    let m = HarmonicMap::from_sweep(&d)?;
    let t = style::params_title(&p, pb.settings.harmonics);
    rd::harmonic_map::render_waterfall(
        &c.path(&format!("{id}.png")),
        &m,
        &format!("3-D harmonic map of δ₂: {t}"),
    )?;
    rd::harmonic_map::render_heat(
        &c.path(&format!("{id}_heatmap.png")),
        &m,
        &format!("|b_n| of δ₂, log colour: {t}"),
        true,
    )?;
    let f = format!("{id}_harmonics.csv");
    let mut s = String::from("omega,converged");
    for n in 0..=m.harmonics() {
        s.push_str(&format!(",d2_amp_{n}"));
    }
    s.push('\n');
    for i in 0..m.omega.len() {
        s.push_str(&format!("{},{}", short(m.omega[i]), m.converged[i]));
        for a in &m.amplitudes[i] {
            s.push(',');
            s.push_str(&short(*a));
        }
        s.push('\n');
    }
    write_atomic(&c.path(&f), s.as_bytes())?;
    // Each harmonic's share of Σ|b_n|² averaged over the converged Ω.
    let nh = m.harmonics();
    let mut share = vec![0.0; nh + 1];
    let mut count: f64 = 0.0;
    for (a, ok) in m.amplitudes.iter().zip(&m.converged) {
        if !ok {
            continue;
        }
        let tot: f64 = a.iter().map(|v| v * v).sum::<f64>().max(1e-300);
        for n in 0..=nh {
            share[n] += a[n] * a[n] / tot;
        }
        count += 1.0;
    }
    for s in &mut share {
        *s /= count.max(1.0);
    }
    let shares = share
        .iter()
        .take(6)
        .enumerate()
        .map(|(n, s)| format!("n = {n}: {:.1}%", 100.0 * s))
        .collect::<Vec<_>>()
        .join(", ");
    let claim = if id == "fig16" {
        Claim {
            paper: "n = 0, 1 and 2 contribute most over the whole range; more super-harmonics join as Ω falls".into(),
            computed: format!("mean share of Σ|b_n|²: {shares}; {}", failed_note(&d)),
            agrees: Some(share[0] + share[1] + share[2] > 0.8),
        }
    } else {
        let r3 = m
            .amplitudes
            .iter()
            .zip(&m.converged)
            .filter(|(_, ok)| **ok)
            .map(|(a, _)| a[3] / a[1].max(1e-300))
            .fold(0.0f64, f64::max);
        Claim {
            paper: "Only the first harmonic dominates; a weak third harmonic at low Ω, too weak for a super-harmonic peak".into(),
            computed: format!("mean share of Σ|b_n|²: {shares}; largest |b_3|/|b_1| = {r3:.3}"),
            agrees: Some(share[1] > 0.8),
        }
    };
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: format!("{t}, Ω = {}", pb.range()?),
        shows: format!("|b_n| of δ₂ over n = 0..{nh} and {} values of Ω: a 3-D waterfall ({id}.png) and a heat map with a log colour scale ({id}_heatmap.png).", m.omega.len()),
        images: vec![format!("{id}.png"), format!("{id}_heatmap.png")],
        data: vec![f],
        claims: std::iter::once(claim)
            .chain(note.map(|n| Claim {
                paper: "—".into(),
                computed: n,
                agrees: None,
            }))
            .collect(),
        pending: vec![],
        seconds: 0.0,
    })
}

fn fig18(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig18")?;
    let mut series = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let range = pb.range()?;
    let list: Vec<(String, Params, HbmSettings)> = if pb.series.is_empty() {
        vec![("nh = 12".into(), pb.params, pb.settings)]
    } else {
        pb.series.clone()
    };
    let grid = range.points();
    let cf: Vec<f64> = grid
        .iter()
        .map(|&w| {
            analytic::den_hartog::non_stop(pb.params.tp, w)
                .map(|s| s.magnification)
                .unwrap_or(f64::NAN)
        })
        .collect();
    for (k, (label, p, s)) in list.iter().enumerate() {
        let mut s = *s;
        // Samples must exceed 4·nh: raise N to the next power of two where a series asks for more harmonics.
        if s.samples <= 4 * s.harmonics {
            s.samples = (4 * s.harmonics + 1).next_power_of_two();
        }
        let d = solve(p, &s, range, Direction::Down)?;
        series.push(rd::den_hartog::MagnificationSeries::from_sweep(
            &d,
            &format!("MHBM, {label}"),
            rd::den_hartog::nh_style(k),
        )?);
        let f = format!("fig18_{}.csv", label.replace([' ', '='], ""));
        write_columns(
            &c.path(&f),
            &d,
            &["magnification", "d2_max", "d2_min", "stick_fraction"],
        )?;
        files.push(f);
        // Against the closed form on its valid range (the grid is the same, swept down).
        let mag = d.column_named("magnification")?;
        let mut worst: f64 = 0.0;
        let mut at = 0.0;
        let mut n = 0;
        for (i, &w) in d.omega.iter().enumerate() {
            let j = grid.iter().position(|&x| (x - w).abs() < 1e-12);
            if let Some(j) = j {
                if cf[j].is_finite() && d.converged[i] {
                    let r = (mag[i] - cf[j]).abs() / cf[j];
                    n += 1;
                    if r > worst {
                        worst = r;
                        at = w;
                    }
                }
            }
        }
        let peak = d
            .omega
            .iter()
            .zip(mag)
            .zip(&d.converged)
            .filter(|(_, &ok)| ok)
            .map(|((w, m), _)| (*w, *m))
            .fold(
                (0.0, f64::NEG_INFINITY),
                |a, b| if b.1 > a.1 { b } else { a },
            );
        let cf_peak = grid.iter().zip(&cf).filter(|(_, v)| v.is_finite()).fold(
            (0.0, f64::NEG_INFINITY),
            |a, (w, v)| if *v > a.1 { (*w, *v) } else { a },
        );
        let peak_err = (peak.1 - cf_peak.1).abs() / cf_peak.1;
        claims.push(Claim {
            paper: format!("MHBM {label}: a good match of the magnification factor and the peak frequency; minor differences near the peak, reduced by more harmonics"),
            computed: format!(
                "MHBM peak {:.3} at Ω = {:.3} against the closed form's {:.3} at Ω = {:.3} ({:.1}% low); over the closed form's valid range ({n} points) the largest difference is {:.1}% at Ω = {at:.3}, at the edge where the closed form's amplitude falls to zero",
                peak.1, peak.0, cf_peak.1, cf_peak.0, 100.0 * peak_err, 100.0 * worst
            ),
            agrees: Some(peak_err < 0.05 && (peak.0 - cf_peak.0).abs() <= 0.02),
        });
    }
    let iv = analytic::den_hartog::valid_intervals(pb.params.tp, &grid);
    let cf_peak = grid.iter().zip(&cf).filter(|(_, v)| v.is_finite()).fold(
        (0.0, f64::NEG_INFINITY),
        |a, (w, v)| if *v > a.1 { (*w, *v) } else { a },
    );
    claims.push(Claim {
        paper: "Den Hartog's closed form (non-stop motion)".into(),
        computed: format!(
            "holds for Ω in {}; its largest value on the grid is {:.3} at Ω = {:.3}",
            iv.iter()
                .map(|i| format!("[{:.3}, {:.3}]", i[0], i[1]))
                .collect::<Vec<_>>()
                .join(", "),
            cf_peak.1,
            cf_peak.0
        ),
        agrees: None,
    });
    let t = style::params_title(&pb.params, 0);
    let closed = rd::den_hartog::closed_form(&series, pb.params.tp);
    rd::den_hartog::render(
        &c.path("fig18.png"),
        &series,
        &closed,
        &format!("Fig. 18 — {t}"),
    )?;
    Ok(FigureEntry {
        id: "fig18".into(),
        title: "Fig. 18: Den Hartog's friction damper, MHBM against the closed form".into(),
        parameters: t,
        shows: "The magnification factor x₀/(T_p/K) against Ω: MHBM with nh = 12, 24, 48 (markers) and Den Hartog's non-stop closed form (black, drawn only where it holds).".into(),
        images: vec!["fig18.png".into()],
        data: files,
        claims,
        pending: vec![],
        seconds: 0.0,
    })
}

/// An Ω × T_m atlas of d2_rms for the paper's case (kind 7), lane by lane through `sweep`.
fn atlas_tm(c: &Ctx) -> Result<FigureEntry> {
    let pb = c.problem("fig12")?;
    let base = pb.params;
    let settings = pb.settings;
    let range = OmegaRange::new(0.12, 1.0, 0.004)?;
    let mut omega = Vec::new();
    let mut value = Vec::new();
    let mut conv = Vec::new();
    let mut z = Vec::new();
    let mut csv = String::from("omega,tm,converged,d2_rms,stick_fraction\n");
    for k in 0..=40 {
        let tm = 0.02 * k as f64;
        let mut p = base;
        p.set_tm(tm)?;
        let d = solve(&p, &settings, range, Direction::Down)?;
        let rms = d.column_named("d2_rms")?;
        let sf = d.column_named("stick_fraction")?;
        for i in 0..d.omega.len() {
            omega.push(d.omega[i]);
            value.push(tm);
            conv.push(d.converged[i]);
            z.push(rms[i]);
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                short(d.omega[i]),
                short(tm),
                d.converged[i],
                short(rms[i]),
                short(sf[i])
            ));
        }
    }
    write_atomic(&c.path("atlas_tm.csv"), csv.as_bytes())?;
    let a = rd::AtlasData {
        param: "tm".into(),
        omega,
        value,
        converged: conv.clone(),
        field: "d2_rms".into(),
        z,
    };
    let t = format!(
        "Atlas of δ₂ rms over Ω × T_m: I₁ = {}, ζ = {}, T_p = {}, σ = {}, nh = {}",
        g(base.i1),
        g(base.zeta),
        g(base.tp),
        g(base.sigma),
        settings.harmonics
    );
    let boundary = rd::atlas::boundary_points(&base, &a);
    rd::atlas::render(&c.path("atlas_tm.png"), &a, &boundary, &t, false)?;
    let failed = conv.iter().filter(|c| !**c).count();
    Ok(FigureEntry {
        id: "atlas_tm".into(),
        title: "Beyond the paper: an Ω × T_m atlas (kind 7)".into(),
        parameters: format!("{t}; Ω = {range}, T_m = 0:0.8:0.02"),
        shows: "δ₂ rms over the plane, the Ω = 1/n lines and the stick-slip boundary of eq. (37) as a curve: how the peaks of Figs. 12 and 14 move with the mean torque.".into(),
        images: vec!["atlas_tm.png".into()],
        data: vec!["atlas_tm.csv".into()],
        claims: vec![Claim {
            paper: "—".into(),
            computed: format!("{} cells, {failed} not converged (grey)", conv.len()),
            agrees: None,
        }],
        pending: vec![],
        seconds: 0.0,
    })
}

fn fig14(c: &Ctx) -> Result<FigureEntry> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig14",
        "Fig. 14: the driveline without mean torque (T_m = 0, T_p = 1)",
    )?;
    let (_, p, d) = &solved[0];
    let peaks = peaks_of(d, "d2_rms", p);
    let o = orders(&peaks);
    let sym = d
        .column_named("d1p_max")?
        .iter()
        .zip(d.column_named("d1p_min")?)
        .zip(&d.converged)
        .filter(|(_, &ok)| ok)
        .map(|((a, b), _)| (a + b).abs())
        .fold(0.0f64, f64::max);
    e.claims.push(Claim {
        paper: "T_m = 0: symmetric stick-slip (max δ₁′ = −min δ₁′)".into(),
        computed: format!("largest |max δ₁′ + min δ₁′| = {sym:.2e}"),
        agrees: Some(sym < 1e-3),
    });
    e.claims.push(Claim {
        paper: "Super-harmonic resonances only around Ω ≈ 1/4 and 1/6".into(),
        computed: format!("found: {}", describe_peaks(&peaks)),
        agrees: Some(o.iter().filter(|&&n| n > 1).all(|&n| n == 4 || n == 6) && o.contains(&4)),
    });
    Ok(e)
}

fn fig17(c: &Ctx) -> Result<FigureEntry> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig17",
        "Fig. 17: negative-slope friction (eq. 40), μk = 1, 0.95, 0.9",
    )?;
    let mut bounds = Vec::new();
    for (label, p, d) in &solved {
        let mut b = Vec::new();
        for (_, idx) in d.branches() {
            let w: Vec<f64> = idx.iter().map(|&i| d.omega[i]).collect();
            let s: Vec<f64> = idx
                .iter()
                .map(|&i| d.column_named("stick_fraction").unwrap()[i])
                .collect();
            let ok: Vec<bool> = idx.iter().map(|&i| d.converged[i]).collect();
            b.extend(data_boundaries(&w, &s, &ok));
        }
        let top = b.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let peaks = peaks_of(d, "d2_rms", p);
        let big = peaks.iter().map(|q| q.value).fold(0.0f64, f64::max);
        bounds.push((
            label.clone(),
            top,
            big,
            describe_peaks(&peaks),
            failed_note(d),
        ));
    }
    let tops: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let spread = tops.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - tops.iter().copied().fold(f64::INFINITY, f64::min);
    e.claims.push(Claim {
        paper: "The stick-to-slip transition frequencies are almost identical for all μk (set by μs = 1)".into(),
        computed: format!(
            "highest transition seen in the data (stick fraction leaving 1): {}; spread {:.4}",
            bounds.iter().map(|b| format!("{}: Ω = {:.3}", b.0, b.1)).collect::<Vec<_>>().join(", "),
            spread
        ),
        agrees: Some(spread <= 0.01),
    });
    e.claims.push(Claim {
        paper: "δ₂ rms is sensitive to μk, especially at the resonant peaks".into(),
        computed: bounds
            .iter()
            .map(|b| format!("{}: largest peak {:.3}; peaks {}; {}", b.0, b.2, b.3, b.4))
            .collect::<Vec<_>>()
            .join(" | "),
        agrees: None,
    });
    Ok(e)
}

/// Runs every figure; returns the index entries.
pub fn regenerate(
    out: &Path,
    cases: &Path,
    integrators: &[&dyn Integrator],
    quiet: bool,
) -> Result<Vec<FigureEntry>> {
    let none = NoIntegrator;
    let integrator: &dyn Integrator = integrators.first().copied().unwrap_or(&none);
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let c = Ctx {
        out: out.to_path_buf(),
        cases: cases.to_path_buf(),
        integrator,
        all: integrators,
        quiet,
    };
    let mut entries = Vec::new();
    let mut timed = |name: &str, f: &mut dyn FnMut() -> Result<Vec<FigureEntry>>| -> Result<()> {
        let t = Instant::now();
        let mut es = f()?;
        let s = t.elapsed().as_secs_f64();
        if !c.quiet {
            eprintln!("paper: {name} in {s:.1} s");
        }
        let n = es.len() as f64;
        for e in &mut es {
            e.seconds = s / n;
        }
        entries.extend(es);
        Ok(())
    };
    timed("fig03", &mut || Ok(vec![fig03(&c)?]))?;
    timed("fig06", &mut || {
        Ok(vec![fig_simplified_time(
            &c,
            "fig06",
            "Fig. 6: time histories of the simplified system (I₁ = 0.01, T_p = 4.5)",
        )?])
    })?;
    timed("fig07", &mut || {
        Ok(vec![fig_simplified_freq(
            &c,
            "fig07",
            "Fig. 7: frequency response of the simplified system, continuous slip",
        )?])
    })?;
    timed("fig08", &mut || Ok(vec![fig08(&c)?]))?;
    timed("fig09", &mut || {
        Ok(vec![fig_simplified_freq(&c, "fig09", "Fig. 9: frequency response of the simplified system with stick-slip (I₁ = 0.04, T_p = 1)")?])
    })?;
    timed("fig10", &mut || {
        Ok(vec![fig_simplified_time(
            &c,
            "fig10",
            "Fig. 10: time histories of the simplified system with stick-slip",
        )?])
    })?;
    let mut fig12_solved = Vec::new();
    timed("fig12 + fig11", &mut || {
        let (e, solved) = fig12(&c)?;
        let e11 = fig11(&c, &solved)?;
        fig12_solved = solved;
        Ok(vec![e11, e])
    })?;
    let _ = fig12_solved;
    timed("fig13", &mut || Ok(vec![fig13(&c)?]))?;
    timed("fig14", &mut || Ok(vec![fig14(&c)?]))?;
    timed("fig15", &mut || Ok(vec![fig15(&c)?]))?;
    timed("fig16", &mut || {
        Ok(vec![fig_map(
            &c,
            "fig16",
            "Fig. 16: the 3-D harmonic map of the driveline",
        )?])
    })?;
    timed("fig17", &mut || Ok(vec![fig17(&c)?]))?;
    timed("fig18", &mut || Ok(vec![fig18(&c)?]))?;
    timed("fig19", &mut || {
        Ok(vec![fig_map(
            &c,
            "fig19",
            "Fig. 19: the 3-D harmonic map of Den Hartog's damper",
        )?])
    })?;
    timed("atlas", &mut || Ok(vec![atlas_tm(&c)?]))?;
    // The paper's figures in order, then the extras.
    entries.sort_by_key(|e| (!e.id.starts_with("fig"), e.id.clone()));
    Ok(entries)
}

/// The index.md text.
pub fn index_markdown(entries: &[FigureEntry], total_s: f64) -> String {
    let mut s = String::new();
    s.push_str("# The paper's figures, regenerated\n\n");
    s.push_str(
        "Duan & Singh, J. Sound Vib. 2005: every computational figure regenerated by \
         `stickslip paper` from the case files in `cases/`, through the library (MHBM sweeps, the \
         closed forms of `analytic`, `Summary`). Each figure has its data beside it (CSV). \
         Claims of the paper are set beside what was computed; where they disagree the entry says \
         so. Peaks are found and classified by `results::peaks`: transitional where the curve \
         falls monotonically from the peak to a stick-slip boundary of eq. (37) within 10% of it; \
         resonant where |nΩ − 1| ≤ 0.1; otherwise unclassified (?). Time-domain series appear \
         where an integrator is plugged in; where none is, each entry says what is not drawn.\n\n",
    );
    s.push_str(&format!(
        "Total wall time: {total_s:.1} s (CPU backend).\n\n"
    ));
    let agree = entries
        .iter()
        .flat_map(|e| &e.claims)
        .filter(|c| c.agrees == Some(true))
        .count();
    let disagree = entries
        .iter()
        .flat_map(|e| &e.claims)
        .filter(|c| c.agrees == Some(false))
        .count();
    s.push_str(&format!(
        "Claims checked: {agree} agree, {disagree} disagree (listed with ✗ below).\n\n"
    ));
    for e in entries {
        s.push_str(&format!("## {}\n\n", e.title));
        for img in &e.images {
            s.push_str(&format!("![{}]({img})\n\n", e.id));
        }
        s.push_str(&format!("- **Parameters:** {}\n", e.parameters));
        s.push_str(&format!("- **Shows:** {}\n", e.shows));
        s.push_str(&format!(
            "- **Data:** {}\n",
            e.data
                .iter()
                .map(|d| format!("[`{d}`]({d})"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        s.push_str(&format!("- **Time:** {:.2} s\n\n", e.seconds));
        if !e.claims.is_empty() {
            s.push_str("| | The paper | Computed |\n|---|---|---|\n");
            for c in &e.claims {
                let mark = match c.agrees {
                    Some(true) => "✓",
                    Some(false) => "✗ **disagrees**",
                    None => "·",
                };
                s.push_str(&format!(
                    "| {mark} | {} | {} |\n",
                    c.paper.replace('|', "\\|"),
                    c.computed.replace('|', "\\|")
                ));
            }
            s.push('\n');
        }
        for p in &e.pending {
            s.push_str(&format!("> Not drawn yet: {p}.\n\n"));
        }
    }
    s
}

/// Runs `stickslip paper`.
pub fn run(args: &PaperArgs) -> Result<()> {
    if !args.cases.is_dir() {
        return Err(crate::error::InvalidInput::new(
            "cases",
            args.cases.display(),
            "a folder holding the case files figNN.toml",
        )
        .into());
    }
    let t = Instant::now();
    let tanh = TimeDomain {
        method: Method::Smooth,
    };
    let coulomb = TimeDomain {
        method: Method::Coulomb,
    };
    let entries = regenerate(&args.out, &args.cases, &[&tanh, &coulomb], args.quiet)?;
    let total = t.elapsed().as_secs_f64();
    write_atomic(
        &args.out.join("index.md"),
        index_markdown(&entries, total).as_bytes(),
    )?;
    write_json(
        &args.out.join("paper.json"),
        &serde_json::json!({
            "program": "stickslip",
            "version": env!("CARGO_PKG_VERSION"),
            "total_seconds": total,
            "figures": entries,
        }),
    )?;
    if !args.quiet {
        eprintln!(
            "paper: {} figures in {total:.1} s -> {}",
            entries.len(),
            args.out.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_title_lists_a_varied_parameter_instead_of_the_base_value() {
        let base = Params {
            friction: crate::params::FrictionKind::Decaying,
            mu_k: 1.0,
            ..Params::default()
        };
        let s = HbmSettings::default();
        let series: Vec<(String, Params, HbmSettings)> = [1.0, 0.95, 0.9]
            .iter()
            .map(|&m| (format!("mu_k = {m}"), Params { mu_k: m, ..base }, s))
            .collect();
        let t = series_title(&base, s.harmonics, &series);
        assert!(t.contains("μk = 1, 0.95, 0.9"), "{t}");
        assert_eq!(t.matches("μk").count(), 1, "{t}");
        // Nothing varied: the plain title.
        let one = &series[..1];
        assert_eq!(
            series_title(&base, s.harmonics, one),
            style::params_title(&base, s.harmonics)
        );
    }
}
