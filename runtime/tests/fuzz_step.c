/*
 * Fuzz driver for phf_step (and phf_monitor_update) on a generated robot: N random inputs with a
 * fixed seed, a mix of plausible values and NaN, +-inf, huge, tiny, denormal, signed zeros and raw
 * random bit patterns, in q, qdot, f and dt, for a robust and a standard controller, with random
 * resets. Checks every call: a known status, a finite torque within tau_max, sigma finite and
 * inside its box. A model with phf_step's two-stage robust law (step_factor, step_law) also gets
 * a twin robust controller on a copy of the model without them (jacobian, cond2, law): every
 * robust call must give it the same status, torque, sigma and cond_J, bit for bit. Built with sanitizers by tests/test_fuzz_step.py:
 *
 *   cc -std=c99 ... -fsanitize=address,undefined -DPHF_ROBOT_MODEL_H='"<robot>_model.h"'
 *      -DPHF_ROBOT_MODEL_FN=<robot>_model fuzz_step.c runtime/src/\*.c generated/<robot>/\*.c -lm
 *   ./fuzz_step ITERATIONS SEED
 *
 * Prints the status histogram, "twin: N compared, N differed" and "N passed, N failed"; exits
 * non-zero on any failure.
 */
#include "phforce.h"
#include PHF_ROBOT_MODEL_H

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static unsigned long long rng_state;

static unsigned long long next_u64(void) { /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}

static double uniform(double lo, double hi) {
    return lo + (hi - lo) * (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0);
}

static double special(void) {
    static const double table[] = {0.0,     -0.0,     1e308,    -1e308,  DBL_MAX, -DBL_MAX,
                                   DBL_MIN, -DBL_MIN, 4.9e-324, 1e-310,  -1e-310, 1e150,
                                   -1e150,  1e-150,   1e20,     -1e20,   1.0,     -1.0};
    unsigned long long r = next_u64() % 100;
    if (r < 15) return NAN;
    if (r < 25) return INFINITY;
    if (r < 35) return -INFINITY;
    if (r < 50) { /* raw bits: any double, NaN payloads and denormals included */
        unsigned long long bits = next_u64();
        double v;
        memcpy(&v, &bits, sizeof(v));
        return v;
    }
    if (r < 70) /* a random decade from denormal to huge, random sign */
        return (next_u64() & 1 ? -1.0 : 1.0) * pow(10.0, uniform(-323.0, 308.0));
    return table[next_u64() % (sizeof(table) / sizeof(table[0]))];
}

static double value(double lo, double hi, int wild) {
    return wild && next_u64() % 100 < 30 ? special() : uniform(lo, hi);
}

int main(int argc, char **argv) {
    const phf_model *model = PHF_ROBOT_MODEL_FN();
    long iterations = argc > 1 ? atol(argv[1]) : 1000000L;
    long it, passed = 0, failed = 0, hist[16];
    phf_controller ctl[2], twin;
    phf_model one_stage = *model; /* the twin's model: the one-stage robust law */
    phf_monitor mon;
    double *work[3];
    long compared = 0, differed = 0;
    int n = model->n, m = model->m, k, i, has_twin = model->step_factor != NULL;
    rng_state = argc > 2 ? strtoull(argv[2], NULL, 10) | 1ULL : 0x9E3779B97F4A7C15ULL;
    memset(hist, 0, sizeof(hist));
    for (k = 0; k < 2; ++k) {
        work[k] = (double *)malloc(phf_work_size(model) + sizeof(double));
        if (work[k] == NULL ||
            phf_init(&ctl[k], model, k == 0 ? PHF_ROBUST : PHF_STANDARD, work[k],
                     phf_work_size(model)) != PHF_OK) {
            fprintf(stderr, "phf_init failed\n");
            return 2;
        }
    }
    one_stage.step_factor = NULL;
    one_stage.step_law = NULL;
    work[2] = (double *)malloc(phf_work_size(model) + sizeof(double));
    if (work[2] == NULL ||
        phf_init(&twin, &one_stage, PHF_ROBUST, work[2], phf_work_size(model)) != PHF_OK) {
        fprintf(stderr, "phf_init failed\n");
        return 2;
    }
    phf_monitor_init(&mon, model);
    for (it = 0; it < iterations; ++it) {
        double q[PHF_MAX_N], qd[PHF_MAX_N], f[PHF_MAX_M], tau[PHF_MAX_N], dt;
        int wild = (int)(next_u64() & 1); /* half the calls plausible, half with specials */
        int st, ok;
        phf_controller *c = &ctl[it & 1];
        const phf_limits *lim = phf_get_limits(c);
        for (i = 0; i < n; ++i) {
            q[i] = value(-3.5, 3.5, wild);
            qd[i] = value(-30.0, 30.0, wild);
        }
        for (i = 0; i < m; ++i) f[i] = value(-120.0, 120.0, wild);
        dt = wild && next_u64() % 100 < 20 ? special() : model->period_s;
        if (next_u64() % 1000 == 0) {
            phf_reset(c);
            if (!(it & 1)) phf_reset(&twin);
        }
        for (i = 0; i < n; ++i) tau[i] = NAN; /* must be overwritten */
        st = phf_step(c, q, qd, f, dt, tau);
        if (has_twin && !(it & 1)) { /* the same call on the one-stage twin: identical results */
            double tau2[PHF_MAX_N], cond1 = phf_cond_J(c), cond2;
            int st2 = phf_step(&twin, q, qd, f, dt, tau2);
            cond2 = phf_cond_J(&twin);
            ++compared;
            if (st2 != st || memcmp(tau, tau2, (size_t)n * sizeof(double)) != 0 ||
                memcmp(&cond1, &cond2, sizeof(double)) != 0 ||
                memcmp(phf_sigma(c), phf_sigma(&twin), (size_t)m * sizeof(double)) != 0) {
                if (differed < 10)
                    fprintf(stderr, "iteration %ld: two-stage status %d cond %.17g, one-stage %d "
                                    "cond %.17g\n", it, st, cond1, st2, cond2);
                ++differed;
            }
        }
        if (it & 1) { /* the monitor must not crash either, whatever it is fed */
        } else {
            phf_monitor_update(&mon, c, q, qd, f, tau, dt);
        }
        ok = (st >= PHF_ERR_SINGULAR && st <= (PHF_LIMIT_TAU | PHF_LIMIT_RATE | PHF_LIMIT_SIGMA));
        ok = ok && st != PHF_ERR_WORK;
        for (i = 0; i < n; ++i) ok = ok && isfinite(tau[i]) && fabs(tau[i]) <= lim->tau_max[i];
        for (i = 0; i < m; ++i)
            ok = ok && isfinite(phf_sigma(c)[i]) && fabs(phf_sigma(c)[i]) <= lim->sigma_max[i];
        hist[(st + 8) & 15] += 1;
        if (ok) {
            ++passed;
        } else {
            if (failed < 10) {
                fprintf(stderr, "iteration %ld: status %d, tau", it, st);
                for (i = 0; i < n; ++i) fprintf(stderr, " %g", tau[i]);
                fprintf(stderr, "\n");
            }
            ++failed;
        }
    }
    printf("statuses:");
    for (k = -6; k <= 7; ++k)
        if (hist[(k + 8) & 15]) printf(" %d:%ld", k, hist[(k + 8) & 15]);
    printf("\ntwin: %ld compared, %ld differed\n", compared, differed);
    printf("%ld passed, %ld failed\n", passed, failed);
    free(work[0]);
    free(work[1]);
    free(work[2]);
    return failed == 0 && differed == 0 ? 0 : 1;
}
