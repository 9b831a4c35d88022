//! Safetensors checkpoints: named tensors of one element type ([`Element`]: `f32` for networks,
//! `f64` for the World Models controller and CMA-ES state) plus string metadata.
//!
//! A network saved alone has exactly the names of its PyTorch counterpart's `state_dict()`, so
//! `model.load_state_dict(safetensors.torch.load_file(path))` loads it.

use std::collections::BTreeMap;
use std::fmt::Debug;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::Context;
use safetensors::tensor::{Dtype, SafeTensors, TensorInfo};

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

    /// Writes a `.safetensors` file of little-endian [`Element::DTYPE`] tensors. The header is
    /// the one `safetensors::serialize` writes (metadata first, then the tensors in name order),
    /// except that the metadata keys are in sorted order, so the same checkpoint always gives
    /// the same bytes.
    pub fn save(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let path = path.as_ref();
        let write = || -> anyhow::Result<()> {
            let header = self.header()?;
            let mut w = BufWriter::new(File::create(path)?);
            w.write_all(&(header.len() as u64).to_le_bytes())?;
            w.write_all(&header)?;
            let mut raw = Vec::new();
            for (_, data) in self.tensors.values() {
                raw.clear();
                data.iter().for_each(|v| v.put_le(&mut raw));
                w.write_all(&raw)?;
            }
            w.into_inner().map_err(|e| e.into_error())?;
            Ok(())
        };
        write().with_context(|| format!("writing {}", path.display()))
    }

    /// The JSON header: `__metadata__` (when there is metadata) and each tensor's dtype, shape
    /// and byte range, padded with spaces to a multiple of 8 bytes.
    fn header(&self) -> anyhow::Result<Vec<u8>> {
        let mut entries = Vec::with_capacity(self.tensors.len() + 1);
        if !self.metadata.is_empty() {
            entries.push(format!(
                "\"__metadata__\":{}",
                serde_json::to_string(&self.metadata)?
            ));
        }
        let mut offset = 0;
        for (name, (shape, data)) in &self.tensors {
            let len = std::mem::size_of_val(data.as_slice());
            let info = TensorInfo {
                dtype: E::DTYPE,
                shape: shape.clone(),
                data_offsets: (offset, offset + len),
            };
            offset += len;
            entries.push(format!(
                "{}:{}",
                serde_json::to_string(name)?,
                serde_json::to_string(&info)?
            ));
        }
        let mut header = format!("{{{}}}", entries.join(",")).into_bytes();
        header.resize(header.len().next_multiple_of(8), b' ');
        Ok(header)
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
    use safetensors::tensor::TensorView;
    use std::collections::HashMap;
    use std::path::PathBuf;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!(
            "rlrt-nn-checkpoint-{}-{name}.safetensors",
            std::process::id()
        ))
    }

    /// What `safetensors::serialize` writes for `t` (the library's own writer).
    fn library_bytes<E: Element>(t: &Tensors<E>) -> Vec<u8> {
        let raw: Vec<(&str, &[usize], Vec<u8>)> = t
            .tensors
            .iter()
            .map(|(name, (shape, data))| {
                let mut raw = Vec::new();
                data.iter().for_each(|v| v.put_le(&mut raw));
                (name.as_str(), shape.as_slice(), raw)
            })
            .collect();
        let views: Vec<(&str, TensorView<'_>)> = raw
            .iter()
            .map(|(name, shape, raw)| {
                (
                    *name,
                    TensorView::new(E::DTYPE, shape.to_vec(), raw).unwrap(),
                )
            })
            .collect();
        let metadata: Option<HashMap<String, String>> = (!t.metadata.is_empty()).then(|| {
            t.metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        safetensors::serialize(views, &metadata).unwrap()
    }

    fn saved_bytes<E: Element>(t: &Tensors<E>, name: &str) -> Vec<u8> {
        let path = temp(name);
        t.save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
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

    #[test]
    fn the_file_is_what_the_safetensors_library_writes() {
        // With at most one metadata key the library's header is fully determined: ours must be
        // the same bytes.
        let mut t = Tensors::<f32>::new();
        t.insert("b", &[2], vec![1.0, -2.0]);
        t.insert("a.weight", &[2, 2], vec![0.5, 0.25, -0.0, 3.0]);
        t.insert("Z", &[0], Vec::new());
        assert_eq!(saved_bytes(&t, "lib0"), library_bytes(&t));
        t.set_metadata("adam.step", "12");
        assert_eq!(saved_bytes(&t, "lib1"), library_bytes(&t));
        let mut t = Tensors::<f64>::new();
        t.insert("mean", &[3], vec![1.0, 2.0, 3.0]);
        assert_eq!(saved_bytes(&t, "lib2"), library_bytes(&t));
        assert_eq!(
            saved_bytes(&Tensors::<f32>::new(), "lib3"),
            library_bytes(&Tensors::<f32>::new())
        );
    }

    #[test]
    fn metadata_is_written_in_key_order() {
        let mut a = Tensors::<f32>::new();
        a.insert("w", &[1], vec![1.0]);
        let mut b = a.clone();
        for (k, v) in [("z_dim", "32"), ("action_dim", "3"), ("gaussians", "5")] {
            a.set_metadata(k, v);
        }
        for (k, v) in [("gaussians", "5"), ("z_dim", "32"), ("action_dim", "3")] {
            b.set_metadata(k, v);
        }
        let bytes = saved_bytes(&a, "meta-a");
        assert_eq!(bytes, saved_bytes(&b, "meta-b"));
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            text.contains(
                r#"{"__metadata__":{"action_dim":"3","gaussians":"5","z_dim":"32"},"w":"#
            ),
            "{text}"
        );
        // The library reads it back.
        let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
        assert_eq!(header.metadata().as_ref().unwrap().len(), 3);
        SafeTensors::deserialize(&bytes).unwrap();
    }
}
