//! Times the parts of an update separately (development aid).
#![allow(missing_docs)]
use faer::{Accum, Mat};
use rand::SeedableRng;
use std::time::Instant;
use taac_train::nn::{Adam, Grads, Init, Mlp};
fn time(name: &str, mut f: impl FnMut()) {
    for _ in 0..5 {
        f();
    }
    let n = 50;
    let t = Instant::now();
    for _ in 0..n {
        f();
    }
    println!(
        "{name:30} {:8.1} us",
        t.elapsed().as_secs_f64() / n as f64 * 1e6
    );
}
fn main() {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let mut critic = Mlp::new(
        4,
        &[256, 256],
        1,
        Init::XavierUniform,
        Init::Uniform { limit: 0.003 },
        &mut rng,
    );
    let mut target = critic.clone();
    let x = Mat::from_fn(256, 4, |i, j| (i + j) as f32 * 0.01);
    let dq = Mat::from_fn(256, 1, |i, _| i as f32 * 1e-3);
    let mut cache = critic.cache(256);
    let mut dx = Mat::zeros(256, 4);
    time("critic forward", || {
        critic.forward(x.as_ref(), &mut cache);
    });
    time("critic backward params", || {
        critic.backward(
            x.as_ref(),
            &mut cache,
            dq.as_ref(),
            None,
            Grads::Params(Accum::Replace),
        )
    });
    time("critic backward input", || {
        critic.backward(
            x.as_ref(),
            &mut cache,
            dq.as_ref(),
            Some(dx.as_mut()),
            Grads::InputOnly,
        )
    });
    let mut adam = Adam::for_mlps(1e-3, [&critic]);
    time("adam step (one critic)", || adam.step_mlps([&mut critic]));
    time("polyak (one critic)", || target.polyak_from(&critic, 0.005));
}
