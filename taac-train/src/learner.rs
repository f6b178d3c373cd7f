//! Pieces every actor-critic update here shares: running the two critic replicas on
//! the two cores, sampling the actor's squashed Gaussian for a batch, and building the
//! critic's `[s, a]` input.

use crate::nn::{Cache, Init, Mlp, SquashedGaussian};
use faer::{Mat, MatRef};

/// Runs `f` on both critic replicas (network, target, work space) at once, the second
/// on another thread: the replicas are independent until their values meet in a min.
pub fn both<B: Send, F>(critics: &mut [Mlp; 2], targets: &mut [Mlp; 2], bufs: &mut [B; 2], f: F)
where
    F: Fn(&mut Mlp, &mut Mlp, &mut B) + Sync,
{
    let ([c0, c1], [t0, t1], [b0, b1]) = (critics, targets, bufs);
    std::thread::scope(|scope| {
        let f = &f;
        scope.spawn(move || f(c1, t1, b1));
        f(c0, t0, b0);
    });
}

/// Samples the squashed Gaussian whose `(mu, raw log-std)` are the first and second
/// halves of `out`'s columns, with the draws `noise`, into `samples` (row-major).
pub fn sample_rows(
    out: MatRef<'_, f32>,
    range: (f32, f32),
    samples: &mut [SquashedGaussian],
    noise: &[f32],
) {
    let a = out.ncols() / 2;
    for i in 0..out.nrows() {
        for k in 0..a {
            let j = i * a + k;
            samples[j] = SquashedGaussian::sample(out[(i, k)], out[(i, a + k)], range, noise[j]);
        }
    }
}

/// The actor's forward pass on `x`, sampled into `samples`.
pub fn sample_actor(
    actor: &Mlp,
    cache: &mut Cache,
    x: MatRef<'_, f32>,
    range: (f32, f32),
    samples: &mut [SquashedGaussian],
    noise: &[f32],
) {
    let out = actor.forward(x, cache);
    sample_rows(out, range, samples, noise);
}

/// Where the action columns of a critic input come from.
#[derive(Clone, Copy)]
pub enum Actions<'a> {
    /// Sampled actions, row-major.
    Sampled(&'a [SquashedGaussian]),
    /// A matrix of actions, one row per input row.
    Given(MatRef<'a, f32>),
}

/// Writes `[obs, actions]` into the first `obs.nrows()` rows of `x`.
pub fn concat(x: &mut Mat<f32>, obs: MatRef<'_, f32>, actions: Actions<'_>) {
    let o = obs.ncols();
    let a = x.ncols() - o;
    for i in 0..obs.nrows() {
        for d in 0..o {
            x[(i, d)] = obs[(i, d)];
        }
        for k in 0..a {
            x[(i, o + k)] = match actions {
                Actions::Sampled(s) => s[i * a + k].action,
                Actions::Given(m) => m[(i, k)],
            };
        }
    }
}

/// Sum over a row's action dimensions of the sampled log-probabilities.
pub fn row_log_prob(samples: &[SquashedGaussian], row: usize, act_dim: usize) -> f32 {
    samples[row * act_dim..(row + 1) * act_dim]
        .iter()
        .map(|s| s.log_prob)
        .sum()
}

/// An actor body: `inputs -> hidden -> (mu, raw log-std)` for `act_dim` actions and
/// `extra` further outputs (SAC-Hybrid's switch logits), the trunk Xavier-uniform and the
/// heads variance-scaling with gain 0.3 (TAAC.md section 2).
pub fn actor_net(
    inputs: usize,
    hidden: &[usize],
    act_dim: usize,
    extra: usize,
    rng: &mut impl rand::Rng,
) -> Mlp {
    Mlp::new(
        inputs,
        hidden,
        2 * act_dim + extra,
        Init::XavierUniform,
        Init::VarianceScaling { gain: 0.3 },
        rng,
    )
}

/// Two independently initialised critic replicas on `inputs = obs + act` inputs with
/// `heads` outputs (1, or SAC-Krep's one per repeat count): hidden layers
/// variance-scaling with gain sqrt(1/3) times ALF's ReLU gain sqrt(2), the output
/// uniform in +-0.003 (TAAC.md section 2).
pub fn critic_pair(
    inputs: usize,
    hidden: &[usize],
    heads: usize,
    rng: &mut impl rand::Rng,
) -> [Mlp; 2] {
    let hidden_init = Init::VarianceScaling {
        gain: (2.0f32 / 3.0).sqrt(),
    };
    let mut critic = || {
        Mlp::new(
            inputs,
            hidden,
            heads,
            hidden_init,
            Init::Uniform { limit: 0.003 },
            rng,
        )
    };
    [critic(), critic()]
}

/// The Polyak update of both target replicas from their online critics.
pub fn polyak(targets: &mut [Mlp; 2], critics: &[Mlp; 2], tau: f32) {
    for (t, o) in targets.iter_mut().zip(critics) {
        t.polyak_from(o, tau);
    }
}

/// True when a checkpoint's critics and targets all have the shape of `critic`.
pub fn critics_fit(critics: &[Mlp; 2], targets: &[Mlp; 2], critic: &Mlp) -> bool {
    critics.iter().chain(targets).all(|c| c.same_shape(critic))
}
