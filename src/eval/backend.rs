//! Backend selection (`--backend auto|gpu|cpu`) and the CPU fallback when a device fails.
//! The f64 polish of single-precision solutions is the solver's ([`crate::solver`]).

use super::cpu::CpuEvaluator;
use super::{BackendInfo, Batch, Evaluation, Evaluator};
use crate::error::{Error, InvalidInput, Result};
use crate::observe::{Observer, Silent};
use serde::Serialize;

/// Which evaluator runs the batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// A hardware GPU adapter when there is one, else the CPU backend.
    #[default]
    Auto,
    /// The CPU twin in f64 (rayon).
    Cpu,
    /// Any wgpu adapter, software ones (lavapipe) included; an error when there is none.
    Gpu,
}

impl BackendKind {
    /// The name used by `--backend` and the case files: `auto`, `cpu` or `gpu`.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Auto => "auto",
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
        }
    }

    /// The kind named `s` (see [`BackendKind::as_str`]); errs with the allowed names otherwise.
    pub fn parse(s: &str) -> std::result::Result<Self, InvalidInput> {
        match s {
            "auto" => Ok(BackendKind::Auto),
            "cpu" => Ok(BackendKind::Cpu),
            "gpu" => Ok(BackendKind::Gpu),
            _ => Err(InvalidInput::new("backend", s, "one of auto, cpu, gpu")),
        }
    }
}

/// The evaluator for `kind`, for batches of `harmonics` and `samples`.
///
/// `auto` takes a hardware adapter (not `DeviceType::Cpu`) and otherwise the CPU backend;
/// `gpu` takes any adapter, lavapipe included, and fails with a clear message when there is
/// none (or when the crate was built without the `gpu` feature). A device evaluator comes
/// wrapped in [`Fallback`], so that a device lost mid-run costs no result.
pub fn select(kind: BackendKind, samples: usize, harmonics: usize) -> Result<Box<dyn Evaluator>> {
    select_observed(kind, samples, harmonics, &Silent)
}

/// [`select`], telling `observer` when `auto` finds a GPU it cannot use.
pub fn select_observed(
    kind: BackendKind,
    samples: usize,
    harmonics: usize,
    observer: &dyn Observer,
) -> Result<Box<dyn Evaluator>> {
    let cpu = || CpuEvaluator::new(samples, harmonics);
    match kind {
        BackendKind::Cpu => Ok(Box::new(cpu())),
        BackendKind::Auto => {
            #[cfg(feature = "gpu")]
            if samples <= super::gpu::MAX_SAMPLES {
                match super::gpu::GpuEvaluator::best(false) {
                    Ok(Some(g)) => return Ok(Box::new(Fallback::new(Box::new(g), cpu()))),
                    Ok(None) => {}
                    Err(e) => observer.warning(&format!("no usable GPU ({e}); running on the CPU")),
                }
            }
            Ok(Box::new(cpu()))
        }
        BackendKind::Gpu => {
            #[cfg(feature = "gpu")]
            {
                if samples > super::gpu::MAX_SAMPLES {
                    return Err(InvalidInput::new(
                        "samples",
                        samples,
                        format!(
                            "a power of two <= {} with --backend gpu (or --backend cpu)",
                            super::gpu::MAX_SAMPLES
                        ),
                    )
                    .into());
                }
                match super::gpu::GpuEvaluator::best(true)? {
                    Some(g) => Ok(Box::new(Fallback::new(Box::new(g), cpu()))),
                    // Refused before any work (exit code 2): the request cannot be met here.
                    None => Err(InvalidInput::new(
                        "backend",
                        "gpu",
                        "a machine with a GPU adapter: wgpu saw no Vulkan, GL or other adapter \
                         (install a driver, or Mesa's lavapipe: apt-get install libvulkan1 \
                         mesa-vulkan-drivers), or --backend cpu",
                    )
                    .into()),
                }
            }
            #[cfg(not(feature = "gpu"))]
            Err(Error::Backend(
                "--backend gpu: this build has no GPU support (rebuild with the `gpu` feature), \
                 use --backend cpu"
                    .into(),
            ))
        }
    }
}

/// Runs a primary (device) evaluator and, from its first error on, the CPU twin instead.
/// The failed batch is rerun on the CPU, so no point is lost; [`Fallback::failure`] and the
/// evaluator's [`Evaluator::info`] say so afterwards.
pub struct Fallback {
    primary: Option<Box<dyn Evaluator>>,
    primary_info: BackendInfo,
    cpu: CpuEvaluator,
    failure: Option<String>,
}

impl Fallback {
    /// Runs `primary` until it fails, then `cpu` for that batch and every later one.
    pub fn new(primary: Box<dyn Evaluator>, cpu: CpuEvaluator) -> Fallback {
        Fallback {
            primary_info: primary.info(),
            primary: Some(primary),
            cpu,
            failure: None,
        }
    }

    /// Why the primary was abandoned, if it was.
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// The primary evaluator's description, even after a fallback.
    pub fn primary_info(&self) -> &BackendInfo {
        &self.primary_info
    }
}

impl Evaluator for Fallback {
    /// The primary's description while it runs; after a failure the CPU's, with the adapter
    /// and the reason in `driver`, so that the JSON outputs say what really ran.
    fn info(&self) -> BackendInfo {
        match &self.failure {
            None => self.primary_info.clone(),
            Some(why) => {
                let mut info = self.cpu.info();
                info.kind = "cpu (fallback from gpu)".into();
                info.driver = format!("{} failed: {why}", self.primary_info.name);
                info
            }
        }
    }

    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
        if let Some(p) = self.primary.as_mut() {
            match p.evaluate(batch, out) {
                Ok(()) => return Ok(()),
                // Bad input is the caller's, not the device's: no fallback hides it.
                Err(e @ Error::Invalid(_)) | Err(e @ Error::WrongLength { .. }) => return Err(e),
                Err(e) => {
                    self.failure = Some(e.to_string());
                    self.primary = None;
                }
            }
        }
        self.cpu.evaluate(batch, out)
    }

    fn needs_polish(&self) -> bool {
        self.primary.as_ref().is_some_and(|p| p.needs_polish())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::Point;
    use crate::model::Operators;
    use crate::newton::Newton;
    use crate::params::{HbmSettings, Params};

    /// Fails from its `fail_at`-th call on, like a device that is lost mid-run.
    struct Flaky {
        inner: CpuEvaluator,
        calls: usize,
        fail_at: usize,
    }

    impl Evaluator for Flaky {
        fn info(&self) -> BackendInfo {
            BackendInfo {
                kind: "gpu".into(),
                name: "flaky test device".into(),
                api: "-".into(),
                driver: "-".into(),
                precision: "f64".into(),
            }
        }
        fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
            self.calls += 1;
            if self.calls >= self.fail_at {
                // Leave garbage behind, as a half-finished device batch might.
                out.resize(batch.len(), batch.settings);
                out.residues.iter_mut().for_each(|r| *r = f64::NAN);
                return Err(Error::Backend("device lost (test)".into()));
            }
            self.inner.evaluate(batch, out)
        }
        fn needs_polish(&self) -> bool {
            true
        }
    }

    #[test]
    fn a_lost_device_falls_back_without_losing_points() {
        let settings = HbmSettings::default();
        let points: Vec<Point> = (0..24)
            .map(|i| Point {
                omega: 0.3 + 0.02 * i as f64,
                params: Params::default(),
            })
            .collect();
        let guesses = vec![0.0; points.len() * settings.n_coeffs()];
        let reference = Newton::new(settings)
            .solve(&mut CpuEvaluator::new(256, 12), &points, &guesses)
            .unwrap();
        let flaky = Flaky {
            inner: CpuEvaluator::new(256, 12),
            calls: 0,
            fail_at: 3,
        };
        let mut ev = Fallback::new(Box::new(flaky), CpuEvaluator::new(256, 12));
        let sols = Newton::new(settings)
            .solve(&mut ev, &points, &guesses)
            .unwrap();
        assert!(ev.failure().is_some_and(|f| f.contains("device lost")));
        assert!(ev.info().kind.contains("fallback"));
        assert!(!ev.needs_polish());
        // Same iterates as the CPU alone: the failed batch was rerun, not skipped.
        assert_eq!(sols, reference);
    }

    #[test]
    fn bad_input_is_not_hidden_by_the_fallback() {
        let settings = HbmSettings::default();
        let p = Point {
            omega: 0.5,
            params: Params::default(),
        };
        let ops = [Operators::new(&p.params, p.omega, &settings)];
        let coeffs = vec![0.0; 3]; // wrong length
        let batch = Batch {
            settings: &settings,
            points: &[p],
            ops: &ops,
            coeffs: &coeffs,
        };
        let flaky = Flaky {
            inner: CpuEvaluator::new(256, 12),
            calls: 0,
            fail_at: 100,
        };
        let mut ev = Fallback::new(Box::new(flaky), CpuEvaluator::new(256, 12));
        let err = ev.evaluate(&batch, &mut Evaluation::default()).unwrap_err();
        assert!(matches!(err, Error::WrongLength { .. }), "{err}");
        assert!(ev.failure().is_none());
    }

    #[test]
    fn backend_kind_parses_and_names_the_field() {
        assert_eq!(BackendKind::parse("auto").unwrap(), BackendKind::Auto);
        assert_eq!(BackendKind::parse("gpu").unwrap(), BackendKind::Gpu);
        assert_eq!(BackendKind::parse("cpu").unwrap(), BackendKind::Cpu);
        let e = BackendKind::parse("cuda").unwrap_err();
        assert_eq!(e.field, "backend");
        assert!(e.to_string().contains("auto, cpu, gpu"));
        assert_eq!(
            select(BackendKind::Cpu, 256, 12).unwrap().info().kind,
            "cpu"
        );
    }
}
