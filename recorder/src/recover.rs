//! Recovering a log whose recorder died mid-run.
//!
//! A recorder killed with SIGKILL leaves its MCAP file as far as the operating system had it: the
//! header, the metadata written at the start, the chunks it had finished, and the part of the
//! chunk it was writing that had left zstd's and the file's buffers (the `mcap` writer streams a
//! chunk's compressed bytes to the file behind a placeholder header) — no summary, no footer, so
//! the official readers refuse it. [`recover`] reads the file linearly, chunk by chunk, checking
//! each finished chunk's CRC, keeps every record of every complete chunk, then decompresses the
//! unfinished chunk's stream as far as it goes and keeps each complete record in it; it stops at
//! the first damaged byte. It rewrites what it kept as a finished, chunked, indexed MCAP with a
//! summary. An `/events` note (and `recovery` metadata) says that the file was recovered, why,
//! and how much it holds.
//!
//! Records are copied as they are — schema and channel ids, encodings and message bytes
//! unchanged — so the result decodes exactly as the original would have; only the note is new.
//! A file that was finished already comes out with the same messages (and the note).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufWriter;
use std::path::Path;

use mcap::read::{ChunkFlattener, Options};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{Attachment, Compression, WriteOptions};
use plant::bus::{EventKind, Role};
use plant::scenario::Scenario;

use crate::error::Error;
use crate::foxglove::{self, Timestamp};
use crate::topics::{self, EventMsg, schema_name};
use crate::writer::{META_RUN, META_SCENARIO};

/// Opcode of a chunk record.
const OP_CHUNK: u8 = 0x06;

/// The file up to its first incomplete top-level record, and that record if it is a chunk (with
/// its offset): the chunk a killed recorder was writing (the `mcap` writer streams a chunk's
/// compressed bytes to the file behind a placeholder header whose lengths are all ones, patched
/// when the chunk is finished), or one that a cut file ends inside.
fn split_unfinished(bytes: &[u8]) -> (&[u8], Option<(usize, &[u8])>) {
    let mut at = mcap::MAGIC.len();
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8 bytes"));
        let end = (at as u64 + 9).checked_add(len);
        match end {
            Some(end) if end <= bytes.len() as u64 => at = end as usize,
            _ => {
                let rest = (op == OP_CHUNK).then_some((at, &bytes[at..]));
                return (&bytes[..at], rest);
            }
        }
    }
    (&bytes[..at], None)
}

/// What an unfinished chunk's stream holds (`chunk` starts at its opcode), decompressed as far
/// as it goes, and its complete records in it as (opcode, body start, body end).
type Unpacked = (Vec<u8>, Vec<(u8, usize, usize)>);

fn unfinished_chunk_records(chunk: &[u8]) -> Unpacked {
    // op, length, start and end time, uncompressed size and CRC, then the compression's name.
    let name_at = 1 + 8 + 8 + 8 + 8 + 4;
    let Some(name_len) = chunk
        .get(name_at..name_at + 4)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
    else {
        return Unpacked::default();
    };
    let data_at = name_at + 4 + name_len + 8;
    let (Some(name), Some(data)) = (
        chunk.get(name_at + 4..name_at + 4 + name_len),
        chunk.get(data_at..),
    ) else {
        return Unpacked::default();
    };
    let plain: Vec<u8> = match name {
        b"" => data.to_vec(),
        b"zstd" => {
            use std::io::Read;
            let mut out = Vec::new();
            if let Ok(mut d) = zstd::stream::read::Decoder::new(data) {
                let mut buf = vec![0u8; 1 << 16];
                // Until the stream ends or breaks off: what came before is good.
                while let Ok(n) = d.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    out.extend_from_slice(&buf[..n]);
                }
            }
            out
        }
        _ => return Unpacked::default(),
    };
    let mut at = 0;
    let mut ranges = Vec::new();
    while at + 9 <= plain.len() {
        let op = plain[at];
        let len = u64::from_le_bytes(plain[at + 1..at + 9].try_into().expect("8 bytes"));
        match (at as u64 + 9).checked_add(len) {
            Some(end) if end <= plain.len() as u64 => {
                ranges.push((op, at + 9, end as usize));
                at = end as usize;
            }
            _ => break,
        }
    }
    (plain, ranges)
}

/// Name of the metadata record a recovered file carries.
pub const META_RECOVERY: &str = "recovery";

/// What a recovery found and wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    /// Messages copied (the note not included).
    pub messages: u64,
    /// Log time of the last message copied, ns.
    pub last_log_time: Option<u64>,
    /// Ticks whose truth it holds (log times of `/plant/vehicles/*/state` messages).
    pub ticks: u64,
    /// The input ended before its summary and footer (it was not a finished file).
    pub truncated: bool,
    /// Why reading stopped early, if it did (the damaged or missing part).
    pub stopped: Option<String>,
    /// The input held no `scenario` metadata and it was written from the scenario given.
    pub metadata_restored: bool,
}

/// Read every complete record of the (possibly truncated) MCAP file `input` and write a
/// finished, indexed MCAP to `output` (which must differ from `input`). `why` goes into the
/// `/events` note (e.g. "the recorder was killed by signal 9"). When the input lost its
/// `scenario` and `run` metadata (it died before its first write reached the disk), they are
/// written from `scenario`, if given, so that the result is still a fleet log.
pub fn recover(
    input: &Path,
    output: &Path,
    why: &str,
    scenario: Option<&Scenario>,
) -> Result<Recovered, Error> {
    let bytes = crate::logfile::read(input)?;
    if bytes.len() < mcap::MAGIC.len() || !bytes.starts_with(mcap::MAGIC) {
        // Nothing reached the disk (or not even the magic): only the metadata and the note can
        // be written, and only if the scenario is known.
        if scenario.is_none() {
            return Err(Error::format(
                input,
                format!(
                    "not an MCAP file ({} bytes, no magic): nothing to recover",
                    bytes.len()
                ),
            ));
        }
    }
    let file = crate::logfile::open_for_writing(output)?;
    let opts = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .compression_level(1)
        .library(format!(
            "fleet-recorder/{} recover ({})",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ))
        .chunk_size(Some(1 << 20))
        // As the writer: single-threaded output depends only on the input.
        .compression_threads(0);
    let mut w = opts
        .create(BufWriter::with_capacity(1 << 20, file))
        .map_err(Error::mcap(output))?;
    // As the writer: the chunk indexes wait on disk, so a long log recovers without holding
    // its index (1 MiB chunks at 64 cars hold ~16 KiB of index each in memory: ~1 GiB for ten
    // simulated minutes).
    w.spill_chunk_indexes(crate::logfile::scratch_beside(output)?)
        .map_err(Error::mcap(output))?;
    let m = |e| Error::mcap(output)(e);

    let mut found = Recovered {
        messages: 0,
        last_log_time: None,
        ticks: 0,
        truncated: true,
        stopped: None,
        metadata_restored: false,
    };
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut metadata: BTreeSet<String> = BTreeSet::new();
    let mut sequence: BTreeMap<u16, u32> = BTreeMap::new();
    let mut stopped = None;
    // The log time of the last state message: a tick's states share it, and ticks come in order.
    let mut last_state: Option<u64> = None;
    // One record of the input, kept; false once the data section has ended.
    let mut keep = |rec: Record<'_>| -> Result<bool, Error> {
        match rec {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .map_err(Error::mcap(output))?;
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                if c.schema_id != 0 && !schemas.contains_key(&c.schema_id) {
                    return Ok(true);
                }
                w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .map_err(Error::mcap(output))?;
                channels.insert(c.id, (c.topic, c.message_encoding));
            }
            Record::Message { header, data } => {
                let Some((topic, _)) = channels.get(&header.channel_id) else {
                    return Ok(true);
                };
                if topic.starts_with("/plant/vehicles/")
                    && topic.ends_with("/state")
                    && last_state != Some(header.log_time)
                {
                    last_state = Some(header.log_time);
                    found.ticks += 1;
                }
                w.write_to_known_channel(&header, &data)
                    .map_err(Error::mcap(output))?;
                let s = sequence.entry(header.channel_id).or_default();
                *s = (*s).max(header.sequence.wrapping_add(1));
                found.messages += 1;
                found.last_log_time = Some(
                    found
                        .last_log_time
                        .map_or(header.log_time, |t| t.max(header.log_time)),
                );
            }
            Record::Metadata(md) => {
                metadata.insert(md.name.clone());
                w.write_metadata(&md).map_err(Error::mcap(output))?;
            }
            Record::Attachment { header, data, .. } => {
                w.attach(&Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(Error::mcap(output))?;
            }
            // The end of the data section: what follows is the summary, rebuilt here.
            Record::DataEnd(_) => {
                found.truncated = false;
                return Ok(false);
            }
            _ => {}
        }
        Ok(true)
    };
    if bytes.starts_with(mcap::MAGIC) {
        // The records before an unfinished one are read as any reader would, chunk CRCs
        // checked; a chunk the writer had not finished is then read from its stream.
        let (complete, unfinished) = split_unfinished(&bytes);
        let reader = ChunkFlattener::new_with_options(
            complete,
            Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
        )
        .map_err(Error::mcap(input))?;
        let mut going = true;
        for rec in reader {
            match rec {
                Ok(r) => {
                    going = keep(r)?;
                    if !going {
                        break;
                    }
                }
                Err(e) => {
                    // The first damaged or missing byte: everything before it is kept.
                    stopped = Some(e.to_string());
                    going = false;
                    break;
                }
            }
        }
        if going && let Some((offset, chunk)) = unfinished {
            let (plain, records) = unfinished_chunk_records(chunk);
            stopped = Some(format!(
                "the file ends inside the chunk at byte {offset}: {} records read from its stream",
                records.len()
            ));
            for (op, a, b) in records {
                match mcap::parse_record(op, &plain[a..b]) {
                    Ok(r) => {
                        if !keep(r)? {
                            break;
                        }
                    }
                    Err(_) => break,
                }
            }
        }
    }
    found.stopped = stopped;
    if !metadata.contains(META_SCENARIO)
        && let Some(s) = scenario
    {
        let json = serde_json::to_string(s)
            .map_err(|e| Error::format(output, format!("scenario as JSON: {e}")))?;
        w.write_metadata(&meta(META_SCENARIO, &[("json", json)]))
            .map_err(m)?;
        if !metadata.contains(META_RUN) {
            w.write_metadata(&meta(
                META_RUN,
                &[
                    ("scenario", s.name.clone()),
                    ("seed", s.seed.to_string()),
                    ("duration_s", s.duration_s.to_string()),
                    ("ticks", s.ticks().to_string()),
                    ("control_period_s", s.timing.control_period_s.to_string()),
                ],
            ))
            .map_err(m)?;
        }
        found.metadata_restored = true;
    }

    // The note, on the event topics (registered here if the input never got that far).
    let ns = found.last_log_time.unwrap_or(0);
    let t = ns as f64 * 1e-9;
    let text = format!(
        "log recovered after {why}: {} messages of {} ticks up to t = {t:.3} s kept{}",
        found.messages,
        found.ticks,
        if found.truncated {
            "; what had not reached the disk is lost"
        } else {
            " (the file was finished)"
        }
    );
    let mut next_schema = schemas.keys().max().copied().unwrap_or(0) + 1;
    let mut next_channel = channels.keys().max().copied().unwrap_or(0) + 1;
    let mut channel_for = |w: &mut mcap::Writer<_>,
                           topic: &str,
                           schema: &str,
                           schema_text: &str|
     -> Result<Option<u16>, Error> {
        if let Some((&id, (_, enc))) = channels.iter().find(|(_, (t, _))| t == topic) {
            // The note is JSON; a channel in another encoding is left alone.
            return Ok((enc == "json").then_some(id));
        }
        let sid = match schemas.iter().find(|(_, (n, _))| n == schema) {
            Some((&id, _)) => id,
            None => {
                let id = next_schema;
                next_schema += 1;
                w.add_schema_with_id(id, schema, "jsonschema", schema_text.as_bytes())
                    .map_err(Error::mcap(output))?;
                schemas.insert(id, (schema.into(), "jsonschema".into()));
                id
            }
        };
        let id = next_channel;
        next_channel += 1;
        w.add_channel_with_id(id, sid, topic, "json", &BTreeMap::new())
            .map_err(Error::mcap(output))?;
        channels.insert(id, (topic.into(), "json".into()));
        Ok(Some(id))
    };
    let log = foxglove::Log {
        timestamp: Timestamp::from_nanos(ns),
        level: 3,
        message: text.clone(),
        name: Role::Launcher.name().into(),
        file: String::new(),
        line: 0,
    };
    let structured = EventMsg {
        t,
        tick: 0,
        // A file that ends mid-data is a recorder that died: say so in the kind too.
        kind: if found.truncated {
            EventKind::ProcessDied.name().into()
        } else {
            EventKind::Warning.name().into()
        },
        role: Role::Launcher.name().into(),
        source: None,
        vehicle: None,
        channel: None,
        value: found.messages as f64,
        message: text.clone(),
    };
    let notes: [(&str, &str, String, Vec<u8>); 2] = [
        (
            topics::EVENTS,
            foxglove::LOG,
            foxglove::LOG_SCHEMA.to_string(),
            json(&log, output)?,
        ),
        (
            topics::EVENTS_STRUCTURED,
            schema_name::EVENT,
            topics::event_schema(),
            json(&structured, output)?,
        ),
    ];
    for (topic, schema, schema_text, data) in notes {
        if let Some(id) = channel_for(&mut w, topic, schema, &schema_text)? {
            let seq = sequence.entry(id).or_default();
            w.write_to_known_channel(
                &MessageHeader {
                    channel_id: id,
                    sequence: *seq,
                    log_time: ns,
                    publish_time: ns,
                },
                &data,
            )
            .map_err(m)?;
            *seq = seq.wrapping_add(1);
        }
    }
    w.write_metadata(&meta(
        META_RECOVERY,
        &[
            ("why", why.to_string()),
            ("messages", found.messages.to_string()),
            ("ticks", found.ticks.to_string()),
            ("last_log_time_ns", ns.to_string()),
            ("truncated", found.truncated.to_string()),
            ("stopped", found.stopped.clone().unwrap_or_default()),
        ],
    ))
    .map_err(m)?;
    w.finish().map_err(m)?;
    let file = w
        .into_inner()
        .into_inner()
        .map_err(|e| Error::io(output)(e.into_error()))?;
    file.sync_all().map_err(Error::io(output))?;
    Ok(found)
}

fn meta(name: &str, pairs: &[(&str, String)]) -> Metadata {
    Metadata {
        name: name.into(),
        metadata: pairs
            .iter()
            .map(|(k, v)| ((*k).to_string(), v.clone()))
            .collect(),
    }
}

fn json<T: serde::Serialize>(msg: &T, path: &Path) -> Result<Vec<u8>, Error> {
    serde_json::to_vec(msg).map_err(|e| Error::format(path, format!("encoding the note: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        long(0.05)
    }

    fn long(duration_s: f64) -> Scenario {
        let text = r#"
            name = "rec"
            duration_s = DURATION
            [leader]
            path = { kind = "circle", speed = 1.0, omega = 0.5 }
            [[followers]]
            id = 1
        "#;
        let text = text.replace("DURATION", &duration_s.to_string());
        let s = Scenario::parse(&text, Path::new("rec.toml")).expect("parses");
        s.validate(Path::new("rec.toml")).expect("valid");
        s
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("fleet-recover-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A finished log written by the recorder's writer, `ticks` ticks of a one-follower run.
    fn finished_log(path: &Path, s: &Scenario) {
        let w = crate::writer::LogWriter::create(path, s, &crate::laws::Laws::default()).unwrap();
        write_ticks(w, s);
    }

    /// Every tick of `s` into `w`, then the log finished; what `w` wrote to.
    fn write_ticks<W: std::io::Write + std::io::Seek>(
        mut w: crate::writer::LogWriter<W>,
        s: &Scenario,
    ) -> W {
        use crate::writer::{End, Losses, TickData};
        use plant::bus::{AgentOutput, TruthState, truth_flags};
        for k in 0..s.ticks() {
            let truth: Vec<TruthState> = (0..2)
                .map(|i| TruthState {
                    vehicle: i,
                    flags: if i == 0 { 0 } else { truth_flags::SIMULATED },
                    x: k as f64,
                    ..Default::default()
                })
                .collect();
            let agents: Vec<AgentOutput> = (0..2)
                .map(|i| AgentOutput {
                    tick: k,
                    vehicle: i,
                    ..Default::default()
                })
                .collect();
            w.write_tick(&TickData {
                tick: k,
                t: k as f64 * 0.001,
                truth: &truth,
                agents: &agents,
                links: &[],
            })
            .unwrap();
        }
        w.finish(Losses::default(), End::Complete).unwrap().1
    }

    #[test]
    fn chunk_indexes_kept_on_disk_give_the_bytes_of_indexes_kept_in_memory() {
        // `LogWriter::create` keeps the chunk indexes in an unnamed file until the summary;
        // `LogWriter::new` on memory keeps them in the `mcap` writer's list.
        let d = dir("spill");
        let s = long(20.0);
        let on_disk = d.join("disk.mcap");
        finished_log(&on_disk, &s);
        let laws = crate::laws::Laws::default();
        let w = crate::writer::LogWriter::new(
            std::io::Cursor::new(Vec::new()),
            &s,
            &laws,
            Path::new("memory"),
        )
        .unwrap();
        let in_memory = write_ticks(w, &s).into_inner();
        let bytes = std::fs::read(&on_disk).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        assert!(
            summary.chunk_indexes.len() >= 3,
            "{} chunks: too few to show the order of the spilled indexes",
            summary.chunk_indexes.len()
        );
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| !c.message_index_offsets.is_empty()),
            "a chunk index without message indexes"
        );
        assert_eq!(
            summary.stats.as_ref().map(|s| s.chunk_count as usize),
            Some(summary.chunk_indexes.len())
        );
        assert!(bytes == in_memory, "the two logs differ");
        // Nothing but the log is left beside it.
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [std::ffi::OsString::from("disk.mcap")]);
        let _ = std::fs::remove_dir_all(&d);
    }

    fn count(path: &Path) -> BTreeMap<String, u64> {
        let bytes = std::fs::read(path).unwrap();
        // The strict reader: magic at both ends, summary present.
        assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "no summary");
        let mut n = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            *n.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
        }
        n
    }

    #[test]
    fn a_finished_log_keeps_every_message_and_gains_a_note() {
        let d = dir("finished");
        let s = scenario();
        let (a, b) = (d.join("a.mcap"), d.join("b.mcap"));
        finished_log(&a, &s);
        let r = recover(&a, &b, "a test", None).unwrap();
        assert!(!r.truncated);
        let (before, after) = (count(&a), count(&b));
        assert_eq!(
            after[topics::EVENTS],
            before.get(topics::EVENTS).unwrap_or(&0) + 1
        );
        for (t, n) in &before {
            if !t.starts_with("/events") {
                assert_eq!(after[t], *n, "{t}");
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_truncated_log_keeps_its_complete_chunks() {
        let d = dir("truncated");
        // Long enough for several chunks, so that the cut falls inside the data.
        let s = long(20.0);
        let (a, cut, b) = (d.join("a.mcap"), d.join("cut.mcap"), d.join("b.mcap"));
        finished_log(&a, &s);
        let bytes = std::fs::read(&a).unwrap();
        // Cut in the middle of the data: no summary, no footer, a partial record at the end.
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let r = recover(&cut, &b, "the recorder was killed by signal 9", None).unwrap();
        assert!(r.truncated);
        let (before, after) = (count(&a), count(&b));
        assert_eq!(after[topics::EVENTS], 1, "the note");
        let state = "/plant/vehicles/1/state";
        assert!(
            after[state] > 0 && after[state] < before[state],
            "{} of {} states kept",
            after[state],
            before[state]
        );
        // The metadata written first survives.
        let log = crate::report::Log::load(&b).unwrap();
        assert_eq!(log.scenario.name, "rec");
        assert!(
            log.events
                .iter()
                .any(|e| e.data.message.contains("recovered after the recorder")),
            "note missing"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_empty_file_becomes_a_log_with_the_scenario_and_the_note() {
        let d = dir("empty");
        let s = scenario();
        let (a, b) = (d.join("a.mcap"), d.join("b.mcap"));
        std::fs::write(&a, b"").unwrap();
        assert!(recover(&a, &b, "x", None).is_err(), "nothing to recover");
        let r = recover(&a, &b, "x", Some(&s)).unwrap();
        assert!(r.metadata_restored && r.messages == 0);
        let log = crate::report::Log::load(&b).unwrap();
        assert_eq!(log.scenario.name, "rec");
        let _ = std::fs::remove_dir_all(&d);
    }
}
