//! Metrics tables: CSV files with a fixed header, one row appended and flushed at a time, so a
//! crash loses nothing already written.

use crate::Result;
use anyhow::Context;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A cell of a metrics row.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// An integer (episode, steps).
    Int(i64),
    /// A float (return, loss); NaN or missing values are written as an empty cell.
    Float(f64),
    /// Missing.
    Empty,
    /// Text (a stop reason).
    Text(String),
}

impl From<u64> for Cell {
    fn from(v: u64) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::Float(v)
    }
}
impl From<Option<f64>> for Cell {
    fn from(v: Option<f64>) -> Self {
        v.map_or(Cell::Empty, Cell::Float)
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}

impl Cell {
    /// The cell's text before CSV quoting: integers and finite floats as Rust prints them
    /// (shortest round-trip form), NaN, infinities and missing values empty.
    fn text(&self) -> String {
        match self {
            Cell::Int(v) => v.to_string(),
            Cell::Float(v) if v.is_finite() => format!("{v}"),
            Cell::Float(_) | Cell::Empty => String::new(),
            Cell::Text(s) => s.clone(),
        }
    }
}

/// One CSV record of `fields`, quoted where a field needs it, ending in `\n`.
fn record<I, F>(fields: I) -> Result<Vec<u8>>
where
    I: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.write_record(fields)?;
    w.into_inner().map_err(|e| anyhow::anyhow!("{}", e.error()))
}

/// The records of a CSV text (its header first), read as the `csv` crate reads them, so a
/// quoted field that holds a comma or a newline is one field of one record.
fn records(bytes: &[u8]) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes)
}

/// The number of data rows (records after the header) in the CSV text `bytes`.
pub fn data_rows(bytes: &[u8]) -> Result<u64> {
    let mut reader = records(bytes);
    let mut record = csv::ByteRecord::new();
    let mut n = 0u64;
    while reader.read_byte_record(&mut record)? {
        n += 1;
    }
    Ok(n.saturating_sub(1))
}

/// The byte length of the header and the first `rows` data rows of the CSV text `bytes` (all
/// of it when it has fewer).
pub fn rows_end(bytes: &[u8], rows: u64) -> Result<usize> {
    let mut reader = records(bytes);
    let mut record = csv::ByteRecord::new();
    for _ in 0..=rows {
        if !reader.read_byte_record(&mut record)? {
            return Ok(bytes.len());
        }
    }
    Ok(reader.position().byte() as usize)
}

/// The fields of the last record of the CSV text `bytes`, if it has one.
pub fn last_record(bytes: &[u8]) -> Result<Option<Vec<String>>> {
    let mut reader = records(bytes);
    let mut last = None;
    for record in reader.records() {
        last = Some(record?.iter().map(str::to_string).collect());
    }
    Ok(last)
}

/// An append-only CSV table.
pub struct MetricsTable {
    path: PathBuf,
    columns: Vec<String>,
    file: File,
    rows: u64,
}

impl MetricsTable {
    /// Creates `path` with the header `columns`, or, when it exists with the same header, opens it
    /// for appending (its rows are counted). A different header is an error. What an interrupted
    /// write (a full disk, a kill) leaves is repaired: an empty file or a cut-off header is written
    /// anew, and a last row without its newline is dropped, each with a warning.
    pub fn open(path: &Path, columns: &[&str]) -> Result<MetricsTable> {
        let header_line = record(columns)?;
        let header = String::from_utf8_lossy(&header_line[..header_line.len() - 1]).into_owned();
        let mut rows = 0;
        crate::files::refuse_symlink(path)?;
        let existing = match std::fs::read(path) {
            Ok(bytes) => Some(bytes),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(anyhow::anyhow!("reading {}: {e}", path.display())),
        };
        // A header cut off (or a lone newline) and nothing after it: nothing was recorded.
        let cut_off = |bytes: &[u8]| {
            let (first, rest) = match bytes.iter().position(|&b| b == b'\n') {
                Some(i) => (&bytes[..i], &bytes[i + 1..]),
                None => (bytes, &[][..]),
            };
            rest.is_empty() && first != header.as_bytes() && header.as_bytes().starts_with(first)
        };
        match existing {
            Some(bytes) if cut_off(&bytes) => {
                if !bytes.is_empty() {
                    tracing::warn!(
                        "{} holds a cut-off header (an interrupted write): writing it anew",
                        path.display()
                    );
                }
                std::fs::write(path, format!("{header}\n"))
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Some(bytes) => {
                let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
                let first = bytes[..complete]
                    .split(|&b| b == b'\n')
                    .next()
                    .unwrap_or_default();
                let first = String::from_utf8_lossy(first);
                anyhow::ensure!(
                    first == header,
                    "{} has columns `{first}`, expected `{header}`: move it away or use another --out",
                    path.display()
                );
                rows = data_rows(&bytes[..complete])
                    .with_context(|| format!("reading {}", path.display()))?;
                if complete < bytes.len() {
                    tracing::warn!(
                        "{}: dropping a last row without its newline (an interrupted write)",
                        path.display()
                    );
                    OpenOptions::new()
                        .write(true)
                        .open(path)
                        .and_then(|f| f.set_len(complete as u64))
                        .with_context(|| format!("repairing {}", path.display()))?;
                }
            }
            None => {
                if let Some(dir) = path.parent() {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                }
                std::fs::write(path, format!("{header}\n"))
                    .with_context(|| format!("writing {}", path.display()))?;
            }
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(MetricsTable {
            path: path.to_path_buf(),
            columns: columns.iter().map(|c| c.to_string()).collect(),
            file,
            rows,
        })
    }

    /// Keeps only the first `rows` data rows (used on resume, so no row is duplicated or lost).
    pub fn truncate_to(&mut self, rows: u64) -> Result<()> {
        let path = &self.path;
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let end = rows_end(&bytes, rows).with_context(|| format!("reading {}", path.display()))?;
        let kept = &bytes[..end];
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, kept).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        self.file = OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        self.rows = data_rows(kept)?;
        Ok(())
    }

    /// The column names.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// The number of data rows.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row (one cell per column) and flushes it to the OS.
    pub fn append(&mut self, cells: &[Cell]) -> Result<()> {
        anyhow::ensure!(
            cells.len() == self.columns.len(),
            "{}: row has {} cells for {} columns",
            self.path.display(),
            cells.len(),
            self.columns.len()
        );
        let line = record(cells.iter().map(Cell::text))?;
        self.file
            .write_all(&line)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("appending a row to {}", self.path.display()))?;
        self.rows += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn appends_reopens_and_truncates() {
        let dir = std::env::temp_dir().join(format!("rlrt-metrics-{}", std::process::id()));
        let path = dir.join("t.csv");
        let _ = std::fs::remove_dir_all(&dir);
        let mut t = MetricsTable::open(&path, &["episode", "return"]).unwrap();
        for i in 0..3u64 {
            t.append(&[i.into(), (i as f64 * 1.5).into()]).unwrap();
        }
        drop(t);
        let mut t = MetricsTable::open(&path, &["episode", "return"]).unwrap();
        assert_eq!(t.rows(), 3);
        t.truncate_to(2).unwrap();
        t.append(&[9u64.into(), Cell::Empty]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "episode,return\n0,0\n1,1.5\n9,\n"
        );
        assert!(MetricsTable::open(&path, &["other"]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_quoted_newline_is_one_row_when_counting_and_cutting() {
        let dir = std::env::temp_dir().join(format!("rlrt-metrics-quote-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("t.csv");
        let mut t = MetricsTable::open(&path, &["episode", "stopped"]).unwrap();
        t.append(&[1u64.into(), "line one\nline two, \"quoted\"".into()])
            .unwrap();
        t.append(&[2u64.into(), "plain".into()]).unwrap();
        t.append(&[3u64.into(), Cell::Empty]).unwrap();
        drop(t);
        let text = std::fs::read(&path).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&text),
            "episode,stopped\n1,\"line one\nline two, \"\"quoted\"\"\"\n2,plain\n3,\n"
        );
        assert_eq!(data_rows(&text).unwrap(), 3);
        assert_eq!(
            last_record(&text).unwrap(),
            Some(vec!["3".to_string(), String::new()])
        );
        // The first data row ends after its quoted newline, not at it.
        let end = rows_end(&text, 1).unwrap();
        assert!(text[..end].ends_with(b"quoted\"\"\"\n"), "{end}");
        assert_eq!(rows_end(&text, 0).unwrap(), "episode,stopped\n".len());
        assert_eq!(rows_end(&text, 9).unwrap(), text.len());
        let mut t = MetricsTable::open(&path, &["episode", "stopped"]).unwrap();
        assert_eq!(t.rows(), 3);
        t.truncate_to(1).unwrap();
        assert_eq!(t.rows(), 1);
        assert_eq!(data_rows(&std::fs::read(&path).unwrap()).unwrap(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn what_a_full_disk_leaves_is_repaired_on_open() {
        let dir = std::env::temp_dir().join(format!("rlrt-metrics-disk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        for left in ["", "epis", "\n", "episode,re\n"] {
            std::fs::write(&path, left).unwrap();
            let mut t = MetricsTable::open(&path, &["episode", "return"]).unwrap();
            assert_eq!(t.rows(), 0);
            t.append(&[1u64.into(), 2.0.into()]).unwrap();
            assert_eq!(
                std::fs::read_to_string(&path).unwrap(),
                "episode,return\n1,2\n"
            );
        }
        std::fs::write(&path, "episode,return\n1,2\n2,3.").unwrap();
        let mut t = MetricsTable::open(&path, &["episode", "return"]).unwrap();
        assert_eq!(t.rows(), 1);
        t.append(&[2u64.into(), 3.5.into()]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "episode,return\n1,2\n2,3.5\n"
        );
        // A file that only shares a prefix with another header is still refused.
        std::fs::write(&path, "episode,other\n").unwrap();
        assert!(MetricsTable::open(&path, &["episode", "return"]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
