//! Observers: what a car infers about itself from its own measurements and commands.
//!
//! - [`hosm`]: chapter 3's high-order sliding-mode (super-twisting) observer on ω̄ = (v, w), its
//!   low-pass filtered equivalent injection and the additive-fault estimate Δϑ̂ (eq. 3.17–3.22),
//!   used by the `dftfc` law for the residual (3.23) and the accommodation term Γ (3.31).

pub mod hosm;
