//! One test kit for every law's closed-loop tests: the plant's own [`Sim`] (its RK4, actuators,
//! faults and keyed measurement noise, as the scenario says) in a loop with the laws, either
//! every vehicle as its agent process runs it ([`run_fleet`]: [`Agent`], clean links, one tick
//! of delay) or one law alone against the virtual leader ([`run_follower`]).

use plant::bus::{AgentOutput, Broadcast, Event, LEADER, LinkSample, TruthState};
use plant::{Scenario, Sim};

use crate::control::{Input, Law, Neighbour, Output};
use crate::runtime::Agent;

/// One tick of [`run_fleet`].
pub struct Tick<'a> {
    /// k.
    pub k: u64,
    /// t_k, s.
    pub t: f64,
    /// Each vehicle's output at tick k, by id (the leader's at 0).
    pub outputs: &'a [AgentOutput],
    /// The truth at t_k (with the commands of the coming step), by id.
    pub truth: &'a [TruthState],
    /// The events of the tick: the agents', then the plant's for [t_k, t_{k+1}).
    pub events: &'a [Event],
}

/// Runs every vehicle of `s` for its duration as the agent processes would (each its
/// [`Agent`]: the law of `control.law`, the leader's broadcast, what it heard one tick before)
/// over clean links, on the plant's physics; `observe` sees each tick.
pub fn run_fleet(s: &Scenario, mut observe: impl FnMut(&Tick)) {
    let mut sim = Sim::new(s);
    let mut agents: Vec<Agent> = s
        .vehicle_ids()
        .into_iter()
        .map(|id| Agent::new(s, id).expect("builds"))
        .collect();
    let links = s.links();
    for k in 0..s.ticks() {
        let meas = sim.measurements();
        let mut outputs = Vec::with_capacity(agents.len());
        let mut events = Vec::new();
        for (id, a) in agents.iter_mut().enumerate() {
            let (o, ev, _) = a.step(k, meas[id]);
            assert!(
                o.tau.iter().all(|x| x.is_finite()),
                "vehicle {id}: non-finite torque at tick {k}"
            );
            if sim.simulated(id as u32) {
                sim.set_command(id as u32, o.tau, o.motors_on != 0);
            }
            events.extend(ev);
            outputs.push(o);
        }
        let samples: Vec<LinkSample> = links
            .iter()
            .map(|&(from, to)| LinkSample {
                from,
                to,
                valid: 1,
                delta: 1.0,
                delta_mean: 1.0,
                sent: outputs[from as usize].state,
                received: outputs[from as usize].state,
                ..Default::default()
            })
            .collect();
        for a in agents.iter_mut() {
            a.hear(k, &samples);
        }
        let truth = sim.truth();
        events.extend(sim.step());
        observe(&Tick {
            k,
            t: k as f64 * s.timing.control_period_s,
            outputs: &outputs,
            truth: &truth,
            events: &events,
        });
    }
}

/// Every event of a [`run_fleet`] of `s`.
pub fn fleet_events(s: &Scenario) -> Vec<Event> {
    let mut all = Vec::new();
    run_fleet(s, |tick| all.extend_from_slice(tick.events));
    all
}

/// Runs `law` as follower 1 of `s` for its duration, hearing only the (virtual) leader, on the
/// plant's physics; `observe(t, output, truth)` each tick.
pub fn run_follower(
    s: &Scenario,
    law: &mut dyn Law,
    mut observe: impl FnMut(f64, &Output, &TruthState),
) {
    let mut sim = Sim::new(s);
    let leader = Neighbour {
        id: LEADER,
        weight: 1.0,
        state: Broadcast::default(),
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0; 2],
    };
    for k in 0..s.ticks() {
        let t = k as f64 * s.timing.control_period_s;
        let meas = sim.measurements()[1];
        let input = Input {
            t,
            dt: s.timing.control_period_s,
            me: 1,
            offset: [0.0; 2],
            meas,
            leader: Some(&leader),
            neighbours: &[],
        };
        let out = law.step(&input).unwrap();
        assert!(
            out.tau.iter().all(|x| x.is_finite()),
            "non-finite torque at t = {t}"
        );
        sim.set_command(1, out.tau, true);
        observe(t, &out, &sim.truth()[1]);
        sim.step();
    }
}

/// The chapter 4 path (eq. 4.45 at u = 0.5t + 3π/2) and car, one follower pinned to the leader
/// with offset 0, starting `start` = (along, left, heading°) off its slot, running `law`; `extra`
/// is appended (gains, faults, noise, …).
pub fn ch4_scenario(law: &str, start: [f64; 3], extra: &str) -> Scenario {
    let (x, y) = (
        start[0] * 26.57f64.to_radians().cos() - start[1] * 26.57f64.to_radians().sin(),
        start[0] * 26.57f64.to_radians().sin() + start[1] * 26.57f64.to_radians().cos(),
    );
    let text = format!(
        r#"
        name = "ch4-unit"
        duration_s = 12.0
        [vehicle]
        tau_max = [5.0, 0.5]
        psi_max = 1.2
        [leader]
        path = {{ kind = "lissajous", amplitude = [1.0, 1.0], omega = [-1.0, 0.5], phase = [3.141592653589793, 4.71238898038469] }}
        [[followers]]
        id = 1
        initial = {{ x = {x}, y = {y}, phi_deg = {}, v = 1.118 }}
        [control]
        law = "{law}"
        {extra}
        "#,
        26.57 + start[2]
    );
    let s = Scenario::parse(&text, std::path::Path::new("unit.toml")).expect("parses");
    s.validate(std::path::Path::new("unit.toml"))
        .expect("valid");
    s
}

/// The diagnostic `name` of a law whose names are `names`.
pub fn diag(out: &Output, names: &[&str], name: &str) -> f64 {
    out.diag[names
        .iter()
        .position(|n| *n == name)
        .expect("a diagnostic of the law")]
}
