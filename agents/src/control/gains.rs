//! The gains toolkit: how every law reads `[control.gains]`.
//!
//! A law's gains are read by one function, `Gains::read(&mut Reader)`, that names each key once
//! with its default and its range — [`Reader::number`], [`Reader::pair`] (a two-channel
//! `[drive, steering]` gain), [`Reader::flag`], [`Reader::choice`], [`Reader::ratio`] and the
//! optional forms. The same function, run on an empty table, gives the law's defaults
//! (`Gains::default()`) and the list of every key it reads ([`GainKey`], [`super::gain_keys`]),
//! so a key, its default and its check cannot drift apart, and a test can enumerate them.
//!
//! Every check is NaN- and ±infinity-safe: a [`Range`] admits only finite numbers, and a
//! two-channel gain is checked channel by channel (never through `f64::min`, which drops a NaN
//! and hides a +∞ behind the other entry). Every error is a [`GainsError`] naming the key, shown
//! as `control.gains.<key>: …`; an unknown key is reported before any bad value, naming the keys
//! the law reads.
//!
//! The chapter 4–5 laws share two groups of gains, read here once each with the law's own
//! defaults: [`super::consensus::ConsensusGains`] (the fold, the offset frame, fading compensation, prediction and
//! freshness: every one of `ftcc_smc`, `ftcc_itsm`, `aftcc`) and [`Lipschitz`] (ζ, μ₁, μ₂ and the
//! boundary layer of the two chapter 4 laws).

use plant::scenario::Control;
use serde::Serialize;
use serde::de::DeserializeOwned;
use toml::{Table, Value};

use crate::error::GainsError;

/// What kind of value a gain is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A number.
    Number,
    /// Two numbers, `[drive, steering]`.
    Pair,
    /// `true` or `false`.
    Flag,
    /// One of a few names (a string).
    Choice,
    /// `[numerator, denominator]`, two non-negative integers.
    Ratio,
}

/// One key of `[control.gains]` that a law reads.
#[derive(Debug, Clone, PartialEq)]
pub struct GainKey {
    /// The key.
    pub key: &'static str,
    /// Its kind.
    pub kind: Kind,
    /// Its default as TOML; `None` for an optional gain whose default is derived (the
    /// observer's cutoff that follows the control period, no cap, …).
    pub default: Option<Value>,
}

impl GainKey {
    /// How many channels the gain has: 2 for a pair or a ratio, 1 otherwise.
    pub fn channels(&self) -> usize {
        match self.kind {
            Kind::Pair | Kind::Ratio => 2,
            _ => 1,
        }
    }

    /// Whether the gain is a number or numbers (what a range check applies to).
    pub fn is_numeric(&self) -> bool {
        matches!(self.kind, Kind::Number | Kind::Pair)
    }
}

/// Where a number must lie: finite, and between two bounds, each open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
    why: &'static str,
}

impl Range {
    /// Any finite number.
    pub const fn finite() -> Self {
        Self::new(f64::NEG_INFINITY, true, f64::INFINITY, true)
    }

    /// x > 0.
    pub const fn positive() -> Self {
        Self::new(0.0, true, f64::INFINITY, true)
    }

    /// x ≥ 0.
    pub const fn non_negative() -> Self {
        Self::new(0.0, false, f64::INFINITY, true)
    }

    /// x ≥ lo.
    pub const fn at_least(lo: f64) -> Self {
        Self::new(lo, false, f64::INFINITY, true)
    }

    /// lo ≤ x ≤ hi.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Self::new(lo, false, hi, false)
    }

    /// lo ≤ x < hi.
    pub const fn half_open(lo: f64, hi: f64) -> Self {
        Self::new(lo, false, hi, true)
    }

    /// lo < x ≤ hi.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Self::new(lo, true, hi, false)
    }

    /// lo < x < hi.
    pub const fn open(lo: f64, hi: f64) -> Self {
        Self::new(lo, true, hi, true)
    }

    const fn new(lo: f64, lo_open: bool, hi: f64, hi_open: bool) -> Self {
        Self {
            lo,
            lo_open,
            hi,
            hi_open,
            why: "",
        }
    }

    /// The same range, its error message ending with `why` (the reason for the bound).
    pub const fn because(mut self, why: &'static str) -> Self {
        self.why = why;
        self
    }

    /// Whether `x` is a finite number within the range (NaN and ±∞ never are).
    pub fn admits(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open {
                x > self.lo
            } else {
                x >= self.lo
            })
            && (if self.hi_open {
                x < self.hi
            } else {
                x <= self.hi
            })
    }

    /// "must be a positive number", "must be ≥ 0", "must lie in [0, 1)", …
    pub fn describe(&self) -> String {
        let (lo, hi) = (self.lo.is_finite(), self.hi.is_finite());
        let text = match (lo, hi) {
            (false, false) => "must be a finite number".to_string(),
            (true, false) if self.lo == 0.0 && self.lo_open => "must be a positive number".into(),
            (true, false) => format!(
                "must be {} {}",
                if self.lo_open { ">" } else { "≥" },
                self.lo
            ),
            (false, true) => format!(
                "must be {} {}",
                if self.hi_open { "<" } else { "≤" },
                self.hi
            ),
            (true, true) => format!(
                "must lie in {}{}, {}{}",
                if self.lo_open { "(" } else { "[" },
                self.lo,
                self.hi,
                if self.hi_open { ")" } else { "]" }
            ),
        };
        if self.why.is_empty() {
            text
        } else {
            format!("{text} {}", self.why)
        }
    }
}

/// `control.gains.<key>: <message>` of `law`.
pub fn invalid(law: &str, key: &str, message: impl Into<String>) -> GainsError {
    GainsError::Invalid {
        law: law.into(),
        key: key.into(),
        message: message.into(),
    }
}

/// `x` within `range`, or the error naming `key`.
pub fn check(law: &str, key: &str, x: f64, range: Range) -> Result<(), GainsError> {
    if range.admits(x) {
        Ok(())
    } else {
        Err(invalid(law, key, format!("{}, got {x}", range.describe())))
    }
}

/// Each channel of the two-channel gain `x` within `range`, or the error naming `key` and the
/// channel.
pub fn check_pair(law: &str, key: &str, x: [f64; 2], range: Range) -> Result<(), GainsError> {
    for (j, v) in x.into_iter().enumerate() {
        if !range.admits(v) {
            return Err(invalid(
                law,
                key,
                format!(
                    "{} on each channel, got {v} on channel {j} ({}) of {x:?}",
                    range.describe(),
                    CHANNELS[j]
                ),
            ));
        }
    }
    Ok(())
}

/// The channels of a two-channel gain, in order.
pub const CHANNELS: [&str; 2] = ["drive", "steering"];

/// Reads the keys of one `[control.gains]` table, each once, with its default and range; keeps
/// the first error and the list of the keys read. See the module docs.
#[derive(Debug)]
pub struct Reader<'a> {
    law: &'static str,
    table: Option<&'a Table>,
    keys: Vec<GainKey>,
    error: Option<GainsError>,
}

impl<'a> Reader<'a> {
    /// A reader of `control.gains` for law `law` (the name its errors give).
    pub fn new(law: &'static str, control: &'a Control) -> Self {
        Self::of_table(law, &control.gains)
    }

    /// A reader of `table` for law `law`.
    pub fn of_table(law: &'static str, table: &'a Table) -> Self {
        Self {
            law,
            table: Some(table),
            keys: Vec::new(),
            error: None,
        }
    }

    /// A reader of nothing: every read gives its default (for `Default` and the key lists).
    pub fn defaults(law: &'static str) -> Self {
        Self {
            law,
            table: None,
            keys: Vec::new(),
            error: None,
        }
    }

    /// The law the errors name.
    pub fn law(&self) -> &'static str {
        self.law
    }

    fn get(&mut self, key: &'static str, kind: Kind, default: Option<Value>) -> Option<&'a Value> {
        debug_assert!(
            self.keys.iter().all(|k| k.key != key),
            "gain `{key}` read twice"
        );
        self.keys.push(GainKey { key, kind, default });
        self.table.and_then(|t| t.get(key))
    }

    fn fail(&mut self, key: &str, message: String) {
        if self.error.is_none() {
            self.error = Some(invalid(self.law, key, message));
        }
    }

    /// A number in `range`.
    pub fn number(&mut self, key: &'static str, default: f64, range: Range) -> f64 {
        let v = self.get(key, Kind::Number, Some(Value::Float(default)));
        self.number_of(key, v, range).unwrap_or(default)
    }

    /// An optional number in `range` (None: not given).
    pub fn optional_number(&mut self, key: &'static str, range: Range) -> Option<f64> {
        let v = self.get(key, Kind::Number, None);
        self.number_of(key, v, range)
    }

    fn number_of(&mut self, key: &'static str, v: Option<&Value>, range: Range) -> Option<f64> {
        let x = match v? {
            Value::Float(x) => *x,
            Value::Integer(i) => *i as f64,
            other => {
                self.fail(key, format!("expected a number, got {}", shown(other)));
                return None;
            }
        };
        if let Err(e) = check(self.law, key, x, range) {
            self.error.get_or_insert(e);
            return None;
        }
        Some(x)
    }

    /// A two-channel gain `[drive, steering]`, each channel in `range`.
    pub fn pair(&mut self, key: &'static str, default: [f64; 2], range: Range) -> [f64; 2] {
        let v = self.get(key, Kind::Pair, Some(floats(default)));
        self.pair_of(key, v, range).unwrap_or(default)
    }

    /// An optional two-channel gain, each channel in `range`.
    pub fn optional_pair(&mut self, key: &'static str, range: Range) -> Option<[f64; 2]> {
        let v = self.get(key, Kind::Pair, None);
        self.pair_of(key, v, range)
    }

    fn pair_of(&mut self, key: &'static str, v: Option<&Value>, range: Range) -> Option<[f64; 2]> {
        let v = v?;
        let two = match v.as_array().map(Vec::as_slice) {
            Some([a, b]) => [a, b].map(|x| match x {
                Value::Float(x) => Some(*x),
                Value::Integer(i) => Some(*i as f64),
                _ => None,
            }),
            _ => [None, None],
        };
        let [Some(a), Some(b)] = two else {
            self.fail(
                key,
                format!("expected [drive, steering], two numbers, got {}", shown(v)),
            );
            return None;
        };
        if let Err(e) = check_pair(self.law, key, [a, b], range) {
            self.error.get_or_insert(e);
            return None;
        }
        Some([a, b])
    }

    /// `true` or `false`.
    pub fn flag(&mut self, key: &'static str, default: bool) -> bool {
        match self.get(key, Kind::Flag, Some(Value::Boolean(default))) {
            None => default,
            Some(Value::Boolean(b)) => *b,
            Some(other) => {
                self.fail(key, format!("expected true or false, got {}", shown(other)));
                default
            }
        }
    }

    /// `[numerator, denominator]`, two non-negative integers (their further conditions are the
    /// law's).
    pub fn ratio(&mut self, key: &'static str, default: [u32; 2]) -> [u32; 2] {
        let d = Value::Array(default.iter().map(|&x| Value::Integer(x.into())).collect());
        let Some(v) = self.get(key, Kind::Ratio, Some(d)) else {
            return default;
        };
        let int = |x: &Value| x.as_integer().and_then(|i| u32::try_from(i).ok());
        match v.as_array().map(Vec::as_slice) {
            Some([a, b]) if int(a).is_some() && int(b).is_some() => {
                [int(a).unwrap_or(0), int(b).unwrap_or(0)]
            }
            _ => {
                self.fail(
                    key,
                    format!(
                        "expected [numerator, denominator], two non-negative integers, got {}",
                        shown(v)
                    ),
                );
                default
            }
        }
    }

    /// One of the names of `T` (an enum deserialized from a string).
    pub fn choice<T: Serialize + DeserializeOwned + Copy>(
        &mut self,
        key: &'static str,
        default: T,
    ) -> T {
        let d = Value::try_from(default).ok();
        let Some(v) = self.get(key, Kind::Choice, d) else {
            return default;
        };
        if !v.is_str() {
            self.fail(key, format!("expected a name (a string), got {}", shown(v)));
            return default;
        }
        match v.clone().try_into::<T>() {
            Ok(x) => x,
            Err(e) => {
                self.fail(key, e.to_string().trim().to_string());
                default
            }
        }
    }

    /// The keys read so far, in order.
    pub fn keys(&self) -> &[GainKey] {
        &self.keys
    }

    /// Done reading: an unknown key of the table (naming the keys the law reads), else the
    /// first bad value, else the list of the keys read.
    pub fn finish(self) -> Result<Vec<GainKey>, GainsError> {
        if let Some(table) = self.table
            && let Some(key) = table
                .keys()
                .find(|k| !self.keys.iter().any(|g| g.key == k.as_str()))
        {
            return Err(GainsError::UnknownKey {
                law: self.law.into(),
                key: key.clone(),
                known: self.keys.iter().map(|k| k.key).collect(),
            });
        }
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.keys),
        }
    }
}

/// A law's gains from `control`, read by `read` (each key named once with its default and
/// range), an unknown key refused before any value is judged: the body of every law's
/// `Gains::from_control`.
pub fn parse<G>(
    law: &'static str,
    control: &Control,
    read: impl FnOnce(&mut Reader) -> G,
) -> Result<G, GainsError> {
    let mut r = Reader::new(law, control);
    let g = read(&mut r);
    r.finish()?;
    Ok(g)
}

/// Every key `read` reads, with its default: the body of every law's `Gains::keys`.
pub fn keys_of<G>(law: &'static str, read: impl FnOnce(&mut Reader) -> G) -> Vec<GainKey> {
    let mut r = Reader::defaults(law);
    read(&mut r);
    r.keys().to_vec()
}

fn floats(x: [f64; 2]) -> Value {
    Value::Array(vec![Value::Float(x[0]), Value::Float(x[1])])
}

/// A TOML value for a message: its text and type.
fn shown(v: &Value) -> String {
    format!("{} `{v}`", v.type_str())
}

/// The Lipschitz term of chapter 4's reaching laws (Assumption 2), ζ(μ₁|e1| + μ₂|e2|) ⊙
/// sat(s/φ), shared by `ftcc_smc` and `ftcc_itsm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lipschitz {
    /// `zeta`, ζ.
    pub zeta: f64,
    /// `mu1`, μ₁ per channel, 1/s².
    pub mu1: [f64; 2],
    /// `mu2`, μ₂ per channel, 1/s.
    pub mu2: [f64; 2],
    /// `boundary`, φ of sat(s/φ) replacing sign(s), (m/s, rad/s).
    pub boundary: [f64; 2],
}

impl Lipschitz {
    /// Reads the four keys with `defaults`.
    pub fn read(r: &mut Reader, defaults: &Self) -> Self {
        let d = defaults;
        Self {
            zeta: r.number("zeta", d.zeta, Range::non_negative()),
            mu1: r.pair("mu1", d.mu1, Range::non_negative()),
            mu2: r.pair("mu2", d.mu2, Range::non_negative()),
            boundary: r.pair("boundary", d.boundary, Range::positive()),
        }
    }

    /// ζ(μ₁|e1| + μ₂|e2|) on channel `k`.
    pub fn bound(&self, k: usize, e1: f64, e2: f64) -> f64 {
        self.zeta * (self.mu1[k] * e1.abs() + self.mu2[k] * e2.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        text.parse().expect("toml")
    }

    #[test]
    fn ranges_refuse_nan_and_infinities() {
        for r in [
            Range::finite(),
            Range::positive(),
            Range::non_negative(),
            Range::at_least(1.0),
            Range::closed(0.0, 1.0),
            Range::half_open(0.0, 1.0),
            Range::open_closed(0.0, 1.0),
            Range::open(1.0, 2.0),
        ] {
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert!(!r.admits(x), "{r:?} admits {x}");
            }
        }
        assert!(Range::positive().admits(1e-300) && !Range::positive().admits(0.0));
        assert!(Range::non_negative().admits(0.0) && !Range::non_negative().admits(-1e-300));
        assert!(Range::half_open(0.0, 1.0).admits(0.0) && !Range::half_open(0.0, 1.0).admits(1.0));
        assert!(Range::open(1.0, 2.0).admits(1.5) && !Range::open(1.0, 2.0).admits(1.0));
        assert_eq!(Range::positive().describe(), "must be a positive number");
        assert_eq!(Range::non_negative().describe(), "must be ≥ 0");
        assert_eq!(Range::half_open(0.0, 1.0).describe(), "must lie in [0, 1)");
    }

    #[test]
    fn a_pair_is_checked_channel_by_channel() {
        for bad in [
            [f64::NAN, 3.4],
            [3.4, f64::NAN],
            [f64::INFINITY, 1.0],
            [1.0, f64::NEG_INFINITY],
        ] {
            let e = check_pair("dftfc", "alpha", bad, Range::positive()).unwrap_err();
            let text = e.to_string();
            assert!(text.starts_with("control.gains.alpha: "), "{text}");
        }
        let e = check_pair("dftfc", "alpha", [3.4, f64::NAN], Range::positive()).unwrap_err();
        assert!(e.to_string().contains("channel 1 (steering)"), "{e}");
        assert!(check_pair("dftfc", "alpha", [3.4, 0.5], Range::positive()).is_ok());
    }

    #[test]
    fn the_reader_names_the_key_and_lists_what_it_read() {
        let read = |text: &str| {
            let t = table(text);
            let mut r = Reader::of_table("law", &t);
            let a = r.number("a", 1.0, Range::positive());
            let b = r.pair("b", [1.0, 2.0], Range::non_negative());
            let c = r.flag("c", true);
            let d = r.optional_number("d", Range::positive());
            let e = r.ratio("e", [7, 9]);
            (a, b, c, d, e, r.finish())
        };
        let (a, b, c, d, e, keys) = read("a = 2\nb = [0.5, 1]\n");
        assert_eq!((a, b, c, d, e), (2.0, [0.5, 1.0], true, None, [7, 9]));
        let keys = keys.unwrap();
        assert_eq!(
            keys.iter().map(|k| k.key).collect::<Vec<_>>(),
            ["a", "b", "c", "d", "e"]
        );
        assert_eq!(keys[1].default, Some(floats([1.0, 2.0])));
        assert_eq!(keys[3].default, None);
        let key_of = |text: &str| match read(text).5.unwrap_err() {
            GainsError::Invalid { key, .. } | GainsError::UnknownKey { key, .. } => key,
            e => panic!("{e:?}"),
        };
        assert_eq!(key_of("a = nan"), "a");
        assert_eq!(key_of("a = \"far\""), "a");
        assert_eq!(key_of("b = [nan, 1.0]"), "b");
        assert_eq!(key_of("b = [1.0, -inf]"), "b");
        assert_eq!(key_of("b = [1.0]"), "b");
        assert_eq!(key_of("c = 1"), "c");
        assert_eq!(key_of("d = inf"), "d");
        assert_eq!(key_of("e = [7, -9]"), "e");
        // An unknown key comes before a bad value.
        assert_eq!(key_of("a = nan\nz = 1"), "z");
    }
}
