/**
 * @file avr_main.c
 * @brief The ATmega2560 entry point for the C harnesses under simavr: the report through
 * USART0 (simavr prints it), then sleep with interrupts off, which ends the simulation.
 * With BALANCER_HARNESS it runs the Balancer harness, else the module harness.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#if defined(BALANCER_HARNESS)
#include "balancer_harness.h"
#define HARNESS_RUN balancer_harness_run
#else
#include "module_harness.h"
#define HARNESS_RUN harness_run
#endif

void harness_put(char c)
{
    while ((UCSR0A & (1 << UDRE0)) == 0) {
    }
    UDR0 = (uint8_t)c;
}

int main(void)
{
    UCSR0B = (uint8_t)(1 << TXEN0);
    HARNESS_RUN();
    cli();
    sleep_mode();
    return 0;
}
