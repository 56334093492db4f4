//! The catalogue of the laws, for what shows them rather than runs them: which law
//! [`crate::control::build`] gives an agent ([`law_of`]) and which of a law's internals a
//! Foxglove layout plots ([`internals`]). The root crate turns it into the recorder's
//! description of a run's laws (`recorder::laws::Laws`); the recorder does not know the agents.

use plant::bus::{LEADER, VehicleId};
use plant::scenario::{LeaderKind, Scenario};

use crate::control::{aftcc, dftfc, formation, ftcc_itsm, ftcc_smc, leader};

/// The name of the control law agent `id` runs, as [`crate::control::build`] chooses it: the
/// virtual leader's own law for a virtual leader, the formation law (tracking the path with a
/// zero offset) for a `car` leader, `control.law` for a follower.
pub fn law_of(s: &Scenario, id: VehicleId) -> &str {
    match (id == LEADER, s.leader.kind) {
        (true, LeaderKind::Virtual) => leader::NAME,
        (true, LeaderKind::Car) => formation::NAME,
        (false, _) => &s.control.law,
    }
}

/// One plot of a law's internals: a title and its series, (field of a `/plot` car, label); a
/// field is `health` or `diag.<diagnostic name>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InternalsPlot {
    /// The panel's title.
    pub title: &'static str,
    /// (field, label) per car.
    pub series: &'static [(&'static str, &'static str)],
}

const fn plot(
    title: &'static str,
    series: &'static [(&'static str, &'static str)],
) -> InternalsPlot {
    InternalsPlot { title, series }
}

const DFTFC: &[InternalsPlot] = &[
    plot(
        "DFTFC health (1 healthy, 0 excluded)",
        &[("health", "health")],
    ),
    plot("DFTFC residual r (eq. 3.23)", &[("diag.residual", "r")]),
];
const FTCC_SMC: &[InternalsPlot] = &[plot(
    "FTCC sliding surfaces s = e2 + C e1",
    &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
)];
const FTCC_ITSM: &[InternalsPlot] = &[plot(
    "FTCC integral terminal sliding surfaces s (eq. 4.33)",
    &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
)];
const AFTCC: &[InternalsPlot] = &[
    plot(
        "AFTCC sliding surfaces s (eq. 5.13)",
        &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
    ),
    plot(
        "AFTCC adaptive gains σ (eq. 5.17)",
        &[("diag.sigma_v", "σ drive"), ("diag.sigma_w", "σ steering")],
    ),
];
const FORMATION: &[InternalsPlot] = &[plot(
    "Consensus error c [m]",
    &[("diag.cons_along", "along"), ("diag.cons_cross", "across")],
)];

/// The plots of `law`'s internals a layout shows, in order; none for the virtual leader or a
/// law the catalogue does not know.
pub fn internals(law: &str) -> &'static [InternalsPlot] {
    match law {
        dftfc::NAME => DFTFC,
        ftcc_smc::NAME => FTCC_SMC,
        ftcc_itsm::NAME => FTCC_ITSM,
        aftcc::NAME => AFTCC,
        formation::NAME => FORMATION,
        _ => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `diag.` field a plot names is one of its law's diagnostics.
    #[test]
    fn plots_name_diagnostics_the_law_has() {
        for law in crate::control::KNOWN_LAWS {
            let names = crate::control::diagnostic_names(law);
            for p in internals(law) {
                for (field, _) in p.series {
                    if let Some(d) = field.strip_prefix("diag.") {
                        assert!(names.contains(&d), "{law}: {d} in {names:?}");
                    }
                }
            }
        }
    }
}
