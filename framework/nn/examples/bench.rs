//! Runs the `nn` benchmark and prints one JSON line per measurement.
//!
//! `cargo run --release -p rlrt-nn --example bench [-- --threads N --iters N --rounds N --no-torch]`

use rlrt_nn::bench::{run_with, BenchOptions};

fn main() -> anyhow::Result<()> {
    let mut opts = BenchOptions::default();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => {
                opts.threads = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--threads needs a value"))?
                    .parse()?
            }
            "--iters" => {
                opts.iters = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--iters needs a value"))?
                    .parse()?
            }
            "--rounds" => {
                opts.rounds = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--rounds needs a value"))?
                    .parse()?
            }
            "--no-torch" => opts.torch = false,
            other => {
                anyhow::bail!(
                    "unknown argument {other} (use --threads N, --iters N, --rounds N, --no-torch)"
                )
            }
        }
    }
    for record in run_with(&opts)? {
        println!("{}", serde_json::to_string(&record)?);
    }
    Ok(())
}
