//! `--set path=value`: edits a scenario's RON text before parsing, so error positions still point
//! into the file. A path is dot-separated: field names, list indices, or — in a list of named
//! stages — a stage name: `seed=3`, `stages.train.budget=Episodes(5)`, `stages.0.agent.lr=1e-3`.
//! A missing field of a struct is inserted.

use anyhow::{bail, Context, Result};

/// Applies every `path=value` in `sets` to `text`.
pub fn apply(text: &str, sets: &[String]) -> Result<String> {
    apply_tracked(text, sets).map(|(text, _)| text)
}

/// Where a `--set` put its value in the edited text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Applied {
    /// The `--set` argument, as given.
    pub set: String,
    /// The byte range of its value (or inserted field) in the final text.
    pub range: std::ops::Range<usize>,
}

/// Like [`apply`], also returning where each `--set` wrote, so an error inside a value given on
/// the command line can be blamed on that `--set` instead of on a line of the file.
pub fn apply_tracked(text: &str, sets: &[String]) -> Result<(String, Vec<Applied>)> {
    let mut text = text.to_string();
    let mut applied: Vec<Applied> = Vec::new();
    for set in sets {
        let (path, value) = set
            .split_once('=')
            .with_context(|| format!("`--set {set}`: expected PATH=VALUE, e.g. `--set seed=3`"))?;
        let (path, value) = (path.trim(), value.trim());
        if path.split('.').any(str::is_empty) {
            bail!(
                "`--set {set}`: the path before `=` {}; expected PATH=VALUE with a dot-separated path of field names, list indices or stage names, e.g. `--set stages.train.budget=Episodes(5)`",
                if path.is_empty() { "is empty".to_string() } else { format!("`{path}` has an empty part") }
            );
        }
        if value.is_empty() {
            bail!("`--set {set}`: the value after `=` is empty; expected PATH=VALUE, e.g. `--set seed=3`");
        }
        let (edited, range) =
            apply_one(&text, path, value).with_context(|| format!("`--set {set}`"))?;
        let delta = edited.len() as isize - text.len() as isize;
        for a in &mut applied {
            if a.range.start >= range.start {
                a.range.start = (a.range.start as isize + delta) as usize;
                a.range.end = (a.range.end as isize + delta) as usize;
            }
        }
        // A value that replaced an earlier `--set`'s value takes its place.
        applied.retain(|a| a.range.end <= range.start || a.range.start >= range.end);
        applied.push(Applied {
            set: set.clone(),
            range,
        });
        text = edited;
    }
    Ok((text, applied))
}

/// Applies one override; returns the edited text and the byte range the value now occupies.
fn apply_one(text: &str, path: &str, value: &str) -> Result<(String, std::ops::Range<usize>)> {
    let mut scanner = Scanner {
        s: text.as_bytes(),
        i: 0,
    };
    scanner.skip_attributes();
    let root = scanner.value().context("the scenario is not valid RON")?;
    let segments: Vec<&str> = path.split('.').collect();
    let mut node = &root;
    for (depth, seg) in segments.iter().enumerate() {
        let last = depth + 1 == segments.len();
        match &node.kind {
            Kind::Struct(fields) => match fields.iter().find(|(k, _)| k == seg) {
                Some((_, v)) => node = v,
                None if last => {
                    // Insert `seg: value,` right after the opening parenthesis.
                    let at = node.open + 1;
                    let inserted = format!("{seg}: {value}, ");
                    let range = at..at + inserted.len();
                    return Ok((format!("{}{inserted}{}", &text[..at], &text[at..]), range));
                }
                None => bail!("no field `{seg}` at `{}`", segments[..depth].join(".")),
            },
            Kind::List(items) => {
                let found = match seg.parse::<usize>() {
                    Ok(i) => items.get(i),
                    Err(_) => items.iter().find(|it| {
                        it.field("name")
                            .is_some_and(|n| n.text(text) == format!("\"{seg}\""))
                    }),
                };
                node = found.with_context(|| {
                    format!("no element `{seg}` in `{}`", segments[..depth].join("."))
                })?;
            }
            Kind::Atom => bail!(
                "`{}` is a plain value, it has no `{seg}`",
                segments[..depth].join(".")
            ),
        }
    }
    Ok((
        format!("{}{value}{}", &text[..node.start], &text[node.end..]),
        node.start..node.start + value.len(),
    ))
}

/// The top-level `field: value` pairs of a struct-like RON value (`Name(a: 1, b: X(2))` gives
/// `[("a", "1"), ("b", "X(2)")]`); empty for anything else.
pub fn top_level_fields(text: &str) -> Vec<(String, String)> {
    let mut scanner = Scanner {
        s: text.as_bytes(),
        i: 0,
    };
    scanner.skip_attributes();
    match scanner.value() {
        Ok(Node {
            kind: Kind::Struct(fields),
            ..
        }) => fields
            .into_iter()
            .map(|(k, v)| (k, v.text(text).to_string()))
            .collect(),
        _ => Vec::new(),
    }
}

/// Where the parts of a scenario are in its text, for errors found after parsing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Layout {
    /// Byte offset of the root value (`Scenario(`).
    pub root: usize,
    /// Byte offset of each top-level field's value.
    pub fields: Vec<(String, usize)>,
    /// Byte offset of each item of the top-level `stages` list.
    pub stages: Vec<usize>,
}

/// The [`Layout`] of a scenario text; `None` when it is not a RON struct.
pub fn layout(text: &str) -> Option<Layout> {
    let mut scanner = Scanner {
        s: text.as_bytes(),
        i: 0,
    };
    scanner.skip_attributes();
    let root = scanner.value().ok()?;
    let Kind::Struct(fields) = &root.kind else {
        return None;
    };
    let stages = match fields.iter().find(|(k, _)| k == "stages") {
        Some((
            _,
            Node {
                kind: Kind::List(items),
                ..
            },
        )) => items.iter().map(|n| n.start).collect(),
        _ => Vec::new(),
    };
    Some(Layout {
        root: root.start,
        fields: fields.iter().map(|(k, v)| (k.clone(), v.start)).collect(),
        stages,
    })
}

/// A RON value's extent in the text.
struct Node {
    start: usize,
    end: usize,
    /// Byte offset of its opening parenthesis, for structs.
    open: usize,
    kind: Kind,
}

enum Kind {
    Struct(Vec<(String, Node)>),
    List(Vec<Node>),
    Atom,
}

impl Node {
    fn field(&self, name: &str) -> Option<&Node> {
        match &self.kind {
            Kind::Struct(f) => f.iter().find(|(k, _)| k == name).map(|(_, v)| v),
            _ => None,
        }
    }
    fn text<'a>(&self, src: &'a str) -> &'a str {
        &src[self.start..self.end]
    }
}

/// Just enough of a RON reader to find where values start and end.
struct Scanner<'a> {
    s: &'a [u8],
    i: usize,
}

impl Scanner<'_> {
    fn skip_ws(&mut self) {
        loop {
            while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
                self.i += 1;
            }
            if self.rest().starts_with(b"//") {
                while self.i < self.s.len() && self.s[self.i] != b'\n' {
                    self.i += 1;
                }
            } else if self.rest().starts_with(b"/*") {
                let rest = &self.s[(self.i + 2).min(self.s.len())..];
                self.i += 2 + rest
                    .windows(2)
                    .position(|w| w == b"*/")
                    .map_or(rest.len(), |p| p + 2);
            } else {
                return;
            }
        }
    }

    fn skip_attributes(&mut self) {
        self.skip_ws();
        while self.rest().starts_with(b"#![") {
            while self.i < self.s.len() && self.s[self.i] != b']' {
                self.i += 1;
            }
            self.i += 1;
            self.skip_ws();
        }
    }

    /// The unread input (empty past the end).
    fn rest(&self) -> &[u8] {
        self.s.get(self.i..).unwrap_or(&[])
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn ident(&mut self) -> Option<String> {
        let start = self.i;
        while self
            .peek()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_')
        {
            self.i += 1;
        }
        (self.i > start).then(|| String::from_utf8_lossy(&self.s[start..self.i]).into_owned())
    }

    fn value(&mut self) -> Result<Node> {
        self.skip_ws();
        let start = self.i;
        match self.peek() {
            Some(b'"') => {
                self.i += 1;
                while let Some(c) = self.peek() {
                    self.i += 1;
                    if c == b'\\' {
                        self.i += 1;
                    } else if c == b'"' {
                        break;
                    }
                }
                Ok(Node {
                    start,
                    end: self.i,
                    open: start,
                    kind: Kind::Atom,
                })
            }
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                loop {
                    self.skip_ws();
                    if self.peek() == Some(b']') {
                        self.i += 1;
                        break;
                    }
                    items.push(self.value()?);
                    self.skip_ws();
                    if self.peek() == Some(b',') {
                        self.i += 1;
                    }
                }
                Ok(Node {
                    start,
                    end: self.i,
                    open: start,
                    kind: Kind::List(items),
                })
            }
            Some(b'{') => {
                let end = self.skip_balanced(b'{', b'}')?;
                Ok(Node {
                    start,
                    end,
                    open: start,
                    kind: Kind::Atom,
                })
            }
            Some(b'(') => self.parens(start),
            Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
                self.ident();
                if self.peek() == Some(b'(') {
                    self.parens(start)
                } else {
                    Ok(Node {
                        start,
                        end: self.i,
                        open: start,
                        kind: Kind::Atom,
                    })
                }
            }
            Some(_) => {
                while self.peek().is_some_and(|c| {
                    !matches!(c, b',' | b')' | b']' | b'}') && !c.is_ascii_whitespace()
                }) {
                    self.i += 1;
                }
                Ok(Node {
                    start,
                    end: self.i,
                    open: start,
                    kind: Kind::Atom,
                })
            }
            None => bail!("unexpected end of input"),
        }
    }

    fn skip_balanced(&mut self, open: u8, close: u8) -> Result<usize> {
        let mut depth = 0;
        while let Some(c) = self.peek() {
            self.i += 1;
            if c == b'"' {
                self.i -= 1;
                self.value()?;
                continue;
            }
            if c == open {
                depth += 1;
            } else if c == close {
                depth -= 1;
                if depth == 0 {
                    return Ok(self.i);
                }
            }
        }
        bail!("unbalanced brackets")
    }

    /// `( ... )`: a struct when it holds `name: value` pairs, else a tuple (an atom here).
    fn parens(&mut self, start: usize) -> Result<Node> {
        let open = self.i;
        let save = self.i;
        self.i += 1;
        self.skip_ws();
        let mut fields = Vec::new();
        loop {
            self.skip_ws();
            if self.peek() == Some(b')') {
                self.i += 1;
                return Ok(Node {
                    start,
                    end: self.i,
                    open,
                    kind: Kind::Struct(fields),
                });
            }
            let key_start = self.i;
            let key = self.ident();
            self.skip_ws();
            match key {
                Some(k) if self.peek() == Some(b':') => {
                    self.i += 1;
                    fields.push((k, self.value()?));
                    self.skip_ws();
                    if self.peek() == Some(b',') {
                        self.i += 1;
                    }
                }
                _ => {
                    // A tuple: treat the whole thing as one value.
                    let _ = key_start;
                    self.i = save;
                    let end = self.skip_balanced(b'(', b')')?;
                    return Ok(Node {
                        start,
                        end,
                        open,
                        kind: Kind::Atom,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = r#"// comment
Scenario(
    plugins: ["cartpole"],
    env: CartPole(max_steps: 200),
    stages: [
        Train(name: "train", agent: Random(), budget: Episodes(20)),
    ],
)"#;

    #[test]
    fn malformed_input_is_an_error_not_a_panic() {
        for bad in [
            "",
            "(",
            "(a: \"x\\",
            "/*",
            "Scenario(a: [1, 2",
            "#![enable(",
        ] {
            assert!(
                apply(bad, &["a=1".into()]).is_err(),
                "{bad:?} is not valid RON"
            );
            assert!(top_level_fields(bad).is_empty(), "{bad:?}");
        }
    }

    #[test]
    fn lists_top_level_fields() {
        let f = top_level_fields(
            "#![enable(implicit_some)]\nDqn(lr: 0.001, hidden: [64, 64], eps: Linear(a: 1))",
        );
        let names: Vec<&str> = f.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(names, ["lr", "hidden", "eps"]);
        assert_eq!(f[2].1, "Linear(a: 1)");
        assert!(top_level_fields("[1, 2]").is_empty());
    }

    #[test]
    fn replaces_and_inserts_fields() {
        let t = apply(
            SCENARIO,
            &[
                "stages.train.budget=Episodes(3)".into(),
                "env.max_steps=10".into(),
            ],
        )
        .unwrap();
        assert!(
            t.contains("budget: Episodes(3)") && t.contains("CartPole(max_steps: 10)"),
            "{t}"
        );
        let t = apply(SCENARIO, &["seed=7".into(), "stages.0.agent.foo=1".into()]).unwrap();
        assert!(
            t.contains("Scenario(seed: 7,") && t.contains("Random(foo: 1, )"),
            "{t}"
        );
        assert_eq!(
            t.lines().count(),
            SCENARIO.lines().count(),
            "lines keep their numbers"
        );
        assert!(apply(SCENARIO, &["stages.nope.budget=1".into()]).is_err());
        assert!(apply(SCENARIO, &["novalue".into()]).is_err());
    }

    #[test]
    fn empty_paths_and_values_are_refused_and_ranges_track_each_value() {
        for bad in ["=5", "seed=", "stages..budget=1", ".seed=1"] {
            let e = apply(SCENARIO, &[bad.into()]).unwrap_err().to_string();
            assert!(e.contains(&format!("`--set {bad}`")), "{e}");
            assert!(e.contains("expected PATH=VALUE"), "{e}");
        }
        let sets = [
            "env.max_steps=12345".to_string(),
            "seed=77".to_string(),
            "stages.train.budget=Steps(9)".to_string(),
        ];
        let (text, applied) = apply_tracked(SCENARIO, &sets).unwrap();
        assert_eq!(applied.len(), 3);
        assert_eq!(&text[applied[0].range.clone()], "12345");
        assert_eq!(&text[applied[1].range.clone()], "seed: 77, ");
        assert_eq!(&text[applied[2].range.clone()], "Steps(9)");
        // A second --set of the same value replaces the first one's range.
        let (text, applied) =
            apply_tracked(SCENARIO, &["seed=1".into(), "seed=22".into()]).unwrap();
        assert_eq!(applied.len(), 1);
        assert_eq!(&text[applied[0].range.clone()], "22");
    }
}
