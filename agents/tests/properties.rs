//! Property tests of the control laws: under any bounded input a law answers with a
//! finite torque within its saturation limits and finite internals — whatever the noise, the
//! fading, or a neighbour that is stale, dead or never heard. A NaN that escapes a law reaches
//! the plant's integrator and the log; an unbounded torque is a command no motor can follow.
//!
//! Each case builds one follower's controller from a bundled scenario (every law the scenarios
//! use, nominal and `--baseline`), exactly as the agent process does ([`Agent`]), and drives it
//! through [`Agent::hear`] / [`Agent::step`] for a few thousand ticks with inputs drawn from a
//! small deterministic generator seeded by proptest: measurements anywhere within ±20 m, headings
//! over several laps, speeds ±5 m/s, steering within its stop; neighbours' broadcasts within the
//! same bounds, faded by any δ in (0, 1] against any δ* in (0, 1], fresh, stale for a while, or
//! never heard, healthy, partial or dead. Each quantity is redrawn with a per-case probability
//! per tick, so a case is anything from white noise to long constant stretches that let
//! integrators, observers and adaptive gains build up.
//!
//! Also: every number of `[control.gains]` in every bundled scenario, and every gain every law
//! reads (defaults included, [`control::gain_keys`]), in turn NaN, +inf or −inf, is refused by
//! [`control::validate`], naming the gain (the scenario's own numbers are
//! `plant/tests/properties.rs`' business).
//!
//! Failure persistence is off: a case found becomes a named test here, not a regression file.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use agents::control;
use agents::runtime::Agent;
use plant::Scenario;
use plant::bus::{Broadcast, LEADER, LinkSample, Measured, VehicleId};
use proptest::prelude::*;
use proptest::sample::Index;

/// Every bundled scenario, parsed and validated, with its file name.
fn bundled() -> &'static [(String, Scenario)] {
    static FILES: std::sync::OnceLock<Vec<(String, Scenario)>> = std::sync::OnceLock::new();
    FILES.get_or_init(|| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut v: Vec<(String, Scenario)> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
                (p.file_name().unwrap().to_string_lossy().into_owned(), s)
            })
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        let laws: std::collections::BTreeSet<&str> =
            v.iter().map(|(_, s)| s.control.law.as_str()).collect();
        assert_eq!(
            laws.len(),
            control::registry::all().count(),
            "some law has no bundled scenario: {laws:?}"
        );
        v
    })
}

/// The per-tick inputs come from one keyed stream of the case's seed ([`plant::keyed`]), so a
/// case is one seed, cheap to shrink.
struct Rng(rand::rngs::Xoshiro256PlusPlus);

impl Rng {
    /// Domain of the property tests' streams ("agents/p").
    const DOMAIN: u64 = 0x6167_656e_7473_2f70;

    fn new(seed: u64) -> Self {
        Self(plant::keyed::stream(seed, Self::DOMAIN, &[]))
    }
    fn next(&mut self) -> u64 {
        rand::Rng::next_u64(&mut self.0)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    /// In (0, 1], often tiny: fading gains and the δ* a receiver divides by.
    fn delta(&mut self) -> f64 {
        match self.next() % 4 {
            0 => 1.0,
            1 => 10f64.powf(-6.0 * self.unit()).max(1e-6),
            _ => 1.0 - self.unit(),
        }
    }
}

/// A value redrawn from `draw` with probability `p` per tick, else held.
fn hold(rng: &mut Rng, p: f64, v: &mut f64, draw: impl FnOnce(&mut Rng) -> f64) {
    if rng.chance(p) {
        *v = draw(rng);
    }
}

/// A bounded broadcast, as a neighbour could send it.
fn broadcast(rng: &mut Rng, p: f64, b: &mut Broadcast, psi_max: f64, n: usize) {
    hold(rng, p, &mut b.x, |r| r.range(-20.0, 20.0));
    hold(rng, p, &mut b.y, |r| r.range(-20.0, 20.0));
    hold(rng, p, &mut b.phi, |r| r.range(-6.0 * PI, 6.0 * PI));
    hold(rng, p, &mut b.psi, |r| r.range(-psi_max, psi_max));
    hold(rng, p, &mut b.v, |r| r.range(-5.0, 5.0));
    hold(rng, p, &mut b.w, |r| r.range(-10.0, 10.0));
    for j in 0..2 {
        hold(rng, p, &mut b.vel[j], |r| r.range(-5.0, 5.0));
        hold(rng, p, &mut b.acc[j], |r| r.range(-50.0, 50.0));
        hold(rng, p, &mut b.fault_estimate[j], |r| r.range(-1.0, 1.0));
    }
    if rng.chance(p) {
        b.health = match rng.next() % 4 {
            0 => 0.0,
            1 => rng.unit(),
            _ => 1.0,
        };
        b.slot = (rng.next() % (n as u64 + 1)) as i32 - 1;
        b.team = 1 + (rng.next() % n as u64) as u32;
    }
}

/// How one link behaves during a case.
struct LinkState {
    from: VehicleId,
    /// Probability that the sender is heard at a tick (0: never heard at all).
    p_heard: f64,
    sent: Broadcast,
    delta_mean: f64,
}

/// Drive vehicle `me` of `s` for `ticks` ticks from tick `k0` with inputs from `seed`; panics
/// (proptest reports the case) at the first non-finite or out-of-range output.
fn drive(s: &Scenario, me: VehicleId, seed: u64, k0: u64, ticks: u64) -> Result<(), TestCaseError> {
    let mut rng = Rng::new(seed);
    let mut agent = Agent::new(s, me).expect("a bundled scenario builds");
    let v = &s.vehicle;
    let n = s.n_followers();
    // Per-case redraw probabilities: white noise (1) to nearly constant (10⁻³).
    let p_meas = 10f64.powf(-3.0 * rng.unit());
    let p_nb = 10f64.powf(-3.0 * rng.unit());
    let mut links: Vec<LinkState> = s
        .links()
        .into_iter()
        .filter(|&(_, to)| to == me)
        .map(|(from, _)| LinkState {
            from,
            p_heard: match rng.next() % 5 {
                0 => 0.0,
                1 => rng.unit(),
                _ => 1.0,
            },
            sent: Broadcast {
                health: 1.0,
                team: n as u32,
                ..Default::default()
            },
            delta_mean: if from == LEADER { 1.0 } else { rng.delta() },
        })
        .collect();
    let mut m = Measured {
        vehicle: me,
        motors_on: 1,
        ..Default::default()
    };
    // One case in three tracks: the car is where its law last said it should be, give or take
    // 0.1 mm to 1 m, so the small-error branches (surfaces near zero, fractional powers of tiny
    // numbers, unsaturated torques) are visited too, not only the saturated ones.
    let track = rng
        .chance(1.0 / 3.0)
        .then(|| 10f64.powf(rng.range(-4.0, 0.0)));
    let mut reference = [0.0; 3];
    let tm = v.tau_max;
    for k in k0..k0 + ticks {
        if let Some(e) = track {
            m.x = reference[0] + rng.range(-e, e);
            m.y = reference[1] + rng.range(-e, e);
            m.phi = reference[2] + rng.range(-e, e);
        } else {
            hold(&mut rng, p_meas, &mut m.x, |r| r.range(-20.0, 20.0));
            hold(&mut rng, p_meas, &mut m.y, |r| r.range(-20.0, 20.0));
            hold(&mut rng, p_meas, &mut m.phi, |r| {
                r.range(-6.0 * PI, 6.0 * PI)
            });
        }
        hold(&mut rng, p_meas, &mut m.psi, |r| {
            r.range(-v.psi_max, v.psi_max)
        });
        hold(&mut rng, p_meas, &mut m.v, |r| r.range(-5.0, 5.0));
        hold(&mut rng, p_meas, &mut m.w, |r| r.range(-10.0, 10.0));
        if rng.chance(p_meas * 0.01) {
            m.motors_on = 1 - m.motors_on;
        }
        let mut samples = Vec::new();
        for l in links.iter_mut() {
            broadcast(&mut rng, p_nb, &mut l.sent, v.psi_max, n);
            if l.p_heard > 0.0 && rng.chance(l.p_heard) {
                let follower_link = l.from != LEADER;
                let delta = if follower_link { rng.delta() } else { 1.0 };
                samples.push(LinkSample {
                    from: l.from,
                    to: me,
                    faded: u32::from(follower_link && delta < 1.0),
                    valid: 1,
                    delta,
                    delta_mean: l.delta_mean,
                    sent: l.sent,
                    received: l.sent.faded(delta),
                });
            }
        }
        if k > 0 {
            agent.hear(k - 1, &samples);
        }
        let (out, events, assignment) = agent.step(k, m);
        let ctx = || format!("{} vehicle {me} tick {k} (seed {seed:#x}, k0 {k0})", s.name);
        prop_assert!(
            out.tau.iter().all(|x| x.is_finite()),
            "{}: tau {:?}",
            ctx(),
            out.tau
        );
        prop_assert!(
            out.tau[0].abs() <= tm[0] && out.tau[1].abs() <= tm[1],
            "{}: tau {:?} beyond ±{:?}",
            ctx(),
            out.tau,
            tm
        );
        let names = control::diagnostic_names(agent.law_name());
        for (i, d) in out.diag.iter().enumerate() {
            prop_assert!(
                d.is_finite(),
                "{}: diag[{i}] {} = {d}",
                ctx(),
                names.get(i).unwrap_or(&"?")
            );
        }
        prop_assert!(
            out.reference.iter().all(|x| x.is_finite()),
            "{}: reference {:?}",
            ctx(),
            out.reference
        );
        reference = out.reference;
        let b = &out.state;
        prop_assert!(
            [b.health, b.fault_estimate[0], b.fault_estimate[1]]
                .iter()
                .all(|x| x.is_finite()),
            "{}: broadcast {b:?}",
            ctx()
        );
        for e in &events {
            prop_assert!(e.value.is_finite(), "{}: event {e:?}", ctx());
        }
        if let Some(a) = assignment {
            prop_assert!(a.cost.is_finite(), "{}: assignment cost {}", ctx(), a.cost);
        }
    }
    Ok(())
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(2000))]

    /// Any follower of any bundled scenario, nominal or `--baseline`, from any tick of its run.
    #[test]
    fn every_law_stays_finite_and_saturated_under_bounded_inputs(
        file in any::<Index>(),
        vehicle in any::<Index>(),
        baseline in any::<bool>(),
        start in any::<Index>(),
        seed in any::<u64>(),
    ) {
        let files = bundled();
        let (_, s) = &files[file.index(files.len())];
        let mut s = s.clone();
        s.control.baseline = baseline;
        let me = s.followers[vehicle.index(s.n_followers())].id;
        let k0 = start.index(s.ticks() as usize) as u64;
        drive(&s, me, seed, k0, 2000)?;
    }
}

/// A long run of each law from t = 0, so slow integrators and adaptive gains have time to grow.
#[test]
fn every_law_stays_finite_over_a_long_run() {
    for (name, s) in bundled() {
        for (i, seed) in [(0, 0x5eed_u64), (1, 0xfade)] {
            let me = s.followers[i % s.n_followers()].id;
            drive(s, me, seed, 0, 50_000).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn numbers(v: &toml::Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path.clone()),
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                numbers(x, path, out);
                path.pop();
            }
        }
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(Seg::Key(k.clone()));
                numbers(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at_mut<'a>(v: &'a mut toml::Value, path: &[Seg]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, seg| match seg {
        Seg::Key(k) => &mut v.as_table_mut().unwrap()[k],
        Seg::Index(i) => &mut v.as_array_mut().unwrap()[*i],
    })
}

/// Every number of every bundled `[control.gains]`, in turn NaN, +inf and −inf, is refused by
/// name before any process starts. (Defaults cannot be non-finite; only what a file says.)
#[test]
fn every_non_finite_gain_is_refused_by_name() {
    let mut tried = 0;
    let mut failures = Vec::new();
    for (name, s) in bundled() {
        let gains = toml::Value::Table(s.control.gains.clone());
        let mut paths = Vec::new();
        numbers(&gains, &mut Vec::new(), &mut paths);
        for path in &paths {
            let Some(Seg::Key(key)) = path.first() else {
                unreachable!("gains is a table")
            };
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut g = gains.clone();
                *at_mut(&mut g, path) = toml::Value::Float(bad);
                let mut t = s.clone();
                t.control.gains = g.as_table().unwrap().clone();
                tried += 1;
                match control::validate(&t) {
                    Ok(_) => failures.push(format!("{name}: {key} = {bad}: accepted")),
                    Err(e) => {
                        let text = e.to_string();
                        if !text.contains(key.as_str()) {
                            failures.push(format!("{name}: {key} = {bad}: refused as {text}"));
                        }
                    }
                }
                // A law is only ever built from validated gains, but building from bad ones must
                // still answer rather than panic.
                for f in &t.followers {
                    let _ = control::build(&t, f.id);
                }
            }
        }
    }
    assert!(tried > 30, "only {tried} gains tried");
    assert!(
        failures.is_empty(),
        "{} of {tried} non-finite gains not refused by name:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Every gain every law reads — its defaults included, not only what a bundled file writes
/// ([`control::gain_keys`]) — set to NaN, +inf and −inf, and for a two-channel gain each channel
/// in turn NaN or ±inf beside a legal other one, is refused naming `control.gains.<key>`, on a
/// bundled scenario of that law.
#[test]
fn every_gain_of_every_law_refuses_non_finite_values() {
    let mut tried = 0;
    let mut failures = Vec::new();
    for law in control::registry::names() {
        let (name, s) = bundled()
            .iter()
            .find(|(_, s)| s.control.law == *law)
            .expect("a bundled scenario per law");
        let keys = control::gain_keys(law);
        assert!(keys.len() >= 10, "{law}: {} keys", keys.len());
        for g in &keys {
            let mut values: Vec<toml::Value> = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
                .map(toml::Value::Float)
                .to_vec();
            if g.channels() == 2 {
                let other = |j: usize| {
                    g.default
                        .as_ref()
                        .and_then(|d| d.as_array()?.get(j).cloned())
                        .unwrap_or(toml::Value::Float(1.0))
                };
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let bad = toml::Value::Float(bad);
                    values.push(toml::Value::Array(vec![bad.clone(), other(1)]));
                    values.push(toml::Value::Array(vec![other(0), bad]));
                }
            }
            for v in values {
                let mut t = s.clone();
                t.control.gains.insert(g.key.to_string(), v.clone());
                tried += 1;
                let named = format!("control.gains.{}", g.key);
                match control::validate(&t) {
                    Ok(_) => failures.push(format!("{name}: {} = {v}: accepted", g.key)),
                    Err(e) if !e.to_string().contains(&named) => {
                        failures.push(format!("{name}: {} = {v}: refused as {e}", g.key))
                    }
                    Err(_) => {}
                }
                for f in &t.followers {
                    assert!(control::build(&t, f.id).is_err(), "{name}: {} = {v}", g.key);
                }
            }
        }
    }
    assert!(tried > 500, "only {tried} settings tried");
    assert!(
        failures.is_empty(),
        "{} of {tried} non-finite gains not refused by name:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The scenario files this test reads are the ones the binary bundles.
#[test]
fn reads_the_bundled_scenarios() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    assert!(dir.join("ch3-formation.toml").exists());
    assert!(bundled().len() >= 8);
}

/// A car reads its links out of the channel's whole slice by their places in it (the slice
/// follows `Scenario::links`); given the same samples in another order, or only its own, it
/// must see exactly the same thing. Every bundled scenario, every car, 40 ticks of random
/// broadcasts with silent links among them.
#[test]
fn a_car_hears_the_same_from_the_whole_slice_as_from_its_own_links() {
    for (file, s) in bundled() {
        let all = s.links();
        let n = s.n_followers();
        let mut rng = Rng::new(0x5eed ^ all.len() as u64);
        let cars: Vec<VehicleId> = std::iter::once(LEADER)
            .chain(s.followers.iter().map(|f| f.id))
            .collect();
        for &me in &cars {
            let mut whole = Agent::new(s, me).unwrap();
            let mut shuffled = Agent::new(s, me).unwrap();
            let mut own = Agent::new(s, me).unwrap();
            let mut sent = vec![Broadcast::default(); all.len()];
            for k in 0..40u64 {
                let slice: Vec<LinkSample> = all
                    .iter()
                    .zip(sent.iter_mut())
                    .map(|(&(from, to), b)| {
                        broadcast(&mut rng, 0.5, b, s.vehicle.psi_max, n);
                        let delta = rng.range(0.5, 1.0);
                        LinkSample {
                            from,
                            to,
                            faded: 1,
                            valid: u32::from(rng.chance(0.9)),
                            delta,
                            delta_mean: 0.75,
                            sent: *b,
                            received: b.faded(delta),
                        }
                    })
                    .collect();
                let mut reversed = slice.clone();
                reversed.reverse();
                if k > 0 {
                    whole.hear(k - 1, &slice);
                    shuffled.hear(k - 1, &reversed);
                    let mine = own.mine(&slice);
                    own.hear(k - 1, &mine);
                }
                let m = Measured {
                    x: rng.range(-5.0, 5.0),
                    y: rng.range(-5.0, 5.0),
                    motors_on: 1,
                    ..Default::default()
                };
                let (a, ..) = whole.step(k, m);
                let (b, ..) = shuffled.step(k, m);
                let (c, ..) = own.step(k, m);
                let bits = |o: &plant::bus::AgentOutput| {
                    let mut v: Vec<u64> = o.tau.iter().map(|x| x.to_bits()).collect();
                    v.extend(o.diag.iter().map(|x| x.to_bits()));
                    v
                };
                assert_eq!(
                    bits(&a),
                    bits(&b),
                    "{file}, car {me}, tick {k}: reversed slice"
                );
                assert_eq!(
                    bits(&a),
                    bits(&c),
                    "{file}, car {me}, tick {k}: own links only"
                );
            }
        }
    }
}
