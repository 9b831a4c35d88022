//! TensorBoard event files beside a Train stage's tables, so `tensorboard --logdir runs/` draws
//! a run while it trains.
//!
//! The events are the tables' scalars, x = env decisions (the `env_steps` column), under
//! Stable-Baselines3's tag namespaces ([`episode_tag`], [`eval_tag`]). They are derived from
//! `episodes.csv` and `eval.csv` alone: after each episode [`Board::sync`] turns the rows
//! appended since its last call into events, so the event file holds what the tables hold.
//!
//! A resumed stage starts a new file (`events.out.tfevents.<n>.rlrt`, `n` counting the stage's
//! starts) and removes the earlier ones it wrote: the runner has cut the tables back to the checkpoint,
//! and the new file is written from the cut tables, then carries a `SessionLog` START event one
//! decision after the checkpoint, which tells a TensorBoard that already read the old file to
//! drop the points after it. TensorBoard then draws one line, without the lost episodes.
//!
//! The format — TFRecord framing (length, masked CRC-32C, data, masked CRC-32C) of
//! `tensorflow.Event` protocol buffers with `simple_value` scalars — is written here in a few
//! lines: the Rust crates that write it need `protoc` at build time (`tboard`, through
//! `prost-build`) or bring an unmaintained protobuf 2 stack and an image library
//! (`tensorboard-rs`).

use super::checkpoint::Progressed;
use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The prefix of a stage's event files; TensorBoard reads every file whose name has `tfevents`.
pub const EVENT_FILE_PREFIX: &str = "events.out.tfevents.";

/// How many episodes `rollout/ep_rew_mean` averages (Stable-Baselines3's `stats_window_size`).
pub const MEAN_WINDOW: usize = 100;

/// The tag of a column of `episodes.csv`; `None` for the columns that are not drawn (the x axis,
/// clocks, frame counts). The agent's own columns go under `train/`.
pub fn episode_tag(column: &str) -> Option<String> {
    let tag = match column {
        "return" => "rollout/episode_return",
        "shaped_return" => "rollout/episode_shaped_return",
        "length" => "rollout/episode_length",
        "steps_per_s" => "time/fps",
        "episode" | "env_steps" | "wall_time_s" | "env_time_s" | "shaper_time_s"
        | "agent_time_s" | "frames" => return None,
        agent => return Some(format!("train/{agent}")),
    };
    Some(tag.to_string())
}

/// The tag of a column of `eval.csv`, as Stable-Baselines3's `EvalCallback` names them.
pub fn eval_tag(column: &str) -> Option<String> {
    let tag = match column {
        "mean_return" => "eval/mean_reward",
        "std_return" => "eval/std_reward",
        "min_return" => "eval/min_reward",
        "max_return" => "eval/max_reward",
        "mean_length" => "eval/mean_ep_length",
        _ => return None,
    };
    Some(tag.to_string())
}

/// A Train stage's TensorBoard log: its event file and how far it has read each table.
pub(super) struct Board {
    events: File,
    /// Unix time of the stage's start had it never been interrupted: an event's wall time is
    /// this plus its row's `wall_time_s`.
    origin: f64,
    episodes: TableTail,
    eval: TableTail,
    recent: VecDeque<f64>,
}

impl Board {
    /// Starts the event file of the stage in `dir` (at `at`: a fresh start or a checkpoint),
    /// removes the stage's earlier event files (those it named; any other `tfevents` file is
    /// kept, with a warning), and writes the events of the rows the tables
    /// already hold.
    pub fn open(dir: &Path, at: &Progressed) -> Result<Board> {
        let earlier = event_files(dir)?;
        let next = earlier
            .iter()
            .filter_map(|(n, _)| *n)
            .max()
            .map_or(0, |n| n + 1);
        let path = dir.join(format!("{EVENT_FILE_PREFIX}{next:06}.rlrt"));
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let origin = now - at.wall_time_s;
        let events = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut board = Board {
            events,
            origin,
            episodes: TableTail::new(dir.join("episodes.csv"), episode_tag),
            eval: TableTail::new(dir.join("eval.csv"), eval_tag),
            recent: VecDeque::new(),
        };
        board.write(&event(now, 0, Payload::FileVersion))?;
        for (number, old) in earlier {
            if number.is_some() {
                std::fs::remove_file(&old)
                    .with_context(|| format!("removing {}", old.display()))?;
            } else {
                tracing::warn!(
                    file = %old.display(),
                    "an event file rlrt did not write: kept, and TensorBoard draws its points beside the stage's"
                );
            }
        }
        board.sync()?;
        if at.env_steps > 0 {
            board.write(&event(now, at.env_steps as i64 + 1, Payload::SessionStart))?;
        }
        Ok(board)
    }

    /// Writes the events of the rows appended to `episodes.csv` and `eval.csv` since the last
    /// call, and flushes them.
    pub fn sync(&mut self) -> Result<()> {
        for row in self.episodes.new_rows()? {
            let mut scalars = row.scalars;
            let ret = scalars
                .iter()
                .find(|(tag, _)| tag == "rollout/episode_return")
                .map(|(_, v)| *v);
            if let Some(ret) = ret {
                self.recent.push_back(ret);
                if self.recent.len() > MEAN_WINDOW {
                    self.recent.pop_front();
                }
                let mean = self.recent.iter().sum::<f64>() / self.recent.len() as f64;
                scalars.push(("rollout/ep_rew_mean".to_string(), mean));
            }
            self.write(&event(
                self.origin + row.wall_time_s,
                row.step,
                Payload::Scalars(&scalars),
            ))?;
        }
        for row in self.eval.new_rows()? {
            self.write(&event(
                self.origin + row.wall_time_s,
                row.step,
                Payload::Scalars(&row.scalars),
            ))?;
        }
        self.events
            .flush()
            .context("writing the TensorBoard event file")
    }

    /// Appends one TFRecord holding `data`.
    fn write(&mut self, data: &[u8]) -> Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        let mut record = Vec::with_capacity(data.len() + 16);
        record.extend_from_slice(&len);
        record.extend_from_slice(&masked_crc(&len).to_le_bytes());
        record.extend_from_slice(data);
        record.extend_from_slice(&masked_crc(data).to_le_bytes());
        self.events
            .write_all(&record)
            .context("writing the TensorBoard event file")
    }
}

/// The stage's event files written by [`Board`] (with their start number) and any other
/// `tfevents` file (number `None`).
fn event_files(dir: &Path) -> Result<Vec<(Option<u64>, PathBuf)>> {
    let mut files = Vec::new();
    let entries = std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
    for entry in entries {
        let entry = entry.with_context(|| format!("listing {}", dir.display()))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(rest) = name.strip_prefix(EVENT_FILE_PREFIX) {
            let number = rest.strip_suffix(".rlrt").and_then(|n| n.parse().ok());
            files.push((number, entry.path()));
        }
    }
    Ok(files)
}

/// One table row as events: its step, wall time and tagged values.
struct Row {
    step: i64,
    wall_time_s: f64,
    scalars: Vec<(String, f64)>,
}

/// The part of a CSV table not yet turned into events.
struct TableTail {
    path: PathBuf,
    tag: fn(&str) -> Option<String>,
    /// Bytes of the file already read.
    offset: u64,
    /// The header, once read.
    columns: Option<Vec<String>>,
}

impl TableTail {
    fn new(path: PathBuf, tag: fn(&str) -> Option<String>) -> TableTail {
        TableTail {
            path,
            tag,
            offset: 0,
            columns: None,
        }
    }

    /// The complete rows after the last read (none while the file does not exist).
    fn new_rows(&mut self) -> Result<Vec<Row>> {
        let mut file = match File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e).with_context(|| format!("reading {}", self.path.display())),
        };
        let mut bytes = Vec::new();
        file.seek(SeekFrom::Start(self.offset))
            .and_then(|_| file.read_to_end(&mut bytes))
            .with_context(|| format!("reading {}", self.path.display()))?;
        // Only whole lines: the tables are written a row at a time, each ending in `\n`.
        let end = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        self.offset += end as u64;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(&bytes[..end]);
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.with_context(|| format!("reading {}", self.path.display()))?;
            let Some(columns) = &self.columns else {
                self.columns = Some(record.iter().map(str::to_string).collect());
                continue;
            };
            rows.push(self.row(columns, &record)?);
        }
        Ok(rows)
    }

    /// The events of one data row.
    fn row(&self, columns: &[String], record: &csv::StringRecord) -> Result<Row> {
        let mut row = Row {
            step: 0,
            wall_time_s: 0.0,
            scalars: Vec::new(),
        };
        for (column, text) in columns.iter().zip(record.iter()) {
            match column.as_str() {
                "env_steps" => {
                    row.step = text
                        .parse()
                        .with_context(|| format!("{}: env_steps `{text}`", self.path.display()))?
                }
                "wall_time_s" => {
                    row.wall_time_s = text
                        .parse()
                        .with_context(|| format!("{}: wall_time_s `{text}`", self.path.display()))?
                }
                _ => {
                    if let (Some(tag), Ok(value)) = ((self.tag)(column), text.parse::<f64>()) {
                        row.scalars.push((tag, value));
                    }
                }
            }
        }
        Ok(row)
    }
}

/// What an event carries.
enum Payload<'a> {
    /// The first event of a file: `file_version: "brain.Event:2"`.
    FileVersion,
    /// `session_log { status: START }`: a reader drops its points at or after this step.
    SessionStart,
    /// `summary { value { tag, simple_value } … }`.
    Scalars(&'a [(String, f64)]),
}

/// A `tensorflow.Event` protocol buffer: `wall_time` (field 1, double), `step` (2, int64) and
/// one of `file_version` (3), `summary` (5) or `session_log` (6).
fn event(wall_time: f64, step: i64, payload: Payload<'_>) -> Vec<u8> {
    let mut out = Vec::new();
    out.push(0x09); // field 1, 64-bit
    out.extend_from_slice(&wall_time.to_le_bytes());
    out.push(0x10); // field 2, varint
    varint(&mut out, step as u64);
    match payload {
        Payload::FileVersion => bytes_field(&mut out, 3, b"brain.Event:2"),
        // SessionLog: field 1 `status`, START = 1.
        Payload::SessionStart => bytes_field(&mut out, 6, &[0x08, 0x01]),
        Payload::Scalars(scalars) => {
            let mut summary = Vec::new();
            for (tag, value) in scalars {
                // Summary.Value: field 1 `tag`, field 2 `simple_value` (float, 32-bit).
                let mut v = Vec::new();
                bytes_field(&mut v, 1, tag.as_bytes());
                v.push(0x15);
                v.extend_from_slice(&(*value as f32).to_le_bytes());
                bytes_field(&mut summary, 1, &v);
            }
            bytes_field(&mut out, 5, &summary);
        }
    }
    out
}

/// A length-delimited field.
fn bytes_field(out: &mut Vec<u8>, field: u8, data: &[u8]) {
    out.push(field << 3 | 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// A protocol-buffer varint.
fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push(v as u8 | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// TFRecord's masked CRC-32C.
fn masked_crc(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_and_masked_crcs_match_their_specifications() {
        let mut v = Vec::new();
        varint(&mut v, 300);
        assert_eq!(v, [0xac, 0x02]);
        // CRC-32C of "123456789" is 0xE3069283 (RFC 3720's check value); TFRecord masks it as
        // ((crc >> 15) | (crc << 17)) + 0xa282ead8 = 0x2507c60d + 0xa282ead8, by hand.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
    }

    #[test]
    fn a_new_start_replaces_the_stages_event_files_and_keeps_foreign_ones() {
        let dir = tempfile::tempdir().unwrap();
        let own = dir.path().join(format!("{EVENT_FILE_PREFIX}000000.rlrt"));
        let foreign = dir
            .path()
            .join(format!("{EVENT_FILE_PREFIX}1766369000.myhost"));
        std::fs::write(&own, b"").unwrap();
        std::fs::write(&foreign, b"a user's own events").unwrap();
        Board::open(dir.path(), &Progressed::default()).unwrap();
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                format!("{EVENT_FILE_PREFIX}000001.rlrt"),
                format!("{EVENT_FILE_PREFIX}1766369000.myhost")
            ]
        );
        assert_eq!(std::fs::read(&foreign).unwrap(), b"a user's own events");
    }

    #[test]
    fn the_tags_follow_stable_baselines3() {
        assert_eq!(
            episode_tag("return").as_deref(),
            Some("rollout/episode_return")
        );
        assert_eq!(episode_tag("loss").as_deref(), Some("train/loss"));
        assert_eq!(episode_tag("steps_per_s").as_deref(), Some("time/fps"));
        assert_eq!(episode_tag("env_steps"), None);
        assert_eq!(eval_tag("mean_return").as_deref(), Some("eval/mean_reward"));
        assert_eq!(eval_tag("episode"), None);
    }
}
