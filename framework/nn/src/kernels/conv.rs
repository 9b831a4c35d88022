//! Batched 2-D convolution (im2row + gemm), forward and backward.
//!
//! The patches of the batch are the rows of one tall matrix (`im2row`, through a
//! [`PatchSource`], which reads strided first layers as space-to-depth blocks): row `r` is output
//! position `r mod positions` of image `r / positions`. The forward pass is then `Y = P · W'ᵀ`, a
//! channels-last output (rows = positions, columns = output channels), computed in chunks of at
//! least [`CHUNK_ROWS`] rows spread over the worker threads; a channels-first output is that
//! result transposed per image. `W'` is the weight with its columns in the patch order
//! ([`patch_order`]).
//!
//! The backward pass splits the batch by whole images (each thread owns its images' input
//! gradient): `dW'ᵀ += Pᵀ · dY`, `db += Σ_rows dY`, and `dP = dY · W'`, summed back into the input
//! gradient by [`row2im`]. Weight and bias gradients are summed per thread and then added in
//! thread order, so results depend on the thread count only.

use std::borrow::Cow;

use super::activation::Activation;
use super::gemm::{matmul_on, Layout};
use super::geometry::ConvGeometry;
use super::im2row::{patch_order, row2im};
use super::layout::{transpose, transpose_images, ImageLayout};
use super::space_to_depth::PatchSource;
use crate::bf16::Isa;
use crate::float::Float;
use crate::threads;

/// Least number of patch rows one thread multiplies at a time: from about 256 rows on, the
/// products run at full speed on every layer of the Nature CNN and the VAE, and a chunk of that
/// size stays in L2.
pub const CHUNK_ROWS: usize = 256;

/// `acc += part`, element-wise.
pub(super) fn add_into<E: Float>(acc: &mut [E], part: &[E]) {
    acc.iter_mut().zip(part).for_each(|(a, p)| *a += *p);
}

/// Layers with fewer output positions than this per image multiply the weight as it lies
/// instead of rearranging it: their weight is large next to their work (the VAE's first decoder
/// layer has 3.3 M weights for one position per image; the book's performance chapter has the
/// measurement).
pub const MANY_POSITIONS: usize = 16;

/// The weight `w` (`O × kp`, PyTorch order) with its columns in patch order (`W'`): `w` itself
/// for channels-first patches.
fn patch_ordered_weight<'a, E: Float>(w: &'a [E], order: &[usize]) -> Cow<'a, [E]> {
    if order.iter().enumerate().all(|(i, &col)| i == col) {
        return Cow::Borrowed(w);
    }
    let kp = order.len();
    let mut ordered = vec![E::ZERO; w.len()];
    for (dst, src) in ordered.chunks_exact_mut(kp).zip(w.chunks_exact(kp)) {
        for (v, &col) in dst.iter_mut().zip(order) {
            *v = src[col];
        }
    }
    Cow::Owned(ordered)
}

/// Adds the rows of `rows` (`O × kp`, patch order) into `dw` (`O × kp`, PyTorch order): the
/// inverse of [`patch_ordered_weight`].
fn add_patch_ordered_rows<E: Float>(rows: &[E], order: &[usize], dw: &mut [E]) {
    let kp = order.len();
    for (dst, src) in dw.chunks_exact_mut(kp).zip(rows.chunks_exact(kp)) {
        for (v, &col) in src.iter().zip(order) {
            dst[col] += *v;
        }
    }
}

/// `W'ᵀ` (`patch_len × O`) for patches from `source`.
fn transposed_patch_weight<E: Float>(g: &ConvGeometry, source: &PatchSource, w: &[E]) -> Vec<E> {
    let wp = patch_ordered_weight(w, &source.order);
    let mut wt = vec![E::ZERO; w.len()];
    transpose(&wp, w.len() / g.patch_len(), g.patch_len(), &mut wt);
    wt
}

/// `y = act(conv2d(x, w) + b)` for a batch of `n` images.
///
/// `x`: `n` images of `C × H × W` in `x_layout`; `w`: `O × C × k × k`; `b`: `O`; `y`: `n` images
/// of `O × out_h × out_w` in `y_layout`.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
#[allow(clippy::too_many_arguments)]
pub fn conv2d_forward<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    x: &[E],
    x_layout: ImageLayout,
    w: &[E],
    b: &[E],
    act: Activation,
    y: &mut [E],
    y_layout: ImageLayout,
) {
    let (kp, o) = (g.patch_len(), b.len());
    assert_eq!(w.len(), o * kp);
    let source = PatchSource::new(g, x_layout);
    let (wt, wt_layout) = if g.positions() >= MANY_POSITIONS {
        (
            Cow::Owned(transposed_patch_weight(g, &source, w)),
            Layout::row_major(o),
        )
    } else {
        // W'ᵀ as W' lies: a little slower to multiply, but no transposition of a large weight.
        (
            patch_ordered_weight(w, &source.order),
            Layout::col_major(kp),
        )
    };
    forward_rows(isa, g, &source, x, (&wt, wt_layout), b, act, y, y_layout);
}

/// The forward pass on the patch rows of `x` (cut by `source`): `out = patches · W'ᵀ`, with `W'ᵀ` (`kp × O`) given
/// as a slice and its layout.
#[allow(clippy::too_many_arguments)]
fn forward_rows<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    source: &PatchSource,
    x: &[E],
    (wt, wt_layout): (&[E], Layout),
    b: &[E],
    act: Activation,
    y: &mut [E],
    y_layout: ImageLayout,
) {
    let (kp, pos, o) = (g.patch_len(), g.positions(), b.len());
    let n = x.len() / g.input_len();
    assert_eq!(x.len(), n * g.input_len());
    assert_eq!(wt.len(), o * kp);
    assert_eq!(y.len(), n * o * pos);
    let mut channels_last = match y_layout {
        ImageLayout::ChannelsLast => None,
        ImageLayout::ChannelsFirst => Some(vec![E::ZERO; y.len()]),
    };
    let out: &mut [E] = match channels_last.as_deref_mut() {
        Some(buf) => buf,
        None => &mut *y,
    };
    let rows = n * pos;
    // Each thread gets at least two chunks: waking a thread costs more than a smaller product
    // (batch-1 acting).
    let parts = threads::num_threads().min(rows / CHUNK_ROWS).max(1);
    let ranges = threads::ranges(rows, parts);
    let parts = threads::split_mut(out, &ranges, o);
    threads::map(ranges.into_iter().zip(parts).collect(), |(range, out)| {
        let chunk = CHUNK_ROWS.min(range.len());
        let mut patches = vec![E::ZERO; chunk * kp];
        let mut cutter = source.cutter(x);
        for (r0, out) in range.clone().step_by(chunk).zip(out.chunks_mut(chunk * o)) {
            let m = out.len() / o;
            let p = &mut patches[..m * kp];
            cutter.cut(r0..r0 + m, p);
            // out (m × o) = patches (m × kp) · W'ᵀ (kp × o)
            matmul_on(
                isa,
                (m, o, kp),
                out,
                Layout::row_major(o),
                false,
                p,
                Layout::row_major(kp),
                wt,
                wt_layout,
            );
            for row in out.chunks_exact_mut(o) {
                add_into(row, b);
            }
            act.apply(out);
        }
    });
    if let Some(buf) = channels_last {
        transpose_images(&buf, pos, o, y);
    }
}

/// Gradients of [`conv2d_forward`] (before its activation): given `dy` (in `dy_layout`), adds
/// `∂/∂w` into `dw`, `∂/∂b` into `db`, and writes `∂/∂x` (in `x_layout`) into `dx` when given.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
#[allow(clippy::too_many_arguments)]
pub fn conv2d_backward<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    x: &[E],
    x_layout: ImageLayout,
    w: &[E],
    dy: &[E],
    dy_layout: ImageLayout,
    dx: Option<&mut [E]>,
    dw: &mut [E],
    db: &mut [E],
) {
    let o = db.len();
    let n = x.len() / g.input_len();
    assert_eq!(dy.len(), n * o * g.positions());
    assert_eq!(dw.len(), o * g.patch_len());
    let rows = as_rows(dy, dy_layout, o, g.positions());
    let data = dx.map(|dx| (w, dx, x_layout));
    let dbt = backward_rows(isa, g, n, o, &rows, Some((x, x_layout, dw)), data);
    add_into(db, &dbt);
}

/// Images of `channels × positions` values in `layout` as the rows of one matrix (`n·positions ×
/// channels`): the data itself when channels-last, else a transposed copy.
pub(super) fn as_rows<E: Float>(
    x: &[E],
    layout: ImageLayout,
    channels: usize,
    positions: usize,
) -> Cow<'_, [E]> {
    match layout {
        ImageLayout::ChannelsLast => Cow::Borrowed(x),
        ImageLayout::ChannelsFirst => {
            let mut rows = vec![E::ZERO; x.len()];
            transpose_images(x, channels, positions, &mut rows);
            Cow::Owned(rows)
        }
    }
}

/// The backward pass of a convolution with `o` output channels, on its output gradient as rows
/// `dy` (`n·positions × o`); returns the bias gradient. With `images` (the convolution's input,
/// its layout, and the weight gradient `O × kp` in PyTorch order), adds the weight gradient; with
/// `data` (the weight in PyTorch order, the input gradient to write, and its layout), writes the
/// input gradient. A transposed convolution's forward pass is the second alone.
pub(super) fn backward_rows<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    n: usize,
    o: usize,
    dy: &[E],
    images: Option<(&[E], ImageLayout, &mut [E])>,
    data: Option<(&[E], &mut [E], ImageLayout)>,
) -> Vec<E> {
    let (kp, pos) = (g.patch_len(), g.positions());
    assert_eq!(dy.len(), n * pos * o);
    // With many positions, dW'ᵀ (kp × o) is the faster product; with few, dW' (o × kp) needs no
    // transposition of a large weight gradient afterwards.
    let transposed = pos >= MANY_POSITIONS;
    let (wp, dx, dx_layout) = match data {
        Some((w, dx, layout)) => {
            assert_eq!(w.len(), o * kp);
            let wp = patch_ordered_weight(w, &patch_order(g, layout));
            (Some(wp), Some(dx), layout)
        }
        None => (None, None, ImageLayout::default()),
    };
    let (images, dw) = match images {
        Some((x, layout, dw)) => {
            assert_eq!(dw.len(), o * kp);
            (Some((x, PatchSource::new(g, layout))), Some(dw))
        }
        None => (None, None),
    };
    let ranges = threads::ranges(n, threads::num_threads());
    let dx_parts = optional_parts(dx, &ranges, g.input_len());
    let per_chunk = CHUNK_ROWS.div_ceil(pos.max(1)).max(1);
    let partials = threads::map(
        ranges.into_iter().zip(dx_parts).collect(),
        |(range, mut dx)| {
            let mut pdw = vec![E::ZERO; if images.is_some() { kp * o } else { 0 }];
            let mut pdb = vec![E::ZERO; o];
            let mut patches = vec![E::ZERO; per_chunk.min(range.len()) * pos * kp];
            let first = range.start;
            let mut cutter = images.as_ref().map(|(x, source)| source.cutter(x));
            for i0 in range.clone().step_by(per_chunk) {
                let count = per_chunk.min(range.end - i0);
                let m = count * pos;
                let p = &mut patches[..m * kp];
                let dyc = &dy[i0 * pos * o..(i0 * pos + m) * o];
                for row in dyc.chunks_exact(o) {
                    add_into(&mut pdb, row);
                }
                if let Some(cutter) = cutter.as_mut() {
                    cutter.cut(i0 * pos..i0 * pos + m, p);
                    add_weight_gradient(isa, transposed, (m, o, kp), &mut pdw, p, dyc);
                }
                if let (Some(dx), Some(wp)) = (dx.as_deref_mut(), wp.as_deref()) {
                    let dx = &mut dx[(i0 - first) * g.input_len()..];
                    write_input_gradient(isa, g, dx_layout, (count, o), p, dyc, wp, dx);
                }
            }
            (pdw, pdb)
        },
    );
    // Thread partials summed in thread order, then rearranged once.
    let (sum_w, sum_b) = sum_in_order(partials);
    if let (Some((_, source)), Some(dw)) = (images, dw) {
        let order = source.order;
        if transposed {
            let mut rows = vec![E::ZERO; sum_w.len()];
            transpose(&sum_w, kp, o, &mut rows);
            add_patch_ordered_rows(&rows, &order, dw);
        } else {
            add_patch_ordered_rows(&sum_w, &order, dw);
        }
    }
    sum_b
}

/// Adds the weight gradient of one chunk of `m` patch rows `p` (`m × kp`), whose output
/// gradient is `dy` (`m × o`), into the thread's `dw`: `dW'ᵀ` (`kp × o`) when `transposed`,
/// else `dW'` (`o × kp`).
#[inline(always)]
fn add_weight_gradient<E: Float>(
    isa: Isa,
    transposed: bool,
    (m, o, kp): (usize, usize, usize),
    dw: &mut [E],
    p: &[E],
    dy: &[E],
) {
    if transposed {
        // dW'ᵀ (kp × o) += patchesᵀ (kp × m) · dY (m × o)
        matmul_on(
            isa,
            (kp, o, m),
            dw,
            Layout::row_major(o),
            true,
            p,
            Layout::col_major(kp),
            dy,
            Layout::row_major(o),
        );
    } else {
        // dW' (o × kp) += dYᵀ (o × m) · patches (m × kp)
        matmul_on(
            isa,
            (o, kp, m),
            dw,
            Layout::row_major(kp),
            true,
            dy,
            Layout::col_major(o),
            p,
            Layout::row_major(kp),
        );
    }
}

/// Writes the input gradient of one chunk of `count` images, whose output gradient is `dy`
/// (`count·positions × o`, `o` output channels), into `dx` (from the chunk's first image on, in `dx_layout`), with
/// the weight `wp` in patch order (`o × kp`); `p` is the chunk's patch buffer, overwritten.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn write_input_gradient<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    dx_layout: ImageLayout,
    (count, o): (usize, usize),
    p: &mut [E],
    dy: &[E],
    wp: &[E],
    dx: &mut [E],
) {
    let (kp, pos) = (g.patch_len(), g.positions());
    let m = count * pos;
    // dP (m × kp) = dY (m × o) · W' (o × kp), reusing the patch buffer
    matmul_on(
        isa,
        (m, kp, o),
        p,
        Layout::row_major(kp),
        false,
        dy,
        Layout::row_major(o),
        wp,
        Layout::row_major(kp),
    );
    for j in 0..count {
        let k0 = j * g.input_len();
        let rows = &p[j * pos * kp..(j + 1) * pos * kp];
        row2im(g, dx_layout, rows, &mut dx[k0..k0 + g.input_len()]);
    }
}

/// The threads' (weight, bias) gradient partials summed in thread order, so that the result
/// depends on the thread count only.
fn sum_in_order<E: Float>(partials: Vec<(Vec<E>, Vec<E>)>) -> (Vec<E>, Vec<E>) {
    let mut partials = partials.into_iter();
    let (mut sum_w, mut sum_b) = partials.next().unwrap_or_default();
    for (pdw, pdb) in partials {
        add_into(&mut sum_w, &pdw);
        add_into(&mut sum_b, &pdb);
    }
    (sum_w, sum_b)
}

/// `dx` split into one part per range of images (`unit` elements each), or no parts at all.
pub(super) fn optional_parts<'a, E>(
    dx: Option<&'a mut [E]>,
    ranges: &[std::ops::Range<usize>],
    unit: usize,
) -> Vec<Option<&'a mut [E]>> {
    match dx {
        Some(dx) => {
            assert_eq!(dx.len(), ranges.last().map_or(0, |r| r.end) * unit);
            threads::split_mut(dx, ranges, unit)
                .into_iter()
                .map(Some)
                .collect()
        }
        None => ranges.iter().map(|_| None).collect(),
    }
}
