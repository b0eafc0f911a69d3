//! `stickslip sweep --continuation arclength|grid`: the continuation flags. The stability
//! columns and report are built by [`stickslip::results`].
//!
//! sweep.csv gains two columns after the contract's last one: `stable` (true/false; `nan`
//! with `--no-stability` or where the point did not converge) and `max_multiplier` (max |μ|
//! of the Floquet multipliers). An arclength sweep adds `s`, the scaled arclength, last; its
//! rows are the curve's points in order (not on a uniform Ω grid; `direction` is the local
//! direction of Ω along the curve, up or down). A driveline's arclength sweep writes its own
//! columns (`results::driveline`) with `stable`, `max_multiplier` (nan) and `s` last alike.

use clap::Args;
use stickslip::error::InvalidInput;
use stickslip::sweep::arclength::{ArclengthSettings, Predictor};

pub use stickslip::results::report::Continuation;

/// The continuation flags of `sweep`.
#[derive(Debug, Clone, Default, Args)]
pub struct ContinuationArgs {
    /// grid (default: the fixed Ω grid of --omega, each point from the previous one, jumps at
    /// folds reported) | arclength (traces folds and unstable branches; implied by --ds etc.)
    #[arg(long)]
    pub continuation: Option<String>,
    /// Arclength: the first step, in the scaled arclength (Ω range and amplitude both ~1)
    #[arg(long, allow_hyphen_values = true)]
    pub ds: Option<f64>,
    /// Arclength: the smallest step before the curve is given up
    #[arg(long = "ds-min", allow_hyphen_values = true)]
    pub ds_min: Option<f64>,
    /// Arclength: the largest step (sets the density of the output curve)
    #[arg(long = "ds-max", allow_hyphen_values = true)]
    pub ds_max: Option<f64>,
    /// Arclength: tangent | secant
    #[arg(long)]
    pub predictor: Option<String>,
    /// Arclength: the most steps per curve
    #[arg(long = "max-steps")]
    pub max_steps: Option<usize>,
    /// Skip the Floquet multipliers (stable and max_multiplier are then nan)
    #[arg(long = "no-stability")]
    pub no_stability: bool,
}

impl ContinuationArgs {
    /// The continuation and its settings, validated.
    pub fn resolve(&self) -> std::result::Result<(Continuation, ArclengthSettings), InvalidInput> {
        let arclength_flags = self.ds.is_some()
            || self.ds_min.is_some()
            || self.ds_max.is_some()
            || self.predictor.is_some()
            || self.max_steps.is_some();
        // The grid is the default: its rows land on the user's Ω grid (one per direction and Ω,
        // the sweep.csv contract), it reports where continuation had to jump at a fold, and
        // arclength is one flag away for tracing those folds.
        let kind =
            Continuation::parse(self.continuation.as_deref().unwrap_or(if arclength_flags {
                "arclength"
            } else {
                "grid"
            }))?;
        let mut s = ArclengthSettings::default();
        if let Some(v) = self.ds_max {
            s.ds_max = v;
            s.ds = s.ds.min(v);
        }
        if let Some(v) = self.ds_min {
            s.ds_min = v;
        }
        if let Some(v) = self.ds {
            s.ds = v;
        }
        if let Some(p) = &self.predictor {
            s.predictor = Predictor::parse(p)?;
        }
        if let Some(v) = self.max_steps {
            s.max_steps = v;
        }
        s.stability = !self.no_stability;
        if kind == Continuation::Grid
            && (self.ds.is_some()
                || self.ds_min.is_some()
                || self.ds_max.is_some()
                || self.predictor.is_some()
                || self.max_steps.is_some())
        {
            return Err(InvalidInput::new(
                "continuation",
                "grid",
                "arclength where --ds, --ds-min, --ds-max, --predictor or --max-steps is given",
            ));
        }
        s.validate()?;
        Ok((kind, s))
    }
}
