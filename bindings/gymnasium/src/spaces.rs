//! Gymnasium spaces as rlrt spaces, and how the bridge converts values between them.
//!
//! | Gymnasium | rlrt observation | rlrt action |
//! |---|---|---|
//! | `Box` of `uint8` (images `[H, W, 3]`) | `Box<u8>` of the same shape | — |
//! | `Box` of floats or integers | `Box<f32>`, per-element bounds kept | `Box<f32>` (continuous) |
//! | `Discrete(n, start)` | a one-hot `Box<f32>[n]` | `Discrete(n)` (index + `start`) |
//! | `MultiBinary`, `MultiDiscrete` | `Box<f32>` of 0/1 or of the indices | — |
//!
//! Anything else (`Dict`, `Tuple`, `Text`, ...) is refused with a message.

use rlrt_core::{DType, ElementBounds, Space};

/// A space as the bridge's `describe` gives it: `(kind, dtype, shape, low, high, n, start, text)`.
pub type Described = (
    String,
    String,
    Vec<usize>,
    Vec<f64>,
    Vec<f64>,
    i64,
    i64,
    String,
);

/// How observations are converted (the bridge's `obs_kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsKind {
    /// Bytes.
    U8,
    /// 32-bit floats.
    F32,
    /// A discrete observation as a one-hot vector.
    OneHot,
}

impl ObsKind {
    /// The bridge's name for it.
    pub fn label(self) -> &'static str {
        match self {
            ObsKind::U8 => "u8",
            ObsKind::F32 => "f32",
            ObsKind::OneHot => "onehot",
        }
    }
}

/// The observation side of an env: its rlrt space and the conversion.
#[derive(Debug, Clone)]
pub struct ObsPlan {
    /// The rlrt space.
    pub space: Space,
    /// The conversion.
    pub kind: ObsKind,
    /// For one-hot: the number of values and the first one (`Discrete(n, start)`).
    pub n: i64,
    /// For one-hot: Gymnasium's `start`.
    pub start: i64,
}

/// The action side of an env: its rlrt space and the conversion.
#[derive(Debug, Clone)]
pub struct ActPlan {
    /// The rlrt space.
    pub space: Space,
    /// `"discrete"` or `"box"` (the bridge's `act_kind`).
    pub kind: &'static str,
    /// For boxes: the NumPy dtype the env takes.
    pub dtype: String,
    /// For boxes: the shape the env takes.
    pub shape: Vec<usize>,
    /// For discrete spaces: Gymnasium's `start`.
    pub start: i64,
}

const UNSUPPORTED: &str = "rlrt envs observe a Box (images, vectors) or a Discrete value and act \
    with a Discrete index or a Box vector; wrap the env in Python (e.g. \
    `gymnasium.wrappers.FlattenObservation`), register the wrapped env with `gymnasium.register`, \
    and name it as `id: \"your_module:YourEnv-v0\"`";

/// The number of values of a `Discrete(n)` space, or `empty()` when it has none.
fn discrete_size(n: i64, empty: impl FnOnce() -> String) -> Result<usize, String> {
    usize::try_from(n)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(empty)
}

/// The rlrt observation space of a described Gymnasium space.
pub fn observation(d: &Described) -> Result<ObsPlan, String> {
    let (kind, dtype, shape, low, high, n, start, text) = d;
    match kind.as_str() {
        "discrete" => {
            let size = discrete_size(*n, || format!("observation space {text} has no values"))?;
            Ok(ObsPlan {
                space: Space::Box {
                    dtype: DType::F32,
                    shape: vec![size],
                    low: 0.0,
                    high: 1.0,
                    elementwise: None,
                },
                kind: ObsKind::OneHot,
                n: *n,
                start: *start,
            })
        }
        "box" => {
            let dt = if dtype == "uint8" {
                DType::U8
            } else {
                DType::F32
            };
            let space = boxed(dt, shape, low, high)
                .map_err(|e| format!("observation space {text}: {e}"))?;
            Ok(ObsPlan {
                space,
                kind: if dt == DType::U8 {
                    ObsKind::U8
                } else {
                    ObsKind::F32
                },
                n: 0,
                start: 0,
            })
        }
        _ => Err(format!(
            "observation space {text} is not supported: {UNSUPPORTED}"
        )),
    }
}

/// The rlrt action space of a described Gymnasium space.
pub fn action(d: &Described) -> Result<ActPlan, String> {
    let (kind, dtype, shape, low, high, n, start, text) = d;
    match kind.as_str() {
        "discrete" => {
            let size = discrete_size(*n, || format!("action space {text} has no actions"))?;
            Ok(ActPlan {
                space: Space::Discrete(size),
                kind: "discrete",
                dtype: String::new(),
                shape: Vec::new(),
                start: *start,
            })
        }
        "box" => Ok(ActPlan {
            space: boxed(DType::F32, shape, low, high)
                .map_err(|e| format!("action space {text}: {e}"))?,
            kind: "box",
            dtype: dtype.clone(),
            shape: shape.clone(),
            start: 0,
        }),
        _ => Err(format!(
            "action space {text} is not supported: {UNSUPPORTED}"
        )),
    }
}

/// A `Box` of `dtype`: the common bounds are the loosest, each element's own are kept when they
/// differ from them.
fn boxed(dtype: DType, shape: &[usize], low: &[f64], high: &[f64]) -> Result<Space, String> {
    let numel: usize = shape.iter().product();
    if numel == 0 {
        return Err("it has no elements".into());
    }
    if low.len() != numel || high.len() != numel {
        return Err(format!(
            "its bounds have {} and {} values for {numel} elements",
            low.len(),
            high.len()
        ));
    }
    let low: Vec<f32> = low.iter().map(|&v| v as f32).collect();
    let high: Vec<f32> = high.iter().map(|&v| v as f32).collect();
    let lo = low.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = high.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let uniform = low.iter().all(|&v| v == lo) && high.iter().all(|&v| v == hi);
    Ok(Space::Box {
        dtype,
        shape: shape.to_vec(),
        low: lo,
        high: hi,
        elementwise: (!uniform).then_some(ElementBounds { low, high }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn described(kind: &str, dtype: &str, shape: &[usize], low: &[f64], high: &[f64]) -> Described {
        (
            kind.into(),
            dtype.into(),
            shape.to_vec(),
            low.to_vec(),
            high.to_vec(),
            0,
            0,
            "Box(...)".into(),
        )
    }

    #[test]
    fn boxes_keep_per_element_bounds_and_images_stay_bytes() {
        let inf = f64::INFINITY;
        let cartpole = observation(&described(
            "box",
            "float32",
            &[4],
            &[-4.8, -inf, -0.42, -inf],
            &[4.8, inf, 0.42, inf],
        ))
        .unwrap();
        assert_eq!(cartpole.kind, ObsKind::F32);
        let b = cartpole.space.element_bounds().unwrap();
        assert_eq!(
            b.low,
            vec![-4.8, f32::NEG_INFINITY, -0.42, f32::NEG_INFINITY]
        );
        let image = observation(&described(
            "box",
            "uint8",
            &[2, 2, 3],
            &[0.0; 12],
            &[255.0; 12],
        ))
        .unwrap();
        assert_eq!(image.space, Space::pixels(&[2, 2, 3]));
        assert_eq!(image.kind, ObsKind::U8);
    }

    #[test]
    fn discrete_spaces_become_one_hot_observations_and_indices() {
        let mut d = described("discrete", "int64", &[], &[], &[]);
        d.5 = 16;
        d.6 = 1;
        let obs = observation(&d).unwrap();
        assert_eq!(obs.kind, ObsKind::OneHot);
        assert_eq!(obs.space.shape(), &[16]);
        let act = action(&d).unwrap();
        assert_eq!(act.space, Space::Discrete(16));
        assert_eq!(act.start, 1);
    }

    #[test]
    fn other_spaces_are_refused_with_the_way_out() {
        let d = described("other", "", &[], &[], &[]);
        let e = observation(&d).unwrap_err();
        assert!(e.contains("FlattenObservation"), "{e}");
        assert!(action(&d).is_err());
    }
}
