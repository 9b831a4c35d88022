//! `Flatten` / `Unflatten` between image batches and feature batches (no data movement needed:
//! both are row-major).

use dfdx::prelude::*;

use crate::float::Float;

/// `N × C × H × W` → `N × (C·H·W)`, like `torch.nn.Flatten()`.
pub fn flatten<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<(usize, usize, usize, usize), E, Cpu, T>,
) -> Tensor<(usize, usize), E, Cpu, T> {
    let (n, c, h, w) = *x.shape();
    x.reshape_like(&(n, c * h * w))
}

/// `N × (C·H·W)` → `N × C × H × W`, like `torch.nn.Unflatten(1, (C, H, W))`.
pub fn unflatten<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<(usize, usize), E, Cpu, T>,
    (c, h, w): (usize, usize, usize),
) -> Tensor<(usize, usize, usize, usize), E, Cpu, T> {
    let (n, f) = *x.shape();
    assert_eq!(
        f,
        c * h * w,
        "unflatten: {f} features cannot be {c}x{h}x{w}"
    );
    x.reshape_like(&(n, c, h, w))
}
