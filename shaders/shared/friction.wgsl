// f(v) and ∂f/∂v in f32. Twin: src/model/friction.rs (`Law::eval`), law for law.
// Transcendentals stay in f32: f64 exp/tanh are not portable (garbage on lavapipe).

// tanh(x) = 1 − 2/(e^{2x} + 1), saturated where f32 tanh is ±1 (|x| > 9.1): no overflow of exp.
fn tanh_f32(x: f32) -> f32 {
    if (x > 10.0) {
        return 1.0;
    }
    if (x < -10.0) {
        return -1.0;
    }
    return 1.0 - 2.0 / (exp(2.0 * x) + 1.0);
}

// Newton steps of the exact decaying law's slip root (model::friction::COULOMB_ROOT_STEPS);
// from its start the iteration is at f32 round-off in far fewer.
const COULOMB_ROOT_STEPS: u32 = 12u;

// Returns (f, ∂f/∂v).
fn law_eval(law: LawParams, v: f32) -> vec2<f32> {
    switch law.kind {
        case LAW_TANH: {
            // eq. (31a, b)
            let sigma = law.p0;
            let t = tanh_f32(sigma * v);
            return vec2<f32>(t, sigma * (1.0 - t * t));
        }
        case LAW_DECAYING: {
            // eq. (40a, b)
            let sigma = law.p0;
            let mu_k = law.p1;
            let alpha = law.p2;
            let t = tanh_f32(sigma * v);
            let e = exp(-alpha * abs(v));
            let m = mu_k + (1.0 - mu_k) * e;
            let sgn = sign(v);
            return vec2<f32>(m * t, sigma * m * (1.0 - t * t) - alpha * (1.0 - mu_k) * e * sgn * t);
        }
        case LAW_VISCOUS: {
            // eq. (5)
            let zeta1 = law.p0;
            return vec2<f32>(2.0 * zeta1 * v, 2.0 * zeta1);
        }
        case LAW_COULOMB: {
            // The exact law's projection of the dynamic Lagrangian's predictor λ = v
            // (model::Law::Coulomb, hbm::dlft): stick inside the bound, the law outside.
            let a = abs(v);
            if (a <= 1.0) {
                return vec2<f32>(v, 1.0);
            }
            let epsilon = law.p0;
            let mu_k = law.p1;
            let alpha = law.p2;
            if (mu_k == 1.0 || alpha == 0.0) {
                return vec2<f32>(sign(v), 0.0);
            }
            // μ(u) + εu = |λ| by Newton from u0 = (|λ| − μk)/ε (monotone from the right).
            var u = max((a - mu_k) / epsilon, 0.0);
            for (var it = 0u; it < COULOMB_ROOT_STEPS; it++) {
                let e = exp(-alpha * u);
                let g = mu_k + (1.0 - mu_k) * e + epsilon * u - a;
                u = max(u - g / (epsilon - alpha * (1.0 - mu_k) * e), 0.0);
            }
            let e = exp(-alpha * u);
            let mu = mu_k + (1.0 - mu_k) * e;
            let dmu = -alpha * (1.0 - mu_k) * e;
            return vec2<f32>(sign(v) * mu, dmu / (dmu + epsilon));
        }
        default: {
            // LAW_CUBIC: γx³
            let gamma = law.p0;
            return vec2<f32>(gamma * v * v * v, 3.0 * gamma * v * v);
        }
    }
}
