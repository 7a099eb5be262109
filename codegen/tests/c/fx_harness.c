/**
 * @file fx_harness.c
 * @brief Every helper of fx.h over its cases: exhaustive over each 16-bit argument (with
 * the other arguments drawn), and 10^6 random cases over 32-bit arguments, the special
 * values (0, ±1, the rails and their neighbours) mixed in one draw in eight. Prints
 * `F <helper> <cases> <hash>` per helper; the Rust test (`c_host.rs`) runs the same cases
 * through fx.rs and demands the same hashes.
 */
#include <stdio.h>
#include "fx.h"
#include "vectors.h"

#define RANDOM_CASES 1000000u
#define PARTNERS 16u

static const int32_t SPECIAL32[] = {0, 1, -1, 2, -2, 32767, -32768, 32768, -32769, 65535, 65536, -65536,
                                    2147483647, -2147483647 - 1, 2147483646, -2147483647, 1073741824, -1073741824};
#define SPECIAL32_COUNT 18u

static int32_t arg32(vector_rng *rng)
{
    const uint32_t h = vector_next(rng);
    int32_t value;
    if ((h & 7u) == 0u) {
        value = SPECIAL32[(h >> 3) % SPECIAL32_COUNT];
    } else {
        value = vector_signed(vector_next(rng));
    }
    return value;
}

static int16_t arg16(vector_rng *rng)
{
    return fx_narrow16(arg32(rng));
}

static uint32_t count;
static uint32_t hash;

static void start(void)
{
    count = 0u;
    hash = VECTOR_HASH_START;
}

static void fold(int32_t word)
{
    count++;
    hash = vector_hash(hash, word);
}

static void report(const char *name)
{
    printf("F %s %lu %lu\n", name, (unsigned long)count, (unsigned long)hash);
}

static int16_t table65[65];
static int16_t table33[33];

int main(void)
{
    vector_rng rng = vector_rng_new(0x2011B0B0u);
    uint32_t i;
    uint32_t p;
    int32_t a;

    for (i = 0u; i < 65u; i++) {
        table65[i] = arg16(&rng);
    }
    for (i = 0u; i < 33u; i++) {
        table33[i] = fx_narrow16((int32_t)(i * 804u));
    }

    start();
    for (a = -32768; a <= 32767; a++) {
        fold(fx_neg16((int16_t)a));
    }
    report("neg16");
    start();
    for (a = -32768; a <= 32767; a++) {
        fold(fx_abs16((int16_t)a));
    }
    report("abs16");
    start();
    for (a = 0; a <= 65535; a++) {
        fold(fx_i16_of_bits((uint16_t)a));
    }
    report("i16_of_bits");

    start();
    for (i = 0u; i < RANDOM_CASES; i++) {
        const int32_t x = arg32(&rng);
        fold(fx_sat16(x));
        fold(fx_narrow16(x));
        fold(fx_neg32(x));
        fold(fx_abs32(x));
        fold(fx_neg32_exact(x));
        fold(fx_i32_of_bits((uint32_t)x));
    }
    report("unary32");

    start();
    for (p = 0u; p < PARTNERS; p++) {
        const int16_t lo = arg16(&rng);
        const int16_t hi = arg16(&rng);
        const int16_t b = arg16(&rng);
        for (a = -32768; a <= 32767; a++) {
            const int16_t x = (int16_t)a;
            fold(fx_clamp16(x, lo, hi));
            fold((int32_t)fx_clamp_u16((uint16_t)x, (uint16_t)lo, (uint16_t)hi));
            fold(fx_min16(x, b));
            fold(fx_max16(x, b));
            fold(fx_mul16(x, b));
            fold(fx_mul16x32(x, arg32(&rng)));
            fold(fx_div32_16(arg32(&rng), x));
        }
    }
    report("binary16");

    start();
    for (i = 0u; i < RANDOM_CASES; i++) {
        const int32_t x = arg32(&rng);
        const int32_t y = arg32(&rng);
        const int32_t z = arg32(&rng);
        fold(fx_clamp32(x, y, z));
        fold(fx_i32_of_bits(fx_clamp_u32((uint32_t)x, (uint32_t)y, (uint32_t)z)));
        fold(fx_min32(x, y));
        fold(fx_max32(x, y));
        fold(fx_add32(x, y));
        fold(fx_sub32(x, y));
        fold(fx_add32_exact(x, y));
        fold(fx_sub32_exact(x, y));
        fold(fx_mul16x32(fx_narrow16(z), y));
        fold(fx_div32_16(x, fx_narrow16(z)));
    }
    report("binary32");

    start();
    for (i = 0u; i < RANDOM_CASES; i++) {
        const int32_t x = arg32(&rng);
        const uint32_t k = vector_next(&rng) % 40u;
        fold(fx_shr_round32(x, k));
        fold(fx_shr_round_sat16(x, k));
        fold(fx_shr_round16(x, k));
        fold(fx_shl_sat32(x, k));
        fold(fx_shl_sat16(x, k));
        fold(fx_shl32(x, k));
    }
    report("shifts");

    start();
    {
        static const uint32_t SHIFTS[5] = {0u, 3u, 9u, 15u, 20u};
        static const int16_t ORIGINS[4] = {-32768, -1000, 0, 5000};
        uint32_t s;
        uint32_t o;
        for (s = 0u; s < 5u; s++) {
            for (o = 0u; o < 4u; o++) {
                for (a = -32768; a <= 32767; a++) {
                    fold(fx_lookup(table65, 65u, (int16_t)a, ORIGINS[o], SHIFTS[s]));
                }
            }
        }
    }
    report("lookup");

    start();
    for (i = 0u; i < RANDOM_CASES; i++) {
        const int32_t offset = arg32(&rng);
        const uint32_t shift = vector_next(&rng) % 21u;
        const uint16_t length = (uint16_t)((i % 3u == 0u) ? 65u : ((i % 3u == 1u) ? 1u : 0u));
        fold(fx_interpolate(table65, length, offset, shift));
    }
    report("interpolate");

    start();
    for (p = 0u; p < PARTNERS; p++) {
        const int16_t x = arg16(&rng);
        for (a = -32768; a <= 32767; a++) {
            fold(fx_atan2((int16_t)a, x, table33, 33u, 10u, 51472, 102944));
            fold(fx_atan2(x, (int16_t)a, table33, 33u, 10u, 51472, 102944));
        }
    }
    for (i = 0u; i < RANDOM_CASES; i++) {
        const int16_t y = arg16(&rng);
        const int16_t x = arg16(&rng);
        fold(fx_atan2(y, x, table33, 33u, 10u, 51472, 102944));
    }
    report("atan2");
    printf("END\n");
    return 0;
}
