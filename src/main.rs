use stickslip::sweep::{sweep, Direction, SweepConfig};
use stickslip::*;
fn main() {
    let cfg = SweepConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.12, 1.0, 0.002).unwrap(),
        direction: Direction::Auto,
    };
    let mut ev = CpuEvaluator::new(256, 12);
    let t = std::time::Instant::now();
    let r = sweep(&mut ev, &cfg).unwrap();
    let el = t.elapsed();
    let its: usize = r.points.iter().map(|p| p.solution.iterations).sum();
    println!(
        "{} pts, {} conv, {:?}, its {}, subdiv {}",
        r.points.len(),
        r.converged(),
        el,
        its,
        r.subdivided
    );
    println!("{:?}", r.starts);
    for p in r.points.iter().step_by(20) {
        let s =
            results::Summary::from_coeffs(&cfg.params, p.omega, &cfg.settings, &p.solution.coeffs);
        println!(
            "{:.3} {} {} {:.3e} rms {:.5} d1p {:.4} {:.4} stick {:.3} tfmean?",
            p.omega,
            p.solution.converged(),
            p.solution.iterations,
            p.solution.residual,
            s.d2_rms,
            s.d1p_max,
            s.d1p_min,
            s.stick_fraction
        );
    }
}
