//! `/plot`, the decimated copy of the per-tick topics a layout plots ([`crate::topics::PlotMsg`]):
//! each sample built from a tick's data, held back and written in chunks of its own.

use std::io::{Seek, Write};

use plant::bus::{AgentOutput, TruthState, truth_flags, vehicle_name};

use super::{LogWriter, TickData};
use crate::error::Error;
use crate::topics::{Inputs, PlotCar, PlotLink, PlotMsg};

/// `/plot` is written in chunks of its own, so that Foxglove, which reads a chunk only if it holds
/// a topic it needs, fills a layout's plots without decompressing the whole log (a 60 s,
/// 16-car log is ~1.5 GB of chunks). Its samples are held back and written as one chunk when
/// this many bytes (~20 s at 16 followers) or this much simulated time have gathered (and at the
/// end): each batch also closes the data chunk being written, one more chunk index in the summary
/// (~1.2 KiB at 16 followers) per batch.
const PLOT_BATCH_BYTES: usize = 2 << 20;
const PLOT_BATCH_NS: u64 = 20_000_000_000;

/// `x` to 6 significant digits: `/plot` is for the eye, and its JSON halves in size.
fn sig6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

impl<W: Write + Seek> LogWriter<W> {
    /// Hold back this tick's `/plot` sample; write the batch when it is full.
    pub(super) fn put_plot(&mut self, ns: u64, d: &TickData<'_>) -> Result<(), Error> {
        let msg = self.plot(d);
        let bytes = serde_json::to_vec(&msg)
            .map_err(|e| Error::format(&self.path, format!("encoding /plot: {e}")))?;
        let header = self.header(self.plot_channel, ns);
        self.plot_batch_bytes += bytes.len();
        self.plot_batch.push((header, bytes));
        let first = self.plot_batch[0].0.log_time;
        if !self.plot_batched
            || self.plot_batch_bytes >= PLOT_BATCH_BYTES
            || ns >= first + PLOT_BATCH_NS
        {
            self.flush_plot()?;
        }
        Ok(())
    }

    /// Write the held-back `/plot` samples as a chunk of their own.
    pub(super) fn flush_plot(&mut self) -> Result<(), Error> {
        if self.plot_batch.is_empty() {
            return Ok(());
        }
        let path = self.path.clone();
        self.mcap.flush().map_err(Error::mcap(&path))?;
        for (header, bytes) in self.plot_batch.drain(..) {
            self.mcap
                .write_to_known_channel(&header, &bytes)
                .map_err(Error::mcap(&path))?;
        }
        self.plot_batch_bytes = 0;
        self.mcap.flush().map_err(Error::mcap(&path))
    }

    /// What the faults scheduled for car `s` do to its command at time t, τ − τ_N with τ the
    /// faulty torque before gain mismatch and saturation (`plant::actuator::with_faults`, eq.
    /// 4.28: −γ τ_N + ϑ); zero while its motors are off, which switches its faults off.
    fn injected(&self, s: &TruthState, t: f64) -> Inputs {
        let faults = self.faults.get(&s.vehicle).map_or(&[][..], Vec::as_slice);
        if s.flags & truth_flags::MOTORS_ON == 0 || faults.is_empty() {
            return Inputs::from([0.0, 0.0]);
        }
        let tau = plant::actuator::with_faults(s.tau_cmd, faults, t);
        Inputs::from([sig6(tau[0] - s.tau_cmd[0]), sig6(tau[1] - s.tau_cmd[1])])
    }

    /// The `/plot` sample of a tick.
    fn plot(&self, d: &TickData<'_>) -> PlotMsg {
        let mut agents: Vec<&AgentOutput> = d.agents.iter().collect();
        agents.sort_by_key(|a| a.vehicle);
        let cars = agents
            .into_iter()
            .map(|a| {
                let truth = d
                    .truth
                    .iter()
                    .find(|s| s.vehicle == a.vehicle && s.flags & truth_flags::SIMULATED != 0);
                let [rx, ry, _] = a.reference;
                let law = self.law_for(a.vehicle);
                let n = (a.n_diag as usize).min(a.diag.len());
                let diag = self
                    .plot_keys
                    .get(law)
                    .map(|keys| {
                        keys.iter()
                            .filter(|(i, _)| *i < n)
                            .map(|(i, k)| (k.clone(), sig6(a.diag[*i])))
                            .collect()
                    })
                    .unwrap_or_default();
                PlotCar {
                    id: vehicle_name(a.vehicle),
                    error: truth.map(|s| sig6((s.x - rx).hypot(s.y - ry))),
                    health: sig6(a.state.health),
                    fault_estimate: Inputs::from(a.state.fault_estimate.map(sig6)),
                    fault: truth
                        .filter(|s| self.faults.contains_key(&s.vehicle))
                        .map(|s| self.injected(s, d.t)),
                    diag,
                }
            })
            .collect();
        let links = d
            .links
            .iter()
            .filter(|l| self.plot_links.contains(&(l.from, l.to)))
            .map(|l| PlotLink {
                link: format!("{}_{}", vehicle_name(l.from), vehicle_name(l.to)),
                delta: sig6(l.delta),
                delta_mean: l.delta_mean,
            })
            .collect();
        PlotMsg {
            t: d.t,
            cars,
            links,
        }
    }
}
