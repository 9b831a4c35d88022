//! The property test of scenario checking: every shipped scenario, mutated thousands of times
//! (seeded), goes through the host's parse-and-validate path with the default plugins loaded,
//! and a few hundred of the mutants through `rlrt check` itself. Each must end in success or in
//! an error that has a position (`FILE:LINE:COL: …`), never in a panic, a signal or a hang.

mod common;

use common::mutation::mutate;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rlrt_host::session;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Mutants per shipped scenario (27 scenarios: about 8 000 cases in all).
const MUTANTS_PER_SCENARIO: usize = 300;
/// Every this many-th mutant also goes through the binary.
const BINARY_EVERY: usize = 20;
/// The longest one in-process case may take before it counts as a hang.
const CASE_LIMIT: Duration = Duration::from_secs(20);
/// The seed of the mutations.
const SEED: u64 = 17;

/// `FILE:LINE:COL: ` at the start of an error, for `file`.
fn has_position(error: &str, file: &Path) -> bool {
    let Some(rest) = error.strip_prefix(&format!("{}:", file.display())) else {
        return false;
    };
    let mut parts = rest.splitn(3, ':');
    let (line, col) = (parts.next(), parts.next());
    [line, col]
        .iter()
        .all(|p| p.is_some_and(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit())))
}

/// Every shipped scenario with its text.
fn shipped() -> Vec<(PathBuf, String)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect()
}

#[test]
fn mutated_scenarios_never_panic_or_hang_and_every_error_has_a_position() {
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut cases = Vec::new();
    for (file, text) in shipped() {
        for i in 0..MUTANTS_PER_SCENARIO {
            // Each mutant lives next to a copy of its scenario's name, so relative plugin paths
            // and file names in messages stay meaningful.
            let name = format!("{}-{i}.ron", file.file_stem().unwrap().to_string_lossy());
            cases.push((dir.path().join(name), mutate(&text, &mut rng)));
        }
    }
    assert!(cases.len() >= 3000, "{} cases", cases.len());

    // In process: one worker thread, so a hang is noticed with the case that caused it.
    let (send_case, recv_case) = mpsc::channel::<(PathBuf, String)>();
    let (send_result, recv_result) = mpsc::channel::<std::thread::Result<Result<(), String>>>();
    std::thread::spawn(move || {
        let mut cache = session::PluginCache::default();
        for (path, text) in recv_case {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                session::open_text_cached(&path, text, &mut cache)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }));
            if send_result.send(r).is_err() {
                return;
            }
        }
    });
    let (mut ok, mut errors) = (0, 0);
    for (path, text) in &cases {
        send_case.send((path.clone(), text.clone())).unwrap();
        match recv_result.recv_timeout(CASE_LIMIT) {
            Err(_) => panic!("checking hung (over {CASE_LIMIT:?}) on:\n{text}"),
            Ok(Err(_)) => panic!("checking panicked on:\n{text}"),
            Ok(Ok(Ok(()))) => ok += 1,
            Ok(Ok(Err(e))) => {
                assert!(
                    has_position(&e, path),
                    "an error without a position:\n{e}\nfor:\n{text}"
                );
                errors += 1;
            }
        }
    }
    drop(send_case);
    assert!(ok > 0 && errors > ok, "{ok} accepted, {errors} refused");

    // Through the binary: a few hundred of the same mutants, two at a time.
    let chosen: Vec<&(PathBuf, String)> = cases.iter().step_by(BINARY_EVERY).collect();
    std::thread::scope(|s| {
        for half in chosen.chunks(chosen.len().div_ceil(2)) {
            s.spawn(move || {
                for (path, src) in half {
                    std::fs::write(path, src).unwrap();
                    let o = rlrt(&["check", path.to_str().unwrap()]);
                    let (_, err) = text(&o);
                    match o.status.code() {
                        Some(0) => {}
                        Some(1) => {
                            let e = err
                                .lines()
                                .find_map(|l| l.strip_prefix("error: "))
                                .unwrap_or_else(|| panic!("no error line:\n{err}\nfor:\n{src}"));
                            assert!(
                                has_position(e, path),
                                "rlrt check: an error without a position:\n{err}\nfor:\n{src}"
                            );
                        }
                        other => panic!("rlrt check exited with {other:?}:\n{err}\nfor:\n{src}"),
                    }
                    assert!(!err.contains("panicked"), "{err}\nfor:\n{src}");
                }
            });
        }
    });
    eprintln!(
        "{} mutants: {ok} accepted, {errors} refused with a position; {} through `rlrt check`; {:.0?}",
        cases.len(),
        chosen.len(),
        started.elapsed()
    );
}
