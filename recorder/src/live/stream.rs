//! The live view's log stream: the byte stream of an unchunked MCAP log ([`LogWriter::live`]),
//! read back record by record as it is written, each schema and channel turned into a channel
//! of the WebSocket server and each message logged on it.
//!
//! The live topics are thus the log's by construction: the same [`LogWriter`] encodes them, and
//! this stream only moves its records (parsed by the `mcap` crate's own reader) to the server.
//!
//! [`LogWriter::live`]: crate::writer::LogWriter::live
//! [`LogWriter`]: crate::writer::LogWriter

use std::collections::BTreeMap;
use std::io::{self, Seek, SeekFrom, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use foxglove::{Context, PartialMetadata, RawChannel, Schema};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// Where the live log's bytes go: parsed into records, published on `ctx`'s channels.
pub struct LiveStream {
    ctx: Arc<Context>,
    reader: LinearReader,
    pos: u64,
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, Arc<RawChannel>>,
    served: Arc<AtomicU64>,
}

fn invalid(e: impl std::fmt::Display) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("live log stream: {e}"))
}

impl LiveStream {
    /// A stream that publishes on `ctx` (the WebSocket server's context).
    pub fn new(ctx: Arc<Context>) -> Self {
        Self {
            ctx,
            // The stream has no end: the writer's footer is never read.
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default().with_skip_end_magic(true),
            ),
            pos: 0,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            served: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Messages handed to the server while a client was subscribed to their topic, counted as
    /// they go (the stream itself is inside the writer).
    pub fn served(&self) -> Arc<AtomicU64> {
        self.served.clone()
    }

    /// Topics registered so far (the log's channels), in channel order.
    pub fn topics(&self) -> Vec<String> {
        self.channels
            .values()
            .map(|c| c.topic().to_string())
            .collect()
    }

    fn record(&mut self, r: Record<'_>) -> io::Result<()> {
        match r {
            Record::Schema { header, data } => {
                let schema = Schema::new(header.name, header.encoding, data.into_owned());
                self.schemas.insert(header.id, schema);
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).cloned();
                let ch = self
                    .ctx
                    .channel_builder(c.topic)
                    .message_encoding(c.message_encoding)
                    .metadata(c.metadata.into_iter().collect())
                    .schema(schema)
                    .build_raw()
                    .map_err(invalid)?;
                self.channels.insert(c.id, ch);
            }
            Record::Message { header, data } => {
                if let Some(ch) = self.channels.get(&header.channel_id) {
                    if ch.has_sinks() {
                        self.served.fetch_add(1, Ordering::Relaxed);
                    }
                    ch.log_with_meta(
                        &data,
                        PartialMetadata {
                            log_time: Some(header.log_time),
                        },
                    );
                }
            }
            // Metadata, the footer: nothing a live viewer shows.
            _ => {}
        }
        Ok(())
    }
}

impl Write for LiveStream {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.reader.insert(buf.len()).copy_from_slice(buf);
        self.reader.notify_read(buf.len());
        self.pos += buf.len() as u64;
        loop {
            let event = match self.reader.next_event() {
                None => break,
                Some(e) => e.map_err(invalid)?,
            };
            match event {
                LinearReadEvent::ReadRequest(_) => break,
                LinearReadEvent::Record { opcode, data } => {
                    let r = mcap::parse_record(opcode, data)
                        .map_err(invalid)?
                        .into_owned();
                    self.record(r)?;
                }
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The unchunked writer seeks only to ask where it is.
impl Seek for LiveStream {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        match to {
            SeekFrom::Current(0) | SeekFrom::End(0) => Ok(self.pos),
            SeekFrom::Start(p) if p == self.pos => Ok(self.pos),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "live log stream: cannot seek back",
            )),
        }
    }
}
