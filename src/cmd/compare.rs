//! `fleet compare-ch5` (hidden): chapter 5's case under four laws, and the study of the adaptive
//! gain's settings, printed as markdown (`docs/aftcc.md`).
//!
//! Every run is [`crate::inprocess::simulate`] of the bundled `ch5-figure8` (the same code as the
//! processes, in one process) with one thing changed; the same seeds for every row.
//!
//! 1. **Comparison**: AFTCC as the scenario sets it; the same with `--baseline` (a constant
//!    switching gain); chapter 4's ITSM (`ftcc_itsm`, its default gains, its known fault bounds
//!    ϑ̄ set to this case's 0.7 N on the drive); chapter 3's `formation`. Averaged over seeds
//!    1…`--seeds`.
//! 2. **Adaptation study** (seed 1): the printed κ, χ and no dead zone against the alternatives,
//!    over the scenario's 40 s and over ten times that.
//!
//! Definitions (per run; "error" is the report's: true rear-axle position against the law's
//! reference):
//!
//! - RMS and peak error of each follower over [10 s, end]; F2's RMS over [5 s, end];
//! - settling time: the last instant any follower's error exceeds 5 cm;
//! - control effort: √(mean τ₁²) of the commanded drive over every follower and tick, N;
//! - chattering: the total variation of the commanded drive per second, Σ|τ₁(k) − τ₁(k−1)| / T,
//!   averaged over the followers, N/s (a smooth command that follows the figure 8 varies by a
//!   few N/s; what is above that is switching and noise);
//! - drive saturated: the share of follower-ticks with |τ₁| at `tau_max[0]`.

use plant::Scenario;

use crate::inprocess;

use crate::bundled;

/// Arguments of `fleet compare-ch5`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seeds per row of the comparison (1…N), averaged.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Skip the adaptation study (it runs 400 s simulations).
    #[arg(long)]
    pub no_study: bool,
}

const SCENARIO: &str = "ch5-figure8";
const FAULTED: usize = 2;

fn load() -> anyhow::Result<Scenario> {
    let src = bundled::resolve(SCENARIO)?;
    let s = Scenario::parse(&src.text, &src.path)?;
    s.validate(&src.path)?;
    Ok(s)
}

/// What one run gives.
#[derive(Debug, Clone, Default)]
struct Metrics {
    /// Per follower (index id − 1): RMS and peak error over [10 s, end], m.
    rms10: Vec<f64>,
    peak10: Vec<f64>,
    /// F2's RMS over [5 s, end], m.
    f2_rms5: f64,
    /// Last time any follower was more than 5 cm off, s.
    settle: f64,
    /// √(mean τ₁²), N.
    effort: f64,
    /// Mean over followers of Σ|Δτ₁| / T, N/s.
    chatter: f64,
    /// F2's alone, N/s.
    chatter_f2: f64,
    /// Share of follower-ticks with the drive saturated.
    saturated: f64,
    /// Smallest distance between two cars, m.
    min_sep: f64,
    /// σ_v of each follower at mid-run and at the end, m/s² (AFTCC only).
    sigma_mid: Vec<f64>,
    sigma_end: Vec<f64>,
}

fn run(s: &Scenario) -> anyhow::Result<Metrics> {
    let n = s.n_followers();
    let names = agents::control::diagnostic_names(&s.control.law);
    let sigma_ix = names.iter().position(|x| *x == "sigma_v");
    let tau_max = s.vehicle.tau_max[0];
    let mut sq10 = vec![(0.0f64, 0u64); n];
    let mut peak10 = vec![0.0f64; n];
    let mut sq5 = (0.0f64, 0u64);
    let mut settle = 0.0f64;
    let (mut effort, mut count) = (0.0f64, 0u64);
    let mut tv = vec![0.0f64; n];
    let mut last = vec![None::<f64>; n];
    let mut saturated = 0u64;
    let mut sigma_end = vec![0.0; n];
    let mut sigma_mid = vec![0.0; n];
    let mid = 0.5 * s.duration_s;
    let period = s.timing.control_period_s;
    let summary = inprocess::simulate(s, |v| {
        for id in 1..=n {
            let (tr, out) = (&v.truth[id], &v.outputs[id]);
            let e = (tr.x - out.reference[0]).hypot(tr.y - out.reference[1]);
            if e > 0.05 {
                settle = v.t;
            }
            if v.t >= 10.0 {
                sq10[id - 1].0 += e * e;
                sq10[id - 1].1 += 1;
                peak10[id - 1] = peak10[id - 1].max(e);
            }
            if id == FAULTED && v.t >= 5.0 {
                sq5.0 += e * e;
                sq5.1 += 1;
            }
            let tau = out.tau[0];
            effort += tau * tau;
            count += 1;
            if let Some(p) = last[id - 1] {
                tv[id - 1] += (tau - p).abs();
            }
            last[id - 1] = Some(tau);
            if tau.abs() >= tau_max - 1e-12 {
                saturated += 1;
            }
            if let Some(k) = sigma_ix {
                sigma_end[id - 1] = out.diag[k];
                if (v.t - mid).abs() < 0.5 * period {
                    sigma_mid[id - 1] = out.diag[k];
                }
            }
        }
    })?;
    let rms = |(a, b): (f64, u64)| (a / b.max(1) as f64).sqrt();
    let chatter: Vec<f64> = tv.iter().map(|x| x / s.duration_s).collect();
    Ok(Metrics {
        rms10: sq10.iter().copied().map(rms).collect(),
        peak10,
        f2_rms5: rms(sq5),
        settle,
        effort: (effort / count.max(1) as f64).sqrt(),
        chatter: chatter.iter().sum::<f64>() / n as f64,
        chatter_f2: chatter[FAULTED - 1],
        saturated: saturated as f64 / count.max(1) as f64,
        min_sep: summary.min_separation,
        sigma_mid,
        sigma_end,
    })
}

/// The mean of runs over seeds 1…`seeds`.
fn averaged(s: &Scenario, seeds: u64) -> anyhow::Result<Metrics> {
    let mut all = Vec::new();
    for seed in 1..=seeds {
        let mut s = s.clone();
        s.seed = seed;
        all.push(run(&s)?);
    }
    let k = all.len() as f64;
    let mean = |f: &dyn Fn(&Metrics) -> f64| all.iter().map(f).sum::<f64>() / k;
    let n = all[0].rms10.len();
    Ok(Metrics {
        rms10: (0..n).map(|i| mean(&|m| m.rms10[i])).collect(),
        peak10: (0..n).map(|i| mean(&|m| m.peak10[i])).collect(),
        f2_rms5: mean(&|m| m.f2_rms5),
        settle: mean(&|m| m.settle),
        effort: mean(&|m| m.effort),
        chatter: mean(&|m| m.chatter),
        chatter_f2: mean(&|m| m.chatter_f2),
        saturated: mean(&|m| m.saturated),
        min_sep: all.iter().map(|m| m.min_sep).fold(f64::INFINITY, f64::min),
        sigma_mid: (0..n).map(|i| mean(&|m| m.sigma_mid[i])).collect(),
        sigma_end: (0..n).map(|i| mean(&|m| m.sigma_end[i])).collect(),
    })
}

/// `s` with law `law` and gains `gains` (TOML, replacing the scenario's).
fn with_law(s: &Scenario, law: &str, gains: &str) -> anyhow::Result<Scenario> {
    let mut s = s.clone();
    s.control.law = law.into();
    s.control.gains = toml::from_str(gains)?;
    Ok(s)
}

/// `s` with `changes` (TOML) merged into its `[control.gains]`.
fn with_gains(s: &Scenario, changes: &str) -> anyhow::Result<Scenario> {
    let mut s = s.clone();
    let t: toml::Table = toml::from_str(changes)?;
    for (k, v) in t {
        s.control.gains.insert(k, v);
    }
    Ok(s)
}

fn mm(x: f64) -> String {
    format!("{:.1}", x * 1e3)
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let s = load()?;
    let seeds = a.seeds.max(1);
    println!(
        "Chapter 5's case (`{SCENARIO}`, {} s), in process, seeds 1–{seeds} averaged (min separation: the smallest \
         over the seeds). Errors in mm; RMS and peak over [10 s, end], F2's also over [5 s, end].\n",
        s.duration_s
    );
    println!(
        "| law | F1 RMS | F2 RMS | F3 RMS | F2 RMS [5 s, end] | peak | settling (5 cm) | drive effort | chattering | \
         drive saturated | min separation |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut base = s.clone();
    base.control.baseline = true;
    let mut rows: Vec<(&str, Option<Scenario>)> = vec![
        ("AFTCC (ch. 5, `aftcc`)", Some(s.clone())),
        (
            "AFTCC `--baseline` (constant σ = 0.1, no adaptation)",
            Some(base),
        ),
    ];
    let itsm = agents::control::ftcc_itsm::NAME;
    let itsm_known = agents::control::registry::find(itsm).is_some();
    rows.push((
        "ITSM (ch. 4, `ftcc_itsm`, ϑ̄ = [0.7, 0.1] N)",
        if itsm_known {
            Some(with_law(&s, itsm, "theta_bar = [0.7, 0.1]")?)
        } else {
            None
        },
    ));
    rows.push((
        "formation (ch. 3 Stage 1, `formation`)",
        Some(with_law(&s, agents::control::formation::NAME, "")?),
    ));
    for (label, scenario) in rows {
        let Some(scenario) = scenario else {
            println!("| {label} | pending | | | | | | | | | |");
            continue;
        };
        let m = averaged(&scenario, seeds)?;
        let peak = m.peak10.iter().copied().fold(0.0, f64::max);
        println!(
            "| {label} | {} | {} | {} | {} | {} | {:.1} s | {:.2} N | {:.0} N/s | {:.1} % | {:.2} m |",
            mm(m.rms10[0]),
            mm(m.rms10[1]),
            mm(m.rms10[2]),
            mm(m.f2_rms5),
            mm(peak),
            m.settle,
            m.effort,
            m.chatter,
            100.0 * m.saturated,
            m.min_sep
        );
    }
    if a.no_study {
        return Ok(0);
    }

    println!(
        "\nThe adaptation (seed 1): F2's and the worst follower's RMS over [10 s, {0} s] and F2's over [5 s, {0} s], \
         in mm; σ_v (the drive's adaptive gain, m/s²) of F1 / F2 / F3 at {0} s, and at {1} s and {2} s of a run ten \
         times as long; F2's chattering over the {0} s run.\n",
        s.duration_s,
        5.0 * s.duration_s,
        10.0 * s.duration_s
    );
    println!(
        "| setting | κ | χ | s₀ | σ_max | filter | F2 RMS | worst RMS | F2 RMS [5 s, end] | σ_v at {} s | at {} s | \
         at {} s | F2 chattering |",
        s.duration_s,
        5.0 * s.duration_s,
        10.0 * s.duration_s
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    // Each alternative starts from the printed adaptation (κ, χ of section 5.4, no dead zone, no
    // cap) and changes one thing; the last row is the scenario as bundled.
    let study: &[(&str, Option<&str>)] = &[
        ("printed (κ, χ of §5.4), receiver filter on", Some("")),
        (
            "printed, no receiver filter (the thesis literally)",
            Some("neighbour_filter_s = 0.0"),
        ),
        ("κ × 10", Some("kappa = [0.02, 0.02]")),
        ("κ × 25", Some("kappa = [0.05, 0.05]")),
        ("dead zone 5 mm", Some("dead_zone = [0.005, 0.005]")),
        ("χ × 10", Some("chi = [0.035, 0.0035]")),
        ("σ_max alone", Some("sigma_max = [0.5, 20.0]")),
        ("**the scenario's**: κ × 10 and σ_max", None),
    ];
    for (label, change) in study {
        let mut v = s.clone();
        if let Some(change) = change {
            v.control.gains.remove("sigma_max");
            v = with_gains(
                &v,
                "kappa = [0.002, 0.002]\nchi = [0.0035, 0.0035]\ndead_zone = [0.0, 0.0]",
            )?;
            v = with_gains(&v, change)?;
        }
        agents::control::validate(&v)?;
        let short = run(&v)?;
        let mut long = v.clone();
        long.duration_s *= 10.0;
        let long = run(&long)?;
        let g = agents::control::aftcc::Gains::from_control(&v.control)?;
        let worst = short.rms10.iter().copied().fold(0.0, f64::max);
        let sig = |x: &[f64]| {
            x.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        println!(
            "| {label} | {} | {} | {} mm | {} | {} s | {} | {} | {} | {} | {} | {} | {:.0} N/s |",
            g.kappa[0],
            g.chi[0],
            mm(g.dead_zone[0]),
            g.sigma_max
                .map_or("none".to_string(), |m| format!("{}", m[0])),
            g.neighbour_filter_s,
            mm(short.rms10[FAULTED - 1]),
            mm(worst),
            mm(short.f2_rms5),
            sig(&short.sigma_end),
            sig(&long.sigma_mid),
            sig(&long.sigma_end),
            short.chatter_f2
        );
    }
    Ok(0)
}
