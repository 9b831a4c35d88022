//! The dfdx glue: turns a plain-buffer forward/backward pair into a dfdx op on a tape.
//!
//! Uses dfdx's public API only: `split_tape`, `ghost`, `Tape::add_backward_op`,
//! `Gradients::get_or_alloc_mut`, `put_tape`.

use dfdx::prelude::*;

use crate::float::Float;

/// Reads a tensor's elements in row-major order.
pub(crate) fn read<S: Shape, E: Float, T>(x: &Tensor<S, E, Cpu, T>) -> Vec<E> {
    let mut buf = vec![E::ZERO; x.shape().num_elements()];
    x.copy_into(&mut buf);
    buf
}

/// Applies an op to `x`: `forward` maps the input elements to the output elements (of shape
/// `out_shape`) and returns a backward function, called only when `x` carries a tape; that
/// function maps the output gradient to the input gradient (or `None` when the input needs none).
pub(crate) fn apply<S, O, E, T, F, B>(
    x: Tensor<S, E, Cpu, T>,
    out_shape: O,
    forward: F,
) -> Tensor<O, E, Cpu, T>
where
    S: Shape,
    O: Shape,
    E: Float,
    T: Tape<E, Cpu>,
    F: FnOnce(Vec<E>, bool) -> (Vec<E>, Option<B>),
    B: 'static + FnOnce(Vec<E>) -> Option<Vec<E>>,
{
    let x = x.contiguous();
    let (x, mut tape) = x.split_tape();
    let (y, backward) = forward(read(&x), T::OWNS_TAPE);
    assert_eq!(
        y.len(),
        out_shape.num_elements(),
        "op produced the wrong number of elements"
    );
    let out = x.device().tensor_from_vec(y, out_shape);
    if let Some(backward) = backward {
        let x_ghost = x.ghost();
        let out_ghost = out.ghost();
        tape.add_backward_op(move |grads| {
            let dy: Vec<E> = grads.get_or_alloc_mut(&out_ghost)?.to_vec();
            if let Some(dx) = backward(dy) {
                let gx = grads.get_or_alloc_mut(&x_ghost)?;
                gx.iter_mut().zip(dx).for_each(|(g, d)| *g += d);
            }
            Ok(())
        });
    }
    out.put_tape(tape)
}

/// Starts a fresh tape at an op whose input is plain data (no gradient wanted for it): wraps `y`
/// (of shape `out_shape`) in a tensor that carries a new tape with `backward`, which receives the
/// output gradient.
pub(crate) fn leaf<O, E, B>(
    out_shape: O,
    y: Vec<E>,
    backward: B,
) -> Tensor<O, E, Cpu, OwnedTape<E, Cpu>>
where
    O: Shape,
    E: Float,
    B: 'static + FnOnce(Vec<E>),
{
    assert_eq!(
        y.len(),
        out_shape.num_elements(),
        "op produced the wrong number of elements"
    );
    let out = Cpu::default().tensor_from_vec(y, out_shape);
    let (out, mut tape) = out.leaky_traced().split_tape();
    let out_ghost = out.ghost();
    tape.add_backward_op(move |grads| {
        let dy: Vec<E> = grads.get_or_alloc_mut(&out_ghost)?.to_vec();
        backward(dy);
        Ok(())
    });
    out.put_tape(tape)
}
