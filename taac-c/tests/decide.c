/* The C interface as a C firmware uses it: the golden policy decoded into static
 * storage, the hand-computed decision (switch, 9.241418), a NaN reading refused with the
 * state unchanged, and every kind of bad argument answered with its code. Exits 0 when
 * all hold; prints what failed otherwise. */
#include "taac.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static uint8_t storage[TAAC_DECIDER_BYTES] __attribute__((aligned(TAAC_DECIDER_ALIGN)));
static int failures = 0;

#define CHECK(cond)                                                     \
    do {                                                                \
        if (!(cond)) {                                                  \
            fprintf(stderr, "%s:%d: failed: %s\n", __FILE__, __LINE__, #cond); \
            failures++;                                                 \
        }                                                               \
    } while (0)

static size_t load(const char *path, uint8_t *out, size_t cap) {
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    size_t n = fread(out, 1, cap, f);
    fclose(f);
    return n;
}

int main(int argc, char **argv) {
    static uint8_t policy[1 << 16];
    size_t len = load(argc > 1 ? argv[1] : "tiny-v5.taac", policy, sizeof policy);
    CHECK(len > 0);
    CHECK(taac_decider_size() <= TAAC_DECIDER_BYTES);
    CHECK(taac_decider_align() <= TAAC_DECIDER_ALIGN);

    taac_decider *d = NULL;
    CHECK(taac_decider_init(storage, sizeof storage, policy, len, 1, &d) == TAAC_OK);
    CHECK(d != NULL);
    CHECK(taac_obs_dim(d) == 2 && taac_act_dim(d) == 1);

    float command[1] = {0};
    taac_decision info;
    const float first[2] = {3.0f, 0.25f};
    CHECK(taac_decide(d, first, 2, TAAC_GREEDY, command, 1, &info) == TAAC_OK);
    CHECK(info.switched == 1);
    CHECK(fabsf(command[0] - 9.241418f) < 1e-4f);
    const float greedy = command[0];

    /* a NaN reading: refused, the command untouched */
    const float broken[2] = {NAN, 0.0f};
    float held[1] = {command[0]};
    CHECK(taac_decide(d, broken, 2, TAAC_GREEDY, held, 1, &info) == TAAC_ERR_NON_FINITE_OBS);
    CHECK(held[0] == command[0]);
    CHECK(strcmp(taac_error_name(TAAC_ERR_NON_FINITE_OBS), "TAAC_ERR_NON_FINITE_OBS") == 0);

    /* bad arguments, each with its code */
    CHECK(taac_decide(d, first, 3, TAAC_GREEDY, command, 1, &info) == TAAC_ERR_OBS_LENGTH);
    CHECK(taac_decide(d, first, 2, 7, command, 1, &info) == TAAC_ERR_MODE);
    CHECK(taac_decide(d, first, 2, TAAC_GREEDY, command, 0, &info) == TAAC_ERR_ACTION_LENGTH);
    CHECK(taac_decide(NULL, first, 2, TAAC_GREEDY, command, 1, &info) == TAAC_ERR_NULL);
    CHECK(taac_decide(d, first, 2, TAAC_SAMPLED, command, 1, NULL) == TAAC_OK);
    taac_reset(d);

    taac_decider *e = NULL;
    CHECK(taac_decider_init(storage, 16, policy, len, 1, &e) == TAAC_ERR_STORAGE);
    CHECK(taac_decider_init(storage + 1, sizeof storage - 1, policy, len, 1, &e) == TAAC_ERR_STORAGE);
    CHECK(taac_decider_init(storage, sizeof storage, NULL, len, 1, &e) == TAAC_ERR_NULL);

    /* a corrupt file: every truncation and a flipped byte are refused by name */
    static uint8_t other[TAAC_DECIDER_BYTES] __attribute__((aligned(TAAC_DECIDER_ALIGN)));
    for (size_t n = 0; n < len; n++) {
        int r = taac_decider_init(other, sizeof other, policy, n, 1, &e);
        CHECK(r == TAAC_ERR_TRUNCATED || r == TAAC_ERR_CHECKSUM);
    }
    policy[len / 2] ^= 0x40;
    CHECK(taac_decider_init(other, sizeof other, policy, len, 1, &e) == TAAC_ERR_CHECKSUM);
    policy[0] = 'X';
    CHECK(taac_decider_init(other, sizeof other, policy, len, 1, &e) == TAAC_ERR_BAD_MAGIC);
    CHECK(strcmp(taac_error_name(-999), "unknown taac result") == 0);

    if (failures) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    printf("taac-c: all checks passed (first decision: switch, %.6f)\n", greedy);
    return 0;
}
