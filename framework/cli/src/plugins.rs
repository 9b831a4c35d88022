//! `rlrt plugins`.

use anyhow::Result;
use clap::Args;
use rlrt_core::Kind;
use rlrt_host::{loader, session};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rlrt plugins`.
#[derive(Args)]
pub struct PluginsArgs {
    /// Extra directories to search first.
    #[arg(long = "path", value_name = "DIR")]
    paths: Vec<PathBuf>,
}

/// Lists every plugin on the search path.
pub fn list(args: PluginsArgs) -> Result<ExitCode> {
    let dirs = loader::search_path(&args.paths);
    println!(
        "search path: {}",
        dirs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(":")
    );
    let builtin = session::builtin_registry();
    println!("\nrlrt (built in)");
    for c in builtin.all_components() {
        println!("  {:<11} {:<14} {}", c.kind.label(), c.name, c.about);
    }
    let found = loader::discover(&dirs);
    if found.is_empty() {
        println!(
            "\nno plugins found: build them with `cargo build --release`, or set RLRT_PLUGIN_PATH"
        );
    }
    for (name, file) in found {
        let mut registry = rlrt_core::Registry::new();
        match loader::load(&name, &file, &mut registry) {
            Ok(p) => {
                println!(
                    "\n{name} — {} {} ({})",
                    p.package,
                    p.version,
                    file.display()
                );
                for kind in Kind::ALL {
                    for c in registry.components(kind) {
                        println!("  {:<11} {:<14} {}", kind.label(), c.name, c.about);
                    }
                }
                for b in &registry.benchmarks {
                    println!("  {:<11} {:<14} {}", "benchmark", b.name, b.about);
                }
            }
            Err(e) => println!("\n{name} — cannot be used: {e}"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
