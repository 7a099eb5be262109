/**
 * @file balancer_harness.h
 * @brief What `balancer_harness.c` drives: the robot's Balancer API under generic names
 * (`balancer_api.h`, written by the Rust test for the robot at hand), and the one output
 * function each platform provides.
 */
#ifndef TWSBR_BALANCER_HARNESS_H
#define TWSBR_BALANCER_HARNESS_H

#include <stdbool.h>
#include <stdint.h>
#include "vectors.h"
#include "balancer_api.h"

/** The generator's seed of law `law` (`balancer_seed` in `c_common/mod.rs`). */
static inline uint32_t balancer_seed(uint16_t law)
{
    return 0xBA1A2011u ^ (((uint32_t)law + 1u) * 0x9E3779B9u);
}

/** Writes one character of the report (per platform). */
void harness_put(char c);

/** Runs the Balancer under every law and reports (see balancer_harness.c). */
void balancer_harness_run(void);

#endif
