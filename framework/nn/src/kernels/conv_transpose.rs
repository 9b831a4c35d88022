//! Batched 2-D transposed convolution, forward and backward.
//!
//! A transposed convolution is the adjoint of a convolution — the one from its output image back
//! to its input positions — so its passes are that convolution's passes, swapped:
//! its forward pass is the convolution's input gradient ([`backward_rows`] with only the data
//! part), its input gradient the convolution's forward pass, and its weight gradient the
//! convolution's weight gradient with the roles of image and output gradient exchanged. The
//! weight `I × O × k × k` is exactly the adjoint convolution's (`I` outputs, `O` inputs).

use super::activation::Activation;
use super::conv::{add_into, as_rows, backward_rows, conv2d_forward, MANY_POSITIONS};
use super::geometry::ConvGeometry;
use super::layout::{transpose_images, ImageLayout};
use crate::bf16::Isa;
use crate::float::Float;
use crate::threads;

/// `y = act(conv_transpose2d(x, w) + b)` for a batch of images.
///
/// `g` is the geometry of the *adjoint* convolution, the one from the output back to the input:
/// `g.channels × g.height × g.width` is the output image (`O × H' × W'`), `g.out_h × g.out_w` the
/// input's spatial size. `x`: `n` images of `I × g.out_h × g.out_w` in `x_layout`; `w`:
/// `I × O × k × k`; `b`: `O`; `y`: `n` images of `O × H' × W'` in `y_layout`.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
#[allow(clippy::too_many_arguments)]
pub fn conv_transpose2d_forward<E: Float>(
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
    let (kp, pos, o) = (g.patch_len(), g.positions(), g.channels);
    assert_eq!(b.len(), o);
    let ci = w.len() / kp;
    assert_eq!(w.len(), ci * kp);
    let n = x.len() / (ci * pos);
    assert_eq!(x.len(), n * ci * pos);
    assert_eq!(y.len(), n * g.input_len());
    let rows = as_rows(x, x_layout, ci, pos);
    if y_layout == ImageLayout::ChannelsFirst && pos >= MANY_POSITIONS {
        // Summing patch rows into channels-last images is the faster way (runs of `k · O`
        // values instead of `k`), and transposing the result costs less than the difference.
        // (With few positions, rearranging the large weight for that would cost more.)
        let mut last = vec![E::ZERO; y.len()];
        backward_rows(
            isa,
            g,
            n,
            ci,
            &rows,
            None,
            Some((w, &mut last, ImageLayout::ChannelsLast)),
        );
        transpose_images(&last, g.height * g.width, o, y);
    } else {
        backward_rows(isa, g, n, ci, &rows, None, Some((w, &mut *y, y_layout)));
    }
    let ranges = threads::ranges(n, threads::num_threads());
    let parts = threads::split_mut(y, &ranges, g.input_len());
    let pixels = g.height * g.width;
    threads::map(parts, |part| {
        for img in part.chunks_exact_mut(g.input_len()) {
            match y_layout {
                ImageLayout::ChannelsFirst => {
                    for (plane, bias) in img.chunks_exact_mut(pixels).zip(b) {
                        plane.iter_mut().for_each(|v| *v += *bias);
                    }
                }
                ImageLayout::ChannelsLast => {
                    for pixel in img.chunks_exact_mut(o) {
                        add_into(pixel, b);
                    }
                }
            }
        }
        act.apply(part);
    });
}

/// Gradients of [`conv_transpose2d_forward`] (before its activation): given `dy` (in
/// `y_layout`), adds `∂/∂w` into `dw`, `∂/∂b` into `db`, and writes `∂/∂x` (in `x_layout`) into
/// `dx` when it is given.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
#[allow(clippy::too_many_arguments)]
pub fn conv_transpose2d_backward<E: Float>(
    isa: Isa,
    g: &ConvGeometry,
    x: &[E],
    x_layout: ImageLayout,
    w: &[E],
    dy: &[E],
    y_layout: ImageLayout,
    dx: Option<&mut [E]>,
    dw: &mut [E],
    db: &mut [E],
) {
    let (kp, pos, o) = (g.patch_len(), g.positions(), g.channels);
    let ci = w.len() / kp;
    let n = x.len() / (ci * pos);
    assert_eq!(dy.len(), n * g.input_len());
    assert_eq!(dw.len(), w.len());
    assert_eq!(db.len(), o);
    // db: the sum of dy over the pixels of every image.
    let dy_rows = as_rows(dy, y_layout, o, g.height * g.width);
    let ranges = threads::ranges(n * g.height * g.width, threads::num_threads());
    let sums = threads::map(ranges, |r| {
        let mut s = vec![E::ZERO; o];
        for pixel in dy_rows[r.start * o..r.end * o].chunks_exact(o) {
            add_into(&mut s, pixel);
        }
        s
    });
    sums.iter().for_each(|s| add_into(db, s));
    // As in the forward pass, channels-last images are the faster ones to cut into patches;
    // `dy_rows` is dy channels-last.
    let (dy, y_layout) = if pos >= MANY_POSITIONS {
        (&dy_rows[..], ImageLayout::ChannelsLast)
    } else {
        (dy, y_layout)
    };
    // dW: the adjoint convolution's weight gradient, with dy as its image and x as its output
    // gradient.
    let x_rows = as_rows(x, x_layout, ci, pos);
    backward_rows(isa, g, n, ci, &x_rows, Some((dy, y_layout, dw)), None);
    // dx: the adjoint convolution of dy.
    if let Some(dx) = dx {
        assert_eq!(dx.len(), x.len());
        let zero = vec![E::ZERO; ci];
        conv2d_forward(
            isa,
            g,
            dy,
            y_layout,
            w,
            &zero,
            Activation::Identity,
            dx,
            x_layout,
        );
    }
}
