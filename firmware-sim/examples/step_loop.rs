//! Steps one plant N times with a fixed action pattern, for profiling.
//! `cargo run --release -p firmware-sim --example step_loop -- PLANT N`
#![allow(missing_docs)]
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (name, n) = match &args[..] {
        [name, n] => (name.as_str(), n.parse::<usize>().unwrap_or(1000)),
        _ => {
            eprintln!("usage: step_loop PLANT N");
            std::process::exit(2);
        }
    };
    let mut env = firmware_sim::make(name).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2);
    });
    let mut obs = vec![0.0f32; env.spec().obs_dim];
    env.reset(0, &mut obs).expect("buffer sized from the spec");
    let mut total = 0.0;
    for t in 0..n {
        let a = vec![((t as f32) * 0.1).sin(); env.spec().act_dim()];
        let step = env.step(&a, &mut obs).expect("valid action");
        total += step.reward;
        if step.terminated || step.truncated {
            env.reset(t as u64, &mut obs)
                .expect("buffer sized from the spec");
        }
    }
    println!("{total}");
}
