//! The same simulation as a fleet run, in one process: every law called directly, the channel's
//! fading applied by function call, no bus. Used by the benchmark (to price the processes and
//! the bus) and by sweeps and comparisons that need many runs.
//!
//! It follows the multi-process run tick for tick: agents see their own measurement of t_k and
//! their neighbours' broadcasts of tick k − 1 as the channel faded them; the plant applies the
//! commands of tick k over [t_k, t_{k+1}). Only the log is missing; give an observer to see each
//! tick.

use agents::runtime::Agent;
use channel::{Schedule, fade};
use plant::bus::{AgentOutput, Assignment, Event, LinkSample, TruthState, truth_flags};
use plant::{Scenario, Sim};

/// What an observer sees of one tick.
pub struct TickView<'a> {
    /// k.
    pub tick: u64,
    /// t_k, s.
    pub t: f64,
    /// Ground truth of every slot (index = vehicle id), as the recorder would log it.
    pub truth: &'a [TruthState],
    /// Every agent's output of this tick (index = vehicle id).
    pub outputs: &'a [AgentOutput],
    /// Every link's sample of this tick, in `Scenario::links()` order.
    pub links: &'a [LinkSample],
    /// Events of this tick (plant and agents).
    pub events: &'a [Event],
    /// Re-assignments the agents solved this tick (`/formation/assignment`), by solver id.
    pub assignments: &'a [Assignment],
}

/// Numbers of a finished in-process run.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Ticks simulated.
    pub ticks: u64,
    /// Per follower (index = id − 1): sum of squared position errors after `expect.settle_s`, m².
    pub sq_error: Vec<f64>,
    /// Samples in `sq_error`.
    pub samples: u64,
    /// Smallest distance between two simulated cars, m.
    pub min_separation: f64,
    /// Every event of the run.
    pub events: Vec<Event>,
    /// Every re-assignment of the run, in tick and solver order.
    pub assignments: Vec<Assignment>,
}

impl Summary {
    /// RMS position error of follower `id` after the settle time, m.
    pub fn rms(&self, id: u32) -> f64 {
        (self.sq_error[id as usize - 1] / self.samples.max(1) as f64).sqrt()
    }
}

/// Run scenario `s` to its end in this process, calling `observe` after every tick.
pub fn simulate(
    s: &Scenario,
    mut observe: impl FnMut(&TickView),
) -> Result<Summary, agents::error::GainsError> {
    let n = s.n_followers();
    let mut sim = Sim::new(s);
    let mut agents: Vec<Agent> = s
        .vehicle_ids()
        .into_iter()
        .map(|id| Agent::new(s, id))
        .collect::<Result<_, _>>()?;
    let schedule = Schedule::new(s);
    let links = s.links();
    let mut outputs = vec![AgentOutput::default(); n + 1];
    let mut samples = Vec::with_capacity(links.len());
    let mut events = Vec::new();
    let mut assignments = Vec::new();
    let mut summary = Summary {
        sq_error: vec![0.0; n],
        min_separation: f64::INFINITY,
        ..Default::default()
    };
    let period = s.timing.control_period_s;
    for k in 0..s.ticks() {
        let t = k as f64 * period;
        events.clear();
        assignments.clear();
        let meas = sim.measurements();
        for (id, agent) in agents.iter_mut().enumerate() {
            let (out, ev, assignment) = agent.step(k, meas[id]);
            assignments.extend(assignment.map(|a| *a));
            if sim.simulated(id as u32) {
                sim.set_command(
                    id as u32,
                    out.tau,
                    out.motors_on != 0 && out.tau.iter().all(|x| x.is_finite()),
                );
            }
            outputs[id] = out;
            events.extend(ev);
        }
        samples.clear();
        samples.extend(links.iter().map(|&(from, to)| {
            fade(
                s.seed,
                &schedule,
                from,
                to,
                k,
                t,
                &outputs[from as usize].state,
            )
        }));
        for agent in agents.iter_mut() {
            agent.hear(k, &samples);
        }
        let truth = sim.truth();
        if t >= s.expect.settle_s {
            for id in 1..=n {
                let (tr, r) = (&truth[id], &outputs[id].reference);
                summary.sq_error[id - 1] += (tr.x - r[0]).powi(2) + (tr.y - r[1]).powi(2);
            }
            summary.samples += 1;
        }
        let cars: Vec<&TruthState> = truth
            .iter()
            .filter(|c| c.flags & truth_flags::SIMULATED != 0)
            .collect();
        for (i, a) in cars.iter().enumerate() {
            for b in &cars[i + 1..] {
                summary.min_separation = summary.min_separation.min((a.x - b.x).hypot(a.y - b.y));
            }
        }
        events.extend(sim.step());
        observe(&TickView {
            tick: k,
            t,
            truth: &truth,
            outputs: &outputs,
            links: &samples,
            events: &events,
            assignments: &assignments,
        });
        summary.events.extend(events.iter().copied());
        summary.assignments.extend(assignments.iter().copied());
        summary.ticks = k + 1;
    }
    Ok(summary)
}
