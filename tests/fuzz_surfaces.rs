//! The property test of the command-line surfaces that reach scripts and reports: Slurm options,
//! `--out`, sweep strings and report labels, mutated (seeded) and laced with injected commands,
//! go through the real binary. Each must end in success or a user error (exit 1 or 2), never in a
//! panic, a signal or a hang; an accepted Slurm value gives a script that `bash -n` parses and
//! in which an injected command appears only inside single quotes or on `#` lines; an accepted
//! label holds no control character.

mod common;

use common::mutation::mutate;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::process::Output;

/// Mutants per surface.
const MUTANTS: usize = 24;
/// The seed of the mutations.
const SEED: u64 = 29;
/// The command every injection tries to run.
const CANARY: &str = "touch PWNED";

/// Ways to smuggle [`CANARY`] into a value.
const INJECTIONS: &[&str] = &[
    "\ntouch PWNED\n",
    "$(touch PWNED)",
    "`touch PWNED`",
    "; touch PWNED",
    "' ; touch PWNED; '",
    "\" ; touch PWNED; \"",
    "\r\ntouch PWNED",
];

/// A mutant of `value`: a mutation, an injection inserted at a random place, or both.
fn mutant(value: &str, rng: &mut ChaCha8Rng) -> String {
    let injected = |v: &str, rng: &mut ChaCha8Rng| {
        let chars: Vec<char> = v.chars().collect();
        let at = rng.gen_range(0..=chars.len());
        let inj = INJECTIONS[rng.gen_range(0..INJECTIONS.len())];
        chars[..at].iter().collect::<String>() + inj + &chars[at..].iter().collect::<String>()
    };
    let m = match rng.gen_range(0..3) {
        0 => mutate(value, rng),
        1 => injected(value, rng),
        _ => {
            let m = mutate(value, rng);
            injected(&m, rng)
        }
    };
    // No command line can carry a NUL byte.
    m.replace('\0', "")
}

/// The exit code of `o`, asserting it is success or a user error and that nothing panicked.
fn user_outcome(o: &Output, case: &str) -> i32 {
    let (_, err) = text(o);
    let code = o
        .status
        .code()
        .unwrap_or_else(|| panic!("killed by a signal on {case:?}:\n{err}"));
    assert!(matches!(code, 0..=2), "exit {code} on {case:?}:\n{err}");
    assert!(!err.contains("panicked"), "a panic on {case:?}:\n{err}");
    if code != 0 {
        assert!(err.contains("error"), "no error line on {case:?}:\n{err}");
    }
    code
}

/// The shell lines of `script` (not `#` lines) with their single-quoted spans and backslash-escaped
/// characters taken out: what bash would read as words and operators.
fn unquoted_shell(script: &str) -> Vec<String> {
    script
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .map(|l| {
            let (mut out, mut quoted, mut chars) = (String::new(), false, l.chars());
            while let Some(c) = chars.next() {
                match (quoted, c) {
                    (false, '\\') => {
                        // An escaped character (`'\''` closes, escapes and reopens a quote).
                        chars.next();
                        out.push('_');
                    }
                    (_, '\'') => quoted = !quoted,
                    (false, c) => out.push(c),
                    (true, _) => {}
                }
            }
            out
        })
        .collect()
}

/// Checks what `rlrt run ... --slurm --dry-run` printed for an accepted value.
fn assert_script_is_safe(script: &str, dir: &Path, case: &str) {
    assert!(script.starts_with("#!/bin/bash\n"), "{case:?}:\n{script}");
    let file = dir.join("script.sh");
    std::fs::write(&file, script).unwrap();
    let parsed = std::process::Command::new("bash")
        .arg("-n")
        .arg(&file)
        .output()
        .expect("bash runs");
    assert!(
        parsed.status.success(),
        "bash -n refuses the script for {case:?}:\n{script}"
    );
    for line in unquoted_shell(script) {
        assert!(
            !line.contains("PWNED"),
            "an injected command outside quotes for {case:?}: {line:?}\n{script}"
        );
    }
}

#[test]
fn mutated_slurm_options_sweeps_and_out_never_reach_the_script_as_commands() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = root().join("scenarios/cartpole-random.ron");
    let scenario = scenario.to_str().unwrap();
    let out = dir.path().join("run dir");
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let surfaces: [(&str, &str); 7] = [
        ("--time", "12:00:00"),
        ("--mem", "8G"),
        ("--partition", "long"),
        ("--cpus-per-task", "2"),
        ("--sbatch-arg", "--account=proj42"),
        ("--out", out.to_str().unwrap()),
        ("--sweep", "stages.train.budget=Episodes(1),Episodes(2)"),
    ];
    let (mut accepted, mut refused) = (0, 0);
    for (option, base) in surfaces {
        for _ in 0..MUTANTS {
            let value = mutant(base, &mut rng);
            let case = format!("{option} {value}");
            let mut args = vec!["run", scenario, "--slurm", "--dry-run"];
            if option != "--out" {
                args.extend(["--out", out.to_str().unwrap()]);
            }
            let flag = format!("{option}={value}");
            args.push(&flag);
            let o = rlrt(&args);
            if user_outcome(&o, &case) == 0 {
                assert!(
                    !value.contains('\n') && !value.contains('\r'),
                    "a control character was accepted in {case:?}"
                );
                assert_script_is_safe(&text(&o).0, dir.path(), &case);
                accepted += 1;
            } else {
                refused += 1;
            }
        }
    }
    assert!(
        accepted > 0 && refused > 0,
        "{accepted} accepted, {refused} refused"
    );
    assert!(!out.exists(), "--dry-run created {}", out.display());
    assert!(!Path::new("PWNED").exists() && !dir.path().join("PWNED").exists());
}

#[test]
fn mutated_report_labels_are_refused_or_kept_free_of_control_characters() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    run_ok(&root().join("scenarios/cartpole-random.ron"), &run);
    let run = run.to_str().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED + 1);
    let (mut accepted, mut refused) = (0, 0);
    for i in 0..MUTANTS {
        let name = mutant("seed five", &mut rng);
        let out = dir.path().join(format!("report-{i}"));
        let label = format!("{run}={name}");
        let o = rlrt(&[
            "report",
            run,
            "--label",
            &label,
            "--out",
            out.to_str().unwrap(),
            "--no-strip",
        ]);
        if user_outcome(&o, &label) == 0 {
            assert!(
                !name.chars().any(char::is_control),
                "a control character was accepted in the label {name:?}"
            );
            let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
            assert!(
                summary.lines().all(|l| !l.starts_with(CANARY)),
                "the label {name:?} broke a line of summary.md:\n{summary}"
            );
            accepted += 1;
        } else {
            refused += 1;
        }
    }
    assert!(
        accepted > 0 && refused > 0,
        "{accepted} accepted, {refused} refused"
    );
}
