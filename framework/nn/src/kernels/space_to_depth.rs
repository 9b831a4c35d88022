//! Space-to-depth: a strided convolution over channels-first images, read as a stride-1
//! convolution over blocks of pixels.
//!
//! When the stride `s` divides the kernel `k` and there is no padding, every `s × s` block of an
//! image can be one pixel of `C·s²` channels: the convolution is then a `k/s` kernel at stride 1
//! over that image, laid out channels-last. The patches are the same numbers in another order,
//! but a patch row becomes `k/s` runs of `k·C·s` contiguous values instead of `C·k` runs of `k`
//! — the Nature CNN's first layer (8 × 8 at stride 4 on 4 channels) goes from 32 runs of 8 to 2
//! runs of 128 (its timing is in the book's performance chapter).

use std::ops::Range;

use super::geometry::ConvGeometry;
use super::im2row::{im2row, patch_order};
use super::layout::ImageLayout;
use crate::float::Float;

/// How im2row reads the input of a convolution: the geometry and layout it cuts patches from,
/// and for each element of a patch row the column of PyTorch's flattened weight it multiplies.
#[derive(Debug, Clone)]
pub struct PatchSource {
    /// The convolution as the patches see it.
    pub geometry: ConvGeometry,
    /// The layout of the images the patches are cut from.
    pub layout: ImageLayout,
    /// For each element of a patch row, its column in the `O × C × k × k` weight.
    pub order: Vec<usize>,
    /// The block size when the images are first rearranged (space-to-depth), else `None`.
    block: Option<usize>,
    /// The geometry of the images as given.
    original: ConvGeometry,
}

impl PatchSource {
    /// The cheapest way to cut patches of `g` from images in `layout`: space-to-depth blocks for
    /// channels-first images when the stride divides the kernel and there is no padding, the
    /// images as they lie otherwise.
    pub fn new(g: &ConvGeometry, layout: ImageLayout) -> PatchSource {
        let (s, k) = (g.stride, g.kernel);
        if layout == ImageLayout::ChannelsFirst && s > 1 && k % s == 0 && g.padding == 0 {
            // The blocks the outputs read: (out − 1)·s + k pixels, i.e. out − 1 + k/s blocks.
            let (kb, c) = (k / s, g.channels);
            let blocks = (g.out_h - 1 + kb, g.out_w - 1 + kb);
            let geometry = ConvGeometry::new(c * s * s, blocks, kb, 1, 0)
                .expect("the block kernel fits the blocks");
            // Blocked patch element (by, bx, c, sy, sx) → PyTorch column (c, by·s + sy, bx·s + sx).
            let order = patch_order(&geometry, ImageLayout::ChannelsLast)
                .into_iter()
                .map(|col| {
                    // `col` indexes the blocked weight `O × (C·s²) × kb × kb`.
                    let (cb, rest) = (col / (kb * kb), col % (kb * kb));
                    let (by, bx) = (rest / kb, rest % kb);
                    let (ci, sy, sx) = (cb / (s * s), (cb / s) % s, cb % s);
                    (ci * k + by * s + sy) * k + bx * s + sx
                })
                .collect();
            return PatchSource {
                geometry,
                layout: ImageLayout::ChannelsLast,
                order,
                block: Some(s),
                original: *g,
            };
        }
        PatchSource {
            geometry: *g,
            layout,
            order: patch_order(g, layout),
            block: None,
            original: *g,
        }
    }

    /// A cutter of patch rows from the batch `x` (images in the original geometry and layout),
    /// for one thread.
    pub fn cutter<'a, E: Float>(&'a self, x: &'a [E]) -> PatchCutter<'a, E> {
        assert_eq!(x.len() % self.original.input_len().max(1), 0);
        PatchCutter {
            source: self,
            x,
            block_image: None,
            blocks: Vec::new(),
        }
    }
}

/// Cuts patch rows of a batch for one thread. With space-to-depth it rearranges one image at a
/// time into a buffer of its own (147 KB for the Nature CNN's input: it stays in L2), instead of
/// a rearranged copy of the whole batch (19 MB at B = 128: allocating, writing and reading it
/// back left the layer no faster in alternating runs).
pub struct PatchCutter<'a, E> {
    source: &'a PatchSource,
    x: &'a [E],
    /// The image whose blocks `blocks` holds.
    block_image: Option<usize>,
    blocks: Vec<E>,
}

impl<E: Float> PatchCutter<'_, E> {
    /// Writes patch rows `rows` of the batch (row `r` is position `r mod positions` of image
    /// `r / positions`) into `out`, one row of `patch_len` after another.
    pub fn cut(&mut self, rows: Range<usize>, out: &mut [E]) {
        let src = self.source;
        let (g, kp) = (&src.geometry, src.geometry.patch_len());
        let Some(s) = src.block else {
            return im2row(g, src.layout, self.x, rows, out);
        };
        let (pos, len) = (g.positions(), src.original.input_len());
        let mut r = rows.start;
        while r < rows.end {
            let image = r / pos;
            let end = rows.end.min((image + 1) * pos);
            if self.block_image != Some(image) {
                let img = &self.x[image * len..(image + 1) * len];
                self.blocks.resize(g.input_len(), E::ZERO);
                // A block size known at compile time makes each run one vector move.
                match s {
                    2 => rearrange::<E, 2>(&src.original, g, img, &mut self.blocks),
                    4 => rearrange::<E, 4>(&src.original, g, img, &mut self.blocks),
                    _ => rearrange_any(&src.original, g, s, img, &mut self.blocks),
                }
                self.block_image = Some(image);
            }
            let local = r - image * pos..end - image * pos;
            let o = (r - rows.start) * kp..(end - rows.start) * kp;
            im2row(g, src.layout, &self.blocks, local, &mut out[o]);
            r = end;
        }
    }
}

/// One image `img` (channels-first, geometry `g`) into blocks of `S × S` pixels (`dst`,
/// channels-last, geometry `b`): channel `(c, sy, sx)` of block `(by, bx)` is pixel
/// `(by·S + sy, bx·S + sx)` of channel `c`. Written block by block, each block's channels of one
/// input channel at once (`S` runs of `S` values).
fn rearrange<E: Float, const S: usize>(
    g: &ConvGeometry,
    b: &ConvGeometry,
    img: &[E],
    dst: &mut [E],
) {
    let row_len = b.width * b.channels;
    for (by, out_row) in dst.chunks_exact_mut(row_len).enumerate() {
        for ci in 0..g.channels {
            let rows: [&[E]; S] =
                std::array::from_fn(|sy| &img[(ci * g.height + by * S + sy) * g.width..]);
            for (bx, block) in out_row.chunks_exact_mut(b.channels).enumerate() {
                let runs = &mut block[ci * S * S..(ci + 1) * S * S];
                for (run, row) in runs.chunks_exact_mut(S).zip(rows) {
                    let run: &mut [E; S] = run.try_into().expect("S values");
                    *run = row[bx * S..bx * S + S].try_into().expect("S values");
                }
            }
        }
    }
}

/// [`rearrange`] for a block size known only at run time.
fn rearrange_any<E: Float>(g: &ConvGeometry, b: &ConvGeometry, s: usize, img: &[E], dst: &mut [E]) {
    let row_len = b.width * b.channels;
    for (by, out_row) in dst.chunks_exact_mut(row_len).enumerate() {
        for ci in 0..g.channels {
            for (bx, block) in out_row.chunks_exact_mut(b.channels).enumerate() {
                let runs = &mut block[ci * s * s..(ci + 1) * s * s];
                for (sy, run) in runs.chunks_exact_mut(s).enumerate() {
                    let row = (ci * g.height + by * s + sy) * g.width + bx * s;
                    run.copy_from_slice(&img[row..row + s]);
                }
            }
        }
    }
}
