/**
 * @file module_harness.h
 * @brief What `module_harness.c` drives: the table of modules the Rust test writes
 * (`modules.c`), and the one output function each platform provides.
 */
#ifndef TWSBR_MODULE_HARNESS_H
#define TWSBR_MODULE_HARNESS_H

#include <stdint.h>
#include "vectors.h"

/** The most words of any module's inputs, states or outputs the harness supports. */
#define HARNESS_MAX_WORDS 16

/** One module: its `_step_words`, its word counts and ranges, its initial state words. */
typedef struct {
    /** The module's name. */
    const char *name;
    /** `<module>_step_words`. */
    void (*step_words)(int32_t state[], const int32_t inputs[], int32_t outputs[]);
    /** Number of state words. */
    uint16_t states;
    /** Number of input words. */
    uint16_t inputs;
    /** Number of output words. */
    uint16_t outputs;
    /** Ranges of the state words. */
    const word_range *state_ranges;
    /** Ranges of the input words. */
    const word_range *input_ranges;
    /** The state words at reset. */
    const int32_t *initial_states;
    /** The generator's seed. */
    uint32_t seed;
} harness_module;

/** The modules (in `modules.c`). */
extern const harness_module harness_modules[];
/** How many. */
extern const uint16_t harness_module_count;
/** Vectors per module. */
extern const uint32_t harness_vectors;

/** Writes one character of the report (per platform). */
void harness_put(char c);

/** Runs every module over its vectors and reports: `M <name> <vectors> <hash>` per module, and with HARNESS_PRINT_WORDS `V <outputs...> <states...>` per vector before it. */
void harness_run(void);

#endif
