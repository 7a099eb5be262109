/**
 * @file report_text.h
 * @brief The harnesses' text output: strings and decimal numbers through the platform's
 * `harness_put`, which each harness header declares.
 */
#ifndef TWSBR_REPORT_TEXT_H
#define TWSBR_REPORT_TEXT_H

#include <stdint.h>

void harness_put(char c);

/** Writes a NUL-terminated string. */
static inline void put_text(const char *text)
{
    while (*text != '\0') {
        harness_put(*text);
        text++;
    }
}

/** Writes a signed decimal number. */
static inline void put_decimal(int32_t value)
{
    char digits[12];
    int count = 0;
    uint32_t magnitude = (uint32_t)value;
    if (value < 0) {
        harness_put('-');
        magnitude = 0u - magnitude;
    }
    do {
        digits[count] = (char)('0' + (int)(magnitude % 10u));
        count++;
        magnitude /= 10u;
    } while (magnitude != 0u);
    while (count > 0) {
        count--;
        harness_put(digits[count]);
    }
}

#endif
