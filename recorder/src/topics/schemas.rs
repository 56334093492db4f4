//! The JSON schemas of the fleet's JSON topics (events, re-assignments, `/plot`) and their names.

use serde_json::json;

const NUM: &str = "number";

fn props(fields: &[(&str, serde_json::Value)]) -> serde_json::Value {
    serde_json::Value::Object(
        fields
            .iter()
            .map(|(k, v)| ((*k).to_string(), v.clone()))
            .collect(),
    )
}

fn num(desc: &str) -> serde_json::Value {
    json!({"type": NUM, "description": desc})
}

fn object(
    title: &str,
    description: &str,
    fields: &[(&str, serde_json::Value)],
    required: &[&str],
) -> String {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": props(fields),
        "required": required,
    })
    .to_string()
}

/// Names of the fleet's JSON schemas. Protobuf schemas are named by their message
/// (`fleet.VehicleState`, …, [`crate::proto::diagnostics_name`]).
pub mod schema_name {
    /// [`crate::topics::EventMsg`].
    pub const EVENT: &str = "fleet.Event";
    /// [`crate::topics::AssignmentMsg`].
    pub const ASSIGNMENT: &str = "fleet.Assignment";
    /// [`crate::topics::PlotMsg`].
    pub const PLOT: &str = "fleet.Plot";
}

/// JSON schema of [`crate::topics::PlotMsg`] for a log whose laws have these diagnostic keys.
pub fn plot_schema(diag_keys: &[String]) -> String {
    let inputs = |desc: &str| {
        json!({"type": "object", "description": desc,
               "properties": {"drive": num("drive, N·m"), "steering": num("steering, N·m")},
               "required": ["drive", "steering"]})
    };
    let diag: Vec<(&str, serde_json::Value)> = diag_keys
        .iter()
        .map(|k| (k.as_str(), num("see the law's docs")))
        .collect();
    let car = json!({
        "type": "object",
        "properties": {
            "id": {"type": "string", "description": "vehicle: L, 1, 2, …"},
            "error": num("distance from its reference, m"),
            "health": num("1 healthy, (0, 1) partial fault, 0 excluded"),
            "fault_estimate": inputs("its estimate of its additive actuator fault"),
            "fault": inputs("the fault as injected, tau - tau_N = -gamma tau_N + theta (ground truth)"),
            "diag": {"type": "object", "properties": props(&diag), "description": "the law's internals"},
        },
        "required": ["id", "health", "fault_estimate", "diag"],
    });
    let link = json!({
        "type": "object",
        "properties": {
            "link": {"type": "string", "description": "<from>_<to>"},
            "delta": num("delta_ji applied"),
            "delta_mean": num("delta*, the mean the receiver knows"),
        },
        "required": ["link", "delta", "delta_mean"],
    });
    object(
        schema_name::PLOT,
        "What a layout plots, decimated: every car and link",
        &[
            ("t", num("t_k, s")),
            ("cars", json!({"type": "array", "items": car})),
            ("links", json!({"type": "array", "items": link})),
        ],
        &["t", "cars", "links"],
    )
}

/// JSON schema of [`Point2`].
fn point_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"x": num("x, m"), "y": num("y, m")}, "required": ["x", "y"]})
}

/// JSON schema of [`crate::topics::AssignmentMsg`].
pub fn assignment_schema() -> String {
    let points =
        |desc: &str| json!({"type": "array", "items": point_schema(), "description": desc});
    let fields = [
        ("t", num("when it was solved, s")),
        (
            "tick",
            json!({"type": "integer", "minimum": 0, "description": "tick k"}),
        ),
        (
            "solver",
            json!({"type": "string", "description": "the car that solved it (1, 2, …)"}),
        ),
        (
            "vehicles",
            json!({"type": "array", "items": {"type": "string"}, "description": "the healthy cars, by id"}),
        ),
        (
            "positions",
            points(
                "p_i: each listed car's (x, y) as broadcast one control period before t, m, world frame",
            ),
        ),
        (
            "offsets",
            points("S*: the pattern's slot offsets, x ahead and y left of the virtual vehicle, m"),
        ),
        (
            "slots",
            points("p_j^v: the slots placed at the virtual vehicle (eq. 3.49), m, world frame"),
        ),
        (
            "assigned_slot",
            json!({"type": "array", "items": {"type": "integer", "minimum": 0},
                   "description": "index into slots of each listed car"}),
        ),
        (
            "cost",
            num("Σ ‖p_i − p_σ(i)^v‖² at the optimum (eq. 3.50), m²"),
        ),
    ];
    let req: Vec<&str> = fields.iter().map(|f| f.0).collect();
    object(
        schema_name::ASSIGNMENT,
        "A formation re-assignment as one car solved it",
        &fields,
        &req,
    )
}

/// JSON schema of [`crate::topics::EventMsg`].
pub fn event_schema() -> String {
    // Optional fields are left out of the message when empty (and so out of `required`).
    let opt = |desc: &str| json!({"type": "string", "description": desc});
    let fields = [
        ("t", num("simulation time, s")),
        (
            "tick",
            json!({"type": "integer", "minimum": 0, "description": "tick k"}),
        ),
        (
            "kind",
            json!({"type": "string", "description": "start, end, fault_onset, fault_end, detected, classified, accommodated, excluded, reassigned, deadline_missed, process_died, fading_onset, warning, recovered, unknown"}),
        ),
        (
            "role",
            json!({"type": "string", "description": "sender: launcher, plant, channel, recorder, agent"}),
        ),
        (
            "source",
            opt("the sending agent's vehicle (L, 1, …), absent for other senders"),
        ),
        ("vehicle", opt("the vehicle it concerns")),
        (
            "channel",
            opt("the actuator input it concerns: drive or steering"),
        ),
        (
            "value",
            num("a value that goes with it (fault size, estimate, cost, …)"),
        ),
        (
            "message",
            json!({"type": "string", "description": "the text"}),
        ),
    ];
    let req: Vec<&str> = fields
        .iter()
        .map(|f| f.0)
        .filter(|k| !["source", "vehicle", "channel"].contains(k))
        .collect();
    object(
        schema_name::EVENT,
        "A fleet event with its fields",
        &fields,
        &req,
    )
}
