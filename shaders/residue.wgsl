// The residue kernel: for one point per invocation, a → v(τ_k) → f, ∂f/∂v → c = Δ⁺f → R (eq. 26).
// Twin: src/eval/cpu/residue.rs (`residue`), step for step. Every model is R = A·a + M·c − Q with
// per-harmonic complex operators A, M, P packed by the host (see src/model/mod.rs).
// Needs shared/layout.wgsl and shared/friction.wgsl (the host concatenates them in front:
// `eval::gpu::shader_source`).
//
// One point per invocation, not per workgroup: the lanes of a SIMD group then walk the samples
// k and harmonics n in lockstep, with no barrier and no reduction across lanes. On lavapipe, at
// 1024 points, the kernel took 99 ms with one workgroup of 64 lanes per point (synthesis and
// projection split over the lanes, three barriers), 27 ms with one point per lane and table
// loads for every nθ_k, and 19 ms with the recurrence below (see src/eval/gpu/mod.rs).

const WG: u32 = 64u;

@group(0) @binding(0) var<uniform> dims: Dims;
@group(0) @binding(1) var<storage, read> laws: array<LawParams>;
@group(0) @binding(2) var<storage, read> ops: array<f32>;
@group(0) @binding(3) var<storage, read> coeffs: array<f32>;
// (cos θ_j, sin θ_j) at θ_j = 2πj/N, computed in f64 on the host and rounded once.
@group(0) @binding(4) var<storage, read> twiddles: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> residues: array<f32>;
@group(0) @binding(6) var<storage, read_write> slopes: array<f32>;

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
fn residue(@builtin(global_invocation_id) gid: vec3<u32>) {
    let point = gid.x + gid.y * dims.row * WG;
    if (point >= dims.points) {
        return;
    }
    let row = point * OPS_STRIDE;
    let a_row = point * N_COEFFS;
    let law = laws[point];

    // v = Δ·P·a: first the coefficients P·a, eq. (22a).
    var v_coeffs: array<f32, N_COEFFS>;
    v_coeffs[0] = apply_pair(row, OPS_P, 0u, coeffs[a_row], 0.0).x;
    for (var n = 1u; n <= HARMONICS; n++) {
        let y = apply_pair(row, OPS_P, n, coeffs[a_row + 2u * n - 1u], coeffs[a_row + 2u * n]);
        v_coeffs[2u * n - 1u] = y.x;
        v_coeffs[2u * n] = y.y;
    }

    // Synthesis at each sample, f and ∂f/∂v there (eq. 31 / 40), and at once the sums of
    // c = Δ⁺ f, so that f is never stored.
    var c: array<f32, N_COEFFS>;
    // (cos nθ_k, sin nθ_k) for n = 1..nh at the current sample.
    var basis: array<vec2<f32>, HARMONICS>;
    for (var k = 0u; k < SAMPLES; k++) {
        var v = v_coeffs[0];
        // e^{i(n+1)θ} = e^{inθ}·e^{iθ} from the exactly rounded table value: each product adds
        // ~ε_f32, so after n steps the error is ≲ n·ε_f32; reseeding from the table every 16
        // harmonics keeps it below 16·ε_f32 ≈ 1e-6 for any nh.
        let w1 = twiddles[k];
        var w = w1;
        for (var n = 1u; n <= HARMONICS; n++) {
            basis[n - 1u] = w;
            v += v_coeffs[2u * n - 1u] * w.y + v_coeffs[2u * n] * w.x;
            if (((n + 1u) & 15u) == 0u) {
                w = twiddles[((n + 1u) * k) & (SAMPLES - 1u)];
            } else {
                w = vec2<f32>(w.x * w1.x - w.y * w1.y, w.y * w1.x + w.x * w1.y);
            }
        }
        let fg = law_eval(law, v);
        slopes[point * SAMPLES + k] = fg.y;
        c[0] += fg.x;
        for (var n = 1u; n <= HARMONICS; n++) {
            let w = basis[n - 1u];
            c[2u * n - 1u] += fg.x * w.y;
            c[2u * n] += fg.x * w.x;
        }
    }
    // Δ⁺ weights: 1/N for the mean, 2/N for the sin and cos rows.
    c[0] = c[0] / f32(SAMPLES);
    for (var i = 1u; i < N_COEFFS; i++) {
        c[i] = 2.0 * c[i] / f32(SAMPLES);
    }

    // R = A·a + M·c − Q.
    residues[a_row] = apply_pair(row, OPS_A, 0u, coeffs[a_row], 0.0).x
        + apply_pair(row, OPS_M, 0u, c[0], 0.0).x - ops[row + OPS_Q];
    for (var n = 1u; n <= HARMONICS; n++) {
        let s = 2u * n - 1u;
        let ra = apply_pair(row, OPS_A, n, coeffs[a_row + s], coeffs[a_row + s + 1u]);
        let rm = apply_pair(row, OPS_M, n, c[s], c[s + 1u]);
        residues[a_row + s] = ra.x + rm.x - ops[row + OPS_Q + s];
        residues[a_row + s + 1u] = ra.y + rm.y - ops[row + OPS_Q + s + 1u];
    }
}
