//! Safetensors checkpoints: named `f32` tensors (PyTorch names and shapes) plus string metadata.
//!
//! A network saved alone has exactly the names of its PyTorch counterpart's `state_dict()`, so
//! `model.load_state_dict(safetensors.torch.load_file(path))` loads it.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::Context;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::param::Param;

/// An in-memory checkpoint: tensors by name, and metadata.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tensors {
    tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    metadata: BTreeMap<String, String>,
}

impl Tensors {
    /// An empty checkpoint.
    pub fn new() -> Tensors {
        Tensors::default()
    }

    /// Adds (or replaces) a tensor.
    pub fn insert(&mut self, name: &str, shape: &[usize], data: Vec<f32>) {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "{name}: data does not match shape"
        );
        self.tensors
            .insert(name.to_string(), (shape.to_vec(), data));
    }

    /// Adds every parameter under `{prefix}{name}` (prefix may be empty, or end with a dot).
    pub fn insert_params(&mut self, prefix: &str, params: &[&Param<f32>]) {
        for p in params {
            self.insert(
                &format!("{prefix}{}", p.name()),
                p.shape(),
                p.value().to_vec(),
            );
        }
    }

    /// Sets every parameter from `{prefix}{name}`; fails on a missing name or a wrong shape.
    pub fn load_params(&self, prefix: &str, params: &mut [&mut Param<f32>]) -> anyhow::Result<()> {
        for p in params.iter_mut() {
            let data = self.get_like(&format!("{prefix}{}", p.name()), p.shape())?;
            p.value_mut().copy_from_slice(data);
        }
        Ok(())
    }

    /// A tensor's shape and data.
    pub fn get(&self, name: &str) -> Option<(&[usize], &[f32])> {
        self.tensors
            .get(name)
            .map(|(s, d)| (s.as_slice(), d.as_slice()))
    }

    /// A tensor's data, checked to have `shape`.
    pub fn get_like(&self, name: &str, shape: &[usize]) -> anyhow::Result<&[f32]> {
        let (s, d) = self
            .get(name)
            .ok_or_else(|| anyhow::anyhow!("checkpoint has no tensor {name}"))?;
        anyhow::ensure!(
            s == shape,
            "tensor {name} has shape {s:?}, expected {shape:?}"
        );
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

    /// Writes a `.safetensors` file (little-endian `F32`).
    pub fn save(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let path = path.as_ref();
        let bytes: Vec<(&String, Vec<usize>, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(name, (shape, data))| {
                (
                    name,
                    shape.clone(),
                    data.iter().flat_map(|v| v.to_le_bytes()).collect(),
                )
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(name, shape, data)| {
                Ok((
                    name.as_str(),
                    TensorView::new(Dtype::F32, shape.clone(), data)?,
                ))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let metadata: Option<HashMap<String, String>> = (!self.metadata.is_empty()).then(|| {
            self.metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        let bytes = safetensors::serialize(views, &metadata)
            .with_context(|| format!("writing {}", path.display()))?;
        std::fs::write(path, sorted_metadata(bytes)?)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Reads a `.safetensors` file of `F32` tensors.
    pub fn load(path: impl AsRef<Path>) -> anyhow::Result<Tensors> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let (_, header) = SafeTensors::read_metadata(&bytes)
            .with_context(|| format!("parsing {}", path.display()))?;
        let st = SafeTensors::deserialize(&bytes)
            .with_context(|| format!("parsing {}", path.display()))?;
        let mut out = Tensors::new();
        for (name, view) in st.tensors() {
            anyhow::ensure!(
                view.dtype() == Dtype::F32,
                "tensor {name} is {:?}, expected F32",
                view.dtype()
            );
            let data = view
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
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

/// `bytes` (a serialised safetensors file) with the `__metadata__` entries of its header in key
/// order. safetensors writes them in a `HashMap`'s order, which changes from process to process;
/// sorted, equal tensors and metadata give byte-equal files. The header keeps its length (the
/// same text in another order, padded with spaces as safetensors pads it), so the tensors'
/// offsets stay as they are.
fn sorted_metadata(mut bytes: Vec<u8>) -> anyhow::Result<Vec<u8>> {
    let n = u64::from_le_bytes(bytes[..8].try_into()?) as usize;
    let mut header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n])?;
    let Some(meta) = header.remove("__metadata__") else {
        return Ok(bytes);
    };
    let meta: BTreeMap<String, String> = serde_json::from_value(meta)?;
    let mut sorted = serde_json::Map::new();
    sorted.insert("__metadata__".to_string(), serde_json::to_value(meta)?);
    sorted.extend(header);
    let mut text = serde_json::to_vec(&sorted)?;
    anyhow::ensure!(
        text.len() <= n,
        "internal: a sorted safetensors header grew"
    );
    text.resize(n, b' ');
    bytes[8..8 + n].copy_from_slice(&text);
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_tensors_and_metadata_give_byte_equal_files_that_load_back() {
        let dir = std::env::temp_dir().join(format!("rlrt-nn-checkpoint-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut t = Tensors::new();
        t.insert("b.weight", &[2], vec![1.0, -2.0]);
        t.insert("a.weight", &[1, 3], vec![0.5, 0.25, 4.0]);
        for (k, v) in [
            ("seed", "16321088486487694816"),
            ("batches", "5"),
            ("latent", "32"),
        ] {
            t.set_metadata(k, v);
        }
        // Each save builds a HashMap of its own, with its own random order.
        let files: Vec<Vec<u8>> = (0..16)
            .map(|i| {
                let path = dir.join(format!("t{i}.safetensors"));
                t.save(&path).unwrap();
                std::fs::read(&path).unwrap()
            })
            .collect();
        assert!(files.iter().all(|f| f == &files[0]));
        let back = Tensors::load(dir.join("t0.safetensors")).unwrap();
        assert_eq!(back.metadata("latent"), Some("32"));
        assert_eq!(back.metadata("seed"), Some("16321088486487694816"));
        let st = SafeTensors::deserialize(&files[0]).unwrap();
        assert_eq!(st.tensor("a.weight").unwrap().shape(), &[1, 3]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
