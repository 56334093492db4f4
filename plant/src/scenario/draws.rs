//! Resolving a scenario's `[[draws]]` into the faults they name, one keyed random stream per
//! (seed, draw, quantity) ([`crate::keyed`]).

use std::path::Path;

use super::load::ScenarioError;
use super::schema::Scenario;
use super::validate::Check;

/// Domain tag of the draw streams ("plant/drw"), separating them from noise and fading.
const DRAW_DOMAIN: u64 = 0x706c_616e_742f_6472;

/// A uniform in [0, 1) for (seed, draw, quantity): its own generator, 53 random bits.
fn draw_unit(seed: u64, draw: usize, quantity: u64) -> f64 {
    use rand::Rng;
    let mut rng = crate::keyed::stream(seed, DRAW_DOMAIN, &[draw as u64, quantity]);
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl Scenario {
    /// Resolve `[[draws]]` for this scenario's seed: set the drawn fields of the faults they
    /// name (see [`Draw`](super::Draw)). Call it after any change to the seed and before [`Self::validate`];
    /// the ranges are checked first, naming the key. Idempotent.
    pub fn resolve_draws(&mut self, path: &Path) -> Result<(), ScenarioError> {
        Check::new(self, path).draws()?;
        let seed = self.seed;
        for (i, d) in self.draws.clone().iter().enumerate() {
            let uniform = |q: u64, [a, b]: [f64; 2]| a + (b - a) * draw_unit(seed, i, q);
            let pick = |q: u64, n: usize| ((draw_unit(seed, i, q) * n as f64) as usize).min(n - 1);
            let vehicle = d.vehicle.as_ref().map(|v| v[pick(0, v.len())]);
            let channel = d.channel.as_ref().map(|c| c[pick(1, c.len())]);
            let start = d.start_s.map(|r| uniform(2, r));
            let signal: Vec<(usize, f64)> = d
                .signal
                .fields()
                .iter()
                .enumerate()
                .filter_map(|(k, (_, r))| r.map(|r| (k, uniform(3 + k as u64, r))))
                .collect();
            for &k in &d.faults {
                let f = &mut self.faults[k];
                if let Some(v) = vehicle {
                    f.vehicle = v;
                }
                if let Some(c) = channel {
                    f.channel = c;
                }
                if let Some(t) = start {
                    f.start_s = t;
                }
                for &(field, x) in &signal {
                    let s = &mut f.signal;
                    *[
                        &mut s.constant,
                        &mut s.exp_amplitude,
                        &mut s.exp_rate,
                        &mut s.sin_amplitude,
                        &mut s.sin_omega,
                        &mut s.sin_phase,
                    ][field] = x;
                }
            }
        }
        Ok(())
    }
}
