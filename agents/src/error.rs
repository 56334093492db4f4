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
        known: Vec<&'static str>,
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
    /// The law is a Python class: its own process builds it (`python -m fleet agent`), never
    /// this crate.
    #[error(
        "control.law: `{law}` is a Python law; it runs in a Python agent process (`python -m fleet agent`)"
    )]
    Python {
        /// The law.
        law: String,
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

/// Why a law's step failed: it raised, or gave an output that cannot be used. The message says
/// where (for a Python law, the file and line of the traceback's last frame) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct LawError {
    /// One line for humans: where, and what.
    pub message: String,
}

impl LawError {
    /// A failure described by `message`.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
        }
    }
}
