//! `taac-train bench`: the time of one gradient update on each matrix backend, beside
//! the bound its matrix products' FLOPs set at that backend's peak. Each peak is
//! measured in the same run, on registers only (an FMA loop for f32, a tile-resident
//! loop for AMX bf16), on one core and on both at once; the rows' bound is the two-core
//! one, since an update uses both cores.

use crate::config::HoldRewards;
use crate::learner::Common;
use crate::learner::repeat::Repeat;
use crate::learner::sac::{Sac, SacConfig};
use crate::learner::taac::{Taac, TaacConfig, Target};
use crate::nn::amx::{self, Amx, Bf16Vector};
use crate::nn::gemm::{self, Backend};
use crate::replay::{Replay, Transition};
use faer::{Accum, Mat};
use rand::{RngExt as _, SeedableRng};
use std::time::Instant;

/// One row of the bench's table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// What was measured.
    pub name: String,
    /// Median seconds per update.
    pub seconds: f64,
    /// Floating-point operations of its matrix products.
    pub flops: f64,
    /// `flops` at the backend's two-core peak, in seconds.
    pub bound_seconds: f64,
}

impl Row {
    /// Updates per second.
    pub fn per_second(&self) -> f64 {
        1.0 / self.seconds
    }

    /// Share of the bound reached.
    pub fn efficiency(&self) -> f64 {
        self.bound_seconds / self.seconds
    }
}

/// What one backend measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    /// The backend.
    pub backend: Backend,
    /// Its peak on one core, FLOP/s.
    pub peak_one_core: f64,
    /// Its peak on both cores at once, FLOP/s.
    pub peak_two_cores: f64,
    /// Speed of a 256 x 256 x 256 product through the networks' entry point, FLOP/s.
    pub gemm_256: f64,
    /// The updates.
    pub rows: Vec<Row>,
}

/// Median of the per-call times of `reps` calls of `f`, after `warmup` calls.
fn median_time(warmup: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[reps / 2]
}

/// FLOP/s of `backend`'s register-only loop on `threads` cores at once (the best of
/// five tries, each about 50 ms per thread); `None` where the CPU lacks it.
pub fn peak(backend: Backend, threads: usize) -> Option<f64> {
    let passes = match backend {
        Backend::F32 => 2_000_000,
        Backend::AmxBf16 => 10_000,
        Backend::VectorBf16 => 1_500_000,
    };
    let once = || match backend {
        Backend::F32 => amx::fma_peak(passes),
        Backend::AmxBf16 => Amx::get().map(|a| {
            a.tile_peak(passes);
            amx::TILE_PEAK_FLOPS
        }),
        Backend::VectorBf16 => Bf16Vector::get().map(|v| {
            v.dot_peak(passes);
            amx::DOT_PEAK_FLOPS
        }),
    };
    let flops_per_pass = once()?;
    let best = (0..5)
        .map(|_| {
            let t = Instant::now();
            std::thread::scope(|scope| {
                for _ in 1..threads {
                    scope.spawn(once);
                }
                once();
            });
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    Some(threads as f64 * passes as f64 * flops_per_pass / best)
}

/// Speed of a 256 x 256 x 256 product on the selected backend, FLOP/s.
pub fn gemm_256() -> f64 {
    let a = Mat::<f32>::from_fn(256, 256, |i, j| ((i * 7 + j) % 13) as f32 * 0.01);
    let b = Mat::<f32>::from_fn(256, 256, |i, j| ((i + 3 * j) % 11) as f32 * 0.01);
    let mut c = Mat::<f32>::zeros(256, 256);
    let t = median_time(20, 200, || {
        gemm::product(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref());
        std::hint::black_box(&c);
    });
    2.0 * 256f64.powi(3) / t
}

/// Every backend this machine has, measured in turn (`updates` SAC updates timed; the
/// selection is left at f32).
pub fn measure(updates: usize) -> Vec<Measured> {
    let mut out = Vec::new();
    for backend in [Backend::F32, Backend::AmxBf16, Backend::VectorBf16] {
        let (Some(one), Some(two)) = (peak(backend, 1), peak(backend, 2)) else {
            continue;
        };
        gemm::select(backend);
        let rows = vec![sac_update(two, updates), taac_update(two, updates)];
        out.push(Measured {
            backend,
            peak_one_core: one,
            peak_two_cores: two,
            gemm_256: gemm_256(),
            rows,
        });
    }
    gemm::select(Backend::F32);
    out
}

/// The bench as markdown: each backend's peaks, then one table of every row.
pub fn markdown(measured: &[Measured]) -> String {
    let mut s = String::new();
    for m in measured {
        s += &format!(
            "{}: peak {:.0} GFLOP/s on one core, {:.0} on two; 256^3 product {:.0} GFLOP/s\n",
            m.backend.name(),
            m.peak_one_core / 1e9,
            m.peak_two_cores / 1e9,
            m.gemm_256 / 1e9
        );
    }
    s += "\n| backend | work | ms per update | updates/s | GFLOP | bound ms (2 cores) | share of bound |\n";
    s += "|---|---|---|---|---|---|---|\n";
    for m in measured {
        for r in &m.rows {
            s += &format!(
                "| {} | {} | {:.3} | {:.0} | {:.3} | {:.3} | {:.0}% |\n",
                m.backend.name(),
                r.name,
                r.seconds * 1e3,
                r.per_second(),
                r.flops / 1e9,
                r.bound_seconds * 1e3,
                100.0 * r.efficiency()
            );
        }
    }
    s
}

/// The bench as JSON (`taac.bench/2`: one entry per backend).
pub fn json(measured: &[Measured]) -> serde_json::Value {
    let backends: Vec<_> = measured
        .iter()
        .map(|m| {
            let rows: Vec<_> = m
                .rows
                .iter()
                .map(|r| {
                    serde_json::json!({
                        "name": r.name,
                        "seconds_per_update": r.seconds,
                        "updates_per_second": r.per_second(),
                        "flops": r.flops,
                        "bound_seconds": r.bound_seconds,
                        "efficiency": r.efficiency(),
                    })
                })
                .collect();
            serde_json::json!({
                "backend": m.backend.name(),
                "peak_gflops_one_core": m.peak_one_core / 1e9,
                "peak_gflops_two_cores": m.peak_two_cores / 1e9,
                "gemm_256_gflops": m.gemm_256 / 1e9,
                "rows": rows,
            })
        })
        .collect();
    serde_json::json!({"schema": "taac.bench/2", "backends": backends})
}

/// SAC-shaped work: obs 3, act 1, hidden (256, 256), batch 256, twin critics and targets.
pub fn sac_update(peak: f64, updates: usize) -> Row {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let config = SacConfig {
        common: pendulum_networks(3e-4, -1.0),
        batch: 256,
        repeat: Repeat::Never,
        target_repeat_entropy: 0.0,
        hold_rewards: HoldRewards::Whole,
    };
    let mut sac = Sac::new(config, &mut rng);
    let replay = pendulum_like_replay(&mut rng);
    let mut batch = replay.batch(256, 1);
    let seconds = median_time(10, updates, || {
        replay.sample(&mut batch, &mut rng);
        crate::learner::on_workers(|| std::hint::black_box(sac.update(&batch, &mut rng)));
    });
    let flops = sac.update_flops();
    Row {
        name: "SAC update (obs 3, act 1, (256, 256), batch 256, twin critics + targets)".into(),
        seconds,
        flops,
        bound_seconds: flops / peak,
    }
}

/// TAAC-shaped work: the same networks on 256 segments of T = 4 (1024 rows), with the
/// projection of `a_prev`, both switch options valued by critics and targets.
pub fn taac_update(peak: f64, updates: usize) -> Row {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let config = TaacConfig {
        common: pendulum_networks(1e-4, crate::entropy::continuous(1, 0.1) as f32),
        segments: 256,
        length: 4,
        target_beta_entropy: crate::entropy::discrete(2, 0.05) as f32,
        advantage_clip: false,
        target: Target::CompareThrough,
    };
    let mut taac = Taac::new(config, &mut rng);
    let replay = pendulum_like_replay(&mut rng);
    let mut batch = replay.batch(256, 4);
    let seconds = median_time(3, updates.div_ceil(4).max(1), || {
        replay.sample(&mut batch, &mut rng);
        crate::learner::on_workers(|| std::hint::black_box(taac.update(&batch, &mut rng)));
    });
    let flops = taac.update_flops();
    Row {
        name: "TAAC update (same, 256 segments of T = 4)".into(),
        seconds,
        flops,
        bound_seconds: flops / peak,
    }
}

/// The networks both timed updates train: Pendulum's shapes (obs 3, act 1) with hidden
/// (256, 256); only the learning rate and the entropy target differ by method.
fn pendulum_networks(lr: f32, target_entropy: f32) -> Common {
    Common {
        obs_dim: 3,
        act_dim: 1,
        hidden: vec![256, 256],
        lr,
        gamma: 0.99,
        tau: 0.005,
        log_std_range: (-20.0, 2.0),
        target_entropy,
        reward_clip: Some(5.0),
    }
}

/// 5000 steps of random Pendulum-shaped transitions with episode ends.
fn pendulum_like_replay(rng: &mut impl rand::Rng) -> Replay {
    let mut replay = Replay::new(1, 10_000, 3, 1);
    let mut prev = [0.0f32];
    for t in 0..5_000 {
        let obs = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-8.0..8.0),
        ];
        let next = [obs[0] * 0.9, obs[1] * 0.9, obs[2] * 0.9];
        let switched = rng.random::<bool>();
        let action = if switched {
            [rng.random_range(-1.0..1.0)]
        } else {
            prev
        };
        let truncated = t % 200 == 199;
        replay.push(
            0,
            &Transition {
                obs: &obs,
                prev_action: &prev,
                action: &action,
                switched,
                reward: -(obs[2] * obs[2]) * 0.1,
                terminated: false,
                truncated,
                next_obs: &next,
                frames: 1,
            },
        );
        prev = if truncated { [0.0] } else { action };
    }
    replay
}

/// What writing and reading one plant's checkpoint costs at a run's end.
#[derive(Clone, Debug)]
pub struct CheckpointCost {
    /// The plant.
    pub plant: String,
    /// Replay rows (every stream's).
    pub rows: usize,
    /// The binary checkpoint's size.
    pub bytes: u64,
    /// Seconds to write it (serialise, write, sync, rename).
    pub save_seconds: f64,
    /// Seconds to read, check and restore it.
    pub restore_seconds: f64,
    /// The JSON checkpoint of builds before the binary one: its size.
    pub json_bytes: u64,
    /// Seconds to write it.
    pub json_save_seconds: f64,
}

/// Checkpoint costs of TAAC at the simple-control preset on each of `plants` with a
/// replay of `rows` rows (filled with noise: the bytes are the same as trained ones'),
/// written into `dir`. A plant that cannot be made (a bridged one without its venv) is
/// named in the error list instead.
pub fn checkpoints(
    plants: &[&str],
    rows: usize,
    dir: &std::path::Path,
) -> (Vec<CheckpointCost>, Vec<String>) {
    use crate::config::{Hyper, Method};
    use rand::SeedableRng;
    let (mut out, mut errors) = (Vec::new(), Vec::new());
    for plant in plants {
        let make = || {
            Hyper::preset("simple-control")
                .and_then(|h| crate::run::Trainer::new(plant, Method::Taac, h, 0))
        };
        let (mut trainer, mut fresh) = match (make(), make()) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => {
                errors.push(format!("{plant}: {e}"));
                continue;
            }
        };
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        trainer.fill_replay_with_noise(rows, &mut rng);
        let (bin, json) = (
            dir.join("bench-checkpoint.bin"),
            dir.join("bench-checkpoint.json"),
        );
        let timed = |f: &mut dyn FnMut() -> Result<(), crate::error::Error>| {
            let start = std::time::Instant::now();
            f().map(|()| start.elapsed().as_secs_f64())
        };
        let measured = (|| {
            let save_seconds = timed(&mut || trainer.save_checkpoint(&bin))?;
            let restore_seconds = timed(&mut || fresh.restore_file(&bin))?;
            let json_save_seconds =
                timed(&mut || crate::checkpoint::save(&json, &trainer.state()))?;
            let size = |p: &std::path::Path| std::fs::metadata(p).map_or(0, |m| m.len());
            Ok::<_, crate::error::Error>(CheckpointCost {
                plant: (*plant).to_string(),
                rows: trainer.stored(),
                bytes: size(&bin),
                save_seconds,
                restore_seconds,
                json_bytes: size(&json),
                json_save_seconds,
            })
        })();
        for p in [&bin, &json] {
            let _ = std::fs::remove_file(p);
        }
        match measured {
            Ok(c) => out.push(c),
            Err(e) => errors.push(format!("{plant}: {e}")),
        }
    }
    (out, errors)
}

/// The checkpoint costs as JSON (`taac.bench-checkpoints/1`), with the plants skipped.
pub fn checkpoints_json(costs: &[CheckpointCost], skipped: &[String]) -> serde_json::Value {
    let rows: Vec<_> = costs
        .iter()
        .map(|c| {
            serde_json::json!({"plant": c.plant, "rows": c.rows, "bytes": c.bytes,
                "save_seconds": c.save_seconds, "restore_seconds": c.restore_seconds,
                "json_bytes": c.json_bytes, "json_save_seconds": c.json_save_seconds})
        })
        .collect();
    serde_json::json!({"schema": "taac.bench-checkpoints/1", "rows": rows, "skipped": skipped})
}

/// The checkpoint costs as a markdown table.
pub fn checkpoints_markdown(costs: &[CheckpointCost]) -> String {
    let mut s = String::from(
        "| plant | replay rows | binary MB | save s | restore s | JSON MB (before) | JSON save s |\n|---|---|---|---|---|---|---|\n",
    );
    for c in costs {
        s += &format!(
            "| {} | {} | {:.1} | {:.2} | {:.2} | {:.1} | {:.2} |\n",
            c.plant,
            c.rows,
            c.bytes as f64 / 1e6,
            c.save_seconds,
            c.restore_seconds,
            c.json_bytes as f64 / 1e6,
            c.json_save_seconds
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_costs_are_measured_and_an_unknown_plant_is_named() {
        let dir = std::env::temp_dir().join(format!("taac-bench-ck-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (costs, skipped) = checkpoints(&["MountainCarContinuous-v0", "Nope-v0"], 1000, &dir);
        assert_eq!(costs.len(), 1);
        let c = &costs[0];
        assert_eq!(c.rows, 1000);
        // the replay's 1 000 rows of 7 floats and 2 flags, beside the networks
        assert!(c.bytes > 1000 * 30 && c.bytes < c.json_bytes, "{c:?}");
        assert!(
            skipped.len() == 1 && skipped[0].starts_with("Nope-v0"),
            "{skipped:?}"
        );
        let json = checkpoints_json(&costs, &skipped);
        assert_eq!(json["schema"], "taac.bench-checkpoints/1");
        assert_eq!(json["rows"][0]["plant"], "MountainCarContinuous-v0");
        assert!(checkpoints_markdown(&costs).contains("| MountainCarContinuous-v0 | 1000 |"));
        // the scratch files are gone
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
