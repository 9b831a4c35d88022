//! Logging (tracing, filtered by RUST_LOG) and progress bars (indicatif) that share the terminal.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rlrt_host::runner::Events;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

fn multi() -> &'static MultiProgress {
    static M: OnceLock<MultiProgress> = OnceLock::new();
    M.get_or_init(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()))
}

/// A writer for tracing that suspends the progress bars while a line is printed.
struct BarWriter;

impl std::io::Write for BarWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        multi().suspend(|| std::io::stderr().write(buf))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Installs the global tracing subscriber (default level `info`, `RUST_LOG` overrides).
pub fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(true)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(|| BarWriter)
        .try_init();
}

/// Removes all progress bars (before printing an error).
pub fn clear() {
    let _ = multi().clear();
}

/// Progress bars, one per running stage (per repetition).
pub struct Bars {
    prefix: String,
    bars: Mutex<HashMap<String, ProgressBar>>,
}

impl Bars {
    /// Bars whose labels start with `prefix` (e.g. the repetition).
    pub fn new(prefix: &str) -> Bars {
        Bars {
            prefix: prefix.to_string(),
            bars: Mutex::new(HashMap::new()),
        }
    }
}

impl Events for Bars {
    fn stage_started(&self, stage: &str, kind: &str, total: Option<u64>, unit: &str) {
        let bar = match total {
            Some(n) => ProgressBar::new(n).with_style(
                ProgressStyle::with_template(&format!(
                    "{{prefix}} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit} (ETA {{eta}}) {{msg}}"
                ))
                .unwrap(),
            ),
            None => ProgressBar::new_spinner()
                .with_style(ProgressStyle::with_template("{prefix} [{elapsed_precise}] {spinner} {pos} {msg}").unwrap()),
        };
        let bar = multi().add(bar.with_prefix(format!("{}{kind} `{stage}`", self.prefix)));
        self.bars.lock().unwrap().insert(stage.to_string(), bar);
    }

    fn progress(&self, stage: &str, done: u64, message: &str) {
        if let Some(bar) = self.bars.lock().unwrap().get(stage) {
            if done != u64::MAX {
                bar.set_position(done);
            }
            if !message.is_empty() {
                bar.set_message(message.to_string());
            }
        }
    }

    fn stage_finished(&self, stage: &str, summary: &str) {
        if let Some(bar) = self.bars.lock().unwrap().remove(stage) {
            bar.finish_and_clear();
        }
        tracing::info!("{}stage `{stage}`: {summary}", self.prefix);
    }
}
