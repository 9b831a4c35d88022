//! Deriving independent seeds from the run seed, so every random stream is reproducible.

/// SplitMix64: a well-mixed 64-bit value from `x`.
pub fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stage number `stage` of a run seeded with `run_seed`.
pub fn stage_seed(run_seed: u64, stage: usize) -> u64 {
    mix(mix(run_seed) ^ (stage as u64).wrapping_mul(0xA24B_AED4_963E_E407))
}

/// The reset seed of training episode `episode` of a stage.
pub fn episode_seed(stage_seed: u64, episode: u64) -> u64 {
    mix(stage_seed ^ mix(episode.wrapping_add(1)))
}
