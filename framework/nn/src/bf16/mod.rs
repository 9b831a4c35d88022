//! bf16 mixed precision: an exact portable model of the x86 bf16 instructions, the matrix
//! product built on it, the AVX512-BF16 kernels that compute the same bits, and the choice
//! between them.
//!
//! - [`precision`]: [`Precision`] (`F32` | `Bf16`), what a network's configuration asks for.
//! - [`round`]: f32 → bf16 as `VCVTNE2PS2BF16` rounds (nearest even, denormals flushed first,
//!   NaN kept quiet).
//! - [`dot`]: `VDPBF16PS` lane by lane (odd pair first, each addition rounded, denormals
//!   flushed).
//! - [`gemm`]: the bf16 matrix product every layer's products go through under
//!   [`Precision::Bf16`]: operands rounded while packed, one f32 accumulator per output in the
//!   instruction's order.
//! - [`isa`]: which path runs ([`Isa`]: `f32`, `emulated`, `avx512bf16`), from the CPU and
//!   `RLRT_NN_ISA`; [`isa_for`] is also what reports the path.
//! - `avx512` (x86-64 only): the kernels on `_mm512_cvtne2ps_pbh` and `_mm512_dpbf16_ps`.
//!
//! The emulator is the test oracle: the AVX512-BF16 kernels are tested against it bit for bit
//! where the CPU has the instructions, and the bf16 layers are tested through it on every CPU.

#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod dot;
pub(crate) mod gemm;
pub mod isa;
pub mod precision;
pub mod round;

pub use isa::{has_avx512bf16, isa_for, path_for, Isa, ISA_ENV, ISA_VALUES};
pub use precision::Precision;

/// `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)` (row-major, `accumulate` adds into `dst`) with
/// bf16 operands and f32 accumulation on `isa`, exactly as a layer's products run under
/// [`Precision::Bf16`]; with [`Isa::F32`] the plain f32 product. For tests and benchmarks of
/// the kernels: `Emulated` and `Avx512Bf16` give the same bits. `Avx512Bf16` on a CPU without
/// it is an error.
pub fn matmul_row_major(
    isa: Isa,
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    accumulate: bool,
    lhs: &[f32],
    rhs: &[f32],
) -> anyhow::Result<()> {
    use crate::kernels::gemm::Layout;
    anyhow::ensure!(
        isa != Isa::Avx512Bf16 || has_avx512bf16(),
        "this CPU has no AVX512-BF16 instructions"
    );
    anyhow::ensure!(
        dst.len() == m * n && lhs.len() == m * k && rhs.len() == k * n,
        "matmul_row_major: slices do not match {m}x{n}x{k}"
    );
    crate::kernels::gemm::matmul_on(
        isa,
        (m, n, k),
        dst,
        Layout::row_major(n),
        accumulate,
        lhs,
        Layout::row_major(k),
        rhs,
        Layout::row_major(n),
    );
    Ok(())
}
