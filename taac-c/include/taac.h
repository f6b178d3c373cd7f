/* taac.h: the C interface of taac-infer (taac-c). Link with libtaac_c.a.
 *
 * A decider runs one policy file: it decodes and validates the file once, then takes a
 * decision per control tick in fixed memory, with no allocation and no panic. The file's
 * bytes are read in place, so they must stay where they are, unchanged, for as long as
 * the decider is used (a policy in flash does).
 *
 *     static uint8_t storage[TAAC_DECIDER_BYTES] __attribute__((aligned(8)));
 *     taac_decider *d;
 *     int err = taac_decider_init(storage, sizeof storage, policy, policy_len, 1, &d);
 *     ...
 *     taac_decision info;
 *     float command[1];
 *     err = taac_decide(d, reading, 2, TAAC_GREEDY, command, 1, &info);
 *     if (err != TAAC_OK) { hold the last command }
 *
 * Capacities: observations up to 64 values, actions up to 16, hidden layers up to 256
 * wide; a file beyond them is refused (TAAC_ERR_OVER_CAPACITY).
 */
#ifndef TAAC_H
#define TAAC_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bytes and alignment of a decider's storage (taac_decider_size() and
 * taac_decider_align() return the exact values; these bound them). */
#define TAAC_DECIDER_BYTES 8192
#define TAAC_DECIDER_ALIGN 8

typedef struct taac_decider taac_decider;

/* Decision modes. */
#define TAAC_GREEDY 0  /* evaluation: the mean action, the better option */
#define TAAC_SAMPLED 1 /* rollout: sampled from the policy's seeded generator */

/* Results: 0, or a negative code (taac_error_name() names it). */
#define TAAC_OK 0
#define TAAC_ERR_NULL (-1)             /* a required pointer is NULL */
#define TAAC_ERR_STORAGE (-2)          /* storage too small or misaligned */
#define TAAC_ERR_MODE (-3)             /* a mode other than TAAC_GREEDY, TAAC_SAMPLED */
#define TAAC_ERR_TRUNCATED (-10)       /* the file ends early */
#define TAAC_ERR_BAD_MAGIC (-11)       /* not a policy file */
#define TAAC_ERR_VERSION (-12)         /* a format version this build cannot read */
#define TAAC_ERR_CHECKSUM (-13)        /* the CRC does not match */
#define TAAC_ERR_TRAILING (-14)        /* bytes after the checksum */
#define TAAC_ERR_MALFORMED (-15)       /* the payload is not a model */
#define TAAC_ERR_OVER_CAPACITY (-16)   /* a dimension over the capacities above */
#define TAAC_ERR_SHAPE (-17)           /* a tensor of the wrong length or layer count */
#define TAAC_ERR_NON_FINITE (-18)      /* a NaN or infinite weight */
#define TAAC_ERR_INVALID_VALUE (-19)   /* a value out of its range */
#define TAAC_ERR_FORMAT (-20)          /* another format error */
#define TAAC_ERR_OBS_LENGTH (-30)      /* the observation has the wrong length */
#define TAAC_ERR_NON_FINITE_OBS (-31)  /* a NaN or infinite reading */
#define TAAC_ERR_OVERFLOW (-32)        /* the networks overflowed on an extreme reading */
#define TAAC_ERR_ACTION_LENGTH (-33)   /* the action buffer is shorter than the action */
#define TAAC_ERR_DECIDE (-34)          /* another decision error */

/* What a decision chose, beside its action. */
typedef struct taac_decision {
    uint8_t switched; /* 1: acted on the new proposal; 0: repeated the previous action */
    float q_repeat;   /* the critic's value of repeating (NaN on a held tick) */
    float q_switch;   /* its value of switching */
} taac_decision;

size_t taac_decider_size(void);
size_t taac_decider_align(void);

/* Decodes `policy` and builds a decider in `storage`; on success sets *decider. */
int taac_decider_init(void *storage, size_t storage_len, const uint8_t *policy,
                      size_t policy_len, uint64_t seed, taac_decider **decider);

/* Observation and action dimensions of the decider's policy. */
size_t taac_obs_dim(const taac_decider *decider);
size_t taac_act_dim(const taac_decider *decider);

/* Starts an episode: the previous action becomes zero. */
void taac_reset(taac_decider *decider);

/* One decision at `obs` (obs_len values); writes the command, in the plant's units,
 * into `action` (action_len >= taac_act_dim()) and, if `info` is not NULL, what was
 * chosen. On an error nothing is written and the decider's state is unchanged: hold the
 * last command. */
int taac_decide(taac_decider *decider, const float *obs, size_t obs_len, int mode,
                float *action, size_t action_len, taac_decision *info);

/* The name of a result code, e.g. "TAAC_ERR_CHECKSUM". */
const char *taac_error_name(int code);

#ifdef __cplusplus
}
#endif

#endif /* TAAC_H */
