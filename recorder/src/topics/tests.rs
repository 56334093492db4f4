use super::*;
use crate::proto;

#[test]
fn topics_round_trip() {
    assert_eq!(Topic::parse(&state("L")), Topic::State("L"));
    assert_eq!(Topic::parse(&reference("2")), Topic::Reference("2"));
    assert_eq!(Topic::parse(&diagnostics("12")), Topic::Diagnostics("12"));
    assert_eq!(Topic::parse(&error("1")), Topic::Error("1"));
    assert_eq!(Topic::parse(&link("L", "3")), Topic::Link("L_3"));
    assert_eq!(Topic::parse("/events"), Topic::Events);
    assert_eq!(Topic::parse("/events/structured"), Topic::EventsStructured);
    assert_eq!(Topic::parse("/formation/assignment"), Topic::Assignment);
    assert_eq!(Topic::parse("/x"), Topic::Other);
}

#[test]
fn diag_keys_are_unique_and_avoid_fixed_fields() {
    let names: Vec<String> = ["health", "s_v", "s_v", "d3"].map(String::from).to_vec();
    let keys = diag_keys(&names);
    assert_eq!(&keys[..4], ["diag_health", "s_v", "diag_s_v", "d3"]);
    assert_eq!(keys.len(), plant::bus::MAX_DIAG);
    let set: std::collections::BTreeSet<_> = keys.iter().collect();
    assert_eq!(set.len(), keys.len());
    assert!(keys.iter().all(|k| !DIAG_FIXED.contains(&k.as_str())));
}

#[test]
fn json_schemas_are_json() {
    for s in [
        event_schema(),
        assignment_schema(),
        plot_schema(&["s".into()]),
    ] {
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert!(v["title"].as_str().unwrap().starts_with("fleet."));
    }
}

#[test]
fn per_tick_messages_round_trip_through_protobuf() {
    let s = StateMsg {
        t: 1.0,
        x: -0.5,
        y: f64::NAN,
        phi: 3.0,
        psi: -0.1,
        v: 1.2,
        w: f64::INFINITY,
        tau_cmd: [0.1, -0.2],
        tau_applied: [0.0, -0.2],
        disturbance: [0.0, 0.0],
        alive: false,
        deadline_missed: true,
    };
    let mut buf = Vec::new();
    s.encode(&mut buf);
    let back = StateMsg::decode(&buf, &Layout::native(&proto::STATE)).unwrap();
    assert!(back.y.is_nan());
    assert_eq!(
        (back.x, back.w, back.tau_cmd, back.alive),
        (s.x, s.w, s.tau_cmd, false)
    );
    assert!(back.deadline_missed);

    let k = Kinematics {
        x: 1.0,
        y: 2.0,
        phi: 0.5,
        v: 1.1,
        w: 0.0,
    };
    let l = LinkMsg {
        t: 2.0,
        delta: 0.45,
        delta_mean: 0.5,
        faded: true,
        valid: true,
        sent: k,
        received: Kinematics { x: 0.45, ..k },
    };
    buf.clear();
    l.encode(&mut buf);
    assert_eq!(
        LinkMsg::decode(&buf, &Layout::native(&proto::LINK)).unwrap(),
        l
    );
}

#[test]
fn a_log_is_read_by_its_own_numbering() {
    // A schema that numbers `heading` 1 and `t` 4 (a reordered table of another build).
    let numbers = std::collections::HashMap::from([
        ("heading".to_string(), 1),
        ("x".to_string(), 2),
        ("y".to_string(), 3),
        ("t".to_string(), 4),
    ]);
    let mut buf = Vec::new();
    ReferenceMsg {
        t: 9.0,
        x: 1.0,
        y: 2.0,
        heading: 0.25,
    }
    .encode(&mut buf);
    let back = ReferenceMsg::decode(&buf, &Layout::of(&proto::REFERENCE, &numbers)).unwrap();
    assert_eq!((back.t, back.heading), (0.25, 9.0));
}

#[test]
fn diagnostics_keep_their_names_and_order() {
    let d = DiagnosticsMsg {
        t: 0.5,
        health: 1.0,
        fault_estimate: [0.0, 0.1],
        slot: -1,
        tau: [1.0, -1.0],
        motors_on: true,
        values: vec![("s".into(), 3.0), ("a".into(), 4.0)],
    };
    let mut buf = Vec::new();
    d.encode(&mut buf);
    let (name, data) = proto::diagnostics_schema("x", &["s".into(), "a".into()]);
    let numbers = proto::field_numbers(&name, &data).unwrap();
    let back = DiagnosticsMsg::decode(&buf, &numbers).unwrap();
    assert_eq!(back, d);
    assert_eq!(back.get("a"), Some(4.0));
}
