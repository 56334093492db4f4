//! `--set KEY=VALUE`: changing one key of a scenario from the command line, for `fleet run` and
//! `fleet batch` alike, so that a campaign row can be re-run by hand with the exact same change.
//!
//! The change is made to the parsed TOML *before* it becomes a [`Scenario`], so a set value goes
//! through exactly the checks a value written in the file does (unknown keys, types, ranges,
//! the graph, the gains), and an error names the `--set` key that caused it.
//!
//! Syntax (docs/campaigns.md):
//!
//! - `KEY` is a dotted path of bare TOML keys from the top of the scenario:
//!   `duration_s`, `control.gains.alpha`, `noise.position_m`. A segment made of digits indexes an
//!   array, 0-based, in file order: `fading.0.sigma` is the `sigma` of the first `[[fading]]`,
//!   `vehicle.tau_max.0` the first entry of `tau_max`. Missing tables on the way are created
//!   (so a gain the file does not mention can be set); array indices must exist.
//! - `VALUE` is a TOML value (`3`, `0.05`, `true`, `"dftfc"`, `[3.0, 20.0]`,
//!   `{ constant = -0.1 }`); anything that does not parse as one is taken as a string, so
//!   `control.law=dftfc` works unquoted.
//! - `fleet batch` takes several values, `KEY=V1,V2,…`, split at commas outside brackets, braces
//!   and quotes (`control.gains.k1=[3,20],[4,20]` is two values).

use std::path::Path;

use plant::{Scenario, ScenarioError};

/// One `KEY=VALUE`.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The dotted key.
    pub key: String,
    /// The value as written (for CSV columns and re-run commands).
    pub text: String,
    /// The value as TOML.
    pub value: toml::Value,
}

impl Setting {
    /// `KEY=VALUE` as an argument of `--set`.
    pub fn arg(&self) -> String {
        format!("{}={}", self.key, self.text)
    }
}

/// A `--set KEY=V1,V2,…`: one key and the values to try.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The dotted key.
    pub key: String,
    /// Each value, as written and as TOML.
    pub values: Vec<Setting>,
}

/// Parse `KEY=V1,V2,…`; the message names the spec and what is wrong with it.
pub fn parse_spec(spec: &str) -> Result<Spec, String> {
    let Some((key, rest)) = spec.split_once('=') else {
        return Err(format!("--set {spec}: expected KEY=VALUE"));
    };
    let key = key.trim();
    check_key(key).map_err(|m| format!("--set {spec}: {m}"))?;
    let texts = split_values(rest).map_err(|m| format!("--set {spec}: {m}"))?;
    if texts.is_empty() || texts.iter().any(|t| t.is_empty()) {
        return Err(format!("--set {spec}: an empty value"));
    }
    Ok(Spec {
        key: key.to_string(),
        values: texts
            .into_iter()
            .map(|text| Setting {
                key: key.to_string(),
                value: parse_value(&text),
                text,
            })
            .collect(),
    })
}

/// Parse several specs, refusing a key given twice.
pub fn parse_specs(specs: &[String]) -> Result<Vec<Spec>, String> {
    let mut out: Vec<Spec> = Vec::new();
    for s in specs {
        let spec = parse_spec(s)?;
        if out.iter().any(|o| o.key == spec.key) {
            return Err(format!(
                "--set {}: the key is given twice; list every value in one --set {}=V1,V2,…",
                spec.key, spec.key
            ));
        }
        out.push(spec);
    }
    Ok(out)
}

fn check_key(key: &str) -> Result<(), String> {
    if key.is_empty() {
        return Err("an empty key".into());
    }
    for seg in key.split('.') {
        if seg.is_empty() {
            return Err(format!("`{key}` has an empty segment"));
        }
        if !seg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(format!(
                "`{seg}` in `{key}` is not a bare key (letters, digits, `_`, `-`)"
            ));
        }
    }
    Ok(())
}

/// Split at commas outside `[]`, `{}` and quotes.
fn split_values(s: &str) -> Result<Vec<String>, String> {
    let (mut out, mut cur) = (Vec::new(), String::new());
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    for c in s.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        if depth < 0 {
            return Err("unbalanced brackets".into());
        }
        cur.push(c);
    }
    if quote.is_some() || depth != 0 {
        return Err("unbalanced brackets or quotes".into());
    }
    out.push(cur.trim().to_string());
    Ok(out)
}

/// A TOML value, or the text as a string when it is not one.
pub fn parse_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .filter(|t| t.len() == 1)
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a datetime",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Set `key` (dotted, see the module documentation) to `value` in `root`.
pub fn set_path(root: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    check_key(key)?;
    let segs: Vec<&str> = key.split('.').collect();
    let mut top = toml::Value::Table(std::mem::take(root));
    let r = set_in(&mut top, "", &segs, value);
    if let toml::Value::Table(t) = top {
        *root = t;
    }
    r
}

fn is_index(seg: &str) -> bool {
    seg.chars().all(|c| c.is_ascii_digit())
}

/// One step of [`set_path`]: `cur` is the value at `here`, `segs` the rest of the key.
fn set_in(
    cur: &mut toml::Value,
    here: &str,
    segs: &[&str],
    value: toml::Value,
) -> Result<(), String> {
    let Some((&seg, rest)) = segs.split_first() else {
        return Ok(());
    };
    let path = if here.is_empty() {
        seg.to_string()
    } else {
        format!("{here}.{seg}")
    };
    let next: &mut toml::Value = match cur {
        toml::Value::Table(t) => {
            if rest.is_empty() {
                t.insert(seg.to_string(), value);
                return Ok(());
            }
            if !t.contains_key(seg) && is_index(rest[0]) {
                return Err(format!(
                    "`{path}` is not in the scenario: an index needs an existing array"
                ));
            }
            t.entry(seg.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        }
        toml::Value::Array(a) => {
            let Ok(i) = seg.parse::<usize>() else {
                return Err(format!(
                    "`{here}` is an array: index it with a number (0-based), not `{seg}`"
                ));
            };
            let len = a.len();
            let Some(e) = a.get_mut(i) else {
                return Err(format!(
                    "`{here}` has {len} entries: index {i} is out of range (0-based)"
                ));
            };
            if rest.is_empty() {
                *e = value;
                return Ok(());
            }
            e
        }
        other => {
            return Err(format!(
                "`{here}` is {}, which has no key `{seg}`",
                type_name(other)
            ));
        }
    };
    set_in(next, &path, rest, value)
}

/// Parse a scenario's TOML text with `settings` applied in order; `path` names the file in
/// errors. Without settings this is [`Scenario::parse`] (errors with line and column).
pub fn parse_scenario(
    text: &str,
    path: &Path,
    settings: &[Setting],
) -> Result<Scenario, ScenarioError> {
    if settings.is_empty() {
        return Scenario::parse(text, path);
    }
    // The file alone first: its own mistakes are reported with their line, not blamed on a
    // `--set`.
    Scenario::parse(text, path)?;
    let mut table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        path: path.into(),
        line: 1,
        column: 1,
        message: e.message().trim().to_string(),
    })?;
    let invalid = |s: &Setting, message: String| ScenarioError::Invalid {
        path: path.into(),
        key: format!("--set {}", s.arg()),
        message,
    };
    let mut scenario = None;
    // One at a time, so that the first setting that breaks the scenario is the one named.
    for s in settings {
        set_path(&mut table, &s.key, s.value.clone()).map_err(|m| invalid(s, m))?;
        let parsed: Scenario = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| invalid(s, e.message().trim().to_string()))?;
        scenario = Some(parsed);
    }
    Ok(scenario.expect("settings is not empty"))
}

/// Quote `arg` for a POSIX shell when it needs it, so a printed command can be pasted.
pub fn shell_quote(arg: &str) -> String {
    if !arg.is_empty()
        && arg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._/=,:+-@%".contains(c))
    {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn paths_reach_tables_arrays_and_new_keys() {
        let mut t = table("a = 1\n[b]\nc = [1, 2]\n[[f]]\nx = 1\n[[f]]\nx = 2\n");
        set_path(&mut t, "a", toml::Value::Integer(5)).unwrap();
        set_path(&mut t, "b.c.1", toml::Value::Integer(7)).unwrap();
        set_path(&mut t, "f.1.x", toml::Value::Integer(9)).unwrap();
        set_path(&mut t, "g.h.i", toml::Value::Boolean(true)).unwrap();
        set_path(&mut t, "f.0.y.z", toml::Value::Integer(3)).unwrap();
        assert_eq!(
            t,
            table(
                "a = 5\n[b]\nc = [1, 7]\n[[f]]\nx = 1\ny = { z = 3 }\n[[f]]\nx = 9\n[g.h]\ni = true\n"
            )
        );
        let e = set_path(&mut t, "f.2.x", toml::Value::Integer(1)).unwrap_err();
        assert!(e.contains("`f` has 2 entries"), "{e}");
        let e = set_path(&mut t, "f.x", toml::Value::Integer(1)).unwrap_err();
        assert!(e.contains("index it with a number"), "{e}");
        let e = set_path(&mut t, "a.b", toml::Value::Integer(1)).unwrap_err();
        assert!(e.contains("`a` is an integer"), "{e}");
        assert!(set_path(&mut t, "a..b", toml::Value::Integer(1)).is_err());
    }

    #[test]
    fn values_split_outside_brackets_and_fall_back_to_strings() {
        let s = parse_spec("control.gains.k1=[3,20], [4, 20]").unwrap();
        assert_eq!(s.values.len(), 2);
        assert_eq!(s.values[1].text, "[4, 20]");
        assert!(s.values[0].value.is_array());
        let s = parse_spec("control.law=dftfc,\"ftcc_smc\"").unwrap();
        assert_eq!(s.values[0].value, toml::Value::String("dftfc".into()));
        assert_eq!(s.values[1].value, toml::Value::String("ftcc_smc".into()));
        assert_eq!(
            parse_spec("duration_s=20").unwrap().values[0].value,
            toml::Value::Integer(20)
        );
        assert!(parse_spec("duration_s").is_err());
        assert!(parse_spec("duration_s=").is_err());
        assert!(parse_spec("a=[1,2").is_err());
        assert!(parse_specs(&["a=1".into(), "a=2".into()]).is_err());
        assert_eq!(shell_quote("a=b,c"), "a=b,c");
        assert_eq!(shell_quote("k=[3, 20]"), "'k=[3, 20]'");
    }
}
