//! Every method learns Pendulum-v1 (issue 7): 2e4 frames at the simple-control preset with
//! `lr=1e-3` and `initial_collect_steps=1000` (the README's Pendulum protocol), seed 0,
//! greedy mean over 10 episodes at least -400 (a uniform random policy scores about
//! -1 200; SB3's SAC reaches -150 to -200 by then). Minutes per method on 2 cores, so
//! ignored by default:
//!
//!     cargo test --release -p taac-train --test learns_pendulum -- --ignored --nocapture
//!
//! One method at a time: `TAAC_METHODS=sac-nrep,sac-krep cargo test ...`.

use taac_train::config::{Hyper, Method};
use taac_train::run::Trainer;

#[test]
#[ignore = "minutes per method; run by hand (see the module docs)"]
fn every_method_learns_pendulum_in_2e4_frames() {
    let wanted = std::env::var("TAAC_METHODS").ok();
    for (name, method) in Method::ALL {
        if let Some(w) = &wanted
            && !w.split(',').any(|m| m == name)
        {
            continue;
        }
        let mut hyper = Hyper::preset("simple-control").unwrap();
        hyper.set("lr=1e-3").unwrap();
        hyper.set("initial_collect_steps=1000").unwrap();
        hyper.ez_epsilon_frames = 2_000;
        let start = std::time::Instant::now();
        let mut t = Trainer::new("Pendulum-v1", method, hyper, 0).unwrap();
        while t.frames < 20_000 {
            t.step().unwrap();
        }
        let eval = t.evaluate(10).unwrap();
        eprintln!(
            "{name}: greedy {:.1}, repeat ratio {:.2}, {:.0} s",
            eval.mean(),
            eval.repeat_ratio,
            start.elapsed().as_secs_f64()
        );
        assert!(eval.mean() >= -400.0, "{name}: {}", eval.mean());
    }
}
