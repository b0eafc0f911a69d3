//! The WGSL backend: the residue kernel ([`shader_source`]: `shaders/shared/layout.wgsl`,
//! `shaders/shared/friction.wgsl` and `shaders/residue.wgsl`) run by wgpu 30 over a batch, one
//! invocation per point and [`WORKGROUP`] points to a workgroup.
//!
//! The device works in f32 (transcendentals too: f64 exp/tanh/sin are not portable, they return
//! garbage on lavapipe). Its solutions are therefore polished by f64 Newton steps on the host
//! (this evaluator's `needs_polish` is true), so that what is written is f64-accurate.
//!
//! # Design choices, and the measurements behind them
//!
//! Figures are medians on lavapipe (llvmpipe, LLVM 15, 256 bits: the host's own two cores) at
//! nh = 12, N = 256, from the `gpu_evaluator` bench (BENCHMARKS.md, the GPU evaluator on lavapipe,
//! session 2); at 16,384 points a batch splits into: pack 4.3 ms, upload 3.0 ms, kernel
//! 58.9 ms, readback 3.1 ms, unpack 6.4 ms.
//!
//! **One point per invocation.** One workgroup of 64 lanes per point (synthesis and
//! projection split over the lanes, three barriers) took 99 ms of kernel time for 1,024 points;
//! one point per lane took 27 ms with a table load for every nθ_k and 19 ms with the angle
//! recurrence now in `shaders/residue.wgsl`. The lanes walk k and n in lockstep, so there are
//! no barriers, no cross-lane reductions and no workgroup memory.
//!
//! **Operators packed per point, not rebuilt on the device.** The host already builds the
//! per-harmonic operators A, M, P, Q of every point once per Newton solve (`Operators::new`).
//! Packed in f32 they are 6(nh + 1) + 2nh + 1 = 103 values (412 bytes) per point at nh = 12
//! (6(nh + 1)·nf² + nf·(2nh + 1) with nf interfaces), less than the slopes read back (N = 256
//! values, 1 KiB): the whole upload is 5 % of the kernel time. Rebuilding them in WGSL would save part of those 5 % but duplicate
//! `model::Operators::new` for five systems in a second language, and the kernel would no
//! longer be the twin of `eval::cpu::residue::residue`, which takes the same packed operators.
//!
//! **The slopes ∂f/∂v at the N samples are returned, not their harmonics up to 2nh.**
//! Projecting them on the device (4nh + 1 = 49 values instead of 256) would cut readback and
//! unpacking (9.5 ms together at 16,384 points) by at most 80 %, about 7.6 ms, but adds 49
//! multiply-adds per sample to the 2·12 of the projection of c and the ~6·12 of the synthesis,
//! i.e. roughly half the kernel time again (~30 ms). Transfer is not the bottleneck; compute
//! is. The host's f64 FFT of the slopes is part of its assembly (`AssemblyScratch::jacobian`),
//! and keeps that projection in f64. On a discrete GPU over PCIe the balance may move:
//! `scripts/gpu-bench.sh` measures the same split there.
//!
//! **nf friction interfaces per point** (driveline networks) are a third compile-time size,
//! `INTERFACES`, next to nh and N: the ops row holds nf×nf blocks of A, M, P per harmonic, the
//! laws nf per point, the rows of unknowns and residues nf·(2nh + 1) values and the slopes nf·N,
//! and the kernel runs one sample loop per interface. At nf = 1 those loops have a constant trip
//! count of one, so the single-interface kernel is unchanged (same time on lavapipe). The
//! kernel keeps the coefficients c of every interface in a private array of nf·(2nh + 1) f32,
//! bounded by [`MAX_UNKNOWNS`].
//!
//! Every device error (validation, out of memory, a lost device, a failed map, and an error
//! wgpu raises outside the error scopes of a batch) surfaces as `Err(Error::Backend)` from
//! [`GpuEvaluator::evaluate`]; [`crate::eval::backend::Fallback`] then reruns the batch on the
//! CPU twin. Input the kernel cannot take (N not a power of two or above [`MAX_SAMPLES`], more
//! than [`MAX_UNKNOWNS`] unknowns per point, operators of another nh or nf) is `Error::Invalid`
//! or `Error::WrongLength` instead: no fallback hides it.

pub mod layout;

use super::{BackendInfo, Batch, Evaluation, Evaluator};
use crate::error::{Error, Result};
use layout::{Dims, LawParams};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// Workgroups per row of the 2-D dispatch (the WebGPU limit per dimension).
const ROW: usize = 65_535;
/// Invocations per workgroup (`WG` and `@workgroup_size` in residue.wgsl), one point each.
pub const WORKGROUP: usize = 64;
/// The kernel's entry point in residue.wgsl.
pub const ENTRY_POINT: &str = "residue";
/// The device features the backend requests: none (f32 only, no immediates), so that any
/// WebGPU adapter runs the kernel.
pub const REQUIRED_FEATURES: wgpu::Features = wgpu::Features::empty();
/// Largest N the backend takes. The kernel keeps no per-sample array (f is summed into c as it
/// is computed), so this is the host's sizing of the per-point buffers (the slopes, N f32
/// each), not a device limit.
pub const MAX_SAMPLES: usize = 2048;
/// The most unknowns nf·(2nh + 1) of a point the kernel takes. Its private arrays hold the
/// coefficients c of every interface (nf·(2nh + 1) f32, plus 2nh + 1 and 2nh for one
/// interface's v and basis) per invocation; 1025 = 2·512 + 1 is the largest single-interface row
/// the settings allow (nh ≤ 512), so nf = 1 is never refused and nf > 1 never needs more
/// private memory per invocation than the single-interface kernel at its largest nh (e.g.
/// nf = 2 up to nh = 255, nf = 64 up to nh = 7).
pub const MAX_UNKNOWNS: usize = 1025;
/// The most points one dispatch takes; a larger batch is split into dispatches of at most this
/// many (fewer where the adapter's buffer limits say so).
const MAX_POINTS_PER_PASS: usize = 1 << 18;

/// The WGSL source the backend compiles for one (nh, N, nf): the compile-time sizes
/// `HARMONICS`, `SAMPLES` and `INTERFACES`, then the shared files (layout, friction law), then
/// the kernel.
pub fn shader_source(harmonics: usize, samples: usize, interfaces: usize) -> String {
    format!(
        "const HARMONICS: u32 = {harmonics}u;\nconst SAMPLES: u32 = {samples}u;\n\
         const INTERFACES: u32 = {interfaces}u;\n{}\n{}\n{}",
        include_str!("../../../shaders/shared/layout.wgsl"),
        include_str!("../../../shaders/shared/friction.wgsl"),
        include_str!("../../../shaders/residue.wgsl"),
    )
}

/// The bindings of group 0 as residue.wgsl declares them: the `Dims` uniform, then the
/// read-only inputs (laws, operators, coefficients, twiddles), then the two outputs (residues,
/// slopes). The pipeline is built against exactly this layout.
pub fn bind_group_layout_entries() -> [wgpu::BindGroupLayoutEntry; 7] {
    let buffer = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let storage = |binding: u32, read_only: bool| {
        buffer(binding, wgpu::BufferBindingType::Storage { read_only })
    };
    [
        buffer(0, wgpu::BufferBindingType::Uniform),
        storage(1, true),
        storage(2, true),
        storage(3, true),
        storage(4, true),
        storage(5, false),
        storage(6, false),
    ]
}

/// Where the time of the batches since the last [`GpuEvaluator::take_timings`] went, in seconds.
/// The phases are separated by waits on the device only when profiling is on
/// ([`GpuEvaluator::set_profiling`]); otherwise `readback` is the whole wait for the device
/// after submission (kernel and copy back).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GpuTimings {
    /// f64 → f32 packing of operators, laws and coefficients on the host.
    pub pack: f64,
    /// Host → device copies.
    pub upload: f64,
    /// The kernel.
    pub compute: f64,
    /// Device → host copy and map.
    pub readback: f64,
    /// f32 → f64 unpacking on the host.
    pub unpack: f64,
    /// Batches (dispatches) counted.
    pub dispatches: usize,
}

struct Pipeline {
    harmonics: usize,
    samples: usize,
    interfaces: usize,
    pipeline: wgpu::ComputePipeline,
    twiddles: wgpu::Buffer,
}

struct Buffers {
    capacity: usize,
    harmonics: usize,
    samples: usize,
    interfaces: usize,
    dims: wgpu::Buffer,
    laws: wgpu::Buffer,
    ops: wgpu::Buffer,
    coeffs: wgpu::Buffer,
    residues: wgpu::Buffer,
    slopes: wgpu::Buffer,
    readback: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// Evaluates batches with the WGSL residue kernel on one wgpu adapter.
pub struct GpuEvaluator {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipeline: Option<Pipeline>,
    /// Two sets, so that one batch can be in flight while the host works on the other.
    buffers: [Option<Buffers>; 2],
    max_points_per_pass: usize,
    /// The adapter's largest storage binding (and buffer), in bytes.
    max_binding: usize,
    lost: Arc<AtomicBool>,
    lost_message: Arc<Mutex<String>>,
    /// The first error wgpu raised outside an error scope, if any.
    uncaptured: Arc<Mutex<Option<String>>>,
    profiling: bool,
    timings: GpuTimings,
    host_laws: Vec<LawParams>,
    host_ops: Vec<f32>,
    host_coeffs: Vec<f32>,
}

/// The adapters wgpu sees (Vulkan, GL, ... as enabled by `WGPU_BACKEND`), best first:
/// discrete, integrated, virtual, other, then software (`DeviceType::Cpu`, e.g. lavapipe).
pub fn adapters() -> Vec<wgpu::Adapter> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let mut list = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    list.sort_by_key(|a| rank(a.get_info().device_type));
    list
}

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// True for a hardware adapter (not a software rasteriser such as lavapipe or llvmpipe).
pub fn is_hardware(info: &wgpu::AdapterInfo) -> bool {
    info.device_type != wgpu::DeviceType::Cpu
}

fn backend_error(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Backend(format!("{what}: {e}"))
}

impl GpuEvaluator {
    /// The best adapter: a hardware one, or with `allow_software` also lavapipe/llvmpipe.
    /// `Ok(None)` when there is none.
    pub fn best(allow_software: bool) -> Result<Option<GpuEvaluator>> {
        let found = adapters()
            .into_iter()
            .find(|a| allow_software || is_hardware(&a.get_info()));
        match found {
            Some(a) => GpuEvaluator::new(a).map(Some),
            None => Ok(None),
        }
    }

    /// Opens a device on `adapter` with the adapter's own limits (large storage buffers).
    pub fn new(adapter: wgpu::Adapter) -> Result<GpuEvaluator> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("stickslip"),
            required_features: REQUIRED_FEATURES,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| backend_error(&format!("cannot open a device on {}", info.name), e))?;
        let lost = Arc::new(AtomicBool::new(false));
        let lost_message = Arc::new(Mutex::new(String::new()));
        {
            let (lost, msg) = (lost.clone(), lost_message.clone());
            device.set_device_lost_callback(move |reason, text| {
                lost.store(true, Ordering::SeqCst);
                if let Ok(mut m) = msg.lock() {
                    *m = format!("{reason:?}: {text}");
                }
            });
        }
        // Errors are caught by error scopes around each batch; anything outside them (say a
        // buffer that could not be allocated) is kept here instead of wgpu's default panic,
        // and fails the next batch, as a lost device does.
        let uncaptured = Arc::new(Mutex::new(None));
        {
            let first = uncaptured.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut m) = first.lock() {
                    m.get_or_insert_with(|| e.to_string());
                }
            }));
        }
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("residue"),
            entries: &bind_group_layout_entries(),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("residue"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let binding = limits.max_storage_buffer_binding_size as usize;
        let buffer = limits.max_buffer_size as usize;
        // At nf = 1 the readback (slopes + R) is the largest buffer per point, at most this;
        // a batch with more per point (nf > 1) is cut further by `points_per_pass`.
        let per_point_max = (MAX_SAMPLES + 2 * 512 + 1) * 4;
        let max_binding = binding.min(buffer);
        let max_points_per_pass = (max_binding / per_point_max).clamp(1, MAX_POINTS_PER_PASS);
        Ok(GpuEvaluator {
            info,
            device,
            queue,
            layout,
            pipeline_layout,
            pipeline: None,
            buffers: [None, None],
            max_points_per_pass,
            max_binding,
            lost,
            lost_message,
            uncaptured,
            profiling: false,
            timings: GpuTimings::default(),
            host_laws: Vec::new(),
            host_ops: Vec::new(),
            host_coeffs: Vec::new(),
        })
    }

    /// The wgpu adapter's description.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// With profiling on, each batch waits on the device between upload, kernel and readback,
    /// so that [`GpuTimings`] separates them (at the cost of two extra round trips per batch).
    pub fn set_profiling(&mut self, on: bool) {
        self.profiling = on;
    }

    /// The timings accumulated since the last call, and a reset.
    pub fn take_timings(&mut self) -> GpuTimings {
        std::mem::take(&mut self.timings)
    }

    /// Destroys the device now, as a driver reset or an unplugged GPU would: every later
    /// evaluation fails with `Error::Backend` (so [`crate::eval::backend::Fallback`] moves to
    /// the CPU). For releasing a GPU early, and to exercise that path end to end.
    pub fn destroy_device(&self) {
        self.device.destroy();
    }

    /// Caps the points of one dispatch (tests use it to exercise chunking).
    pub fn set_max_points_per_pass(&mut self, n: usize) {
        self.max_points_per_pass = n.clamp(1, MAX_POINTS_PER_PASS);
    }

    fn check_device(&self) -> Result<()> {
        if self.lost.load(Ordering::SeqCst) {
            let msg = self
                .lost_message
                .lock()
                .map(|m| m.clone())
                .unwrap_or_default();
            return Err(Error::Backend(format!(
                "device {} lost ({msg})",
                self.info.name
            )));
        }
        if let Some(e) = self.uncaptured.lock().ok().and_then(|m| m.clone()) {
            return Err(backend_error("uncaptured wgpu error", e));
        }
        Ok(())
    }

    /// The bytes per point of the largest buffer a batch of `settings` needs: the readback
    /// (residues and slopes) or the ops row.
    fn bytes_per_point(settings: &crate::params::HbmSettings) -> usize {
        let readback = settings.n_coeffs() + settings.slopes_len();
        let ops = layout::ops_stride(settings.harmonics, settings.interfaces);
        readback.max(ops) * 4
    }

    /// Points per dispatch for a batch of `settings`: the cap, and no more than fit in the
    /// adapter's largest binding.
    fn points_per_pass(&self, settings: &crate::params::HbmSettings) -> usize {
        (self.max_binding / Self::bytes_per_point(settings)).clamp(1, self.max_points_per_pass)
    }

    fn ensure_pipeline(
        &mut self,
        harmonics: usize,
        samples: usize,
        interfaces: usize,
    ) -> Result<()> {
        if let Some(p) = &self.pipeline {
            if p.harmonics == harmonics && p.samples == samples && p.interfaces == interfaces {
                return Ok(());
            }
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("residue.wgsl"),
                source: wgpu::ShaderSource::Wgsl(
                    shader_source(harmonics, samples, interfaces).into(),
                ),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("residue"),
                layout: Some(&self.pipeline_layout),
                module: &module,
                entry_point: Some(ENTRY_POINT),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(backend_error("residue.wgsl does not compile", e));
        }
        let tw = layout::twiddles(samples);
        let twiddles = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("twiddles"),
                contents: bytemuck::cast_slice(&tw),
                usage: wgpu::BufferUsages::STORAGE,
            });
        self.pipeline = Some(Pipeline {
            harmonics,
            samples,
            interfaces,
            pipeline,
            twiddles,
        });
        self.buffers = [None, None];
        Ok(())
    }

    fn ensure_buffers(
        &mut self,
        slot: usize,
        points: usize,
        settings: &crate::params::HbmSettings,
    ) {
        let (harmonics, samples, interfaces) =
            (settings.harmonics, settings.samples, settings.interfaces);
        if let Some(b) = &self.buffers[slot] {
            if b.capacity >= points
                && b.harmonics == harmonics
                && b.samples == samples
                && b.interfaces == interfaces
            {
                return;
            }
        }
        let capacity = points
            .next_power_of_two()
            .min(self.points_per_pass(settings))
            .max(points);
        let (dim, slopes_len) = (settings.n_coeffs(), settings.slopes_len());
        let buf = |label: &str, bytes: usize, usage: wgpu::BufferUsages| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16) as u64,
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let input = U::STORAGE | U::COPY_DST;
        let output = U::STORAGE | U::COPY_SRC;
        let dims = buf(
            "dims",
            std::mem::size_of::<Dims>(),
            U::UNIFORM | U::COPY_DST,
        );
        let laws = buf(
            "laws",
            capacity * interfaces * std::mem::size_of::<LawParams>(),
            input,
        );
        let ops = buf(
            "ops",
            capacity * layout::ops_stride(harmonics, interfaces) * 4,
            input,
        );
        let coeffs = buf("coeffs", capacity * dim * 4, input);
        let residues = buf("residues", capacity * dim * 4, output);
        let slopes = buf("slopes", capacity * slopes_len * 4, output);
        let readback = buf(
            "readback",
            capacity * (dim + slopes_len) * 4,
            U::MAP_READ | U::COPY_DST,
        );
        let twiddles = &self.pipeline.as_ref().expect("pipeline first").twiddles;
        let entries: Vec<wgpu::BindGroupEntry> =
            [&dims, &laws, &ops, &coeffs, twiddles, &residues, &slopes]
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("residue"),
            layout: &self.layout,
            entries: &entries,
        });
        self.buffers[slot] = Some(Buffers {
            capacity,
            harmonics,
            samples,
            interfaces,
            dims,
            laws,
            ops,
            coeffs,
            residues,
            slopes,
            readback,
            bind_group,
        });
    }

    fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| backend_error("device poll", e))?;
        Ok(())
    }

    /// Starts one dispatch on buffer set `slot` for points `range` of the batch: packs,
    /// uploads, dispatches and requests the readback, without waiting for the device.
    fn begin(
        &mut self,
        slot: usize,
        batch: &Batch,
        range: std::ops::Range<usize>,
    ) -> Result<InFlight> {
        let settings = batch.settings;
        let (nh, nf) = (settings.harmonics, settings.interfaces);
        let (dim, slopes_len) = (settings.n_coeffs(), settings.slopes_len());
        let count = range.len();
        let t0 = Instant::now();
        self.host_laws.clear();
        self.host_ops.clear();
        self.host_coeffs.clear();
        for i in range.clone() {
            let ops = &batch.ops[i];
            if ops.harmonics != nh {
                return Err(Error::WrongLength {
                    what: "operator harmonics",
                    expected: nh,
                    found: ops.harmonics,
                });
            }
            if ops.laws.len() != nf {
                return Err(Error::WrongLength {
                    what: "operator laws (one per interface)",
                    expected: nf,
                    found: ops.laws.len(),
                });
            }
            self.host_laws.extend(ops.laws.iter().map(LawParams::of));
            layout::pack_ops(ops, &mut self.host_ops);
        }
        self.host_coeffs.extend(
            batch.coeffs[range.start * dim..range.end * dim]
                .iter()
                .map(|&x| x as f32),
        );
        let stride = layout::ops_stride(nh, nf);
        if self.host_ops.len() != count * stride {
            return Err(Error::WrongLength {
                what: "packed operators (A, M, P blocks and Q of each point)",
                expected: count * stride,
                found: self.host_ops.len(),
            });
        }
        self.ensure_buffers(slot, count, settings);
        let t1 = Instant::now();
        self.timings.pack += (t1 - t0).as_secs_f64();

        let b = self.buffers[slot].as_ref().expect("buffers");
        let p = self.pipeline.as_ref().expect("pipeline");
        let dims = Dims {
            points: count as u32,
            harmonics: nh as u32,
            samples: settings.samples as u32,
            ops_stride: stride as u32,
            row: ROW as u32,
            interfaces: nf as u32,
            pad1: 0,
            pad2: 0,
        };
        let scope_oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope_val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        self.queue
            .write_buffer(&b.dims, 0, bytemuck::bytes_of(&dims));
        self.queue
            .write_buffer(&b.laws, 0, bytemuck::cast_slice(&self.host_laws));
        self.queue
            .write_buffer(&b.ops, 0, bytemuck::cast_slice(&self.host_ops));
        self.queue
            .write_buffer(&b.coeffs, 0, bytemuck::cast_slice(&self.host_coeffs));
        let mut split = [0.0; 2];
        if self.profiling {
            self.queue.submit([]);
            self.wait()?;
            split[0] = t1.elapsed().as_secs_f64();
        }
        let t2 = Instant::now();
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("residue"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("residue"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&p.pipeline);
            pass.set_bind_group(0, &b.bind_group, &[]);
            let groups = count.div_ceil(WORKGROUP);
            let x = groups.min(ROW) as u32;
            let y = groups.div_ceil(ROW) as u32;
            pass.dispatch_workgroups(x, y, 1);
        }
        let res_bytes = (count * dim * 4) as u64;
        let slope_bytes = (count * slopes_len * 4) as u64;
        if self.profiling {
            self.queue.submit([encoder.finish()]);
            self.wait()?;
            split[1] = t2.elapsed().as_secs_f64();
            encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("readback"),
                });
        }
        encoder.copy_buffer_to_buffer(&b.residues, 0, &b.readback, 0, res_bytes);
        encoder.copy_buffer_to_buffer(&b.slopes, 0, &b.readback, res_bytes, slope_bytes);
        self.queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        let total = res_bytes + slope_bytes;
        b.readback
            .slice(..total)
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        // Validation and allocation errors are raised at submission on native backends.
        let val = pollster::block_on(scope_val.pop());
        let oom = pollster::block_on(scope_oom.pop());
        if let Some(e) = val.or(oom) {
            return Err(backend_error("residue kernel", e));
        }
        Ok(InFlight {
            slot,
            range,
            total,
            mapped: rx,
            started: Instant::now(),
            split,
        })
    }

    /// Waits for a dispatch started by [`Self::begin`] and writes its residues and slopes
    /// into `out` (sized for the whole batch) at the dispatch's points.
    fn end(
        &mut self,
        job: InFlight,
        settings: &crate::params::HbmSettings,
        out: &mut Evaluation,
    ) -> Result<()> {
        let (dim, n) = (settings.n_coeffs(), settings.slopes_len());
        let count = job.range.len();
        self.wait()?;
        self.check_device()?;
        job.mapped
            .recv()
            .map_err(|e| backend_error("readback never mapped", e))?
            .map_err(|e| backend_error("readback map", e))?;
        let t4 = Instant::now();
        let b = self.buffers[job.slot].as_ref().expect("buffers");
        {
            let view = b
                .readback
                .get_mapped_range(..job.total)
                .map_err(|e| backend_error("readback view", e))?;
            let data: &[f32] = bytemuck::cast_slice(&view);
            let (r, g) = data.split_at(count * dim);
            let range = job.range;
            for (o, &x) in out.residues[range.start * dim..range.end * dim]
                .iter_mut()
                .zip(r)
            {
                *o = x as f64;
            }
            for (o, &x) in out.slopes[range.start * n..range.end * n].iter_mut().zip(g) {
                *o = x as f64;
            }
        }
        b.readback.unmap();
        let waited = (t4 - job.started).as_secs_f64();
        if self.profiling {
            self.timings.upload += job.split[0];
            self.timings.compute += job.split[1];
        }
        self.timings.readback += waited;
        self.timings.unpack += t4.elapsed().as_secs_f64();
        self.timings.dispatches += 1;
        Ok(())
    }

    /// Checks a batch before any work: sizes, lengths, and the pipeline for its (nh, N, nf).
    /// Returns false where there is nothing to dispatch (no points, or no unknowns).
    fn prepare(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<bool> {
        self.check_device()?;
        let settings = batch.settings;
        if settings.samples > MAX_SAMPLES || !settings.samples.is_power_of_two() {
            return Err(Error::Invalid(crate::error::InvalidInput::new(
                "samples",
                settings.samples,
                format!("a power of two <= {MAX_SAMPLES} on the GPU backend (or --backend cpu)"),
            )));
        }
        let nf = settings.interfaces;
        if settings.n_coeffs() > MAX_UNKNOWNS {
            let dim = settings.coeffs_per_interface();
            return Err(Error::Invalid(crate::error::InvalidInput::new(
                "clutch",
                nf,
                format!(
                    "at most {MAX_UNKNOWNS} unknowns nf*(2*harmonics + 1) per point on the GPU \
                     backend (the kernel's per-invocation arrays); here {nf} * {dim} = {}: at \
                     harmonics = {}, nf <= {} (or fewer harmonics, or --backend cpu)",
                    settings.n_coeffs(),
                    settings.harmonics,
                    MAX_UNKNOWNS / dim
                ),
            )));
        }
        batch.check_lengths()?;
        out.resize(batch.len(), settings);
        // A network without clutches has no unknowns: nothing to evaluate (and no kernel:
        // WGSL has no arrays of length 0).
        if batch.is_empty() || nf == 0 {
            return Ok(false);
        }
        let per_point = Self::bytes_per_point(settings);
        if per_point > self.max_binding {
            return Err(Error::Backend(format!(
                "one point needs {per_point} bytes in one buffer (nh = {}, N = {}, nf = {nf}), \
                 above the adapter's largest storage binding of {} bytes (use --backend cpu)",
                settings.harmonics, settings.samples, self.max_binding
            )));
        }
        self.ensure_pipeline(settings.harmonics, settings.samples, nf)?;
        Ok(true)
    }

    /// Double buffering: evaluates `batch` in `parts` consecutive parts and calls
    /// `host(range, out)` on part k while the device evaluates part k + 1. `host` sees the
    /// residues and slopes of its part's points in `out` (sized for the whole batch).
    pub fn evaluate_overlapped(
        &mut self,
        batch: &Batch,
        parts: usize,
        out: &mut Evaluation,
        mut host: impl FnMut(std::ops::Range<usize>, &Evaluation),
    ) -> Result<()> {
        let len = batch.len();
        if !self.prepare(batch, out)? {
            if len > 0 {
                host(0..len, out);
            }
            return Ok(());
        }
        let per = len
            .div_ceil(parts.max(1))
            .min(self.points_per_pass(batch.settings));
        let ranges: Vec<_> = (0..len.div_ceil(per))
            .map(|k| k * per..((k + 1) * per).min(len))
            .collect();
        let mut pending = Some(self.begin(0, batch, ranges[0].clone())?);
        for k in 0..ranges.len() {
            let job = pending.take().expect("a dispatch in flight");
            self.end(job, batch.settings, out)?;
            if k + 1 < ranges.len() {
                pending = Some(self.begin((k + 1) % 2, batch, ranges[k + 1].clone())?);
            }
            host(ranges[k].clone(), out);
        }
        Ok(())
    }
}

/// A dispatch submitted but not yet read back.
struct InFlight {
    slot: usize,
    range: std::ops::Range<usize>,
    total: u64,
    mapped: std::sync::mpsc::Receiver<std::result::Result<(), wgpu::BufferAsyncError>>,
    started: Instant,
    /// Upload and kernel seconds, when profiling.
    split: [f64; 2],
}

impl Evaluator for GpuEvaluator {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "gpu".into(),
            name: self.info.name.clone(),
            api: format!("{:?}", self.info.backend),
            driver: format!("{} {}", self.info.driver, self.info.driver_info)
                .trim()
                .to_string(),
            precision: "f32".into(),
        }
    }

    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
        if !self.prepare(batch, out)? {
            return Ok(());
        }
        let per = self.points_per_pass(batch.settings);
        let mut start = 0;
        while start < batch.len() {
            let end = (start + per).min(batch.len());
            let job = self.begin(0, batch, start..end)?;
            self.end(job, batch.settings, out)?;
            start = end;
        }
        Ok(())
    }

    fn needs_polish(&self) -> bool {
        true
    }
}
