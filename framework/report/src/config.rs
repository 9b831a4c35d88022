//! The resolved scenario of a run directory (`run.ron`), read without the plugins: a value tree
//! that keeps component names, and what a report needs from it — the scenario's name and seed, a
//! stage's configuration, the action-repeat factor of a stage's view, and the first difference
//! between two configurations.
//!
//! The tree is a [`serde_json::Value`]: a named struct or variant such as `Dqn(lr: 1e-3)` or
//! `Train(name: "x", ...)` becomes the one-key object `{"Dqn": {"lr": 0.001}}`, a tuple
//! `Resize(64, 64)` becomes `{"Resize": [64, 64]}`, a unit variant (`Paper20`) a string, and
//! `()`, `None` or an empty `Grayscale()` null. `ron` keeps the names when it deserializes into
//! serde's buffered content (what untagged enums use), which is how [`parse`] reads the file.

use anyhow::{Context, Result};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;

/// Longest rendering of a value in a [`Difference`], characters.
const SHOWN_CHARS: usize = 80;

/// `ron` passes component names to serde's buffered content, the deserializer untagged enums
/// use; the one variant holds the tree.
#[derive(Deserialize)]
#[serde(untagged)]
enum Tree {
    Value(Value),
}

/// Parses RON text (a `run.ron`) into a value tree with names kept. A top-level
/// `Scenario(...)` is unwrapped to its fields.
pub fn parse(text: &str) -> Result<Value> {
    let options = ron::Options::default().with_default_extension(
        ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES
            | ron::extensions::Extensions::IMPLICIT_SOME,
    );
    let Tree::Value(v) = options.from_str::<Tree>(text)?;
    Ok(match named(&v) {
        Some(("Scenario", inner)) => inner.clone(),
        _ => v,
    })
}

/// Reads and parses `run.ron` at `path`.
pub fn read(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse(&text).with_context(|| format!("{} is not a scenario in RON", path.display()))
}

/// A named struct or variant: the name and its contents, when `v` is a one-key object whose key
/// starts with an upper-case letter.
pub fn named(v: &Value) -> Option<(&str, &Value)> {
    let map = v.as_object()?;
    if map.len() != 1 {
        return None;
    }
    let (k, inner) = map.iter().next()?;
    k.starts_with(|c: char| c.is_ascii_uppercase())
        .then_some((k.as_str(), inner))
}

/// `v` without its name, when it is named.
fn contents(v: &Value) -> &Value {
    named(v).map_or(v, |(_, inner)| inner)
}

/// The scenario's `name` field, when it has one.
pub fn scenario_name(scenario: &Value) -> Option<String> {
    scenario.get("name")?.as_str().map(String::from)
}

/// The scenario's `seed` field, when it has one.
pub fn seed(scenario: &Value) -> Option<u64> {
    scenario.get("seed")?.as_u64()
}

/// The scenario's `env` entry.
pub fn env(scenario: &Value) -> Option<&Value> {
    scenario.get("env")
}

/// The index and the entry (`Train(...)`, name kept) of the stage called `name`.
pub fn stage<'a>(scenario: &'a Value, name: &str) -> Option<(usize, &'a Value)> {
    scenario
        .get("stages")?
        .as_array()?
        .iter()
        .enumerate()
        .find(|(_, s)| contents(s).get("name").and_then(Value::as_str) == Some(name))
}

/// The env frames per agent decision of a stage: the product of the `ActionRepeat(n)` wrappers
/// in its `view` (1 when there is none).
pub fn action_repeat(stage: &Value) -> u64 {
    let Some(view) = contents(stage).get("view").and_then(Value::as_array) else {
        return 1;
    };
    view.iter()
        .filter_map(named)
        .filter(|(name, _)| *name == "ActionRepeat")
        .filter_map(|(_, n)| first_number(n))
        .product()
}

/// The Dqn agent's `warmup_steps` when its entry in `run.ron` does not give one (the default
/// of `plugins/dqn`'s `DqnConfig`).
pub const DQN_DEFAULT_WARMUP: u64 = 10_000;

/// Where a stage's warm-up length came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WarmupSource {
    /// The agent's `warmup_steps` in `run.ron`.
    RunRon,
    /// A Dqn agent without `warmup_steps` in `run.ron`: the Dqn default.
    DqnDefault,
    /// An agent without a warm-up field (e.g. `Random`), or no stage entry: no warm-up.
    #[default]
    None,
}

impl WarmupSource {
    /// The source in words, for tables.
    pub fn words(self) -> &'static str {
        match self {
            WarmupSource::RunRon => "warmup_steps in run.ron",
            WarmupSource::DqnDefault => "Dqn default (no warmup_steps in run.ron)",
            WarmupSource::None => "agent without a warm-up",
        }
    }
}

/// The decisions of uniformly random actions before a Train stage's agent learns: its agent's
/// `warmup_steps` (any agent with that field), else [`DQN_DEFAULT_WARMUP`] for a `Dqn` agent,
/// else 0.
pub fn warmup(stage: &Value) -> (u64, WarmupSource) {
    let Some(agent) = contents(stage).get("agent") else {
        return (0, WarmupSource::None);
    };
    if let Some(n) = contents(agent).get("warmup_steps").and_then(first_number) {
        return (n, WarmupSource::RunRon);
    }
    match named(agent) {
        Some(("Dqn", _)) => (DQN_DEFAULT_WARMUP, WarmupSource::DqnDefault),
        _ => match agent.as_str() {
            Some("Dqn") => (DQN_DEFAULT_WARMUP, WarmupSource::DqnDefault),
            _ => (0, WarmupSource::None),
        },
    }
}

/// The stage whose random streams a stage draws (`seed_from: Some("lpsa")` or
/// `seed_from: "lpsa"` in its entry); `None` when the field is missing, `None` or not a name.
pub fn seed_from(stage: &Value) -> Option<String> {
    let v = contents(stage).get("seed_from")?;
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Object(m) if m.len() == 1 => m.get("Some")?.as_str().map(String::from),
        _ => None,
    }
}

/// The scenario with what does not decide a stage's random streams taken out: its `name`,
/// `seed` and `repetitions` (repetitions are paired by their own seeds), and the stages at
/// `blank` (replaced by null, so the other stages keep their indices).
pub fn stream_context(scenario: &Value, blank: &[usize]) -> Value {
    let mut s = scenario.clone();
    if let Some(m) = s.as_object_mut() {
        for k in ["name", "seed", "repetitions"] {
            m.remove(k);
        }
        if let Some(stages) = m.get_mut("stages").and_then(Value::as_array_mut) {
            for &i in blank {
                if let Some(slot) = stages.get_mut(i) {
                    *slot = Value::Null;
                }
            }
        }
    }
    s
}

/// `n`, or the first number inside `[n]` or `(n: ...)`.
fn first_number(v: &Value) -> Option<u64> {
    match v {
        Value::Number(n) => n.as_u64(),
        Value::Array(a) => a.first().and_then(first_number),
        Value::Object(m) => m.values().next().and_then(first_number),
        _ => None,
    }
}

/// Where two configurations first differ: the field's path (`stages[3].agent.learning_rate`) and
/// each side's value, rendered as RON.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The path of the field.
    pub path: String,
    /// The first configuration's value (`(absent)` when it lacks the field).
    pub a: String,
    /// The second configuration's value.
    pub b: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {} vs {}", self.path, self.a, self.b)
    }
}

/// The first difference between `a` and `b` (object fields in name order, list items in order),
/// paths starting with `path`; `None` when they are equal. Numbers are compared by value
/// (`1e-3` equals `0.001`), and names are not path elements: `agent: Dqn(gamma: 0.9)` and
/// `agent: Dqn(gamma: 0.99)` differ at `agent.gamma`, `agent: Dqn(..)` and `agent: Random(..)` at
/// `agent`, and `budget: Episodes(40)` and `budget: Episodes(20)` at `budget`.
pub fn first_difference(a: &Value, b: &Value, path: &str) -> Option<Difference> {
    let differ = || {
        Some(Difference {
            path: path.to_string(),
            a: show(a),
            b: show(b),
        })
    };
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => (x.as_f64() != y.as_f64()).then(differ).flatten(),
        (Value::Object(x), Value::Object(y)) => {
            if let (Some((na, ia)), Some((nb, ib))) = (named(a), named(b)) {
                // Into a struct's fields; a tuple or a single value is shown whole
                // (`Episodes(40) vs Episodes(20)`).
                return match (na == nb, ia.is_object() && ib.is_object()) {
                    (true, true) => first_difference(ia, ib, path),
                    (true, false) => first_difference(ia, ib, path).and_then(|_| differ()),
                    (false, _) => differ(),
                };
            }
            let keys: BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                one_sided(x.get(k), y.get(k), sub)
            })
        }
        (Value::Array(x), Value::Array(y)) => (0..x.len().max(y.len()))
            .find_map(|i| one_sided(x.get(i), y.get(i), format!("{path}[{i}]"))),
        _ => (a != b).then(differ).flatten(),
    }
}

/// The difference of two optional fields at `path`.
fn one_sided(a: Option<&Value>, b: Option<&Value>, path: String) -> Option<Difference> {
    match (a, b) {
        (Some(a), Some(b)) => first_difference(a, b, &path),
        (None, None) => None,
        (a, b) => Some(Difference {
            path,
            a: a.map_or("(absent)".into(), show),
            b: b.map_or("(absent)".into(), show),
        }),
    }
}

/// `v` as compact RON, cut to [`SHOWN_CHARS`] characters.
pub fn show(v: &Value) -> String {
    let full = ron_text(v);
    if full.chars().count() <= SHOWN_CHARS {
        full
    } else {
        full.chars().take(SHOWN_CHARS - 1).collect::<String>() + "…"
    }
}

fn ron_text(v: &Value) -> String {
    let join = |items: Vec<String>| items.join(", ");
    let fields = |m: &serde_json::Map<String, Value>| {
        join(
            m.iter()
                .map(|(k, v)| format!("{k}: {}", ron_text(v)))
                .collect(),
        )
    };
    if let Some((name, inner)) = named(v) {
        return match inner {
            Value::Null => format!("{name}()"),
            Value::Object(m) => format!("{name}({})", fields(m)),
            Value::Array(a) => format!("{name}({})", join(a.iter().map(ron_text).collect())),
            other => format!("{name}({})", ron_text(other)),
        };
    }
    match v {
        Value::Null => "None".into(),
        Value::Object(m) => format!("({})", fields(m)),
        Value::Array(a) => format!("[{}]", join(a.iter().map(ron_text).collect())),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUN_RON: &str = r#"#![enable(unwrap_variant_newtypes, implicit_some)]
(
    plugins: ["carracing", "dqn", "lpsa"],
    seed: 7,
    repetitions: 1,
    env: CarRacing(actions: Paper20, max_steps: 1000),
    stages: [
        Collect(name: "frames", policy: Random, steps: 100, view: [Resize(64, 64)]),
        Train(
            name: "ground",
            view: [ActionRepeat(3), Grayscale(), FrameStack(4)],
            agent: Dqn(learning_rate: 0.0004, hidden: [64, 64]),
            shaper: Lpsa(abstraction: "vae", omega: 2.5e-3),
            budget: Steps(3000),
            eval: None,
        ),
    ],
)
"#;

    #[test]
    fn names_seed_stages_and_action_repeat() {
        let s = parse(RUN_RON).unwrap();
        assert_eq!(seed(&s), Some(7));
        assert_eq!(scenario_name(&s), None);
        let (i, ground) = stage(&s, "ground").unwrap();
        assert_eq!(i, 1);
        assert_eq!(named(ground).unwrap().0, "Train", "names are kept");
        assert_eq!(action_repeat(ground), 3);
        assert_eq!(action_repeat(stage(&s, "frames").unwrap().1), 1);
        assert!(stage(&s, "nope").is_none());
        assert_eq!(named(env(&s).unwrap()).unwrap().0, "CarRacing");
        let wrapped = parse("Scenario(name: \"x\", seed: 1, stages: [])").unwrap();
        assert_eq!(scenario_name(&wrapped).as_deref(), Some("x"));
    }

    #[test]
    fn first_difference_names_the_field() {
        let a = parse(RUN_RON).unwrap();
        let b = parse(&RUN_RON.replace("0.0004", "1e-3")).unwrap();
        let (ia, sa) = stage(&a, "ground").unwrap();
        let (_, sb) = stage(&b, "ground").unwrap();
        let d = first_difference(sa, sb, &format!("stages[{ia}]")).unwrap();
        assert_eq!(
            d.to_string(),
            "stages[1].agent.learning_rate: 0.0004 vs 0.001"
        );
        assert_eq!(first_difference(sa, sa, "s"), None);
        // Equal numbers written differently are equal.
        let c = parse(&RUN_RON.replace("2.5e-3", "0.0025")).unwrap();
        assert_eq!(first_difference(&a, &c, ""), None);
        // Another component: the difference is the component, shown with its name.
        let r = parse(&RUN_RON.replace("Dqn(learning_rate: 0.0004, hidden: [64, 64])", "Random()"))
            .unwrap();
        let d = first_difference(sa, stage(&r, "ground").unwrap().1, "stages[1]").unwrap();
        assert_eq!(
            d.to_string(),
            "stages[1].agent: Dqn(hidden: [64, 64], learning_rate: 0.0004) vs Random()"
        );
        // A named value that is not a struct is shown whole.
        let t = parse(&RUN_RON.replace("Steps(3000)", "Steps(2000)")).unwrap();
        let d = first_difference(sa, stage(&t, "ground").unwrap().1, "stages[1]").unwrap();
        assert_eq!(
            d.to_string(),
            "stages[1].budget: Steps(3000) vs Steps(2000)"
        );
        let t = parse(&RUN_RON.replace("Resize(64, 64)", "Resize(64, 32)")).unwrap();
        let d = first_difference(&a, &t, "").unwrap();
        assert_eq!(
            d.to_string(),
            "stages[0].view[0]: Resize(64, 64) vs Resize(64, 32)"
        );
        // A missing list item or field.
        let v = parse(&RUN_RON.replace(", FrameStack(4)", "")).unwrap();
        let d = first_difference(sa, stage(&v, "ground").unwrap().1, "stages[1]").unwrap();
        assert_eq!(
            d.to_string(),
            "stages[1].view[2]: FrameStack(4) vs (absent)"
        );
        let s = parse(&RUN_RON.replace("shaper: Lpsa(abstraction: \"vae\", omega: 2.5e-3),", ""))
            .unwrap();
        let d = first_difference(sa, stage(&s, "ground").unwrap().1, "stages[1]").unwrap();
        assert_eq!(
            d.to_string(),
            "stages[1].shaper: Lpsa(abstraction: \"vae\", omega: 0.0025) vs (absent)"
        );
    }

    #[test]
    fn warmup_and_seed_from_are_read_leniently() {
        let s = parse(RUN_RON).unwrap();
        let (_, ground) = stage(&s, "ground").unwrap();
        assert_eq!(
            warmup(ground),
            (DQN_DEFAULT_WARMUP, WarmupSource::DqnDefault)
        );
        let w = parse("Train(name: \"g\", agent: Dqn(warmup_steps: 1000))").unwrap();
        assert_eq!(warmup(&w), (1000, WarmupSource::RunRon));
        let r = parse("Train(name: \"g\", agent: Random())").unwrap();
        assert_eq!(warmup(&r), (0, WarmupSource::None));
        assert_eq!(seed_from(&w), None);
        let f = parse("Train(name: \"dqn\", seed_from: Some(\"lpsa\"), agent: Random())").unwrap();
        assert_eq!(seed_from(&f).as_deref(), Some("lpsa"));
        let f = parse("Train(name: \"dqn\", seed_from: \"lpsa\")").unwrap();
        assert_eq!(seed_from(&f).as_deref(), Some("lpsa"));
        let f = parse("Train(name: \"dqn\", seed_from: None)").unwrap();
        assert_eq!(seed_from(&f), None);
        // The stream context leaves out the name, the seed and the blanked stages.
        let a = parse(RUN_RON).unwrap();
        let b = parse(
            &RUN_RON
                .replace("seed: 7", "seed: 9")
                .replace("omega: 2.5e-3", "omega: 0"),
        )
        .unwrap();
        assert_eq!(
            first_difference(&stream_context(&a, &[1]), &stream_context(&b, &[1]), ""),
            None
        );
        assert!(
            first_difference(&stream_context(&a, &[0]), &stream_context(&b, &[0]), "").is_some()
        );
    }

    #[test]
    fn long_values_are_cut() {
        let v = parse(&format!("[{}]", vec!["1234567890"; 20].join(", "))).unwrap();
        let s = show(&v);
        assert_eq!(s.chars().count(), SHOWN_CHARS);
        assert!(s.ends_with('…'));
    }
}
