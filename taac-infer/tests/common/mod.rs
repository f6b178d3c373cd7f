//! Shared by the integration tests and the benches: the hand-computable tiny model,
//! a seeded random model of any shape, and a plain f64 reference of the decision.
#![allow(dead_code, missing_docs)]

use taac_infer::format::{
    Activation, Actor, Critic, Dense, F32Slice, MAX_HIDDEN_LAYERS, Model, ObsNorm, Switching,
    WeightEncoding, Wiring, encode_quantized, encode_to_vec,
};

pub type Owned = Model<Vec<f32>>;

fn dense(weight: &[f32], bias: &[f32]) -> Dense<Vec<f32>> {
    Dense {
        weight: weight.to_vec(),
        bias: bias.to_vec(),
    }
}

fn layers(list: Vec<Dense<Vec<f32>>>) -> heapless::Vec<Dense<Vec<f32>>, MAX_HIDDEN_LAYERS> {
    let mut out = heapless::Vec::new();
    for l in list {
        assert!(out.push(l).is_ok(), "too many layers");
    }
    out
}

/// The tiny model whose decisions `tests/decide.rs` works out by hand.
///
/// obs 2, act 1, hidden [2], ReLU, normalisation mean [1, 0] std [2, 1], bounds [0, 10].
/// - projection: `p = [a_prev, 0.5 - a_prev]`
/// - actor: `h = relu([s0, s1 + p0])`, `mu = h0 + h1`, `log_std = -1`
/// - critic 1: `Q1 = relu(s0 + a) + relu(s1 - a)`
/// - critic 2: `Q2 = relu(s0 + 2a) + 0.5`
pub fn tiny() -> Owned {
    Model {
        obs_dim: 2,
        act_dim: 1,
        hidden: heapless::Vec::from_slice(&[2]).unwrap(),
        activation: Activation::Relu,
        obs_norm: Some(ObsNorm {
            mean: vec![1.0, 0.0],
            std: vec![2.0, 1.0],
        }),
        action_low: vec![0.0],
        action_high: vec![10.0],
        log_std_min: -5.0,
        log_std_max: 2.0,
        actor: Actor {
            prev_projection: dense(&[1.0, -1.0], &[0.0, 0.5]),
            trunk: layers(vec![dense(
                &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0],
                &[0.0, 0.0],
            )]),
            mean: dense(&[1.0, 1.0], &[0.0]),
            log_std: dense(&[0.0, 0.0], &[-1.0]),
        },
        critic: Critic {
            trunk: layers(vec![dense(&[1.0, 0.0, 1.0, 0.0, 1.0, -1.0], &[0.0, 0.0])]),
            output: dense(&[1.0, 1.0], &[0.0]),
        },
        critic2: Some(Critic {
            trunk: layers(vec![dense(&[1.0, 0.0, 2.0, 0.0, 0.0, 0.0], &[0.0, 0.0])]),
            output: dense(&[1.0, 0.0], &[0.5]),
        }),
        switch_alpha: 0.5,
        advantage_clip: false,
        switching: Switching::Critic,
    }
}

/// The tiny model with three-headed critics for [`Switching::Count`]: the trunks are
/// `tiny`'s, so at obs [3, 0.25] (s = [1, 0.25], a_hat = t = tanh(1.25)) critic 1's
/// hidden layer is [1 + t, 0] and critic 2's [1 + 2t, 0]. Heads:
/// - critic 1: `[h0 + h1, h1 + 1, 0.5 h0 + 1]` = [1 + t, 1, 1.5 + 0.5 t]
/// - critic 2: `[h0 + 0.5, h0 - 1, 3]` = [1.5 + 2t, 2t, 3]
///
/// The min per count is [1 + t, 1, 1.5 + 0.5 t]: the best is a hold of three ticks.
pub fn counted() -> Owned {
    let mut m = tiny();
    m.switching = Switching::Count(3);
    m.critic.output.weight = vec![1.0, 1.0, 0.0, 1.0, 0.5, 0.0];
    m.critic.output.bias = vec![0.0, 1.0, 1.0];
    let c2 = m.critic2.as_mut().unwrap();
    c2.output.weight = vec![1.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    c2.output.bias = vec![0.5, -1.0, 3.0];
    m
}

/// The tiny model under [`Switching::Gate`] (a SAC-Hybrid policy): its actor's hidden
/// layer `h = relu([s0, s1 + p0])` also feeds the logits `l_repeat = h1 + 0.5`,
/// `l_switch = h0`, and the critics read `[s, a_prev, a_hat]`:
/// - critic 1: `h = relu([s0 + a_prev, a_hat])`, `(Q0, Q1) = (h0, h1)`
/// - critic 2: `h = relu([s0, 0])`, `(Q0, Q1) = (h0 + 0.5, h0 + 0.25)`
pub fn gated() -> Owned {
    let mut m = tiny();
    m.switching = Switching::Gate(dense(&[0.0, 1.0, 1.0, 0.0], &[0.5, 0.0]));
    m.critic = Critic {
        trunk: layers(vec![dense(
            &[1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            &[0.0, 0.0],
        )]),
        output: dense(&[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]),
    };
    m.critic2 = Some(Critic {
        trunk: layers(vec![dense(
            &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[0.0, 0.0],
        )]),
        output: dense(&[1.0, 0.0, 1.0, 0.0], &[0.5, 0.25]),
    });
    m
}

/// Shape of a random model.
#[derive(Clone, Debug)]
pub struct Shape {
    pub obs: u16,
    pub act: u16,
    pub hidden: Vec<u16>,
    pub two_critics: bool,
    pub norm: bool,
    pub activation: Activation,
}

impl Shape {
    /// MountainCarContinuous dims with two critic replicas.
    pub fn mcc(width: u16) -> Self {
        Self {
            obs: 2,
            act: 1,
            hidden: vec![width, width],
            two_critics: true,
            norm: false,
            activation: Activation::Relu,
        }
    }
}

/// SplitMix64, enough for test weights.
pub struct Gen(pub u64);

impl Gen {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform on `[-1, 1)`.
    pub fn sym(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    pub fn vec(&mut self, n: usize, scale: f32) -> Vec<f32> {
        (0..n).map(|_| self.sym() * scale).collect()
    }
}

/// A layer with Xavier-like weight scales, so activations stay O(1).
fn random_layer(g: &mut Gen, inputs: usize, outputs: usize) -> Dense<Vec<f32>> {
    Dense {
        weight: g.vec(inputs * outputs, (3.0 / inputs as f32).sqrt()),
        bias: g.vec(outputs, 0.1),
    }
}

/// Hidden layers of `shape` after `inputs` inputs; also returns the last width.
fn random_trunk(
    g: &mut Gen,
    shape: &Shape,
    inputs: usize,
) -> (heapless::Vec<Dense<Vec<f32>>, MAX_HIDDEN_LAYERS>, usize) {
    let mut width = inputs;
    let mut list = Vec::new();
    for &h in &shape.hidden {
        list.push(random_layer(g, width, usize::from(h)));
        width = usize::from(h);
    }
    (layers(list), width)
}

/// A random model of `shape`, the same for the same seed.
pub fn random(shape: &Shape, seed: u64) -> Owned {
    let mut g = Gen(seed);
    let obs = usize::from(shape.obs);
    let act = usize::from(shape.act);
    let (actor_trunk, last) = random_trunk(&mut g, shape, 2 * obs);
    let actor = Actor {
        prev_projection: random_layer(&mut g, act, obs),
        trunk: actor_trunk,
        mean: random_layer(&mut g, last, act),
        log_std: random_layer(&mut g, last, act),
    };
    let critic = |g: &mut Gen| {
        let (trunk, last) = random_trunk(g, shape, obs + act);
        Critic {
            trunk,
            output: random_layer(g, last, 1),
        }
    };
    let c1 = critic(&mut g);
    let c2 = shape.two_critics.then(|| critic(&mut g));
    let obs_norm = shape.norm.then(|| ObsNorm {
        mean: g.vec(obs, 1.0),
        std: g.vec(obs, 0.5).iter().map(|v| v.abs() + 0.5).collect(),
    });
    let low: Vec<f32> = g.vec(act, 1.0).iter().map(|v| v - 2.0).collect();
    let high: Vec<f32> = g.vec(act, 1.0).iter().map(|v| v + 2.0).collect();
    Model {
        obs_dim: shape.obs,
        act_dim: shape.act,
        hidden: heapless::Vec::from_slice(&shape.hidden).unwrap(),
        activation: shape.activation,
        obs_norm,
        action_low: low,
        action_high: high,
        log_std_min: -20.0,
        log_std_max: 2.0,
        actor,
        critic: c1,
        critic2: c2,
        switch_alpha: 0.2,
        advantage_clip: false,
        switching: Switching::Critic,
    }
}

/// `random(shape, seed)` under a learned rule: `Count(3)` (three-headed critics) or
/// `Gate` (a random switch head, two-headed critics on `[s, a_prev, a_hat]`).
pub fn random_rule(shape: &Shape, seed: u64, gate: bool) -> Owned {
    let mut m = random(shape, seed);
    let mut g = Gen(seed ^ 0x5eed);
    let (obs, act) = (usize::from(shape.obs), usize::from(shape.act));
    let (inputs, outputs) = if gate {
        (obs + 2 * act, 2)
    } else {
        (obs + act, 3)
    };
    let critic = |g: &mut Gen| {
        let (trunk, last) = random_trunk(g, shape, inputs);
        Critic {
            trunk,
            output: random_layer(g, last, outputs),
        }
    };
    m.critic = critic(&mut g);
    m.critic2 = shape.two_critics.then(|| critic(&mut g));
    let last = usize::from(*shape.hidden.last().unwrap());
    m.switching = if gate {
        Switching::Gate(random_layer(&mut g, last, 2))
    } else {
        Switching::Count(3)
    };
    m
}

pub fn view(m: &Owned) -> Model<F32Slice<'_>> {
    m.map(&|v: &Vec<f32>| F32Slice(v))
}

/// f32 weights, nothing said about the plant.
pub fn unknown() -> Wiring<'static, F32Slice<'static>> {
    Wiring::unknown(WeightEncoding::F32)
}

/// A random policy of `width`-wide layers with MountainCarContinuous' dimensions and
/// actuator bounds, written as `dir/mcc.taac` (for the command-line and PIL tests).
pub fn mcc_file(dir: &std::path::Path, width: u16, seed: u64) -> std::path::PathBuf {
    let mut model = random(&Shape::mcc(width), seed);
    (model.action_low, model.action_high) = (vec![-1.0], vec![1.0]);
    let path = dir.join("mcc.taac");
    std::fs::write(&path, bytes(&model)).unwrap();
    path
}

/// The file of `m` with f32 weights and nothing said about its plant.
pub fn bytes(m: &Owned) -> Vec<u8> {
    encode_to_vec(&view(m), &unknown()).expect("encodes")
}

/// The file of `m` with its weights quantised as `wiring` says.
pub fn bytes_as(m: &Owned, wiring: &Wiring<'_, F32Slice<'_>>) -> Vec<u8> {
    encode_quantized(&view(m), wiring).expect("encodes")
}

// ---- f64 reference, written for clarity rather than speed ----

fn act_fn(a: Activation, x: f64) -> f64 {
    match a {
        Activation::Relu => x.max(0.0),
        Activation::Tanh => x.tanh(),
    }
}

fn apply(d: &Dense<Vec<f32>>, x: &[f64]) -> Vec<f64> {
    let n = x.len();
    d.bias
        .iter()
        .enumerate()
        .map(|(j, b)| {
            f64::from(*b)
                + (0..n)
                    .map(|i| f64::from(d.weight[j * n + i]) * x[i])
                    .sum::<f64>()
        })
        .collect()
}

fn trunk_ref(layers: &[Dense<Vec<f32>>], a: Activation, x: Vec<f64>) -> Vec<f64> {
    layers.iter().fold(x, |h, l| {
        apply(l, &h).into_iter().map(|v| act_fn(a, v)).collect()
    })
}

pub fn normalise_ref(m: &Owned, obs: &[f32]) -> Vec<f64> {
    match &m.obs_norm {
        Some(n) => obs
            .iter()
            .zip(n.mean.iter().zip(&n.std))
            .map(|(o, (mu, sd))| (f64::from(*o) - f64::from(*mu)) / f64::from(*sd))
            .collect(),
        None => obs.iter().map(|o| f64::from(*o)).collect(),
    }
}

/// `(mu, log_std)` of the actor.
pub fn actor_ref(m: &Owned, s: &[f64], prev: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let p = apply(&m.actor.prev_projection, prev);
    let x: Vec<f64> = s.iter().chain(&p).copied().collect();
    let h = trunk_ref(&m.actor.trunk, m.activation, x);
    (apply(&m.actor.mean, &h), apply(&m.actor.log_std, &h))
}

/// `min_i Q_i(s, a)`.
pub fn critic_ref(m: &Owned, s: &[f64], a: &[f64]) -> f64 {
    let x: Vec<f64> = s.iter().chain(a).copied().collect();
    let q =
        |c: &Critic<Vec<f32>>| apply(&c.output, &trunk_ref(&c.trunk, m.activation, x.clone()))[0];
    let q1 = q(&m.critic);
    m.critic2.as_ref().map_or(q1, |c| q1.min(q(c)))
}

/// Per output, `min_i Q_i(x)` of critics with several outputs.
pub fn critic_heads_ref(m: &Owned, x: &[f64]) -> Vec<f64> {
    let q = |c: &Critic<Vec<f32>>| apply(&c.output, &trunk_ref(&c.trunk, m.activation, x.to_vec()));
    let q1 = q(&m.critic);
    match &m.critic2 {
        Some(c) => q1.iter().zip(q(c)).map(|(a, b)| a.min(b)).collect(),
        None => q1,
    }
}

/// The gate's logits `(l_repeat, l_switch)` of a [`Switching::Gate`] model.
pub fn logits_ref(m: &Owned, s: &[f64], prev: &[f64]) -> Vec<f64> {
    let Switching::Gate(gate) = &m.switching else {
        panic!("not a gate model")
    };
    let p = apply(&m.actor.prev_projection, prev);
    let x: Vec<f64> = s.iter().chain(&p).copied().collect();
    apply(gate, &trunk_ref(&m.actor.trunk, m.activation, x))
}

/// The greedy decision: `(a_hat, q0, q1)`.
pub fn greedy_ref(m: &Owned, obs: &[f32], prev: &[f64]) -> (Vec<f64>, f64, f64) {
    let s = normalise_ref(m, obs);
    let (mu, _) = actor_ref(m, &s, prev);
    let a_hat: Vec<f64> = mu.iter().map(|v| v.tanh()).collect();
    (
        a_hat.clone(),
        critic_ref(m, &s, prev),
        critic_ref(m, &s, &a_hat),
    )
}
