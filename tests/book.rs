//! The book cannot drift from the code: the scenario reference lists every component of the
//! default plugins with exactly the fields and defaults the plugins report, and every chapter in
//! SUMMARY.md exists, and the quick start shows the README's two commands.

mod common;

use common::*;
use rlrt_host::overrides::top_level_fields;
use std::collections::BTreeMap;

/// `[ 256, 256, ]` and `[256, 256]` are the same default.
fn normalize(v: &str) -> String {
    v.chars()
        .filter(|c| !c.is_whitespace())
        .collect::<String>()
        .replace(",]", "]")
        .replace(",)", ")")
}

/// Sections `### `Name`` of the reference page and their `| `field` | `default` | … |` rows.
fn reference_tables(page: &str) -> BTreeMap<String, Vec<(String, String)>> {
    let mut tables = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in page.lines() {
        if let Some(h) = line.strip_prefix("### `") {
            let name = h
                .trim_end_matches('`')
                .trim_end_matches("(...)")
                .to_string();
            tables.insert(name.clone(), Vec::new());
            current = Some(name);
        } else if let (Some(name), Some(row)) = (&current, line.strip_prefix("| `")) {
            let cells: Vec<&str> = row.split(" | ").collect();
            if cells.len() >= 2 && cells[1].starts_with('`') {
                let field = cells[0].trim_end_matches('`').to_string();
                let default = cells[1].trim_matches('`').to_string();
                tables.get_mut(name).unwrap().push((field, default));
            }
        }
    }
    tables
}

#[test]
fn scenario_reference_matches_every_default_plugin_component() {
    let page = std::fs::read_to_string(root().join("book/src/scenario-reference.md")).unwrap();
    let tables = reference_tables(&page);
    let o = rlrt(&["plugins", "--json"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut checked = 0;
    for plugin in doc["plugins"].as_array().unwrap() {
        let name = plugin["name"].as_str().unwrap();
        if name.starts_with("test_") {
            continue;
        }
        for c in plugin["components"]
            .as_array()
            .expect("default plugins load")
        {
            let component = c["name"].as_str().unwrap();
            let rows = tables
                .get(component)
                .unwrap_or_else(|| panic!("book/src/scenario-reference.md has no section ### `{component}` (plugin {name})"));
            let Some(defaults) = c["defaults"].as_str() else {
                continue;
            };
            let fields: Vec<(String, String)> = top_level_fields(defaults)
                .into_iter()
                .map(|(k, v)| (k, normalize(&v)))
                .collect();
            let documented: Vec<(String, String)> = rows
                .iter()
                .map(|(k, v)| (k.clone(), normalize(v)))
                .collect();
            assert_eq!(
                documented, fields,
                "the reference table of `{component}` differs from its defaults:\n{defaults}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} components checked");
    for wrapper in doc["builtin"].as_array().unwrap() {
        let w = wrapper["name"].as_str().unwrap();
        assert!(
            page.contains(&format!("| `{w}(")),
            "built-in wrapper `{w}` is not in the reference"
        );
    }
}

#[test]
fn every_chapter_in_the_summary_exists() {
    let src = root().join("book/src");
    let summary = std::fs::read_to_string(src.join("SUMMARY.md")).unwrap();
    let mut n = 0;
    for part in summary.split("](").skip(1) {
        let file = &part[..part.find(')').unwrap()];
        assert!(
            src.join(file).exists(),
            "SUMMARY.md links to missing {file}"
        );
        n += 1;
    }
    assert!(n >= 8);
}

#[test]
fn every_relative_link_and_include_in_the_book_resolves() {
    let src = root().join("book/src");
    let mut checked = 0;
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "md") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        // {{#include FILE}} and {{#include FILE:anchor}}
        for part in text.split("{{#include ").skip(1) {
            let spec = &part[..part.find("}}").unwrap()];
            let (file, anchor) = spec
                .split_once(':')
                .map_or((spec, None), |(f, a)| (f, Some(a)));
            let target = src.join(file.trim());
            let body = std::fs::read_to_string(&target)
                .unwrap_or_else(|_| panic!("{}: include {} does not exist", path.display(), file));
            if let Some(a) = anchor {
                assert!(
                    body.contains(&format!("ANCHOR: {a}")),
                    "{}: no anchor `{a}` in {file}",
                    path.display()
                );
            }
            checked += 1;
        }
        // [text](relative/path) — not URLs, not in-page anchors.
        for part in text.split("](").skip(1) {
            let link = &part[..part.find(')').unwrap_or(0)];
            let link = link.split('#').next().unwrap();
            if link.is_empty() || link.contains("://") || link.starts_with("mailto:") {
                continue;
            }
            assert!(
                src.join(link).exists(),
                "{}: broken link {link}",
                path.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} links and includes checked");
}

/// The first ```sh block after `heading` in `text`.
fn first_sh_block<'a>(text: &'a str, heading: &str) -> &'a str {
    let after = &text[text
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}`"))..];
    let start = after.find("```sh\n").expect("a ```sh block") + "```sh\n".len();
    let len = after[start..].find("```").expect("a closed block");
    &after[start..start + len]
}

#[test]
fn the_quick_start_shows_the_readme_s_two_commands() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let quick = std::fs::read_to_string(root().join("book/src/quickstart.md")).unwrap();
    let commands = first_sh_block(&readme, "## Set up on a fresh machine");
    assert!(commands.contains("cargo test --workspace"), "{commands}");
    assert_eq!(first_sh_block(&quick, "# Quick start"), commands);
}
