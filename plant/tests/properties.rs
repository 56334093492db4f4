//! Property tests of scenario loading: whatever text a user hands `fleet check` or
//! `fleet run`, [`Scenario::parse`] + [`Scenario::validate`] answer with a scenario or with an
//! error that says what is wrong — never a panic, and never a scenario carrying a NaN or an
//! infinity into the plant, where it would poison every state it touches without a word.
//!
//! Three sources of input: arbitrary text (and a soup of TOML tokens with the scenario's own
//! keys, which gets past the tokenizer far more often), mutations of every bundled scenario
//! (lines deleted or duplicated, values replaced by another type, NaN, ±inf, huge or negative
//! numbers, the text cut at any character), and — exhaustively rather than by chance — every
//! numeric value of every bundled scenario replaced in turn by NaN, +inf and −inf. `[control.gains]`
//! is the agents crate's to validate (`agents/tests/properties.rs` injects there).
//!
//! Failure persistence is off: a case proptest finds is turned into a named test here instead of
//! a regression file beside this one.

use std::path::{Path, PathBuf};

use plant::Scenario;
use plant::scenario::ScenarioError;
use proptest::prelude::*;
use proptest::sample::Index;

/// Every bundled scenario as (file name, text), read from disk so a new one is covered by itself.
fn bundled() -> &'static [(String, String)] {
    static FILES: std::sync::OnceLock<Vec<(String, String)>> = std::sync::OnceLock::new();
    FILES.get_or_init(|| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut v: Vec<(String, String)> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let text = std::fs::read_to_string(&p).unwrap();
                (p.file_name().unwrap().to_string_lossy().into_owned(), text)
            })
            .collect();
        v.sort();
        assert!(
            v.len() >= 8,
            "bundled scenarios missing in {}",
            dir.display()
        );
        v
    })
}

/// Parse and validate, as `fleet check` does before anything else.
fn load(text: &str) -> Result<Scenario, ScenarioError> {
    let path = PathBuf::from("prop.toml");
    let s = Scenario::parse(text, &path)?;
    s.validate(&path)?;
    Ok(s)
}

/// A segment of the path to a value inside a TOML document.
#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn dotted(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s += k,
            Seg::Key(k) => s += &format!(".{k}"),
            Seg::Index(i) => s += &format!("[{i}]"),
        }
    }
    s
}

/// Paths of every number (integer or float) below `v`, except under `control.gains`.
fn numbers(v: &toml::Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path.clone()),
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                numbers(x, path, out);
                path.pop();
            }
        }
        toml::Value::Table(t) => {
            for (k, x) in t {
                if dotted(path) == "control" && k == "gains" {
                    continue;
                }
                path.push(Seg::Key(k.clone()));
                numbers(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at_mut<'a>(v: &'a mut toml::Value, path: &[Seg]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, seg| match seg {
        Seg::Key(k) => &mut v.as_table_mut().unwrap()[k],
        Seg::Index(i) => &mut v.as_array_mut().unwrap()[*i],
    })
}

/// Dotted paths of the non-finite floats an accepted scenario still holds (gains excepted).
fn non_finite(s: &Scenario) -> Vec<String> {
    let v = toml::Value::try_from(s).expect("a scenario serializes to TOML");
    let mut paths = Vec::new();
    numbers(&v, &mut Vec::new(), &mut paths);
    let mut v = v;
    paths
        .into_iter()
        .filter(|p| at_mut(&mut v, p).as_float().is_some_and(|x| !x.is_finite()))
        .map(|p| dotted(&p))
        .collect()
}

/// Whether `word` occurs in `hay` as a whole identifier (not inside a longer one).
fn names(hay: &str, word: &str) -> bool {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    hay.match_indices(word).any(|(i, _)| {
        !hay[..i].chars().next_back().is_some_and(ident)
            && !hay[i + word.len()..].chars().next().is_some_and(ident)
    })
}

/// The property every input must have: a scenario without NaN or infinity, or an error that
/// says something (a parse error has a message; a refusal names a key and says why).
fn check_answer(text: &str) -> Result<(), TestCaseError> {
    match load(text) {
        Ok(s) => {
            let bad = non_finite(&s);
            prop_assert!(bad.is_empty(), "accepted non-finite {bad:?} in:\n{text}");
        }
        Err(ScenarioError::Parse { message, line, .. }) => {
            prop_assert!(
                !message.trim().is_empty(),
                "empty parse message for:\n{text}"
            );
            prop_assert!(line >= 1 && line <= text.lines().count().max(1) + 1);
        }
        Err(ScenarioError::Invalid { key, message, .. }) => {
            prop_assert!(
                !key.is_empty() && !message.trim().is_empty(),
                "{key}: {message}"
            );
        }
        Err(e) => prop_assert!(false, "unexpected error kind {e:?}"),
    }
    Ok(())
}

/// Values a mutation puts in place of another: other types, NaN, infinities, extremes.
const REPLACEMENTS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1.5",
    "-1e9",
    "1e9",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "\"text\"",
    "\"\"",
    "true",
    "[]",
    "[1.0]",
    "[nan, inf, -inf]",
    "[[1.0, 2.0], [3.0]]",
    "{}",
    "{ x = 1.0 }",
    "1979-05-27T07:32:00Z",
    "",
];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(Index),
    DuplicateLine(Index),
    /// The value of a `key = value` line.
    ReplaceValue(Index, &'static str),
    /// One number anywhere in the text, inline tables and arrays included.
    ReplaceNumber(Index, &'static str),
    /// Cut the text at a character (a random byte, moved back to a character boundary).
    Truncate(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let repl = || prop::sample::select(REPLACEMENTS);
    prop_oneof![
        any::<Index>().prop_map(Mutation::DeleteLine),
        any::<Index>().prop_map(Mutation::DuplicateLine),
        (any::<Index>(), repl()).prop_map(|(i, r)| Mutation::ReplaceValue(i, r)),
        (any::<Index>(), repl()).prop_map(|(i, r)| Mutation::ReplaceNumber(i, r)),
        any::<Index>().prop_map(Mutation::Truncate),
    ]
}

/// Byte ranges of the numeric literals of `text` (digits with sign, point, exponent, `_`).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !inside_word {
            let mut j = i + 1;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || matches!(b[j], b'.' | b'e' | b'E' | b'_')
                    || (matches!(b[j], b'-' | b'+') && matches!(b[j - 1], b'e' | b'E')))
            {
                j += 1;
            }
            spans.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    match m {
        Mutation::DeleteLine(i) if !lines.is_empty() => {
            lines.remove(i.index(lines.len()));
            lines.join("\n")
        }
        Mutation::DuplicateLine(i) if !lines.is_empty() => {
            let k = i.index(lines.len());
            lines.insert(k, lines[k]);
            lines.join("\n")
        }
        Mutation::ReplaceValue(i, r) => {
            let assignments: Vec<usize> = (0..lines.len())
                .filter(|&k| !lines[k].trim_start().starts_with('#') && lines[k].contains('='))
                .collect();
            if assignments.is_empty() {
                return text.into();
            }
            let k = assignments[i.index(assignments.len())];
            let key = lines[k].split('=').next().unwrap();
            let line = format!("{key}= {r}");
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            out[k] = line;
            out.join("\n")
        }
        Mutation::ReplaceNumber(i, r) => {
            let spans = number_spans(text);
            if spans.is_empty() {
                return text.into();
            }
            let (a, b) = spans[i.index(spans.len())];
            format!("{}{r}{}", &text[..a], &text[b..])
        }
        Mutation::Truncate(i) => {
            let mut k = i.index(text.len() + 1);
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].into()
        }
        _ => text.into(),
    }
}

/// Tokens of the scenario language, for text that is almost TOML.
const TOKENS: &[&str] = &[
    "\n",
    " ",
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    ".",
    "\"",
    "'",
    "#",
    "name",
    "duration_s",
    "seed",
    "timing",
    "control_period_s",
    "plant_step_s",
    "leader",
    "path",
    "kind",
    "circle",
    "line",
    "lissajous",
    "speed",
    "omega",
    "start",
    "followers",
    "id",
    "offset",
    "initial",
    "x",
    "graph",
    "a",
    "b",
    "faults",
    "vehicle",
    "channel",
    "drive",
    "start_s",
    "end_s",
    "fading",
    "from",
    "to",
    "mean",
    "formation",
    "size",
    "slots",
    "record",
    "every_ticks",
    "control",
    "law",
    "gains",
    "1",
    "0",
    "-1",
    "2.7",
    "0.5",
    "nan",
    "inf",
    "-inf",
    "1e400",
    "\"t\"",
    "true",
];

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    /// Any text at all: unicode, control characters, nothing.
    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        check_answer(&text)?;
    }

    /// Text made of the scenario's own keys and TOML punctuation, so the parser gets past the
    /// first character and deserialization and validation see odd shapes.
    #[test]
    fn token_soup_never_panics(tokens in prop::collection::vec(prop::sample::select(TOKENS), 0..80)) {
        check_answer(&tokens.concat())?;
    }

    /// Every bundled scenario with one to four mutations.
    #[test]
    fn mutated_bundled_scenarios_never_panic(
        file in any::<Index>(),
        muts in prop::collection::vec(mutation(), 1..5),
    ) {
        let files = bundled();
        let (_, original) = &files[file.index(files.len())];
        let text = muts.iter().fold(original.clone(), |t, m| apply(&t, m));
        check_answer(&text)?;
    }
}

/// The bundled scenarios themselves load, or the properties above test nothing but errors.
#[test]
fn bundled_scenarios_load() {
    for (name, text) in bundled() {
        let s = load(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(non_finite(&s).is_empty(), "{name}");
    }
}

/// Every numeric value of every bundled scenario, in turn, set to NaN, +inf and −inf: each is
/// refused, and the refusal names the key (an `Invalid` error whose key or message names it, or
/// a parse error on the line that holds it, for integer keys).
#[test]
fn every_non_finite_value_is_refused_by_name() {
    let mut tried = 0;
    let mut failures = Vec::new();
    for (name, text) in bundled() {
        let doc: toml::Value = toml::from_str(text).unwrap();
        let mut paths = Vec::new();
        numbers(&doc, &mut Vec::new(), &mut paths);
        for path in &paths {
            let leaf = path
                .iter()
                .rev()
                .find_map(|s| match s {
                    Seg::Key(k) => Some(k.clone()),
                    Seg::Index(_) => None,
                })
                .unwrap();
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut doc = doc.clone();
                *at_mut(&mut doc, path) = toml::Value::Float(bad);
                let mutated = toml::to_string(&doc).unwrap();
                tried += 1;
                let verdict = match load(&mutated) {
                    Ok(_) => Some("accepted".to_string()),
                    Err(ScenarioError::Invalid { key, message, .. }) => {
                        let last = key.rsplit('.').next().unwrap_or("");
                        let last = last.split('[').next().unwrap_or("");
                        (last != leaf && !names(&message, &leaf))
                            .then(|| format!("refused as {key}: {message}"))
                    }
                    Err(ScenarioError::Parse { line, message, .. }) => {
                        let at = mutated.lines().nth(line - 1).unwrap_or("");
                        (!names(at, &leaf))
                            .then(|| format!("parse error at line {line} `{at}`: {message}"))
                    }
                    Err(e) => Some(format!("{e}")),
                };
                if let Some(v) = verdict {
                    failures.push(format!("{name}: {} = {bad}: {v}", dotted(path)));
                }
            }
        }
    }
    assert!(tried > 300, "only {tried} values tried");
    assert!(
        failures.is_empty(),
        "{} of {tried} non-finite values not refused by name:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
