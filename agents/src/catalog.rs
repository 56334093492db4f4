//! The catalogue of the laws, for what shows them rather than runs them: which law
//! [`crate::control::build`] gives an agent ([`law_of`]) and which of a law's internals a
//! Foxglove layout plots ([`internals`]), from the registry ([`crate::control::registry`]).
//! The root crate turns it into the recorder's description of a run's laws
//! (`recorder::laws::Laws`); the recorder does not know the agents.

use std::borrow::Cow;

use plant::bus::{LEADER, VehicleId};
use plant::scenario::{LeaderKind, Scenario};

use crate::control::{InternalsPlot, formation, leader, registry};

/// The name of the control law agent `id` runs, as [`crate::control::build`] chooses it: the
/// virtual leader's own law for a virtual leader, the formation law (tracking the path with a
/// zero offset) for a `car` leader, its own `[control]` for a follower
/// ([`Scenario::control_of`]).
pub fn law_of(s: &Scenario, id: VehicleId) -> Cow<'_, str> {
    match (id == LEADER, s.leader.kind) {
        (true, LeaderKind::Virtual) => Cow::Borrowed(leader::NAME),
        (true, LeaderKind::Car) => Cow::Borrowed(formation::NAME),
        (false, _) => match s.vehicle_law.iter().find(|v| v.vehicle == id) {
            Some(v) => Cow::Borrowed(v.law.as_str()),
            None => Cow::Borrowed(s.control.law.as_str()),
        },
    }
}

/// The plots of `law`'s internals a layout shows, in order; none for the virtual leader or a
/// law the registry does not have.
pub fn internals(law: &str) -> &'static [InternalsPlot] {
    registry::find(law).map_or(&[], |l| l.plots)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `diag.` field a plot names is one of its law's diagnostics.
    #[test]
    fn plots_name_diagnostics_the_law_has() {
        for law in registry::all() {
            for p in law.plots {
                for (field, _) in p.series {
                    if let Some(d) = field.strip_prefix("diag.") {
                        assert!(law.diagnostics.contains(&d), "{}: {d}", law.name);
                    }
                }
            }
        }
    }
}
