/*
 * The one assertion macro of the runtime's C tests: counts passes and failures (a test's main
 * prints "N passed, N failed" from them) and names the failed condition with its line.
 */
#ifndef PHFORCE_TESTS_CHECK_H
#define PHFORCE_TESTS_CHECK_H

#include <stdio.h>

static int passed = 0, failed = 0;

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (cond) {                                                                   \
            ++passed;                                                                 \
        } else {                                                                      \
            ++failed;                                                                 \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                             \
    } while (0)

#endif /* PHFORCE_TESTS_CHECK_H */
