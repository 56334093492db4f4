//! The one error of the agents crate: a control law that cannot be built from the scenario.

use plant::bus::VehicleId;

/// Why a law could not be built from `[control]` of a scenario. Every variant names the law and,
/// where there is one, the offending key of `[control.gains]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GainsError {
    /// `control.law` names no law this crate implements.
    #[error("control.law: unknown control law `{law}`; known laws: {}", known.join(", "))]
    UnknownLaw {
        /// The name as written.
        law: String,
        /// The laws there are.
        known: &'static [&'static str],
    },
    /// A key of `[control.gains]` that the law does not have (a typo, or a gain of another law).
    #[error("control.gains.{key}: unknown gain of law `{law}`; its gains are: {}", known.join(", "))]
    UnknownKey {
        /// The law.
        law: String,
        /// The key as written.
        key: String,
        /// The keys the law accepts.
        known: Vec<&'static str>,
    },
    /// A gain of the wrong type or out of its range.
    #[error("control.gains.{key}: {message} (law `{law}`)")]
    Invalid {
        /// The law.
        law: String,
        /// The gain.
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// The law was asked for a vehicle the scenario does not have.
    #[error("vehicle {vehicle}: no such follower in the scenario (law `{law}`)")]
    NoSuchVehicle {
        /// The law.
        law: String,
        /// The id asked for.
        vehicle: VehicleId,
    },
}
