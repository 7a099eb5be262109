/**
 * @file module_harness.c
 * @brief Drives every generated C module over its test vectors: the leading vectors are
 * every combination of corners of the first five input words, then random words; every
 * 64th vector jumps the state to random words too (a sequence alone stays near its orbit).
 * The Rust test generates the same vectors and runs the compiler's interpreter on them.
 */
#include "module_harness.h"
#include "report_text.h"

/* Shifts by constants only: a variable 32-bit shift is a runtime call on a 16-bit CPU. */
static uint32_t corner_count(uint16_t inputs)
{
    const uint16_t words = (inputs < 5u) ? inputs : 5u;
    uint32_t count = 1u;
    uint16_t k;
    for (k = 0u; k < words; k++) {
        count <<= 2;
    }
    return count;
}

void harness_run(void)
{
    uint16_t m;
    for (m = 0u; m < harness_module_count; m++) {
        const harness_module *module = &harness_modules[m];
        vector_rng rng = vector_rng_new(module->seed);
        int32_t state[HARNESS_MAX_WORDS];
        int32_t inputs[HARNESS_MAX_WORDS];
        int32_t outputs[HARNESS_MAX_WORDS];
        uint32_t hash = VECTOR_HASH_START;
        const uint32_t corners = corner_count(module->inputs);
        uint32_t v;
        uint32_t digits;
        uint16_t j;
        for (j = 0u; j < module->states; j++) {
            state[j] = module->initial_states[j];
        }
        for (v = 0u; v < harness_vectors; v++) {
            if ((v % 64u) == 63u) {
                for (j = 0u; j < module->states; j++) {
                    state[j] = vector_word(&rng, &module->state_ranges[j]);
                }
            }
            digits = v;
            for (j = 0u; j < module->inputs; j++) {
                if ((v < corners) && (j < 5u)) {
                    inputs[j] = vector_corner(&module->input_ranges[j], digits & 3u);
                    digits >>= 2;
                } else {
                    inputs[j] = vector_word(&rng, &module->input_ranges[j]);
                }
            }
            module->step_words(state, inputs, outputs);
#if defined(HARNESS_PRINT_WORDS)
            put_text("V");
#endif
            for (j = 0u; j < module->outputs; j++) {
                hash = vector_hash(hash, outputs[j]);
#if defined(HARNESS_PRINT_WORDS)
                harness_put(' ');
                put_decimal(outputs[j]);
#endif
            }
            for (j = 0u; j < module->states; j++) {
                hash = vector_hash(hash, state[j]);
#if defined(HARNESS_PRINT_WORDS)
                harness_put(' ');
                put_decimal(state[j]);
#endif
            }
#if defined(HARNESS_PRINT_WORDS)
            harness_put('\n');
#endif
        }
        put_text("M ");
        put_text(module->name);
        harness_put(' ');
        put_decimal((int32_t)harness_vectors);
        harness_put(' ');
        put_decimal((int32_t)hash);
        harness_put('\n');
    }
    put_text("END\n");
}
