// The residue kernel: for one point per invocation, a → v(τ_k) → f, ∂f/∂v → c = Δ⁺f → R (eq. 26).
// Twin: src/eval/cpu/residue.rs (`residue`, and `residue_interfaces` for nf > 1), step for step;
// keep the two in sync. Every model is R = A·a + M·c − Q with per-harmonic complex operators
// A, M, P packed by the host (see src/model/mod.rs): with nf = INTERFACES friction interfaces
// they are nf×nf blocks per harmonic, v_i = Σ_j P_ij·a_j, one sample loop per interface gives
// f_i, ∂f_i/∂v_i and c_i = Δ⁺f_i, and R_i = Σ_j A_ij·a_j + M_ij·c_j − Q_i. INTERFACES is a
// compile-time constant, so that at nf = 1 every loop over interfaces has a constant trip
// count of one and the kernel is the single-interface one.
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

// y = op_ij·x for harmonic n of the nf×nf block operator at `base` in this point's ops row,
// entry (n, i, j) at pair (n·nf + i)·nf + j (Operators::apply_block_row; Operators::apply at
// nf = 1): returns (y_sin, y_cos), or (y_0, 0) for n = 0.
fn apply_pair(row: u32, base: u32, n: u32, i: u32, j: u32, xs: f32, xc: f32) -> vec2<f32> {
    let at = row + base + 2u * ((n * INTERFACES + i) * INTERFACES + j);
    let re = ops[at];
    let im = ops[at + 1u];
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
    let a_row = point * N_UNKNOWNS;

    // c_i = Δ⁺ f_i of every interface, one after another: every R_i needs all of them.
    var c: array<f32, N_UNKNOWNS>;
    // The coefficients of v_i, one interface at a time.
    var v_coeffs: array<f32, N_COEFFS>;
    // (cos nθ_k, sin nθ_k) for n = 1..nh at the current sample.
    var basis: array<vec2<f32>, HARMONICS>;
    for (var i = 0u; i < INTERFACES; i++) {
        let law = laws[point * INTERFACES + i];
        let ci = i * N_COEFFS;
        let slope_row = (point * INTERFACES + i) * SAMPLES;

        // v_i = Δ·Σ_j P_ij·a_j: first the coefficients Σ_j P_ij·a_j, eq. (22a).
        v_coeffs[0] = apply_pair(row, OPS_P, 0u, i, 0u, coeffs[a_row], 0.0).x;
        for (var j = 1u; j < INTERFACES; j++) {
            v_coeffs[0] += apply_pair(row, OPS_P, 0u, i, j, coeffs[a_row + j * N_COEFFS], 0.0).x;
        }
        for (var n = 1u; n <= HARMONICS; n++) {
            let s = a_row + 2u * n - 1u;
            var y = apply_pair(row, OPS_P, n, i, 0u, coeffs[s], coeffs[s + 1u]);
            for (var j = 1u; j < INTERFACES; j++) {
                let aj = a_row + j * N_COEFFS;
                y += apply_pair(row, OPS_P, n, i, j, coeffs[aj + 2u * n - 1u], coeffs[aj + 2u * n]);
            }
            v_coeffs[2u * n - 1u] = y.x;
            v_coeffs[2u * n] = y.y;
        }
        // The argument's offset (zero but for the exact laws' predictor, hbm::dlft).
        for (var m = 0u; m < N_COEFFS; m++) {
            v_coeffs[m] += ops[row + OPS_V0 + ci + m];
        }

        // Synthesis at each sample, f_i and ∂f_i/∂v_i there (eq. 31 / 40), and at once the sums
        // of c_i = Δ⁺ f_i, so that f is never stored. The sums go to an array of this interface
        // alone, indexed by n only, and are copied into c after the loop: summed into c at
        // i·(2nh + 1) + ... directly, the kernel took twice as long on lavapipe at nf = 1
        // (32 ms against 16 ms at 1024 points, nh = 12, N = 256).
        var sums: array<f32, N_COEFFS>;
        for (var k = 0u; k < SAMPLES; k++) {
            var v = v_coeffs[0];
            // e^{i(n+1)θ} = e^{inθ}·e^{iθ} from the exactly rounded table value: each product
            // adds ~ε_f32, so after n steps the error is ≲ n·ε_f32; reseeding from the table
            // every 16 harmonics keeps it below 16·ε_f32 ≈ 1e-6 for any nh.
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
            slopes[slope_row + k] = fg.y;
            sums[0] += fg.x;
            for (var n = 1u; n <= HARMONICS; n++) {
                let w = basis[n - 1u];
                sums[2u * n - 1u] += fg.x * w.y;
                sums[2u * n] += fg.x * w.x;
            }
        }
        // Δ⁺ weights: 1/N for the mean, 2/N for the sin and cos rows.
        c[ci] = sums[0] / f32(SAMPLES);
        for (var m = 1u; m < N_COEFFS; m++) {
            c[ci + m] = 2.0 * sums[m] / f32(SAMPLES);
        }
    }

    // R_i = Σ_j A_ij·a_j + Σ_j M_ij·c_j − Q_i.
    for (var i = 0u; i < INTERFACES; i++) {
        let ri = a_row + i * N_COEFFS;
        let qi = row + OPS_Q + i * N_COEFFS;
        var r0 = apply_pair(row, OPS_A, 0u, i, 0u, coeffs[a_row], 0.0).x;
        for (var j = 1u; j < INTERFACES; j++) {
            r0 += apply_pair(row, OPS_A, 0u, i, j, coeffs[a_row + j * N_COEFFS], 0.0).x;
        }
        for (var j = 0u; j < INTERFACES; j++) {
            r0 += apply_pair(row, OPS_M, 0u, i, j, c[j * N_COEFFS], 0.0).x;
        }
        residues[ri] = r0 - ops[qi];
        for (var n = 1u; n <= HARMONICS; n++) {
            let s = 2u * n - 1u;
            var r = apply_pair(row, OPS_A, n, i, 0u, coeffs[a_row + s], coeffs[a_row + s + 1u]);
            for (var j = 1u; j < INTERFACES; j++) {
                let aj = a_row + j * N_COEFFS;
                r += apply_pair(row, OPS_A, n, i, j, coeffs[aj + s], coeffs[aj + s + 1u]);
            }
            for (var j = 0u; j < INTERFACES; j++) {
                let cj = j * N_COEFFS;
                r += apply_pair(row, OPS_M, n, i, j, c[cj + s], c[cj + s + 1u]);
            }
            residues[ri + s] = r.x - ops[qi + s];
            residues[ri + s + 1u] = r.y - ops[qi + s + 1u];
        }
    }
}
