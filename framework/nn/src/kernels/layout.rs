//! How the values of an image lie in memory, and the transposition between the two layouts.
//!
//! The public interface of every layer is PyTorch's channels-first layout. Between two
//! convolutions of a [`crate::Sequential`], activations stay channels-last instead: a patch of a
//! channels-last image is `kernel` runs of `kernel · channels` contiguous values (one per kernel
//! row), where channels-first gives `channels · kernel` runs of only `kernel` values, and the
//! products of a channels-last convolution are also the faster orientation for the `gemm` crate.

use crate::float::Float;
use crate::threads;

/// The memory layout of one image of `C` channels and `H × W` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ImageLayout {
    /// `C × H × W`, PyTorch's layout: each channel is a plane.
    #[default]
    ChannelsFirst,
    /// `H × W × C`: the channels of each pixel are contiguous.
    ChannelsLast,
}

/// Writes the transpose of the row-major `rows × cols` matrix `src` into `dst` (`cols × rows`).
pub fn transpose<E: Float>(src: &[E], rows: usize, cols: usize, dst: &mut [E]) {
    assert_eq!(src.len(), rows * cols);
    assert_eq!(dst.len(), rows * cols);
    // Tiles of 16 × 16 keep both sides in cache lines.
    const TILE: usize = 16;
    for r0 in (0..rows).step_by(TILE) {
        for c0 in (0..cols).step_by(TILE) {
            for r in r0..(r0 + TILE).min(rows) {
                for c in c0..(c0 + TILE).min(cols) {
                    dst[c * rows + r] = src[r * cols + c];
                }
            }
        }
    }
}

/// Transposes each of the images in `src` (each `rows × cols`) into `dst`, images split over the
/// worker threads: channels-last → channels-first with `rows` = pixels, `cols` = channels, and
/// the other way round with them swapped.
pub fn transpose_images<E: Float>(src: &[E], rows: usize, cols: usize, dst: &mut [E]) {
    let len = rows * cols;
    assert_eq!(src.len(), dst.len());
    let n = src.len() / len.max(1);
    let ranges = threads::ranges(n, threads::num_threads());
    let parts = threads::split_mut(dst, &ranges, len);
    threads::map(ranges.into_iter().zip(parts).collect(), |(range, dst)| {
        for (i, d) in range.zip(dst.chunks_exact_mut(len)) {
            transpose(&src[i * len..(i + 1) * len], rows, cols, d);
        }
    });
}
