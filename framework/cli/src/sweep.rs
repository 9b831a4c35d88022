//! `--sweep PATH=V1,V2,...`: the grid of every given value, one labelled point per combination.
//!
//! A point is a list of `--set`s (`PATH=V`) and a label made of `NAME=V` parts joined by `,`,
//! where NAME is the path's last segment (`stages.ground.shaper.omega` → `omega`), or the whole
//! path when two swept paths end alike. The label names the point's folder in the run
//! directory and its curves in `rlrt report`.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// One swept value: `PATH` and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The scenario path, as in `--set`.
    pub path: String,
    /// The values, in the order given.
    pub values: Vec<String>,
}

/// One combination of swept values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// `omega=0.025` or `omega=0.025,learning_rate=0.001`.
    pub label: String,
    /// The overrides that make this point: `PATH=VALUE`, one per axis.
    pub sets: Vec<String>,
}

/// Splits `s` at commas outside brackets and quotes, so `hidden=[64,64],[128,128]` is two
/// values.
fn split_values(s: &str) -> Vec<String> {
    let (mut parts, mut cur, mut depth, mut quoted) = (Vec::new(), String::new(), 0i32, false);
    for c in s.chars() {
        match c {
            '"' => quoted = !quoted,
            '[' | '(' | '{' if !quoted => depth += 1,
            ']' | ')' | '}' if !quoted => depth -= 1,
            ',' if depth == 0 && !quoted => {
                parts.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    parts.push(cur);
    parts.into_iter().map(|p| p.trim().to_string()).collect()
}

/// Parses one `--sweep PATH=V1,V2,...`.
pub fn parse_axis(arg: &str) -> Result<Axis> {
    let Some((path, values)) = arg.split_once('=') else {
        bail!("--sweep {arg}: expected PATH=V1,V2,... (e.g. --sweep stages.ground.shaper.omega=0.0025,0.025)")
    };
    let path = path.trim();
    if let Some(c) = arg.chars().find(|c| c.is_control()) {
        bail!(
            "--sweep {arg:?} holds the control character {c:?} (U+{:04X}); sweep values name folders and go into Slurm scripts, so they may not hold control characters: write the value without it (a RON string may say `\\n`)",
            c as u32
        )
    }
    if path.is_empty() {
        bail!("--sweep {arg}: the PATH before `=` is empty")
    }
    let values = split_values(values);
    if let Some(i) = values.iter().position(|v| v.is_empty()) {
        bail!("--sweep {arg}: value {} is empty", i + 1)
    }
    for v in &values {
        if v.contains('/') || v.contains('\0') {
            bail!("--sweep {arg}: the value `{v}` would name a folder with `/` in it; sweep values may not contain `/`")
        }
    }
    let mut seen = values.clone();
    seen.sort();
    if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
        bail!("--sweep {arg}: the value `{}` is given twice", w[0])
    }
    Ok(Axis {
        path: path.to_string(),
        values,
    })
}

/// The most points a sweep may have: each is a folder with its own `run.ron` and loaded session,
/// all made before the first task runs (and Slurm's default `MaxArraySize` is 1001 tasks).
pub const MAX_POINTS: usize = 10_000;

/// Every combination of the axes' values (the first axis varies slowest), labelled. A grid of
/// more than [`MAX_POINTS`] is refused before any point is made.
pub fn grid(axes: &[Axis]) -> Result<Vec<Point>> {
    let size = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|&n| n <= MAX_POINTS);
    if size.is_none() {
        bail!(
            "--sweep: the grid of {} has more than {MAX_POINTS} points (the product of the value counts); each point is a folder of its own, made before the first task runs: sweep fewer values, or split the sweep into several runs",
            axes.iter()
                .map(|a| format!("{} value(s) of {}", a.values.len(), a.path))
                .collect::<Vec<_>>()
                .join(" x ")
        )
    }
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.path == a.path) {
            bail!(
                "--sweep {}: this path is swept twice; give all its values in one --sweep",
                a.path
            )
        }
    }
    let short = |a: &Axis| a.path.rsplit('.').next().unwrap_or(&a.path).to_string();
    let names: Vec<String> = axes
        .iter()
        .map(|a| {
            let s = short(a);
            if axes.iter().filter(|b| short(b) == s).count() > 1 {
                a.path.clone()
            } else {
                s
            }
        })
        .collect();
    let mut points = vec![Point {
        label: String::new(),
        sets: Vec::new(),
    }];
    for (axis, name) in axes.iter().zip(&names) {
        points = points
            .into_iter()
            .flat_map(|p| {
                axis.values.iter().map(move |v| {
                    let part = format!("{name}={v}");
                    Point {
                        label: if p.label.is_empty() {
                            part
                        } else {
                            format!("{},{part}", p.label)
                        },
                        sets: p
                            .sets
                            .iter()
                            .cloned()
                            .chain([format!("{}={v}", axis.path)])
                            .collect(),
                    }
                })
            })
            .collect();
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_two_by_two_grid_is_four_labelled_points() {
        let axes = [
            parse_axis("stages.ground.shaper.omega=0.0025,0.025").unwrap(),
            parse_axis("stages.ground.agent.hidden=[64,64],[128]").unwrap(),
        ];
        let points = grid(&axes).unwrap();
        let labels: Vec<&str> = points.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "omega=0.0025,hidden=[64,64]",
                "omega=0.0025,hidden=[128]",
                "omega=0.025,hidden=[64,64]",
                "omega=0.025,hidden=[128]"
            ]
        );
        assert_eq!(
            points[3].sets,
            [
                "stages.ground.shaper.omega=0.025",
                "stages.ground.agent.hidden=[128]"
            ]
        );
    }

    #[test]
    fn paths_that_end_alike_keep_their_whole_path_in_labels() {
        let axes = [
            parse_axis("stages.a.agent.learning_rate=1e-3").unwrap(),
            parse_axis("stages.b.agent.learning_rate=2e-3").unwrap(),
        ];
        assert_eq!(
            grid(&axes).unwrap()[0].label,
            "stages.a.agent.learning_rate=1e-3,stages.b.agent.learning_rate=2e-3"
        );
    }

    #[test]
    fn bad_sweeps_are_refused_with_the_fix() {
        for (arg, needle) in [
            ("omega", "expected PATH=V1,V2"),
            ("=1,2", "PATH before `=` is empty"),
            ("a.b=1,,2", "value 2 is empty"),
            ("a.b=x/y", "may not contain `/`"),
            ("a.b=1,1", "given twice"),
            ("a.b=\"x\ntouch y\"", "control character '\\n'"),
        ] {
            let e = parse_axis(arg).unwrap_err().to_string();
            assert!(e.contains(needle), "{arg}: {e}");
        }
        let many: String = (0..101).map(|i| format!("{i},")).collect();
        let many = parse_axis(&format!("a.b={}", many.trim_end_matches(','))).unwrap();
        let big = [
            many.clone(),
            Axis {
                path: "a.c".into(),
                ..many.clone()
            },
        ];
        assert!(grid(&big[..1]).is_ok());
        let e = grid(&big).unwrap_err().to_string();
        assert!(e.contains("more than 10000 points"), "{e}");
        let twice = [parse_axis("a.b=1").unwrap(), parse_axis("a.b=2").unwrap()];
        assert!(grid(&twice)
            .unwrap_err()
            .to_string()
            .contains("swept twice"));
    }
}
