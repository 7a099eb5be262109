/**
 * @file vectors.h
 * @brief Test vectors for the C harnesses, generated identically on the target and by the
 * Rust tests (`codegen/tests/c_common/mod.rs` mirrors every function here).
 *
 * A xorshift32 stream (shifts and xors only, so a CPU without a multiplier generates it
 * cheaply), words drawn in a declared range with the range's corners and the type's rails
 * first, and an FNV-1a hash that folds every result word, so a target only has to print
 * one word per module.
 */
#ifndef TWSBR_TEST_VECTORS_H
#define TWSBR_TEST_VECTORS_H

#include <stdint.h>

/** The generator's state. */
typedef struct {
    /** Never 0 (the fixed point of xorshift32). */
    uint32_t state;
} vector_rng;

/** The range of one word: the declared raw range and the rails of its type, as 32-bit patterns. */
typedef struct {
    /** Smallest declared raw value. */
    int32_t lo;
    /** Largest declared raw value. */
    int32_t hi;
    /** Smallest value of the word's type. */
    int32_t rail_lo;
    /** Largest value of the word's type. */
    int32_t rail_hi;
} word_range;

/** A generator from a seed (0 is replaced, as xorshift32 would stay at 0). */
static inline vector_rng vector_rng_new(uint32_t seed)
{
    vector_rng rng;
    rng.state = (seed == 0u) ? 0x9E3779B9u : seed;
    return rng;
}

/** The next 32 random bits (Marsaglia's xorshift32, shifts 13, 17, 5). */
static inline uint32_t vector_next(vector_rng *rng)
{
    uint32_t x = rng->state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    rng->state = x;
    return x;
}

/** The two's-complement reading of a pattern. */
static inline int32_t vector_signed(uint32_t bits)
{
    return (bits <= 0x7FFFFFFFu) ? (int32_t)bits : (-(int32_t)(~bits) - 1);
}

/** Corner `digit` (0..=3) of a range: declared lo, declared hi, rail lo, rail hi. */
static inline int32_t vector_corner(const word_range *range, uint32_t digit)
{
    int32_t value;
    switch (digit) {
    case 0u: value = range->lo; break;
    case 1u: value = range->hi; break;
    case 2u: value = range->rail_lo; break;
    default: value = range->rail_hi; break;
    }
    return value;
}

/** A random word: with probability 1/8 a special value (a corner, one past a declared end when that stays on the rails, the midpoint), else uniform in the declared range. */
static inline int32_t vector_word(vector_rng *rng, const word_range *range)
{
    const uint32_t lo = (uint32_t)range->lo;
    const uint32_t span = (uint32_t)range->hi - lo;
    const uint32_t h = vector_next(rng);
    int32_t value;
    if ((h & 7u) == 0u) {
        const uint32_t k = ((h >> 3) & 0xFFu) % 7u;
        if (k < 4u) {
            value = vector_corner(range, k);
        } else if (k == 4u) {
            value = (range->lo == range->rail_lo) ? range->lo : vector_signed(lo - 1u);
        } else if (k == 5u) {
            value = (range->hi == range->rail_hi) ? range->hi : vector_signed((uint32_t)range->hi + 1u);
        } else {
            value = vector_signed(lo + span / 2u);
        }
    } else {
        const uint32_t r = vector_next(rng);
        const uint32_t offset = (span == 0xFFFFFFFFu) ? r : (r % (span + 1u));
        value = vector_signed(lo + offset);
    }
    return value;
}

/** The FNV-1a offset basis. */
#define VECTOR_HASH_START 0x811C9DC5u

/** Folds one word into an FNV-1a hash, byte by byte, low byte first. */
static inline uint32_t vector_hash(uint32_t hash, int32_t word)
{
    uint32_t bits = (uint32_t)word;
    uint32_t h = hash;
    int byte;
    for (byte = 0; byte < 4; byte++) {
        h ^= bits & 0xFFu;
        h *= 16777619u;
        bits >>= 8;
    }
    return h;
}

#endif
