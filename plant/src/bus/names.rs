//! Service names and vehicle names. Service names come only from these functions.

use super::{LEADER, VehicleId};

/// `L` for the leader, the number for a follower: the thesis' names, used in topics, events,
/// reports and process command lines.
pub fn vehicle_name(id: VehicleId) -> String {
    if id == LEADER {
        "L".into()
    } else {
        id.to_string()
    }
}

/// The inverse of [`vehicle_name`]; accepts `L`/`l`/`0` for the leader.
pub fn parse_vehicle(s: &str) -> Option<VehicleId> {
    match s {
        "L" | "l" | "leader" => Some(LEADER),
        _ => s.parse().ok(),
    }
}

/// The iceoryx2 node name of vehicle `id`'s agent (`agent-L`, `agent-3`): what the bus's
/// liveness ([`super::Bus::node_alive`]) is asked about.
pub fn agent_node(id: VehicleId) -> String {
    format!("agent-{}", vehicle_name(id))
}

pub(crate) const MEASUREMENTS: &str = "fleet/plant/measurements";
pub(crate) const TRUTH: &str = "fleet/plant/truth";
pub(crate) const AGENT_OUTPUT: &str = "fleet/agents/output";
pub(crate) const LINKS: &str = "fleet/channel/links";
pub(crate) const DELIVERED: &str = "fleet/channel/delivered";
pub(crate) const EVENTS: &str = "fleet/events";
pub(crate) const ASSIGNMENT: &str = "fleet/formation/assignment";
