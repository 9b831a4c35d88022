//! Writes a Nature-CNN Q-network and a VAE checkpoint, plus inputs and outputs computed in Rust,
//! so `bench/torch_load_check.py` can load them in PyTorch and compare.
//!
//! `cargo run --release -p rlrt-nn --example export_checkpoint -- DIR`

use rand::{Rng, SeedableRng};
use rlrt_nn::{QNetSpec, QNetwork, Tensors, Vae};

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    std::fs::create_dir_all(&dir)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let q = QNetwork::new(&QNetSpec::nature_cnn(20), 1)?;
    q.save_safetensors(dir.join("qnet.safetensors"))?;
    let vae = Vae::new(32, 2)?;
    vae.save_safetensors(dir.join("vae.safetensors"))?;

    let mut io = Tensors::new();
    let obs: Vec<f32> = (0..2 * q.obs_len()).map(|_| rng.gen()).collect();
    io.insert("q_values", &[2, 20], q.q_values(&obs));
    io.insert("obs", &[2, 4, 96, 96], obs);
    let images: Vec<f32> = (0..2 * vae.image_len()).map(|_| rng.gen()).collect();
    let (mu, logvar) = vae.encode(&images);
    io.insert("recon_of_mu", &[2, 3, 64, 64], vae.decode(&mu));
    io.insert("mu", &[2, 32], mu);
    io.insert("logvar", &[2, 32], logvar);
    io.insert("images", &[2, 3, 64, 64], images);
    io.save(dir.join("io.safetensors"))?;
    println!(
        "wrote qnet.safetensors, vae.safetensors, io.safetensors to {}",
        dir.display()
    );
    Ok(())
}
