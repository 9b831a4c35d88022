//! Whether the two sides of a paired comparison drew the same random streams (common random
//! numbers): then the per-seed difference measures what differs between the stages, not two
//! draws of network initialisation, exploration and tracks.
//!
//! A stage's streams come from its repetition's seed and its stage index, or, with
//! `seed_from: Some("<stage>")` in its entry, from the index of the stage it names. Two stages
//! of repetitions with the same seed share streams when those stream indices are equal and their
//! `run.ron`s are equal apart from the two stages themselves and the scenario's `name`, `seed`,
//! `repetitions` and `plugins` — e.g. the points of an ω `--sweep` (same stage index, runs that
//! differ only in that stage's settings), or a `dqn` stage with `seed_from: Some("lpsa")` in the
//! run that holds `lpsa`. A missing or unreadable `seed_from` reads as none.

use crate::config;
use crate::data::StageRun;
use serde::Serialize;

/// Whether a comparison's pairs share streams, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Streams {
    /// `true` when every pair shares its random streams.
    pub shared: bool,
    /// Why, in words.
    pub reason: String,
}

/// The stream index of `run`'s stage: the index of the stage its `seed_from` names, else its
/// own; an error in words when `seed_from` names no stage of its `run.ron`.
fn stream_index(run: &StageRun) -> Result<Option<usize>, String> {
    let p = &run.provenance;
    match (&p.seed_from, &p.scenario_config) {
        (Some(name), Some(scenario)) => config::stage(scenario, name)
            .map(|(i, _)| Some(i))
            .ok_or_else(|| {
                format!(
                    "`{}` has seed_from: \"{name}\", which is not a stage of its run.ron",
                    run.stage
                )
            }),
        _ => Ok(p.stage_index),
    }
}

/// Whether the stage runs `a` and `b` (one repetition of each side, with the same seed) share
/// their random streams.
pub fn streams(a: &StageRun, b: &StageRun, paired: bool) -> Streams {
    let no = |reason: String| Streams {
        shared: false,
        reason,
    };
    if !paired {
        return no("not paired by seed".into());
    }
    let (ia, ib) = match (stream_index(a), stream_index(b)) {
        (Ok(Some(ia)), Ok(Some(ib))) => (ia, ib),
        (Err(e), _) | (_, Err(e)) => return no(e),
        _ => return no("a stage is not in its run.ron".into()),
    };
    let (Some(sa), Some(sb)) = (&a.provenance.scenario_config, &b.provenance.scenario_config)
    else {
        return no("a run.ron could not be read".into());
    };
    let (own_a, own_b) = (
        a.provenance.stage_index.unwrap_or(ia),
        b.provenance.stage_index.unwrap_or(ib),
    );
    if ia != ib {
        return no(format!(
            "different stage indices ({own_a} and {own_b}) and neither draws the other's streams (no seed_from)"
        ));
    }
    let mut blank = vec![own_a, own_b];
    blank.dedup();
    let strip = |s: &serde_json::Value| {
        let mut c = config::stream_context(s, &blank);
        if let Some(m) = c.as_object_mut() {
            m.remove("plugins");
        }
        c
    };
    if let Some(d) = config::first_difference(&strip(sa), &strip(sb), "") {
        return no(format!(
            "the runs differ outside the compared stages (first difference: {d})"
        ));
    }
    let how = match (&a.provenance.seed_from, &b.provenance.seed_from) {
        (None, Some(from)) => format!("`{}` draws `{from}`'s streams (seed_from)", b.stage),
        (Some(from), None) => format!("`{}` draws `{from}`'s streams (seed_from)", a.stage),
        (Some(x), Some(_)) => format!("both draw `{x}`'s streams (seed_from)"),
        (None, None) => {
            let diff = a
                .provenance
                .stage_config
                .as_ref()
                .zip(b.provenance.stage_config.as_ref())
                .and_then(|(x, y)| config::first_difference(x, y, &format!("stages[{own_a}]")));
            match diff {
                Some(d) => {
                    format!("same stage index {own_a} of runs that differ only in that stage ({d})")
                }
                None => format!("same stage index {own_a} of runs with equal settings"),
            }
        }
    };
    Streams {
        shared: true,
        reason: how,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Provenance;

    const RUN: &str = r#"(name: "f4", seed: 0, env: CarRacing(),
        stages: [
            Collect(name: "frames", steps: 100),
            Train(name: "lpsa", agent: Dqn(warmup_steps: 10), shaper: Lpsa(omega: 0.0025)),
            Train(name: "dqn", agent: Dqn(warmup_steps: 10)SEED),
        ])"#;

    fn run(text: &str, stage: &str) -> StageRun {
        let scenario = config::parse(text).unwrap();
        let (i, s) = config::stage(&scenario, stage).unwrap();
        StageRun {
            stage: stage.into(),
            dir: "d".into(),
            episodes: vec![],
            evals: vec![],
            shaping_log: None,
            provenance: Provenance {
                stage_index: Some(i),
                seed_from: config::seed_from(s),
                stage_config: Some(s.clone()),
                scenario_config: Some(scenario.clone()),
                ..Provenance::default()
            },
            fingerprint: 0,
        }
    }

    #[test]
    fn shared_streams_by_the_rules() {
        let plain = RUN.replace("SEED", "");
        let s = streams(&run(&plain, "lpsa"), &run(&plain, "dqn"), true);
        assert!(
            !s.shared && s.reason.contains("different stage indices (1 and 2)"),
            "{s:?}"
        );
        let keyed = RUN.replace("SEED", ", seed_from: Some(\"lpsa\")");
        let s = streams(&run(&keyed, "lpsa"), &run(&keyed, "dqn"), true);
        assert!(
            s.shared && s.reason.contains("`dqn` draws `lpsa`'s streams"),
            "{s:?}"
        );
        assert!(!streams(&run(&keyed, "lpsa"), &run(&keyed, "dqn"), false).shared);
        // Sweep points: the same stage of runs that differ only in its omega.
        let other = plain
            .replace("omega: 0.0025", "omega: 0")
            .replace("\"f4\"", "\"f4b\"");
        let s = streams(&run(&plain, "lpsa"), &run(&other, "lpsa"), true);
        assert!(
            s.shared && s.reason.contains("stages[1].shaper.omega: 0.0025 vs 0"),
            "{s:?}"
        );
        // Another Collect stage upstream: not shared.
        let upstream = plain.replace("steps: 100", "steps: 200");
        let s = streams(&run(&plain, "lpsa"), &run(&upstream, "lpsa"), true);
        assert!(
            !s.shared && s.reason.contains("stages[0].steps: 100 vs 200"),
            "{s:?}"
        );
        let bad = RUN.replace("SEED", ", seed_from: \"nope\"");
        let s = streams(&run(&bad, "lpsa"), &run(&bad, "dqn"), true);
        assert!(!s.shared && s.reason.contains("not a stage"), "{s:?}");
    }
}
