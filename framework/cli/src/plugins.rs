//! `rlrt plugins`.

use anyhow::Result;
use clap::Args;
use rlrt_core::{Kind, Registry};
use rlrt_host::{loader, session};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rlrt plugins`.
#[derive(Args)]
pub struct PluginsArgs {
    /// Extra directories to search first.
    #[arg(long = "path", value_name = "DIR")]
    paths: Vec<PathBuf>,
    /// Show each component's default configuration (every field with its default).
    #[arg(long)]
    defaults: bool,
    /// Print one JSON document instead of text (includes the defaults).
    #[arg(long)]
    json: bool,
}

fn components_json(registry: &Registry) -> Vec<serde_json::Value> {
    Kind::ALL
        .iter()
        .flat_map(|k| registry.components(*k))
        .map(|c| {
            serde_json::json!({
                "kind": c.kind.label(), "name": c.name, "about": c.about,
                "defaults": session::default_config(registry, c.kind, c.name),
            })
        })
        .collect()
}

fn print_components(registry: &Registry, defaults: bool) {
    for c in Kind::ALL.iter().flat_map(|k| registry.components(*k)) {
        println!("  {:<11} {:<14} {}", c.kind.label(), c.name, c.about);
        if defaults {
            match session::default_config(registry, c.kind, c.name) {
                Some(ron) => println!(
                    "{}",
                    ron.lines()
                        .map(|l| format!("      {l}"))
                        .collect::<Vec<_>>()
                        .join("\n")
                ),
                None => println!("      (takes arguments, e.g. `{}(...)`)", c.name),
            }
        }
    }
    for b in &registry.benchmarks {
        println!("  {:<11} {:<14} {}", "benchmark", b.name, b.about);
    }
}

/// Lists every plugin on the search path.
pub fn list(args: PluginsArgs) -> Result<ExitCode> {
    let dirs = loader::search_path(&args.paths);
    let builtin = session::builtin_registry();
    let found = loader::discover(&dirs);
    // Each name's first copy on the path that loads is listed; broken or stale copies before it
    // are listed as skipped, with why.
    let mut plugins = Vec::new();
    for (name, file) in &found {
        let copies = loader::find(name, &dirs).unwrap_or_else(|_| vec![file.clone()]);
        let mut skipped = Vec::new();
        let mut loaded = None;
        let mut registry = Registry::new();
        for copy in &copies {
            let mut r = Registry::new();
            match loader::load(name, copy, &mut r) {
                Ok(p) => {
                    loaded = Some((copy.clone(), p));
                    registry = r;
                    break;
                }
                Err(e) => skipped.push((copy.clone(), e)),
            }
        }
        let (file, loaded) = match loaded {
            Some((copy, p)) => (copy, Ok(p)),
            None => {
                let (copy, e) = skipped.remove(0);
                (copy, Err(e))
            }
        };
        plugins.push((name.clone(), file, loaded, registry, skipped));
    }
    if args.json {
        let doc = serde_json::json!({
            "search_path": dirs,
            "builtin": components_json(&builtin),
            "plugins": plugins.iter().map(|(name, file, loaded, registry, skipped)| {
                let skipped: Vec<serde_json::Value> = skipped
                    .iter()
                    .map(|(f, e)| serde_json::json!({"file": f, "error": e.to_string()}))
                    .collect();
                match loaded {
                    Ok(p) => serde_json::json!({
                        "name": name, "package": p.package, "version": p.version, "file": file,
                        "components": components_json(registry),
                        "benchmarks": registry.benchmarks.iter().map(|b| b.name).collect::<Vec<_>>(),
                        "skipped": skipped,
                    }),
                    Err(e) => serde_json::json!({"name": name, "file": file, "error": e.to_string(), "skipped": skipped}),
                }
            }).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "search path: {}",
        dirs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(":")
    );
    println!("\nrlrt (built in)");
    print_components(&builtin, args.defaults);
    if found.is_empty() {
        println!(
            "\nno plugins found: build them with `cargo build --release`, or set RLRT_PLUGIN_PATH"
        );
    }
    for (name, file, loaded, registry, skipped) in &plugins {
        for (f, e) in skipped {
            println!("\n{name} — skipped {}: {e}", f.display());
        }
        match loaded {
            Ok(p) => {
                println!(
                    "\n{name} — {} {} ({})",
                    p.package,
                    p.version,
                    file.display()
                );
                print_components(registry, args.defaults);
            }
            Err(e) => println!("\n{name} — cannot be used: {e}"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
