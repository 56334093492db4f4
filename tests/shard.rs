//! Campaigns cut into shards as a cluster runs them (`fleet batch --shard`), merged back
//! (`fleet batch merge`), and the Slurm and Kubernetes examples of docs/cluster/ checked against
//! the real command line.

use std::path::Path;
use std::process::{Command, Output};

use crate::batch::read_csv;
use crate::util::{TempDir, bin, describe, fleet, fleet_ok, root};

/// The campaign of these tests: 2 `--set` values × 6 seeds of the default scenario, cut short.
const CAMPAIGN: [&str; 7] = [
    "batch",
    "ch3-formation",
    "--seeds",
    "6",
    "--set",
    "duration_s=1,1.5",
    "--out",
];

fn campaign(out: &str, more: &[&str]) -> Vec<String> {
    CAMPAIGN
        .iter()
        .chain([out].iter())
        .chain(more)
        .map(|s| s.to_string())
        .collect()
}

/// `fleet` with `args` in `dir`, with the schedulers' variables given and every other one of
/// theirs removed (the test may itself run under Slurm).
fn fleet_env(dir: &Path, args: &[String], vars: &[(&str, &str)]) -> Output {
    let mut c = Command::new(bin());
    c.args(args).current_dir(dir);
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(v);
    }
    c.envs(vars.iter().copied());
    c.output().expect("spawn fleet")
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// summary.csv's rows without the wall-clock column (how long a run took is no result).
fn rows_without_wall(path: &Path) -> Vec<Vec<(String, String)>> {
    let (_, rows) = read_csv(path);
    rows.into_iter()
        .map(|r| r.into_iter().filter(|(k, _)| k != "wall_s").collect())
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// One campaign unsharded, then as 3 shards in 3 processes at once: merged, it is the same
/// summary row for row and the same aggregate byte for byte. A shard run again replaces its rows.
/// Merges with a shard missing, doubled, unfinished or of another campaign fail (exit 2) and
/// name the problem.
#[test]
fn a_sharded_campaign_merges_into_the_unsharded_one() {
    let dir = TempDir::new("shard-merge");
    let whole = campaign("whole", &[]);
    fleet_ok(&dir.0, &strs(&whole));
    let shards: Vec<_> = (0..3)
        .map(|k| {
            let args = campaign("parts", &["--shard", &format!("{k}/3")]);
            let child = Command::new(bin())
                .args(&args)
                .current_dir(&dir.0)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            (args, child)
        })
        .collect();
    for (args, child) in shards {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", describe(&strs(&args), &out));
    }
    // Round robin: shard k holds runs k, k+3, …
    let m = json(&dir.path("parts/shard-1-of-3/manifest.json"));
    assert_eq!(m["runs"], serde_json::json!([1, 4, 7, 10]));
    assert_eq!(m["shard"], serde_json::json!({"k": 1, "n": 3}));

    let merge = ["batch", "merge", "parts", "--out", "merged"];
    let out = fleet_ok(&dir.0, &merge);
    let merged = rows_without_wall(&dir.path("merged/summary.csv"));
    assert_eq!(merged.len(), 12, "{}", describe(&merge, &out));
    assert_eq!(merged, rows_without_wall(&dir.path("whole/summary.csv")));
    for f in ["aggregate.csv", "aggregate.json", "manifest.json"] {
        assert_eq!(
            std::fs::read_to_string(dir.path(&format!("merged/{f}"))).unwrap(),
            std::fs::read_to_string(dir.path(&format!("whole/{f}"))).unwrap(),
            "{f}"
        );
    }

    // A preempted shard, run again: its rows are replaced, not added.
    fleet_ok(&dir.0, &strs(&campaign("parts", &["--shard", "1/3"])));
    let (_, rows) = read_csv(&dir.path("parts/shard-1-of-3/summary.csv"));
    assert_eq!(rows.len(), 4);
    fleet_ok(&dir.0, &["batch", "merge", "parts", "--out", "again"]);
    assert_eq!(
        rows_without_wall(&dir.path("again/summary.csv")),
        rows_without_wall(&dir.path("whole/summary.csv"))
    );

    // Another campaign's shard 1: other `--set` values.
    let mut other = campaign("other", &["--shard", "1/3"]);
    other[5] = "duration_s=1,2".into();
    fleet_ok(&dir.0, &strs(&other));
    std::fs::create_dir_all(dir.path("dup")).unwrap();
    copy_dir(
        &dir.path("parts/shard-1-of-3"),
        &dir.path("dup/shard-1-of-3"),
    );
    copy_dir(
        &dir.path("parts/shard-2-of-3"),
        &dir.path("unfinished/shard-2-of-3"),
    );
    let m = dir.path("unfinished/shard-2-of-3/manifest.json");
    let mut v = json(&m);
    v["done"] = serde_json::json!(2);
    std::fs::write(&m, v.to_string()).unwrap();

    let p = |s: &str| format!("parts/shard-{s}");
    for (args, named) in [
        (
            vec![p("0-of-3"), p("2-of-3")],
            "shard 1 of 3 missing".to_string(),
        ),
        (
            vec!["parts".into(), "dup".into()],
            "shard 1/3 is given twice".into(),
        ),
        (
            vec![p("0-of-3"), "other/shard-1-of-3".into(), p("2-of-3")],
            "belongs to another campaign".into(),
        ),
        (
            vec![p("0-of-3"), p("1-of-3"), "unfinished/shard-2-of-3".into()],
            "shard 2/3 in unfinished/shard-2-of-3 is incomplete".into(),
        ),
    ] {
        let mut a: Vec<String> = vec!["batch".into(), "merge".into()];
        a.extend(args);
        a.extend(["--out".into(), "refused".into()]);
        let out = fleet(&dir.0, &strs(&a));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}", describe(&strs(&a), &out));
        assert!(err.contains(&named), "`{named}` in: {err}");
        assert!(!dir.path("refused/summary.csv").exists());
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// `--shard auto` under a Slurm array's and a Kubernetes Indexed Job's variables runs the shard
/// they name, and says where it found it.
#[test]
fn shard_auto_reads_slurm_and_kubernetes() {
    let dir = TempDir::new("shard-auto");
    let args: Vec<String> = [
        "batch",
        "ch3-formation",
        "--seeds",
        "4",
        "--set",
        "duration_s=0.5",
        "--shard",
        "auto",
        "--out",
        "slurm",
    ]
    .map(String::from)
    .to_vec();
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ];
    let out = fleet_env(&dir.0, &args, &slurm);
    assert!(out.status.success(), "{}", describe(&strs(&args), &out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("SLURM_ARRAY_TASK_ID=1"));
    let m = json(&dir.path("slurm/shard-1-of-4/manifest.json"));
    assert_eq!(
        (m["shard"].clone(), m["runs"].clone(), m["done"].clone()),
        (
            serde_json::json!({"k": 1, "n": 4}),
            serde_json::json!([1]),
            serde_json::json!(1)
        )
    );
    let (_, rows) = read_csv(&dir.path("slurm/shard-1-of-4/summary.csv"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["seed"], "2");

    let mut k8s = args.clone();
    k8s[7] = "auto/4".into();
    k8s[9] = "k8s".into();
    let out = fleet_env(&dir.0, &k8s, &[("JOB_COMPLETION_INDEX", "3")]);
    assert!(out.status.success(), "{}", describe(&strs(&k8s), &out));
    let m = json(&dir.path("k8s/shard-3-of-4/manifest.json"));
    assert_eq!(m["shard"], serde_json::json!({"k": 3, "n": 4}));
    // Without N, Kubernetes' index alone is refused, naming what to add.
    let out = fleet_env(&dir.0, &args, &[("JOB_COMPLETION_INDEX", "3")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--shard auto/N"));
}

/// The words of a shell command line: whitespace-separated, double and single quotes removed,
/// `$CAMPAIGN` (and `"$CAMPAIGN"`) given a value.
fn words(line: &str, campaign: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut w = String::new();
    let mut quote: Option<char> = None;
    for c in line.chars() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, c) if c.is_whitespace() => {
                if !w.is_empty() {
                    out.push(std::mem::take(&mut w));
                }
            }
            (_, c) => w.push(c),
        }
    }
    if !w.is_empty() {
        out.push(w);
    }
    out.into_iter()
        .map(|w| w.replace("$CAMPAIGN", campaign))
        .collect()
}

/// The Slurm script: its array has 32 tasks, and its `fleet batch` line, run as task 5 of them
/// through the real command line (`--dry-run`), is a valid campaign that takes shard 5 of 32
/// from Slurm's variables. A merge follows the array.
#[test]
fn the_slurm_script_runs_fleet_batch_shard_auto() {
    let dir = TempDir::new("shard-slurm");
    let text = std::fs::read_to_string(root().join("docs/cluster/slurm-campaign.sbatch")).unwrap();
    let array = text
        .lines()
        .find_map(|l| l.strip_prefix("#SBATCH --array="))
        .expect("an #SBATCH --array line");
    let (lo, hi) = array.split_once('-').expect("--array=LO-HI");
    let tasks = hi.parse::<usize>().unwrap() - lo.parse::<usize>().unwrap() + 1;
    assert_eq!(tasks, 32);
    // Continuation lines joined, the `fleet batch …` command found.
    let joined = text.replace("\\\n", " ");
    let line = joined
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("fleet batch") && !l.contains("merge"))
        .expect("a `fleet batch` line");
    let mut args = words(line, "campaign");
    assert_eq!(args.remove(0), "fleet");
    assert!(args.windows(2).any(|w| w == ["--shard", "auto"]), "{line}");
    args.push("--dry-run".into());
    let count = tasks.to_string();
    let out = fleet_env(
        &dir.0,
        &args,
        &[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", lo),
            ("SLURM_ARRAY_TASK_COUNT", &count),
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", describe(&strs(&args), &out));
    assert!(stdout.contains("(shard 5/32)"), "{stdout}");
    assert!(!dir.path("campaign").exists(), "a dry run wrote files");
    assert!(
        joined.contains("fleet batch merge") && joined.contains("afterok"),
        "the merge after the array"
    );
}

/// The Kubernetes manifest: an Indexed Job whose `completions` is the N of its `--shard auto/N`,
/// whose `--out` is a mounted volume, and whose command, run as index 7 through the real command
/// line (`--dry-run`), takes shard 7 of N; and a second Job that merges that volume.
#[test]
fn the_kubernetes_manifest_is_an_indexed_job_of_fleet_batch() {
    use yaml_rust2::{Yaml, YamlLoader};
    let dir = TempDir::new("shard-k8s");
    let text = std::fs::read_to_string(root().join("docs/cluster/k8s-campaign.yaml")).unwrap();
    let docs = YamlLoader::load_from_str(&text).expect("valid YAML");
    let jobs: Vec<&Yaml> = docs
        .iter()
        .filter(|d| d["kind"].as_str() == Some("Job"))
        .collect();
    assert_eq!(jobs.len(), 2, "the shards' Job and the merge's");
    let shards = jobs
        .iter()
        .find(|j| j["spec"]["completionMode"].as_str() == Some("Indexed"))
        .expect("an Indexed Job");
    assert_eq!(shards["apiVersion"].as_str(), Some("batch/v1"));
    let n = shards["spec"]["completions"].as_i64().expect("completions");
    let pod = &shards["spec"]["template"]["spec"];
    assert_eq!(pod["restartPolicy"].as_str(), Some("Never"));
    let container = &pod["containers"][0];
    let cmd: Vec<String> = container["command"]
        .as_vec()
        .expect("a command list")
        .iter()
        .map(|c| c.as_str().expect("string words").to_string())
        .collect();
    assert_eq!(&cmd[..2], ["fleet", "batch"]);
    let at = |flag: &str| {
        cmd.iter()
            .position(|c| c == flag)
            .map(|i| cmd[i + 1].clone())
    };
    assert_eq!(at("--shard"), Some(format!("auto/{n}")));
    let out_dir = at("--out").expect("--out");
    let mounts: Vec<&str> = container["volumeMounts"]
        .as_vec()
        .expect("volumeMounts")
        .iter()
        .filter_map(|m| m["mountPath"].as_str())
        .collect();
    assert!(mounts.contains(&out_dir.as_str()), "{out_dir} is mounted");
    let mut args: Vec<String> = cmd[1..].to_vec();
    let i = args.iter().position(|a| a == "--out").unwrap();
    args[i + 1] = "campaign".into();
    args.push("--dry-run".into());
    let out = fleet_env(&dir.0, &args, &[("JOB_COMPLETION_INDEX", "7")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", describe(&strs(&args), &out));
    assert!(stdout.contains(&format!("(shard 7/{n})")), "{stdout}");

    let merge = jobs
        .iter()
        .find(|j| j["spec"]["completionMode"].is_badvalue())
        .expect("the merge Job");
    let words: Vec<&str> = merge["spec"]["template"]["spec"]["containers"][0]["command"]
        .as_vec()
        .expect("a command list")
        .iter()
        .filter_map(|c| c.as_str())
        .collect();
    assert_eq!(&words[..3], ["fleet", "batch", "merge"]);
    assert_eq!(words[3], out_dir, "it merges the shards' volume");
}
