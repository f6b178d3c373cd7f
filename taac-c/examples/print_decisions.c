/* Prints the decisions of the policy compiled in as a C array (policy.h, written by
 * `firmware-sim c-array FILE --out policy.h` or `taac-train export --c-array`) on the
 * fixed schedule of taac-infer's examples/print_decisions.rs, with every value's f32 bits,
 * so that CI can compare the C interface's decisions with the Rust API's exactly. */
#include "policy.h"
#include "taac.h"

#include <stdio.h>
#include <string.h>

static uint8_t storage[TAAC_DECIDER_BYTES] __attribute__((aligned(TAAC_DECIDER_ALIGN)));

static unsigned bits(float x) {
    unsigned u;
    memcpy(&u, &x, sizeof u);
    return u;
}

int main(void) {
    taac_decider *d = NULL;
    int err = taac_decider_init(storage, sizeof storage, taac_policy, taac_policy_LEN, 1, &d);
    if (err != TAAC_OK) {
        fprintf(stderr, "the policy is refused: %s\n", taac_error_name(err));
        return 2;
    }
    size_t n = taac_obs_dim(d), m = taac_act_dim(d);
    for (unsigned tick = 0; tick < 12; tick++) {
        if (tick == 6) taac_reset(d);
        float obs[64], action[16];
        for (size_t k = 0; k < n; k++) obs[k] = 0.3f * (float)k - 0.5f + 0.25f * (float)tick;
        taac_decision info;
        int mode = tick % 2 == 0 ? TAAC_GREEDY : TAAC_SAMPLED;
        err = taac_decide(d, obs, n, mode, action, m, &info);
        if (err != TAAC_OK) {
            printf("tick %u: error %s\n", tick, taac_error_name(err));
            continue;
        }
        printf("tick %u: switched %u q %08x %08x action", tick, info.switched, bits(info.q_repeat),
               bits(info.q_switch));
        for (size_t k = 0; k < m; k++) printf(" %08x", bits(action[k]));
        printf("\n");
    }
    return 0;
}
