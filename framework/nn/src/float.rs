//! The element types the layers run on: `f32` for training, `f64` for gradient checks.

use dfdx::dtypes::Dtype;

/// A floating-point element type the kernels, layers and dfdx ops support (`f32`, `f64`).
pub trait Float: Dtype {
    /// Zero.
    const ZERO: Self;
    /// Converts from `f64` (rounding for `f32`).
    fn cast(v: f64) -> Self;
    /// Converts to `f64` (exact).
    fn as_f64(self) -> f64;
    /// The logistic function `1 / (1 + e^-x)`.
    fn sigmoid(self) -> Self;
    /// `s` as f32 values when `Self` is `f32` (the only element type bf16 products take).
    fn as_f32(s: &[Self]) -> Option<&[f32]>;
    /// `s` as mutable f32 values when `Self` is `f32`.
    fn as_f32_mut(s: &mut [Self]) -> Option<&mut [f32]>;
}

impl Float for f32 {
    const ZERO: Self = 0.0;
    fn as_f32(s: &[Self]) -> Option<&[f32]> {
        Some(s)
    }
    fn as_f32_mut(s: &mut [Self]) -> Option<&mut [f32]> {
        Some(s)
    }
    fn cast(v: f64) -> Self {
        v as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
    fn sigmoid(self) -> Self {
        1.0 / (1.0 + (-self).exp())
    }
}

impl Float for f64 {
    const ZERO: Self = 0.0;
    fn as_f32(_: &[Self]) -> Option<&[f32]> {
        None
    }
    fn as_f32_mut(_: &mut [Self]) -> Option<&mut [f32]> {
        None
    }
    fn cast(v: f64) -> Self {
        v
    }
    fn as_f64(self) -> f64 {
        self
    }
    fn sigmoid(self) -> Self {
        1.0 / (1.0 + (-self).exp())
    }
}
