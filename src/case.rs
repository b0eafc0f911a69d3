//! Case files (TOML) and what overrides them, merged and validated in one pass before any work
//! starts ([`Problem`]). Overrides (the command-line flags) win over the case file; the case
//! file over the defaults (the paper's driveline case, nh = 12, N = 256, σ = 50).

use crate::error::{Error, InvalidInput, Result};
use crate::eval::backend::BackendKind;
use crate::model::units::{Physical, PhysicalFrequency, Scales};
use crate::params::network::{
    ClutchSpec, InertiaSpec, Network, NetworkRef, NetworkSpec, SpringSpec, TorqueSpec,
};
use crate::params::{FrictionKind, HbmSettings, OmegaRange, Params, System};
use crate::sweep::Direction;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `vary` in a case file: one `"NAME=START:STOP:STEP"` or a list of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum VarySpec {
    /// One axis.
    One(String),
    /// Several axes, in order (the first varies slowest).
    Many(Vec<String>),
}

impl VarySpec {
    /// The axes' texts, in order.
    pub fn specs(&self) -> Vec<String> {
        match self {
            VarySpec::One(s) => vec![s.clone()],
            VarySpec::Many(v) => v.clone(),
        }
    }
}

/// `omega` in a case file: `"START:STOP:STEP"` or `{ start, stop, step }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OmegaSpec {
    /// `"START:STOP:STEP"`, as the `--omega` flag takes it.
    Text(String),
    /// `{ start, stop, step }`.
    Table {
        /// The lowest Ω, eq. (2i).
        start: f64,
        /// The highest Ω.
        stop: f64,
        /// The spacing ΔΩ.
        step: f64,
    },
}

impl OmegaSpec {
    /// The validated Ω grid; errs (field `omega`) when the text does not parse or
    /// 0 < START < STOP, STEP > 0 does not hold.
    pub fn to_range(&self) -> std::result::Result<OmegaRange, InvalidInput> {
        match self {
            OmegaSpec::Text(s) => OmegaRange::parse("omega", s),
            OmegaSpec::Table { start, stop, step } => {
                let r = OmegaRange {
                    start: *start,
                    stop: *stop,
                    step: *step,
                };
                r.validate("omega")?;
                Ok(r)
            }
        }
    }
}

/// The `[physical]` table: a driveline in SI units (eq. 1, 41) and its frequency axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CasePhysical {
    /// Ī1, kg·m² (torsional systems).
    pub inertia_1: Option<f64>,
    /// Ī2 (Ī_e for Den Hartog), kg·m².
    pub inertia_2: f64,
    /// K̄, N·m/rad.
    pub stiffness: f64,
    /// C̄, N·m·s/rad.
    #[serde(default)]
    pub damping: f64,
    /// C̄12 of the linear variant, N·m·s/rad.
    pub damping_12: Option<f64>,
    /// T̄_sf, N·m.
    pub friction_torque: f64,
    /// T̄_m, N·m.
    #[serde(default)]
    pub mean_torque: f64,
    /// T̄_p, N·m.
    pub pulsating_torque: f64,
    /// ω̄ range "START:STOP:STEP" in rad/s.
    pub omega_rad_s: Option<String>,
    /// Engine speed range "START:STOP:STEP" in rpm (ω̄ = (N_e/2)·Ω̄_e), with `cylinders`.
    pub engine_rpm: Option<String>,
    /// N_e, the cylinders of the four-stroke engine: `engine_rpm` fires at ω̄ = (N_e/2)·Ω̄_e.
    pub cylinders: Option<u32>,
}

/// A case file. Every key is optional; unknown keys are an error.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// A one-line title (figure captions, JSON).
    pub title: Option<String>,
    /// What the case shows, for the `paper` index.
    pub description: Option<String>,
    /// A series label, inside `[[series]]`.
    pub label: Option<String>,
    /// torsional | simplified | linear | den-hartog | duffing.
    pub system: Option<String>,
    /// tanh (eq. 31) | decaying (eq. 40).
    pub friction: Option<String>,
    /// I1 = Ī1/Ī2, eq. (2b).
    pub i1: Option<f64>,
    /// ζ, eq. (2d).
    pub zeta: Option<f64>,
    /// ζ1 of the linear variant, eq. (5).
    pub zeta1: Option<f64>,
    /// T_m, mean torque / T_sf, eq. (2e).
    pub tm: Option<f64>,
    /// T_p, pulsating torque / T_sf, eq. (2f).
    pub tp: Option<f64>,
    /// σ, the conditioning factor of eq. (31).
    pub sigma: Option<f64>,
    /// μk of eq. (40), in (0, 1] (`mu-k` is accepted too).
    #[serde(alias = "mu-k")]
    pub mu_k: Option<f64>,
    /// α of eq. (40), ≥ 0.
    pub alpha: Option<f64>,
    /// γ, the cubic stiffness (duffing).
    pub gamma: Option<f64>,
    /// F, the forcing amplitude (duffing).
    pub force: Option<f64>,
    /// nh, the number of harmonics.
    pub harmonics: Option<usize>,
    /// N, samples per period: a power of two > 4·nh.
    pub samples: Option<usize>,
    /// ε of eq. (30).
    pub tol: Option<f64>,
    /// Newton iterations before a point is declared failed.
    pub max_iterations: Option<usize>,
    /// The Ω grid (eq. 2i); or give it in SI units in `[physical]`, not both.
    pub omega: Option<OmegaSpec>,
    /// Single frequencies of interest (time histories, spectra, validation), e.g. [0.5, 0.9].
    pub omega_list: Option<Vec<f64>>,
    /// auto | up | down | both.
    pub direction: Option<String>,
    /// auto | cpu | gpu.
    pub backend: Option<String>,
    /// The atlas's axes besides Ω: "NAME=START:STOP:STEP", or a list of up to four of them
    /// (`stickslip atlas`; others ignore it).
    pub vary: Option<VarySpec>,
    /// The driveline in SI units, converted to the dimensionless parameters (eq. 2).
    pub physical: Option<CasePhysical>,
    /// Overlaid series (figures that compare nh, T_m, μk, ...): each overrides the case's keys.
    #[serde(default)]
    pub series: Vec<CaseFile>,
    /// Engine speed "START:STOP:STEP" in rpm of a driveline (with `cylinders`):
    /// Ω = (cylinders/2)·rpm·2π/60, the firing frequency of a four-stroke engine.
    pub engine_rpm: Option<String>,
    /// The cylinders of a driveline's four-stroke engine (with `engine_rpm`), 1 to 32.
    pub cylinders: Option<u32>,
    /// The inertias of a driveline (`system = "driveline"`).
    #[serde(default)]
    pub inertia: Vec<InertiaSpec>,
    /// Its springs and viscous dampers.
    #[serde(default)]
    pub spring: Vec<SpringSpec>,
    /// Its dry-friction interfaces.
    #[serde(default)]
    pub clutch: Vec<ClutchSpec>,
    /// Its torques (mean and engine orders).
    #[serde(default)]
    pub torque: Vec<TorqueSpec>,
}

impl CaseFile {
    /// Reads and parses a case file; errs with [`Error::CaseFile`] when it cannot be read,
    /// is not TOML or has an unknown key.
    pub fn read(path: &Path) -> Result<CaseFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::CaseFile {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        toml::from_str(&text).map_err(|e| Error::CaseFile {
            path: path.display().to_string(),
            message: e.to_string().trim().to_string(),
        })
    }
}

/// What overrides a case file's keys (the command-line flags); `None` keeps the case's value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// torsional | simplified | linear | den-hartog | duffing
    pub system: Option<String>,
    /// I1 = Ī1/Ī2, eq. (2b)
    pub i1: Option<f64>,
    /// ζ, eq. (2d)
    pub zeta: Option<f64>,
    /// ζ1 of the linear variant, eq. (5)
    pub zeta1: Option<f64>,
    /// T_m, mean torque / T_sf, eq. (2e)
    pub tm: Option<f64>,
    /// T_p, pulsating torque / T_sf, eq. (2f)
    pub tp: Option<f64>,
    /// tanh (eq. 31) | decaying (eq. 40)
    pub friction: Option<String>,
    /// σ, the conditioning factor of eq. (31)
    pub sigma: Option<f64>,
    /// μk of eq. (40), in (0, 1]
    pub mu_k: Option<f64>,
    /// α of eq. (40), >= 0
    pub alpha: Option<f64>,
    /// γ, cubic stiffness (duffing)
    pub gamma: Option<f64>,
    /// F, forcing amplitude (duffing)
    pub force: Option<f64>,
    /// nh, the number of harmonics (default 12)
    pub harmonics: Option<usize>,
    /// N, samples per period: a power of two > 4·nh (default 256)
    pub samples: Option<usize>,
    /// ε of eq. (30) (default 1e-10)
    pub tol: Option<f64>,
    /// Newton iterations before a point is declared failed (default 60)
    pub max_iterations: Option<usize>,
    /// Ω grid START:STOP:STEP (START < STOP; the order is --direction)
    pub omega: Option<String>,
    /// auto | up | down | both
    pub direction: Option<String>,
    /// auto | cpu | gpu
    pub backend: Option<String>,
}

/// A merged, validated problem.
#[derive(Debug, Clone, Serialize)]
pub struct Problem {
    /// The case's one-line title.
    pub title: Option<String>,
    /// What the case shows, for the `paper` index.
    pub description: Option<String>,
    /// The case file read, if any.
    pub case: Option<PathBuf>,
    /// The system, friction law and dimensionless parameters, validated.
    pub params: Params,
    /// nh, N, ε and the iteration limit, validated.
    pub settings: HbmSettings,
    /// The Ω grid, where the case or the flags give one.
    pub range: Option<OmegaRange>,
    /// Which branches a sweep traces (default auto).
    pub direction: Direction,
    /// Where the residue is evaluated (default auto).
    pub backend: BackendKind,
    /// Present where the case was given in SI units.
    pub scales: Option<Scales>,
    /// Single frequencies of interest from the case file (`omega_list`).
    pub omega_list: Vec<f64>,
    /// Overlaid series of the case file, each resolved like the case itself.
    pub series: Vec<(String, Params, HbmSettings)>,
    /// A driveline's engine: Ω = (cylinders/2)·rpm·2π/60 (the `rpm` column).
    pub engine: Option<EngineAxis>,
}

/// The engine-speed axis of a driveline case: `engine_rpm` and `cylinders`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EngineAxis {
    /// The cylinders of the four-stroke engine.
    pub cylinders: u32,
}

impl EngineAxis {
    /// Ω per rpm: (cylinders/2)·2π/60.
    pub fn omega_per_rpm(&self) -> f64 {
        self.cylinders as f64 / 2.0 * std::f64::consts::TAU / 60.0
    }

    /// The engine speed in rpm at Ω (rounded to 1e-9 rpm, so a grid given in rpm reads back
    /// as given).
    pub fn rpm(&self, omega: f64) -> f64 {
        (omega / self.omega_per_rpm() * 1e9).round() / 1e9
    }
}

/// The keys of the built-in systems, which a driveline case must not give (its elements carry
/// their own numbers).
const BUILT_IN_KEYS: [&str; 10] = [
    "i1", "zeta", "zeta1", "tm", "tp", "friction", "mu_k", "alpha", "gamma", "force",
];

/// Whether `$src` (a case or the flags) gives any of [`BUILT_IN_KEYS`]; the first one given.
macro_rules! built_in_key {
    ($src:expr) => {
        built_in_key!($src, false)
    };
    ($src:expr, $friction_allowed:expr) => {{
        let src = $src;
        let given = [
            src.i1.is_some(),
            src.zeta.is_some(),
            src.zeta1.is_some(),
            src.tm.is_some(),
            src.tp.is_some(),
            src.friction.is_some() && !$friction_allowed,
            src.mu_k.is_some(),
            src.alpha.is_some(),
            src.gamma.is_some(),
            src.force.is_some(),
        ];
        given.iter().position(|&g| g).map(|i| BUILT_IN_KEYS[i])
    }};
}

/// The network of a driveline case: its elements, with `sigma_default` (the case's `sigma`)
/// for clutches that give none and `sigma_all` (the `--sigma` flag) over every clutch.
fn driveline_network(
    case: &CaseFile,
    sigma_default: Option<f64>,
    sigma_all: Option<f64>,
    exact_all: bool,
) -> std::result::Result<Network, InvalidInput> {
    let mut spec = NetworkSpec {
        inertia: case.inertia.clone(),
        spring: case.spring.clone(),
        clutch: case.clutch.clone(),
        torque: case.torque.clone(),
    };
    for c in spec.clutch.iter_mut() {
        if let Some(s) = sigma_all {
            c.sigma = Some(s);
        } else if c.sigma.is_none() {
            c.sigma = sigma_default;
        }
        if exact_all {
            // `--friction coulomb`: every clutch's law becomes its exact (set-valued) form,
            // with its own μk and α.
            let decaying = matches!(
                c.friction.as_deref(),
                Some("decaying") | Some("coulomb-decaying")
            );
            c.friction = Some(
                if decaying {
                    "coulomb-decaying"
                } else {
                    "coulomb"
                }
                .to_string(),
            );
        }
    }
    Network::new(spec)
}

/// Layers the problem keys of `$src` (a case file or the flags, which use the same names) over
/// `$params` and `$settings`. Values are set raw; one `validate` after all layers names any
/// bad field.
macro_rules! apply_keys {
    ($src:expr, $params:expr, $settings:expr) => {
        apply_keys!(@ $src, $params, $settings; i1, zeta, zeta1, tm, tp, sigma, mu_k, alpha, gamma, force)
    };
    (@ $src:expr, $params:expr, $settings:expr; $($f:ident),*) => {{
        let src = $src;
        if let Some(s) = &src.system {
            $params.system = System::parse(s)?;
        }
        if let Some(s) = &src.friction {
            $params.friction = FrictionKind::parse(s)?;
        }
        $(
            if let Some(v) = src.$f {
                $params.$f = v;
            }
        )*
        if let Some(v) = src.harmonics {
            $settings.harmonics = v;
        }
        if let Some(v) = src.samples {
            $settings.samples = v;
        }
        if let Some(v) = src.tol {
            $settings.tol = v;
        }
        if let Some(v) = src.max_iterations {
            $settings.max_iterations = v;
        }
    }};
}

fn apply_case(
    case: &CaseFile,
    params: &mut Params,
    settings: &mut HbmSettings,
) -> std::result::Result<(), InvalidInput> {
    apply_keys!(case, params, settings);
    Ok(())
}

impl Overrides {
    /// Reads the case file (if any), applies these overrides, and validates everything.
    pub fn resolve(&self, case_path: Option<&Path>) -> Result<Problem> {
        let case = match case_path {
            Some(p) => CaseFile::read(p)?,
            None => CaseFile::default(),
        };
        let mut params = Params::default();
        let mut settings = HbmSettings::default();
        apply_case(&case, &mut params, &mut settings)?;
        let mut range = match &case.omega {
            Some(o) => Some(o.to_range()?),
            None => None,
        };
        let mut scales = None;
        if let Some(ph) = &case.physical {
            let phys = Physical {
                inertia_1: ph.inertia_1,
                inertia_2: ph.inertia_2,
                stiffness: ph.stiffness,
                damping: ph.damping,
                damping_12: ph.damping_12,
                friction_torque: ph.friction_torque,
                mean_torque: ph.mean_torque,
                pulsating_torque: ph.pulsating_torque,
            };
            let (p, s) = phys.to_params(&params)?;
            params = p;
            let freq = PhysicalFrequency {
                omega_rad_s: ph.omega_rad_s.clone(),
                engine_rpm: ph.engine_rpm.clone(),
                cylinders: ph.cylinders,
            };
            if freq.omega_rad_s.is_some() || freq.engine_rpm.is_some() {
                if case.omega.is_some() {
                    return Err(InvalidInput::new(
                        "omega",
                        "given twice",
                        "either omega or physical.omega_rad_s / physical.engine_rpm",
                    )
                    .into());
                }
                range = Some(freq.to_range(&s)?);
            }
            scales = Some(s);
        }
        // Flags override the case.
        apply_keys!(self, params, settings);
        if let Some(o) = &self.omega {
            range = Some(OmegaRange::parse("omega", o)?);
        }
        let direction = Direction::parse(
            self.direction
                .as_deref()
                .or(case.direction.as_deref())
                .unwrap_or("auto"),
        )?;
        let backend = BackendKind::parse(
            self.backend
                .as_deref()
                .or(case.backend.as_deref())
                .unwrap_or("auto"),
        )?;
        let mut engine = None;
        let has_elements = !(case.inertia.is_empty()
            && case.spring.is_empty()
            && case.clutch.is_empty()
            && case.torque.is_empty());
        if params.system == System::Driveline {
            // The one built-in key a driveline takes from the flags: `--friction coulomb`,
            // which makes every clutch's law exact (a clutch's own `friction` key sets one).
            let exact_all = match self.friction.as_deref() {
                None => false,
                Some("coulomb") => true,
                Some(other) => {
                    return Err(InvalidInput::new(
                        "friction",
                        other,
                        "for system = \"driveline\" only `coulomb` (every clutch's law made exact); each clutch's own `friction` key sets its law",
                    )
                    .into())
                }
            };
            if let Some(key) = built_in_key!(&case).or(built_in_key!(self, exact_all)) {
                return Err(InvalidInput::new(
                    key,
                    "given",
                    "no value for system = \"driveline\": its [[inertia]], [[spring]], [[clutch]] and [[torque]] elements carry their own numbers",
                )
                .into());
            }
            let net = driveline_network(&case, case.sigma, self.sigma, exact_all)?;
            settings.interfaces = net.n_interfaces();
            net.check_orders(settings.harmonics)?;
            params.network = Some(NetworkRef(std::sync::Arc::new(net)));
            params.validate()?;
            settings.validate()?;
            match (&case.engine_rpm, case.cylinders) {
                (Some(rpm), Some(cylinders)) => {
                    if !(1..=32).contains(&cylinders) {
                        return Err(InvalidInput::new(
                            "cylinders",
                            cylinders,
                            "an integer from 1 to 32",
                        )
                        .into());
                    }
                    let axis = EngineAxis { cylinders };
                    let r = OmegaRange::parse("engine_rpm", rpm)?;
                    if case.omega.is_some() {
                        return Err(InvalidInput::new(
                            "omega",
                            "given twice",
                            "either omega or engine_rpm with cylinders",
                        )
                        .into());
                    }
                    let f = axis.omega_per_rpm();
                    if self.omega.is_none() {
                        range = Some(OmegaRange::new(r.start * f, r.stop * f, r.step * f)?);
                    }
                    engine = Some(axis);
                }
                (Some(_), None) => {
                    return Err(InvalidInput::new(
                        "cylinders",
                        "missing",
                        "the number of cylinders of the four-stroke engine (with engine_rpm)",
                    )
                    .into())
                }
                (None, Some(c)) => {
                    return Err(InvalidInput::new(
                        "engine_rpm",
                        "missing",
                        format!("engine_rpm = \"START:STOP:STEP\" with cylinders = {c}"),
                    )
                    .into())
                }
                (None, None) => {}
            }
        } else if has_elements {
            return Err(InvalidInput::new(
                "system",
                params.system.as_str(),
                "system = \"driveline\" for a case with [[inertia]], [[spring]], [[clutch]] or [[torque]] elements",
            )
            .into());
        } else if case.engine_rpm.is_some() || case.cylinders.is_some() {
            return Err(InvalidInput::new(
                "engine_rpm",
                "given",
                "engine_rpm and cylinders at the top level for a driveline; [physical] for the built-in systems",
            )
            .into());
        }
        params.validate()?;
        settings.validate()?;
        // Series: the case, then the series' own keys, then the flags that were given.
        let mut series = Vec::new();
        for (i, s) in case.series.iter().enumerate() {
            if !s.series.is_empty()
                || s.physical.is_some()
                || s.omega.is_some()
                || s.omega_list.is_some()
            {
                return Err(InvalidInput::new(
                    format!("series[{i}]"),
                    "nested series, physical or omega",
                    "only parameter keys and a label inside [[series]]",
                )
                .into());
            }
            let mut p = params.clone();
            let mut st = settings;
            apply_case(s, &mut p, &mut st)?;
            p.validate().map_err(|e| {
                InvalidInput::new(format!("series[{i}].{}", e.field), e.value, e.allowed)
            })?;
            st.validate().map_err(|e| {
                InvalidInput::new(format!("series[{i}].{}", e.field), e.value, e.allowed)
            })?;
            series.push((
                s.label.clone().unwrap_or_else(|| format!("series {i}")),
                p,
                st,
            ));
        }
        let omega_list = case.omega_list.clone().unwrap_or_default();
        for (i, &w) in omega_list.iter().enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(
                    InvalidInput::new(format!("omega_list[{i}]"), w, "Omega > 0, finite").into(),
                );
            }
        }
        Ok(Problem {
            omega_list,
            title: case.title.clone(),
            description: case.description.clone(),
            case: case_path.map(Path::to_path_buf),
            params,
            settings,
            range,
            direction,
            backend,
            scales,
            series,
            engine,
        })
    }
}

impl Problem {
    /// The problem of a case file as it stands.
    pub fn from_case(path: &Path) -> Result<Problem> {
        Overrides::default().resolve(Some(path))
    }

    /// The Ω grid, or an error naming the missing field.
    pub fn range(&self) -> std::result::Result<OmegaRange, InvalidInput> {
        self.range.ok_or_else(|| {
            InvalidInput::new(
                "omega",
                "missing",
                "--omega START:STOP:STEP or `omega` in the case file",
            )
        })
    }

    /// A one-line description of the parameters, for titles.
    pub fn caption(&self) -> String {
        caption(&self.params, &self.settings)
    }

    /// Where the problem came from, as the reports record it.
    pub fn provenance(&self) -> crate::results::Provenance {
        crate::results::Provenance {
            title: self.title.clone(),
            case: self.case.clone(),
            scales: self.scales,
        }
    }
}

pub use crate::results::report::caption;
