//! The memory a DQN's networks need, checked against the memory available before they are built,
//! so `Dqn(hidden: [100000000])` is an error that says what fits instead of an allocation abort.
//!
//! The estimate is a lower bound: every parameter is held five times as `f32` (the online
//! network, the target network, the gradients, Adam's two moments), and one learning step keeps
//! three batch-sized copies of every layer's outputs (the online forward pass with its
//! gradients, and the target network's forward pass).

use rlrt_nn::nets::QNetSpec;

/// Copies of every parameter: online, target, gradient, Adam's first and second moments.
const PARAM_COPIES: u128 = 5;
/// Copies of every layer output per batch row in a learning step.
const ACTIVATION_COPIES: u128 = 3;

/// Bytes the networks of `spec` need for learning steps of `batch_size` rows (a lower bound).
pub fn network_bytes(spec: &QNetSpec, batch_size: usize) -> u128 {
    let (params, outputs) = spec
        .layer_sizes()
        .into_iter()
        .fold((0u128, 0u128), |(p, o), (lp, lo)| (p + lp, o + lo));
    4 * (PARAM_COPIES * params + ACTIVATION_COPIES * batch_size as u128 * outputs)
}

/// Refuses networks that cannot fit in the memory available, naming a `hidden` that fits in half
/// of it.
pub fn ensure_networks_fit(spec: &QNetSpec, batch_size: usize) -> rlrt_core::Result<()> {
    let bytes = network_bytes(spec, batch_size);
    rlrt_core::memory::ensure_lower_bound_fits(
        &format!("Dqn's networks ({spec:?}, batch_size {batch_size})"),
        bytes,
        |available| {
            match spec {
            QNetSpec::Mlp {
                inputs,
                hidden,
                n_actions,
            } => match widest_fitting(*inputs, hidden, *n_actions, batch_size, available / 2) {
                Some(h) => format!(
                    "`hidden: {h:?}` fits (in half the memory available, as the estimate is a lower bound); lower `hidden` or `batch_size`"
                ),
                None => "no MLP on these observations fits; lower `batch_size`".into(),
            },
            QNetSpec::NatureCnn { .. } => {
                "lower `batch_size`, or make the frames smaller (e.g. Resize in the view)".into()
            }
        }
        },
    )
}

/// The largest scaling of `hidden` (every width times the same factor) whose MLP fits in
/// `available` bytes.
fn widest_fitting(
    inputs: usize,
    hidden: &[usize],
    n_actions: usize,
    batch_size: usize,
    available: u64,
) -> Option<Vec<usize>> {
    let scaled = |f: f64| -> Vec<usize> {
        hidden
            .iter()
            .map(|&h| ((h as f64 * f) as usize).max(1))
            .collect()
    };
    let fits = |h: &[usize]| {
        let spec = QNetSpec::Mlp {
            inputs,
            hidden: h.to_vec(),
            n_actions,
        };
        network_bytes(&spec, batch_size) <= available as u128
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    if !fits(&scaled(lo)) {
        return None;
    }
    for _ in 0..60 {
        let mid = (lo + hi) / 2.0;
        if fits(&scaled(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(scaled(lo))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_mlp_counts_parameters_five_times_and_outputs_three_times_per_row() {
        let spec = QNetSpec::Mlp {
            inputs: 4,
            hidden: vec![8],
            n_actions: 2,
        };
        // fc1: 4·8 + 8 = 40, out: 8·2 + 2 = 18 → 58 parameters; outputs 8 + 2 per row.
        assert_eq!(network_bytes(&spec, 10), 4 * (5 * 58 + 3 * 10 * 10));
    }

    #[test]
    fn the_nature_cnn_on_96_pixel_stacks_has_its_known_parameter_count() {
        let spec = QNetSpec::nature_cnn(5);
        let params: u128 = spec.layer_sizes().iter().map(|l| l.0).sum();
        // 8192+32, 32768+64, 36864+64, 4096·512+512, 512·5+5 (8×8 positions after conv3).
        assert_eq!(params, 8224 + 32832 + 36928 + 2_097_664 + 2565);
    }

    #[test]
    fn the_widest_fitting_mlp_fits_and_a_wider_one_does_not() {
        let available = 1u64 << 30;
        let h = widest_fitting(4, &[100_000_000, 1000], 2, 128, available).unwrap();
        let bytes = |h: &[usize]| {
            network_bytes(
                &QNetSpec::Mlp {
                    inputs: 4,
                    hidden: h.to_vec(),
                    n_actions: 2,
                },
                128,
            )
        };
        assert!(bytes(&h) <= available as u128, "{h:?}");
        assert!(bytes(&[h[0] * 11 / 10, h[1]]) > available as u128, "{h:?}");
    }
}
