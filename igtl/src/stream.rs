//! Reading OpenIGTLink messages from a byte stream.
//!
//! Resynchronisation rule: the protocol has no sync marker, so after a header that fails its
//! checks (version, type name, `BODY_SIZE` bound) or a stream that ends mid-message there is no
//! way to find the next message: [`ReadError::Framing`] tells the caller to drop the
//! connection. After a sane header the body is always read in full (it is within
//! [`Limits::max_body`]), so a bad body — wrong CRC, unknown type, bad image header, wrong
//! pixel count — is [`ReadError::Rejected`] and the next message starts right after it.

use crate::error::Error;
use crate::header::{HEADER_SIZE, Header, Limits};
use crate::image::{Frame, decode_frame};
use std::io::{self, ErrorKind, Read};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Why [`MessageReader::read_frame`] did not return a frame.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReadError {
    /// The peer closed the stream at a message boundary.
    Closed,
    /// No byte arrived within the idle timeout.
    Idle,
    /// The stop flag was raised while waiting.
    Stopped,
    /// An I/O error other than a timeout.
    Io(io::Error),
    /// The header was bad or the stream ended mid-message: framing is lost.
    Framing(Error),
    /// A whole message was read and rejected; the stream is still in sync.
    Rejected(Error),
}

impl ReadError {
    /// The codec reason, for [`ReadError::Framing`] and [`ReadError::Rejected`].
    #[must_use]
    pub fn reason(&self) -> Option<Error> {
        match self {
            ReadError::Framing(e) | ReadError::Rejected(e) => Some(*e),
            _ => None,
        }
    }

    /// True when the caller should keep reading from the same stream.
    #[must_use]
    pub fn can_continue(&self) -> bool {
        matches!(self, ReadError::Rejected(_))
    }
}

impl core::fmt::Display for ReadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReadError::Closed => write!(f, "peer closed the connection"),
            ReadError::Idle => write!(f, "no data within the idle timeout"),
            ReadError::Stopped => write!(f, "stopped"),
            ReadError::Io(e) => write!(f, "I/O error: {e}"),
            ReadError::Framing(e) => write!(f, "framing lost: {e}"),
            ReadError::Rejected(e) => write!(f, "message rejected: {e}"),
        }
    }
}

impl std::error::Error for ReadError {}

/// Reads messages from `R`, reusing one body buffer (grown at most to `limits.max_body`).
///
/// With a socket read timeout set, timeouts are retried (checking the stop flag and the idle
/// timeout between tries) without losing bytes already read, so a message split across
/// timeouts is still read whole.
#[derive(Debug)]
pub struct MessageReader<R> {
    inner: R,
    limits: Limits,
    idle_timeout: Option<Duration>,
    stop: Option<Arc<AtomicBool>>,
    buf: Vec<u8>,
    bytes_read: u64,
}

impl<R: Read> MessageReader<R> {
    /// A reader with `limits`, no idle timeout and no stop flag.
    pub fn new(inner: R, limits: Limits) -> Self {
        Self { inner, limits, idle_timeout: None, stop: None, buf: Vec::new(), bytes_read: 0 }
    }

    /// Give up with [`ReadError::Idle`] when no byte arrives for `timeout`.
    #[must_use]
    pub fn with_idle_timeout(mut self, timeout: Option<Duration>) -> Self {
        self.idle_timeout = timeout;
        self
    }

    /// Give up with [`ReadError::Stopped`] once `stop` is set: checked before each message (so
    /// a sender that never pauses cannot keep the reader going) and on each read timeout.
    #[must_use]
    pub fn with_stop_flag(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = Some(stop);
        self
    }

    /// Bytes read so far.
    #[must_use]
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// The wrapped reader.
    pub fn get_ref(&self) -> &R {
        &self.inner
    }

    /// Fills `dst`; `at_boundary` means a clean EOF before the first byte is `Closed`.
    fn fill(
        inner: &mut R,
        dst: &mut [u8],
        at_boundary: bool,
        ctx: &mut ReadCtx<'_>,
    ) -> Result<(), ReadError> {
        let mut filled = 0;
        let mut last_progress = Instant::now();
        while filled < dst.len() {
            let Some(rest) = dst.get_mut(filled..) else { break };
            match inner.read(rest) {
                Ok(0) => {
                    return Err(if at_boundary && filled == 0 {
                        ReadError::Closed
                    } else {
                        ReadError::Framing(Error::Truncated)
                    });
                }
                Ok(n) => {
                    filled += n;
                    *ctx.bytes_read += n as u64;
                    last_progress = Instant::now();
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if ctx.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                        return Err(ReadError::Stopped);
                    }
                    if ctx.idle_timeout.is_some_and(|t| last_progress.elapsed() >= t) {
                        return Err(ReadError::Idle);
                    }
                }
                Err(e) => return Err(ReadError::Io(e)),
            }
        }
        Ok(())
    }

    /// Reads one message. Returns the decoded frame with its header, or why not.
    ///
    /// # Errors
    /// See [`ReadError`]; `Rejected` leaves the stream at the next message.
    pub fn read_frame(&mut self) -> Result<(Header, Frame), ReadError> {
        let mut ctx = ReadCtx {
            stop: self.stop.as_deref(),
            idle_timeout: self.idle_timeout,
            bytes_read: &mut self.bytes_read,
        };
        if ctx.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(ReadError::Stopped);
        }
        let mut head = [0u8; HEADER_SIZE];
        Self::fill(&mut self.inner, &mut head, true, &mut ctx)?;
        let header = Header::parse(&head, &self.limits).map_err(ReadError::Framing)?;
        // Bounded by limits.max_body in Header::parse, so this allocation is bounded too.
        let len = usize::try_from(header.body_size).map_err(|_| ReadError::Framing(Error::BodyTooLarge))?;
        self.buf.clear();
        self.buf.resize(len, 0);
        Self::fill(&mut self.inner, &mut self.buf, false, &mut ctx)?;
        let frame = decode_frame(&header, &self.buf).map_err(ReadError::Rejected)?;
        Ok((header, frame))
    }
}

struct ReadCtx<'a> {
    stop: Option<&'a AtomicBool>,
    idle_timeout: Option<Duration>,
    bytes_read: &'a mut u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::header::Timestamp;
    use crate::image::{
        CrcMode, Endianness, ImageHeader, ImageMessageSpec, Pixels, ScalarType, encode_image, encode_raw,
    };
    use std::io::Cursor;

    fn frame_bytes(value: u8) -> Vec<u8> {
        let ih = ImageHeader::frame_2d(4, 2, ScalarType::Uint8, Endianness::Little, (1.0, 1.0));
        let spec = ImageMessageSpec {
            header_version: 1,
            device_name: "Probe",
            timestamp: Timestamp::ZERO,
            message_id: 0,
            metadata: &[],
            crc: CrcMode::Compute,
            image: ih,
        };
        encode_image(&spec, &Pixels::U8(vec![value; 8])).unwrap()
    }

    #[test]
    fn rejected_bodies_leave_the_stream_in_sync_and_a_bad_header_loses_framing() {
        let mut stream = frame_bytes(1);
        stream.extend(encode_raw("STATUS", "Probe", Timestamp::ZERO, &[0; 30]).unwrap());
        let mut corrupt = frame_bytes(2);
        let last = corrupt.len() - 1;
        corrupt[last] ^= 0xFF; // pixel byte changed: CRC no longer matches
        stream.extend(corrupt);
        stream.extend(frame_bytes(3));
        stream.extend(b"garbage that is not a header at all, and more than fifty-eight bytes long....");
        let mut r = MessageReader::new(Cursor::new(stream), Limits::default());
        assert_eq!(r.read_frame().unwrap().1.pixels, Pixels::U8(vec![1; 8]));
        assert_eq!(r.read_frame().unwrap_err().reason(), Some(Error::UnknownMessageType));
        let e = r.read_frame().unwrap_err();
        assert!(e.can_continue());
        assert_eq!(e.reason(), Some(Error::BadCrc));
        assert_eq!(r.read_frame().unwrap().1.pixels, Pixels::U8(vec![3; 8]));
        let e = r.read_frame().unwrap_err();
        assert!(matches!(e, ReadError::Framing(Error::UnsupportedHeaderVersion)), "{e:?}");
    }

    #[test]
    fn body_size_beyond_the_limit_is_refused_before_reading_it() {
        let bytes = frame_bytes(1);
        let mut r = MessageReader::new(Cursor::new(bytes), Limits { max_body: 10 });
        assert!(matches!(r.read_frame(), Err(ReadError::Framing(Error::BodyTooLarge))));
        assert_eq!(r.bytes_read(), HEADER_SIZE as u64);
        assert!(r.buf.capacity() < 10);
    }

    #[test]
    fn eof_at_a_boundary_is_closed_and_mid_message_is_truncation() {
        let bytes = frame_bytes(1);
        let mut r = MessageReader::new(Cursor::new(bytes.clone()), Limits::default());
        assert!(r.read_frame().is_ok());
        assert!(matches!(r.read_frame(), Err(ReadError::Closed)));
        for cut in [1, 57, 58, 59, bytes.len() - 1] {
            let mut r = MessageReader::new(Cursor::new(&bytes[..cut]), Limits::default());
            assert!(matches!(r.read_frame(), Err(ReadError::Framing(Error::Truncated))), "cut {cut}");
        }
    }

    /// A reader that returns one byte at a time, with a timeout between bytes.
    struct Trickle {
        data: Vec<u8>,
        at: usize,
        tick: bool,
    }
    impl Read for Trickle {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            self.tick = !self.tick;
            if self.tick {
                return Err(io::Error::new(ErrorKind::WouldBlock, "timeout"));
            }
            match (self.data.get(self.at), buf.first_mut()) {
                (Some(&b), Some(dst)) => {
                    *dst = b;
                    self.at += 1;
                    Ok(1)
                }
                _ => Ok(0),
            }
        }
    }

    #[test]
    fn timeouts_in_the_middle_of_a_message_lose_no_bytes() {
        let trickle = Trickle { data: frame_bytes(9), at: 0, tick: false };
        let mut r =
            MessageReader::new(trickle, Limits::default()).with_idle_timeout(Some(Duration::from_secs(5)));
        assert_eq!(r.read_frame().unwrap().1.pixels, Pixels::U8(vec![9; 8]));
        let stop = Arc::new(AtomicBool::new(true));
        let trickle = Trickle { data: frame_bytes(9), at: 0, tick: false };
        let mut r = MessageReader::new(trickle, Limits::default()).with_stop_flag(stop);
        assert!(matches!(r.read_frame(), Err(ReadError::Stopped)));
    }

    #[test]
    fn a_raised_stop_flag_ends_reading_before_the_next_message_of_a_stream_that_never_pauses() {
        // No read ever times out here: every call returns bytes.
        let endless: Vec<u8> = (0..50).flat_map(|_| frame_bytes(3)).collect();
        let stop = Arc::new(AtomicBool::new(false));
        let mut r =
            MessageReader::new(Cursor::new(endless), Limits::default()).with_stop_flag(Arc::clone(&stop));
        assert!(r.read_frame().is_ok());
        stop.store(true, Ordering::Relaxed);
        assert!(matches!(r.read_frame(), Err(ReadError::Stopped)));
    }
}
