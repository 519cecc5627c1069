//! TensorBoard scalars: an `events.out.tfevents.*` file TensorBoard reads.
//!
//! The format is a TFRecord stream (`u64` length, masked CRC-32C of the
//! length, the bytes, masked CRC-32C of the bytes) of `tensorflow.Event`
//! protobufs. We only ever write two shapes (a `file_version` event and
//! scalar summaries), so the protobuf encoding is written out here rather
//! than pulling in a protobuf toolchain.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// Appends scalar events to one event file.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl EventWriter {
    /// Creates `dir/events.out.tfevents.<stamp>.skyfollow` with its header event.
    pub fn create(dir: &Path, stamp: u64) -> io::Result<Self> {
        let path = dir.join(format!("events.out.tfevents.{stamp:010}.skyfollow"));
        let file = File::create(&path)?;
        let mut w = Self {
            path,
            out: BufWriter::new(file),
        };
        let mut ev = Vec::new();
        field_double(&mut ev, 1, 0.0);
        field_bytes(&mut ev, 3, b"brain.Event:2");
        w.record(&ev)?;
        Ok(w)
    }

    /// Reopens an existing file for appending, cut to `len` bytes (resume:
    /// drop what was written after the checkpoint).
    pub fn reopen(path: &Path, len: u64) -> io::Result<Self> {
        let file = OpenOptions::new().write(true).open(path)?;
        file.set_len(len)?;
        let mut file = file;
        file.seek(io::SeekFrom::End(0))?;
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// One scalar `tag` at `step`. `wall_time` in seconds since the epoch.
    pub fn scalar(&mut self, tag: &str, value: f32, step: u64, wall_time: f64) -> io::Result<()> {
        let mut val = Vec::new();
        field_bytes(&mut val, 1, tag.as_bytes());
        key(&mut val, 2, 5);
        val.extend_from_slice(&value.to_le_bytes());
        let mut summary = Vec::new();
        field_bytes(&mut summary, 1, &val);
        let mut ev = Vec::new();
        field_double(&mut ev, 1, wall_time);
        key(&mut ev, 2, 0);
        varint(&mut ev, step);
        field_bytes(&mut ev, 5, &summary);
        self.record(&ev)
    }

    /// Flushes and returns the file length (what a checkpoint records).
    pub fn flush(&mut self) -> io::Result<u64> {
        self.out.flush()?;
        self.out.get_ref().sync_data()?;
        Ok(self.out.get_ref().metadata()?.len())
    }

    fn record(&mut self, data: &[u8]) -> io::Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        self.out.write_all(&len)?;
        self.out.write_all(&masked_crc(&len).to_le_bytes())?;
        self.out.write_all(data)?;
        self.out.write_all(&masked_crc(data).to_le_bytes())
    }
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c::crc32c(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, ((field as u64) << 3) | wire as u64);
}

fn field_double(out: &mut Vec<u8>, field: u32, v: f64) {
    key(out, field, 1);
    out.extend_from_slice(&v.to_le_bytes());
}

fn field_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    key(out, field, 2);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// Reads back the scalars of an event file (tests, `skyfollow plot`).
pub fn read_scalars(path: &Path) -> io::Result<Vec<(String, u64, f32)>> {
    let bytes = std::fs::read(path)?;
    let mut out = Vec::new();
    let mut i = 0;
    let bad = |m: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {m}", path.display()),
        )
    };
    while i + 12 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()) as usize;
        if masked_crc(&bytes[i..i + 8])
            != u32::from_le_bytes(bytes[i + 8..i + 12].try_into().unwrap())
        {
            return Err(bad("bad length checksum"));
        }
        let start = i + 12;
        let end = start + len;
        if end + 4 > bytes.len() {
            return Err(bad("truncated record"));
        }
        let data = &bytes[start..end];
        if masked_crc(data) != u32::from_le_bytes(bytes[end..end + 4].try_into().unwrap()) {
            return Err(bad("bad data checksum"));
        }
        if let Some(s) = parse_scalar(data) {
            out.push(s);
        }
        i = end + 4;
    }
    Ok(out)
}

/// The (tag, step, value) of a scalar event, decoded from our own encoding.
fn parse_scalar(ev: &[u8]) -> Option<(String, u64, f32)> {
    let mut step = 0u64;
    let mut summary: Option<&[u8]> = None;
    let mut r = Reader(ev);
    while let Some((field, wire)) = r.key() {
        match (field, wire) {
            (2, 0) => step = r.varint()?,
            (5, 2) => summary = Some(r.bytes()?),
            _ => r.skip(wire)?,
        }
    }
    let mut s = Reader(summary?);
    let (1, 2) = s.key()? else { return None };
    let mut v = Reader(s.bytes()?);
    let (mut tag, mut value) = (String::new(), f32::NAN);
    while let Some((field, wire)) = v.key() {
        match (field, wire) {
            (1, 2) => tag = String::from_utf8_lossy(v.bytes()?).into_owned(),
            (2, 5) => value = f32::from_le_bytes(v.take(4)?.try_into().ok()?),
            _ => v.skip(wire)?,
        }
    }
    Some((tag, step, value))
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.0.len() < n {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.take(1)?.first()?;
            v |= ((b & 0x7f) as u64) << shift;
            if b < 0x80 {
                return Some(v);
            }
        }
        None
    }
    fn key(&mut self) -> Option<(u32, u8)> {
        if self.0.is_empty() {
            return None;
        }
        let k = self.varint()?;
        Some(((k >> 3) as u32, (k & 7) as u8))
    }
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = self.varint()? as usize;
        self.take(n)
    }
    fn skip(&mut self, wire: u8) -> Option<()> {
        match wire {
            0 => self.varint().map(|_| ()),
            1 => self.take(8).map(|_| ()),
            2 => self.bytes().map(|_| ()),
            5 => self.take(4).map(|_| ()),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_matches_tensorflow_masking() {
        // CRC-32C("123456789") = 0xE3069283 (the standard check value).
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        let c: u32 = 0xE306_9283;
        assert_eq!(
            masked_crc(b"123456789"),
            c.rotate_right(15).wrapping_add(0xa282ead8)
        );
    }

    #[test]
    fn scalars_round_trip_and_truncate_on_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path(), 1).unwrap();
        w.scalar("train/return", 1.5, 10, 0.0).unwrap();
        let cut = w.flush().unwrap();
        w.scalar("train/return", 2.5, 20, 0.0).unwrap();
        w.flush().unwrap();
        let p = w.path().to_path_buf();
        assert_eq!(
            read_scalars(&p).unwrap(),
            vec![
                ("train/return".into(), 10, 1.5),
                ("train/return".into(), 20, 2.5)
            ]
        );
        let mut w = EventWriter::reopen(&p, cut).unwrap();
        w.scalar("train/loss", 0.25, 20, 0.0).unwrap();
        w.flush().unwrap();
        assert_eq!(
            read_scalars(&p).unwrap(),
            vec![
                ("train/return".into(), 10, 1.5),
                ("train/loss".into(), 20, 0.25)
            ]
        );
    }
}
