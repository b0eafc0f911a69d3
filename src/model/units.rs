//! Physical (SI) drivelines to the dimensionless parameters of eq. (2) and (42), and back.

use crate::error::InvalidInput;
use crate::params::{OmegaRange, Params, System};
use serde::{Deserialize, Serialize};

/// A driveline (or friction damper) in SI units. For the torsional systems the inertias are
/// Ī1 (flywheel, front cover, impeller) and Ī2 (friction shoe), eq. (1); for Den Hartog's damper
/// only `inertia_2` (Ī_e of eq. 41) is used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physical {
    /// Ī1, kg·m².
    #[serde(default)]
    pub inertia_1: Option<f64>,
    /// Ī2 (or Ī_e), kg·m².
    pub inertia_2: f64,
    /// K̄23 (or K̄), N·m/rad.
    pub stiffness: f64,
    /// C̄23 (or C̄), N·m·s/rad.
    #[serde(default)]
    pub damping: f64,
    /// C̄12 of the linear variant, N·m·s/rad.
    #[serde(default)]
    pub damping_12: Option<f64>,
    /// T̄_sf, the saturation friction torque, N·m.
    pub friction_torque: f64,
    /// T̄_m, N·m.
    #[serde(default)]
    pub mean_torque: f64,
    /// T̄_p, N·m.
    pub pulsating_torque: f64,
}

/// The scales that take dimensionless results back to SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// ω̄_n = sqrt(K̄/Ī2), rad/s (eq. 2a): Ω = ω̄/ω̄_n, τ = ω̄_n·t̄.
    pub natural_frequency_rad_s: f64,
    /// θ̄ = θ·T̄_sf/K̄, rad per unit of δ (eq. 2g-h).
    pub angle_rad: f64,
    /// θ̄' = δ'·ω̄_n·T̄_sf/K̄, rad/s per unit of δ'.
    pub velocity_rad_s: f64,
    /// T̄ = T·T̄_sf, N·m per unit of torque.
    pub torque_nm: f64,
}

fn positive(field: &str, v: f64) -> Result<f64, InvalidInput> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(InvalidInput::new(field, v, "a finite number > 0"))
    }
}

impl Physical {
    /// Converts to dimensionless parameters, eq. (2) (torsional) or eq. (42) (Den Hartog).
    /// Only the fields this conversion sets are changed in `base`.
    pub fn to_params(&self, base: &Params) -> Result<(Params, Scales), InvalidInput> {
        let i2 = positive("physical.inertia_2", self.inertia_2)?;
        let k = positive("physical.stiffness", self.stiffness)?;
        let tsf = positive("physical.friction_torque", self.friction_torque)?;
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(InvalidInput::new(
                "physical.damping",
                self.damping,
                "a finite number >= 0",
            ));
        }
        if !self.mean_torque.is_finite() {
            return Err(InvalidInput::new(
                "physical.mean_torque",
                self.mean_torque,
                "a finite number",
            ));
        }
        if !(self.pulsating_torque.is_finite() && self.pulsating_torque >= 0.0) {
            return Err(InvalidInput::new(
                "physical.pulsating_torque",
                self.pulsating_torque,
                "a finite number >= 0",
            ));
        }
        let mut p = base.clone();
        let wn = (k / i2).sqrt();
        p.zeta = self.damping / (2.0 * (k * i2).sqrt());
        p.tm = self.mean_torque / tsf;
        p.tp = self.pulsating_torque / tsf;
        if p.system != System::DenHartog {
            let i1 = self.inertia_1.ok_or_else(|| {
                InvalidInput::new(
                    "physical.inertia_1",
                    "missing",
                    "the flywheel-side inertia in kg*m^2 (needed by the torsional systems)",
                )
            })?;
            p.i1 = positive("physical.inertia_1", i1)? / i2;
        }
        if let Some(c12) = self.damping_12 {
            p.zeta1 = positive("physical.damping_12", c12)? / (2.0 * (k * i2).sqrt());
        }
        Ok((
            p,
            Scales {
                natural_frequency_rad_s: wn,
                angle_rad: tsf / k,
                velocity_rad_s: wn * tsf / k,
                torque_nm: tsf,
            },
        ))
    }
}

/// ω̄ = (N_e/2)·Ω̄_e, the firing frequency of an N_e-cylinder four-stroke engine at `rpm`, rad/s.
pub fn firing_frequency_rad_s(rpm: f64, cylinders: u32) -> f64 {
    (cylinders as f64 / 2.0) * rpm * std::f64::consts::TAU / 60.0
}

/// A frequency axis given physically: either ω̄ in rad/s or the engine speed in rpm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalFrequency {
    /// ω̄ START:STOP:STEP in rad/s.
    #[serde(default)]
    pub omega_rad_s: Option<String>,
    /// Engine speed START:STOP:STEP in rpm, with `cylinders`.
    #[serde(default)]
    pub engine_rpm: Option<String>,
    /// N_e, the number of engine cylinders (1 to 32), needed with `engine_rpm`.
    #[serde(default)]
    pub cylinders: Option<u32>,
}

impl PhysicalFrequency {
    /// The dimensionless Ω range, Ω = ω̄/ω̄_n (eq. 2i).
    pub fn to_range(&self, scales: &Scales) -> Result<OmegaRange, InvalidInput> {
        let wn = scales.natural_frequency_rad_s;
        match (&self.omega_rad_s, &self.engine_rpm) {
            (Some(s), None) => {
                let r = OmegaRange::parse("physical.omega_rad_s", s)?;
                OmegaRange::new(r.start / wn, r.stop / wn, r.step / wn)
            }
            (None, Some(s)) => {
                let r = OmegaRange::parse("physical.engine_rpm", s)?;
                let n = self.cylinders.ok_or_else(|| {
                    InvalidInput::new(
                        "physical.cylinders",
                        "missing",
                        "the number of cylinders (with engine_rpm)",
                    )
                })?;
                if n == 0 || n > 32 {
                    return Err(InvalidInput::new(
                        "physical.cylinders",
                        n,
                        "an integer from 1 to 32",
                    ));
                }
                let f = |rpm: f64| firing_frequency_rad_s(rpm, n) / wn;
                OmegaRange::new(f(r.start), f(r.stop), f(r.step))
            }
            (Some(_), Some(_)) => Err(InvalidInput::new(
                "physical",
                "omega_rad_s and engine_rpm",
                "one of omega_rad_s or engine_rpm, not both",
            )),
            (None, None) => Err(InvalidInput::new(
                "physical",
                "no frequency",
                "omega_rad_s = \"START:STOP:STEP\" or engine_rpm = \"START:STOP:STEP\" with cylinders",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_of_the_paper_case() {
        // Ī2 = 0.05 kg·m², K̄ = 5000 N·m/rad, so ω̄_n = 316.2 rad/s; Ī1 = 0.5 gives I1 = 10.
        let phys = Physical {
            inertia_1: Some(0.5),
            inertia_2: 0.05,
            stiffness: 5000.0,
            damping: 0.02 * 2.0 * (5000.0f64 * 0.05).sqrt(),
            damping_12: None,
            friction_torque: 200.0,
            mean_torque: 100.0,
            pulsating_torque: 300.0,
        };
        let (p, s) = phys.to_params(&Params::default()).unwrap();
        assert!((p.i1 - 10.0).abs() < 1e-12);
        assert!((p.zeta - 0.02).abs() < 1e-12);
        assert!((p.tm - 0.5).abs() < 1e-12);
        assert!((p.tp - 1.5).abs() < 1e-12);
        assert!((s.natural_frequency_rad_s - 316.227_766_016_837_9).abs() < 1e-9);
        // A 4-cylinder engine at 3000 rpm fires at 2·50 Hz = 628.3 rad/s.
        assert!((firing_frequency_rad_s(3000.0, 4) - 200.0 * std::f64::consts::PI).abs() < 1e-9);
    }
}
