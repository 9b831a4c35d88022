//! A trainable tensor: its value and its accumulated gradient, as plain buffers.
//!
//! Values live behind an `Arc` so a dfdx backward closure can hold
//! them without copying; the optimiser writes through `Arc::make_mut`, which copies only while
//! such a holder is still alive.

use std::sync::{Arc, Mutex, MutexGuard};

use rand::Rng;

use crate::float::Float;
use crate::threads::{self, ELEMENTWISE_CHUNK};

/// A named parameter tensor (PyTorch name, e.g. `conv1.weight`) with its gradient.
#[derive(Debug)]
pub struct Param<E> {
    name: String,
    shape: Vec<usize>,
    value: Arc<Vec<E>>,
    grad: Arc<Mutex<Vec<E>>>,
}

impl<E: Float> Param<E> {
    /// A parameter with the given value; the gradient starts at zero.
    pub fn new(name: impl Into<String>, shape: &[usize], value: Vec<E>) -> Param<E> {
        assert_eq!(
            value.len(),
            shape.iter().product::<usize>(),
            "value does not match shape"
        );
        let n = value.len();
        Param {
            name: name.into(),
            shape: shape.to_vec(),
            value: Arc::new(value),
            grad: Arc::new(Mutex::new(vec![E::ZERO; n])),
        }
    }

    /// A parameter drawn uniformly from `[-bound, bound]` (PyTorch's default layer init uses
    /// `bound = 1/√fan_in` for both weight and bias).
    pub fn uniform(
        name: impl Into<String>,
        shape: &[usize],
        bound: f64,
        rng: &mut impl Rng,
    ) -> Param<E> {
        let n = shape.iter().product();
        let value = (0..n)
            .map(|_| E::cast(rng.gen_range(-bound..=bound)))
            .collect();
        Param::new(name, shape, value)
    }

    /// The parameter's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Prepends `prefix.` to the name.
    pub(crate) fn prefix_name(&mut self, prefix: &str) {
        self.name = format!("{prefix}.{}", self.name);
    }

    /// The tensor's shape (PyTorch order).
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.value.len()
    }

    /// Whether the tensor has no elements.
    pub fn is_empty(&self) -> bool {
        self.value.is_empty()
    }

    /// The current value.
    pub fn value(&self) -> &[E] {
        &self.value
    }

    /// Mutable access to the value (copies it first if a snapshot or a pending backward pass
    /// still shares it).
    pub fn value_mut(&mut self) -> &mut [E] {
        let value: &mut Vec<E> = Arc::make_mut(&mut self.value);
        value
    }

    /// A shared handle to the value, for backward closures and snapshots (no copy).
    pub(crate) fn shared_value(&self) -> Arc<Vec<E>> {
        self.value.clone()
    }

    /// The accumulated gradient (locked while the guard lives).
    pub fn grad(&self) -> MutexGuard<'_, Vec<E>> {
        self.grad.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A shared handle to the gradient buffer, for backward closures.
    pub(crate) fn shared_grad(&self) -> Arc<Mutex<Vec<E>>> {
        self.grad.clone()
    }

    /// Sets the gradient to zero (large gradients on all worker threads).
    pub fn zero_grad(&self) {
        let mut grad = self.grad();
        threads::map(grad.chunks_mut(ELEMENTWISE_CHUNK).collect(), |g| {
            g.fill(E::ZERO)
        });
    }
}

impl<E: Clone> Clone for Param<E> {
    /// A copy with its own gradient buffer; the value is shared until either side writes it.
    fn clone(&self) -> Param<E> {
        Param {
            name: self.name.clone(),
            shape: self.shape.clone(),
            value: self.value.clone(),
            grad: Arc::new(Mutex::new(
                self.grad.lock().unwrap_or_else(|e| e.into_inner()).clone(),
            )),
        }
    }
}
