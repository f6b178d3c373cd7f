//! Hand-computed decisions of the tiny model (see `common::tiny` for its weights).

mod common;

use taac_infer::{DecideError, Decider, Mode, Policy};

type Tiny<'a> = Decider<'a, 2, 1, 2>;

const TANH_1_25: f32 = 0.848_283_64;

/// micromath's tanh is within 1.1e-3, times the bounds' half-range of 5.
const TOL: f32 = if cfg!(feature = "micromath") {
    6e-3
} else {
    1e-6
};

fn close(a: f32, b: f32) {
    assert!((a - b).abs() < TOL, "{a} vs {b}");
}

#[test]
fn switches_when_the_proposal_is_worth_more() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    // obs [3, 0.25] -> s = [1, 0.25]; a_prev = 0 -> p = [0, 0.5];
    // h = relu([1, 0.25 + 0]) = [1, 0.25]; mu = 1.25; a_hat = tanh(1.25).
    // q0 = min(relu(1) + relu(0.25), relu(1) + 0.5) = min(1.25, 1.5) = 1.25
    // q1 = min(relu(1 + t) + relu(0.25 - t), relu(1 + 2t) + 0.5) = 1 + t
    let out = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    close(out.q_repeat, 1.25);
    close(out.q_switch, 1.0 + TANH_1_25);
    assert!(out.switched);
    close(out.net_action()[0], TANH_1_25);
    // bounds [0, 10]: (a + 1) * 5
    close(out.action()[0], (TANH_1_25 + 1.0) * 5.0);
    close(d.prev_action()[0], TANH_1_25);
}

#[test]
fn repeats_when_the_previous_action_is_worth_more() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    // a_prev = t = tanh(1.25); obs [1, -2] -> s = [0, -2]; p = [t, 0.5 - t];
    // h = relu([0, -2 + t]) = [0, 0]; mu = 0; a_hat = 0.
    // q0 = min(relu(t) + relu(-2 - t), relu(2t) + 0.5) = t
    // q1 = min(0 + 0, 0 + 0.5) = 0
    let out = d.decide(&[1.0, -2.0], Mode::Greedy).unwrap();
    close(out.q_repeat, TANH_1_25);
    close(out.q_switch, 0.0);
    assert!(!out.switched);
    close(out.action()[0], (TANH_1_25 + 1.0) * 5.0);
    close(d.prev_action()[0], TANH_1_25);
}

#[test]
fn the_always_rule_acts_where_the_critic_would_repeat() {
    let mut m = common::tiny();
    m.switching = taac_infer::format::Switching::Always;
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    // the second decision of the test above: the critic prefers a_prev (q0 = t > q1 = 0),
    // but the rule acts on the proposal a_hat = 0; the values are still reported
    for mode in [Mode::Greedy, Mode::Sampled] {
        d.set_prev_action(&[TANH_1_25]).unwrap();
        let out = d.decide(&[1.0, -2.0], mode).unwrap();
        close(out.q_repeat, TANH_1_25);
        assert!(out.switched, "{mode:?}");
        if mode == Mode::Greedy {
            close(out.q_switch, 0.0);
            close(out.net_action()[0], 0.0);
            close(out.action()[0], 5.0);
        }
    }
}

#[test]
fn the_hold_rule_decides_once_per_hold_and_repeats_in_between() {
    let mut m = common::tiny();
    m.switching = taac_infer::format::Switching::Hold(3);
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    // tick 0 decides (as the first test: a_hat = tanh(1.25), acted on)
    let first = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    assert!(first.switched);
    close(first.net_action()[0], TANH_1_25);
    // ticks 1 and 2 hold it whatever they read, without running the networks
    for obs in [[1.0, -2.0], [-7.0, 4.0]] {
        let held = d.decide(&obs, Mode::Sampled).unwrap();
        assert!(!held.switched);
        assert_eq!(held.net_action(), first.net_action());
        assert_eq!(held.action(), first.action());
        assert!(held.q_repeat.is_nan() && held.q_switch.is_nan());
    }
    // a bad reading in a hold is still refused, and does not use up a held tick
    let err = d.decide(&[f32::NAN, 0.0], Mode::Greedy).unwrap_err();
    assert_eq!(err, DecideError::NonFiniteObservation { index: 0 });
    // tick 3 decides again: the second test's situation, where the critic would repeat,
    // but the rule acts (a_hat = 0)
    let next = d.decide(&[1.0, -2.0], Mode::Greedy).unwrap();
    assert!(next.switched);
    close(next.q_repeat, TANH_1_25);
    close(next.net_action()[0], 0.0);
    // reset ends a hold: the next tick decides
    d.reset();
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    assert!(!d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    d.reset();
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    // a hold of one tick is the always rule; of zero, refused
    m.switching = taac_infer::format::Switching::Hold(1);
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    for _ in 0..3 {
        assert!(d.decide(&[1.0, -2.0], Mode::Greedy).unwrap().switched);
    }
    // (validation, shared by the encoder and the decoder)
    m.switching = taac_infer::format::Switching::Hold(0);
    let mut buf = [0u8; 512];
    assert_eq!(
        taac_infer::format::encode(&common::view(&m), &common::unknown(), &mut buf),
        Err(taac_infer::FormatError::InvalidValue {
            field: taac_infer::error::Field::HoldTicks
        })
    );
}

#[test]
fn a_count_rule_holds_the_proposal_for_its_best_count() {
    let m = common::counted();
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    let first = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    assert!(first.switched);
    close(first.net_action()[0], TANH_1_25);
    close(first.q_switch, 1.5 + 0.5 * TANH_1_25);
    assert!(first.q_repeat.is_nan());
    // two held ticks run no network, whatever the reading
    for obs in [[1.0, -2.0], [-7.0, 4.0]] {
        let held = d.decide(&obs, Mode::Greedy).unwrap();
        assert!(!held.switched && held.q_switch.is_nan());
        assert_eq!(held.net_action(), first.net_action());
    }
    // the fourth tick decides again; the policy counts only critic work for the proposal
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    let policy = Policy::from_bytes(&bytes).unwrap();
    assert_eq!(
        policy.multiply_adds_per_decision(),
        2 + 8 + 2 + 2 + 2 * (6 + 6)
    );
    // a tie goes to the shorter hold: make count 1 worth exactly as much as count 3
    let mut tie = common::counted();
    tie.critic.output.weight = vec![0.5, 0.0, 1.0, 1.0, 0.5, 0.0];
    tie.critic.output.bias = vec![1.0, 1.0, 1.0];
    let bytes = common::bytes(&tie);
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
}

/// Sampled counts follow exp(Q_k / alpha') with alpha' = 0.5.
#[test]
fn sampled_counts_follow_the_boltzmann_distribution() {
    let mut m = common::counted();
    m.log_std_min = -20.0;
    m.log_std_max = -20.0;
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 7).unwrap();
    let t = f64::from(TANH_1_25);
    let q = [1.0 + t, 1.0, 1.5 + 0.5 * t];
    let w: Vec<f64> = q.iter().map(|v| (v / 0.5).exp()).collect();
    let total: f64 = w.iter().sum();
    let n = 20_000;
    let mut seen = [0usize; 3];
    for _ in 0..n {
        d.reset();
        assert!(d.decide(&[3.0, 0.25], Mode::Sampled).unwrap().switched);
        let mut k = 1;
        while k < 3 && !d.decide(&[3.0, 0.25], Mode::Sampled).unwrap().switched {
            k += 1;
        }
        seen[k - 1] += 1;
    }
    for k in 0..3 {
        let freq = seen[k] as f64 / f64::from(n);
        assert!(
            (freq - w[k] / total).abs() < 0.012,
            "count {}: {freq}",
            k + 1
        );
    }
}

#[test]
fn a_count_rule_needs_one_critic_output_per_count() {
    let mut buf = [0u8; 512];
    let encode = |m: &common::Owned, buf: &mut [u8]| {
        taac_infer::format::encode(&common::view(m), &common::unknown(), buf).map(|_| ())
    };
    for n in [0, 17] {
        let mut m = common::counted();
        m.switching = taac_infer::format::Switching::Count(n);
        assert_eq!(
            encode(&m, &mut buf),
            Err(taac_infer::FormatError::InvalidValue {
                field: taac_infer::error::Field::HoldCounts(n)
            })
        );
    }
    let mut m = common::tiny();
    m.switching = taac_infer::format::Switching::Count(3);
    assert!(matches!(
        encode(&m, &mut buf),
        Err(taac_infer::FormatError::LengthMismatch {
            expected_bytes: 24,
            found_bytes: 8,
            ..
        })
    ));
}

#[test]
fn a_gate_rule_switches_on_the_actors_own_head() {
    let bytes = common::bytes(&common::gated());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    // obs [3, 0.25], a_prev = 0: h = [1, 0.25], l_repeat = 0.75 < l_switch = 1: switch.
    // Critics at [s, 0, t]: critic 1 (1, t), critic 2 (1.5, 1.25): min (1, t).
    let first = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    assert!(first.switched);
    close(first.net_action()[0], TANH_1_25);
    close(first.q_repeat, 1.0);
    close(first.q_switch, TANH_1_25);
    // obs [1, -2] (s = [0, -2]), a_prev = t: h = [0, 0], a_hat = 0, l_repeat = 0.5 > 0:
    // repeat. The critics only report: at [s, t, 0] critic 1 gives (t, 0), critic 2
    // (0.5, 0.25)
    let next = d.decide(&[1.0, -2.0], Mode::Greedy).unwrap();
    assert!(!next.switched);
    close(next.net_action()[0], TANH_1_25);
    close(next.q_repeat, 0.5);
    close(next.q_switch, 0.0);
    let policy = Policy::from_bytes(&bytes).unwrap();
    // actor 14 + gate 4, critics once: 2 x (8 + 4)
    assert_eq!(policy.multiply_adds_per_decision(), 14 + 4 + 2 * (8 + 4));
}

/// Sampled switches follow sigmoid(l_switch - l_repeat) = sigmoid(0.25).
#[test]
fn sampled_gate_switches_follow_the_logits() {
    let bytes = common::bytes(&common::gated());
    let mut d = Tiny::from_bytes(&bytes, 11).unwrap();
    let n = 20_000;
    let mut switched = 0;
    for _ in 0..n {
        d.reset();
        switched += usize::from(d.decide(&[3.0, 0.25], Mode::Sampled).unwrap().switched);
    }
    let expected = 1.0 / (1.0 + (-0.25f64).exp());
    let freq = switched as f64 / f64::from(n);
    assert!((freq - expected).abs() < 0.012, "{freq} vs {expected}");
}

#[test]
fn a_gate_rule_needs_its_head_and_three_part_critics() {
    let mut buf = [0u8; 512];
    let encode = |m: &common::Owned, buf: &mut [u8]| {
        taac_infer::format::encode(&common::view(m), &common::unknown(), buf).map(|_| ())
    };
    let mut m = common::gated();
    if let taac_infer::format::Switching::Gate(g) = &mut m.switching {
        g.bias.push(0.0);
    }
    assert!(matches!(
        encode(&m, &mut buf),
        Err(taac_infer::FormatError::LengthMismatch {
            tensor: taac_infer::error::Tensor {
                layer: taac_infer::error::Layer::GateHead,
                ..
            },
            ..
        })
    ));
    // the plain critics read [s, a]: 3 inputs, not the gate's 4
    let mut m = common::tiny();
    m.switching = common::gated().switching;
    assert!(matches!(
        encode(&m, &mut buf),
        Err(taac_infer::FormatError::LengthMismatch {
            expected_bytes: 32,
            found_bytes: 24,
            ..
        })
    ));
}

#[test]
fn reset_zeroes_a_prev_and_an_exact_tie_repeats() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    d.reset();
    assert_eq!(d.prev_action(), &[0.0]);
    // a_prev = 0, obs [1, -2]: a_hat = tanh(0) = 0 = a_prev, so q0 == q1 exactly.
    let out = d.decide(&[1.0, -2.0], Mode::Greedy).unwrap();
    assert_eq!(out.q_repeat, out.q_switch);
    assert!(!out.switched);
    close(out.action()[0], 5.0);
}

/// With the log-std pinned at -20 the sampled proposal is tanh(mu) to f32 precision, so
/// the switch frequency must be sigmoid(A / alpha'), A = q1 - q0 = t - 0.25.
#[test]
fn sampled_switch_frequency_is_sigmoid_of_advantage_over_alpha() {
    let mut m = common::tiny();
    m.log_std_min = -20.0;
    m.log_std_max = -20.0;
    let bytes = common::bytes(&m);
    let mut d = Tiny::from_bytes(&bytes, 42).unwrap();
    let n = 20_000;
    let mut switched = 0;
    for _ in 0..n {
        d.reset();
        let out = d.decide(&[3.0, 0.25], Mode::Sampled).unwrap();
        close(out.q_switch - out.q_repeat, TANH_1_25 - 0.25);
        switched += usize::from(out.switched);
    }
    let expected = 1.0 / (1.0 + (-(f64::from(TANH_1_25) - 0.25) / 0.5).exp());
    let freq = switched as f64 / n as f64;
    assert!((freq - expected).abs() < 0.012, "{freq} vs {expected}");
}

/// Advantage clipping lifts a negative advantage to 0: P(switch) = 0.5, not sigmoid(A/alpha').
#[test]
fn advantage_clipping_makes_a_losing_proposal_a_coin_flip() {
    let run = |clip: bool| {
        let mut m = common::tiny();
        m.log_std_min = -20.0;
        m.log_std_max = -20.0;
        m.advantage_clip = clip;
        let bytes = common::bytes(&m);
        let mut d = Tiny::from_bytes(&bytes, 7).unwrap();
        let n = 20_000;
        let mut switched = 0;
        for _ in 0..n {
            d.reset();
            d.decide(&[3.0, 0.25], Mode::Greedy).unwrap(); // a_prev = t
            let out = d.decide(&[1.0, -2.0], Mode::Sampled).unwrap(); // A = -t
            switched += usize::from(out.switched);
        }
        switched as f64 / n as f64
    };
    let unclipped = 1.0 / (1.0 + (f64::from(TANH_1_25) / 0.5).exp());
    assert!((run(false) - unclipped).abs() < 0.012);
    assert!((run(true) - 0.5).abs() < 0.012);
}

#[test]
fn sampled_proposals_spread_with_the_policy_std() {
    // log_std = -1: z = 1.25 + e^-1 * eps; the mean of atanh(a_hat) is 1.25, its std e^-1.
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 3).unwrap();
    let n = 20_000;
    let zs: Vec<f64> = (0..n)
        .map(|_| {
            d.reset();
            let out = d.decide(&[3.0, 0.25], Mode::Sampled).unwrap();
            // recover z from q1 = 1 + tanh(z) (critic 1 on this input, for tanh(z) < 1.25)
            f64::from(out.q_switch - 1.0).atanh()
        })
        .collect();
    let mean = zs.iter().sum::<f64>() / n as f64;
    let sd = (zs.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    assert!((mean - 1.25).abs() < 0.01, "{mean}");
    assert!((sd - (-1.0f64).exp()).abs() < 0.01, "{sd}");
}

#[test]
fn bad_observations_are_errors_and_leave_the_state_alone() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Sampled).unwrap();
    let before = d.clone();
    assert_eq!(
        d.decide(&[1.0], Mode::Greedy),
        Err(DecideError::ObservationLength {
            expected: 2,
            found: 1
        })
    );
    assert_eq!(
        d.decide(&[1.0, f32::NAN], Mode::Sampled),
        Err(DecideError::NonFiniteObservation { index: 1 })
    );
    assert_eq!(
        d.decide(&[f32::INFINITY, 0.0], Mode::Greedy),
        Err(DecideError::NonFiniteObservation { index: 0 })
    );
    assert_eq!(d.prev_action(), before.prev_action());
    // the generator did not advance either: the next sampled decisions agree
    let mut twin = before;
    assert_eq!(
        d.decide(&[3.0, 0.25], Mode::Sampled),
        twin.decide(&[3.0, 0.25], Mode::Sampled)
    );
}

#[test]
fn overflowing_networks_are_reported_not_returned() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    // Finite but extreme: s = [1.7e38, 3.4e38], so Q1 = relu(s0 + a) + relu(s1 - a) = inf.
    assert_eq!(
        d.decide(&[f32::MAX, f32::MAX], Mode::Greedy),
        Err(DecideError::NumericOverflow)
    );
    close(d.prev_action()[0], TANH_1_25);
    // the same under the count and gate rules, whose critics run another way: there
    // critic 1's first head is relu(s0 + a) + relu(s1 - a) = inf, and under the gate
    // 3 relu(s0 + a_prev) = inf; critic 2 stays finite, so only a check per replica sees it
    let mut gated = common::gated();
    gated.critic.output.weight[0] = 3.0;
    for m in [common::counted(), gated] {
        let bytes = common::bytes(&m);
        let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
        assert_eq!(
            d.decide(&[f32::MAX, f32::MAX], Mode::Greedy),
            Err(DecideError::NumericOverflow)
        );
        assert_eq!(d.prev_action(), &[0.0], "an overflow changes nothing");
        assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    }
}

#[test]
fn capacity_is_checked_at_bind_time() {
    let bytes = common::bytes(&common::tiny());
    let policy = Policy::from_bytes(&bytes).unwrap();
    let err = Decider::<2, 1, 1>::new(policy.clone(), 0).unwrap_err();
    assert_eq!(
        err.to_string(),
        "width of hidden layer 0 is 2, over this build's capacity of 1"
    );
    assert!(Decider::<1, 1, 2>::new(policy.clone(), 0).is_err());
    assert!(Decider::<2, 0, 2>::new(policy, 0).is_err());
}

#[test]
fn the_previous_action_can_be_set_and_is_checked() {
    let bytes = common::bytes(&common::tiny());
    let mut d = Tiny::from_bytes(&bytes, 0).unwrap();
    d.set_prev_action(&[TANH_1_25]).unwrap();
    // as if the first decision had happened: the repeat case of the hand-computed test
    let out = d.decide(&[1.0, -2.0], Mode::Greedy).unwrap();
    assert!(!out.switched);
    close(out.q_repeat, TANH_1_25);
    assert_eq!(
        d.set_prev_action(&[2.0]),
        Err(DecideError::InvalidAction { index: 0 })
    );
    assert_eq!(
        d.set_prev_action(&[f32::NAN]),
        Err(DecideError::InvalidAction { index: 0 })
    );
    assert_eq!(
        d.set_prev_action(&[0.0, 0.0]),
        Err(DecideError::ActionLength {
            expected: 1,
            found: 2
        })
    );
    close(d.prev_action()[0], TANH_1_25);
}

#[test]
fn an_unbound_decider_refuses_to_decide_until_bound_in_place() {
    // a constant: a firmware's `static` of it is zeros in .bss
    static UNBOUND: Tiny<'static> = Tiny::unbound();
    assert!(!UNBOUND.is_bound());
    let bytes = common::bytes(&common::tiny());
    let wide = common::bytes(&common::random(&common::Shape::mcc(3), 1));
    let mut d = Tiny::unbound();
    assert!(!d.is_bound());
    assert_eq!(
        d.decide(&[3.0, 0.25], Mode::Greedy),
        Err(DecideError::Unbound)
    );
    // a file that does not fit is refused and leaves it unbound
    assert!(d.bind(&wide, 0).is_err());
    assert!(!d.is_bound());
    d.bind(&bytes, 0).unwrap();
    assert!(d.is_bound());
    let mut fresh = Tiny::from_bytes(&bytes, 0).unwrap();
    for obs in [[3.0, 0.25], [1.0, -2.0], [0.5, 0.5]] {
        let mode = Mode::Sampled;
        assert_eq!(d.decide(&obs, mode), fresh.decide(&obs, mode));
    }
    // binding again starts afresh (a_prev 0, the generator reseeded), and a refused
    // file leaves the bound policy deciding as before
    assert!(d.bind(&bytes[..bytes.len() - 1], 0).is_err());
    assert!(d.is_bound());
    d.bind(&bytes, 0).unwrap();
    assert_eq!(d.prev_action(), [0.0]);
    let mut fresh = Tiny::from_bytes(&bytes, 0).unwrap();
    assert_eq!(
        d.decide(&[3.0, 0.25], Mode::Sampled),
        fresh.decide(&[3.0, 0.25], Mode::Sampled)
    );
}
