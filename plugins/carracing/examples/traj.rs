use rlrt_carracing::{CarRacing, CarRacingConfig};
fn main() {
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    env.reset_no_obs(Some(0));
    let c = env.car();
    println!("0 {} {} {} 0 {} {}", c.pos[0], c.pos[1], c.angle, c.wheels[0].joint_angle, c.wheels[2].joint_angle);
    for i in 0..50 {
        let a = if i < 25 { [0.0, 1.0, 0.0] } else if i < 40 { [-0.6, 0.2, 0.0] } else { [0.0, 0.0, 0.5] };
        env.step_controls(a);
        let c = env.car();
        println!("{} {} {} {} {} {} {}", i + 1, c.pos[0], c.pos[1], c.angle, c.speed(), c.wheels[0].joint_angle, c.wheels[2].joint_angle);
    }
}
