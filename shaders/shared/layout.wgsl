// Structs shared with the host. Twin: src/eval/gpu/layout.rs (`Dims`, `LawParams`), kept in sync:
// the test `layout_matches_wgsl` checks sizes and alignments against this file.
//
// The host prepends the compile-time sizes of one pipeline:
//   const HARMONICS: u32;   // nh, eq. (19)
//   const SAMPLES: u32;     // N, a power of two, eq. (22)
//   const INTERFACES: u32;  // nf, the friction interfaces of a point (1 but for networks)

// Per dispatch: the number of points and how they are laid out.
struct Dims {
    // Points in this dispatch.
    points: u32,
    // nh and N, for inspection in a debugger: the kernel uses its compiled constants.
    harmonics: u32,
    samples: u32,
    // f32 values per point in `ops`: 6(nh + 1)·nf² + 2nf·(2nh + 1) (OPS_STRIDE).
    ops_stride: u32,
    // Workgroups per row of the 2-D dispatch (the x extent), at most 65535.
    row: u32,
    // nf, for inspection like nh and N.
    interfaces: u32,
    pad1: u32,
    pad2: u32,
}

// The nonlinearity of one interface of a point (model::Law), resolved on the host; `laws` holds
// nf of them per point, interface after interface.
//   kind 0: tanh            p0 = σ                       eq. (31)
//   kind 1: decaying        p0 = σ, p1 = μk, p2 = α      eq. (40)
//   kind 2: viscous         p0 = ζ1                      eq. (5)
//   kind 3: cubic (Duffing) p0 = γ
//   kind 4: exact Coulomb   p0 = ε, p1 = μk, p2 = α      hbm::dlft (its argument is λ)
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
const LAW_COULOMB: u32 = 4u;

// The coefficients of one signal (one interface's slip, f or residue): 2nh + 1.
const N_COEFFS: u32 = 2u * HARMONICS + 1u;
// A point's row of `coeffs` and `residues`: the nf signals one after another.
const N_UNKNOWNS: u32 = INTERFACES * N_COEFFS;
// f32 values of one block operator (A, M or P): an nf×nf block of complex p + iq per harmonic,
// stored as (re, im) pairs, entry (n, i, j) at pair (n·nf + i)·nf + j (model::Operators).
const OPS_BLOCKS: u32 = 2u * (HARMONICS + 1u) * INTERFACES * INTERFACES;
// Offsets of the operators inside one point's row of `ops`; Q in the real layout, nf·(2nh + 1).
// OPS_P holds the operator of the nonlinearity's argument (model::Operators::arg: P for the
// smoothed laws, the dynamic Lagrangian's X for the exact ones) and OPS_V0 its offset (zero, or
// M⁻¹Q), nf·(2nh + 1).
const OPS_A: u32 = 0u;
const OPS_M: u32 = OPS_BLOCKS;
const OPS_P: u32 = 2u * OPS_BLOCKS;
const OPS_Q: u32 = 3u * OPS_BLOCKS;
const OPS_V0: u32 = 3u * OPS_BLOCKS + N_UNKNOWNS;
const OPS_STRIDE: u32 = 3u * OPS_BLOCKS + 2u * N_UNKNOWNS;
