//! TensorBoard event files beside `metrics.csv`, so an ML-Agents user can watch training
//! in TensorBoard with ML-Agents' tag names. `metrics.csv` stays the source of truth; this
//! is a view of the same rows.
//!
//! The format is TensorFlow's: a file of records, each `u64` length, the masked CRC32C of
//! the length, the bytes of one `Event` protobuf, and their masked CRC32C; the first event
//! names the file version. The messages below are the fields of TensorFlow's `Event`,
//! `Summary` and `Summary.Value` that scalars use, with TensorFlow's field numbers.

use super::metrics::{Column, MetricsRow};
use anyhow::Context;
use prost::Message;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Clone, PartialEq, prost::Message)]
pub struct Event {
    #[prost(double, tag = "1")]
    pub wall_time: f64,
    #[prost(int64, tag = "2")]
    pub step: i64,
    #[prost(string, optional, tag = "3")]
    pub file_version: Option<String>,
    #[prost(message, optional, tag = "5")]
    pub summary: Option<Summary>,
    /// A `START` just past the checkpoint a resumed run continues from: TensorBoard then
    /// drops the points an earlier process wrote at or after this step, as `metrics.csv`
    /// drops its rows after the checkpoint.
    #[prost(message, optional, tag = "7")]
    pub session_log: Option<SessionLog>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct SessionLog {
    /// TensorFlow's `SessionLog.SessionStatus`: 1 is `START`.
    #[prost(int32, tag = "1")]
    pub status: i32,
}

/// `SessionLog.SessionStatus.START`.
pub const SESSION_START: i32 = 1;

#[derive(Clone, PartialEq, prost::Message)]
pub struct Summary {
    #[prost(message, repeated, tag = "1")]
    pub value: Vec<SummaryValue>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct SummaryValue {
    #[prost(string, tag = "1")]
    pub tag: String,
    /// `optional`, so that a value of 0 is written: TensorBoard skips a value whose
    /// `simple_value` is absent.
    #[prost(float, optional, tag = "2")]
    pub simple_value: Option<f32>,
}

/// The tags of ML-Agents' TensorBoard summaries, and the column of `metrics.csv` each
/// shows; the last two are ours.
pub const TAGS: &[(&str, Column)] = &[
    ("Environment/Cumulative Reward", |r| r.mean_reward),
    ("Environment/Episode Length", |r| r.episode_length),
    ("Losses/Policy Loss", |r| r.policy_loss),
    ("Losses/Value Loss", |r| r.value_loss),
    ("Policy/Entropy", |r| r.entropy),
    ("Policy/Learning Rate", |r| r.learning_rate),
    ("Losses/GAIL Loss", |r| r.gail_loss),
    ("Policy/GAIL Grad Mag Loss", |r| r.gail_grad_mag_loss),
    ("Losses/Pretraining Loss", |r| r.bc_loss),
    ("Environment/Bricks per Lifter per 5 min", |r| r.bricks_per_lifter_5min),
    ("Environment/Reward per Agent Step", |r| r.reward_per_step),
];

fn masked_crc(bytes: &[u8]) -> u32 {
    let c = crc32c::crc32c(bytes);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// One event file of a run, appended to as rows are written.
pub struct EventWriter {
    file: std::fs::File,
    path: PathBuf,
}

fn unix_seconds() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

impl EventWriter {
    /// A new `events.out.tfevents.<time>.<host>.<pid>.<n>` in `dir`, `n` counting the
    /// writers of this process (a resumed run adds a file, as TensorFlow's writers do;
    /// two runs in one second of one process must not share a name). `resumed_at`: the
    /// first step a resumed run may write again (its checkpoint's step + 1).
    pub fn create(dir: &Path, resumed_at: Option<u64>) -> anyhow::Result<Self> {
        static WRITERS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = WRITERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let host =
            std::fs::read_to_string("/etc/hostname").map(|h| h.trim().to_string()).unwrap_or_else(|_| "lifters".into());
        let path = dir.join(format!("events.out.tfevents.{}.{host}.{}.{n}", unix_seconds() as u64, std::process::id()));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut w = EventWriter { file, path };
        w.write(&Event { wall_time: unix_seconds(), file_version: Some("brain.Event:2".into()), ..Event::default() })?;
        if let Some(step) = resumed_at {
            let start = SessionLog { status: SESSION_START };
            w.write(&Event {
                wall_time: unix_seconds(),
                step: step as i64,
                session_log: Some(start),
                ..Event::default()
            })?;
        }
        Ok(w)
    }

    fn write(&mut self, e: &Event) -> anyhow::Result<()> {
        let data = e.encode_to_vec();
        let len = (data.len() as u64).to_le_bytes();
        let mut record = Vec::with_capacity(data.len() + 16);
        record.extend_from_slice(&len);
        record.extend_from_slice(&masked_crc(&len).to_le_bytes());
        record.extend_from_slice(&data);
        record.extend_from_slice(&masked_crc(&data).to_le_bytes());
        self.file
            .write_all(&record)
            .and_then(|_| self.file.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// One event holding every recorded value of `row` (NaN columns are left out).
    pub fn write_row(&mut self, row: &MetricsRow) -> anyhow::Result<()> {
        let value = TAGS
            .iter()
            .map(|(tag, f)| (tag, f(row)))
            .filter(|(_, v)| v.is_finite())
            .map(|(tag, v)| SummaryValue { tag: tag.to_string(), simple_value: Some(v as f32) })
            .collect();
        self.write(&Event {
            wall_time: unix_seconds(),
            step: row.step as i64,
            summary: Some(Summary { value }),
            ..Event::default()
        })
    }
}

/// Reads an event file back, checking every record's CRCs.
pub fn read_events(path: &Path) -> anyhow::Result<Vec<Event>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let what = path.display();
    let mut events = vec![];
    let mut at = 0;
    while at < bytes.len() {
        anyhow::ensure!(bytes.len() >= at + 12, "{what}: a record header is cut short at byte {at}");
        let len_bytes = &bytes[at..at + 8];
        let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().expect("4 bytes"));
        anyhow::ensure!(
            crc == masked_crc(len_bytes),
            "{what}: the length CRC of the record at byte {at} does not match"
        );
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes")) as usize;
        let data_end = at + 12 + len;
        anyhow::ensure!(bytes.len() >= data_end + 4, "{what}: the record at byte {at} is cut short");
        let data = &bytes[at + 12..data_end];
        let crc = u32::from_le_bytes(bytes[data_end..data_end + 4].try_into().expect("4 bytes"));
        anyhow::ensure!(crc == masked_crc(data), "{what}: the data CRC of the record at byte {at} does not match");
        events.push(Event::decode(data).with_context(|| format!("{what}: the record at byte {at} is not an Event"))?);
        at = data_end + 4;
    }
    Ok(events)
}

/// The event files of a run directory, oldest first (by creation time and writer).
pub fn event_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<(u64, u32, PathBuf)> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().to_string();
            let rest = name.strip_prefix("events.out.tfevents.")?;
            let time = rest.split('.').next()?.parse().ok()?;
            let writer = rest.rsplit('.').next()?.parse().unwrap_or(0);
            Some((time, writer, p))
        })
        .collect();
    files.sort();
    Ok(files.into_iter().map(|f| f.2).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_masked_crc_is_tensorflows() {
        // CRC32C("123456789") = 0xe3069283 (the standard check value), masked as TFRecord does.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
    }

    #[test]
    fn written_rows_read_back_with_their_steps_tags_and_values_and_a_flipped_byte_is_caught() {
        let dir = std::env::temp_dir().join(format!("lifters-tb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = EventWriter::create(&dir, None).unwrap();
        let row = MetricsRow {
            step: 4096,
            mean_reward: 0.0,
            policy_loss: -0.25,
            gail_loss: f64::NAN,
            ..MetricsRow::default()
        };
        w.write_row(&row).unwrap();
        let path = event_files(&dir).unwrap().pop().unwrap();
        let events = read_events(&path).unwrap();
        assert_eq!(events[0].file_version.as_deref(), Some("brain.Event:2"));
        assert_eq!(events[1].step, 4096);
        let values = &events[1].summary.as_ref().unwrap().value;
        let get = |tag: &str| values.iter().find(|v| v.tag == tag).and_then(|v| v.simple_value);
        assert_eq!(get("Environment/Cumulative Reward"), Some(0.0), "a zero must be written");
        assert_eq!(get("Losses/Policy Loss"), Some(-0.25));
        assert_eq!(get("Losses/GAIL Loss"), None, "NaN columns are left out");
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 6;
        bytes[last] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        let e = read_events(&path).unwrap_err().to_string();
        assert!(e.contains("CRC"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
