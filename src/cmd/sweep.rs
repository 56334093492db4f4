//! `fleet sweep-ch4` (hidden): chapter 4's fading sweep, printed as markdown (`docs/ftcc-sweep.md`).
//!
//! Every run is [`crate::inprocess::simulate`] of a bundled chapter 4 scenario (the same code as
//! the processes, in one process) with one thing changed, and the number is the RMS position
//! error of each follower from a fixed time to the end, averaged over seeds 1…`--seeds`:
//!
//! 1. σ from 0 to 0.2 at δ* = 0.45, `ch4-fading` (SMC), with and without the receiver's 1/δ*;
//! 2. δ* from 0.2 to 1 at σ = 0.05, same;
//! 3. the frame: the whole scenario (the leader's path and every initial pose) translated by D
//!    along x, δ* = 0.45, σ = 0.05 — nothing physical changes, but the faded quantities are
//!    absolute world coordinates (eq. 4.11), so their noise grows with ‖p‖;
//! 4. σ for `ch4-fading-faults` (ITSM): vehicle 1 over [8 s, end] with its fault terms, without
//!    them (`--baseline`), and without the 1/δ* compensation.

use plant::Scenario;
use plant::scenario::Path2;

use crate::inprocess;

use crate::bundled;

/// Arguments of `fleet sweep-ch4`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seeds per point (1…N), averaged.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
}

fn load(name: &str) -> anyhow::Result<Scenario> {
    let src = bundled::resolve(name)?;
    let s = Scenario::parse(&src.text, &src.path)?;
    s.validate(&src.path)?;
    Ok(s)
}

/// One change to a scenario.
#[derive(Debug, Clone, Copy)]
struct Point {
    sigma: f64,
    mean: f64,
    shift: f64,
    compensate: bool,
    baseline: bool,
}

impl Point {
    fn base() -> Self {
        Self {
            sigma: 0.05,
            mean: 0.45,
            shift: 0.0,
            compensate: true,
            baseline: false,
        }
    }
}

fn apply(s: &Scenario, p: &Point, seed: u64) -> Scenario {
    let mut s = s.clone();
    s.seed = seed;
    for f in &mut s.fading {
        f.sigma = p.sigma;
        f.mean = p.mean;
    }
    s.control.baseline = p.baseline;
    s.control.gains.insert(
        "compensate_fading".into(),
        toml::Value::Boolean(p.compensate),
    );
    if let Path2::Lissajous { center, .. } = &mut s.leader.path {
        center[0] += p.shift;
    }
    for f in &mut s.followers {
        f.initial.x += p.shift;
    }
    s
}

/// Per follower: (RMS error from `t0`, mean distance from the origin over the same window), m,
/// averaged over seeds 1…`seeds`.
fn measure(s: &Scenario, p: &Point, t0: f64, seeds: u64) -> anyhow::Result<Vec<(f64, f64)>> {
    let n = s.n_followers();
    let mut acc = vec![(0.0, 0.0); n];
    for seed in 1..=seeds {
        let run = apply(s, p, seed);
        let (mut sq, mut dist, mut k) = (vec![0.0; n], vec![0.0; n], 0u64);
        inprocess::simulate(&run, |tv| {
            if tv.t < t0 - 1e-9 {
                return;
            }
            for id in 1..=n {
                let (tr, r) = (&tv.truth[id], &tv.outputs[id].reference);
                sq[id - 1] += (tr.x - r[0]).powi(2) + (tr.y - r[1]).powi(2);
                dist[id - 1] += tr.x.hypot(tr.y);
            }
            k += 1;
        })?;
        for i in 0..n {
            acc[i].0 += (sq[i] / k.max(1) as f64).sqrt() / seeds as f64;
            acc[i].1 += dist[i] / k.max(1) as f64 / seeds as f64;
        }
    }
    Ok(acc)
}

/// E[δ]/δ* of N(δ*, σ²) truncated to (0, 1] (`docs/channel.md`): the bias the receiver's 1/δ*
/// leaves.
fn bias(mean: f64, sigma: f64) -> f64 {
    channel::TruncatedNormal::new(mean, sigma).expectation() / mean
}

fn mm(x: f64) -> String {
    if x >= 1.0 {
        format!("{:.2} m", x)
    } else {
        format!("{:.1}", x * 1e3)
    }
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let seeds = a.seeds.max(1);
    let smc = load("ch4-fading")?;
    let itsm = load("ch4-fading-faults")?;
    let t_smc = smc.expect.settle_s;
    println!("<!-- fleet sweep-ch4 --seeds {seeds} -->");
    println!();
    println!(
        "RMS position error (mm unless marked m) from t = {t_smc} s to the end, mean over seeds 1…{seeds}; \
         every run is `fleet::inprocess::simulate` of the bundled scenario with one change. \
         \"1/δ*\": the receiver divides the faded fields by δ* (eq. 4.11); \"raw\": it uses them as received. \
         E[δ]/δ*: what truncating N(δ*, σ²) to (0, 1] leaves of the mean (1: the division is unbiased)."
    );

    println!();
    println!("### 1. Spread σ, `ch4-fading` (SMC, both follower links faded, δ* = 0.45)");
    println!();
    println!(
        "| σ | E[δ]/δ* | follower 1, 1/δ* | follower 2, 1/δ* | follower 1, raw | follower 2, raw |"
    );
    println!("|---|---|---|---|---|---|");
    for sigma in [0.0, 0.025, 0.05, 0.1, 0.15, 0.2] {
        let on = measure(
            &smc,
            &Point {
                sigma,
                ..Point::base()
            },
            t_smc,
            seeds,
        )?;
        let off = measure(
            &smc,
            &Point {
                sigma,
                compensate: false,
                ..Point::base()
            },
            t_smc,
            seeds,
        )?;
        println!(
            "| {sigma} | {:.4} | {} | {} | {} | {} |",
            bias(0.45, sigma),
            mm(on[0].0),
            mm(on[1].0),
            mm(off[0].0),
            mm(off[1].0)
        );
    }

    println!();
    println!("### 2. Mean δ*, `ch4-fading` (σ = 0.05)");
    println!();
    println!(
        "| δ* | σ/δ* | E[δ]/δ* | follower 1, 1/δ* | follower 2, 1/δ* | follower 1, raw | follower 2, raw |"
    );
    println!("|---|---|---|---|---|---|---|");
    for mean in [0.2, 0.3, 0.45, 0.6, 0.8, 1.0] {
        let on = measure(
            &smc,
            &Point {
                mean,
                ..Point::base()
            },
            t_smc,
            seeds,
        )?;
        let off = measure(
            &smc,
            &Point {
                mean,
                compensate: false,
                ..Point::base()
            },
            t_smc,
            seeds,
        )?;
        println!(
            "| {mean} | {:.3} | {:.4} | {} | {} | {} | {} |",
            0.05 / mean,
            bias(mean, 0.05),
            mm(on[0].0),
            mm(on[1].0),
            mm(off[0].0),
            mm(off[1].0)
        );
    }

    println!();
    println!("### 3. The frame: `ch4-fading` translated by D along x (δ* = 0.45, σ = 0.05, 1/δ*)");
    println!();
    println!(
        "The same fleet on the same path, only further from the world origin that the faded coordinates are measured from."
    );
    println!();
    println!(
        "| D (m) | mean ‖p‖ follower 1 (m) | follower 1 | mean ‖p‖ follower 2 (m) | follower 2 |"
    );
    println!("|---|---|---|---|---|");
    for shift in [0.0, 1.0, 2.0, 3.0, 5.0] {
        let on = measure(
            &smc,
            &Point {
                shift,
                ..Point::base()
            },
            t_smc,
            seeds,
        )?;
        println!(
            "| {shift} | {:.2} | {} | {:.2} | {} |",
            on[0].1,
            mm(on[0].0),
            on[1].1,
            mm(on[1].0)
        );
    }

    let t_itsm = 8.0;
    println!();
    println!(
        "### 4. Spread σ, `ch4-fading-faults` (ITSM, faults on vehicle 1 and link 2 → 1 faded from 8 s, δ* = 0.45): \
         RMS over [{t_itsm} s, end]"
    );
    println!();
    println!(
        "| σ | vehicle 1, FTCC | vehicle 1, `--baseline` | vehicle 1, FTCC raw | vehicle 2, FTCC | vehicle 2, `--baseline` |"
    );
    println!("|---|---|---|---|---|---|");
    for sigma in [0.0, 0.05, 0.1, 0.2] {
        let ft = measure(
            &itsm,
            &Point {
                sigma,
                ..Point::base()
            },
            t_itsm,
            seeds,
        )?;
        let base = measure(
            &itsm,
            &Point {
                sigma,
                baseline: true,
                ..Point::base()
            },
            t_itsm,
            seeds,
        )?;
        let raw = measure(
            &itsm,
            &Point {
                sigma,
                compensate: false,
                ..Point::base()
            },
            t_itsm,
            seeds,
        )?;
        println!(
            "| {sigma} | {} | {} | {} | {} | {} |",
            mm(ft[0].0),
            mm(base[0].0),
            mm(raw[0].0),
            mm(ft[1].0),
            mm(base[1].0)
        );
    }
    Ok(0)
}
