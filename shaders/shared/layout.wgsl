// Structs shared with the host. Twin: src/eval/gpu/layout.rs (`Dims`, `LawParams`), kept in sync:
// the test `layout_matches_wgsl` checks sizes and alignments against this file.
//
// The host prepends the compile-time sizes of one pipeline:
//   const HARMONICS: u32;  // nh, eq. (19)
//   const SAMPLES: u32;    // N, a power of two, eq. (22)

// Per dispatch: the number of points and how they are laid out.
struct Dims {
    // Points in this dispatch.
    points: u32,
    // nh and N, for inspection in a debugger: the kernel uses its compiled constants.
    harmonics: u32,
    samples: u32,
    // f32 values per point in `ops`: 6(nh + 1) + 2nh + 1.
    ops_stride: u32,
    // Workgroups per row of the 2-D dispatch (the x extent), at most 65535.
    row: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

// The nonlinearity of one point (model::Law), resolved on the host.
//   kind 0: tanh            p0 = σ                       eq. (31)
//   kind 1: decaying        p0 = σ, p1 = μk, p2 = α      eq. (40)
//   kind 2: viscous         p0 = ζ1                      eq. (5)
//   kind 3: cubic (Duffing) p0 = γ
struct LawParams {
    kind: u32,
    p0: f32,
    p1: f32,
    p2: f32,
}

const LAW_TANH: u32 = 0u;
const LAW_DECAYING: u32 = 1u;
const LAW_VISCOUS: u32 = 2u;
const LAW_CUBIC: u32 = 3u;

const N_COEFFS: u32 = 2u * HARMONICS + 1u;
// Offsets of the operators inside one point's row of `ops` (complex p + iq per harmonic,
// stored as (re, im) pairs; Q in the real layout).
const OPS_A: u32 = 0u;
const OPS_M: u32 = 2u * (HARMONICS + 1u);
const OPS_P: u32 = 4u * (HARMONICS + 1u);
const OPS_Q: u32 = 6u * (HARMONICS + 1u);
const OPS_STRIDE: u32 = 6u * (HARMONICS + 1u) + N_COEFFS;
