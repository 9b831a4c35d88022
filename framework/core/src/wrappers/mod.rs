//! Env wrappers that compose like Gymnasium's: action repeat, time limit, and observation
//! transforms (grayscale, resize, frame stack) that can also be used on their own as a "view".

mod action_repeat;
mod frame_stack;
mod grayscale;
mod resize;
mod time_limit;
mod transform;

pub use action_repeat::ActionRepeat;
pub use frame_stack::FrameStack;
pub use grayscale::Grayscale;
pub use resize::Resize;
pub use time_limit::TimeLimit;
pub use transform::{ObservationTransform, TransformObservation};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Env, Info, Step};
    use crate::obs::{Action, Obs};
    use crate::space::Space;
    use crate::Result;

    /// Observations 0, 1, 2, … (as a 1-element vector); reward = step number; ends after `len`.
    struct Count {
        t: usize,
        len: usize,
    }

    impl Env for Count {
        fn observation_space(&self) -> Space {
            Space::vector(&[1])
        }
        fn action_space(&self) -> Space {
            Space::Discrete(1)
        }
        fn reset(&mut self, _seed: Option<u64>) -> Result<(Obs, Info)> {
            self.t = 0;
            Ok((Obs::f32(&[1], vec![0.0]), Info::new()))
        }
        fn step(&mut self, _a: &Action) -> Result<Step> {
            self.t += 1;
            Ok(Step {
                obs: Obs::f32(&[1], vec![self.t as f32]),
                reward: self.t as f64,
                terminated: self.t >= self.len,
                truncated: false,
                info: Info::new(),
            })
        }
    }

    #[test]
    fn grayscale_uses_itu_601_weights() {
        let px = Grayscale::convert(&[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255, 10, 20, 30]);
        // 0.299·255, 0.587·255, 0.114·255 rounded; white stays white; 0.299·10 + 0.587·20 + 0.114·30.
        assert_eq!(px, vec![76, 150, 29, 255, 18]);
    }

    #[test]
    fn resize_averages_the_covered_area() {
        let r = Resize::new(2, 2).unwrap();
        // 4×4 → 2×2: each output is the mean of a 2×2 block.
        let src: Vec<u8> = (0..16).map(|i| (i * 10) as u8).collect();
        assert_eq!(r.resize(&src, 4, 4, 1), vec![25, 45, 105, 125]);
        // 3×3 → 2×2 (scale 1.5): out[0][0] covers in[0][0] fully and half of its neighbours.
        let src = [90u8, 0, 0, 0, 0, 0, 0, 0, 0];
        let out = r.resize(&src, 3, 3, 1);
        assert_eq!(out[0], 40, "90 · (1·1)/(1.5·1.5) = 40");
        assert_eq!(&out[1..], &[0, 0, 0]);
        // A constant image stays constant at 96 → 64.
        let flat = vec![77u8; 96 * 96 * 3];
        assert!(Resize::new(64, 64)
            .unwrap()
            .resize(&flat, 96, 96, 3)
            .iter()
            .all(|&v| v == 77));
    }

    #[test]
    fn frame_stack_pads_with_the_first_frame_and_keeps_order() {
        let mut fs = FrameStack::new(3).unwrap();
        let f = |v: f32| Obs::f32(&[1], vec![v]);
        assert_eq!(
            fs.reset(f(5.0)).unwrap(),
            Obs::f32(&[3, 1], vec![5.0, 5.0, 5.0])
        );
        assert_eq!(
            fs.step(f(6.0)).unwrap(),
            Obs::f32(&[3, 1], vec![5.0, 5.0, 6.0])
        );
        assert_eq!(
            fs.step(f(7.0)).unwrap(),
            Obs::f32(&[3, 1], vec![5.0, 6.0, 7.0])
        );
        assert_eq!(
            fs.step(f(8.0)).unwrap(),
            Obs::f32(&[3, 1], vec![6.0, 7.0, 8.0])
        );
        // A new episode never mixes with the old one.
        assert_eq!(
            fs.reset(f(1.0)).unwrap(),
            Obs::f32(&[3, 1], vec![1.0, 1.0, 1.0])
        );
        assert!(
            fs.step(Obs::f32(&[2], vec![0.0, 0.0])).is_err(),
            "shape changes are errors"
        );
    }

    #[test]
    fn action_repeat_sums_rewards_and_stops_at_the_end() {
        let mut env = ActionRepeat::new(Count { t: 0, len: 5 }, 3).unwrap();
        env.reset(None).unwrap();
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert_eq!(
            (s.reward, s.obs.as_f32().unwrap()[0], s.terminated),
            (1.0 + 2.0 + 3.0, 3.0, false)
        );
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert_eq!(
            (s.reward, s.obs.as_f32().unwrap()[0], s.terminated),
            (4.0 + 5.0, 5.0, true)
        );
        assert!(ActionRepeat::new(Count { t: 0, len: 5 }, 0).is_err());
    }

    #[test]
    fn action_repeat_counts_the_frames_it_stepped() {
        let mut env = ActionRepeat::new(Count { t: 0, len: 5 }, 3).unwrap();
        env.reset(None).unwrap();
        assert_eq!(env.step(&Action::Discrete(0)).unwrap().frames(), 3);
        // The episode ends on the second inner frame of the second repeat.
        assert_eq!(env.step(&Action::Discrete(0)).unwrap().frames(), 2);
        // Nested repeats multiply.
        let mut env =
            ActionRepeat::new(ActionRepeat::new(Count { t: 0, len: 50 }, 2).unwrap(), 3).unwrap();
        env.reset(None).unwrap();
        assert_eq!(env.step(&Action::Discrete(0)).unwrap().frames(), 6);
        let mut env = Count { t: 0, len: 5 };
        env.reset(None).unwrap();
        assert_eq!(env.step(&Action::Discrete(0)).unwrap().frames(), 1);
    }

    #[test]
    fn time_limit_truncates_but_does_not_hide_termination() {
        let mut env = TimeLimit::new(Count { t: 0, len: 3 }, 2);
        env.reset(None).unwrap();
        assert!(!env.step(&Action::Discrete(0)).unwrap().truncated);
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert!(s.truncated && !s.terminated);
        let mut env = TimeLimit::new(Count { t: 0, len: 2 }, 2);
        env.reset(None).unwrap();
        env.step(&Action::Discrete(0)).unwrap();
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert!(
            s.terminated && !s.truncated,
            "termination wins over the time limit"
        );
    }
}
