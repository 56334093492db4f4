//! `--shard K/N`: the K-th of N disjoint parts of a campaign, for a cluster's job array.
//!
//! Run `i` of the campaign's list (combinations × seeds, [`super::plan::Run::index`]) belongs to
//! shard `i mod N`. Round robin rather than N contiguous blocks: a campaign's runs grow longer or
//! shorter with the `--set` values (a longer `duration_s`, a harder fault), and dealing them out
//! like cards gives every shard a share of each combination, so the shards end together. The
//! parts are disjoint and cover the list exactly once, whatever N.
//!
//! `--shard auto` reads K and N from the scheduler: Slurm job arrays (`SLURM_ARRAY_TASK_ID`
//! counted from `SLURM_ARRAY_TASK_MIN`, and `SLURM_ARRAY_TASK_COUNT`), or a Kubernetes Indexed
//! Job (`JOB_COMPLETION_INDEX`; Kubernetes does not tell a pod how many completions its job has,
//! so N comes from `--shard auto/N`, as it may for Slurm too).

use std::fmt;

/// Shard `k` of `n` (0 ≤ k < n).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(super) struct Shard {
    pub(super) k: usize,
    pub(super) n: usize,
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// Whether run `index` of the campaign is this shard's.
    pub(super) fn holds(&self, index: usize) -> bool {
        index % self.n == self.k
    }

    /// The directory of this shard's files under the campaign's `--out`.
    pub(super) fn dir_name(&self) -> String {
        format!("shard-{}-of-{}", self.k, self.n)
    }
}

/// What `--shard` said: a shard, or `auto` with an optional N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardArg {
    Fixed(usize, usize),
    Auto(Option<usize>),
}

/// Parse `K/N`, `auto` or `auto/N` (clap's value parser).
pub fn parse(s: &str) -> Result<ShardArg, String> {
    let (k, n) = match s.split_once('/') {
        Some((k, n)) => (k.trim(), Some(n.trim())),
        None => (s.trim(), None),
    };
    let n = n
        .map(|n| match n.parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(format!("N must be a whole number ≥ 1, got `{n}`")),
        })
        .transpose()?;
    if k == "auto" {
        return Ok(ShardArg::Auto(n));
    }
    let Some(n) = n else {
        return Err(format!("expected K/N, auto or auto/N, got `{s}`"));
    };
    match k.parse::<usize>() {
        Ok(k) if k < n => Ok(ShardArg::Fixed(k, n)),
        Ok(k) => Err(format!("K counts from 0 and must be below N: {k}/{n}")),
        Err(_) => Err(format!("K must be a whole number, got `{k}`")),
    }
}

/// The shard `arg` names, with where K and N came from; `env` looks a variable up.
pub(super) fn resolve(
    arg: ShardArg,
    env: impl Fn(&str) -> Option<String>,
) -> Result<(Shard, String), String> {
    let var = |name: &str| -> Result<Option<usize>, String> {
        env(name)
            .map(|v| {
                v.trim()
                    .parse::<usize>()
                    .map_err(|_| format!("{name}={v} is not a whole number"))
            })
            .transpose()
    };
    let (k, n, from) = match arg {
        ShardArg::Fixed(k, n) => (k, n, "--shard".to_string()),
        ShardArg::Auto(given) => {
            if let Some(id) = var("SLURM_ARRAY_TASK_ID")? {
                let min = var("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
                let count = var("SLURM_ARRAY_TASK_COUNT")?;
                let n = match (given, count) {
                    (Some(g), Some(c)) if g != c => {
                        return Err(format!(
                            "--shard auto/{g}, but SLURM_ARRAY_TASK_COUNT={c}: which is it?"
                        ));
                    }
                    (Some(n), _) | (None, Some(n)) => n,
                    (None, None) => {
                        return Err("--shard auto: SLURM_ARRAY_TASK_ID is set but not \
                                    SLURM_ARRAY_TASK_COUNT; give N as --shard auto/N"
                            .into());
                    }
                };
                let k = id.checked_sub(min).ok_or_else(|| {
                    format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}")
                })?;
                (
                    k,
                    n,
                    format!(
                        "SLURM_ARRAY_TASK_ID={id}{}, N = {n}",
                        if min > 0 {
                            format!(" − SLURM_ARRAY_TASK_MIN={min}")
                        } else {
                            String::new()
                        }
                    ),
                )
            } else if let Some(k) = var("JOB_COMPLETION_INDEX")? {
                let Some(n) = given else {
                    return Err("--shard auto: JOB_COMPLETION_INDEX is set (a Kubernetes \
                                Indexed Job), which does not say how many completions there \
                                are; give N as --shard auto/N (the job's `completions`)"
                        .into());
                };
                (
                    k,
                    n,
                    format!("JOB_COMPLETION_INDEX={k}, N = {n} from --shard"),
                )
            } else {
                return Err(
                    "--shard auto: neither SLURM_ARRAY_TASK_ID (a Slurm job array) \
                            nor JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) is set"
                        .into(),
                );
            }
        }
    };
    if k >= n {
        return Err(format!(
            "shard {k} of {n} ({from}): K counts from 0 and must be below N (a Slurm array \
             with a step, or an array that is not 0…N−1 from its minimum?)"
        ));
    }
    Ok((Shard { k, n }, from))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn the_shards_cover_the_list_exactly_once() {
        for n in 1..7 {
            for i in 0..50 {
                let owners = (0..n).filter(|&k| Shard { k, n }.holds(i)).count();
                assert_eq!(owners, 1, "run {i}, {n} shards");
            }
        }
    }

    #[test]
    fn shard_arguments_parse_or_say_why_not() {
        assert_eq!(parse("1/3"), Ok(ShardArg::Fixed(1, 3)));
        assert_eq!(parse("auto"), Ok(ShardArg::Auto(None)));
        assert_eq!(parse("auto/8"), Ok(ShardArg::Auto(Some(8))));
        for (bad, why) in [
            ("3/3", "below N"),
            ("1/0", "≥ 1"),
            ("x/2", "whole number"),
            ("2", "K/N"),
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn auto_reads_slurm_and_kubernetes() {
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        let (s, from) = resolve(ShardArg::Auto(None), env(&slurm)).unwrap();
        assert_eq!(s, Shard { k: 1, n: 4 });
        assert!(from.contains("SLURM_ARRAY_TASK_ID=1"), "{from}");
        // An array numbered 1…4 is shards 0…3.
        let from_one = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        let (s, _) = resolve(ShardArg::Auto(None), env(&from_one)).unwrap();
        assert_eq!(s, Shard { k: 3, n: 4 });
        let k8s = [("JOB_COMPLETION_INDEX", "2")];
        let (s, from) = resolve(ShardArg::Auto(Some(3)), env(&k8s)).unwrap();
        assert_eq!(s, Shard { k: 2, n: 3 });
        assert!(from.contains("JOB_COMPLETION_INDEX=2"), "{from}");
        let e = resolve(ShardArg::Auto(None), env(&k8s)).unwrap_err();
        assert!(e.contains("auto/N"), "{e}");
        let e = resolve(ShardArg::Auto(Some(3)), env(&slurm)).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT=4"), "{e}");
        let e = resolve(ShardArg::Auto(None), env(&[])).unwrap_err();
        assert!(e.contains("neither"), "{e}");
        let e = resolve(
            ShardArg::Auto(Some(2)),
            env(&[("JOB_COMPLETION_INDEX", "2")]),
        )
        .unwrap_err();
        assert!(e.contains("below N"), "{e}");
    }
}
