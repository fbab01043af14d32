/*
 * Unit tests of the runtime on its own, with a hand-written fake model (no generated code):
 * argument checks, work-buffer layout, the secant estimator's low-pass filter, sigma integration,
 * non-finite inputs and the pure law entry points. Prints "N passed, N failed" and exits non-zero
 * on any failure.
 */
#include "phforce.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int passed = 0, failed = 0;

#define CHECK(cond)                                                            \
    do {                                                                       \
        if (cond) {                                                            \
            ++passed;                                                          \
        } else {                                                               \
            ++failed;                                                          \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                      \
    } while (0)

/* fake robust law: tau = q + 2 qdot + [f + fdot + sigma; 0] * params[0]; sigma_dot = params[1] */
static int fake_law(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)iw;
    (void)mem;
    w[0] = arg[2][0] + arg[3][0] + arg[4][0];
    res[0][0] = arg[0][0] + 2.0 * arg[1][0] + w[0] * arg[5][0];
    res[0][1] = arg[0][1] + 2.0 * arg[1][1];
    if (res[1] != NULL) res[1][0] = arg[5][1];
    return 0;
}

/* fake standard law: tau = -f * params[0] on both joints */
static int fake_standard(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)iw;
    (void)w;
    (void)mem;
    res[0][0] = -arg[2][0] * arg[3][0];
    res[0][1] = -arg[2][0] * arg[3][0];
    return 0;
}

static int fake_terms(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    int k;
    (void)iw;
    (void)w;
    (void)mem;
    for (k = 0; k < 7; ++k)
        if (res[k] != NULL) res[k][0] = arg[0][0] + k;
    return 0;
}

static const double fake_params[6] = {1.0, 3.0, 0.0, 0.0, 0.0, 0.0};
static const phf_model fake = {"fake", 2, 1, 6, fake_law, fake_standard, fake_terms,
                               6, 2, 3, 4, fake_params, 0.004, 10.0};

int main(void) {
    phf_controller c;
    double work[64];
    double q[2] = {0.1, 0.2}, qd[2] = {0.3, 0.4}, f[1] = {5.0}, tau[2], sd[1];
    double fdot0[1] = {0.0}, sig0[1] = {0.0};
    double nan_q[2];
    double bad_params[6] = {1.0, 3.0, 0.0, 0.0, 0.0, 0.0};
    int i;
    double alpha, expect_fdot, expect_sigma;

    /* sizes and argument checks */
    CHECK(phf_controller_size() == sizeof(phf_controller));
    CHECK(phf_work_size(NULL) == 0);
    CHECK(phf_work_size(&fake) ==
          4 * sizeof(double) + 3 * sizeof(phf_int) + 6 * sizeof(double *) + 2 * sizeof(double *));
    CHECK(phf_init(NULL, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_ERR_ARG);
    CHECK(phf_init(&c, &fake, (phf_mode)7, work, sizeof(work)) == PHF_ERR_ARG);
    CHECK(phf_init(&c, &fake, PHF_ROBUST, work, 8) == PHF_ERR_WORK);
    CHECK(phf_init(&c, &fake, PHF_ROBUST, (char *)work + 1, sizeof(work) - 8) == PHF_ERR_WORK);
    CHECK(phf_init(&c, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
    CHECK(phf_set_fdot_cutoff(&c, -1.0) == PHF_ERR_ARG);
    CHECK(phf_step(&c, NULL, qd, f, 0.004, tau) == PHF_ERR_ARG);

    /* first step: no previous force, so fdot = 0; sigma integrates params[1] = 3 */
    CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_OK);
    CHECK(fabs(tau[0] - (0.1 + 0.6 + 5.0)) < 1e-15);
    CHECK(fabs(tau[1] - (0.2 + 0.8)) < 1e-15);
    CHECK(phf_fdot(&c)[0] == 0.0);
    CHECK(fabs(phf_sigma(&c)[0] - 3.0 * 0.004) < 1e-15);

    /* later steps: fdot follows a first-order low pass of the secant (eq 46) */
    alpha = 0.004 / (0.004 + 1.0 / (2.0 * 3.14159265358979323846 * 10.0));
    expect_fdot = 0.0;
    expect_sigma = 3.0 * 0.004;
    for (i = 1; i <= 20; ++i) {
        double fi[1];
        fi[0] = 5.0 + 0.1 * i;
        CHECK(phf_step(&c, q, qd, fi, 0.004, tau) == PHF_OK);
        expect_fdot += alpha * (0.1 / 0.004 - expect_fdot);
        CHECK(fabs(tau[0] - (0.1 + 0.6 + fi[0] + expect_fdot + expect_sigma)) < 1e-12);
        expect_sigma += 0.004 * 3.0;
    }
    CHECK(fabs(phf_fdot(&c)[0] - expect_fdot) < 1e-12);
    CHECK(fabs(phf_sigma(&c)[0] - expect_sigma) < 1e-12);

    /* non-finite inputs: tau = 0, status PHF_ERR_NONFINITE, state untouched */
    memcpy(nan_q, q, sizeof(q));
    nan_q[1] = NAN;
    CHECK(phf_step(&c, nan_q, qd, f, 0.004, tau) == PHF_ERR_NONFINITE);
    CHECK(tau[0] == 0.0 && tau[1] == 0.0);
    CHECK(fabs(phf_sigma(&c)[0] - expect_sigma) < 1e-12);
    CHECK(phf_step(&c, q, qd, f, 0.0, tau) == PHF_ERR_NONFINITE);
    CHECK(phf_step(&c, q, qd, f, INFINITY, tau) == PHF_ERR_NONFINITE);
    bad_params[2] = NAN;
    CHECK(phf_set_params(&c, bad_params) == PHF_ERR_NONFINITE);

    /* reset clears sigma and the estimator */
    CHECK(phf_reset(&c) == PHF_OK);
    CHECK(phf_sigma(&c)[0] == 0.0 && phf_fdot(&c)[0] == 0.0);

    /* pure law and standard law */
    CHECK(phf_law(&c, q, qd, f, fdot0, sig0, tau, sd) == PHF_OK);
    CHECK(fabs(tau[0] - 5.7) < 1e-15 && sd[0] == 3.0);
    CHECK(phf_sigma(&c)[0] == 0.0);
    CHECK(phf_init(&c, &fake, PHF_STANDARD, work, sizeof(work)) == PHF_OK);
    CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_OK);
    CHECK(tau[0] == -5.0 && tau[1] == -5.0);
    CHECK(phf_sigma(&c)[0] == 0.0);
    CHECK(phf_law_standard(&c, q, qd, f, tau) == PHF_OK && tau[0] == -5.0);
    {
        double x[2] = {0, 0}, csym[4] = {0, 0, 0, 0};
        CHECK(phf_terms(&c, q, qd, x, NULL, NULL, NULL, NULL, NULL, csym) == PHF_OK);
        CHECK(x[0] == 0.1 && fabs(csym[0] - 6.1) < 1e-15);
    }

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
