//! Reference fixtures shared by the integration tests.
#![allow(dead_code)]

use serde_json::Value;
use std::path::PathBuf;

/// The fixtures directory.
pub fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// A JSON fixture.
pub fn json(name: &str) -> Value {
    let text =
        std::fs::read_to_string(dir().join(name)).unwrap_or_else(|e| panic!("fixture {name}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// A raw 96×96×3 frame.
pub fn frame(name: &str) -> Vec<u8> {
    let v = std::fs::read(dir().join(name)).unwrap_or_else(|e| panic!("fixture {name}: {e}"));
    assert_eq!(v.len(), 96 * 96 * 3);
    v
}

/// The reference measurements of Gymnasium 1.4.0 (`ref_metrics.json`).
pub fn metrics() -> Value {
    json("ref_metrics.json")
}

/// Per-channel mean absolute difference over rows `rows` and all columns, and the fraction of
/// channel values within 3 levels.
pub fn frame_diff(
    a: &[u8],
    b: &[u8],
    rows: std::ops::Range<usize>,
    skip: &dyn Fn(usize, usize) -> bool,
) -> (f64, f64) {
    let (mut sum, mut n, mut close) = (0u64, 0u64, 0u64);
    for r in rows {
        for c in 0..96 {
            if skip(r, c) {
                continue;
            }
            for ch in 0..3 {
                let i = (r * 96 + c) * 3 + ch;
                let d = (a[i] as i32 - b[i] as i32).unsigned_abs() as u64;
                sum += d;
                n += 1;
                close += (d <= 3) as u64;
            }
        }
    }
    (sum as f64 / n as f64, close as f64 / n as f64)
}

/// The score text's pixels in the state (rows 84.., columns ..13).
pub fn score_text(r: usize, c: usize) -> bool {
    r >= 84 && c < 13
}
