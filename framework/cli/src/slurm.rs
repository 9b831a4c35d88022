//! Slurm: the job-array batch script of a run, `sbatch` to submit it, `squeue` to ask how its
//! tasks stand.
//!
//! Array task k runs task k of the run directory (see [`crate::plan`]) with
//! `rlrt run --resume RUN_DIR --task k`: completed stages are kept, an unfinished one continues
//! from its checkpoint. Scripts are kept in `RUN_DIR/slurm/submit-<n>.sbatch`, one per
//! submission; `RUN_DIR/slurm/jobs.json` lists the submissions (job id, tasks) and the tasks'
//! output goes to `RUN_DIR/slurm/logs/<job id>_<task id>.log`.

use crate::plan::{Plan, Task};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The folder of a run directory that holds its Slurm scripts, submissions and logs.
pub const SLURM_DIR: &str = "slurm";
/// Seconds before the time limit at which Slurm sends SIGTERM (the task checkpoints and exits).
pub const SIGNAL_LEAD_S: u64 = 120;

/// The `--slurm` options of `rlrt run`.
#[derive(Args, Debug, Clone, Default)]
pub struct SlurmArgs {
    /// Submit the run to Slurm as a job array (one array task per repetition and sweep point)
    /// instead of running it here; the script is kept in RUN_DIR/slurm/.
    #[arg(long)]
    pub slurm: bool,
    /// Print the batch script without creating the run directory or submitting.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
    /// The partition (`sbatch --partition`; default: the cluster's default partition).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Time limit per task, in Slurm's format (`30`, `4:00:00`, `1-12:00:00`); default: the
    /// time estimate from earlier runs ×1.5 + 10 min, else the partition's limit.
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// CPUs per task (RLRT_THREADS is set to it); default 1.
    #[arg(long, requires = "slurm")]
    pub cpus_per_task: Option<u32>,
    /// Memory per task (`sbatch --mem`, e.g. `4G`); default: the peak memory of earlier array
    /// tasks of the scenario +25 % + 256 MiB, else the partition's default.
    #[arg(long, requires = "slurm")]
    pub mem: Option<String>,
    /// Another `#SBATCH` option, e.g. `--sbatch-arg=--account=proj42`. Repeatable.
    #[arg(
        long = "sbatch-arg",
        value_name = "ARG",
        requires = "slurm",
        allow_hyphen_values = true
    )]
    pub sbatch_args: Vec<String>,
}

/// A default with where it came from.
#[derive(Debug, Clone)]
pub struct Measured {
    /// The `#SBATCH` value.
    pub value: String,
    /// Why, for the script's comment.
    pub why: String,
}

/// What the script is made of.
pub struct ScriptInput<'a> {
    /// The run's layout.
    pub plan: &'a Plan,
    /// The tasks this submission runs.
    pub tasks: &'a [Task],
    /// The scenario's name.
    pub name: &'a str,
    /// The `rlrt` executable (absolute).
    pub exe: PathBuf,
    /// The artifact cache (absolute).
    pub cache: PathBuf,
    /// Plugin directories (absolute).
    pub plugin_path: Vec<PathBuf>,
    /// The directory tasks start in.
    pub cwd: PathBuf,
    /// The user's options.
    pub args: &'a SlurmArgs,
    /// Memory default from earlier tasks, when known.
    pub mem: Option<Measured>,
    /// Time default from the estimate, when known.
    pub time: Option<Measured>,
    /// Tasks recompute their stages (`--fresh`).
    pub fresh: bool,
}

/// `path` as one `#SBATCH` option value: as it is when it holds only characters that need no
/// quoting, else in single quotes (sbatch reads `#SBATCH` lines with shell-like quoting).
fn sbatch_value(path: &Path) -> String {
    let s = path.display().to_string();
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        s
    } else {
        shell_quote(&s)
    }
}

/// `s` in single quotes for a POSIX shell, each `'` in it written `'\''`: nothing inside is
/// expanded or split.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Refuses a value that holds a control character (a newline would end the script line it is
/// written into and start another): `what` names the option or the source of the value.
pub fn refuse_control(what: &str, value: &str, fix: &str) -> Result<()> {
    if let Some(c) = value.chars().find(|c| c.is_control()) {
        bail!(
            "{what} {value:?} holds the control character {:?} (U+{:04X}); rlrt refuses control characters in what it writes into run directories, logs and Slurm scripts (in a script, a newline would start a command of its own): {fix}",
            c,
            c as u32
        )
    }
    Ok(())
}

/// A path that goes into the script: valid UTF-8 and free of control characters.
pub fn check_path(what: &str, path: &Path, fix: &str) -> Result<()> {
    let Some(s) = path.to_str() else {
        bail!(
            "{what} {:?} is not valid UTF-8, so it cannot be written into the Slurm script exactly: {fix}",
            path.display().to_string()
        )
    };
    refuse_control(what, s, fix)
}

/// Slurm's time limit grammar: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`, or
/// `UNLIMITED` / `INFINITE`; every field a number.
pub fn is_slurm_time(v: &str) -> bool {
    if v.eq_ignore_ascii_case("UNLIMITED") || v.eq_ignore_ascii_case("INFINITE") {
        return true;
    }
    let number = |f: &str| !f.is_empty() && f.len() <= 9 && f.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match v.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, v),
    };
    if days.is_some_and(|d| !number(d)) {
        return false;
    }
    let fields: Vec<&str> = rest.split(':').collect();
    if !fields.iter().all(|f| number(f)) {
        return false;
    }
    // With days: D-HH, D-HH:MM, D-HH:MM:SS; without: MM, MM:SS, HH:MM:SS.
    (1..=3).contains(&fields.len())
}

/// Slurm's memory grammar for `--mem`: a whole number with an optional unit `K`, `M`, `G` or `T`
/// (megabytes without one).
pub fn is_slurm_mem(v: &str) -> bool {
    let digits = v
        .strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't'])
        .unwrap_or(v);
    !digits.is_empty() && digits.len() <= 15 && digits.bytes().all(|b| b.is_ascii_digit())
}

/// A partition name (or a comma-separated list of them): letters, digits, `_`, `-`, `.`.
pub fn is_partition(v: &str) -> bool {
    v.split(',').all(|p| {
        !p.is_empty()
            && p.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b))
    })
}

/// The `#SBATCH` options rlrt writes itself, which an `--sbatch-arg` may not replace.
const OWN_OPTIONS: [&str; 3] = ["--array", "--chdir", "--output"];

/// Checks one `--sbatch-arg`: a single `--flag` or `--flag=value` token, the flag made of
/// letters, digits and `-`, the value of characters that neither sbatch nor a shell reads as
/// anything but themselves.
pub fn check_sbatch_arg(a: &str) -> Result<()> {
    let fix = "give one long option per --sbatch-arg, as `--sbatch-arg=--account=proj42` (no spaces, quotes, `$`, `;`, backticks or `#`)";
    refuse_control("--sbatch-arg", a, fix)?;
    let (flag, value) = match a.split_once('=') {
        Some((f, v)) => (f, Some(v)),
        None => (a, None),
    };
    let name = flag.strip_prefix("--").unwrap_or("");
    let flag_ok = !name.is_empty()
        && !name.starts_with('-')
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-');
    if !flag_ok {
        bail!("--sbatch-arg {a:?}: `{flag}` is not a long sbatch option (`--name`); {fix}")
    }
    if let Some(v) = value {
        if let Some(c) = v
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || "_.,:=@%+/-[]&|!*^~()".contains(*c)))
        {
            bail!("--sbatch-arg {a:?}: the value holds {c:?}, which sbatch or the shell would read as more than a character; {fix}")
        }
        if v.is_empty() {
            bail!("--sbatch-arg {a:?}: the value after `=` is empty; {fix}")
        }
    }
    if OWN_OPTIONS.contains(&flag) {
        bail!(
            "--sbatch-arg {a:?}: rlrt writes `{flag}` itself (the array task ids, the start folder and the logs depend on it); leave it out"
        )
    }
    Ok(())
}

impl SlurmArgs {
    /// Checks every value the user gave for the script against Slurm's grammar (and refuses
    /// control characters), so nothing of them is ever read as a command.
    pub fn validate(&self) -> Result<()> {
        if let Some(p) = &self.partition {
            refuse_control(
                "--partition",
                p,
                "give the partition's name, e.g. --partition debug",
            )?;
            if !is_partition(p) {
                bail!("--partition {p:?} is not a partition name: letters, digits, `_`, `-` and `.` (several joined by `,`), e.g. --partition debug (`sinfo -s` lists them)")
            }
        }
        if let Some(t) = &self.time {
            let fix = "give minutes (`30`), `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS` or `UNLIMITED`, e.g. --time 4:00:00";
            refuse_control("--time", t, fix)?;
            if !is_slurm_time(t) {
                bail!("--time {t:?} is not a Slurm time limit: {fix}")
            }
        }
        if let Some(m) = &self.mem {
            let fix = "give a whole number with an optional unit K, M, G or T, e.g. --mem 4G";
            refuse_control("--mem", m, fix)?;
            if !is_slurm_mem(m) {
                bail!("--mem {m:?} is not a Slurm memory size: {fix}")
            }
        }
        if self.cpus_per_task == Some(0) {
            bail!("--cpus-per-task 0: a task needs at least one CPU; give a positive number, e.g. --cpus-per-task 4")
        }
        for a in &self.sbatch_args {
            check_sbatch_arg(a)?;
        }
        Ok(())
    }
}

/// Checks everything [`script`] writes that did not come from rlrt itself: the user's options,
/// the scenario's name, the task labels and every path.
fn check_input(s: &ScriptInput<'_>) -> Result<()> {
    s.args.validate()?;
    refuse_control(
        "the scenario name",
        s.name,
        "rename the scenario (`name:` in the file, or the file itself)",
    )?;
    let paths = [
        (
            "the run directory",
            s.plan.dir.as_path(),
            "choose another --out",
        ),
        (
            "the rlrt executable",
            s.exe.as_path(),
            "install rlrt at a plain path",
        ),
        (
            "the artifact cache (RLRT_CACHE)",
            s.cache.as_path(),
            "set RLRT_CACHE to a plain path",
        ),
        (
            "the working directory",
            s.cwd.as_path(),
            "start rlrt from another folder",
        ),
    ];
    for (what, p, fix) in paths {
        check_path(what, p, fix)?;
    }
    for p in &s.plugin_path {
        check_path("the plugin folder", p, "move the plugin to a plain path")?;
    }
    for t in s.tasks {
        refuse_control(
            "the task label",
            &t.label,
            "sweep values may not hold control characters",
        )?;
    }
    Ok(())
}

/// `0-2,5,7-9` for the given task ids.
pub fn array_spec(ids: &[usize]) -> String {
    let mut ids = ids.to_vec();
    ids.sort_unstable();
    ids.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            ids[i].to_string()
        } else {
            format!("{}-{}", ids[i], ids[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// Seconds as a Slurm time limit, rounded up to whole minutes: `D-HH:MM:00`.
pub fn slurm_time(seconds: f64) -> String {
    let minutes = (seconds / 60.0).ceil().max(1.0) as u64;
    let (d, h, m) = (minutes / 1440, minutes / 60 % 24, minutes % 60);
    format!("{d}-{h:02}:{m:02}:00")
}

/// The batch script. Every value in it is checked first ([`SlurmArgs::validate`], and no control
/// characters anywhere); paths in `#SBATCH` lines are quoted as sbatch reads them, everything
/// on a shell line in single quotes.
pub fn script(s: &ScriptInput<'_>) -> Result<String> {
    check_input(s)?;
    let dir = &s.plan.dir;
    let logs = dir.join(SLURM_DIR).join("logs");
    let mut out = String::from("#!/bin/bash\n");
    out += &format!(
        "# rlrt: scenario `{}`, {} array task(s) of {} ({} point(s) x {} repetition(s)), run directory\n#   {}\n",
        s.name,
        s.tasks.len(),
        s.plan.points() * s.plan.reps as usize,
        s.plan.points(),
        s.plan.reps,
        dir.display()
    );
    out +=
        "# Each array task runs one repetition: `rlrt run --resume RUN_DIR --task ID` keeps the\n\
            # stages it finds completed and continues an unfinished one from its checkpoint.\n\
            # Watch them with `rlrt status RUN_DIR`; resubmit the unfinished ones with\n\
            # `rlrt run --resume RUN_DIR --slurm`.\n";
    out += &format!(
        "#SBATCH --job-name={}\n",
        sbatch_value(Path::new(&format!("rlrt-{}", s.name)))
    );
    out += &format!(
        "#SBATCH --array={}\n",
        array_spec(&s.tasks.iter().map(|t| t.id).collect::<Vec<_>>())
    );
    out += &format!("#SBATCH --chdir={}\n", sbatch_value(&s.cwd));
    out += &format!(
        "#SBATCH --output={}\n",
        sbatch_value(&logs.join("%A_%a.log"))
    );
    out += "#SBATCH --open-mode=append\n";
    if let Some(p) = &s.args.partition {
        out += &format!("#SBATCH --partition={p}\n");
    }
    out += &format!(
        "#SBATCH --cpus-per-task={}\n",
        s.args.cpus_per_task.unwrap_or(1)
    );
    match (&s.args.mem, &s.mem) {
        (Some(m), _) => out += &format!("#SBATCH --mem={m}\n"),
        (None, Some(d)) => out += &format!("# memory: {}\n#SBATCH --mem={}\n", d.why, d.value),
        (None, None) => {
            out += "# memory: no earlier array task of this scenario recorded its peak; the partition's default applies (set --mem)\n"
        }
    }
    match (&s.args.time, &s.time) {
        (Some(t), _) => out += &format!("#SBATCH --time={t}\n"),
        (None, Some(d)) => out += &format!("# time: {}\n#SBATCH --time={}\n", d.why, d.value),
        (None, None) => {
            out += "# time: no earlier run measured this scenario's stages; the partition's limit applies (set --time)\n"
        }
    }
    out += &format!(
        "# SIGTERM {SIGNAL_LEAD_S} s before the time limit: the task checkpoints and exits; --requeue lets a\n\
         # preempted task go back in the queue and continue from its checkpoint.\n\
         #SBATCH --signal=B:TERM@{SIGNAL_LEAD_S}\n#SBATCH --requeue\n"
    );
    for a in &s.args.sbatch_args {
        out += &format!("#SBATCH {a}\n");
    }
    out += "#\n# task  label  (seed)\n";
    for t in s.tasks {
        out += &format!("#   {:>3}  {}  ({})\n", t.id, t.label, t.seed);
    }
    out += "\nset -euo pipefail\n";
    out += "export RLRT_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n";
    out += &format!(
        "export RLRT_CACHE={}\n",
        shell_quote(&s.cache.display().to_string())
    );
    if !s.plugin_path.is_empty() {
        let joined = std::env::join_paths(&s.plugin_path)
            .map(PathBuf::from)
            .unwrap_or_default();
        out += &format!(
            "export RLRT_PLUGIN_PATH={}\n",
            shell_quote(&joined.display().to_string())
        );
    }
    out += &format!(
        "exec {} run --resume {} --task \"$SLURM_ARRAY_TASK_ID\"{}\n",
        shell_quote(&s.exe.display().to_string()),
        shell_quote(&dir.display().to_string()),
        if s.fresh { " --fresh" } else { "" }
    );
    Ok(out)
}

/// One `sbatch` of a run directory.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Submission {
    /// The array job's id.
    pub job_id: String,
    /// The task ids it runs.
    pub tasks: Vec<usize>,
    /// The script, relative to the run directory.
    pub script: String,
    /// When (RFC 3339, UTC).
    pub submitted: String,
}

fn jobs_file(run_dir: &Path) -> PathBuf {
    run_dir.join(SLURM_DIR).join("jobs.json")
}

/// The run directory's submissions, oldest first (none when it was never submitted).
pub fn submissions(run_dir: &Path) -> Result<Vec<Submission>> {
    let path = jobs_file(run_dir);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{} is damaged", path.display()))
}

/// Writes the script as the next `submit-<n>.sbatch` of the run directory, submits it with
/// `sbatch`, and records the submission; returns it.
pub fn submit(run_dir: &Path, text: &str, tasks: &[usize]) -> Result<Submission> {
    let slurm = run_dir.join(SLURM_DIR);
    std::fs::create_dir_all(slurm.join("logs"))
        .with_context(|| format!("creating {}", slurm.display()))?;
    let mut subs = submissions(run_dir)?;
    let name = format!("submit-{}.sbatch", subs.len() + 1);
    let path = slurm.join(&name);
    rlrt_host::rundir::write_atomic(&path, text.as_bytes())?;
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .map_err(|e| {
            anyhow::anyhow!(
                "running sbatch: {e}. --slurm needs Slurm's `sbatch` on PATH (run on a login node of the cluster; \
                 tests/slurm-up.sh starts a single-node Slurm on this machine). The script is kept at {}",
                path.display()
            )
        })?;
    if !out.status.success() {
        bail!(
            "sbatch refused {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let job_id = stdout
        .trim()
        .split(';')
        .next()
        .filter(|id| !id.is_empty() && id.chars().all(|c| c.is_ascii_digit()))
        .with_context(|| format!("sbatch printed `{}`, not a job id", stdout.trim()))?
        .to_string();
    let sub = Submission {
        job_id,
        tasks: tasks.to_vec(),
        script: format!("{SLURM_DIR}/{name}"),
        submitted: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
    };
    subs.push(sub.clone());
    rlrt_host::rundir::write_atomic(&jobs_file(run_dir), &serde_json::to_vec_pretty(&subs)?)?;
    Ok(sub)
}

/// Slurm's state of every array task it knows (`squeue`), by `<job id>_<task id>`: `PENDING`,
/// `RUNNING`, `COMPLETING`, and for a few minutes after the end `COMPLETED`, `FAILED`, … .
pub fn queue() -> Result<std::collections::HashMap<String, String>> {
    let out = Command::new("squeue")
        .args(["-h", "-r", "-o", "%i|%T"])
        .output()
        .context("running squeue (is Slurm on PATH?)")?;
    if !out.status.success() {
        bail!(
            "squeue failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_once('|'))
        .map(|(id, state)| (id.trim().to_string(), state.trim().to_string()))
        .collect())
}

/// True for the `squeue` states of a task that has not ended.
pub fn is_live(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "CONFIGURING"
            | "RUNNING"
            | "COMPLETING"
            | "REQUEUED"
            | "RESIZING"
            | "SUSPENDED"
    )
}

/// The latest submission that ran task `id`, with its array task id `<job>_<id>`.
pub fn latest_job(subs: &[Submission], id: usize) -> Option<String> {
    subs.iter()
        .rev()
        .find(|s| s.tasks.contains(&id))
        .map(|s| format!("{}_{id}", s.job_id))
}

/// The log of array task `job` (`<job id>_<task id>`).
pub fn log_path(run_dir: &Path, job: &str) -> PathBuf {
    run_dir
        .join(SLURM_DIR)
        .join("logs")
        .join(format!("{job}.log"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_and_times_read_as_slurm_reads_them() {
        assert_eq!(array_spec(&[0, 1, 2, 5, 7, 8, 9]), "0-2,5,7-9");
        assert_eq!(array_spec(&[3]), "3");
        assert_eq!(slurm_time(59.0), "0-00:01:00");
        assert_eq!(slurm_time(36.0 * 3600.0 + 1.0), "1-12:01:00");
    }

    #[test]
    fn paths_with_spaces_are_quoted() {
        assert_eq!(sbatch_value(Path::new("/a/b-c")), "/a/b-c");
        assert_eq!(sbatch_value(Path::new("/a b/it's")), r"'/a b/it'\''s'");
        assert_eq!(shell_quote("/a/b-c"), "'/a/b-c'");
        assert_eq!(shell_quote("$(x)`y`"), "'$(x)`y`'");
    }

    #[test]
    fn slurm_times_memory_and_partitions_follow_slurms_grammar() {
        for t in [
            "30",
            "30:00",
            "4:00:00",
            "1-12",
            "1-12:30",
            "1-12:30:00",
            "UNLIMITED",
            "infinite",
        ] {
            assert!(is_slurm_time(t), "{t}");
        }
        for t in [
            "",
            "1:2:3:4",
            "1-",
            "-5",
            "1-2:3:4:5",
            "4h",
            "1:00;x",
            "1:00\nx",
            "$(x)",
        ] {
            assert!(!is_slurm_time(t), "{t}");
        }
        for m in ["4G", "4096", "512M", "1t", "0"] {
            assert!(is_slurm_mem(m), "{m}");
        }
        for m in ["", "G", "4GB", "4.5G", "4G;x", "-1"] {
            assert!(!is_slurm_mem(m), "{m}");
        }
        assert!(is_partition("debug") && is_partition("gpu_a100,long-1.x"));
        assert!(!is_partition("a b") && !is_partition("a,") && !is_partition("a'b"));
    }

    #[test]
    fn sbatch_args_are_one_long_option_each() {
        for a in [
            "--account=proj42",
            "--exclusive",
            "--gres=gpu:2",
            "--mail-user=a@b.c",
            "--nodelist=n[1-4]",
        ] {
            check_sbatch_arg(a).unwrap();
        }
        for (a, needle) in [
            ("-A proj", "not a long sbatch option"),
            ("--account=a b", "the value holds ' '"),
            ("--account=$(id)", "the value holds '$'"),
            ("--account=`id`", "the value holds '`'"),
            ("--account=a;b", "the value holds ';'"),
            ("--account='x'", "the value holds '\\''"),
            ("--account=x\nid", "control character"),
            ("--array=0-9", "rlrt writes `--array` itself"),
        ] {
            let e = check_sbatch_arg(a).unwrap_err().to_string();
            assert!(e.contains(needle), "{a}: {e}");
        }
    }
}
