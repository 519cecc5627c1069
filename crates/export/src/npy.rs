//! `.npy` arrays (NumPy's format, version 1.0 written, 1.0 to 3.0 read) of
//! u8 and f32, C order: how `skyfollow export q-values` and `export
//! observations` hand observations and Q-values to and from another
//! runtime's check (`tests/onnx/`), with nothing but `numpy.load` needed on
//! the other side.
//!
//! The format: the magic `\x93NUMPY`, two version bytes, the header's
//! length (u16 little-endian in 1.0, u32 from 2.0), then the header, a
//! Python dict literal such as `{'descr': '|u1', 'fortran_order': False,
//! 'shape': (3, 4), }` padded with spaces and a newline so that the data
//! starts on a multiple of 64 bytes, then the values.

use std::path::Path;

const MAGIC: &[u8] = b"\x93NUMPY";

/// Element types read and written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    U8,
    F32,
}

impl Dtype {
    /// NumPy's `descr` (little-endian f32; u8 has no byte order).
    fn descr(self) -> &'static str {
        match self {
            Dtype::U8 => "|u1",
            Dtype::F32 => "<f4",
        }
    }
    fn size(self) -> usize {
        match self {
            Dtype::U8 => 1,
            Dtype::F32 => 4,
        }
    }
}

/// An array read from a `.npy` file: its shape and its values' bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    /// The values, C order, little-endian.
    pub data: Vec<u8>,
}

impl Array {
    /// The values as f32 (`None` unless the dtype is [`Dtype::F32`]).
    pub fn f32_values(&self) -> Option<Vec<f32>> {
        (self.dtype == Dtype::F32).then(|| {
            self.data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        })
    }
}

/// Errors name the file (`origin`) and what was expected.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NpyError(String);

/// The bytes of a `.npy` file holding `data` (`shape.product()` values).
pub fn encode_u8(shape: &[usize], data: &[u8]) -> Vec<u8> {
    encode(Dtype::U8, shape, data)
}

/// The bytes of a `.npy` file holding the f32 `data`.
pub fn encode_f32(shape: &[usize], data: &[f32]) -> Vec<u8> {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    encode(Dtype::F32, shape, &bytes)
}

fn encode(dtype: Dtype, shape: &[usize], data: &[u8]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>() * dtype.size(), data.len());
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    // A 1-tuple needs its comma: `(5,)`.
    let tuple = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {tuple}, }}",
        dtype.descr()
    );
    // Magic (6) + version (2) + length (2) + header + '\n', to a multiple of 64.
    let unpadded = MAGIC.len() + 4 + header.len() + 1;
    header.extend(std::iter::repeat_n(
        ' ',
        unpadded.next_multiple_of(64) - unpadded,
    ));
    header.push('\n');
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + header.len() + data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// Writes `bytes` (from [`encode_u8`] or [`encode_f32`]) to `path` atomically.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), skyfollow_agent::AgentError> {
    skyfollow_agent::io::write_atomic(path, |w| Ok(std::io::Write::write_all(w, bytes)?))
}

/// Reads a `.npy` file of u8 or little-endian f32 values in C order;
/// `origin` names it in errors.
pub fn decode(bytes: &[u8], origin: &str) -> Result<Array, NpyError> {
    let bad = |m: String| NpyError(format!("{origin}: {m}"));
    if bytes.get(..MAGIC.len()) != Some(MAGIC) {
        return Err(bad("not a .npy file (no \\x93NUMPY magic)".into()));
    }
    let (header_len, start): (Option<usize>, usize) = match bytes.get(6) {
        Some(1) => (
            bytes
                .get(8..10)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize),
            10,
        ),
        Some(2 | 3) => (
            bytes
                .get(8..12)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
            12,
        ),
        v => {
            let v = v.map_or("missing".to_string(), |v| v.to_string());
            return Err(bad(format!(".npy version {v}: expected 1, 2 or 3")));
        }
    };
    let header = header_len
        .and_then(|n| bytes.get(start..start.checked_add(n)?))
        .ok_or_else(|| bad("the header is cut short".into()))?;
    let header = std::str::from_utf8(header).map_err(|_| bad("the header is not text".into()))?;
    let descr = field(header, "descr").ok_or_else(|| bad(format!("no 'descr' in {header:?}")))?;
    let dtype = match descr.trim_matches('\'') {
        "|u1" | "u1" | "<u1" => Dtype::U8,
        "<f4" => Dtype::F32,
        other => {
            return Err(bad(format!(
                "dtype {other:?}: expected uint8 ('|u1') or little-endian float32 ('<f4')"
            )))
        }
    };
    match field(header, "fortran_order") {
        Some("False") => {}
        other => {
            return Err(bad(format!(
                "fortran_order {}: expected False (a C-order array)",
                other.unwrap_or("missing")
            )))
        }
    }
    let shape = field(header, "shape")
        .and_then(parse_shape)
        .ok_or_else(|| bad(format!("no readable 'shape' in {header:?}")))?;
    let data = &bytes[start + header.len()..];
    let want = shape
        .iter()
        .try_fold(dtype.size(), |n, &d| n.checked_mul(d))
        .ok_or_else(|| bad(format!("shape {shape:?} is too large")))?;
    if data.len() != want {
        return Err(bad(format!(
            "shape {shape:?} of {descr} needs {want} bytes of data, the file has {}",
            data.len()
        )));
    }
    Ok(Array {
        dtype,
        shape,
        data: data.to_vec(),
    })
}

/// The raw value of `'key': value` in a header dict (a quoted string, a
/// word or a parenthesised tuple).
fn field<'h>(header: &'h str, key: &str) -> Option<&'h str> {
    let rest = header[header.find(&format!("'{key}'"))? + key.len() + 2..].trim_start();
    let rest = rest.strip_prefix(':')?.trim_start();
    let end = match rest.chars().next()? {
        '(' => rest.find(')')? + 1,
        '\'' => rest[1..].find('\'')? + 2,
        _ => rest.find([',', '}'])?,
    };
    Some(rest[..end].trim())
}

/// `(3, 4)`, `(5,)` or `()` as sizes.
fn parse_shape(s: &str) -> Option<Vec<usize>> {
    s.strip_prefix('(')?
        .strip_suffix(')')?
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| d.parse().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_read_back_as_written_with_the_data_on_64_bytes() {
        for shape in [vec![2, 3, 4], vec![5], vec![]] {
            let n: usize = shape.iter().product();
            let data: Vec<u8> = (0..n).map(|i| (i * 7) as u8).collect();
            let bytes = encode_u8(&shape, &data);
            assert_eq!((bytes.len() - n) % 64, 0);
            let a = decode(&bytes, "a.npy").unwrap();
            assert_eq!((a.dtype, &a.shape, &a.data), (Dtype::U8, &shape, &data));
        }
        let v = [1.5f32, -0.25, f32::MAX];
        let a = decode(&encode_f32(&[1, 3], &v), "q.npy").unwrap();
        assert_eq!((a.f32_values().unwrap(), a.shape), (v.to_vec(), vec![1, 3]));
    }

    #[test]
    fn numpy_headers_are_read() {
        // As numpy 1.26 writes np.zeros((2, 3), np.uint8), and a version 2.0 header.
        let h = "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3), }";
        for (version, len) in [(1u8, vec![0u8, 0]), (2, vec![0, 0, 0, 0])] {
            let mut b = MAGIC.to_vec();
            b.extend([version, 0]);
            let mut len = len;
            len[0] = h.len() as u8;
            b.extend(len);
            b.extend(h.bytes());
            b.extend([9u8; 6]);
            let a = decode(&b, "n.npy").unwrap();
            assert_eq!((a.shape, a.data), (vec![2, 3], vec![9; 6]));
        }
    }

    #[test]
    fn bad_files_are_refused_naming_the_file_and_the_problem() {
        // The header with `from` replaced by `to` (spaces keep its length).
        let edit = |bytes: &[u8], from: &str, to: &str| {
            let at = bytes
                .windows(from.len())
                .position(|w| w == from.as_bytes())
                .unwrap();
            let mut b = bytes.to_vec();
            b.splice(
                at..at + from.len(),
                format!("{to:<width$}", width = from.len()).bytes(),
            );
            b
        };
        let good = encode_u8(&[2, 2], &[1, 2, 3, 4]);
        let f64s = edit(&encode_f32(&[1], &[0.0]), "<f4", "<f8");
        let fortran = edit(&good, "False", "True");
        for (bytes, want) in [
            (b"PK\x03\x04".to_vec(), "no \\x93NUMPY magic"),
            (
                good[..good.len() - 1].to_vec(),
                "needs 4 bytes of data, the file has 3",
            ),
            (good[..20].to_vec(), "cut short"),
            (f64s, "dtype \"<f8\": expected uint8"),
            (fortran, "fortran_order True: expected False"),
        ] {
            let e = decode(&bytes, "x.npy").unwrap_err().to_string();
            assert!(e.starts_with("x.npy: ") && e.contains(want), "{e}");
        }
    }
}
