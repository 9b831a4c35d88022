//! Benchmark results: one JSON line each, printed by `rlrt bench`.

use serde::{Deserialize, Serialize};

/// One measured quantity, with the reference measured in the same run when there is one.
///
/// Serialises to the JSON line `{"bench":…, "metric":…, "value":…, "unit":…, "reference":…, "ratio":…}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchRecord {
    /// The benchmark group, e.g. `nn` or `env`.
    pub bench: String,
    /// What was measured, e.g. `dqn_train_step_b128_ms`.
    pub metric: String,
    /// The measured value.
    pub value: f64,
    /// Unit of `value` and `reference`, e.g. `ms` or `steps/s`.
    pub unit: String,
    /// The same quantity for the reference system (PyTorch, Gymnasium), measured in the same run.
    pub reference: Option<f64>,
    /// `value / reference`.
    pub ratio: Option<f64>,
    /// Free-form context: threads, machine, what the reference was, why it is missing.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

impl BenchRecord {
    /// A record without a reference.
    pub fn new(bench: &str, metric: &str, value: f64, unit: &str) -> BenchRecord {
        BenchRecord {
            bench: bench.into(),
            metric: metric.into(),
            value,
            unit: unit.into(),
            reference: None,
            ratio: None,
            note: String::new(),
        }
    }

    /// Adds the reference value and computes the ratio `value / reference`.
    pub fn with_reference(mut self, reference: Option<f64>) -> BenchRecord {
        self.reference = reference;
        self.ratio = reference.filter(|r| *r != 0.0).map(|r| self.value / r);
        self
    }

    /// Adds a note.
    pub fn with_note(mut self, note: impl Into<String>) -> BenchRecord {
        self.note = note.into();
        self
    }
}
