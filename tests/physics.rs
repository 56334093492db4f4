//! The log's ground truth obeys the car's kinematics (eq. 2.2), and the in-process twin of a run
//! gives the same numbers as the processes.

use crate::util::{TempDir, fleet_ok};

#[test]
fn logged_truth_obeys_the_kinematics_of_eq_2_2() {
    let dir = TempDir::new("kinematics");
    fleet_ok(&dir.0, &["run", "--duration", "4", "--out", "k.mcap"]);
    let l = plant::VehicleParams::default().l;
    let log = crate::util::load_log(&dir.path("k.mcap"));
    for id in ["1", "2"] {
        let s = &log.states[id];
        assert!(s.len() > 3000, "{} states", s.len());
        let (mut lateral, mut yaw) = (0.0f64, 0.0f64);
        for w in s.windows(3) {
            let (a, b, c) = (&w[0].data, &w[1].data, &w[2].data);
            let h = c.t - a.t;
            let (xd, yd, phid) = ((c.x - a.x) / h, (c.y - a.y) / h, (c.phi - a.phi) / h);
            // No side slip: ẋ sin φ − ẏ cos φ = 0, and the speed along the heading is v.
            lateral = lateral.max((xd * b.phi.sin() - yd * b.phi.cos()).abs());
            assert!(
                (xd * b.phi.cos() + yd * b.phi.sin() - b.v).abs() < 1e-3,
                "speed at t = {}",
                b.t
            );
            // φ̇ = v tan ψ / L.
            yaw = yaw.max((phid - b.v * b.psi.tan() / l).abs());
        }
        assert!(lateral < 1e-4, "car {id}: side slip {lateral} m/s");
        assert!(yaw < 1e-3, "car {id}: yaw-rate mismatch {yaw} rad/s");
    }
}

#[test]
fn the_in_process_twin_gives_the_same_numbers_as_the_processes() {
    let dir = TempDir::new("twin");
    let text =
        std::fs::read_to_string(crate::util::root().join("scenarios/ch3-formation.toml")).unwrap();
    let mut s = plant::Scenario::parse(&text, std::path::Path::new("ch3-formation.toml")).unwrap();
    s.duration_s = 12.0;
    let twin = fleet::inprocess::simulate(&s, |_| {}).unwrap();
    fleet_ok(&dir.0, &["run", "--duration", "12", "--out", "twin.mcap"]);
    let log = crate::util::load_log(&dir.path("twin.mcap"));
    for id in [1u32, 2] {
        let from_log = log
            .rms_error(&id.to_string(), s.expect.settle_s, s.duration_s)
            .expect("errors in the log");
        let direct = twin.rms(id);
        assert!(
            (from_log - direct).abs() < 1e-9 + 1e-6 * direct,
            "follower {id}: processes {from_log} m, in-process {direct} m"
        );
    }
}
