//! The precision a network's matrix products run in.

use serde::{Deserialize, Serialize};

/// What the matrix products of a network's convolutions, transposed convolutions and linear
/// layers compute with. Either way master weights, Adam, losses, TD targets, bias additions,
/// activations and every gradient reduction stay f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Precision {
    /// f32 operands and products (the default; bit for bit what rlrt computed before bf16).
    #[default]
    F32,
    /// bf16 operands, f32 accumulation, in the forward and the backward products: mixed
    /// precision as PyTorch's bf16 autocast does it on CPUs. Each product's two operands
    /// (weights, activations, output gradients) are rounded to bf16 (nearest even, denormals
    /// flushed) and summed in f32 exactly as the `VDPBF16PS` instruction does; on a CPU
    /// without that instruction an exact software emulator computes the same bits, slower
    /// (see [`crate::bf16::isa_for`] and `RLRT_NN_ISA`).
    Bf16,
}

impl Precision {
    /// `"f32"` or `"bf16"`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
        }
    }
}
