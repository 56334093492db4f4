//! Protobuf for the fleet's per-tick topics: one field table per message, from which both the
//! bytes and the schema (a `FileDescriptorSet`, what Foxglove and the MCAP readers decode with)
//! are made, so the two cannot disagree.
//!
//! Why protobuf and not JSON for these topics: a 4-follower fleet writes ~35 per-tick messages
//! per tick at 20 000 ticks/s. As JSON that was ~10 kB per tick, and the recorder spent most of a
//! core formatting floats and compressing the text, taking CPU the lock-step chain needs. The same
//! fields as protobuf are a third of the bytes and need no formatting. Scene, frames and events
//! stay JSON under Foxglove's JSON schemas: they are written at 20 Hz or rarer.
//!
//! Why by hand on prost's wire primitives instead of prost's derive or generated code: the
//! diagnostics message has one field per entry of a law's `diag` array, known only at run time,
//! and the descriptor has to be emitted beside the bytes anyway. A table (name, kind) per message
//! gives both; field numbers are positions in the table (1-based), never reused.
//!
//! Every field is always written, zeros and NaN included (proto3 readers accept explicit
//! defaults), so a message's size depends only on its type and decoding never has to guess.

use std::collections::HashMap;

use prost::Message as _;
use prost::encoding::{WireType, decode_key, decode_varint, encode_key, encode_varint};
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// The protobuf package of the fleet's messages.
pub const PACKAGE: &str = "fleet";

/// How a field is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `double`.
    Double,
    /// `bool`.
    Bool,
    /// `int32`.
    Int32,
    /// `repeated double` (packed), of any length.
    Doubles,
    /// A nested message of the same file (its table by name).
    Message(&'static Table),
}

impl Kind {
    /// `self == other`, the tables of nested messages compared by address first: the encoder
    /// checks every field it writes, and a deep comparison compares every field name.
    fn is(self, other: Kind) -> bool {
        match (self, other) {
            (Kind::Message(a), Kind::Message(b)) => std::ptr::eq(a, b) || a == b,
            (a, b) => a == b,
        }
    }
}

/// One field: its name and kind; its number is its position in the table plus one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// The field's name, as plots and readers see it.
    pub name: &'static str,
    /// How it is stored.
    pub kind: Kind,
}

/// A message type: its name (without the package) and its fields in number order.
#[derive(Debug, PartialEq, Eq)]
pub struct Table {
    /// The message's name, e.g. `State`.
    pub name: &'static str,
    /// Its fields; field `i` has number `i + 1`.
    pub fields: &'static [Field],
}

const fn f(name: &'static str, kind: Kind) -> Field {
    Field { name, kind }
}

/// The part of a broadcast a link shows.
pub static KINEMATICS: Table = Table {
    name: "Kinematics",
    fields: &[
        f("x", Kind::Double),
        f("y", Kind::Double),
        f("phi", Kind::Double),
        f("v", Kind::Double),
        f("w", Kind::Double),
    ],
};

/// `/plant/vehicles/<id>/state` ([`crate::topics::StateMsg`]).
pub static STATE: Table = Table {
    name: "VehicleState",
    fields: &[
        f("t", Kind::Double),
        f("x", Kind::Double),
        f("y", Kind::Double),
        f("phi", Kind::Double),
        f("psi", Kind::Double),
        f("v", Kind::Double),
        f("w", Kind::Double),
        f("tau_cmd", Kind::Doubles),
        f("tau_applied", Kind::Doubles),
        f("disturbance", Kind::Doubles),
        f("alive", Kind::Bool),
        f("deadline_missed", Kind::Bool),
    ],
};

/// `/agents/<id>/reference` ([`crate::topics::ReferenceMsg`]).
pub static REFERENCE: Table = Table {
    name: "Reference",
    fields: &[
        f("t", Kind::Double),
        f("x", Kind::Double),
        f("y", Kind::Double),
        f("heading", Kind::Double),
    ],
};

/// `/agents/<id>/error` ([`crate::topics::ErrorMsg`]).
pub static ERROR: Table = Table {
    name: "TrackingError",
    fields: &[
        f("t", Kind::Double),
        f("ex", Kind::Double),
        f("ey", Kind::Double),
        f("distance", Kind::Double),
    ],
};

/// `/channel/links/<from>_<to>` ([`crate::topics::LinkMsg`]).
pub static LINK: Table = Table {
    name: "Link",
    fields: &[
        f("t", Kind::Double),
        f("delta", Kind::Double),
        f("delta_mean", Kind::Double),
        f("faded", Kind::Bool),
        f("valid", Kind::Bool),
        f("sent", Kind::Message(&KINEMATICS)),
        f("received", Kind::Message(&KINEMATICS)),
    ],
};

/// The fixed head of every diagnostics message ([`crate::topics::DiagnosticsMsg`]); the law's
/// named entries follow as doubles, numbered on from here.
pub static DIAGNOSTICS_HEAD: [Field; 6] = [
    f("t", Kind::Double),
    f("health", Kind::Double),
    f("fault_estimate", Kind::Doubles),
    f("slot", Kind::Int32),
    f("tau", Kind::Doubles),
    f("motors_on", Kind::Bool),
];

/// The name of the diagnostics message of a law: `Diagnostics_<law>` (`Diagnostics_dftfc`, …),
/// one message type per law because each law names its own entries.
pub fn diagnostics_name(law: &str) -> String {
    let clean: String = law
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("Diagnostics_{clean}")
}

fn field_proto(name: &str, number: usize, kind: Kind) -> FieldDescriptorProto {
    let (ty, label, type_name) = match kind {
        Kind::Double => (Type::Double, Label::Optional, None),
        Kind::Bool => (Type::Bool, Label::Optional, None),
        Kind::Int32 => (Type::Int32, Label::Optional, None),
        Kind::Doubles => (Type::Double, Label::Repeated, None),
        Kind::Message(t) => (
            Type::Message,
            Label::Optional,
            Some(format!(".{PACKAGE}.{}", t.name)),
        ),
    };
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number as i32),
        label: Some(label as i32),
        r#type: Some(ty as i32),
        type_name,
        json_name: Some(name.into()),
        ..Default::default()
    }
}

fn message_proto(name: &str, fields: &[(String, Kind)]) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.into()),
        field: fields
            .iter()
            .enumerate()
            .map(|(i, (n, k))| field_proto(n, i + 1, *k))
            .collect(),
        ..Default::default()
    }
}

fn owned(t: &Table) -> Vec<(String, Kind)> {
    t.fields
        .iter()
        .map(|f| (f.name.to_string(), f.kind))
        .collect()
}

/// The encoded `FileDescriptorSet` of a message `name` with these fields, with the nested
/// messages it uses: what an MCAP `protobuf` schema record holds.
fn descriptor_set(name: &str, fields: &[(String, Kind)]) -> Vec<u8> {
    let mut messages = vec![message_proto(name, fields)];
    let mut nested: Vec<&'static Table> = Vec::new();
    for (_, k) in fields {
        if let Kind::Message(t) = k
            && !nested.contains(t)
        {
            nested.push(t);
        }
    }
    messages.extend(nested.iter().map(|t| message_proto(t.name, &owned(t))));
    FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some(format!("{PACKAGE}/{name}.proto")),
            package: Some(PACKAGE.into()),
            message_type: messages,
            syntax: Some("proto3".into()),
            ..Default::default()
        }],
    }
    .encode_to_vec()
}

/// The schema of a fixed message: its full name (`fleet.VehicleState`) and its descriptor set.
pub fn schema(t: &Table) -> (String, Vec<u8>) {
    (
        format!("{PACKAGE}.{}", t.name),
        descriptor_set(t.name, &owned(t)),
    )
}

/// The schema of law `law`'s diagnostics: the fixed head, then one double per key.
pub fn diagnostics_schema(law: &str, keys: &[String]) -> (String, Vec<u8>) {
    let name = diagnostics_name(law);
    let mut fields: Vec<(String, Kind)> = DIAGNOSTICS_HEAD
        .iter()
        .map(|f| (f.name.to_string(), f.kind))
        .collect();
    fields.extend(keys.iter().map(|k| (k.clone(), Kind::Double)));
    (format!("{PACKAGE}.{name}"), descriptor_set(&name, &fields))
}

/// Writes one message's fields in table order. Each call takes the next field and checks that
/// the table gives it that kind, so bytes and schema cannot drift apart silently.
pub struct Encoder<'a> {
    buf: &'a mut Vec<u8>,
    fields: &'a [Field],
    next: usize,
}

impl<'a> Encoder<'a> {
    /// Start a message of table `fields` at the end of `buf`.
    pub fn new(buf: &'a mut Vec<u8>, fields: &'a [Field]) -> Self {
        Self {
            buf,
            fields,
            next: 0,
        }
    }

    /// The number of the next field, checking its kind. Past the table's end (a diagnostics
    /// message's named entries), every field is a double.
    fn take(&mut self, kind: Kind) -> u32 {
        let expected = self.fields.get(self.next).map_or(Kind::Double, |f| f.kind);
        assert!(
            expected.is(kind),
            "protobuf field {} ({:?}) written as {kind:?}",
            self.next + 1,
            self.fields.get(self.next).map(|f| f.name)
        );
        self.next += 1;
        self.next as u32
    }

    /// A field's key: one byte for fields 1…15 (every fixed field, and the first named
    /// diagnostics), as `encode_key` would write it, without its general varint loop.
    fn key(&mut self, n: u32, wire: WireType) {
        if n < 16 {
            self.buf.push(((n << 3) | wire as u32) as u8);
        } else {
            encode_key(n, wire, self.buf);
        }
    }

    /// A `double`.
    pub fn double(&mut self, v: f64) -> &mut Self {
        let n = self.take(Kind::Double);
        self.key(n, WireType::SixtyFourBit);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) -> &mut Self {
        let n = self.take(Kind::Bool);
        self.key(n, WireType::Varint);
        self.buf.push(u8::from(v));
        self
    }

    /// An `int32` (negative values take ten bytes, as protobuf's int32 does).
    pub fn int32(&mut self, v: i32) -> &mut Self {
        let n = self.take(Kind::Int32);
        self.key(n, WireType::Varint);
        encode_varint(i64::from(v) as u64, self.buf);
        self
    }

    /// A packed `repeated double`.
    pub fn doubles(&mut self, v: &[f64]) -> &mut Self {
        let n = self.take(Kind::Doubles);
        self.key(n, WireType::LengthDelimited);
        encode_varint((v.len() * 8) as u64, self.buf);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self
    }

    /// A nested message of table `t`, written by `body`.
    pub fn message(&mut self, t: &'static Table, body: impl FnOnce(&mut Encoder<'_>)) -> &mut Self {
        let n = self.take(Kind::Message(t));
        self.key(n, WireType::LengthDelimited);
        // The body is written in place after a one-byte length, the size of every length under
        // 128 (the link's kinematics: 45 bytes); a longer body moves over for a longer varint.
        // No buffer of its own: this runs twice per link per tick.
        let at = self.buf.len();
        self.buf.push(0);
        body(&mut Encoder::new(self.buf, t.fields));
        let len = self.buf.len() - at - 1;
        if len < 0x80 {
            self.buf[at] = len as u8;
        } else {
            let mut varint = Vec::with_capacity(10);
            encode_varint(len as u64, &mut varint);
            self.buf.splice(at..at + 1, varint);
        }
        self
    }
}

/// A field's value as read back.
#[derive(Debug, Clone, PartialEq)]
pub enum Value<'a> {
    /// A varint (bool, int32).
    Varint(u64),
    /// A 64-bit value (double).
    Fixed64(f64),
    /// Length-delimited bytes (packed doubles, a nested message).
    Bytes(&'a [u8]),
}

/// A decoding failure: what was malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("malformed protobuf: {0}")]
pub struct DecodeError(pub String);

/// One message's fields by number, as read from its bytes (a later occurrence of a number wins,
/// as in protobuf).
#[derive(Debug, Clone, Default)]
pub struct Decoded<'a> {
    fields: Vec<Option<Value<'a>>>,
}

impl<'a> Decoded<'a> {
    /// Read every field of `bytes`.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        let mut buf = bytes;
        let mut fields: Vec<Option<Value<'a>>> = Vec::new();
        let bad = |e: prost::DecodeError| DecodeError(e.to_string());
        while !buf.is_empty() {
            let (number, wire) = decode_key(&mut buf).map_err(bad)?;
            let value = match wire {
                WireType::Varint => Value::Varint(decode_varint(&mut buf).map_err(bad)?),
                WireType::SixtyFourBit => {
                    let (head, rest) = buf
                        .split_first_chunk::<8>()
                        .ok_or_else(|| DecodeError(format!("field {number}: truncated double")))?;
                    buf = rest;
                    Value::Fixed64(f64::from_le_bytes(*head))
                }
                WireType::LengthDelimited => {
                    let len = decode_varint(&mut buf).map_err(bad)? as usize;
                    if len > buf.len() {
                        return Err(DecodeError(format!("field {number}: truncated bytes")));
                    }
                    let (head, rest) = buf.split_at(len);
                    buf = rest;
                    Value::Bytes(head)
                }
                WireType::ThirtyTwoBit => {
                    if buf.len() < 4 {
                        return Err(DecodeError(format!("field {number}: truncated fixed32")));
                    }
                    buf = &buf[4..];
                    continue;
                }
                other => {
                    return Err(DecodeError(format!(
                        "field {number}: unsupported wire type {other:?}"
                    )));
                }
            };
            let i = number as usize;
            if fields.len() <= i {
                fields.resize(i + 1, None);
            }
            fields[i] = Some(value);
        }
        Ok(Self { fields })
    }

    fn get(&self, number: usize) -> Option<&Value<'a>> {
        self.fields.get(number).and_then(|v| v.as_ref())
    }

    /// Whether field `number` is in the message.
    pub fn has(&self, number: usize) -> bool {
        self.get(number).is_some()
    }

    /// Field `number` as a double (NaN when absent or of another kind).
    pub fn double(&self, number: usize) -> f64 {
        match self.get(number) {
            Some(Value::Fixed64(x)) => *x,
            _ => f64::NAN,
        }
    }

    /// Field `number` as a bool (`default` when absent).
    pub fn bool(&self, number: usize, default: bool) -> bool {
        match self.get(number) {
            Some(Value::Varint(x)) => *x != 0,
            _ => default,
        }
    }

    /// Field `number` as an int32 (`default` when absent).
    pub fn int32(&self, number: usize, default: i32) -> i32 {
        match self.get(number) {
            Some(Value::Varint(x)) => *x as i64 as i32,
            _ => default,
        }
    }

    /// Field `number` as packed doubles (empty when absent).
    pub fn doubles(&self, number: usize) -> Vec<f64> {
        match self.get(number) {
            Some(Value::Bytes(b)) => b
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8")))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Field `number` as a pair of doubles (NaN where missing).
    pub fn pair(&self, number: usize) -> [f64; 2] {
        let v = self.doubles(number);
        [0, 1].map(|i| v.get(i).copied().unwrap_or(f64::NAN))
    }

    /// Field `number` as a nested message.
    pub fn message(&self, number: usize) -> Result<Decoded<'a>, DecodeError> {
        match self.get(number) {
            Some(Value::Bytes(b)) => Decoded::parse(b),
            _ => Ok(Decoded::default()),
        }
    }
}

/// The field numbers of a schema's top-level message, by name, as the file itself describes
/// them (so a log is read by its own schema, not by this build's tables).
pub fn field_numbers(
    schema_name: &str,
    data: &[u8],
) -> Result<HashMap<String, usize>, DecodeError> {
    let set = FileDescriptorSet::decode(data).map_err(|e| DecodeError(e.to_string()))?;
    let short = schema_name.rsplit('.').next().unwrap_or(schema_name);
    let msg = set
        .file
        .iter()
        .flat_map(|f| f.message_type.iter())
        .find(|m| m.name() == short)
        .ok_or_else(|| DecodeError(format!("schema {schema_name}: no message {short}")))?;
    Ok(msg
        .field
        .iter()
        .map(|f| (f.name().to_string(), f.number() as usize))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_reads_back_field_by_field() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf, LINK.fields)
            .double(1.5)
            .double(0.45)
            .double(f64::NAN)
            .bool(true)
            .bool(false)
            .message(&KINEMATICS, |e| {
                e.double(1.0)
                    .double(-2.0)
                    .double(0.1)
                    .double(1.2)
                    .double(0.0);
            })
            .message(&KINEMATICS, |e| {
                e.double(0.5)
                    .double(-1.0)
                    .double(0.05)
                    .double(0.6)
                    .double(0.0);
            });
        let d = Decoded::parse(&buf).unwrap();
        assert_eq!(d.double(1), 1.5);
        assert_eq!(d.double(2), 0.45);
        assert!(d.double(3).is_nan());
        assert!(d.bool(4, false));
        assert!(!d.bool(5, true));
        let r = d.message(7).unwrap();
        assert_eq!([r.double(1), r.double(2), r.double(4)], [0.5, -1.0, 0.6]);
    }

    #[test]
    fn a_nested_message_of_128_bytes_or_more_gets_a_two_byte_length() {
        // 15 doubles of 9 bytes: 135, past the one-byte length written in place.
        let mut buf = Vec::new();
        Encoder::new(&mut buf, LINK.fields)
            .double(1.0)
            .double(0.5)
            .double(0.5)
            .bool(false)
            .bool(true)
            .message(&KINEMATICS, |e| {
                for i in 0..15 {
                    e.double(i as f64);
                }
            })
            .message(&KINEMATICS, |e| {
                e.double(-3.0);
            });
        let d = Decoded::parse(&buf).unwrap();
        let sent = d.message(6).unwrap();
        assert_eq!([sent.double(1), sent.double(15)], [0.0, 14.0]);
        assert_eq!(d.message(7).unwrap().double(1), -3.0);
    }

    #[test]
    fn keys_are_written_as_prost_writes_them() {
        for n in 1..40u32 {
            for wire in [
                WireType::Varint,
                WireType::SixtyFourBit,
                WireType::LengthDelimited,
            ] {
                let (mut ours, mut prost) = (Vec::new(), Vec::new());
                Encoder::new(&mut ours, &[]).key(n, wire);
                encode_key(n, wire, &mut prost);
                assert_eq!(ours, prost, "field {n}, {wire:?}");
            }
        }
    }

    #[test]
    fn negative_int32_and_pairs_round_trip() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf, &DIAGNOSTICS_HEAD)
            .double(0.0)
            .double(1.0)
            .doubles(&[0.25, -0.5])
            .int32(-1)
            .doubles(&[1.0, 2.0])
            .bool(true)
            .double(7.0);
        let d = Decoded::parse(&buf).unwrap();
        assert_eq!(d.int32(4, 0), -1);
        assert_eq!(d.pair(3), [0.25, -0.5]);
        assert_eq!(d.double(7), 7.0);
    }

    #[test]
    #[should_panic(expected = "written as Bool")]
    fn writing_a_field_as_another_kind_is_caught() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf, REFERENCE.fields).bool(true);
    }

    #[test]
    fn the_descriptor_names_every_field_with_its_number() {
        let (name, data) = schema(&LINK);
        assert_eq!(name, "fleet.Link");
        assert_eq!(schema(&STATE).0, "fleet.VehicleState");
        let n = field_numbers(&name, &data).unwrap();
        assert_eq!(n["t"], 1);
        assert_eq!(n["received"], 7);
        let (name, data) = diagnostics_schema("dftfc", &["s_v".into(), "s_w".into()]);
        assert_eq!(name, "fleet.Diagnostics_dftfc");
        let n = field_numbers(&name, &data).unwrap();
        assert_eq!((n["motors_on"], n["s_v"], n["s_w"]), (6, 7, 8));
    }

    #[test]
    fn truncated_bytes_are_an_error_not_a_panic() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf, STATE.fields).double(1.0).double(2.0);
        for cut in 0..buf.len() {
            let _ = Decoded::parse(&buf[..cut]);
        }
        assert!(Decoded::parse(&buf[..buf.len() - 1]).is_err());
    }
}
