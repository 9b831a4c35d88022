//! Safetensors checkpoints: named tensors of one element type ([`Element`]: `f32` for networks,
//! `f64` for the World Models controller and CMA-ES state) plus string metadata.
//!
//! A network saved alone has exactly the names of its PyTorch counterpart's `state_dict()`, so
//! `model.load_state_dict(safetensors.torch.load_file(path))` loads it.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Debug;
use std::path::Path;

use anyhow::Context;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::float::Float;
use crate::param::Param;

/// An element type a checkpoint stores, little-endian, as the safetensors dtype [`Element::DTYPE`].
pub trait Element: Copy + Debug + PartialEq + 'static {
    /// The safetensors dtype of the stored tensors.
    const DTYPE: Dtype;
    /// Appends the little-endian bytes of `self` to `out`.
    fn put_le(self, out: &mut Vec<u8>);
    /// The element whose little-endian bytes are `bytes` (exactly `size_of::<Self>()` of them).
    fn from_le(bytes: &[u8]) -> Self;
}

macro_rules! element {
    ($t:ty, $dtype:ident) => {
        impl Element for $t {
            const DTYPE: Dtype = Dtype::$dtype;
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn from_le(bytes: &[u8]) -> Self {
                <$t>::from_le_bytes(bytes.try_into().expect("one element's bytes"))
            }
        }
    };
}

element!(f32, F32);
element!(f64, F64);

/// An in-memory checkpoint: tensors of element type `E` by name, and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensors<E = f32> {
    tensors: BTreeMap<String, (Vec<usize>, Vec<E>)>,
    metadata: BTreeMap<String, String>,
}

impl<E> Default for Tensors<E> {
    fn default() -> Tensors<E> {
        Tensors {
            tensors: BTreeMap::new(),
            metadata: BTreeMap::new(),
        }
    }
}

impl<E: Element> Tensors<E> {
    /// An empty checkpoint.
    pub fn new() -> Tensors<E> {
        Tensors::default()
    }

    /// Adds (or replaces) a tensor; `data` must hold the product of `shape` values.
    pub fn insert(&mut self, name: &str, shape: &[usize], data: Vec<E>) {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "{name}: data does not match shape {shape:?}"
        );
        self.tensors
            .insert(name.to_string(), (shape.to_vec(), data));
    }

    /// A tensor's shape and data.
    pub fn get(&self, name: &str) -> Option<(&[usize], &[E])> {
        self.tensors
            .get(name)
            .map(|(s, d)| (s.as_slice(), d.as_slice()))
    }

    /// A tensor's shape, if there is a tensor of that name.
    pub fn shape(&self, name: &str) -> Option<&[usize]> {
        self.get(name).map(|(s, _)| s)
    }

    /// A tensor's data, checked to have `shape`.
    pub fn get_like(&self, name: &str, shape: &[usize]) -> anyhow::Result<&[E]> {
        let (s, d) = self
            .get(name)
            .ok_or_else(|| anyhow::anyhow!("checkpoint has no tensor `{name}`"))?;
        check_shape(name, s, shape)?;
        Ok(d)
    }

    /// Takes a tensor's data out, checked to have `shape` (no copy).
    pub fn take(&mut self, name: &str, shape: &[usize]) -> anyhow::Result<Vec<E>> {
        let (s, d) = self
            .tensors
            .remove(name)
            .ok_or_else(|| anyhow::anyhow!("checkpoint has no tensor `{name}`"))?;
        check_shape(name, &s, shape)?;
        Ok(d)
    }

    /// Tensor names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// Sets a metadata entry.
    pub fn set_metadata(&mut self, key: &str, value: &str) {
        self.metadata.insert(key.to_string(), value.to_string());
    }

    /// A metadata entry.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// Writes a `.safetensors` file of little-endian [`Element::DTYPE`] tensors (with a
    /// metadata section only when there is metadata).
    pub fn save(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let path = path.as_ref();
        let bytes: Vec<(&String, Vec<usize>, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(name, (shape, data))| {
                let mut raw = Vec::with_capacity(std::mem::size_of_val(data.as_slice()));
                data.iter().for_each(|v| v.put_le(&mut raw));
                (name, shape.clone(), raw)
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(name, shape, data)| {
                Ok((
                    name.as_str(),
                    TensorView::new(E::DTYPE, shape.clone(), data)?,
                ))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let metadata: Option<HashMap<String, String>> = (!self.metadata.is_empty()).then(|| {
            self.metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        safetensors::serialize_to_file(views, &metadata, path)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }

    /// Reads a `.safetensors` file whose tensors are all [`Element::DTYPE`].
    pub fn load(path: impl AsRef<Path>) -> anyhow::Result<Tensors<E>> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let (_, header) = SafeTensors::read_metadata(&bytes)
            .with_context(|| format!("parsing {}", path.display()))?;
        let st = SafeTensors::deserialize(&bytes)
            .with_context(|| format!("parsing {}", path.display()))?;
        let mut out = Tensors::new();
        for (name, view) in st.tensors() {
            anyhow::ensure!(
                view.dtype() == E::DTYPE,
                "{}: tensor `{name}` is {:?}, expected {:?}",
                path.display(),
                view.dtype(),
                E::DTYPE
            );
            let data = view
                .data()
                .chunks_exact(std::mem::size_of::<E>())
                .map(E::from_le)
                .collect();
            out.insert(&name, view.shape(), data);
        }
        if let Some(meta) = header.metadata() {
            for (k, v) in meta {
                out.set_metadata(k, v);
            }
        }
        Ok(out)
    }
}

impl<E: Element + Float> Tensors<E> {
    /// Adds every parameter under `{prefix}{name}` (prefix may be empty, or end with a dot).
    pub fn insert_params(&mut self, prefix: &str, params: &[&Param<E>]) {
        for p in params {
            self.insert(
                &format!("{prefix}{}", p.name()),
                p.shape(),
                p.value().to_vec(),
            );
        }
    }

    /// Sets every parameter from `{prefix}{name}`; fails on a missing name or a wrong shape.
    pub fn load_params(&self, prefix: &str, params: &mut [&mut Param<E>]) -> anyhow::Result<()> {
        for p in params.iter_mut() {
            let data = self.get_like(&format!("{prefix}{}", p.name()), p.shape())?;
            p.value_mut().copy_from_slice(data);
        }
        Ok(())
    }
}

/// Fails unless tensor `name`'s shape `actual` is `expected`.
fn check_shape(name: &str, actual: &[usize], expected: &[usize]) -> anyhow::Result<()> {
    anyhow::ensure!(
        actual == expected,
        "tensor `{name}` has shape {actual:?}, expected {expected:?}"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!(
            "rlrt-nn-checkpoint-{}-{name}.safetensors",
            std::process::id()
        ))
    }

    #[test]
    fn f32_and_f64_round_trip_bit_for_bit_with_their_metadata() {
        let mut a = Tensors::<f64>::new();
        a.insert("m", &[2, 3], vec![0.1, -2.5, 1e-300, f64::MAX, -0.0, 3.0]);
        a.insert("empty", &[0, 4], Vec::new());
        let path = temp("f64");
        a.save(&path).unwrap();
        let b = Tensors::<f64>::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(a, b);
        assert_eq!(b.get("m").unwrap().1[4].to_bits(), (-0.0f64).to_bits());

        let mut a = Tensors::<f32>::new();
        a.insert("w", &[3], vec![f32::MIN_POSITIVE / 2.0, -1.5, f32::MAX]);
        a.set_metadata("step", "7");
        let path = temp("f32");
        a.save(&path).unwrap();
        let b = Tensors::<f32>::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(a, b);
        assert_eq!(b.metadata("step"), Some("7"));
    }

    #[test]
    fn shapes_and_names_are_checked() {
        let mut t = Tensors::<f64>::new();
        t.insert("m", &[2, 3], vec![0.0; 6]);
        assert_eq!(t.shape("m"), Some(&[2, 3][..]));
        assert!(t.get_like("m", &[3, 2]).is_err());
        assert!(t.take("m", &[3, 2]).is_err());
        assert!(t.take("missing", &[1]).is_err());
        let mut t = Tensors::<f64>::new();
        t.insert("m", &[2, 3], vec![1.0; 6]);
        assert_eq!(t.take("m", &[2, 3]).unwrap(), vec![1.0; 6]);
        assert_eq!(t.names().count(), 0, "take removes the tensor");
    }

    #[test]
    fn a_file_of_another_element_type_is_refused() {
        let mut t = Tensors::<f64>::new();
        t.insert("x", &[1], vec![1.0]);
        let path = temp("dtype");
        t.save(&path).unwrap();
        let err = Tensors::<f32>::load(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        let msg = format!("{err:#}");
        assert!(msg.contains("is F64, expected F32"), "{msg}");
    }
}
