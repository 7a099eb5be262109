/*
 * The PIL's C build on an AVR (ATmega1284 in simavr, avr-gcc: a 16-bit `int` on an 8-bit
 * CPU): every C twin of `pil_avr_table.h` (written by the runner) over the PIL's own
 * vectors, or the recorded closed-loop stream, from reset; per controller one line on
 * USART0, `P <name> <vectors> <a> <b>`, the Fletcher-32 of every output word, which the
 * runner compares with its Rust twin's on the host. Then sleep with interrupts off, which
 * ends the simulation.
 *
 * The vector generator is `pil_vectors::Vectors` (verify/pil/vectors/src/lib.rs) in C,
 * word for word: the corners of the first five words' ranges first, then xorshift32 with
 * one word in eight special (a corner, one past a declared end, the midpoint).
 */
#include <stdbool.h>
#include <stdint.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>

/** One input word's range (`pil_vectors::Range`). */
typedef struct {
    int32_t lo;
    int32_t hi;
    bool is_unsigned;
} pil_range;

/** A C entry point of `pil_c.c`. */
typedef void (*pil_entry)(bool reset, const int16_t x[], int16_t u[]);

/** One controller: its entry, its input ranges and output count, its source. */
typedef struct {
    const char *name;
    pil_entry entry;
    uint8_t inputs;
    const pil_range *ranges;
    uint8_t outputs;
    bool replay;
} pil_controller;

#define VEC_WORDS 8u
#define CORNER_WORDS 5u

#include "pil_avr_table.h"

static uint32_t rng_state;

static uint32_t next_bits(void)
{
    uint32_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    rng_state = x;
    return x;
}

static int32_t rail(const pil_range *r, bool high)
{
    if (r->is_unsigned) {
        return high ? 65535L : 0L;
    }
    return high ? 32767L : -32768L;
}

static int32_t corner(const pil_range *r, uint32_t digit)
{
    switch (digit) {
    case 0u: return r->lo;
    case 1u: return r->hi;
    case 2u: return rail(r, false);
    default: return rail(r, true);
    }
}

static int32_t special(const pil_range *r, uint32_t k)
{
    if (k <= 3u) {
        return corner(r, k);
    }
    if (k == 4u) {
        const int32_t below = r->lo - 1;
        return below > rail(r, false) ? below : rail(r, false);
    }
    if (k == 5u) {
        const int32_t above = r->hi + 1;
        return above < rail(r, true) ? above : rail(r, true);
    }
    return r->lo + (r->hi - r->lo) / 2;
}

static int32_t uniform(const pil_range *r, uint32_t bits16)
{
    const uint32_t span = (uint32_t)(r->hi - r->lo + 1);
    return r->lo + (int32_t)((bits16 * span) >> 16);
}

static void next_vector(const pil_controller *c, uint32_t index, uint32_t corners, int16_t v[])
{
    uint8_t j;
    const uint8_t n = (c->inputs < VEC_WORDS) ? c->inputs : (uint8_t)VEC_WORDS;
    for (j = 0u; j < VEC_WORDS; j++) {
        v[j] = 0;
    }
    for (j = 0u; j < n; j++) {
        int32_t value;
        if ((index < corners) && (j < CORNER_WORDS)) {
            value = corner(&c->ranges[j], (index >> (2u * j)) & 3u);
        } else {
            const uint32_t h = next_bits();
            if ((h & 7u) == 0u) {
                value = special(&c->ranges[j], ((h >> 3) & 0xFFu) % 7u);
            } else {
                value = uniform(&c->ranges[j], h >> 16);
            }
        }
        v[j] = (int16_t)(uint16_t)(uint32_t)value;
    }
}

static uint16_t add_mod(uint16_t a, uint16_t b)
{
    const uint32_t t = (uint32_t)a + (uint32_t)b;
    const uint16_t s = (uint16_t)((uint16_t)t + (uint16_t)(t >> 16));
    return (s == 0xFFFFu) ? 0u : s;
}

static void put(char c)
{
    while ((UCSR0A & (1 << UDRE0)) == 0) {
    }
    UDR0 = (uint8_t)c;
}

static void put_text(const char *text)
{
    while (*text != '\0') {
        put(*text);
        text++;
    }
}

static void put_unsigned(uint32_t value)
{
    char digits[11];
    int count = 0;
    do {
        digits[count] = (char)('0' + (int)(value % 10u));
        count++;
        value /= 10u;
    } while (value != 0u);
    while (count > 0) {
        count--;
        put(digits[count]);
    }
}

int main(void)
{
    uint16_t k;
    UCSR0B = (uint8_t)(1 << TXEN0);
    for (k = 0u; k < PIL_CONTROLLER_COUNT; k++) {
        const pil_controller *c = &pil_controllers[k];
        const uint8_t n = (c->inputs < CORNER_WORDS) ? c->inputs : (uint8_t)CORNER_WORDS;
        const uint32_t corners = 1UL << (2u * n);
        const uint32_t count = c->replay ? (uint32_t)PIL_REPLAY_SAMPLES : (uint32_t)PIL_COUNT;
        uint16_t a = 0u;
        uint16_t b = 0u;
        uint32_t i;
        uint8_t j;
        int16_t x[VEC_WORDS];
        int16_t u[8];
        rng_state = (PIL_SEED == 0u) ? 0x9E3779B9UL : PIL_SEED;
        c->entry(true, x, u);
        for (i = 0u; i < count; i++) {
            if (c->replay) {
                for (j = 0u; j < VEC_WORDS; j++) {
                    x[j] = (j < 5u) ? (int16_t)pgm_read_word(&pil_replay[i][j]) : 0;
                }
            } else {
                next_vector(c, i, corners, x);
            }
            c->entry(false, x, u);
            for (j = 0u; j < c->outputs; j++) {
                a = add_mod(a, (uint16_t)u[j]);
                b = add_mod(b, a);
            }
        }
        put_text("P ");
        put_text(c->name);
        put(' ');
        put_unsigned(count);
        put(' ');
        put_unsigned(a);
        put(' ');
        put_unsigned(b);
        put('\n');
    }
    put_text("END\n");
    cli();
    sleep_mode();
    return 0;
}
