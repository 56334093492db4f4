//! What a scenario must show to pass (`[expect]`) and how campaigns vary it (`[[draws]]`): the
//! types only; [`super::draws`] resolves the draws, [`super::validate`] checks both.

use serde::{Deserialize, Serialize};

use super::faults::{ActuatorChannel, SIGNAL_TERMS};
use crate::bus::VehicleId;

/// What a run of this scenario must show to pass (checked by tests, `fleet run` and `fleet
/// batch` with `recorder::report::check`). Every criterion is optional; a scenario without any
/// states nothing and is neither passed nor failed.
///
/// "Followers in the formation" are the followers not excluded: an excluded car has left the
/// formation on purpose (chapter 3's severe faults), so its error to its old slot measures
/// nothing, and whether it should have been excluded is `excluded`'s question.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Expect {
    /// The RMS and max error are measured from this time on, s.
    pub settle_s: f64,
    /// Every follower in the formation: RMS position error after `settle_s` at most this, m.
    pub max_rms_error_m: Option<f64>,
    /// Cars never closer than this, m.
    pub min_separation_m: Option<f64>,
    /// Every follower in the formation: position error at the end of the run at most this, m.
    pub max_final_error_m: Option<f64>,
    /// Exactly these followers are excluded (`[]`: nobody), or `"faulty"`: exactly the followers
    /// with a fault whose onset falls within the run (for drawn vehicles).
    pub excluded: Option<Excluded>,
    /// At most this many followers are excluded.
    pub max_exclusions: Option<usize>,
    /// Every fault whose onset falls within the run is detected (a `detected` event about its
    /// vehicle) within this time of its onset, s.
    pub max_detection_s: Option<f64>,
    /// Every excluded follower is excluded within this time of its first fault's onset, s.
    pub max_exclusion_s: Option<f64>,
}

impl Expect {
    /// Whether the scenario states any pass criterion.
    pub fn has_criteria(&self) -> bool {
        self.max_rms_error_m.is_some()
            || self.min_separation_m.is_some()
            || self.max_final_error_m.is_some()
            || self.excluded.is_some()
            || self.max_exclusions.is_some()
            || self.max_detection_s.is_some()
            || self.max_exclusion_s.is_some()
    }
}

/// See [`Expect::excluded`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Excluded {
    /// Exactly these follower ids.
    These(Vec<VehicleId>),
    /// Exactly the faulty followers (`"faulty"`).
    Faulty(FaultyTag),
}

/// The one word `"faulty"` of [`Excluded::Faulty`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FaultyTag {
    /// `"faulty"`.
    Faulty,
}

/// A random draw of fault parameters, for campaigns (`[[draws]]`, see docs/campaigns.md).
///
/// Each drawn quantity is a pure function of (scenario seed, draw index, quantity): a uniform
/// from its own stream ([`crate::keyed`], with its own domain tag), so adding one range to a draw never changes what
/// another quantity draws, and the same seed always resolves to the same fault list. The draw
/// *sets* the fields of the faults it names (it never adds to them), so resolving twice gives
/// the same scenario.
///
/// ```toml
/// [[draws]]
/// faults = [0, 1]                        # indices into [[faults]], 0-based; all get the same values
/// start_s = [10.0, 20.0]                 # onset uniform in [10, 20] s
/// vehicle = [1, 2]                       # one of these followers, equally likely
/// channel = ["drive", "steering"]        # one of these inputs
/// signal = { constant = [-0.12, -0.08] } # any field of the fault's signal, uniform in [a, b]
/// ```
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    /// The `[[faults]]` entries (0-based) this draw sets; they share every drawn value, so a
    /// fault made of several entries (chapter 4's multiplicative + additive) moves as one.
    pub faults: Vec<usize>,
    /// Onset `start_s` uniform in [a, b], s.
    #[serde(default)]
    pub start_s: Option<[f64; 2]>,
    /// `vehicle`: one of these followers.
    #[serde(default)]
    pub vehicle: Option<Vec<VehicleId>>,
    /// `channel`: one of these inputs.
    #[serde(default)]
    pub channel: Option<Vec<ActuatorChannel>>,
    /// Fields of `signal`, each uniform in its [a, b].
    #[serde(default)]
    pub signal: SignalRanges,
}

/// [a, b] ranges for the fields of a [`Signal`] (see there for their meaning and units).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SignalRanges {
    /// c.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub constant: Option<[f64; 2]>,
    /// a.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exp_amplitude: Option<[f64; 2]>,
    /// λ, 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exp_rate: Option<[f64; 2]>,
    /// A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_amplitude: Option<[f64; 2]>,
    /// ω, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_omega: Option<[f64; 2]>,
    /// φ, rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_phase: Option<[f64; 2]>,
}

impl SignalRanges {
    /// (field name, range) of every field, drawn or not, in a fixed order.
    pub fn fields(&self) -> [(&'static str, Option<[f64; 2]>); 6] {
        let r = [
            self.constant,
            self.exp_amplitude,
            self.exp_rate,
            self.sin_amplitude,
            self.sin_omega,
            self.sin_phase,
        ];
        std::array::from_fn(|i| (SIGNAL_TERMS[i], r[i]))
    }
}
