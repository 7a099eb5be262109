/**
 * @file host_main.c
 * @brief The host's entry point for the C harnesses: the report on stdout. With
 * BALANCER_HARNESS it runs the Balancer harness, else the module harness.
 */
#include <stdio.h>
#if defined(BALANCER_HARNESS)
#include "balancer_harness.h"
#define HARNESS_RUN balancer_harness_run
#else
#include "module_harness.h"
#define HARNESS_RUN harness_run
#endif

void harness_put(char c)
{
    (void)putchar((int)c);
}

int main(void)
{
    HARNESS_RUN();
    return 0;
}
