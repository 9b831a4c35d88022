//! What the types of a parsed [`Scenario`] cannot express: a plain run name, plain and unique
//! stage names, references to earlier stages of the right kind, positive budgets, `seed_from`
//! and `shared` that fit the stages they name.

use super::{Budget, CollectPolicy, CollectStage, Scenario, Stage, TrainStage};
use rlrt_core::StageKind;
use std::collections::HashMap;

/// Where in a scenario a problem found after parsing is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum At {
    /// A top-level field (the scenario's opening when it is not written out).
    Field(&'static str),
    /// The stage with this index.
    Stage(usize),
}

/// A problem found after parsing, and where it is.
#[derive(Debug)]
pub(super) struct Problem {
    /// What is wrong, for the user.
    pub(super) message: String,
    at: At,
}

impl Problem {
    /// A problem at `at`.
    fn new(at: At, message: impl Into<String>) -> Problem {
        Problem {
            message: message.into(),
            at,
        }
    }

    /// The byte offset of the problem in `text`.
    pub(super) fn offset(&self, text: &str) -> usize {
        let Some(layout) = crate::overrides::layout(text) else {
            return 0;
        };
        let field = |name: &str| {
            layout
                .fields
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, at)| *at)
        };
        match self.at {
            At::Field(name) => field(name).unwrap_or(layout.root),
            At::Stage(i) => layout
                .stages
                .get(i)
                .copied()
                .or_else(|| field("stages"))
                .unwrap_or(layout.root),
        }
    }
}

impl Scenario {
    /// Checks what the types cannot: unique stage names, references to earlier stages (of the
    /// right kind: `Fit.data` a `Collect` stage, `WallTimeOf` a `Train` stage, and every stage a
    /// component names through [`rlrt_core::Validate::stage_refs`]), positive budgets.
    pub(super) fn check(&self) -> Result<(), Problem> {
        self.check_fields()?;
        let mut seen: HashMap<&str, StageKind> = HashMap::new();
        for (index, stage) in self.stages.iter().enumerate() {
            StageCheck {
                scenario: self,
                index,
                stage,
                seen: &seen,
            }
            .check()?;
            seen.insert(stage.name(), stage.kind());
        }
        Ok(())
    }

    /// The top-level fields: a plain `name`, at least one stage, at least one repetition, and
    /// a seed for every repetition.
    fn check_fields(&self) -> Result<(), Problem> {
        if let Some(name) = &self.name {
            if name.is_empty()
                || name.contains(['/', '\\'])
                || name.starts_with('.')
                || name.chars().any(char::is_control)
            {
                return Err(Problem::new(At::Field("name"), format!(
                    "`name: {name:?}` must be a plain directory name (no `/`, `\\`, leading `.`): run directories are named after it"
                )));
            }
        }
        if self.stages.is_empty() {
            return Err(Problem::new(At::Field("stages"), "`stages` is empty: add at least one stage, e.g. `Train(name: \"train\", agent: ..., budget: Episodes(10))`"));
        }
        if self.repetitions == 0 {
            return Err(Problem::new(
                At::Field("repetitions"),
                "`repetitions` must be at least 1",
            ));
        }
        self.check_seeds()
            .map_err(|m| Problem::new(At::Field("seed"), m))
    }

    /// The stage references of every component of `stage`, with the component's name.
    fn stage_refs(&self, stage: &Stage) -> Vec<(&'static str, Vec<rlrt_core::StageRef>)> {
        let mut out = Vec::new();
        let env = match stage {
            Stage::Train(t) => &t.env,
            Stage::Collect(c) => &c.env,
            Stage::Fit(_) => &None,
        };
        if !matches!(stage, Stage::Fit(_)) {
            let e = self.env_of(env);
            out.push((e.name, e.stage_refs()));
        }
        match stage {
            Stage::Train(t) => {
                out.extend(t.view.iter().map(|w| (w.name, w.stage_refs())));
                out.push((t.agent.name, t.agent.stage_refs()));
                out.extend(t.shaper.iter().map(|s| (s.name, s.stage_refs())));
            }
            Stage::Collect(c) => out.extend(c.view.iter().map(|w| (w.name, w.stage_refs()))),
            Stage::Fit(f) => out.push((f.model.name, f.model.stage_refs())),
        }
        out
    }
}

/// One stage being checked, with the stages before it.
struct StageCheck<'a> {
    /// The whole scenario.
    scenario: &'a Scenario,
    /// The stage's index in `scenario.stages`.
    index: usize,
    /// The stage.
    stage: &'a Stage,
    /// The kind of every stage before this one, by name.
    seen: &'a HashMap<&'a str, StageKind>,
}

impl<'a> StageCheck<'a> {
    /// Every check of the stage, in the order their problems are reported: the first one found
    /// is the error.
    fn check(&self) -> Result<(), Problem> {
        self.check_name()?;
        self.check_component_refs()?;
        match self.stage {
            Stage::Fit(fit) => self.refer("`data`".into(), &fit.data, StageKind::Collect)?,
            Stage::Collect(c) => self.check_collect(c)?,
            Stage::Train(t) => self.check_train(t)?,
        }
        self.check_seed_from()?;
        self.check_shared()
    }

    /// The stage's name.
    fn name(&self) -> &'a str {
        self.stage.name()
    }

    /// The error `message` at this stage.
    fn fail(&self, message: String) -> Result<(), Problem> {
        Err(Problem::new(At::Stage(self.index), message))
    }

    /// The stage's name is a non-empty plain directory name without control characters, and
    /// no earlier stage has it.
    fn check_name(&self) -> Result<(), Problem> {
        let name = self.name();
        if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
            return self.fail(format!(
                "stage name `{name}` must be a non-empty plain directory name"
            ));
        }
        if let Some(c) = name.chars().find(|c| c.is_control()) {
            return self.fail(format!(
                "stage name {name:?} holds the control character {c:?}: stage names name folders and lines of logs and scripts; write it without control characters"
            ));
        }
        if self.seen.contains_key(name) {
            return self.fail(format!(
                "two stages are named `{name}`: stage names must be unique"
            ));
        }
        Ok(())
    }

    /// `target`, which the stage's `what` names, is an earlier stage of kind `kind`.
    fn refer(&self, what: String, target: &str, kind: StageKind) -> Result<(), Problem> {
        let name = self.name();
        match self.seen.get(target) {
            Some(k) if *k == kind => Ok(()),
            Some(k) => self.fail(format!(
                "stage `{name}`: {what} must name a {} stage; `{target}` is a {} stage",
                kind.label(),
                k.label()
            )),
            None => {
                let stages = &self.scenario.stages;
                let later = stages[self.index..].iter().any(|s| s.name() == target);
                let earlier: Vec<String> = stages[..self.index]
                    .iter()
                    .filter(|s| s.kind() == kind)
                    .map(|s| format!("`{}`", s.name()))
                    .collect();
                self.fail(format!(
                    "stage `{name}`: {what} must name an earlier {} stage; `{target}` is {}{}",
                    kind.label(),
                    if later {
                        "a later stage (stages run in order)"
                    } else {
                        "no stage of this scenario"
                    },
                    if earlier.is_empty() {
                        format!(" (there is no earlier {} stage)", kind.label())
                    } else {
                        format!(" (earlier {} stages: {})", kind.label(), earlier.join(", "))
                    }
                ))
            }
        }
    }

    /// Every stage the stage's components name (through [`rlrt_core::Validate::stage_refs`])
    /// is an earlier stage of the kind they ask for.
    fn check_component_refs(&self) -> Result<(), Problem> {
        for (component, refs) in self.scenario.stage_refs(self.stage) {
            for r in refs {
                self.refer(
                    format!("`{component}` field `{}`", r.field),
                    &r.stage,
                    r.kind,
                )?;
            }
        }
        Ok(())
    }

    /// A `Collect` stage records at least one step on at least one worker, and a `Sticky`
    /// policy holds actions for at least one step on average.
    fn check_collect(&self, c: &CollectStage) -> Result<(), Problem> {
        let name = self.name();
        if c.steps == 0 {
            return self.fail(format!("stage `{name}`: `steps` must be at least 1"));
        }
        if c.workers == Some(0) {
            return self.fail(format!(
                "stage `{name}`: `workers` must be at least 1 (1 records one episode at a time); leave it out for one worker per thread of the run (RLRT_THREADS)"
            ));
        }
        if let CollectPolicy::Sticky { mean_hold } = c.policy {
            if !(mean_hold.is_finite() && mean_hold >= 1.0) {
                return self.fail(format!(
                    "stage `{name}`: Sticky(mean_hold: {mean_hold}) must be a number of steps, at least 1"
                ));
            }
        }
        Ok(())
    }

    /// A `Train` stage has a positive budget, evaluates at least one episode if it evaluates,
    /// and a `WallTimeOf` budget names an earlier `Train` stage.
    fn check_train(&self, t: &TrainStage) -> Result<(), Problem> {
        let name = self.name();
        match &t.budget {
            Budget::Episodes(0) | Budget::Steps(0) => {
                self.fail(format!("stage `{name}`: the budget must be positive"))
            }
            _ if t.eval.as_ref().is_some_and(|e| e.episodes == 0) => self.fail(format!(
                "stage `{name}`: Eval(episodes: 0) evaluates nothing; use at least 1, or leave `eval` out"
            )),
            Budget::WallTime(s) if !(s.is_finite() && *s > 0.0) => self.fail(format!(
                "stage `{name}`: WallTime must be a positive number of seconds, got {s}"
            )),
            Budget::WallTimeOf(other) => {
                self.refer(format!("WallTimeOf(\"{other}\")"), other, StageKind::Train)
            }
            _ => Ok(()),
        }
    }

    /// `seed_from` names another stage of the same kind, one that draws its own streams.
    fn check_seed_from(&self) -> Result<(), Problem> {
        let Some(source) = self.stage.seed_from() else {
            return Ok(());
        };
        let (name, stages) = (self.name(), &self.scenario.stages);
        match stages.iter().find(|s| s.name() == source) {
            None => self.fail(format!(
                "stage `{name}`: `seed_from: \"{source}\"` names no stage of this scenario (stages: {})",
                stages.iter().map(|s| format!("`{}`", s.name())).collect::<Vec<_>>().join(", ")
            )),
            Some(s) if s.name() == name => self.fail(format!(
                "stage `{name}`: `seed_from` names the stage itself; leave it out to use the stage's own streams"
            )),
            Some(s) if s.kind() != self.stage.kind() => self.fail(format!(
                "stage `{name}`: `seed_from: \"{source}\"` must name another {} stage; `{source}` is a {} stage",
                self.stage.kind().label(),
                s.kind().label()
            )),
            Some(s) if s.seed_from().is_some() => self.fail(format!(
                "stage `{name}`: `seed_from: \"{source}\"` names a stage that itself draws the streams of `{}`: name `{}` directly",
                s.seed_from().unwrap_or_default(),
                s.seed_from().unwrap_or_default()
            )),
            Some(_) => Ok(()),
        }
    }

    /// A `shared: true` stage reads only shared stages.
    fn check_shared(&self) -> Result<(), Problem> {
        if !self.stage.shared() {
            return Ok(());
        }
        let reads = self.reads();
        if let Some(r) = reads.iter().find(|r| {
            self.scenario
                .stages
                .iter()
                .any(|s| s.name() == r.as_str() && !s.shared())
        }) {
            return self.fail(format!(
                "stage `{name}` is `shared: true` but reads stage `{r}`, which differs between repetitions: add `shared: true` to `{r}` too, or remove it here",
                name = self.name()
            ));
        }
        Ok(())
    }

    /// The names of the stages this stage reads: those its components name, a `Fit` stage's
    /// `data`, a `WallTimeOf` budget's stage.
    fn reads(&self) -> Vec<String> {
        let mut reads: Vec<String> = self
            .scenario
            .stage_refs(self.stage)
            .into_iter()
            .flat_map(|(_, refs)| refs.into_iter().map(|r| r.stage))
            .collect();
        match self.stage {
            Stage::Fit(f) => reads.push(f.data.clone()),
            Stage::Train(t) => {
                if let Budget::WallTimeOf(other) = &t.budget {
                    reads.push(other.clone());
                }
            }
            Stage::Collect(_) => {}
        }
        reads
    }
}
