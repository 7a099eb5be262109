/**
 * @file host_main.c
 * @brief The host's entry point for the C harnesses: the report on stdout.
 */
#include <stdio.h>
#include "module_harness.h"

void harness_put(char c)
{
    (void)putchar((int)c);
}

int main(void)
{
    harness_run();
    return 0;
}
