//! Named `f64` arrays in a safetensors file: the CMA-ES state and the controller population of a
//! World Models checkpoint.

use anyhow::{ensure, Context};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::BTreeMap;
use std::path::Path;

/// Named `f64` arrays, each with its shape.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Arrays {
    arrays: BTreeMap<String, (Vec<usize>, Vec<f64>)>,
}

impl Arrays {
    /// No arrays.
    pub fn new() -> Arrays {
        Arrays::default()
    }

    /// Adds (or replaces) an array; `data` must hold the product of `shape` values.
    pub fn insert(&mut self, name: &str, shape: &[usize], data: Vec<f64>) {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "{name}: data does not match shape {shape:?}"
        );
        self.arrays.insert(name.to_string(), (shape.to_vec(), data));
    }

    /// The shape of an array, if there is one of that name.
    pub fn shape(&self, name: &str) -> Option<&[usize]> {
        self.arrays.get(name).map(|(s, _)| s.as_slice())
    }

    /// Takes an array out, checked to have `shape`.
    pub fn take(&mut self, name: &str, shape: &[usize]) -> anyhow::Result<Vec<f64>> {
        let (s, data) = self
            .arrays
            .remove(name)
            .with_context(|| format!("no array `{name}`"))?;
        ensure!(
            s == shape,
            "array `{name}` has shape {s:?}, expected {shape:?}"
        );
        Ok(data)
    }

    /// Writes the arrays as a safetensors file of little-endian `F64` tensors.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let bytes: Vec<(&str, &[usize], Vec<u8>)> = self
            .arrays
            .iter()
            .map(|(name, (shape, data))| {
                let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
                (name.as_str(), shape.as_slice(), raw)
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(name, shape, raw)| {
                Ok((*name, TensorView::new(Dtype::F64, shape.to_vec(), raw)?))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        safetensors::serialize_to_file(views, &None, path)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Reads a file written by [`Arrays::save`].
    pub fn load(path: &Path) -> anyhow::Result<Arrays> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let st = SafeTensors::deserialize(&bytes)
            .with_context(|| format!("{} is not a safetensors file", path.display()))?;
        let mut out = Arrays::new();
        for (name, view) in st.tensors() {
            ensure!(
                view.dtype() == Dtype::F64,
                "{}: array `{name}` is {:?}, expected F64",
                path.display(),
                view.dtype()
            );
            let data = view
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8 bytes")))
                .collect();
            out.insert(&name, view.shape(), data);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_round_trip_bit_for_bit_and_check_shapes() {
        let path =
            std::env::temp_dir().join(format!("rlrt-wm-arrays-{}.safetensors", std::process::id()));
        let mut a = Arrays::new();
        a.insert("m", &[2, 3], vec![0.1, -2.5, 1e-300, f64::MAX, -0.0, 3.0]);
        a.insert("empty", &[0, 4], Vec::new());
        a.save(&path).unwrap();
        let mut b = Arrays::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(a, b);
        assert!(b.take("m", &[3, 2]).is_err());
        assert_eq!(b.take("empty", &[0, 4]).unwrap(), Vec::<f64>::new());
        assert!(b.take("missing", &[1]).is_err());
    }
}
