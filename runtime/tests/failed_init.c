/*
 * A failed phf_init leaves a controller that every call refuses: run under valgrind by
 * tests/test_failed_init.py (memcheck reports any read of memory phf_init left uninitialised).
 *
 * The controller lives in malloc'd memory that nothing initialises before phf_init, so a field a
 * later call reads without phf_init having written it is an uninitialised read. Each way phf_init
 * can fail is tried on such a controller: a null model or work buffer, an unknown mode, a work
 * buffer too small or misaligned, another ABI version, a model with n = 0, a limit out of range,
 * an estimator out of range; and once more on a controller that a successful init prepared
 * before. After each, every entry point must return PHF_ERR_ARG (phf_step without writing tau),
 * the accessors NULL and phf_cond_J 0. Compiled with a generated robot (planar_elbow).
 * Prints "N passed, N failed"; exits 1 on a failed check.
 */
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "phforce.h"
#include "planar_elbow_model.h"

static double q[2] = {0.3, 1.6}, qd[2] = {0.1, -0.2}, f[1] = {9.0}, fdot[1] = {0.0};
static double sigma[1] = {0.0}, k_hat[1] = {300.0}, d_hat[1] = {0.0};

/* every entry point on a controller without a model */
static void check_refuses(phf_controller *c, const phf_model *good) {
    double tau[2] = {7.0, 7.0}, sd[1], x[2], J[4], M[4], T[4], pi[2], Cs[4], Cy[4];
    double jcl, parts[3], y[2], params[7];
    phf_estimator_config cfg;
    phf_monitor mon;
    memcpy(params, good->default_params, sizeof(params));
    memcpy(&cfg, good->estimator, sizeof(cfg));
    CHECK(phf_step(c, q, qd, f, 0.004, tau) == PHF_ERR_ARG);
    CHECK(tau[0] == 7.0 && tau[1] == 7.0); /* nothing written: n is unknown */
    CHECK(phf_step(c, NULL, qd, f, 0.004, tau) == PHF_ERR_ARG);
    CHECK(phf_law(c, q, qd, f, fdot, sigma, tau, sd) == PHF_ERR_ARG);
    CHECK(phf_law_standard(c, q, qd, f, tau) == PHF_ERR_ARG);
    CHECK(phf_terms(c, q, qd, x, J, M, T, pi, Cs, Cy) == PHF_ERR_ARG);
    CHECK(phf_energy(c, q, qd, f, sigma, k_hat, d_hat, &jcl, parts, y) == PHF_ERR_ARG);
    CHECK(phf_set_params(c, params) == PHF_ERR_ARG);
    CHECK(phf_set_fdot_cutoff(c, 80.0) == PHF_ERR_ARG);
    CHECK(phf_set_estimator(c, &cfg) == PHF_ERR_ARG);
    CHECK(phf_set_limits(c, good->limits) == PHF_ERR_ARG);
    CHECK(phf_reset(c) == PHF_ERR_ARG);
    CHECK(phf_monitor_init(&mon, good) == PHF_OK);
    CHECK(phf_monitor_update(&mon, c, q, qd, f, tau, 0.004) == PHF_ERR_ARG);
    CHECK(phf_get_limits(c) == NULL);
    CHECK(phf_get_estimator(c) == NULL);
    CHECK(phf_sigma(c) == NULL);
    CHECK(phf_fdot(c) == NULL);
    CHECK(phf_cond_J(c) == 0.0);
}

/* a fresh, uninitialised controller; phf_init(model, mode, work) must return `want` */
static void fails_fresh(const phf_model *model, int mode, void *work, size_t bytes, int want,
                        const phf_model *good) {
    phf_controller *c = malloc(phf_controller_size());
    if (c == NULL) exit(2);
    CHECK(phf_init(c, model, (phf_mode)mode, work, bytes) == want);
    check_refuses(c, good);
    free(c);
}

int main(void) {
    const phf_model *good = planar_elbow_model();
    size_t bytes = phf_work_size(good);
    double *work = malloc(bytes + 2 * sizeof(double));
    phf_model bad;
    phf_limits limits;
    phf_estimator_config est;
    phf_controller *c;
    double tau[2];
    if (work == NULL) return 2;

    CHECK(phf_init(NULL, good, PHF_ROBUST, work, bytes) == PHF_ERR_ARG);
    fails_fresh(NULL, PHF_ROBUST, work, bytes, PHF_ERR_ARG, good);
    fails_fresh(good, PHF_ROBUST, NULL, bytes, PHF_ERR_ARG, good);
    fails_fresh(good, 7, work, bytes, PHF_ERR_ARG, good);
    fails_fresh(good, PHF_ROBUST, work, bytes - 1, PHF_ERR_WORK, good);
    fails_fresh(good, PHF_STANDARD, (char *)work + 1, bytes, PHF_ERR_WORK, good);
    bad = *good;
    bad.abi_version = PHF_ABI_VERSION + 1;
    fails_fresh(&bad, PHF_ROBUST, work, bytes, PHF_ERR_ABI, good);
    bad = *good;
    bad.n = 0;
    fails_fresh(&bad, PHF_ROBUST, work, bytes, PHF_ERR_ARG, good);
    bad = *good;
    limits = *good->limits;
    limits.damping[1] = -2.0;
    bad.limits = &limits;
    fails_fresh(&bad, PHF_ROBUST, work, bytes, PHF_ERR_ARG, good);
    bad = *good;
    est = *good->estimator;
    est.kind = PHF_EST_GRADIENT;
    est.k_eta = 2.5;
    bad.estimator = &est;
    fails_fresh(&bad, PHF_ROBUST, work, bytes, PHF_ERR_ARG, good);

    /* a controller that worked, then a failed re-init: refused again; a good init recovers */
    c = malloc(phf_controller_size());
    if (c == NULL) return 2;
    CHECK(phf_init(c, good, PHF_ROBUST, work, bytes) == PHF_OK);
    CHECK(phf_step(c, q, qd, f, 0.004, tau) >= PHF_OK);
    CHECK(phf_init(c, good, PHF_ROBUST, work, 8) == PHF_ERR_WORK);
    check_refuses(c, good);
    CHECK(phf_init(c, good, PHF_ROBUST, work, bytes) == PHF_OK);
    CHECK(phf_step(c, q, qd, f, 0.004, tau) >= PHF_OK);
    CHECK(phf_get_limits(c) != NULL && phf_sigma(c) != NULL);
    free(c);
    free(work);

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
