//! One Ω, two methods: the harmonic-balance solution of the paper's driveline at Ω = 0.23 against
//! a Dormand-Prince integration of the same tanh friction law (eq. 31) run to its periodic
//! steady state, compared on the sweep.csv numbers of one period (Fig. 13's comparison).
//!
//! `cargo run --release --example time_history`

use stickslip::integrate::steady::{solve_mhbm, steady_state, Initial};
use stickslip::integrate::{IntegrationSettings, Method};
use stickslip::results::summary::Summary;
use stickslip::{HbmSettings, Params};

fn main() -> stickslip::Result<()> {
    let (params, settings, omega) = (Params::default(), HbmSettings::default(), 0.23);

    // MHBM: Newton from a robust start (zeros, the one-term solution of eq. 17, σ-homotopy).
    let (solution, start) = solve_mhbm(&params, omega, &settings)?;
    assert!(
        solution.converged(),
        "the MHBM solve converges at Omega = {omega}"
    );
    let mhbm = Summary::from_coeffs(&params, omega, &settings, &solution.coeffs);

    // Time integration from rest until two successive periods agree.
    let integration = steady_state(
        &params,
        omega,
        &settings,
        Method::Smooth,
        &Initial::Rest,
        &IntegrationSettings::default(),
    )?;
    let Some(integrated) = &integration.summary else {
        println!("the integration found no periodic response at Omega = {omega}");
        return Ok(());
    };

    println!(
        "Omega = {omega}: MHBM from {start} in {} Newton steps; DOPRI5 periodic after {} periods",
        solution.iterations, integration.periods
    );
    println!("{:>8} {:>12} {:>12}", "", "MHBM", "tanh DOPRI5");
    for (name, a, b) in [
        ("d1p_max", mhbm.d1p_max, integrated.d1p_max),
        ("d1p_min", mhbm.d1p_min, integrated.d1p_min),
        ("d2_max", mhbm.d2_max, integrated.d2_max),
        ("d2_rms", mhbm.d2_rms, integrated.d2_rms),
    ] {
        println!("{name:>8} {a:>12.6} {b:>12.6}");
    }
    Ok(())
}
