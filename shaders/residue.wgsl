// The residue kernel: for one point per workgroup, a → v(τ_k) → f, ∂f/∂v → c = Δ⁺f → R (eq. 26).
// Twin: src/eval/cpu/residue.rs (`residue`), step for step. Every model is R = A·a + M·c − Q with
// per-harmonic complex operators A, M, P packed by the host (see src/model/mod.rs).
// Needs shared/layout.wgsl and shared/law.wgsl (the host concatenates them in front).

const WG: u32 = 64u;

@group(0) @binding(0) var<uniform> dims: Dims;
@group(0) @binding(1) var<storage, read> laws: array<LawParams>;
@group(0) @binding(2) var<storage, read> ops: array<f32>;
@group(0) @binding(3) var<storage, read> coeffs: array<f32>;
// (cos θ_j, sin θ_j) at θ_j = 2πj/N, computed in f64 on the host and rounded once.
@group(0) @binding(4) var<storage, read> twiddles: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> residues: array<f32>;
@group(0) @binding(6) var<storage, read_write> slopes: array<f32>;

var<workgroup> v_coeffs: array<f32, N_COEFFS>;
var<workgroup> f: array<f32, SAMPLES>;
var<workgroup> c: array<f32, N_COEFFS>;

// y = op·x for harmonic n of a per-harmonic operator at `base` in this point's ops row
// (Operators::apply): returns (y_sin, y_cos), or (y_0, 0) for n = 0.
fn apply_pair(row: u32, base: u32, n: u32, xs: f32, xc: f32) -> vec2<f32> {
    let re = ops[row + base + 2u * n];
    let im = ops[row + base + 2u * n + 1u];
    if (n == 0u) {
        return vec2<f32>(re * xs, 0.0);
    }
    return vec2<f32>(re * xs - im * xc, im * xs + re * xc);
}

@compute @workgroup_size(64)
fn residue(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let point = wid.x + wid.y * dims.row;
    // Uniform across the workgroup, so the barriers below stay in uniform control flow.
    if (point >= dims.points) {
        return;
    }
    let t = lid.x;
    let row = point * OPS_STRIDE;
    let a_row = point * N_COEFFS;
    let law = laws[point];

    // v = Δ·P·a: first the coefficients P·a, eq. (22a).
    for (var n = t; n <= HARMONICS; n += WG) {
        if (n == 0u) {
            v_coeffs[0] = apply_pair(row, OPS_P, 0u, coeffs[a_row], 0.0).x;
        } else {
            let y = apply_pair(row, OPS_P, n, coeffs[a_row + 2u * n - 1u], coeffs[a_row + 2u * n]);
            v_coeffs[2u * n - 1u] = y.x;
            v_coeffs[2u * n] = y.y;
        }
    }
    workgroupBarrier();

    // Synthesis at the samples, then f and ∂f/∂v at each, eq. (31) / (40).
    for (var k = t; k < SAMPLES; k += WG) {
        var v = v_coeffs[0];
        for (var n = 1u; n <= HARMONICS; n++) {
            // Exact argument reduction: nθ_k = θ_{nk mod N}.
            let w = twiddles[(n * k) & (SAMPLES - 1u)];
            v += v_coeffs[2u * n - 1u] * w.y + v_coeffs[2u * n] * w.x;
        }
        let fg = law_eval(law, v);
        f[k] = fg.x;
        slopes[point * SAMPLES + k] = fg.y;
    }
    workgroupBarrier();

    // c = Δ⁺ f: 1/N for the mean, 2/N for the sin and cos rows.
    for (var i = t; i < N_COEFFS; i += WG) {
        var acc = 0.0;
        if (i == 0u) {
            for (var k = 0u; k < SAMPLES; k++) {
                acc += f[k];
            }
            c[0] = acc / f32(SAMPLES);
        } else {
            let n = (i + 1u) / 2u;
            let is_sin = (i & 1u) == 1u;
            for (var k = 0u; k < SAMPLES; k++) {
                let w = twiddles[(n * k) & (SAMPLES - 1u)];
                acc += f[k] * select(w.x, w.y, is_sin);
            }
            c[i] = 2.0 * acc / f32(SAMPLES);
        }
    }
    workgroupBarrier();

    // R = A·a + M·c − Q.
    for (var n = t; n <= HARMONICS; n += WG) {
        if (n == 0u) {
            let r = apply_pair(row, OPS_A, 0u, coeffs[a_row], 0.0).x
                + apply_pair(row, OPS_M, 0u, c[0], 0.0).x - ops[row + OPS_Q];
            residues[a_row] = r;
        } else {
            let s = 2u * n - 1u;
            let ra = apply_pair(row, OPS_A, n, coeffs[a_row + s], coeffs[a_row + s + 1u]);
            let rm = apply_pair(row, OPS_M, n, c[s], c[s + 1u]);
            residues[a_row + s] = ra.x + rm.x - ops[row + OPS_Q + s];
            residues[a_row + s + 1u] = ra.y + rm.y - ops[row + OPS_Q + s + 1u];
        }
    }
}
