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
    /// f32 values per point in the ops buffer: 6(nh + 1)·nf² + 2nf·(2nh + 1) ([`ops_stride`]).
    pub ops_stride: u32,
    /// Workgroups per row of the 2-D dispatch (x extent, at most 65535).
    pub row: u32,
    /// nf, the friction interfaces per point, for inspection like `harmonics`.
    pub interfaces: u32,
    /// Padding of the uniform to 32 bytes, a multiple of 16 as WGSL uniforms need.
    pub pad1: u32,
    /// Padding, as `pad1`.
    pub pad2: u32,
}

/// The nonlinearity of one interface of a point (the laws buffer holds nf per point, interface
/// after interface). Keep in sync with `struct LawParams` in `shaders/shared/layout.wgsl`
/// (kinds: 0 tanh, 1 decaying, 2 viscous, 3 cubic, 4 exact Coulomb).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LawParams {
    /// Which law: one of the `LAW_*` constants.
    pub kind: u32,
    /// σ (tanh, decaying), ζ1 (viscous), γ (cubic) or ε (exact Coulomb).
    pub p0: f32,
    /// μk (decaying, exact Coulomb); 0 otherwise.
    pub p1: f32,
    /// α (decaying, exact Coulomb); 0 otherwise.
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
/// `kind` of the exact Coulomb laws' projection (`hbm::dlft`).
pub const LAW_COULOMB: u32 = 4;

impl LawParams {
    /// The law's kind and numbers, rounded to f32 for the device.
    pub fn of(law: &Law) -> LawParams {
        let (kind, p0, p1, p2) = match *law {
            Law::Tanh { sigma } => (LAW_TANH, sigma, 0.0, 0.0),
            Law::Decaying { sigma, mu_k, alpha } => (LAW_DECAYING, sigma, mu_k, alpha),
            Law::Viscous { zeta1 } => (LAW_VISCOUS, zeta1, 0.0, 0.0),
            Law::Cubic { gamma } => (LAW_CUBIC, gamma, 0.0, 0.0),
            Law::Coulomb {
                mu_k,
                alpha,
                epsilon,
            } => (LAW_COULOMB, epsilon, mu_k, alpha),
        };
        LawParams {
            kind,
            p0: p0 as f32,
            p1: p1 as f32,
            p2: p2 as f32,
        }
    }
}

/// f32 values per point in the ops buffer (`OPS_STRIDE` in layout.wgsl): A, M and the
/// argument's operator as nf×nf blocks of (re, im) pairs per harmonic, 2(nh + 1)·nf² each,
/// then Q and the argument's offset, nf·(2nh + 1) each.
pub fn ops_stride(harmonics: usize, interfaces: usize) -> usize {
    6 * (harmonics + 1) * interfaces * interfaces + 2 * interfaces * (2 * harmonics + 1)
}

/// Appends one point's operators in the order of `OPS_A, OPS_M, OPS_P, OPS_Q, OPS_V0`
/// (layout.wgsl), each in the host order of [`Operators`] (block entry (n, i, j) at
/// `(n·nf + i)·nf + j`). OPS_P holds `Operators::arg` (P for the smoothed laws) and OPS_V0
/// `Operators::arg_offset`.
pub fn pack_ops(ops: &Operators, out: &mut Vec<f32>) {
    for op in [&ops.a, &ops.m, &ops.arg] {
        for z in op.iter() {
            out.push(z.re as f32);
            out.push(z.im as f32);
        }
    }
    out.extend(ops.q.iter().map(|&x| x as f32));
    out.extend(ops.arg_offset.iter().map(|&x| x as f32));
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
        let src = super::super::shader_source(12, 256, 1);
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

    /// A u32 constant of the assembled kernel, as naga's constant evaluation leaves it.
    fn wgsl_u32(src: &str, name: &str) -> u32 {
        let module = naga::front::wgsl::parse_str(src).expect("the kernel parses");
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("const {name} in the kernel"));
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => v,
            ref e => panic!("{name} = {e:?}, not a u32 literal"),
        }
    }

    /// `OPS_STRIDE` and the offsets of Q and of the blocks in layout.wgsl against
    /// [`ops_stride`] and the packing of [`pack_ops`], for one and several interfaces.
    #[test]
    fn ops_stride_matches_wgsl() {
        for (nh, n, nf) in [(12, 256, 1), (3, 16, 1), (12, 256, 2), (5, 64, 7)] {
            let src = super::super::shader_source(nh, n, nf);
            let blocks = 2 * (nh + 1) * nf * nf;
            assert_eq!(wgsl_u32(&src, "OPS_STRIDE") as usize, ops_stride(nh, nf));
            assert_eq!(wgsl_u32(&src, "OPS_M") as usize, blocks);
            assert_eq!(wgsl_u32(&src, "OPS_P") as usize, 2 * blocks);
            assert_eq!(wgsl_u32(&src, "OPS_Q") as usize, 3 * blocks);
            assert_eq!(
                wgsl_u32(&src, "OPS_V0") as usize,
                3 * blocks + nf * (2 * nh + 1)
            );
            assert_eq!(wgsl_u32(&src, "N_UNKNOWNS") as usize, nf * (2 * nh + 1));
        }
    }

    #[test]
    fn ops_row_has_the_wgsl_stride() {
        let settings = crate::params::HbmSettings::default();
        let ops = Operators::new(&crate::params::Params::default(), 0.5, &settings);
        let mut row = Vec::new();
        pack_ops(&ops, &mut row);
        assert_eq!(row.len(), ops_stride(settings.harmonics, 1));
        // Q sits at OPS_Q = 6(nh + 1): T_m then T_p (eq. 3a).
        let q0 = 6 * (settings.harmonics + 1);
        assert_eq!(row[q0], 0.5);
        assert_eq!(row[q0 + 1], 1.5);
    }

    /// nf = 3 interfaces (hand-made blocks): the row is A, M, P with (nh + 1)·nf² pairs each in
    /// the host order, then Q, and has the stride `OPS_STRIDE` has.
    #[test]
    fn ops_row_of_several_interfaces_is_in_host_order() {
        use rustfft::num_complex::Complex64;
        let (nh, nf) = (2, 3);
        let blocks = (nh + 1) * nf * nf;
        let z = |k: usize, base: f64| Complex64::new(base + k as f64, -(base + k as f64));
        let mut ops = Operators::new(
            &crate::params::Params::default(),
            0.5,
            &crate::params::HbmSettings::new(nh, 16).unwrap(),
        );
        ops.interfaces = nf;
        ops.a = (0..blocks).map(|k| z(k, 1000.0)).collect();
        ops.m = (0..blocks).map(|k| z(k, 2000.0)).collect();
        ops.arg = (0..blocks).map(|k| z(k, 3000.0)).collect();
        ops.q = (0..nf * (2 * nh + 1)).map(|k| 4000.0 + k as f64).collect();
        ops.arg_offset = (0..nf * (2 * nh + 1)).map(|k| 5000.0 + k as f64).collect();
        let mut row = Vec::new();
        pack_ops(&ops, &mut row);
        assert_eq!(row.len(), ops_stride(nh, nf));
        let pairs = 2 * blocks;
        // Entry (n, i, j) of M at pair (n·nf + i)·nf + j after A.
        let (n, i, j) = (2, 1, 2);
        let at = pairs + 2 * ((n * nf + i) * nf + j);
        assert_eq!(row[at], 2000.0 + ((n * nf + i) * nf + j) as f32);
        assert_eq!(row[at + 1], -row[at]);
        assert_eq!(row[3 * pairs], 4000.0);
        assert_eq!(
            row[3 * pairs + nf * (2 * nh + 1) - 1],
            4000.0 + (nf * (2 * nh + 1) - 1) as f32
        );
        assert_eq!(row[3 * pairs + nf * (2 * nh + 1)], 5000.0);
        assert_eq!(
            *row.last().unwrap(),
            5000.0 + (nf * (2 * nh + 1) - 1) as f32
        );
    }
}
