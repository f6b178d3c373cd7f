//! What both targets do with bytes: decode, and if that succeeds, decide in both modes on
//! observations derived from the input, checking the output contract.

use taac_infer::format::Floats;
use taac_infer::{Decider, Mode};

pub fn decode_then_decide(bytes: &[u8]) {
    let Ok(mut d) = Decider::<16, 4, 64>::from_bytes(bytes, 0) else {
        return;
    };
    let m = d.policy().model().clone();
    let n = usize::from(m.obs_dim);
    // Observations from the tail of the input: ordinary, extreme and non-finite values.
    let mut obs = [0.0f32; 16];
    for (o, chunk) in obs.iter_mut().zip(bytes.rchunks_exact(4)) {
        *o = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
    }
    // two ticks per mode before a reset, so that a hold's held tick runs too
    for (tick, mode) in [Mode::Greedy, Mode::Greedy, Mode::Sampled, Mode::Sampled]
        .into_iter()
        .enumerate()
    {
        let before = d.prev_action().to_vec();
        match d.decide(&obs[..n], mode) {
            Ok(out) => {
                for (i, a) in out.action().iter().enumerate() {
                    let lo = m.action_low.value(i).unwrap();
                    let hi = m.action_high.value(i).unwrap();
                    assert!(
                        a.is_finite() && *a >= lo && *a <= hi,
                        "{a} outside [{lo}, {hi}]"
                    );
                }
            }
            Err(_) => assert_eq!(before, d.prev_action(), "an error changed the state"),
        }
        if tick % 2 == 1 {
            d.reset();
        }
    }
}
