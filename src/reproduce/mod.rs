//! The paper's gallery: every computational figure of Duan and Singh (2005) regenerated from
//! the case files in `cases/` — Figs. 3, 6-10 and 12-19, plus a generic map like Fig. 11 drawn
//! from a real case and an Ω × T_m atlas — as `figNN.png` with the data behind each (CSV),
//! and an `index.md` that sets the paper's claims beside what was computed
//! (`stickslip paper`).
//!
//! One file per group of figures (`linear.rs`, `simplified.rs`, `driveline.rs`, `maps.rs`), each
//! figure returning its [`FigureEntry`] (plots and data written, claims checked);
//! [`regenerate`] runs them all and [`write_index`] writes index.md and paper.json. The
//! time-domain series (Figs. 6, 10, 13, 15 and the "numerical solution" markers of Figs. 7,
//! 9, 12) come from an [`Integrator`].

mod driveline;
mod linear;
mod maps;
mod network;
mod simplified;

use driveline::{fig11, fig12, fig13, fig14, fig17};
use linear::fig03;
use maps::{atlas_tm, fig15, fig18, fig_map};
use simplified::{fig08, fig_simplified_freq, fig_simplified_time};

use crate::analytic::{self, one_term::one_term};
use crate::case::Problem;
use crate::error::{Error, Result};
use crate::integrate::models::Coulomb;
use crate::integrate::{steady_state, Initial, IntegrationSettings, Method};
use crate::model::state_space::StateSpace;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::render::data::{TimeHistoryData, TimeSeries};
use crate::render::harmonic_map::HarmonicMap;
use crate::render::omega_plot::{self, Curve, CurveStyle, LegendAt, Marker, OmegaPlot};
use crate::render::style::{self, g};
use crate::render::{
    self, render_figure, spectrum, time_history, FigureFile, FigureOptions, RenderInfo,
};
use crate::results::peaks::{branch_peaks, data_boundaries, Peak, PeakKind, PeakSettings};
use crate::results::write::{write_atomic, write_json};
use crate::results::{Annotations, Column, Signal, SweepTable, Waveforms};
use crate::sweep::resolve::{point_resolved, sweep_resolved};
use crate::sweep::Direction;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A time-domain solver for the figures' "numerical solution" series.
pub trait Integrator {
    /// The method's name in legends ("tanh RK45", "exact Coulomb").
    fn name(&self) -> String;
    /// One steady-state period at Ω, sampled (τ from the start of the period); None where this
    /// integrator does not apply to the system.
    fn steady_period(&self, params: &Params, omega: f64) -> Option<Result<TimeSeries>>;
}

/// The time-domain integrators: DOPRI5 on the smoothed law, or exact Coulomb (event
/// driven, torsional and den-hartog only), from the MHBM state, to a periodic steady state.
pub struct TimeDomain {
    /// DOPRI5 on the case's smooth law, or exact Coulomb friction.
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
                return Err(Error::NotPeriodic {
                    periods: s.periods,
                    periodicity: format!("{:?}", s.periodicity),
                });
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

/// A closed steady period (its last sample repeats the first) repeated `k` times: the
/// integrators return a periodic steady state (checked), which repeats exactly.
fn repeat_period(s: TimeSeries, period: f64, k: usize) -> TimeSeries {
    if k <= 1 || s.tau.len() < 2 {
        return s;
    }
    let n = s.tau.len() - 1;
    let rep = |x: &[f64]| -> Vec<f64> {
        let mut out: Vec<f64> = (0..k).flat_map(|_| x[..n].iter().copied()).collect();
        out.push(x[n]);
        out
    };
    let mut tau: Vec<f64> = (0..k)
        .flat_map(|j| s.tau[..n].iter().map(move |t| t + period * j as f64))
        .collect();
    tau.push(s.tau[n] + period * (k - 1) as f64);
    TimeSeries {
        method: s.method.clone(),
        tau,
        excitation: rep(&s.excitation),
        d1p: rep(&s.d1p),
        tf: rep(&s.tf),
        d2: rep(&s.d2),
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
    /// What the paper says ("—" for a note with no claim of the paper behind it).
    pub paper: String,
    /// What was computed, in words and numbers.
    pub computed: String,
    /// true: agrees; false: disagrees (said plainly); None: not checkable here.
    pub agrees: Option<bool>,
}

/// One figure of the index.
#[derive(Debug, Clone, Serialize)]
pub struct FigureEntry {
    /// The figure's file stem ("fig11"); the paper's figures sort first by it.
    pub id: String,
    /// The index's heading ("Fig. 11: ...").
    pub title: String,
    /// The parameters the figure was computed with, in one line.
    pub parameters: String,
    /// What the figure draws.
    pub shows: String,
    /// The PNG files, relative to the output directory.
    pub images: Vec<String>,
    /// The data files (CSV, JSON) beside the images.
    pub data: Vec<String>,
    /// The paper's claims set beside what was computed.
    pub claims: Vec<Claim>,
    /// Series not drawn yet, and why.
    pub pending: Vec<String>,
    /// Wall time, seconds: its group's time shared evenly among the group's figures.
    pub seconds: f64,
    /// What was drawn for each of `images` (pixel maps and layout), in drawing order; not in
    /// paper.json.
    #[serde(skip)]
    pub renders: Vec<RenderInfo>,
}

/// Where the figures are written, the cases they read and the integrators they draw.
struct Gallery<'a> {
    out: PathBuf,
    cases: PathBuf,
    /// The integrator of the "numerical solution" markers (the paper's RK on the smoothed law).
    integrator: &'a dyn Integrator,
    /// Every integrator drawn in the time histories (tanh, exact Coulomb).
    all: &'a [&'a dyn Integrator],
    /// Format, size and resolution of the figures.
    figure: FigureOptions,
    /// What each figure drawn so far looked like (its panels' layout), for the index entries.
    rendered: std::cell::RefCell<Vec<RenderInfo>>,
}

impl Gallery<'_> {
    fn problem(&self, id: &str) -> Result<Problem> {
        Problem::from_case(&self.cases.join(format!("{id}.toml")))
    }
    fn path(&self, name: &str) -> PathBuf {
        self.out.join(name)
    }
    /// The figure file `stem` in the gallery's format.
    fn figure(&self, stem: impl AsRef<str>) -> FigureFile {
        self.figure.file(&self.out, stem.as_ref())
    }
    /// The figure's file name `stem.EXT`, as the index lists it.
    fn image(&self, stem: impl AsRef<str>) -> String {
        self.figure.file_name(stem.as_ref())
    }
    /// Keeps what a render drew, for the entry of its figure.
    fn keep(&self, info: RenderInfo) {
        self.rendered.borrow_mut().push(info);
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
        // The integrations span as many periods as the series already drawn (the MHBM's),
        // so that every method covers the same time axis.
        let period = std::f64::consts::TAU / w;
        let periods = th
            .series
            .first()
            .and_then(|s| Some(s.tau.last()? - s.tau.first()?))
            .map_or(1, |span| ((span / period).round() as usize).max(1));
        for ig in self.all {
            match ig.steady_period(p, w) {
                Some(Ok(s)) => th.series.push(repeat_period(s, period, periods)),
                Some(Err(e)) => pending.push(format!("Ω = {w}: {}: {e}", ig.name())),
                None => pending.push(self.not_applicable(&format!("Ω = {w}"), *ig)),
            }
        }
        let csv = format!("{id}_omega{w}.csv");
        write_atomic(&self.path(&csv), th.to_csv().as_bytes())?;
        Ok(csv)
    }

    /// Why `what` of `integrator` is not drawn: it does not apply to the system.
    fn not_applicable(&self, what: &str, integrator: &dyn Integrator) -> String {
        format!(
            "{what}: the {} series are not drawn — that integrator does not apply to this system",
            integrator.name()
        )
    }

    /// Why the numerical-solution markers are not drawn: no marker frequency reached a
    /// periodic steady state.
    fn markers_not_drawn(&self) -> String {
        format!(
            "the numerical-solution markers (xxx): no {} steady state was found at the marker \
             frequencies",
            self.integrator.name()
        )
    }
}

/// The event-driven exact-Coulomb steady state at Ω of `params`' system with its law made
/// exact, from rest: the gallery's reference where the friction sticks. `None` where the
/// integration does not settle to a period.
fn exact_reference(
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
) -> Result<Option<crate::results::summary::Summary>> {
    let exact = Params {
        friction: params.friction.exact(),
        ..params.clone()
    };
    let ss = steady_state(
        &exact,
        omega,
        settings,
        Method::Coulomb,
        &Initial::Rest,
        &IntegrationSettings::default(),
    )?;
    Ok(ss.summary)
}

/// Solves a sweep (CPU backend), raising N where points fail
/// ([`crate::sweep::resolve::sweep_resolved`]), and returns its columns, the settings used and
/// a note for the index when N was raised.
fn solve_resolved(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<(SweepTable, HbmSettings, Option<String>)> {
    let r = sweep_resolved(params, settings, range, direction)?;
    let d = SweepTable::from_sweep(&r.result, params, &r.settings);
    let note = (r.settings.samples != settings.samples).then(|| {
        format!(
            "with the case's N = {} samples {} of {} points did not converge (the switch of tanh(σδ₁′) falls between samples); N = {} was used: {} failed",
            settings.samples,
            r.first_failed,
            d.omega.len(),
            r.settings.samples,
            r.result.failed()
        )
    });
    Ok((d, r.settings, note))
}

/// Solves a sweep (CPU backend) and returns its columns.
fn solve(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<SweepTable> {
    let r = crate::sweep::resolve::sweep_cpu(params, settings, range, direction)?;
    Ok(SweepTable::from_sweep(&r, params, settings))
}

/// One point's waveforms on the branch of the figure's sweep
/// ([`crate::sweep::resolve::point_on_branch`]) and whether it converged.
fn point(
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    range: Option<OmegaRange>,
    direction: Direction,
) -> Result<(Waveforms, bool)> {
    let s = crate::sweep::resolve::point_on_branch(params, settings, omega, range, direction)?;
    Ok((
        Waveforms::from_coeffs(params, omega, settings, &s.coeffs),
        s.converged(),
    ))
}

/// A few decimals for CSV data (7 significant digits keeps the gallery small).
fn seven_digits(x: f64) -> String {
    if x.is_finite() {
        let s = format!("{x:.7e}");
        // 1.2345670e-1 → parse back for the shortest text of that rounded value.
        s.parse::<f64>().map(|v| format!("{v}")).unwrap_or(s)
    } else {
        "nan".into()
    }
}

/// Writes the drawn columns of a sweep (sweep.csv names, 7 significant digits).
fn write_columns(path: &Path, d: &SweepTable, cols: &[Column]) -> Result<()> {
    let mut s = String::from("omega,direction,converged");
    for c in cols {
        s.push(',');
        s.push_str(&c.name());
    }
    s.push('\n');
    let data: Vec<&[f64]> = cols.iter().map(|&c| d.column(c)).collect::<Result<_>>()?;
    for i in 0..d.omega.len() {
        s.push_str(&format!(
            "{},{},{}",
            seven_digits(d.omega[i]),
            d.branch[i],
            d.converged[i]
        ));
        for c in &data {
            s.push(',');
            s.push_str(&seven_digits(c[i]));
        }
        s.push('\n');
    }
    write_atomic(path, s.as_bytes())
}

fn panel_title(label: &str, s: &str) -> String {
    format!("({label}) {s}")
}

/// Peaks of a sweep's d2_rms (or another column), per branch, with the boundaries of eq. (37)
/// where the system has a stick state, else those seen in the data.
fn peaks_of(d: &SweepTable, column: Column, params: &Params) -> Vec<Peak> {
    let (lo, hi) = d.omega_span();
    let mut boundaries = Vec::new();
    if params.system.has_friction() {
        if let Ok(r) = OmegaRange::new(lo, hi, (hi - lo) / 4000.0) {
            boundaries = analytic::stick::stick_boundary(params, &r).boundaries;
        }
    }
    let Ok(col) = d.column(column) else {
        return vec![];
    };
    let per_branch = branch_peaks(
        &d.branches(),
        &d.omega,
        col,
        &d.converged,
        &boundaries,
        &PeakSettings::default(),
    );
    let mut out: Vec<Peak> = Vec::new();
    for p in per_branch.into_iter().flat_map(|b| b.peaks) {
        // Both branches find the same peak where the response is unique: keep one.
        if !out.iter().any(|q| (q.omega - p.omega).abs() < 1e-9) {
            out.push(p);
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
fn two_panels(out: &FigureFile, a: &OmegaPlot, b: &OmegaPlot) -> Result<RenderInfo> {
    render_figure(out, (1200, 1400), |area| {
        let (top, bottom) = area.split_vertically(700);
        Ok(vec![
            omega_plot::draw(&top, a)?,
            omega_plot::draw(&bottom, b)?,
        ])
    })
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
    render::velocity_band::extreme_curves(d, signal, label, st, mean)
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

/// A group of figures solved together (Fig. 11 reuses the sweeps of Fig. 12).
type Figures = fn(&Gallery) -> Result<Vec<FigureEntry>>;

/// The figure groups in the order they are solved, each with its name for progress.
const FIGURES: [(&str, Figures); 16] = [
    ("fig03", |c| Ok(vec![fig03(c)?])),
    ("fig06", |c| {
        Ok(vec![fig_simplified_time(
            c,
            "fig06",
            "Fig. 6: time histories of the simplified system (I₁ = 0.01, T_p = 4.5)",
        )?])
    }),
    ("fig07", |c| {
        Ok(vec![fig_simplified_freq(
            c,
            "fig07",
            "Fig. 7: frequency response of the simplified system, continuous slip",
        )?])
    }),
    ("fig08", |c| Ok(vec![fig08(c)?])),
    ("fig09", |c| {
        Ok(vec![fig_simplified_freq(
            c,
            "fig09",
            "Fig. 9: frequency response of the simplified system with stick-slip (I₁ = 0.04, T_p = 1)",
        )?])
    }),
    ("fig10", |c| {
        Ok(vec![fig_simplified_time(
            c,
            "fig10",
            "Fig. 10: time histories of the simplified system with stick-slip",
        )?])
    }),
    ("fig12 + fig11", |c| {
        let (e, solved) = fig12(c)?;
        Ok(vec![fig11(c, &solved)?, e])
    }),
    ("fig13", |c| Ok(vec![fig13(c)?])),
    ("fig14", |c| Ok(vec![fig14(c)?])),
    ("fig15", |c| Ok(vec![fig15(c)?])),
    ("fig16", |c| {
        Ok(vec![fig_map(
            c,
            "fig16",
            "Fig. 16: the 3-D harmonic map of the driveline",
        )?])
    }),
    ("fig17", |c| Ok(vec![fig17(c)?])),
    ("fig18", |c| Ok(vec![fig18(c)?])),
    ("fig19", |c| {
        Ok(vec![fig_map(
            c,
            "fig19",
            "Fig. 19: the 3-D harmonic map of Den Hartog's damper",
        )?])
    }),
    ("atlas", |c| Ok(vec![atlas_tm(c)?])),
    ("driveline", network::real_driveline),
];

/// Runs every figure; returns the index entries.
///
/// `markers` draws the "numerical solution" markers, `integrators` the time histories;
/// `progress` hears each group of figures and its wall time as it finishes.
pub fn regenerate(
    out: &Path,
    cases: &Path,
    markers: &dyn Integrator,
    integrators: &[&dyn Integrator],
    figure: &FigureOptions,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<Vec<FigureEntry>> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let c = Gallery {
        out: out.to_path_buf(),
        cases: cases.to_path_buf(),
        integrator: markers,
        all: integrators,
        figure: *figure,
        rendered: std::cell::RefCell::new(Vec::new()),
    };
    let mut entries = Vec::new();
    for (name, figures) in FIGURES {
        let t = Instant::now();
        let mut es = figures(&c)?;
        let s = t.elapsed().as_secs_f64();
        progress(name, s);
        let n = es.len() as f64;
        let rendered = std::mem::take(&mut *c.rendered.borrow_mut());
        for e in &mut es {
            e.seconds = s / n;
            e.renders = rendered
                .iter()
                .filter(|r| {
                    r.path
                        .file_name()
                        .is_some_and(|f| e.images.iter().any(|i| f == i.as_str()))
                })
                .cloned()
                .collect();
        }
        entries.extend(es);
    }
    // The paper's figures in order, then the extras.
    entries.sort_by_key(|e| (!e.id.starts_with("fig"), e.id.clone()));
    Ok(entries)
}

/// Writes DIR/index.md and DIR/paper.json for the figures, which took `total_s` seconds.
pub fn write_index(out: &Path, entries: &[FigureEntry], total_s: f64) -> Result<()> {
    write_atomic(
        &out.join("index.md"),
        index_markdown(entries, total_s).as_bytes(),
    )?;
    write_json(
        &out.join("paper.json"),
        &serde_json::json!({
            "program": "stickslip",
            "version": env!("CARGO_PKG_VERSION"),
            "total_seconds": total_s,
            "figures": entries,
        }),
    )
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
        if !e.data.is_empty() {
            s.push_str(&format!(
                "- **Data:** {}\n",
                e.data
                    .iter()
                    .map(|d| format!("[`{d}`]({d})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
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
#[cfg(test)]
mod tests {
    use super::driveline::series_title;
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
            .map(|&m| {
                (
                    format!("mu_k = {m}"),
                    Params {
                        mu_k: m,
                        ..base.clone()
                    },
                    s,
                )
            })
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
