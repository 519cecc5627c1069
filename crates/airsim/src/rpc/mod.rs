//! msgpack-RPC as AirSim speaks it (rpclib on the C++ side,
//! msgpack-rpc-python on the Python side): a TCP stream of msgpack arrays with
//! no length prefix.
//!
//! - request `[0, msgid, method, params]`
//! - response `[1, msgid, error, result]` (nil error = success)
//! - notify `[2, method, params]`
//!
//! [`Decoder`] turns a byte stream into [`Message`]s (partial reads, several
//! messages per read, size and depth limits); [`Connection`] adds a socket and
//! timeouts. Client and server share both.

mod conn;
mod decoder;
mod scan;

pub use conn::Connection;
pub use decoder::Decoder;

use rmpv::Value;
use serde::{de::DeserializeOwned, Serialize};
use std::time::Duration;

/// Bounds on what a peer may send, so that a broken or hostile peer gets an
/// error instead of exhausting memory or the stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest message accepted, bytes. Default 256 MiB: a 1920x1080
    /// DepthPerspective image as floats is about 10 MB, a Scene image 6 MB,
    /// and one `simGetImages` call may ask for several.
    pub max_message_bytes: usize,
    /// Deepest nesting of arrays and maps accepted. Default 32; AirSim's
    /// deepest message (a `MultirotorState` response) nests 5 deep.
    pub max_depth: usize,
    /// Most values (array items, map keys and values) in one message.
    /// Default 2^24: each decodes to a 32-byte `rmpv::Value`, so a message of
    /// one-byte nils within `max_message_bytes` would otherwise take 32
    /// times its size (8 GiB for 256 MiB); 2^24 is 512 MiB. A 1920x1080
    /// depth image as a list of floats is 2 million.
    pub max_values: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_message_bytes: 256 << 20,
            max_depth: 32,
            max_values: 1 << 24,
        }
    }
}

/// Everything that can go wrong on the wire.
#[derive(Debug, thiserror::Error)]
pub enum RpcError {
    /// The message includes the I/O error (not chained as a source, so
    /// that `{:#}` does not repeat it).
    #[error("{context}: {cause}")]
    Io {
        /// What was being done, e.g. `no AirSim server at 127.0.0.1:41451`.
        context: String,
        /// The underlying I/O error.
        cause: std::io::Error,
    },
    /// The byte stream is broken (not msgpack): the connection is lost.
    #[error("malformed msgpack-RPC frame: {0}")]
    Malformed(String),
    /// A well-formed msgpack value that is not a valid RPC message; the
    /// stream goes on. `id` is the request's msgid when it could be read.
    #[error("invalid msgpack-RPC message: {detail}")]
    InvalidMessage {
        /// The request's msgid, when it could be read.
        id: Option<u32>,
        /// What is wrong with it.
        detail: String,
    },
    /// A message over [`Limits::max_message_bytes`], or announcing more
    /// entries than that many bytes could hold.
    #[error("message too large: {size} bytes (or entries) exceeds the limit of {limit}")]
    TooLarge {
        /// Bytes (or entries) the message announced.
        size: usize,
        /// The limit it exceeds.
        limit: usize,
    },
    /// A message nested deeper than [`Limits::max_depth`].
    #[error("message nested deeper than the limit of {limit} arrays/maps")]
    TooDeep {
        /// The depth limit.
        limit: usize,
    },
    /// No answer within the call timeout; the client drops the connection
    /// and reconnects on the next call.
    #[error("`{method}` got no answer within {after:?}")]
    Timeout {
        /// The call that went unanswered.
        method: String,
        /// How long it waited.
        after: Duration,
    },
    /// The peer closed the stream; the text says when (e.g. before which
    /// call was answered).
    #[error("the peer closed the connection{0}")]
    Closed(String),
    /// The server answered with an error value (an unknown method, bad
    /// arguments); the connection stays usable.
    #[error("the server answered `{method}` with an error: {message}")]
    Remote {
        /// The call that failed.
        method: String,
        /// The server's error text.
        message: String,
    },
    /// The answer did not have the expected shape or value.
    #[error("unexpected answer to `{method}`: {detail}")]
    BadResult {
        /// The call answered.
        method: String,
        /// What was expected and what came.
        detail: String,
    },
}

impl RpcError {
    /// Whether the connection is unusable after this error (as opposed to one
    /// call failing on a healthy connection).
    pub fn is_fatal(&self) -> bool {
        !matches!(
            self,
            RpcError::Remote { .. } | RpcError::BadResult { .. } | RpcError::InvalidMessage { .. }
        )
    }
}

/// Message type codes of msgpack-RPC.
const REQUEST: u64 = 0;
const RESPONSE: u64 = 1;
const NOTIFY: u64 = 2;

/// One msgpack-RPC message.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// `[0, msgid, method, params]`: a call that expects a response.
    Request {
        /// Matches the call to its response.
        id: u32,
        /// The method's wire name (`simGetImages`).
        method: String,
        /// Positional arguments.
        params: Vec<Value>,
    },
    /// `[1, msgid, error, result]`: the answer to a request.
    /// `id` is `None` only in the error a server sends for a frame it could
    /// not parse at all (it has no id to answer).
    Response {
        /// The request's msgid.
        id: Option<u32>,
        /// Nil on success, else the error (AirSim sends a string).
        error: Value,
        /// The return value (nil on error).
        result: Value,
    },
    /// `[2, method, params]`: a call that expects no response.
    Notify {
        /// The method's wire name.
        method: String,
        /// Positional arguments.
        params: Vec<Value>,
    },
}

impl Message {
    /// The message as the msgpack array that goes on the wire.
    pub fn to_value(&self) -> Value {
        let id = |id: u32| Value::from(id);
        match self {
            Message::Request {
                id: i,
                method,
                params,
            } => Value::Array(vec![
                Value::from(REQUEST),
                id(*i),
                Value::from(method.as_str()),
                Value::Array(params.clone()),
            ]),
            Message::Response {
                id: i,
                error,
                result,
            } => Value::Array(vec![
                Value::from(RESPONSE),
                i.map_or(Value::Nil, id),
                error.clone(),
                result.clone(),
            ]),
            Message::Notify { method, params } => Value::Array(vec![
                Value::from(NOTIFY),
                Value::from(method.as_str()),
                Value::Array(params.clone()),
            ]),
        }
    }

    /// Appends the wire encoding to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        rmpv::encode::write_value(out, &self.to_value()).expect("writing to a Vec cannot fail");
    }

    /// Parses a decoded msgpack value as a message.
    pub fn from_value(value: Value) -> Result<Message, RpcError> {
        let id = match &value {
            Value::Array(a) => a
                .get(1)
                .and_then(Value::as_u64)
                .and_then(|n| u32::try_from(n).ok()),
            _ => None,
        };
        Self::parse(value).map_err(|e| match e {
            RpcError::Malformed(detail) => RpcError::InvalidMessage { id, detail },
            e => e,
        })
    }

    fn parse(value: Value) -> Result<Message, RpcError> {
        let bad = |what: &str| RpcError::Malformed(what.to_string());
        let Value::Array(items) = value else {
            return Err(bad(&format!("expected an array, got {}", kind(&value))));
        };
        let code = items.first().and_then(Value::as_u64);
        let mut it = items.into_iter().skip(1);
        let mut next = || it.next().unwrap_or(Value::Nil);
        match code {
            Some(REQUEST) => {
                let id = msgid(&next())?.ok_or_else(|| bad("request without a msgid"))?;
                let method = method_name(next())?;
                let params = params(next())?;
                Ok(Message::Request { id, method, params })
            }
            Some(RESPONSE) => {
                let id = msgid(&next())?;
                Ok(Message::Response {
                    id,
                    error: next(),
                    result: next(),
                })
            }
            Some(NOTIFY) => {
                let method = method_name(next())?;
                Ok(Message::Notify {
                    method,
                    params: params(next())?,
                })
            }
            _ => Err(bad(
                "the first element must be 0 (request), 1 (response) or 2 (notify)",
            )),
        }
    }
}

fn msgid(v: &Value) -> Result<Option<u32>, RpcError> {
    match v {
        Value::Nil => Ok(None),
        v => match v.as_u64().and_then(|n| u32::try_from(n).ok()) {
            Some(n) => Ok(Some(n)),
            None => Err(RpcError::Malformed(format!(
                "msgid must be an unsigned 32-bit integer, got {v}"
            ))),
        },
    }
}

fn method_name(v: Value) -> Result<String, RpcError> {
    match v {
        Value::String(s) if s.is_str() => Ok(s.into_str().unwrap_or_default()),
        Value::Binary(b) => {
            String::from_utf8(b).map_err(|_| RpcError::Malformed("method name is not UTF-8".into()))
        }
        other => Err(RpcError::Malformed(format!(
            "method name must be a string, got {}",
            kind(&other)
        ))),
    }
}

fn params(v: Value) -> Result<Vec<Value>, RpcError> {
    match v {
        Value::Array(a) => Ok(a),
        other => Err(RpcError::Malformed(format!(
            "params must be an array, got {}",
            kind(&other)
        ))),
    }
}

/// A short name of a value's msgpack type, for error messages.
pub fn kind(v: &Value) -> &'static str {
    match v {
        Value::Nil => "nil",
        Value::Boolean(_) => "a bool",
        Value::Integer(_) => "an integer",
        Value::F32(_) | Value::F64(_) => "a float",
        Value::String(_) => "a string",
        Value::Binary(_) => "binary",
        Value::Array(_) => "an array",
        Value::Map(_) => "a map",
        Value::Ext(..) => "an ext value",
    }
}

/// Converts a serialisable value (an AirSim struct, a number, a list) to a
/// msgpack value, structs as maps of field names as AirSim sends them.
pub fn to_value<T: Serialize + ?Sized>(value: &T) -> Value {
    let bytes = rmp_serde::to_vec_named(value).expect("AirSim types always serialise");
    rmpv::decode::read_value(&mut bytes.as_slice()).expect("rmp-serde output is valid msgpack")
}

/// Converts a msgpack value to a typed one; the error says what was expected.
pub fn from_value<T: DeserializeOwned>(value: Value) -> Result<T, String> {
    let shown = if matches!(value, Value::Map(_) | Value::Array(_)) {
        kind(&value).to_string()
    } else {
        value.to_string()
    };
    rmpv::ext::from_value(value).map_err(|e| {
        // `alloc::vec::Vec<skyfollow_airsim::types::ImageResponse>` as
        // `Vec<ImageResponse>`: every module path dropped (modules are
        // lower case, types are not).
        let modules = regex::Regex::new(r"\b[a-z_][a-z0-9_]*::").expect("a valid regex");
        let name = modules.replace_all(std::any::type_name::<T>(), "");
        format!("expected {name}, got {shown} ({e})")
    })
}

/// Encodes a successful response whose result is serialised straight into
/// the output (no intermediate value tree: image responses are large).
pub fn encode_result<T: Serialize + ?Sized>(id: u32, result: &T, out: &mut Vec<u8>) {
    write_result_header(id, out);
    rmp_serde::encode::write_named(out, result).expect("AirSim types always serialise");
}

/// Encodes a successful response around an already-encoded result.
pub fn encode_result_raw(id: u32, result: &[u8], out: &mut Vec<u8>) {
    write_result_header(id, out);
    out.extend_from_slice(result);
}

fn write_result_header(id: u32, out: &mut Vec<u8>) {
    rmp::encode::write_array_len(out, 4).expect("Vec write");
    rmp::encode::write_uint(out, RESPONSE).expect("Vec write");
    rmp::encode::write_uint(out, id as u64).expect("Vec write");
    rmp::encode::write_nil(out).expect("Vec write");
}

#[cfg(test)]
mod tests;
