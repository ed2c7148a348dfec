//! A blocking OpenIGTLink client on its own thread.
//!
//! [`IgtlClient::spawn`] starts a thread that connects to `host:port`, reads `IMAGE` messages
//! with [`MessageReader`] and queues [`ReceivedFrame`]s for the
//! consumer (bounded: the oldest frame is dropped and counted when the consumer falls
//! behind). When the sender goes away — EOF, I/O error, idle timeout, or a framing error
//! (see [`crate::stream`]) — it closes the socket and reconnects with exponential back-off
//! (`backoff_initial` doubling up to `backoff_max`; reset after a connection delivers a
//! frame). Rejected messages with a sane header are counted by reason and skipped; the
//! connection carries on.

use crate::error::{Error, Stats};
use crate::header::Limits;
use crate::image::Frame;
use crate::stream::{MessageReader, ReadError};
use std::collections::VecDeque;
use std::io;
use std::io::Write as _;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

/// Something the client thread did, for the caller's log.
#[derive(Debug)]
#[non_exhaustive]
pub enum ClientEvent {
    /// Connected to this address.
    Connected(SocketAddr),
    /// A connection attempt failed; the next one follows after `retry_in`.
    ConnectFailed {
        /// Kind of the I/O error.
        error: io::ErrorKind,
        /// Back-off before the next attempt.
        retry_in: Duration,
    },
    /// A message was rejected and skipped; the connection continues.
    Rejected(Error),
    /// The connection was dropped for this reason (a reconnect follows).
    Disconnected(String),
}

/// A callback receiving [`ClientEvent`]s on the client thread (keep it short).
pub type EventHook = Arc<dyn Fn(&ClientEvent) + Send + Sync>;

/// Client configuration. [`ClientConfig::new`] gives the documented defaults.
#[derive(Clone)]
pub struct ClientConfig {
    /// Host name or address of the sender (e.g. PLUS, a pyigtl server).
    pub host: String,
    /// TCP port (default [`crate::DEFAULT_PORT`], 18944).
    pub port: u16,
    /// Bounds on untrusted input.
    pub limits: Limits,
    /// Timeout of one connection attempt (default 1 s).
    pub connect_timeout: Duration,
    /// Socket read timeout: how often the thread checks for stop while waiting (default 50 ms).
    pub poll_interval: Duration,
    /// Drop and re-establish a connection on which no byte arrived for this long (default
    /// 5 s); `None` waits forever.
    pub idle_timeout: Option<Duration>,
    /// First reconnect delay (default 100 ms).
    pub backoff_initial: Duration,
    /// Largest reconnect delay (default 2 s).
    pub backoff_max: Duration,
    /// Frames queued for the consumer before the oldest is dropped (default 4, at least 1).
    pub queue_capacity: usize,
    /// Send a version-2 `STATUS` ("OK") right after connecting, so servers that answer in
    /// the client's header version (PLUS) send version 2 with metadata (default on; see
    /// [`crate::status`]). Turn it off for a server that cannot skip a message it does not know.
    pub hello: bool,
    /// Optional event callback (for logging).
    pub on_event: Option<EventHook>,
}

impl core::fmt::Debug for ClientConfig {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ClientConfig")
            .field("host", &self.host)
            .field("port", &self.port)
            .field("limits", &self.limits)
            .field("connect_timeout", &self.connect_timeout)
            .field("poll_interval", &self.poll_interval)
            .field("idle_timeout", &self.idle_timeout)
            .field("backoff_initial", &self.backoff_initial)
            .field("backoff_max", &self.backoff_max)
            .field("queue_capacity", &self.queue_capacity)
            .field("hello", &self.hello)
            .field("on_event", &self.on_event.is_some())
            .finish()
    }
}

impl ClientConfig {
    /// Defaults for `host:port`.
    #[must_use]
    pub fn new(host: impl Into<String>, port: u16) -> Self {
        Self {
            host: host.into(),
            port,
            limits: Limits::default(),
            connect_timeout: Duration::from_secs(1),
            poll_interval: Duration::from_millis(50),
            idle_timeout: Some(Duration::from_secs(5)),
            backoff_initial: Duration::from_millis(100),
            backoff_max: Duration::from_secs(2),
            queue_capacity: 4,
            hello: true,
            on_event: None,
        }
    }
}

/// The delay sequence of reconnect attempts: `initial`, doubling, capped at `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// Starts at `initial` (a zero `initial` is raised to 1 ms so doubling progresses).
    #[must_use]
    pub fn new(initial: Duration, max: Duration) -> Self {
        let initial = initial.max(Duration::from_millis(1));
        let max = max.max(initial);
        Self { initial, max, next: initial }
    }

    /// The delay to wait now; the following one is doubled (up to the cap).
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = self.next.saturating_mul(2).min(self.max);
        d
    }

    /// Back to `initial` (after a connection that worked).
    pub fn reset(&mut self) {
        self.next = self.initial;
    }
}

/// A frame with its timestamps.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedFrame {
    /// The decoded frame (its `timestamp` is the raw header value).
    pub frame: Frame,
    /// The header timestamp as a time, `None` when the sender put 0.
    pub message_time: Option<SystemTime>,
    /// Wall-clock time when the whole message had been read.
    pub arrival_time: SystemTime,
    /// Monotonic time when the whole message had been read.
    pub arrival_instant: Instant,
}

impl ReceivedFrame {
    /// The message timestamp, or the arrival time when the sender put 0.
    #[must_use]
    pub fn time(&self) -> SystemTime {
        self.message_time.unwrap_or(self.arrival_time)
    }
}

#[derive(Default)]
struct Queue {
    frames: VecDeque<ReceivedFrame>,
    stats: Stats,
    finished: bool,
}

struct Shared {
    queue: Mutex<Queue>,
    ready: Condvar,
    stop: Arc<AtomicBool>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The client: a background thread receiving frames, and the consumer's end of its queue.
/// Dropping it stops and joins the thread (within about `poll_interval` + `connect_timeout`).
pub struct IgtlClient {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl core::fmt::Debug for IgtlClient {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("IgtlClient").field("stats", &self.stats()).finish()
    }
}

impl IgtlClient {
    /// Starts the client thread. Connection failures are not errors here: the thread keeps
    /// retrying with back-off until [`IgtlClient::stop`] or drop.
    ///
    /// # Errors
    /// Only if the thread cannot be spawned.
    pub fn spawn(config: ClientConfig) -> io::Result<Self> {
        let shared = Arc::new(Shared {
            queue: Mutex::new(Queue::default()),
            ready: Condvar::new(),
            stop: Arc::new(AtomicBool::new(false)),
        });
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new().name("igtl-client".into()).spawn(move || {
            run(&config, &worker);
            worker.lock().finished = true;
            worker.ready.notify_all();
        })?;
        Ok(Self { shared, thread: Some(thread) })
    }

    /// The oldest queued frame, waiting up to `timeout` for one.
    #[must_use]
    pub fn recv_timeout(&self, timeout: Duration) -> Option<ReceivedFrame> {
        let deadline = Instant::now() + timeout;
        let mut q = self.shared.lock();
        loop {
            if let Some(f) = q.frames.pop_front() {
                return Some(f);
            }
            let now = Instant::now();
            if now >= deadline || q.finished {
                return None;
            }
            q = self.shared.ready.wait_timeout(q, deadline - now).map_or_else(|e| e.into_inner().0, |r| r.0);
        }
    }

    /// The oldest queued frame, if any, without waiting.
    #[must_use]
    pub fn try_recv(&self) -> Option<ReceivedFrame> {
        self.shared.lock().frames.pop_front()
    }

    /// The newest queued frame, discarding older ones (counted as dropped), without waiting.
    #[must_use]
    pub fn latest(&self) -> Option<ReceivedFrame> {
        let mut q = self.shared.lock();
        let newest = q.frames.pop_back();
        let older = q.frames.len() as u64;
        q.frames.clear();
        q.stats.dropped_frames += older;
        newest
    }

    /// A snapshot of the counters.
    #[must_use]
    pub fn stats(&self) -> Stats {
        self.shared.lock().stats.clone()
    }

    /// Stops the thread and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for IgtlClient {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn emit(config: &ClientConfig, event: ClientEvent) {
    if let Some(hook) = &config.on_event {
        hook(&event);
    }
}

/// Sleeps `d` in slices, returning early (true) when stop is set.
fn sleep_unless_stopped(stop: &AtomicBool, d: Duration) -> bool {
    let end = Instant::now() + d;
    loop {
        if stop.load(Ordering::Relaxed) {
            return true;
        }
        let now = Instant::now();
        if now >= end {
            return false;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(20)));
    }
}

fn connect(config: &ClientConfig) -> io::Result<TcpStream> {
    let mut last = io::Error::new(io::ErrorKind::NotFound, "host resolved to no address");
    for addr in (config.host.as_str(), config.port).to_socket_addrs()? {
        match TcpStream::connect_timeout(&addr, config.connect_timeout) {
            Ok(s) => return Ok(s),
            Err(e) => last = e,
        }
    }
    Err(last)
}

fn run(config: &ClientConfig, shared: &Shared) {
    let stop = &*shared.stop;
    let mut backoff = Backoff::new(config.backoff_initial, config.backoff_max);
    let capacity = config.queue_capacity.max(1);
    while !stop.load(Ordering::Relaxed) {
        let stream = match connect(config).and_then(|s| {
            s.set_read_timeout(Some(config.poll_interval.max(Duration::from_millis(1))))?;
            s.set_nodelay(true)?;
            Ok(s)
        }) {
            Ok(s) => s,
            Err(e) => {
                let retry_in = backoff.next_delay();
                shared.lock().stats.connect_failures += 1;
                emit(config, ClientEvent::ConnectFailed { error: e.kind(), retry_in });
                if sleep_unless_stopped(stop, retry_in) {
                    return;
                }
                continue;
            }
        };
        {
            let mut q = shared.lock();
            q.stats.connects += 1;
            if q.stats.connects > 1 {
                q.stats.reconnects += 1;
            }
        }
        if let Ok(addr) = stream.peer_addr() {
            emit(config, ClientEvent::Connected(addr));
        }
        if config.hello {
            let hello = crate::status::encode_status(
                "contactus",
                crate::Timestamp::from_system_time(SystemTime::now()),
                0,
                crate::status::STATUS_OK,
                0,
                "",
                "contactus client connected",
            );
            // A failed write shows up as a read error below; nothing else to do here.
            let _ = (&stream).write_all(&hello);
        }
        let mut reader = MessageReader::new(stream, config.limits)
            .with_idle_timeout(config.idle_timeout)
            .with_stop_flag(Arc::clone(&shared.stop));
        let mut counted = 0u64;
        let why = loop {
            let result = reader.read_frame();
            let mut q = shared.lock();
            q.stats.bytes += reader.bytes_read() - counted;
            counted = reader.bytes_read();
            match result {
                Ok((_, frame)) => {
                    let message_time = (!frame.timestamp.is_zero()).then(|| frame.timestamp.to_system_time());
                    let received = ReceivedFrame {
                        frame,
                        message_time,
                        arrival_time: SystemTime::now(),
                        arrival_instant: Instant::now(),
                    };
                    if q.frames.len() >= capacity {
                        q.frames.pop_front();
                        q.stats.dropped_frames += 1;
                    }
                    q.frames.push_back(received);
                    q.stats.frames += 1;
                    drop(q);
                    shared.ready.notify_all();
                    backoff.reset();
                }
                Err(ReadError::Rejected(reason)) => {
                    q.stats.record(reason);
                    drop(q);
                    emit(config, ClientEvent::Rejected(reason));
                }
                Err(ReadError::Stopped) => return,
                Err(e) => {
                    match &e {
                        ReadError::Framing(reason) => q.stats.record(*reason),
                        ReadError::Idle => q.stats.idle_timeouts += 1,
                        ReadError::Io(_) => q.stats.io_errors += 1,
                        _ => {}
                    }
                    q.stats.disconnects += 1;
                    break e;
                }
            }
        };
        let _ = reader.get_ref().shutdown(std::net::Shutdown::Both);
        drop(reader);
        let retry_in = backoff.next_delay();
        emit(config, ClientEvent::Disconnected(format!("{why}; reconnecting in {retry_in:?}")));
        if sleep_unless_stopped(stop, retry_in) {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_from_initial_to_the_cap_and_resets() {
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_secs(2));
        let seq: Vec<u128> = (0..7).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(seq, vec![100, 200, 400, 800, 1600, 2000, 2000]);
        b.reset();
        assert_eq!(b.next_delay(), Duration::from_millis(100));
    }
}
