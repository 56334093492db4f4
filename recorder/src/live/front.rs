//! The live view's front door: what the `foxglove` crate's server does not do, done between it
//! and the clients, without touching the protocol it speaks.
//!
//! - **The protocol's older name.** The crate (0.30, and every version since 0.5) accepts only
//!   the subprotocol `foxglove.sdk.v1`, the new name of `foxglove.websocket.v1`; Foxglove Studio
//!   1.x and other clients of the published protocol offer only the old name and would get
//!   HTTP 400. The front answers a client that offers only `foxglove.websocket.v1` under that
//!   name, and asks the server for `foxglove.sdk.v1`. The messages are the same either way:
//!   `foxglove.sdk.v1` is the server's v1 ("channel advertisements carry inline schemas").
//! - **A count of what a slow client lost.** The server drops the oldest messages of a client
//!   whose queue is full, and says nothing of how many. Here the server's queue is made so deep
//!   that it never fills (the front reads it at once, on a thread of its own per client), and
//!   the front keeps each client's queue instead: at most [`super::BACKLOG`] message-data frames,
//!   the oldest dropped and counted when a new one comes to a full queue. Everything else the
//!   server sends (advertisements, status, server info: text and other binary ops) is never
//!   dropped.
//!
//! Bytes pass through unchanged, frame by frame: the front reads only each frame's header (RFC
//! 6455 §5.2) and the first payload byte (the Foxglove binary opcode; 1 is message data).

use std::collections::VecDeque;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// The subprotocol's published name, which Foxglove Studio 1.x offers.
pub const OLD_NAME: &str = "foxglove.websocket.v1";
/// The name the `foxglove` crate's server accepts for the same protocol.
pub const SDK_NAME: &str = "foxglove.sdk.v1";
/// An HTTP head larger than this is no WebSocket handshake.
const MAX_HEAD: usize = 16 * 1024;
/// How long a client has to send its handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);
/// The Foxglove binary opcode of message data.
const MESSAGE_DATA: u8 = 1;
/// The kernel's send buffer for a client: fixed, so that a stalled client holds a known amount
/// in the kernel (the kernel would otherwise grow it to megabytes) and the rest is counted here.
const CLIENT_SNDBUF: libc::c_int = 256 * 1024;

/// The front, running: what it counted, and its clients' queues.
#[derive(Default)]
pub struct Front {
    /// Message-data frames dropped because a client did not read them in time.
    dropped: AtomicU64,
    /// The queues of the clients connected now.
    queues: Mutex<Vec<Arc<Queue>>>,
    gone: Condvar,
}

impl Front {
    /// Message-data frames dropped so far for clients that did not read them in time.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Once the server has stopped: wait up to `timeout` for every client to be written what
    /// is queued for it. Returns the frames still undelivered then (a client that stopped
    /// reading for good), which are counted as dropped.
    pub fn drain(&self, timeout: Duration) -> u64 {
        let end = std::time::Instant::now() + timeout;
        let mut queues = self.queues.lock().unwrap_or_else(|e| e.into_inner());
        while !queues.is_empty() {
            let left = end.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                break;
            }
            queues = self
                .gone
                .wait_timeout(queues, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        let undelivered: u64 = queues.iter().map(|q| q.len() as u64).sum();
        self.dropped.fetch_add(undelivered, Ordering::Relaxed);
        undelivered
    }
}

/// Accept clients on `listener` and pass each one through to the server at `backend`, each
/// queueing at most `backlog` message-data frames. Runs until the process ends.
pub fn start(listener: TcpListener, backend: SocketAddr, backlog: usize) -> Arc<Front> {
    let front = Arc::new(Front::default());
    let f = front.clone();
    std::thread::Builder::new()
        .name("live-front".into())
        .spawn(move || {
            for client in listener.incoming() {
                let Ok(client) = client else { continue };
                let f = f.clone();
                let _ = std::thread::Builder::new()
                    .name("live-client".into())
                    .spawn(move || {
                        if let Err(e) = serve(client, backend, backlog, &f) {
                            // A client that goes away mid-handshake is no news.
                            if e.kind() != io::ErrorKind::UnexpectedEof {
                                eprintln!("fleet viewer: a client: {e}");
                            }
                        }
                    });
            }
        })
        .expect("starting the live view's front thread");
    front
}

fn serve(client: TcpStream, backend: SocketAddr, backlog: usize, front: &Front) -> io::Result<()> {
    client.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
    let mut from_client = BufReader::new(client.try_clone()?);
    let request = read_head(&mut from_client)?;
    let (request, renamed) = rename_offer(&request);
    let mut server = TcpStream::connect(backend)?;
    server.set_nodelay(true)?;
    server.write_all(request.as_bytes())?;
    let mut from_server = BufReader::new(server.try_clone()?);
    let response = read_head(&mut from_server)?;
    let response = if renamed {
        rename_answer(&response)
    } else {
        response
    };
    let mut to_client = client.try_clone()?;
    to_client.set_nodelay(true)?;
    set_sndbuf(&to_client, CLIENT_SNDBUF)?;
    to_client.write_all(response.as_bytes())?;
    client.set_read_timeout(None)?;
    if !response.starts_with("HTTP/1.1 101") {
        // The server's refusal (its body follows), then nothing more.
        io::copy(&mut from_server, &mut to_client)?;
        return Ok(());
    }

    // Client → server: unchanged (its subscriptions, its close).
    let mut to_server = server.try_clone()?;
    let up = std::thread::spawn(move || {
        let _ = io::copy(&mut from_client, &mut to_server);
        let _ = to_server.shutdown(Shutdown::Write);
    });
    // Server → client: through the bounded queue, written by a thread of its own so that the
    // server's side is always read at once.
    let queue = Arc::new(Queue::new(backlog));
    front
        .queues
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(queue.clone());
    let q = queue.clone();
    let down = std::thread::spawn(move || {
        while let Some(frame) = q.pop() {
            if to_client.write_all(&frame).is_err() {
                q.close();
                break;
            }
        }
        let _ = to_client.shutdown(Shutdown::Both);
    });
    while !queue.closed() {
        match read_frame(&mut from_server) {
            Ok(Some(frame)) => {
                let droppable = frame.droppable();
                if queue.push(frame.bytes, droppable) {
                    front.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(None) | Err(_) => break,
        }
    }
    queue.finish();
    let _ = down.join();
    let _ = server.shutdown(Shutdown::Both);
    let _ = up.join();
    let mut queues = front.queues.lock().unwrap_or_else(|e| e.into_inner());
    queues.retain(|q| !Arc::ptr_eq(q, &queue));
    front.gone.notify_all();
    Ok(())
}

fn set_sndbuf(s: &TcpStream, bytes: libc::c_int) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    // SAFETY: setsockopt on an open socket of ours, with a pointer to a live c_int and its size.
    let r = unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            (&bytes as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// An HTTP head, through its empty line.
fn read_head(r: &mut impl BufRead) -> io::Result<String> {
    let mut head = String::new();
    loop {
        let n = r.read_line(&mut head)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        if head.len() > MAX_HEAD {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "an HTTP head of more than 16 KiB",
            ));
        }
        if head.ends_with("\r\n\r\n") {
            return Ok(head);
        }
    }
}

/// The client's request with `foxglove.websocket.v1` offered as `foxglove.sdk.v1`, when it
/// offers the old name and none the server knows; and whether it did.
fn rename_offer(head: &str) -> (String, bool) {
    let mut renamed = false;
    let lines: Vec<String> = head
        .split_inclusive("\r\n")
        .map(|line| match protocol_value(line) {
            Some(offered) => {
                let names: Vec<&str> = offered.split(',').map(str::trim).collect();
                let server_knows = names.iter().any(|n| n.starts_with("foxglove.sdk."));
                if !server_knows && names.contains(&OLD_NAME) {
                    renamed = true;
                    format!("Sec-WebSocket-Protocol: {SDK_NAME}\r\n")
                } else {
                    line.to_string()
                }
            }
            None => line.to_string(),
        })
        .collect();
    (lines.concat(), renamed)
}

/// The server's answer with the protocol it chose named as the client asked for it.
fn rename_answer(head: &str) -> String {
    head.split_inclusive("\r\n")
        .map(|line| match protocol_value(line) {
            Some(SDK_NAME) => format!("Sec-WebSocket-Protocol: {OLD_NAME}\r\n"),
            _ => line.to_string(),
        })
        .collect()
}

/// The value of a `Sec-WebSocket-Protocol` header line.
fn protocol_value(line: &str) -> Option<&str> {
    let (name, value) = line.split_once(':')?;
    name.trim()
        .eq_ignore_ascii_case("sec-websocket-protocol")
        .then(|| value.trim())
}

/// One WebSocket frame as it came, header and payload.
struct Frame {
    bytes: Vec<u8>,
    header_len: usize,
}

impl Frame {
    /// A whole (unfragmented) binary frame of Foxglove message data: the one kind a client can
    /// lose without the rest of the stream losing its meaning.
    fn droppable(&self) -> bool {
        self.bytes[0] == 0x82 && self.bytes.get(self.header_len) == Some(&MESSAGE_DATA)
    }
}

/// Read one frame; `None` at a clean end of the stream.
fn read_frame(r: &mut impl Read) -> io::Result<Option<Frame>> {
    let mut head = [0u8; 2];
    match r.read_exact(&mut head) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let mut bytes = head.to_vec();
    let len = match head[1] & 0x7f {
        126 => {
            let mut l = [0u8; 2];
            r.read_exact(&mut l)?;
            bytes.extend_from_slice(&l);
            u64::from(u16::from_be_bytes(l))
        }
        127 => {
            let mut l = [0u8; 8];
            r.read_exact(&mut l)?;
            bytes.extend_from_slice(&l);
            u64::from_be_bytes(l)
        }
        n => u64::from(n),
    };
    if head[1] & 0x80 != 0 {
        let mut key = [0u8; 4];
        r.read_exact(&mut key)?;
        bytes.extend_from_slice(&key);
    }
    let header_len = bytes.len();
    let len = usize::try_from(len)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "a frame too large"))?;
    bytes.resize(header_len + len, 0);
    r.read_exact(&mut bytes[header_len..])?;
    Ok(Some(Frame { bytes, header_len }))
}

/// A client's outgoing frames: at most `backlog` droppable ones, the oldest dropped first.
struct Queue {
    backlog: usize,
    state: Mutex<State>,
    ready: Condvar,
    closed: AtomicBool,
}

#[derive(Default)]
struct State {
    frames: VecDeque<(bool, Vec<u8>)>,
    droppable: usize,
    finished: bool,
}

impl Queue {
    fn new(backlog: usize) -> Self {
        Self {
            backlog: backlog.max(1),
            state: Mutex::new(State::default()),
            ready: Condvar::new(),
            closed: AtomicBool::new(false),
        }
    }

    /// Queue a frame; returns true when a droppable frame was dropped to make room.
    fn push(&self, frame: Vec<u8>, droppable: bool) -> bool {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let mut dropped = false;
        if droppable {
            if s.droppable >= self.backlog
                && let Some(i) = s.frames.iter().position(|(d, _)| *d)
            {
                s.frames.remove(i);
                s.droppable -= 1;
                dropped = true;
            }
            s.droppable += 1;
        }
        s.frames.push_back((droppable, frame));
        self.ready.notify_one();
        dropped
    }

    /// The next frame to write; `None` once the server's side has ended and all are written.
    fn pop(&self) -> Option<Vec<u8>> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some((d, f)) = s.frames.pop_front() {
                if d {
                    s.droppable -= 1;
                }
                return Some(f);
            }
            if s.finished || self.closed() {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Frames queued.
    fn len(&self) -> usize {
        self.state
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .frames
            .len()
    }

    /// The server's side ended: write what is queued, then end.
    fn finish(&self) {
        self.state
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .finished = true;
        self.ready.notify_one();
    }

    /// The client's side failed: nothing more will be written.
    fn close(&self) {
        self.closed.store(true, Ordering::Relaxed);
    }

    fn closed(&self) -> bool {
        self.closed.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQUEST: &str =
        "GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn the_old_name_alone_is_asked_for_under_the_new_and_answered_under_the_old() {
        let (req, renamed) = rename_offer(REQUEST);
        assert!(renamed);
        assert!(req.contains("\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n"));
        let answer =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert_eq!(
            rename_answer(answer),
            "HTTP/1.1 101 Switching Protocols\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
        );
    }

    #[test]
    fn a_client_that_offers_a_name_the_server_knows_is_left_alone() {
        for offer in [
            "foxglove.websocket.v1, foxglove.sdk.v1",
            "foxglove.sdk.v1.1",
        ] {
            let head = REQUEST.replace(OLD_NAME, offer);
            assert_eq!(rename_offer(&head), (head.clone(), false));
        }
    }

    #[test]
    fn a_full_queue_drops_the_oldest_message_data_and_nothing_else() {
        let q = Queue::new(2);
        assert!(!q.push(b"text".to_vec(), false));
        assert!(!q.push(b"m1".to_vec(), true));
        assert!(!q.push(b"m2".to_vec(), true));
        assert!(q.push(b"m3".to_vec(), true));
        assert!(!q.push(b"adv".to_vec(), false));
        q.finish();
        let out: Vec<Vec<u8>> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(out, [&b"text"[..], b"m2", b"m3", b"adv"]);
    }

    #[test]
    fn frames_are_read_whole_with_every_length_form() {
        for len in [5usize, 126, 70_000] {
            let mut wire = vec![0x82];
            match len {
                0..=125 => wire.push(len as u8),
                126..=65535 => {
                    wire.push(126);
                    wire.extend_from_slice(&(len as u16).to_be_bytes());
                }
                _ => {
                    wire.push(127);
                    wire.extend_from_slice(&(len as u64).to_be_bytes());
                }
            }
            let header = wire.len();
            wire.push(MESSAGE_DATA);
            wire.resize(header + len, 7);
            wire.extend_from_slice(&[0x81, 1, b'x']);
            let mut r = &wire[..];
            let f = read_frame(&mut r).unwrap().unwrap();
            assert_eq!((f.bytes.len(), f.droppable()), (header + len, true));
            let t = read_frame(&mut r).unwrap().unwrap();
            assert_eq!((t.droppable(), t.bytes), (false, vec![0x81, 1, b'x']));
            assert!(read_frame(&mut r).unwrap().is_none());
        }
    }
}
