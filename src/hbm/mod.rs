//! Harmonic balance: the AFT transforms (eq. 22) and the Jacobian (eq. 27, 28, 32).

pub mod aft;
pub mod dlft;
pub mod jacobian;
