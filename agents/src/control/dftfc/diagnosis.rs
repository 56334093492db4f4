//! Algorithm 3.1 for one car: the residual of eq. 3.23, the severity of a fault, exclusion,
//! accommodation, and the health the car broadcasts.

use crate::control::channels::Channels;
use plant::bus::{EventKind, Level};

use super::Gains;
use crate::control::LawEvent;
use crate::control::gains::CHANNELS;

/// Where a car is in Algorithm 3.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Diagnosis {
    /// r = 0.
    Healthy,
    /// r = 1 since `at`, not classified yet.
    Detected { at: f64 },
    /// Classified partial at `at`: accommodating.
    Partial { at: f64 },
    /// Severe: motors off, out of the formation, since `at`.
    Excluded { at: f64 },
}

impl Diagnosis {
    /// The `severity` diagnostic: 0 healthy, 1 detected, 2 partial, 3 excluded.
    pub(super) fn code(self) -> f64 {
        match self {
            Self::Healthy => 0.0,
            Self::Detected { .. } => 1.0,
            Self::Partial { .. } => 2.0,
            Self::Excluded { .. } => 3.0,
        }
    }
}

/// Algorithm 3.1 of one car: its thresholds, where it is, and what it broadcasts of itself.
#[derive(Debug, Clone)]
pub(super) struct Algorithm31 {
    tau_max: [f64; 2],
    /// T of eq. 3.23, fraction of tau_max.
    threshold: f64,
    severe_fraction: f64,
    confirm_s: f64,
    classify_s: f64,
    clear_s: f64,
    hold_band_m: f64,
    hold_s: f64,
    health_step: f64,
    state: Diagnosis,
    severe_since: Option<f64>,
    clear_since: Option<f64>,
    in_band_since: Option<f64>,
    accommodated: bool,
    /// 1 healthy, in steps of `health_step` while partial, 0 excluded.
    health: f64,
}

impl Algorithm31 {
    /// The algorithm for a car of capacity `tau_max` with `gains` and the residual threshold
    /// `threshold` (fraction of tau_max), healthy.
    pub(super) fn new(gains: &Gains, threshold: f64, tau_max: [f64; 2]) -> Self {
        Self {
            tau_max,
            threshold,
            severe_fraction: gains.severe_fraction,
            confirm_s: gains.confirm_s,
            classify_s: gains.classify_s,
            clear_s: gains.clear_s,
            hold_band_m: gains.hold_band_m,
            hold_s: gains.hold_s,
            health_step: gains.health_step,
            state: Diagnosis::Healthy,
            severe_since: None,
            clear_since: None,
            in_band_since: None,
            accommodated: false,
            health: 1.0,
        }
    }

    /// Healthy again, as at t = 0.
    pub(super) fn reset(&mut self) {
        self.state = Diagnosis::Healthy;
        self.severe_since = None;
        self.clear_since = None;
        self.in_band_since = None;
        self.accommodated = false;
        self.health = 1.0;
    }

    /// T, fraction of tau_max.
    pub(super) fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Where the car is.
    pub(super) fn state(&self) -> Diagnosis {
        self.state
    }

    /// Excluded for good (a severe fault).
    pub(super) fn excluded(&self) -> bool {
        matches!(self.state, Diagnosis::Excluded { .. })
    }

    /// r of eq. 3.23: a fault is detected or being accommodated.
    pub(super) fn residual(&self) -> bool {
        matches!(
            self.state,
            Diagnosis::Detected { .. } | Diagnosis::Partial { .. }
        )
    }

    /// The health this car broadcasts.
    pub(super) fn health(&self) -> f64 {
        self.health
    }

    /// Whether the car holds its slot: `err` is its distance from it this tick, m.
    pub(super) fn track_band(&mut self, t: f64, err: f64) {
        if err <= self.hold_band_m {
            self.in_band_since.get_or_insert(t);
        } else {
            self.in_band_since = None;
        }
    }

    /// Algorithm 3.1 lines 2–11 on the estimate of this tick; returns true when the fault has
    /// just been classified severe (the car is then excluded, health 0).
    pub(super) fn diagnose(&mut self, t: f64, fault: Channels, events: &mut Vec<LawEvent>) -> bool {
        let tm = self.tau_max;
        let frac = [fault.drive.abs() / tm[0], fault.steering.abs() / tm[1]];
        let worst = usize::from(frac[1] > frac[0]);
        let over = frac[worst] > self.threshold;
        let severe = frac[worst] > self.severe_fraction;
        let pct = |x: f64| 100.0 * x;
        let ev = |kind, level, value: f64, message: String| LawEvent {
            kind,
            level,
            channel: Some(worst),
            value,
            message,
        };
        match self.state {
            Diagnosis::Healthy => {
                if over {
                    self.state = Diagnosis::Detected { at: t };
                    self.severe_since = None;
                    self.clear_since = None;
                    events.push(ev(
                        EventKind::Detected,
                        Level::Warning,
                        fault[worst],
                        format!(
                            "residual r = 1: fault estimate {:.3} N·m on the {} ({:.0} % of capacity, threshold {:.0} %)",
                            fault[worst],
                            CHANNELS[worst],
                            pct(frac[worst]),
                            pct(self.threshold)
                        ),
                    ));
                }
            }
            Diagnosis::Detected { at } | Diagnosis::Partial { at } => {
                if severe {
                    let since = *self.severe_since.get_or_insert(t);
                    if t - since >= self.confirm_s - 1e-9 {
                        self.state = Diagnosis::Excluded { at: t };
                        self.health = 0.0;
                        events.push(ev(
                            EventKind::Classified,
                            Level::Error,
                            frac[worst],
                            format!(
                                "severe fault: {:.3} N·m on the {} is {:.0} % of capacity (> {:.0} %)",
                                fault[worst],
                                CHANNELS[worst],
                                pct(frac[worst]),
                                pct(self.severe_fraction)
                            ),
                        ));
                        events.push(ev(
                            EventKind::Excluded,
                            Level::Error,
                            frac[worst],
                            "motors off: leaving the formation, broadcasting health 0".into(),
                        ));
                        return true;
                    }
                } else {
                    self.severe_since = None;
                }
                if matches!(self.state, Diagnosis::Detected { .. })
                    && t - at >= self.classify_s - 1e-9
                {
                    self.state = Diagnosis::Partial { at: t };
                    events.push(ev(
                        EventKind::Classified,
                        Level::Warning,
                        frac[worst],
                        format!(
                            "partial fault: {:.3} N·m on the {} is {:.0} % of capacity (≤ {:.0} %): accommodating, \
                             staying in formation",
                            fault[worst],
                            CHANNELS[worst],
                            pct(frac[worst]),
                            pct(self.severe_fraction)
                        ),
                    ));
                }
                if frac[0].max(frac[1]) < 0.5 * self.threshold {
                    let since = *self.clear_since.get_or_insert(t);
                    if t - since >= self.clear_s - 1e-9 {
                        self.state = Diagnosis::Healthy;
                        self.accommodated = false;
                        events.push(ev(
                            EventKind::Recovered,
                            Level::Info,
                            fault[worst],
                            "fault estimate back below the threshold: compensation off".into(),
                        ));
                    }
                } else {
                    self.clear_since = None;
                }
            }
            Diagnosis::Excluded { .. } => {}
        }
        false
    }

    /// The `accommodated` event, once: a partial fault is compensated and the car has held its
    /// slot within `hold_band_m` for `hold_s`.
    pub(super) fn accommodation(&mut self, t: f64, fault: Channels) -> Option<LawEvent> {
        let held = self
            .in_band_since
            .is_some_and(|s| t - s >= self.hold_s - 1e-9);
        if !matches!(self.state, Diagnosis::Partial { .. }) || self.accommodated || !held {
            return None;
        }
        self.accommodated = true;
        let tm = self.tau_max;
        let worst = usize::from(fault.steering.abs() / tm[1] > fault.drive.abs() / tm[0]);
        Some(LawEvent {
            kind: EventKind::Accommodated,
            level: Level::Info,
            channel: Some(worst),
            value: fault[worst],
            message: format!(
                "fault compensated (Γ = {:.3} N·m on the {}): on the slot within {} m for {} s",
                fault[worst], CHANNELS[worst], self.hold_band_m, self.hold_s
            ),
        })
    }

    /// The health to broadcast this tick: 1 unless partial; while partial 1 − |Δϑ̂|/τ_max on the
    /// worse channel, in steps of `health_step`, moved only when the estimate has moved more than
    /// a step from it (the team's time scale must not follow the estimate's noise).
    pub(super) fn update_health(&mut self, fault: Channels) -> f64 {
        self.health = match self.state {
            Diagnosis::Partial { .. } => {
                let tm = self.tau_max;
                let h = 1.0 - (fault.drive.abs() / tm[0]).max(fault.steering.abs() / tm[1]);
                let q = self.health_step;
                let stepped = ((h / q).round() * q).clamp(q, 1.0 - q);
                if self.health >= 1.0 || (h - self.health).abs() > q {
                    stepped
                } else {
                    self.health
                }
            }
            _ => 1.0,
        };
        self.health
    }
}
