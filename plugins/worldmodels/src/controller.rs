//! The linear controller: `a = W [z, h] + b`, read off a flat parameter vector.
//!
//! - Discrete action spaces (`actions: Paper20`): one output per action, the action is the
//!   argmax (ties go to the lowest index).
//! - A continuous `Box` of 3 (CarRacing's steer, gas, brake): World Models' original mapping,
//!   `tanh` on all three, then gas `(g + 1) / 2` and brake `max(b, 0)`.
//!
//! The parameter vector is `W` row-major (`outputs × inputs`) followed by `b`; for z = 32,
//! h = 256 and 3 outputs that is World Models' 867 parameters.

use rlrt_core::{Action, Space};

/// How the controller's outputs become an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// `n` logits, argmax.
    Argmax(usize),
    /// Steer, gas, brake with World Models' squashing.
    CarRacing,
}

impl Output {
    /// The output mode for an action space.
    pub fn for_space(space: &Space) -> anyhow::Result<Output> {
        match space {
            Space::Discrete(n) if *n >= 1 => Ok(Output::Argmax(*n)),
            Space::Box { shape, .. } if shape.iter().product::<usize>() == 3 => {
                Ok(Output::CarRacing)
            }
            other => anyhow::bail!(
                "the World Models controller acts in a discrete space or a box of 3 (steer, gas, brake), got {other:?}"
            ),
        }
    }

    /// Number of controller outputs.
    pub fn width(self) -> usize {
        match self {
            Output::Argmax(n) => n,
            Output::CarRacing => 3,
        }
    }
}

/// A linear controller of `inputs` inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Controller {
    /// Input width (`z_dim + hidden`).
    pub inputs: usize,
    /// How outputs become actions.
    pub output: Output,
}

impl Controller {
    /// Length of the parameter vector.
    pub fn num_params(&self) -> usize {
        self.output.width() * (self.inputs + 1)
    }

    /// The raw outputs `W x + b` for parameters `theta` and input `x` (`[z, h]`).
    pub fn outputs(&self, theta: &[f64], x: &[f32]) -> Vec<f64> {
        assert_eq!(
            theta.len(),
            self.num_params(),
            "controller: parameter count"
        );
        assert_eq!(x.len(), self.inputs, "controller: input width");
        let n = self.inputs;
        let bias = &theta[self.output.width() * n..];
        (0..self.output.width())
            .map(|o| {
                let row = &theta[o * n..(o + 1) * n];
                bias[o] + row.iter().zip(x).map(|(w, v)| w * *v as f64).sum::<f64>()
            })
            .collect()
    }

    /// The action for parameters `theta` and input `x`.
    pub fn act(&self, theta: &[f64], x: &[f32]) -> Action {
        let y = self.outputs(theta, x);
        match self.output {
            Output::Argmax(_) => {
                let mut best = 0;
                for (i, v) in y.iter().enumerate() {
                    if *v > y[best] {
                        best = i;
                    }
                }
                Action::Discrete(best)
            }
            Output::CarRacing => {
                let t: Vec<f64> = y.iter().map(|v| v.tanh()).collect();
                Action::Continuous(vec![
                    t[0] as f32,
                    ((t[1] + 1.0) / 2.0) as f32,
                    t[2].max(0.0) as f32,
                ])
            }
        }
    }

    /// The action as the MDN-RNN's input: one-hot for discrete actions, the vector otherwise.
    pub fn encode_action(action: &Action, width: usize) -> Vec<f32> {
        match action {
            Action::Discrete(i) => (0..width)
                .map(|j| if j == *i { 1.0 } else { 0.0 })
                .collect(),
            Action::Continuous(v) => v.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_models_size_and_mappings() {
        let c = Controller {
            inputs: 32 + 256,
            output: Output::for_space(&Space::Box {
                dtype: rlrt_core::DType::F32,
                shape: vec![3],
                low: -1.0,
                high: 1.0,
                elementwise: None,
            })
            .unwrap(),
        };
        assert_eq!(c.num_params(), 867);
        // W = 0, b = (big, 0, −big): full right steer, half gas, no brake.
        let mut theta = vec![0.0; 867];
        theta[864] = 50.0;
        theta[866] = -50.0;
        assert_eq!(
            c.act(&theta, &[0.0; 288]),
            Action::Continuous(vec![1.0, 0.5, 0.0])
        );
        let d = Controller {
            inputs: 2,
            output: Output::for_space(&Space::Discrete(3)).unwrap(),
        };
        // Output o = x0 * (o − 1): with x0 > 0 action 2 wins, with x0 < 0 action 0.
        let theta = [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(d.act(&theta, &[1.0, 5.0]), Action::Discrete(2));
        assert_eq!(d.act(&theta, &[-1.0, 5.0]), Action::Discrete(0));
        assert_eq!(
            d.act(&[0.0; 9], &[1.0, 1.0]),
            Action::Discrete(0),
            "ties: lowest"
        );
        assert_eq!(
            Controller::encode_action(&Action::Discrete(1), 3),
            vec![0.0, 1.0, 0.0]
        );
        assert!(Output::for_space(&Space::vector(&[2])).is_err());
    }
}
