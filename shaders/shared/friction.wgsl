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
        default: {
            // LAW_CUBIC: γx³
            let gamma = law.p0;
            return vec2<f32>(gamma * v * v * v, 3.0 * gamma * v * v);
        }
    }
}
