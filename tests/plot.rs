//! `fleet plot` on real logs of three bundled fault scenarios, and the campaign figure of
//! `fleet batch`: every figure is written as a PNG that Python's own zlib decodes to the size its
//! IHDR states (twice the SVG's) and an SVG that Python's XML parser reads, rooted at `<svg>`;
//! the error figure's data (`error.csv`) gives back the report's `rms_error_m` and `max_error_m`
//! over [`settle_s`, end]; the figures show what their scenario does (exclusion, faults, σ);
//! bad input is exit status 2. Runs are shortened (the faults still inside them), and
//! `settle_s` moved into them where the scenario's lies past the end.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::util::{TempDir, describe, fleet, fleet_ok, report, test_python};

/// Reads each PNG and SVG named on the command line with nothing but Python's standard library;
/// prints one JSON object per file, or exits 1 naming what is wrong.
const CHECK: &str = r#"
import json, struct, sys, zlib
import xml.etree.ElementTree as ET
for path in sys.argv[1:]:
    data = open(path, 'rb').read()
    if path.endswith('.png'):
        assert data[:8] == b'\x89PNG\r\n\x1a\n', path + ': not a PNG signature'
        pos, chunks, idat = 8, [], b''
        while pos < len(data):
            n, kind = struct.unpack('>I4s', data[pos:pos + 8])
            body = data[pos + 8:pos + 8 + n]
            crc, = struct.unpack('>I', data[pos + 8 + n:pos + 12 + n])
            assert zlib.crc32(kind + body) == crc, f'{path}: bad CRC in {kind}'
            chunks.append(kind)
            if kind == b'IHDR':
                w, h, depth, ctype = struct.unpack('>IIBB', body[:10])
            if kind == b'IDAT':
                idat += body
            pos += 12 + n
        assert chunks[0] == b'IHDR' and chunks[-1] == b'IEND', f'{path}: {chunks}'
        channels = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
        raw = zlib.decompress(idat)
        assert depth == 8 and len(raw) == h * (1 + w * channels), f'{path}: {len(raw)} bytes'
        print(json.dumps({'file': path, 'width': w, 'height': h}))
    else:
        root = ET.fromstring(data)
        assert root.tag.endswith('svg'), f'{path}: root {root.tag}'
        texts = [t.text or '' for t in root.iter() if t.tag.endswith('text')]
        print(json.dumps({'file': path, 'width': int(root.get('width')),
                          'height': int(root.get('height')), 'texts': texts}))
"#;

/// Every file of `files` checked by [`CHECK`], by path.
fn check_images(files: &[PathBuf]) -> BTreeMap<PathBuf, serde_json::Value> {
    let out = Command::new(test_python())
        .arg("-c")
        .arg(CHECK)
        .args(files)
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (PathBuf::from(v["file"].as_str().unwrap()), v)
        })
        .collect()
}

/// Each figure's PNG and SVG exist, parse, and agree in size (the PNG at twice the SVG's);
/// returns every SVG's text, by figure.
fn check_figures(dir: &Path, names: &[&str]) -> BTreeMap<String, String> {
    let files: Vec<PathBuf> = names
        .iter()
        .flat_map(|n| [dir.join(format!("{n}.png")), dir.join(format!("{n}.svg"))])
        .collect();
    for f in &files {
        assert!(f.is_file(), "{} was not written", f.display());
    }
    let checked = check_images(&files);
    let mut texts = BTreeMap::new();
    for n in names {
        let png = &checked[&dir.join(format!("{n}.png"))];
        let svg = &checked[&dir.join(format!("{n}.svg"))];
        assert_eq!(png["width"], svg["width"].as_u64().unwrap() * 2, "{n}");
        assert_eq!(png["height"], svg["height"].as_u64().unwrap() * 2, "{n}");
        assert!(svg["width"].as_u64().unwrap() >= 400, "{n}: {svg}");
        let text: Vec<&str> = svg["texts"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|t| t.as_str())
            .collect();
        texts.insert(n.to_string(), text.join("\n"));
    }
    texts
}

/// `error.csv`'s RMS and max per follower over [settle_s, end] are the report's.
fn check_error_data(dir: &Path, report: &serde_json::Value) {
    let text = std::fs::read_to_string(dir.join("error.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("vehicle,t_s,error_m"));
    let mut series: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), 3, "{l}");
        series
            .entry(f[0].to_string())
            .or_default()
            .push((f[1].parse().unwrap(), f[2].parse().unwrap()));
    }
    let settle = report["settle_s"].as_f64().unwrap();
    let followers: Vec<&serde_json::Value> = report["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["role"] == "follower")
        .collect();
    assert!(!followers.is_empty());
    for v in followers {
        let id = v["id"].as_str().unwrap();
        let window: Vec<f64> = series[id]
            .iter()
            .filter(|(t, _)| *t >= settle)
            .map(|(_, e)| *e)
            .collect();
        assert!(!window.is_empty(), "car {id}: no sample after settle_s");
        let rms = (window.iter().map(|e| e * e).sum::<f64>() / window.len() as f64).sqrt();
        let max = window.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (want_rms, want_max) = (
            v["rms_error_m"].as_f64().unwrap(),
            v["max_error_m"].as_f64().unwrap(),
        );
        assert!(
            (rms - want_rms).abs() <= 1e-9,
            "car {id}: RMS {rms} vs {want_rms}"
        );
        assert!(
            (max - want_max).abs() <= 1e-9,
            "car {id}: max {max} vs {want_max}"
        );
    }
}

/// Run `scenario` shortened by `set`, plot its log; check the figures `names` and the error
/// data; returns the SVGs' texts and `fleet plot`'s output.
fn plot_run(name: &str, set: &[&str], names: &[&str]) -> (BTreeMap<String, String>, String) {
    let dir = TempDir::new(&format!("plot-{name}"));
    let log = dir.path(&format!("{name}.mcap"));
    let log_s = log.to_string_lossy().to_string();
    let mut args = vec!["run", name, "--out", &log_s];
    for s in set {
        args.extend(["--set", s]);
    }
    fleet_ok(&dir.0, &args);
    let figs = dir.path("figures");
    let figs_s = figs.to_string_lossy().to_string();
    let out = fleet_ok(&dir.0, &["plot", &log_s, "--out", &figs_s]);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    for n in names {
        assert!(
            stdout.contains(&format!("{n}.png")),
            "{n}.png not listed:\n{stdout}"
        );
    }
    let texts = check_figures(&figs, names);
    check_error_data(&figs, &report(&dir.0, &log));
    (texts, stdout)
}

#[test]
fn ch3_severe_fault_shows_the_exclusion() {
    let (texts, stdout) = plot_run(
        "ch3-severe-fault",
        &["duration_s=14.5", "expect.settle_s=13.5"],
        &["paths", "error", "faults", "inputs", "internals"],
    );
    assert!(stdout.contains("delta: no link fades"), "{stdout}");
    for fig in ["paths", "error"] {
        assert!(texts[fig].contains("excluded"), "{fig}: {}", texts[fig]);
        assert!(texts[fig].contains("fault onset"), "{fig}: {}", texts[fig]);
    }
    assert!(texts["error"].contains("settle_s"), "{}", texts["error"]);
    assert!(
        texts["internals"].contains("DFTFC health"),
        "{}",
        texts["internals"]
    );
    assert!(
        texts["faults"].contains("Car 2, drive"),
        "{}",
        texts["faults"]
    );
    assert!(
        texts["inputs"].contains("τ_max = 0.25 N·m"),
        "{}",
        texts["inputs"]
    );
}

#[test]
fn ch4_fading_faults_shows_the_faded_link() {
    let (texts, _) = plot_run(
        "ch4-fading-faults",
        &["duration_s=10", "expect.settle_s=9"],
        &["paths", "error", "faults", "delta", "inputs", "internals"],
    );
    assert!(texts["delta"].contains("link 2 → 1"), "{}", texts["delta"]);
    for input in ["Car 1, drive", "Car 1, steering"] {
        assert!(texts["faults"].contains(input), "{}", texts["faults"]);
    }
    for series in ["s drive", "s steering", "car 2"] {
        assert!(
            texts["internals"].contains(series),
            "{}",
            texts["internals"]
        );
    }
}

#[test]
fn ch5_figure8_shows_the_adaptive_gains() {
    let (texts, _) = plot_run(
        "ch5-figure8",
        &["duration_s=6", "expect.settle_s=5"],
        &["paths", "error", "faults", "delta", "inputs", "internals"],
    );
    for series in ["σ drive", "σ steering", "car 3"] {
        assert!(
            texts["internals"].contains(series),
            "{}",
            texts["internals"]
        );
    }
    assert!(texts["delta"].contains("link 1 → 3"), "{}", texts["delta"]);
    assert!(texts["paths"].contains("leader L"), "{}", texts["paths"]);
}

/// Not a file, a directory, not an MCAP, an MCAP without the per-tick topics: exit 2, named.
#[test]
fn bad_input_is_exit_2_with_a_reason() {
    let dir = TempDir::new("plot-bad");
    std::fs::write(dir.path("notes.mcap"), "not a log\n").unwrap();
    dir.unreadable("notes.mcap");
    // A fleet log's metadata without one message: the scenario and run of a real log.
    let log = dir.path("real.mcap");
    let log_s = log.to_string_lossy().to_string();
    fleet_ok(
        &dir.0,
        &[
            "run",
            "ch3-formation",
            "--out",
            &log_s,
            "--set",
            "duration_s=0.2",
        ],
    );
    let bytes = std::fs::read(&log).unwrap();
    let empty = dir.path("empty.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&empty).unwrap(),
        ))
        .unwrap();
        for rec in mcap::read::LinearReader::new(&bytes).unwrap() {
            if let mcap::records::Record::Metadata(m) = rec.unwrap() {
                w.write_metadata(&m).unwrap();
            }
        }
        w.finish().unwrap();
    }
    std::fs::remove_file(&log).unwrap();
    // Without a chunk, @mcap/core's indexed reader refuses it too.
    dir.unreadable("empty.mcap");
    for (arg, reason) in [
        ("missing.mcap", "no such file"),
        (".", "a directory"),
        ("notes.mcap", "notes.mcap"),
        ("empty.mcap", "no messages on /plant/vehicles/<id>/state"),
    ] {
        let args = ["plot", arg];
        let out = fleet(&dir.0, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
        assert!(err.contains(reason), "`{reason}` in: {err}");
    }
}

/// `fleet batch` leaves its campaign figure beside the aggregate, and names it.
#[test]
fn batch_writes_the_campaign_figure() {
    let dir = TempDir::new("plot-batch");
    let args = [
        "batch",
        "ch3-formation",
        "--seeds",
        "2",
        "--set",
        "duration_s=0.6",
        "--set",
        "expect.settle_s=0.3,0.4",
        "--out",
        "camp",
    ];
    let out = fleet_ok(&dir.0, &args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("campaign.png"), "{}", describe(&args, &out));
    let texts = check_figures(&dir.path("camp"), &["campaign"]);
    for label in [
        "success rate [%]",
        "expect.settle_s",
        "0.3",
        "0.4",
        "mean",
        "p95",
    ] {
        assert!(
            texts["campaign"].contains(label),
            "{label}: {}",
            texts["campaign"]
        );
    }
}
