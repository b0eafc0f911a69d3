//! `time` and `validate` for a driveline: the harmonic balance of the whole network against a
//! direct DOPRI5 integration of it ([`super::network::network_steady_state`]), element by
//! element: every spring's twist rms and every clutch's slip_max, the two quantities the
//! README's acceptance limits name (1 % and 3 %). The event-driven exact-Coulomb integration
//! ([`super::network_coulomb`]) rides along as an extra, informational reference: the tanh
//! MHBM differs from it by the σ regularisation, so it is reported and never judged.

use super::network::{network_steady_state, NetworkIntegration, NetworkStart, NetworkSteadyState};
use super::network_coulomb::network_coulomb_steady_state;
use crate::error::Result;
use crate::model::network::TwistKind;
use crate::params::{HbmSettings, Params};
use crate::results::driveline::{ElementSummary, NetworkPeriod};
use crate::results::write::num;
use serde::Serialize;

/// The acceptance limits of a network validation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NetworkLimits {
    /// Largest relative difference of a spring's twist rms (its rms without the mean where
    /// the mean twist is not determined).
    pub twist_rms: f64,
    /// Largest difference of a clutch's slip_max, relative to the larger of |slip_max|, the
    /// slip's peak-to-peak (a slip that swings about zero has slip_max near 0, so a bare
    /// relative difference would measure nothing) and 1e-3 of its ends' speed swing (a clutch
    /// in pure stick has no slip at all: its slip is compared with the motion it holds,
    /// [`slip_size`]).
    pub slip_max: f64,
}

impl Default for NetworkLimits {
    /// 1 % and 3 %, as the driveline issue asks at nh = 24.
    fn default() -> Self {
        NetworkLimits {
            twist_rms: 0.01,
            slip_max: 0.03,
        }
    }
}

/// One Ω: the MHBM and the integration, element by element.
#[derive(Debug, Clone, Serialize)]
pub struct NetworkPointComparison {
    /// Ω.
    pub omega: f64,
    /// Whether the harmonic balance converged there.
    pub mhbm_converged: bool,
    /// Whether the integration settled to a period-P orbit.
    pub periodic: bool,
    /// Periods integrated.
    pub periods: usize,
    /// The MHBM's numbers.
    pub mhbm: ElementSummary,
    /// The integration's numbers.
    pub integration: ElementSummary,
    /// Per spring: the relative difference of its twist rms (`nan` where it drifts).
    pub twist_rms: Vec<f64>,
    /// Per clutch: the normalised difference of slip_max.
    pub slip_max: Vec<f64>,
    /// Within the limits (and both converged); the exact-Coulomb reference takes no part.
    pub agrees: bool,
    /// The exact-Coulomb integration at the same Ω (informational), where it was run.
    pub coulomb: Option<CoulombReference>,
}

/// The exact-Coulomb integration of a network at one Ω, as an extra reference.
#[derive(Debug, Clone, Serialize)]
pub struct CoulombReference {
    /// Whether it settled to a period-P orbit (`false` also where it failed).
    pub periodic: bool,
    /// Periods integrated.
    pub periods: usize,
    /// Stick/slip events in the last period.
    pub events_per_period: usize,
    /// Its numbers, element by element (`None` where the integration failed).
    pub summary: Option<ElementSummary>,
    /// Why it failed, where it did.
    pub error: Option<String>,
}

/// The exact-Coulomb steady state at Ω from `start` (the same start as the smooth
/// integration), its period and its reference numbers; a failure (Zeno events) is reported in
/// the reference, not returned, since the reference is informational.
pub fn coulomb_reference(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    start: NetworkStart,
    cfg: &NetworkIntegration,
) -> Result<(CoulombReference, Option<NetworkPeriod>)> {
    let net = params.driveline()?;
    match network_coulomb_steady_state(params, omega, settings, start, cfg) {
        Ok(r) => Ok((
            CoulombReference {
                periodic: r.steady.periodic,
                periods: r.steady.periods,
                events_per_period: r.events_per_period,
                summary: Some(ElementSummary::from_period(
                    net,
                    &r.steady.period,
                    settings.harmonics,
                )),
                error: None,
            },
            Some(r.steady.period),
        )),
        Err(e @ crate::error::Error::TimeIntegration { .. }) => Ok((
            CoulombReference {
                periodic: false,
                periods: 0,
                events_per_period: 0,
                summary: None,
                error: Some(e.to_string()),
            },
            None,
        )),
        Err(e) => Err(e),
    }
}

/// The size that clutch j's slip_max difference is measured against: the larger of |slip_max|
/// and the slip's peak-to-peak of `summary`, and 1e-3 of the speed swing of its two ends
/// (√2·accel_rms_ac/Ω, the amplitude of a harmonic speed with that acceleration), so that a
/// clutch in pure stick, whose slip is exactly zero in the exact law and round-off in an
/// integration, is judged against the motion it holds and not against zero.
pub fn slip_size(
    net: &crate::params::network::Network,
    summary: &ElementSummary,
    j: usize,
    omega: f64,
) -> f64 {
    let c = &summary.clutches[j];
    let swing = net.clutches[j]
        .ends
        .iter()
        .filter_map(|e| e.index())
        .map(|i| std::f64::consts::SQRT_2 * summary.accel_rms_ac[i] / omega)
        .fold(0.0f64, f64::max);
    c.slip_max
        .abs()
        .max(c.slip_max - c.slip_min)
        .max(1e-3 * swing)
        .max(1e-300)
}

/// A network validation: every Ω, and the limits.
#[derive(Debug, Clone, Serialize)]
pub struct NetworkValidation {
    /// Whether the clutches' laws are exact Coulomb: then the judged integration is the
    /// event-driven one and there is no extra reference.
    pub exact: bool,
    /// The limits applied.
    pub limits: NetworkLimits,
    /// The springs' and clutches' names, in file order.
    pub springs: Vec<String>,
    /// The clutches' names.
    pub clutches: Vec<String>,
    /// Every Ω compared.
    pub points: Vec<NetworkPointComparison>,
}

/// The MHBM period at Ω from a robust start, and whether it converged.
pub fn mhbm_period(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
) -> Result<(Vec<f64>, NetworkPeriod, bool)> {
    let net = params.driveline()?;
    let mut solver = crate::solver::Solver::cpu_sequential(*settings);
    let (s, _) = crate::sweep::robust_start(&mut solver, params, omega)?;
    let period = NetworkPeriod::from_hbm(net, params, omega, settings, &s.coeffs);
    Ok((s.coeffs.clone(), period, s.converged()))
}

/// The MHBM at Ω and the integration of the network from the MHBM state.
pub fn compare_at(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    cfg: &NetworkIntegration,
    limits: &NetworkLimits,
) -> Result<(NetworkPointComparison, NetworkPeriod, NetworkSteadyState)> {
    let net = params.driveline()?;
    let (coeffs, hbm, converged) = mhbm_period(params, omega, settings)?;
    let start = if converged {
        NetworkStart::Hbm(coeffs)
    } else {
        NetworkStart::Rest
    };
    let run = network_steady_state(params, omega, settings, start, cfg)?;
    let nh = settings.harmonics;
    let a = ElementSummary::from_period(net, &hbm, nh);
    let b = ElementSummary::from_period(net, &run.period, nh);
    let twist_rms: Vec<f64> = a
        .springs
        .iter()
        .zip(&b.springs)
        .zip(&hbm.kinds)
        .map(|((x, y), kind)| match kind {
            TwistKind::Determined => (y.twist_rms - x.twist_rms).abs() / x.twist_rms.abs(),
            TwistKind::Offset => (y.twist_rms_ac - x.twist_rms_ac).abs() / x.twist_rms_ac.abs(),
            TwistKind::Drifting => f64::NAN,
        })
        .collect();
    let slip_max: Vec<f64> = a
        .clutches
        .iter()
        .zip(&b.clutches)
        .enumerate()
        .map(|(j, (x, y))| (y.slip_max - x.slip_max).abs() / slip_size(net, &a, j, omega))
        .collect();
    let agrees = converged
        && run.periodic
        && twist_rms
            .iter()
            .all(|d| d.is_nan() || *d <= limits.twist_rms)
        && slip_max.iter().all(|d| *d <= limits.slip_max);
    Ok((
        NetworkPointComparison {
            omega,
            mhbm_converged: converged,
            periodic: run.periodic,
            periods: run.periods,
            mhbm: a,
            integration: b,
            twist_rms,
            slip_max,
            agrees,
            coulomb: None,
        },
        hbm,
        run,
    ))
}

/// Validates the network of `params` at every Ω of `omegas`.
pub fn validate_network(
    params: &Params,
    omegas: &[f64],
    settings: &HbmSettings,
    cfg: &NetworkIntegration,
    limits: &NetworkLimits,
) -> Result<NetworkValidation> {
    let net = params.driveline()?;
    let exact = params.has_exact_friction();
    use rayon::prelude::*;
    let points = omegas
        .par_iter()
        .map(|&w| {
            let (mut c, _, run) = compare_at(params, w, settings, cfg, limits)?;
            // From the smooth integration's start, so both follow the same orbit. With exact
            // clutches the judged integration is already the event-driven one.
            if !exact {
                let start = NetworkStart::State(run.initial_state.clone());
                c.coulomb = Some(coulomb_reference(params, w, settings, start, cfg)?.0);
            }
            Ok(c)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(NetworkValidation {
        exact,
        limits: *limits,
        springs: net.springs.iter().map(|s| s.name.clone()).collect(),
        clutches: net.clutches.iter().map(|c| c.name.clone()).collect(),
        points,
    })
}

impl NetworkValidation {
    /// Points where the two disagree (or either did not converge).
    pub fn disagreeing(&self) -> usize {
        self.points.iter().filter(|p| !p.agrees).count()
    }

    /// validate.md: one row per Ω, the worst differences and the verdict.
    pub fn markdown(&self, caption: &str) -> String {
        let reference = if self.exact {
            "the event-driven exact-Coulomb integration"
        } else {
            "a DOPRI5 integration"
        };
        let mut s = format!(
            "# Validation: MHBM against {reference} of the whole network\n\n{caption}\n\n\
             Limits: every spring's twist rms within {:.1} %, every clutch's slip_max within {:.1} % \
             (of the larger of |slip_max|, the slip's peak-to-peak and 1e-3 of its ends' speed swing).\n\n",
            100.0 * self.limits.twist_rms,
            100.0 * self.limits.slip_max
        );
        s.push_str("| Ω | periods |");
        for n in &self.springs {
            s.push_str(&format!(" {n}.twist_rms % |"));
        }
        for n in &self.clutches {
            s.push_str(&format!(" {n}.slip_max % | {n} stick fraction |"));
        }
        s.push_str(" agrees |\n|---|---|");
        for _ in 0..self.springs.len() + 2 * self.clutches.len() + 1 {
            s.push_str("---|");
        }
        s.push('\n');
        for p in &self.points {
            s.push_str(&format!("| {} | {} |", num(p.omega), p.periods));
            for d in &p.twist_rms {
                if d.is_nan() {
                    s.push_str(" drifts |");
                } else {
                    s.push_str(&format!(" {:.3} |", 100.0 * d));
                }
            }
            for (d, c) in p.slip_max.iter().zip(&p.mhbm.clutches) {
                s.push_str(&format!(" {:.3} | {:.3} |", 100.0 * d, c.stick_fraction));
            }
            s.push_str(if p.agrees { " ✓ |\n" } else { " ✗ |\n" });
        }
        s.push_str(&format!(
            "\n{} of {} points agree.\n",
            self.points.len() - self.disagreeing(),
            self.points.len()
        ));
        if self.exact {
            return s;
        }
        s.push_str(
            "\n## Extra reference: exact Coulomb friction (event-driven, informational)\n\n\
             The same network with every clutch's exact set-valued law (stick while |T| ≤ capacity), \
             integrated event by event. The MHBM balances the tanh(σv) law, so it differs from \
             this by the σ regularisation (a creep of order 1/σ in stick); these numbers \
             (and their difference from the MHBM's, in %) are not judged.\n\n\
             | Ω | periods | events/period |",
        );
        for n in &self.springs {
            s.push_str(&format!(" {n}.twist_rms |"));
        }
        for n in &self.clutches {
            s.push_str(&format!(" {n}.slip_max |"));
        }
        s.push_str("\n|---|---|---|");
        for _ in 0..self.springs.len() + self.clutches.len() {
            s.push_str("---|");
        }
        s.push('\n');
        for p in &self.points {
            let Some(c) = &p.coulomb else { continue };
            s.push_str(&format!("| {} |", num(p.omega)));
            match &c.summary {
                Some(sum) => {
                    s.push_str(&format!(
                        " {}{} | {} |",
                        c.periods,
                        if c.periodic { "" } else { " (not periodic)" },
                        c.events_per_period
                    ));
                    for ((x, m), kind) in sum.springs.iter().zip(&p.mhbm.springs).zip(&p.twist_rms)
                    {
                        if kind.is_nan() {
                            s.push_str(" drifts |");
                        } else {
                            let d = 100.0 * (x.twist_rms - m.twist_rms) / m.twist_rms.abs();
                            s.push_str(&format!(" {:.6} ({d:+.2} %) |", x.twist_rms));
                        }
                    }
                    for (x, m) in sum.clutches.iter().zip(&p.mhbm.clutches) {
                        let size = m.slip_max.abs().max(m.slip_max - m.slip_min).max(1e-300);
                        let d = 100.0 * (x.slip_max - m.slip_max) / size;
                        s.push_str(&format!(" {:.6} ({d:+.2} %) |", x.slip_max));
                    }
                }
                None => {
                    s.push_str(&format!(
                        " failed: {} |",
                        c.error.as_deref().unwrap_or("unknown")
                    ));
                }
            }
            s.push('\n');
        }
        s
    }
}

/// time.csv of a driveline: `tau,method`, then per clutch `NAME.slip,NAME.torque`, per
/// spring `NAME.twist`; one period of each method (`mhbm`, `dopri5`, `coulomb`), N samples.
pub fn time_csv(params: &Params, omega: f64, periods: &[(&str, &NetworkPeriod)]) -> String {
    let net = params
        .network
        .as_deref()
        .expect("a driveline carries its network");
    let mut header = vec!["tau".to_string(), "method".to_string()];
    for c in &net.clutches {
        header.push(format!("{}.slip", c.name));
        header.push(format!("{}.torque", c.name));
    }
    for s in &net.springs {
        header.push(format!("{}.twist", s.name));
    }
    let mut out = header.join(",");
    out.push('\n');
    let period = std::f64::consts::TAU / omega;
    for (method, p) in periods {
        let n = p.slips.first().or(p.twists.first()).map_or(0, |x| x.len());
        for k in 0..n {
            let mut row = vec![num(period * k as f64 / n as f64), method.to_string()];
            for j in 0..net.clutches.len() {
                row.push(num(p.slips[j][k]));
                row.push(num(p.torques[j][k]));
            }
            for s in 0..net.springs.len() {
                // A drifting twist grows without bound: no periodic series to give.
                let drifting = p.kinds.get(s) == Some(&TwistKind::Drifting);
                row.push(if drifting {
                    "nan".into()
                } else {
                    num(p.twists[s][k])
                });
            }
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    out
}
