/**
 * @file msp430_main.c
 * @brief The MSP430 entry point for the link check of the C harness (clang
 * --target=msp430): a reset entry that sets the stack and calls the harness, the report
 * written byte by byte to `harness_report_port`, and the EABI helpers that clang calls for
 * 32-bit multiplies and unsigned divisions (written with shifts and adds only, as a part
 * without a hardware multiplier would have them). With BALANCER_HARNESS it runs the
 * Balancer harness, else the module harness.
 */
#include <stdint.h>
#if defined(BALANCER_HARNESS)
#include "balancer_harness.h"
#define HARNESS_RUN balancer_harness_run
#else
#include "module_harness.h"
#define HARNESS_RUN harness_run
#endif

/** Where the report goes, one byte at a time (a simulator can watch it). */
volatile uint8_t harness_report_port;

void harness_put(char c)
{
    harness_report_port = (uint8_t)c;
}

int main(void);

/** Reset: the stack at the top of RAM, then the harness, then stop here. */
__attribute__((naked, section(".text._start"))) void _start(void)
{
    __asm__ volatile("mov #__stack_top, r1\n\tcall #main\n1:\n\tjmp 1b");
}

/** The reset vector. */
__attribute__((section(".reset_vector"), used)) static void (*const reset_vector)(void) = _start;

int main(void)
{
    HARNESS_RUN();
    return 0;
}

/** 32x32 -> 32 multiply (low word), by shifts and adds. */
uint32_t __mspabi_mpyl(uint32_t a, uint32_t b);
uint32_t __mspabi_mpyl(uint32_t a, uint32_t b)
{
    uint32_t product = 0u;
    while (b != 0u) {
        if ((b & 1u) != 0u) {
            product += a;
        }
        a <<= 1;
        b >>= 1;
    }
    return product;
}

/** 16x16 -> 16 multiply, by shifts and adds. */
uint16_t __mspabi_mpyi(uint16_t a, uint16_t b);
uint16_t __mspabi_mpyi(uint16_t a, uint16_t b)
{
    uint16_t product = 0u;
    while (b != 0u) {
        if ((b & 1u) != 0u) {
            product = (uint16_t)(product + a);
        }
        a = (uint16_t)(a << 1);
        b = (uint16_t)(b >> 1);
    }
    return product;
}

/** Unsigned 32/32 long division: the quotient, and the remainder through `remainder`. */
static uint32_t divide(uint32_t n, uint32_t d, uint32_t *remainder)
{
    uint32_t quotient = 0u;
    uint32_t rest = 0u;
    uint32_t bits = n;
    int bit;
    /* Shifts by one only: a variable 32-bit shift would call a helper itself. */
    for (bit = 0; bit < 32; bit++) {
        rest = (rest << 1) | (bits >> 31);
        bits <<= 1;
        quotient <<= 1;
        if (rest >= d) {
            rest -= d;
            quotient |= 1u;
        }
    }
    *remainder = rest;
    return quotient;
}

/** Unsigned 32/32 quotient. */
uint32_t __mspabi_divul(uint32_t n, uint32_t d);
uint32_t __mspabi_divul(uint32_t n, uint32_t d)
{
    uint32_t rest;
    return divide(n, d, &rest);
}

/** Unsigned 32/32 remainder. */
uint32_t __mspabi_remul(uint32_t n, uint32_t d);
uint32_t __mspabi_remul(uint32_t n, uint32_t d)
{
    uint32_t rest;
    (void)divide(n, d, &rest);
    return rest;
}

/** Unsigned 16/16 quotient. */
uint16_t __mspabi_divu(uint16_t n, uint16_t d);
uint16_t __mspabi_divu(uint16_t n, uint16_t d)
{
    uint32_t rest;
    return (uint16_t)divide(n, d, &rest);
}

/** Unsigned 16/16 remainder. */
uint16_t __mspabi_remu(uint16_t n, uint16_t d);
uint16_t __mspabi_remu(uint16_t n, uint16_t d)
{
    uint32_t rest;
    (void)divide(n, d, &rest);
    return (uint16_t)rest;
}
