//! TensorBoard event files of scalars, written by hand: the format is a TFRecord stream of
//! `Event` protobuf messages, and the few fields scalars need (wall time, step, a summary of
//! tag/simple-value pairs, the file version, a session-start marker) are simpler to encode here
//! than to pull in a protobuf toolchain. The crates that wrap it are unmaintained.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::log::LogError;

/// Appends scalar summaries to `events.out.tfevents.<time>.<host>` in a run directory.
pub struct EventWriter {
    file: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// Creates a new event file in `dir`. `resumed_at` marks a resumed run: TensorBoard then drops
    /// what an earlier file logged after that step (the part a killed run computed again).
    pub fn create(dir: &Path, resumed_at: Option<u64>) -> std::io::Result<Self> {
        let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
        let path = dir.join(format!("events.out.tfevents.{}.{}.mason", now.as_secs(), now.subsec_nanos()));
        let mut writer = Self { file: BufWriter::new(File::create(&path)?), path };
        let mut version = Vec::new();
        field_bytes(&mut version, 3, b"brain.Event:2");
        writer.event(0, &version)?;
        if let Some(step) = resumed_at {
            let mut session = Vec::new();
            varint_field(&mut session, 1, 1); // SessionLog.status = START
            let mut event = Vec::new();
            field_bytes(&mut event, 6, &session);
            writer.event(step, &event)?;
        }
        writer.file.flush()?;
        Ok(writer)
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Logs scalars at a step.
    pub fn scalars(&mut self, step: u64, values: &[(&str, f64)]) -> std::io::Result<()> {
        let mut summary = Vec::new();
        for (tag, value) in values {
            let mut v = Vec::new();
            field_bytes(&mut v, 1, tag.as_bytes());
            v.push(0x15); // field 2, fixed32: simple_value
            v.extend_from_slice(&(*value as f32).to_le_bytes());
            field_bytes(&mut summary, 1, &v);
        }
        let mut event = Vec::new();
        field_bytes(&mut event, 5, &summary);
        self.event(step, &event)
    }

    /// Writes buffered events to disk.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }

    fn event(&mut self, step: u64, body: &[u8]) -> std::io::Result<()> {
        let wall = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_secs_f64();
        let mut event = vec![0x09]; // field 1, fixed64: wall_time
        event.extend_from_slice(&wall.to_le_bytes());
        varint_field(&mut event, 2, step);
        event.extend_from_slice(body);
        write_record(&mut self.file, &event)
    }
}

/// One TFRecord: length, masked CRC-32C of the length, data, masked CRC-32C of the data.
fn write_record(out: &mut impl Write, data: &[u8]) -> std::io::Result<()> {
    let len = (data.len() as u64).to_le_bytes();
    out.write_all(&len)?;
    out.write_all(&masked_crc(&len).to_le_bytes())?;
    out.write_all(data)?;
    out.write_all(&masked_crc(data).to_le_bytes())
}

fn masked_crc(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn varint_field(out: &mut Vec<u8>, field: u64, v: u64) {
    varint(out, field << 3);
    varint(out, v);
}

fn field_bytes(out: &mut Vec<u8>, field: u64, bytes: &[u8]) {
    varint(out, (field << 3) | 2);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// Reads back the scalars of an event file as `(step, tag, value)`, checking every CRC: what
/// TensorBoard's loader does, used by our tests and `mason eval`.
pub fn read_scalars(path: &Path) -> Result<Vec<(u64, String, f32)>, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Read { path: path.to_owned(), source })?;
    scalars(&bytes).map_err(|what| LogError::Events { path: path.to_owned(), what })
}

fn scalars(bytes: &[u8]) -> Result<Vec<(u64, String, f32)>, String> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let header = bytes.get(at..at + 12).ok_or("truncated record header")?;
        let len = u64::from_le_bytes(header[..8].try_into().expect("8 bytes")) as usize;
        if masked_crc(&header[..8]).to_le_bytes() != header[8..12] {
            return Err(format!("bad length CRC at byte {at}"));
        }
        let data = bytes.get(at + 12..at + 12 + len).ok_or("truncated record")?;
        let crc = bytes.get(at + 12 + len..at + 16 + len).ok_or("truncated record CRC")?;
        if masked_crc(data).to_le_bytes() != crc {
            return Err(format!("bad data CRC at byte {at}"));
        }
        parse_event(data, &mut out)?;
        at += 16 + len;
    }
    Ok(out)
}

/// One protobuf field: its number, wire type, and payload (bytes, or the value of a varint).
struct Field {
    number: u64,
    wire: u8,
    bytes: Vec<u8>,
    varint: u64,
}

/// The fields of a protobuf message.
fn fields(mut data: &[u8]) -> Result<Vec<Field>, String> {
    fn read_varint(data: &mut &[u8]) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let (&b, rest) = data.split_first().ok_or("truncated varint")?;
            *data = rest;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err("varint too long".into())
    }
    let mut out = Vec::new();
    while !data.is_empty() {
        let key = read_varint(&mut data)?;
        let (field, wire) = (key >> 3, (key & 7) as u8);
        let take = |data: &mut &[u8], n: usize| -> Result<Vec<u8>, String> {
            let (head, rest) = data.split_at_checked(n).ok_or("truncated field")?;
            *data = rest;
            Ok(head.to_vec())
        };
        let (bytes, varint) = match wire {
            0 => (Vec::new(), read_varint(&mut data)?),
            1 => (take(&mut data, 8)?, 0),
            2 => {
                let n = read_varint(&mut data)? as usize;
                (take(&mut data, n)?, 0)
            }
            5 => (take(&mut data, 4)?, 0),
            w => return Err(format!("unsupported wire type {w}")),
        };
        out.push(Field { number: field, wire, bytes, varint });
    }
    Ok(out)
}

fn parse_event(data: &[u8], out: &mut Vec<(u64, String, f32)>) -> Result<(), String> {
    let event = fields(data)?;
    let step = event.iter().find(|f| f.number == 2).map_or(0, |f| f.varint);
    for summary in event.iter().filter(|f| f.number == 5) {
        for value in fields(&summary.bytes)?.iter().filter(|f| f.number == 1) {
            let value = fields(&value.bytes)?;
            let tag = value.iter().find(|f| f.number == 1).map(|f| String::from_utf8_lossy(&f.bytes).into_owned());
            let simple = value
                .iter()
                .find(|f| f.number == 2 && f.wire == 5)
                .map(|f| f32::from_le_bytes([f.bytes[0], f.bytes[1], f.bytes[2], f.bytes[3]]));
            if let (Some(tag), Some(simple)) = (tag, simple) {
                out.push((step, tag, simple));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_published_check_value() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
    }

    #[test]
    fn scalars_round_trip_through_an_event_file() {
        let dir = tempfile::tempdir().unwrap();
        let mut writer = EventWriter::create(dir.path(), Some(7)).unwrap();
        writer.scalars(10, &[("rollout/ep_rew_mean", -150.5), ("train/critic_loss", 0.25)]).unwrap();
        writer.scalars(300, &[("eval/mean_reward", -3.0)]).unwrap();
        writer.flush().unwrap();
        let scalars = read_scalars(writer.path()).unwrap();
        assert_eq!(
            scalars,
            vec![
                (10, "rollout/ep_rew_mean".to_owned(), -150.5),
                (10, "train/critic_loss".to_owned(), 0.25),
                (300, "eval/mean_reward".to_owned(), -3.0)
            ]
        );
        let mut bytes = std::fs::read(writer.path()).unwrap();
        let last = bytes.len() - 6;
        bytes[last] ^= 1;
        std::fs::write(writer.path(), bytes).unwrap();
        assert!(read_scalars(writer.path()).unwrap_err().to_string().contains("CRC"));
    }
}
