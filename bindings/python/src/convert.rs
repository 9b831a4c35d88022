//! Values between rlrt and Python: spaces as dicts, observations as NumPy arrays, `info` as dicts,
//! actions checked against the action space.

use crate::RlrtError;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3::IntoPyObjectExt;
use rlrt_core::{Action, DType, Info, Obs, ObsData, Space};

/// A space as a dict: `{"kind": "discrete", "n": n}` or
/// `{"kind": "box", "dtype": "uint8"|"float32", "shape": (...), "low": x, "high": y}`, where `low`
/// and `high` are lists (one per element, row-major) when the elements' bounds differ.
pub fn space<'py>(py: Python<'py>, space: &Space) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match space {
        Space::Discrete(n) => {
            d.set_item("kind", "discrete")?;
            d.set_item("n", *n)?;
        }
        Space::Box {
            dtype,
            shape,
            low,
            high,
            elementwise,
        } => {
            d.set_item("kind", "box")?;
            d.set_item(
                "dtype",
                match dtype {
                    DType::U8 => "uint8",
                    DType::F32 => "float32",
                },
            )?;
            d.set_item("shape", pyo3::types::PyTuple::new(py, shape)?)?;
            match elementwise {
                Some(b) => {
                    d.set_item("low", b.low.clone())?;
                    d.set_item("high", b.high.clone())?;
                }
                None => {
                    d.set_item("low", *low)?;
                    d.set_item("high", *high)?;
                }
            }
        }
    }
    Ok(d)
}

/// An observation as a NumPy array of its shape that takes over the observation's buffer (no copy).
pub fn obs<'py>(py: Python<'py>, obs: Obs) -> PyResult<Bound<'py, PyAny>> {
    let shape = obs.shape;
    Ok(match obs.data {
        ObsData::U8(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
        ObsData::F32(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
    })
}

/// A JSON value as the Python value `json.loads` would give.
pub fn json<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    match v {
        Value::Null => Ok(py.None().into_bound(py)),
        Value::Bool(b) => b.into_bound_py_any(py),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_bound_py_any(py),
            (None, Some(u)) => u.into_bound_py_any(py),
            _ => n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py),
        },
        Value::String(s) => s.into_bound_py_any(py),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| json(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            Ok(PyList::new(py, items)?.into_any())
        }
        Value::Object(m) => Ok(info(py, m)?.into_any()),
    }
}

/// An `info` map as a dict.
pub fn info<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in info {
        d.set_item(k, json(py, v)?)?;
    }
    Ok(d)
}

/// The infos of n envs in Gymnasium's vector layout: for every key some env reported, an array of
/// n values (bool, int64 or float64 when every value is one, else objects; missing values are
/// 0 / `None`) and a boolean mask `_key` of the envs that reported it. Nested maps nest.
pub fn vector_info<'py>(py: Python<'py>, infos: &[&Info]) -> PyResult<Bound<'py, PyDict>> {
    use serde_json::Value;
    let n = infos.len();
    let out = PyDict::new(py);
    let mut keys: Vec<&String> = Vec::new();
    for i in infos {
        for k in i.keys() {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    for key in keys {
        let values: Vec<Option<&Value>> = infos.iter().map(|i| i.get(key)).collect();
        let mask: Vec<bool> = values.iter().map(Option::is_some).collect();
        let present = || values.iter().flatten();
        let column: Bound<'py, PyAny> = if present().all(|v| v.is_boolean()) {
            let v = values
                .iter()
                .map(|v| v.and_then(Value::as_bool).unwrap_or(false));
            PyArray1::from_iter(py, v).into_any()
        } else if present().all(|v| v.is_i64()) {
            let v = values
                .iter()
                .map(|v| v.and_then(Value::as_i64).unwrap_or(0));
            PyArray1::from_iter(py, v).into_any()
        } else if present().all(|v| v.is_number()) {
            let v = values
                .iter()
                .map(|v| v.and_then(Value::as_f64).unwrap_or(0.0));
            PyArray1::from_iter(py, v).into_any()
        } else if present().all(|v| v.is_object()) {
            let empty = Info::new();
            let nested: Vec<&Info> = values
                .iter()
                .map(|v| v.and_then(Value::as_object).unwrap_or(&empty))
                .collect();
            vector_info(py, &nested)?.into_any()
        } else {
            let numpy = py.import("numpy")?;
            let column = numpy.call_method1("full", (n, py.None(), numpy.getattr("object_")?))?;
            for (i, v) in values.iter().enumerate() {
                if let Some(v) = v {
                    column.set_item(i, json(py, v)?)?;
                }
            }
            column
        };
        out.set_item(key, column)?;
        out.set_item(format!("_{key}"), PyArray1::from_vec(py, mask))?;
    }
    Ok(out)
}

/// The rlrt action for a Python action: an integer for a `Discrete` space, a float32 array of the
/// space's shape for a `Box` (the Python wrapper converts lists and other dtypes first).
pub fn action(a: &Bound<'_, PyAny>, space: &Space) -> PyResult<Action> {
    match space {
        Space::Discrete(n) => {
            let i: i64 = a.extract().map_err(|_| {
                RlrtError::new_err(format!(
                    "action {a} is not an integer: the env takes an index in 0..{n}"
                ))
            })?;
            discrete(i, *n)
        }
        Space::Box { shape, .. } => {
            let x: PyReadonlyArrayDyn<'_, f32> = a.extract()?;
            let x = x.as_array();
            continuous(x.iter().copied().collect(), x.shape(), shape)
        }
    }
}

/// The actions of n envs: an int64 array `(n,)` for `Discrete`, a float32 array `(n, dim)` for `Box`.
pub fn actions(a: &Bound<'_, PyAny>, space: &Space, n: usize) -> PyResult<Vec<Action>> {
    let count = |got: usize| {
        if got == n {
            Ok(())
        } else {
            Err(RlrtError::new_err(format!(
                "{got} actions for {n} envs: give one action per env"
            )))
        }
    };
    match space {
        Space::Discrete(k) => {
            let x: PyReadonlyArray1<'_, i64> = a.extract()?;
            let x = x.as_array();
            count(x.len())?;
            x.iter().map(|&i| discrete(i, *k)).collect()
        }
        Space::Box { shape, .. } => {
            let x: PyReadonlyArray2<'_, f32> = a.extract()?;
            let x = x.as_array();
            count(x.shape()[0])?;
            x.outer_iter()
                .map(|row| continuous(row.iter().copied().collect(), row.shape(), shape))
                .collect()
        }
    }
}

fn discrete(i: i64, n: usize) -> PyResult<Action> {
    if i < 0 || i as u64 >= n as u64 {
        return Err(RlrtError::new_err(format!(
            "action {i} out of range: the env has {n} actions (0..{})",
            n.saturating_sub(1)
        )));
    }
    Ok(Action::Discrete(i as usize))
}

fn continuous(x: Vec<f32>, got: &[usize], want: &[usize]) -> PyResult<Action> {
    let numel: usize = want.iter().product();
    if x.len() != numel {
        return Err(RlrtError::new_err(format!(
            "action of shape {got:?}: the env takes shape {want:?}"
        )));
    }
    if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
        return Err(RlrtError::new_err(format!(
            "action {x:?} holds {bad}: every value must be finite"
        )));
    }
    Ok(Action::Continuous(x))
}
