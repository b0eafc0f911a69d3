//! Host structs shared with the WGSL kernels, and the packing of a batch into device buffers.
//!
//! Keep in sync with `shaders/shared/layout.wgsl`: the test `layout_matches_wgsl` parses that
//! file with naga and checks every struct's size and alignment against these.

use crate::model::{Law, Operators};
use bytemuck::{Pod, Zeroable};

/// Per dispatch. Keep in sync with `struct Dims` in `shaders/shared/layout.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct Dims {
    /// Points in this dispatch.
    pub points: u32,
    /// nh, eq. (19), for inspection: the kernel uses the constant compiled into its pipeline.
    pub harmonics: u32,
    /// N, eq. (22), likewise.
    pub samples: u32,
    /// f32 values per point in the ops buffer: 6(nh + 1) + 2nh + 1.
    pub ops_stride: u32,
    /// Workgroups per row of the 2-D dispatch (x extent, at most 65535).
    pub row: u32,
    /// Padding of the uniform to 32 bytes, a multiple of 16 as WGSL uniforms need.
    pub pad0: u32,
    /// Padding, as `pad0`.
    pub pad1: u32,
    /// Padding, as `pad0`.
    pub pad2: u32,
}

/// The nonlinearity of one point. Keep in sync with `struct LawParams` in
/// `shaders/shared/layout.wgsl` (kinds: 0 tanh, 1 decaying, 2 viscous, 3 cubic).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LawParams {
    /// Which law: one of the `LAW_*` constants.
    pub kind: u32,
    /// σ (tanh, decaying), ζ1 (viscous) or γ (cubic).
    pub p0: f32,
    /// μk (decaying); 0 otherwise.
    pub p1: f32,
    /// α (decaying); 0 otherwise.
    pub p2: f32,
}

/// `kind` of f = tanh(σv), eq. (31).
pub const LAW_TANH: u32 = 0;
/// `kind` of the decaying law, eq. (40).
pub const LAW_DECAYING: u32 = 1;
/// `kind` of the viscous coupling 2ζ1·v, eq. (5).
pub const LAW_VISCOUS: u32 = 2;
/// `kind` of Duffing's γx³.
pub const LAW_CUBIC: u32 = 3;

impl LawParams {
    /// The law's kind and numbers, rounded to f32 for the device.
    pub fn of(law: &Law) -> LawParams {
        let (kind, p0, p1, p2) = match *law {
            Law::Tanh { sigma } => (LAW_TANH, sigma, 0.0, 0.0),
            Law::Decaying { sigma, mu_k, alpha } => (LAW_DECAYING, sigma, mu_k, alpha),
            Law::Viscous { zeta1 } => (LAW_VISCOUS, zeta1, 0.0, 0.0),
            Law::Cubic { gamma } => (LAW_CUBIC, gamma, 0.0, 0.0),
        };
        LawParams {
            kind,
            p0: p0 as f32,
            p1: p1 as f32,
            p2: p2 as f32,
        }
    }
}

/// f32 values per point in the ops buffer: A, M, P as (re, im) per harmonic, then Q.
pub fn ops_stride(harmonics: usize) -> usize {
    6 * (harmonics + 1) + 2 * harmonics + 1
}

/// Appends one point's operators in the order of `OPS_A, OPS_M, OPS_P, OPS_Q` (layout.wgsl).
pub fn pack_ops(ops: &Operators, out: &mut Vec<f32>) {
    for op in [&ops.a, &ops.m, &ops.p] {
        for z in op.iter() {
            out.push(z.re as f32);
            out.push(z.im as f32);
        }
    }
    out.extend(ops.q.iter().map(|&x| x as f32));
}

/// (cos θ_j, sin θ_j) at θ_j = 2πj/N, computed in f64 and rounded once to f32.
pub fn twiddles(samples: usize) -> Vec<[f32; 2]> {
    (0..samples)
        .map(|j| {
            let (s, c) = (std::f64::consts::TAU * j as f64 / samples as f64).sin_cos();
            [c as f32, s as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Size and alignment of a WGSL struct, by naga's layouter (the rules wgpu validates with).
    fn wgsl_layout(name: &str) -> (u32, u32) {
        let src = super::super::shader_source(12, 256);
        let module = naga::front::wgsl::parse_str(&src).expect("the kernel parses");
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).expect("layout");
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("struct {name} in layout.wgsl"));
        let l = layouter[handle];
        (l.size, l.alignment.round_up(1))
    }

    #[test]
    fn layout_matches_wgsl() {
        for (name, size, align) in [
            (
                "Dims",
                std::mem::size_of::<Dims>(),
                std::mem::align_of::<Dims>(),
            ),
            (
                "LawParams",
                std::mem::size_of::<LawParams>(),
                std::mem::align_of::<LawParams>(),
            ),
        ] {
            let (wsize, walign) = wgsl_layout(name);
            assert_eq!(size as u32, wsize, "size of {name}");
            assert_eq!(align as u32, walign, "alignment of {name}");
            // Arrays of it (LawParams per point) then have the same stride on both sides.
            assert_eq!(wsize % walign, 0, "{name} has no tail padding");
        }
        // Twiddles are vec2<f32>: 8 bytes, as [f32; 2].
        assert_eq!(std::mem::size_of::<[f32; 2]>(), 8);
    }

    #[test]
    fn ops_row_has_the_wgsl_stride() {
        let settings = crate::params::HbmSettings::default();
        let ops = Operators::new(&crate::params::Params::default(), 0.5, &settings);
        let mut row = Vec::new();
        pack_ops(&ops, &mut row);
        assert_eq!(row.len(), ops_stride(settings.harmonics));
        // Q sits at OPS_Q = 6(nh + 1): T_m then T_p (eq. 3a).
        let q0 = 6 * (settings.harmonics + 1);
        assert_eq!(row[q0], 0.5);
        assert_eq!(row[q0 + 1], 1.5);
    }
}
