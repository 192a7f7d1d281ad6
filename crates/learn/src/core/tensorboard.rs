//! TensorBoard event files beside `metrics.jsonl`, so `tensorboard --logdir runs/` shows every
//! run's curves with no conversion step.
//!
//! Written by hand rather than with a crate: the Rust TensorBoard writers on crates.io are
//! unmaintained or pull in a protobuf code generator, and scalars need only a few fields of
//! TensorBoard's documented formats:
//!
//! * the file is a TFRecord stream: each record is `u64` length (little endian), the masked
//!   CRC-32C of those 8 bytes, the payload, the masked CRC-32C of the payload
//!   (`tensorflow/core/lib/io/record_writer.cc`); masking is `rotr(crc, 15) + 0xa282ead8`;
//! * each payload is a `tensorflow.Event` protobuf (`tensorflow/core/util/event.proto`):
//!   `wall_time` (1, double), `step` (2, int64), `file_version` (3, string, in the first
//!   event: `brain.Event:2`), `summary` (5), whose `value`s (1) hold `tag` (1, string) and
//!   `simple_value` (2, float) (`tensorflow/core/framework/summary.proto`).
//!
//! `tools/tb_readback.py` reads the files back with the `tensorboard` package itself (which
//! checks both checksums); `crates/learn/tests/tensorboard.rs` runs it.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Appends scalar events to one event file in a run directory.
pub struct TbWriter {
    out: BufWriter<File>,
    path: PathBuf,
}

impl TbWriter {
    /// Creates a new event file in `run_dir` (which must exist); a resumed run gets a second
    /// file beside the first, and TensorBoard reads them in name order.
    pub fn create(run_dir: &Path) -> io::Result<Self> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let host = hostname();
        let pid = std::process::id();
        // `tfevents` in the name is what TensorBoard looks for; the counter keeps two files
        // created within the same second apart.
        let (file, path) = (0..)
            .map(|n| {
                let name = format!("events.out.tfevents.{}.{host}.{pid}.{n}", now.as_secs());
                run_dir.join(name)
            })
            .find_map(
                |path| match OpenOptions::new().write(true).create_new(true).open(&path) {
                    Ok(f) => Some(Ok((f, path))),
                    Err(e) if e.kind() == io::ErrorKind::AlreadyExists => None,
                    Err(e) => Some(Err(e)),
                },
            )
            .expect("the counter is unbounded")?;
        let mut writer = Self {
            out: BufWriter::new(file),
            path,
        };
        let mut event = Vec::new();
        put_double(&mut event, 1, now.as_secs_f64());
        put_bytes(&mut event, 3, b"brain.Event:2");
        writer.record(&event)?;
        writer.out.flush()?;
        Ok(writer)
    }

    /// The event file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes one event holding `scalars` at `step` and flushes it, so a crashed run keeps
    /// everything written so far. `wall_time_s` is seconds since the Unix epoch. TensorBoard
    /// stores scalars as 32-bit floats.
    pub fn add_scalars(
        &mut self,
        step: u64,
        wall_time_s: f64,
        scalars: &[(String, f64)],
    ) -> io::Result<()> {
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::new();
            put_bytes(&mut v, 1, tag.as_bytes());
            put_key(&mut v, 2, WIRE_FIXED32);
            v.extend_from_slice(&(*value as f32).to_le_bytes());
            put_bytes(&mut summary, 1, &v);
        }
        let mut event = Vec::new();
        put_double(&mut event, 1, wall_time_s);
        put_key(&mut event, 2, WIRE_VARINT);
        put_varint(&mut event, step);
        put_bytes(&mut event, 5, &summary);
        self.record(&event)?;
        self.out.flush()
    }

    fn record(&mut self, payload: &[u8]) -> io::Result<()> {
        let len = (payload.len() as u64).to_le_bytes();
        self.out.write_all(&len)?;
        self.out.write_all(&masked_crc32c(&len).to_le_bytes())?;
        self.out.write_all(payload)?;
        self.out.write_all(&masked_crc32c(payload).to_le_bytes())
    }
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it or fails.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
    let name = if ok {
        let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        String::new()
    };
    // The name is part of a file name: keep it to safe characters.
    let name: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '.')
        .collect();
    if name.is_empty() {
        "localhost".into()
    } else {
        name
    }
}

const WIRE_VARINT: u8 = 0;
const WIRE_FIXED64: u8 = 1;
const WIRE_LEN: u8 = 2;
const WIRE_FIXED32: u8 = 5;

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_key(out: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(out, u64::from(field) << 3 | u64::from(wire));
}

fn put_double(out: &mut Vec<u8>, field: u32, v: f64) {
    put_key(out, field, WIRE_FIXED64);
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(out, field, WIRE_LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// CRC-32C (Castagnoli, reflected polynomial 0x82f63b78), table-driven.
fn crc32c(data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0x82f6_3b78 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    !data.iter().fold(!0u32, |crc, &b| {
        TABLE[((crc ^ u32::from(b)) & 0xff) as usize] ^ (crc >> 8)
    })
}

/// TFRecord's masked checksum: a CRC of data that itself holds CRCs is a poor check, so the
/// stored value is rotated and offset.
fn masked_crc32c(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xa282_ead8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_values() {
        // The CRC catalogue's check value, and RFC 3720's 32 zero bytes.
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8a91_36aa);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62a8_ab43);
    }

    #[test]
    fn varints_and_keys_follow_the_protobuf_encoding() {
        let mut v = Vec::new();
        put_varint(&mut v, 300);
        assert_eq!(v, [0xac, 0x02]);
        let mut k = Vec::new();
        put_key(&mut k, 2, WIRE_FIXED32);
        assert_eq!(k, [0x15]);
    }
}
