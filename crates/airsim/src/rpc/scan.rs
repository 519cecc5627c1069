//! Finds where the next msgpack value in a byte stream ends, without
//! allocating, and enforces the size and depth limits before anything is
//! decoded.
//!
//! msgpack-RPC has no length prefix: a frame is one msgpack array. The
//! streaming decoder calls [`scan`] on its buffer to learn whether a whole
//! value has arrived (and how long it is); only then is it decoded with
//! `rmpv`. Scanning skips string and binary payloads in O(1), so a large image
//! arriving in many reads costs little to re-scan.

use super::{Limits, RpcError};

/// The outcome of scanning a buffer.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Scan {
    /// A whole value of this many bytes starts the buffer.
    Complete(usize),
    /// More bytes are needed; at least this many in total.
    Incomplete(usize),
}

/// How a marker is followed.
enum Item {
    /// `n` more bytes of fixed-size payload.
    Fixed(usize),
    /// A length field of `n` bytes, then that many payload bytes (`extra` more
    /// for ext types' type byte).
    Sized { len_bytes: usize, extra: usize },
    /// An array or map header with a count field of `n` bytes (0: the count
    /// is in the marker), holding `per` values per counted entry.
    Container {
        len_bytes: usize,
        count: usize,
        per: usize,
    },
}

fn classify(marker: u8) -> Result<Item, RpcError> {
    Ok(match marker {
        0x00..=0x7f | 0xe0..=0xff | 0xc0 | 0xc2 | 0xc3 => Item::Fixed(0),
        0x80..=0x8f => Item::Container {
            len_bytes: 0,
            count: (marker & 0x0f) as usize,
            per: 2,
        },
        0x90..=0x9f => Item::Container {
            len_bytes: 0,
            count: (marker & 0x0f) as usize,
            per: 1,
        },
        0xa0..=0xbf => Item::Fixed((marker & 0x1f) as usize),
        0xc1 => {
            return Err(RpcError::Malformed(
                "byte 0xc1 is never used in msgpack".into(),
            ))
        }
        0xc4 | 0xd9 => Item::Sized {
            len_bytes: 1,
            extra: 0,
        },
        0xc5 | 0xda => Item::Sized {
            len_bytes: 2,
            extra: 0,
        },
        0xc6 | 0xdb => Item::Sized {
            len_bytes: 4,
            extra: 0,
        },
        // ext 8/16/32: a 1, 2 or 4-byte length, the type byte, the payload.
        0xc7..=0xc9 => Item::Sized {
            len_bytes: 1 << (marker - 0xc7),
            extra: 1,
        },
        0xca => Item::Fixed(4),
        0xcb => Item::Fixed(8),
        0xcc | 0xd0 => Item::Fixed(1),
        0xcd | 0xd1 => Item::Fixed(2),
        0xce | 0xd2 => Item::Fixed(4),
        0xcf | 0xd3 => Item::Fixed(8),
        0xd4 => Item::Fixed(2),
        0xd5 => Item::Fixed(3),
        0xd6 => Item::Fixed(5),
        0xd7 => Item::Fixed(9),
        0xd8 => Item::Fixed(17),
        // array 16/32, map 16/32: a big-endian count of items (a map's
        // are key-value pairs) after the tag.
        0xdc..=0xdf => Item::Container {
            len_bytes: if marker & 1 == 0 { 2 } else { 4 },
            count: 0,
            per: if marker < 0xde { 1 } else { 2 },
        },
    })
}

fn read_len(buf: &[u8], at: usize, n: usize) -> usize {
    buf[at..at + n]
        .iter()
        .fold(0usize, |acc, b| (acc << 8) | *b as usize)
}

/// Scans the value at the start of `buf`.
pub(crate) fn scan(buf: &[u8], limits: &Limits) -> Result<Scan, RpcError> {
    let max = limits.max_message_bytes;
    // Values still expected in each open container, innermost last.
    let mut open: Vec<usize> = Vec::new();
    let mut pos = 0usize;
    // Values announced by the containers so far.
    let mut values_seen = 0usize;
    loop {
        if pos >= buf.len() {
            return Ok(Scan::Incomplete(pos + 1));
        }
        let marker = buf[pos];
        let mut finished = true;
        match classify(marker)? {
            Item::Fixed(n) => pos += 1 + n,
            Item::Sized { len_bytes, extra } => {
                if pos + 1 + len_bytes > buf.len() {
                    return Ok(Scan::Incomplete(pos + 1 + len_bytes));
                }
                let len = read_len(buf, pos + 1, len_bytes);
                if len > max {
                    return Err(RpcError::TooLarge {
                        size: len,
                        limit: max,
                    });
                }
                pos += 1 + len_bytes + extra + len;
            }
            Item::Container {
                len_bytes,
                count,
                per,
            } => {
                if pos + 1 + len_bytes > buf.len() {
                    return Ok(Scan::Incomplete(pos + 1 + len_bytes));
                }
                let count = if len_bytes == 0 {
                    count
                } else {
                    read_len(buf, pos + 1, len_bytes)
                };
                // Every value takes at least one byte: a count past the size
                // limit can never arrive within it.
                let values = count.saturating_mul(per);
                if values > max {
                    return Err(RpcError::TooLarge {
                        size: values,
                        limit: max,
                    });
                }
                values_seen = values_seen.saturating_add(values);
                if values_seen > limits.max_values {
                    return Err(RpcError::TooLarge {
                        size: values_seen,
                        limit: limits.max_values,
                    });
                }
                pos += 1 + len_bytes;
                if values > 0 {
                    if open.len() >= limits.max_depth {
                        return Err(RpcError::TooDeep {
                            limit: limits.max_depth,
                        });
                    }
                    open.push(values);
                    finished = false;
                }
            }
        }
        if pos > max {
            return Err(RpcError::TooLarge {
                size: pos,
                limit: max,
            });
        }
        if !finished {
            continue;
        }
        loop {
            match open.last_mut() {
                None => {
                    return Ok(if pos <= buf.len() {
                        Scan::Complete(pos)
                    } else {
                        Scan::Incomplete(pos)
                    });
                }
                Some(left) => {
                    *left -= 1;
                    if *left == 0 {
                        open.pop();
                    } else {
                        break;
                    }
                }
            }
        }
    }
}
