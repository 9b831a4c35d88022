//! The framework's `ActionRepeat` skips drawing CarRacing's inner frames (`step_unobserved`)
//! and still returns exactly what three observed steps return.

use rlrt_carracing::{CarRacing, CarRacingConfig};
use rlrt_core::wrappers::ActionRepeat;
use rlrt_core::{Action, Env};

fn config() -> CarRacingConfig {
    let text = "(actions: Paper20, variant: NoTermination)";
    ron::Options::default().from_str(text).unwrap()
}

#[test]
fn unobserved_inner_steps_change_nothing() {
    let mut plain = CarRacing::new(config()).unwrap();
    let mut repeated = ActionRepeat::new(CarRacing::new(config()).unwrap(), 3).unwrap();
    assert_eq!(
        plain.reset(Some(7)).unwrap().0,
        repeated.reset(Some(7)).unwrap().0
    );
    let mut decisions = 0;
    for t in 0..120 {
        decisions += 1;
        let a = Action::Discrete([9, 10, 9, 13, 10, 5][t % 6]);
        let r = repeated.step(&a).unwrap();
        let (mut reward, mut last) = (0.0, None);
        for _ in 0..3 {
            let s = plain.step(&a).unwrap();
            reward += s.reward;
            let done = s.terminated || s.truncated;
            last = Some(s);
            if done {
                break;
            }
        }
        let last = last.unwrap();
        assert_eq!(r.obs, last.obs, "observation after decision {t}");
        assert!(
            (r.reward - reward).abs() < 1e-12,
            "reward after decision {t}"
        );
        assert_eq!(
            (r.terminated, r.truncated),
            (last.terminated, last.truncated)
        );
        if r.terminated || r.truncated {
            break;
        }
    }
    assert!(decisions >= 50, "only {decisions} decisions compared");
}
