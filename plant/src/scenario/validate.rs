//! Everything serde cannot check about a [`Scenario`]: ranges, ids, the graph's spanning tree,
//! finiteness. One check per section, run in file order by [`Scenario::validate`]; the first
//! failure is the error, naming its dotted key.

use std::collections::BTreeSet;
use std::path::Path;

use super::campaign::Excluded;
use super::faults::{CrashProcess, FaultKind, Signal};
use super::formation::Formation;
use super::load::ScenarioError;
use super::path::Path2;
use super::schema::Scenario;
use crate::bus::{LEADER, MAX_FOLLOWERS, VehicleId};

mod magnitudes;

impl Scenario {
    /// Check everything serde cannot: ranges, ids, the graph's spanning tree.
    pub fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let c = Check::new(self, path);
        c.timing()?;
        c.car()?;
        c.followers()?;
        c.graph()?;
        c.faults()?;
        c.crashes()?;
        c.vehicle_laws()?;
        c.disturbances()?;
        c.fading()?;
        c.formation()?;
        c.record()?;
        c.finite()?;
        c.magnitudes()?;
        c.expect()?;
        c.draws()?;
        Ok(())
    }
}

/// Longest control period, s: a car controlled more slowly than once a second is not controlled.
const MAX_PERIOD_S: f64 = 1.0;
/// Longest deadline, ms (an hour): beyond it a controller is hung, not late.
const MAX_DEADLINE_MS: f64 = 3.6e6;
/// A number as a message shows it: huge and tiny ones in scientific notation, not 300 digits.
fn num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A scenario under check, and the file its errors name.
pub(super) struct Check<'a> {
    s: &'a Scenario,
    path: &'a Path,
}

impl<'a> Check<'a> {
    pub(super) fn new(s: &'a Scenario, path: &'a Path) -> Self {
        Self { s, path }
    }

    fn bad(&self, key: impl Into<String>, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.path.into(),
            key: key.into(),
            message,
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<(), ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.bad(key, format!("must be a positive number, got {v}")))
        }
    }

    /// Whether `id` is one of the followers (numbered 1…N once [`Self::followers`] passed).
    fn is_follower(&self, id: VehicleId) -> bool {
        self.s.follower(id).is_some()
    }

    /// `v` within ±`max` (`unit`, with its leading space if it takes one, names it).
    pub(super) fn within(
        &self,
        key: &str,
        v: f64,
        max: f64,
        unit: &str,
    ) -> Result<(), ScenarioError> {
        if v.abs() <= max {
            Ok(())
        } else {
            Err(self.bad(
                key,
                format!("must lie within ±{}{unit}, got {}", num(max), num(v)),
            ))
        }
    }

    /// `v` at most `max` (`unit` as for [`Self::within`]).
    fn at_most(&self, key: &str, v: f64, max: f64, unit: &str) -> Result<(), ScenarioError> {
        if v <= max {
            Ok(())
        } else {
            Err(self.bad(
                key,
                format!("must be at most {}{unit}, got {}", num(max), num(v)),
            ))
        }
    }

    /// `duration_s` and `[timing]`: positive, a control period of at most [`MAX_PERIOD_S`] and
    /// a whole number of plant steps, a deadline of at most [`MAX_DEADLINE_MS`], at least one
    /// and at most 10⁸ ticks.
    fn timing(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        self.positive("duration_s", s.duration_s)?;
        self.positive("timing.plant_step_s", s.timing.plant_step_s)?;
        self.positive("timing.control_period_s", s.timing.control_period_s)?;
        self.at_most(
            "timing.control_period_s",
            s.timing.control_period_s,
            MAX_PERIOD_S,
            " s",
        )?;
        self.positive("timing.deadline_ms", s.timing.deadline_ms)?;
        self.at_most(
            "timing.deadline_ms",
            s.timing.deadline_ms,
            MAX_DEADLINE_MS,
            " ms",
        )?;
        let ratio = s.timing.control_period_s / s.timing.plant_step_s;
        if ratio < 0.999 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(self.bad(
                "timing.control_period_s",
                format!(
                    "must be a whole multiple of timing.plant_step_s ({} s), got {} s",
                    s.timing.plant_step_s, s.timing.control_period_s
                ),
            ));
        }
        // A run of no tick would leave the plant waiting for a first tick nobody sends.
        if s.ticks() == 0 {
            return Err(self.bad(
                "duration_s",
                format!(
                    "{} s is less than half a control period (timing.control_period_s = {} s): the run would have no tick",
                    num(s.duration_s),
                    num(s.timing.control_period_s)
                ),
            ));
        }
        if s.ticks() > 100_000_000 {
            return Err(self.bad(
                "duration_s",
                "more than 10⁸ ticks: shorten the run or lengthen the period".into(),
            ));
        }
        Ok(())
    }

    /// `[vehicle]` (its own checks), `[mismatch]` positive, `[noise]` ≥ 0.
    fn car(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        s.vehicle
            .validate()
            .map_err(|(k, m)| self.bad(format!("vehicle.{k}"), m))?;
        for (k, v) in [
            ("mismatch.mass", s.mismatch.mass),
            ("mismatch.inertia", s.mismatch.inertia),
            ("mismatch.actuator_gain", s.mismatch.actuator_gain),
        ] {
            self.positive(k, v)?;
        }
        for (k, v) in [
            ("noise.position_m", s.noise.position_m),
            ("noise.angle_rad", s.noise.angle_rad),
            ("noise.speed_mps", s.noise.speed_mps),
            ("noise.steer_rate_radps", s.noise.steer_rate_radps),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.bad(k, format!("must be ≥ 0, got {v}")));
            }
        }
        Ok(())
    }

    /// `[[followers]]`: 1…[`MAX_FOLLOWERS`] of them, numbered 1…N once each, finite initial
    /// poses with the steering within its limit.
    fn followers(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        let n = s.followers.len();
        if n == 0 {
            return Err(self.bad("followers", "at least one follower is needed".into()));
        }
        if n > MAX_FOLLOWERS {
            return Err(self.bad(
                "followers",
                format!(
                    "at most {MAX_FOLLOWERS} followers, got {n}: a re-assignment message \
                     (plant::bus::Assignment) holds at most {MAX_FOLLOWERS} cars"
                ),
            ));
        }
        let ids: BTreeSet<VehicleId> = s.followers.iter().map(|f| f.id).collect();
        let want: BTreeSet<VehicleId> = (1..=n as VehicleId).collect();
        if ids != want {
            return Err(self.bad(
                "followers.id",
                format!(
                    "followers must be numbered 1…{n}, each once; got {:?}",
                    s.followers.iter().map(|f| f.id).collect::<Vec<_>>()
                ),
            ));
        }
        for f in &s.followers {
            let i = &f.initial;
            for (k, v) in [
                ("x", i.x),
                ("y", i.y),
                ("phi_deg", i.phi_deg),
                ("psi_deg", i.psi_deg),
                ("v", i.v),
            ] {
                if !v.is_finite() {
                    return Err(self.bad(
                        format!("followers[{}].initial.{k}", f.id),
                        format!("must be finite, got {v}"),
                    ));
                }
            }
            if i.psi_deg.to_radians().abs() > s.vehicle.psi_max {
                return Err(self.bad(
                    format!("followers[{}].initial.psi_deg", f.id),
                    format!(
                        "beyond the steering limit ±{:.1}°",
                        s.vehicle.psi_max.to_degrees()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `[graph]`: N×N of 0s and 1s with a zero diagonal, and every follower reached from the
    /// leader.
    fn graph(&self) -> Result<(), ScenarioError> {
        let Some(g) = &self.s.graph else {
            return Ok(());
        };
        let n = self.s.followers.len();
        if g.a.len() != n || g.a.iter().any(|r| r.len() != n) {
            return Err(self.bad(
                "graph.a",
                format!("must be {n}×{n} (one row and column per follower)"),
            ));
        }
        if g.b.len() != n {
            return Err(self.bad(
                "graph.b",
                format!("must have {n} entries (one per follower)"),
            ));
        }
        for (i, row) in g.a.iter().enumerate() {
            if row[i] != 0.0 {
                return Err(self.bad("graph.a", format!("diagonal entry a[{i}][{i}] must be 0")));
            }
            if row.iter().any(|&x| !(x == 0.0 || x == 1.0)) {
                return Err(self.bad("graph.a", "entries must be 0 or 1".into()));
            }
        }
        if g.b.iter().any(|&x| !(x == 0.0 || x == 1.0)) {
            return Err(self.bad("graph.b", "entries must be 0 or 1".into()));
        }
        // Lemma 1: L_m + B is non-singular iff every follower is reached from the leader.
        let mut reached = vec![false; n];
        let mut frontier: Vec<usize> = (0..n).filter(|&i| g.b[i] != 0.0).collect();
        for &i in &frontier {
            reached[i] = true;
        }
        while let Some(j) = frontier.pop() {
            for (i, r) in reached.iter_mut().enumerate() {
                if g.a[i][j] != 0.0 && !*r {
                    *r = true;
                    frontier.push(i);
                }
            }
        }
        let lost: Vec<usize> = (0..n).filter(|&i| !reached[i]).map(|i| i + 1).collect();
        if !lost.is_empty() {
            return Err(self.bad(
                "graph",
                format!(
                    "no directed spanning tree rooted at the leader: followers {lost:?} never hear it, directly or through others (L_m + B is singular, Lemma 1)"
                ),
            ));
        }
        Ok(())
    }

    /// `[[faults]]`: on a follower, onset ≥ 0 and before the end.
    fn faults(&self) -> Result<(), ScenarioError> {
        for (k, f) in self.s.faults.iter().enumerate() {
            if !self.is_follower(f.vehicle) {
                return Err(self.bad(
                    format!("faults[{k}].vehicle"),
                    format!("no follower {}", f.vehicle),
                ));
            }
            if !(f.start_s.is_finite() && f.start_s >= 0.0)
                || f.end_s
                    .is_some_and(|e| e.partial_cmp(&f.start_s) != Some(std::cmp::Ordering::Greater))
            {
                return Err(self.bad(
                    format!("faults[{k}].start_s"),
                    "onset must be ≥ 0 and before end_s".into(),
                ));
            }
        }
        Ok(())
    }

    /// `[[crashes]]`: a known process, an existing vehicle for agents and none for the others,
    /// a time within the run, each process at most once.
    fn vehicle_laws(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        let mut seen = BTreeSet::new();
        for (k, v) in s.vehicle_law.iter().enumerate() {
            if v.vehicle == LEADER || s.follower(v.vehicle).is_none() {
                return Err(self.bad(
                    format!("vehicle_law[{k}].vehicle"),
                    format!(
                        "no follower {}: the followers are 1…{} (the leader runs its path, not a law)",
                        v.vehicle,
                        s.n_followers()
                    ),
                ));
            }
            if !seen.insert(v.vehicle) {
                return Err(self.bad(
                    format!("vehicle_law[{k}].vehicle"),
                    format!("vehicle {} is given a law twice", v.vehicle),
                ));
            }
            if v.law.trim().is_empty() {
                return Err(self.bad(format!("vehicle_law[{k}].law"), "names no law".into()));
            }
        }
        Ok(())
    }

    fn crashes(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        let ids = s.vehicle_ids();
        let mut seen: Vec<(CrashProcess, Option<VehicleId>, usize)> = Vec::new();
        for (k, c) in s.crashes.iter().enumerate() {
            match (c.process, c.vehicle) {
                (CrashProcess::Agent, None) => {
                    return Err(self.bad(
                        format!("crashes[{k}].vehicle"),
                        "an agent crash needs the vehicle whose controller dies (0 the leader, 1…N a follower)".into(),
                    ));
                }
                (CrashProcess::Agent, Some(v)) if !ids.contains(&v) => {
                    return Err(self.bad(
                        format!("crashes[{k}].vehicle"),
                        format!(
                            "no vehicle {v}: the run has the leader (0) and followers 1…{}",
                            s.n_followers()
                        ),
                    ));
                }
                (p, Some(_)) if p != CrashProcess::Agent => {
                    return Err(self.bad(
                        format!("crashes[{k}].vehicle"),
                        format!(
                            "only an agent crash names a vehicle, not a {} crash",
                            p.name()
                        ),
                    ));
                }
                _ => {}
            }
            if !(c.start_s.is_finite() && c.start_s >= 0.0 && c.start_s < s.duration_s)
                || c.tick(s.timing.control_period_s) >= s.ticks()
            {
                return Err(self.bad(
                    format!("crashes[{k}].start_s"),
                    format!(
                        "must lie within the run, 0 ≤ start_s < duration_s = {} s, got {}",
                        s.duration_s, c.start_s
                    ),
                ));
            }
            if let Some(&(_, _, j)) = seen
                .iter()
                .find(|(p, v, _)| *p == c.process && *v == c.vehicle)
            {
                return Err(self.bad(
                    format!("crashes[{k}]"),
                    format!("crashes[{j}] already kills this process: a process dies once"),
                ));
            }
            seen.push((c.process, c.vehicle, k));
        }
        Ok(())
    }

    /// `[[disturbances]]`: on a follower.
    fn disturbances(&self) -> Result<(), ScenarioError> {
        for (k, d) in self.s.disturbances.iter().enumerate() {
            if !self.is_follower(d.vehicle) {
                return Err(self.bad(
                    format!("disturbances[{k}].vehicle"),
                    format!("no follower {}", d.vehicle),
                ));
            }
        }
        Ok(())
    }

    /// `[[fading]]`: on a follower link of the graph, δ* in (0, 1], σ ≥ 0.
    fn fading(&self) -> Result<(), ScenarioError> {
        let n = self.s.followers.len();
        for (k, f) in self.s.fading.iter().enumerate() {
            if f.from == LEADER || !self.is_follower(f.from) {
                return Err(self.bad(
                    format!("fading[{k}].from"),
                    format!("must be a follower (1…{n}); leader links are never faded"),
                ));
            }
            if let Some(to) = f.to {
                if !self.is_follower(to) {
                    return Err(self.bad(format!("fading[{k}].to"), format!("no follower {to}")));
                }
                if self.s.adjacency(to, f.from) == 0.0 {
                    return Err(self.bad(
                        format!("fading[{k}]"),
                        format!(
                            "follower {to} does not hear follower {} in the graph",
                            f.from
                        ),
                    ));
                }
            }
            if !(f.mean > 0.0 && f.mean <= 1.0) {
                return Err(self.bad(
                    format!("fading[{k}].mean"),
                    format!("δ* must lie in (0, 1], got {}", f.mean),
                ));
            }
            if !(f.sigma.is_finite() && f.sigma >= 0.0) {
                return Err(self.bad(
                    format!("fading[{k}].sigma"),
                    format!("σ must be ≥ 0, got {}", f.sigma),
                ));
            }
        }
        Ok(())
    }

    /// `[[formation]]`: one slot per car of the team size; `[formation]`: a positive spacing.
    fn formation(&self) -> Result<(), ScenarioError> {
        if let Formation::Generated(g) = &self.s.formation {
            self.positive("formation.spacing_m", g.spacing_m)?;
        }
        for (k, p) in self.s.formation.listed().iter().enumerate() {
            if p.slots.len() != p.size || p.size == 0 {
                return Err(self.bad(
                    format!("formation[{k}].slots"),
                    format!(
                        "a pattern for {} cars needs {} slots, got {}",
                        p.size,
                        p.size,
                        p.slots.len()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `[record]`: a whole decimation ≥ 1, positive rates.
    fn record(&self) -> Result<(), ScenarioError> {
        let r = &self.s.record;
        if r.every_ticks == 0 {
            return Err(self.bad("record.every_ticks", "must be ≥ 1".into()));
        }
        self.positive("record.scene_hz", r.scene_hz)?;
        self.positive("record.plot_hz", r.plot_hz)
    }

    /// Every number the run computes with is finite.
    ///
    /// NaN passes every `<` and `>` of the range checks (and `f64::min` drops it), then poisons
    /// every state it touches without a word; an infinity does the same a step later
    /// (`control.gains` are the agents crate's to check).
    fn finite(&self) -> Result<(), ScenarioError> {
        for (key, v) in self.unchecked_numbers() {
            if !v.is_finite() {
                return Err(self.bad(key, format!("must be a finite number, got {v}")));
            }
        }
        Ok(())
    }

    /// The numbers no range check covers, with their dotted keys.
    fn unchecked_numbers(&self) -> Vec<(String, f64)> {
        fn signal(key: String, s: &Signal) -> impl Iterator<Item = (String, f64)> {
            s.terms()
                .into_iter()
                .map(move |(k, v)| (format!("{key}.{k}"), v))
        }
        let s = self.s;
        let mut out: Vec<(String, f64)> = Vec::new();
        let put = |out: &mut Vec<(String, f64)>, key: &str, xs: &[f64]| {
            out.extend(xs.iter().map(|&x| (key.to_string(), x)))
        };
        put(&mut out, "vehicle.tau_max", &s.vehicle.tau_max);
        match &s.leader.path {
            Path2::Circle {
                speed,
                omega,
                start,
                heading0,
            } => {
                put(&mut out, "leader.path.speed", &[*speed]);
                put(&mut out, "leader.path.omega", &[*omega]);
                put(&mut out, "leader.path.start", start);
                put(&mut out, "leader.path.heading0", &[*heading0]);
            }
            Path2::Lissajous {
                amplitude,
                omega,
                phase,
                center,
            } => {
                put(&mut out, "leader.path.amplitude", amplitude);
                put(&mut out, "leader.path.omega", omega);
                put(&mut out, "leader.path.phase", phase);
                put(&mut out, "leader.path.center", center);
            }
            Path2::Line {
                start,
                heading,
                speed,
            } => {
                put(&mut out, "leader.path.start", start);
                put(&mut out, "leader.path.heading", &[*heading]);
                put(&mut out, "leader.path.speed", &[*speed]);
            }
        }
        if let Some(i) = &s.leader.initial {
            put(
                &mut out,
                "leader.initial",
                &[i.x, i.y, i.phi_deg, i.psi_deg, i.v],
            );
        }
        for f in &s.followers {
            put(&mut out, &format!("followers[{}].offset", f.id), &f.offset);
        }
        if let Formation::Generated(g) = &s.formation {
            put(&mut out, "formation.spacing_m", &[g.spacing_m]);
            put(&mut out, "formation.origin", &g.origin);
        }
        for (k, p) in s.formation.listed().iter().enumerate() {
            put(
                &mut out,
                &format!("formation[{k}].slots"),
                p.slots.as_flattened(),
            );
        }
        for (k, f) in s.faults.iter().enumerate() {
            put(&mut out, &format!("faults[{k}].end_s"), f.end_s.as_slice());
            out.extend(signal(format!("faults[{k}].signal"), &f.signal));
        }
        for (k, d) in s.disturbances.iter().enumerate() {
            out.push((format!("disturbances[{k}].start_s"), d.start_s));
            out.extend(signal(format!("disturbances[{k}].drive"), &d.drive));
            out.extend(signal(format!("disturbances[{k}].steering"), &d.steering));
        }
        for (k, f) in s.fading.iter().enumerate() {
            out.push((format!("fading[{k}].start_s"), f.start_s));
            if let Some(e) = f.end_s {
                out.push((format!("fading[{k}].end_s"), e));
            }
        }
        out.push(("record.trail_s".into(), s.record.trail_s));
        out.push(("expect.settle_s".into(), s.expect.settle_s));
        for (k, v) in [
            ("expect.max_rms_error_m", s.expect.max_rms_error_m),
            ("expect.min_separation_m", s.expect.min_separation_m),
        ] {
            out.extend(v.map(|v| (k.to_string(), v)));
        }
        out
    }

    /// The `[expect]` bounds: finite and ≥ 0 (a NaN bound would fail, or pass, every run
    /// without a word), excluded ids that are followers.
    fn expect(&self) -> Result<(), ScenarioError> {
        let e = &self.s.expect;
        for (k, v) in [
            ("expect.settle_s", Some(e.settle_s)),
            ("expect.max_rms_error_m", e.max_rms_error_m),
            ("expect.min_separation_m", e.min_separation_m),
            ("expect.max_final_error_m", e.max_final_error_m),
            ("expect.max_detection_s", e.max_detection_s),
            ("expect.max_exclusion_s", e.max_exclusion_s),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(self.bad(k, format!("must be a finite number ≥ 0, got {v}")));
            }
        }
        if let Some(Excluded::These(ids)) = &e.excluded
            && let Some(x) = ids.iter().find(|&&x| !self.is_follower(x))
        {
            return Err(self.bad("expect.excluded", format!("no follower {x}")));
        }
        Ok(())
    }

    /// Ranges, lists and indices of `[[draws]]` (also checked before they are resolved).
    pub(super) fn draws(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        let range = |key: String, [a, b]: [f64; 2]| {
            if a.is_finite() && b.is_finite() && a <= b {
                Ok(())
            } else {
                Err(self.bad(
                    key,
                    format!("must be a range [a, b] of finite numbers with a ≤ b, got [{a}, {b}]"),
                ))
            }
        };
        let mut owner: Vec<Option<usize>> = vec![None; s.faults.len()];
        for (i, d) in s.draws.iter().enumerate() {
            let key = |k: &str| format!("draws[{i}].{k}");
            if d.faults.is_empty() {
                return Err(self.bad(key("faults"), "names no fault".into()));
            }
            for &k in &d.faults {
                if k >= s.faults.len() {
                    return Err(self.bad(
                        key("faults"),
                        format!(
                            "no fault {k}: the scenario has {} [[faults]] (indices are 0-based)",
                            s.faults.len()
                        ),
                    ));
                }
                if let Some(j) = owner[k].replace(i) {
                    return Err(self.bad(
                        key("faults"),
                        format!("faults[{k}] is already drawn by draws[{j}]: one draw per fault"),
                    ));
                }
            }
            if let Some(r) = d.start_s {
                range(key("start_s"), r)?;
                if r[0] < 0.0 {
                    return Err(
                        self.bad(key("start_s"), format!("onsets must be ≥ 0, got {}", r[0]))
                    );
                }
                for &k in &d.faults {
                    if let Some(e) = s.faults[k].end_s.filter(|&e| e <= r[1]) {
                        return Err(self.bad(
                            key("start_s"),
                            format!(
                                "faults[{k}] ends at {e} s, not after every onset up to {} s",
                                r[1]
                            ),
                        ));
                    }
                }
            }
            if let Some(v) = &d.vehicle {
                if v.is_empty() {
                    return Err(self.bad(
                        key("vehicle"),
                        "an empty list: name at least one follower".into(),
                    ));
                }
                if let Some(x) = v.iter().find(|&&x| !self.is_follower(x)) {
                    return Err(self.bad(key("vehicle"), format!("no follower {x}")));
                }
            }
            if d.channel.as_ref().is_some_and(|c| c.is_empty()) {
                return Err(self.bad(
                    key("channel"),
                    "an empty list: name at least one channel".into(),
                ));
            }
            for (name, r) in d.signal.fields() {
                let Some(r) = r else { continue };
                range(key(&format!("signal.{name}")), r)?;
                for &k in &d.faults {
                    let kind = s.faults[k].kind;
                    if kind == FaultKind::Severe {
                        return Err(self.bad(
                            key(&format!("signal.{name}")),
                            format!("faults[{k}] is severe: it has no signal to draw"),
                        ));
                    }
                    if kind == FaultKind::Multiplicative
                        && name == "constant"
                        && !(r[0] >= 0.0 && r[1] < 1.0)
                    {
                        return Err(self.bad(
                            key("signal.constant"),
                            format!(
                                "faults[{k}] is multiplicative: γ must lie in [0, 1), got [{}, {}]",
                                r[0], r[1]
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
