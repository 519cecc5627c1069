//! The streaming decoder: bytes in, messages out.

use super::scan::{scan, Scan};
use super::{Limits, Message, RpcError};

/// Accumulates bytes from a stream and yields each complete message.
///
/// Copes with a message split over many reads and with many messages in one
/// read. After an error the stream cannot be resynchronised (msgpack has no
/// frame markers): the decoder stays failed and the connection should close.
#[derive(Debug)]
pub struct Decoder {
    buf: Vec<u8>,
    /// Start of the unconsumed bytes in `buf`.
    start: usize,
    /// Bytes needed (from `start`) before scanning again is worth it.
    need: usize,
    limits: Limits,
    failed: Option<String>,
}

impl Decoder {
    /// An empty decoder that rejects messages beyond `limits`.
    pub fn new(limits: Limits) -> Self {
        Self {
            buf: Vec::new(),
            start: 0,
            need: 1,
            limits,
            failed: None,
        }
    }

    /// Adds bytes read from the stream.
    pub fn feed(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 >= self.buf.len() {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Whether the stream is broken (no further message can be read).
    pub fn is_failed(&self) -> bool {
        self.failed.is_some()
    }

    /// Bytes received but not yet returned as messages.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// The next complete message, `Ok(None)` if more bytes are needed.
    ///
    /// An error in the msgpack encoding or the limits fails the stream; a
    /// message that is valid msgpack but not a valid RPC message is returned
    /// as `Err(InvalidMessage)` and the stream goes on (its bytes are consumed).
    pub fn next_message(&mut self) -> Result<Option<Message>, RpcError> {
        if let Some(why) = &self.failed {
            return Err(RpcError::Malformed(format!("stream already failed: {why}")));
        }
        let pending = &self.buf[self.start..];
        if pending.len() < self.need {
            return Ok(None);
        }
        let len = match scan(pending, &self.limits) {
            Ok(Scan::Complete(len)) => len,
            Ok(Scan::Incomplete(need)) => {
                self.need = need;
                return Ok(None);
            }
            Err(e) => {
                self.failed = Some(e.to_string());
                return Err(e);
            }
        };
        let mut frame = &pending[..len];
        // The scan has checked the depth; rmpv counts string payloads as a
        // level too, hence the margin.
        let decoded =
            rmpv::decode::read_value_with_max_depth(&mut frame, 2 * self.limits.max_depth + 2);
        self.start += len;
        self.need = 1;
        match decoded {
            Ok(value) => Message::from_value(value).map(Some),
            Err(e) => {
                let e = RpcError::Malformed(format!("undecodable msgpack: {e}"));
                self.failed = Some(e.to_string());
                Err(e)
            }
        }
    }
}
