//! A msgpack-RPC connection over a blocking TCP stream.

use super::{Decoder, Limits, Message, RpcError};
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// One TCP connection: writes messages, reads them with a deadline.
pub struct Connection {
    stream: TcpStream,
    decoder: Decoder,
    read_buf: Vec<u8>,
    peer: String,
}

impl Connection {
    /// Wraps a connected stream (Nagle off: requests go out at once); `limits`
    /// bound what the peer may send.
    pub fn new(stream: TcpStream, limits: Limits) -> Self {
        let peer = stream
            .peer_addr()
            .map(|a| a.to_string())
            .unwrap_or_else(|_| "?".into());
        // Requests are small and answered one by one: send them at once.
        let _ = stream.set_nodelay(true);
        Self {
            stream,
            decoder: Decoder::new(limits),
            read_buf: vec![0; 64 << 10],
            peer,
        }
    }

    /// The peer's address, for messages.
    pub fn peer(&self) -> &str {
        &self.peer
    }

    /// Whether the incoming stream is broken beyond repair.
    pub fn stream_failed(&self) -> bool {
        self.decoder.is_failed()
    }

    /// Sends already-encoded bytes.
    pub fn send_bytes(&mut self, bytes: &[u8]) -> Result<(), RpcError> {
        self.stream.write_all(bytes).map_err(|source| RpcError::Io {
            context: format!("sending to {}", self.peer),
            cause: source,
        })
    }

    /// Sends one message.
    pub fn send(&mut self, message: &Message) -> Result<(), RpcError> {
        let mut out = Vec::new();
        message.encode(&mut out);
        self.send_bytes(&out)
    }

    /// The next message, waiting at most `timeout` (`None`: forever).
    /// `Ok(None)` means the time ran out with no complete message.
    pub fn recv(&mut self, timeout: Option<Duration>) -> Result<Option<Message>, RpcError> {
        let deadline = timeout.map(|t| Instant::now() + t);
        loop {
            if let Some(m) = self.decoder.next_message()? {
                return Ok(Some(m));
            }
            let wait = match deadline {
                None => None,
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(left) if !left.is_zero() => Some(left),
                    _ => return Ok(None),
                },
            };
            self.stream
                .set_read_timeout(wait)
                .map_err(|source| RpcError::Io {
                    context: "setting a read timeout".into(),
                    cause: source,
                })?;
            match self.stream.read(&mut self.read_buf) {
                Ok(0) => {
                    let partial = self.decoder.buffered();
                    let detail = if partial > 0 {
                        format!(" in the middle of a message ({partial} bytes pending)")
                    } else {
                        String::new()
                    };
                    return Err(RpcError::Closed(detail));
                }
                Ok(n) => self.decoder.feed(&self.read_buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) => {}
                Err(source) => {
                    return Err(RpcError::Io {
                        context: format!("reading from {}", self.peer),
                        cause: source,
                    })
                }
            }
        }
    }

    /// Closes both directions (the peer sees end of stream).
    pub fn shutdown(&self) {
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
    }
}
