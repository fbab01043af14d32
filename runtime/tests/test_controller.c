/*
 * Unit tests of the runtime on its own, with a hand-written fake model (no generated code):
 * argument checks, work-buffer layout, the secant estimator's low-pass filter, sigma integration,
 * non-finite inputs and the pure law entry points; the safety limits of phf_step (safe torque,
 * force range, conditioning, torque and rate limits, anti-windup) and the passivity monitor.
 * Prints "N passed, N failed" and exits non-zero on any failure.
 */
#include "phforce.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"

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

/* fake Jacobian: diag(1, 1 + q1), singular at q1 = -1; fake task coordinates x = q */
static int fake_jacobian(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)iw;
    (void)w;
    (void)mem;
    res[0][0] = 1.0;
    res[0][1] = 0.0;
    res[0][2] = 0.0;
    res[0][3] = 1.0 + arg[0][1];
    if (res[1] != NULL) {
        res[1][0] = arg[0][0];
        res[1][1] = arg[0][1];
    }
    return 0;
}

/* fake energy: Jcl = 1/2 |qdot|^2 + 1/2 (sigma - d_hat)^2 / k_hat; y = qdot */
static int fake_energy(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    double ds = arg[3][0] - arg[6][0];
    (void)iw;
    (void)w;
    (void)mem;
    res[0][0] = 0.5 * (arg[1][0] * arg[1][0] + arg[1][1] * arg[1][1]) + 0.5 * ds * ds / arg[5][0];
    if (res[1] != NULL) {
        res[1][0] = 0.5 * (arg[1][0] * arg[1][0] + arg[1][1] * arg[1][1]);
        res[1][1] = 0.0;
        res[1][2] = 0.5 * ds * ds / arg[5][0];
    }
    if (res[2] != NULL) {
        res[2][0] = arg[1][0];
        res[2][1] = arg[1][1];
    }
    return 0;
}

static const double fake_params[6] = {1.0, 3.0, 0.0, 0.0, 0.0, 0.0};
static const phf_limits fake_limits = {100.0,        {50.0},       {1000.0},
                                       {100.0, 100.0}, {1e5, 1e5}, {0.5, 0.25}};
static const phf_monitor_config fake_monitor = {{2.0}, {0.0}, 1e-9, 0.0};
static const phf_model fake = {.abi_version = PHF_ABI_VERSION,
                               .name = "fake",
                               .n = 2,
                               .m = 1,
                               .n_params = 6,
                               .law = fake_law,
                               .law_standard = fake_standard,
                               .terms = fake_terms,
                               .sz_arg = 7,
                               .sz_res = 3,
                               .sz_iw = 3,
                               .sz_w = 4,
                               .default_params = fake_params,
                               .period_s = 0.004,
                               .fdot_cutoff_hz = 10.0,
                               .jacobian = fake_jacobian,
                               .energy = fake_energy,
                               .limits = &fake_limits,
                               .monitor = &fake_monitor,
                               .estimator = NULL,
                               .step_factor = NULL,
                               .step_law = NULL};

/* a 4-joint fake for the Jacobi path of the conditioning check: J fixed, cond_2(J) = 27.4533 */
static const double fake4_J[16] = {2.0, 0.0, 1.0, 0.3, 1.0, 3.0, 0.0, 0.0,
                                   0.0, 1.0, 0.01, 0.0, 0.5, 0.0, 0.0, 4.0};
static int fake4_jacobian(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)arg;
    (void)iw;
    (void)w;
    (void)mem;
    memcpy(res[0], fake4_J, sizeof(fake4_J));
    if (res[1] != NULL) memset(res[1], 0, 4 * sizeof(double));
    return 0;
}
static int fake4_law(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    int i;
    (void)iw;
    (void)w;
    (void)mem;
    for (i = 0; i < 4; ++i) res[0][i] = arg[0][i];
    if (res[1] != NULL) res[1][0] = 0.0;
    return 0;
}
static const phf_estimator_config fake4_estimator = {
    PHF_EST_SECANT, 1, 10.0, 0.2, 1e-3, {0.0}, 0.05, 1e-3, {0.0, 0.0, 0.0}};
static const double fake4_params[8] = {1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0};
static const phf_limits fake4_limits = {
    30.0, {50.0}, {50.0}, {9.0, 9.0, 9.0, 9.0}, {1e6, 1e6, 1e6, 1e6}, {1.0, 1.0, 1.0, 1.0}};
static const phf_model fake4 = {.abi_version = PHF_ABI_VERSION,
                                .name = "fake4",
                                .n = 4,
                                .m = 1,
                                .n_params = 8,
                                .law = fake4_law,
                                .law_standard = fake_standard,
                                .terms = fake_terms,
                                .sz_arg = 7,
                                .sz_res = 3,
                                .sz_iw = 3,
                                .sz_w = 4,
                                .default_params = fake4_params,
                                .period_s = 0.004,
                                .fdot_cutoff_hz = 10.0,
                                .jacobian = fake4_jacobian,
                                .energy = fake_energy,
                                .limits = &fake4_limits,
                                .monitor = &fake_monitor,
                                .estimator = &fake4_estimator,
                                .step_factor = NULL,
                                .step_law = NULL};

/* fake4 with phf_step's two-stage robust law: step_factor returns fake4s_status and writes
 * fake4_J, x = 0 and fake4s_cond; step_law is fake4_law plus 0.5 (so the test sees which ran) */
static int fake4s_status = PHF_FACTOR_READY, fake4s_law_calls = 0;
static double fake4s_cond = 27.0;
static int fake4s_factor(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)arg;
    (void)iw;
    (void)w;
    (void)mem;
    memcpy(res[0], fake4_J, sizeof(fake4_J));
    memset(res[1], 0, 4 * sizeof(double));
    res[2][0] = fake4s_cond;
    return fake4s_status;
}
static int fake4s_law(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    int i;
    (void)iw;
    (void)w;
    (void)mem;
    ++fake4s_law_calls;
    for (i = 0; i < 4; ++i) res[0][i] = arg[0][i] + 0.5;
    res[1][0] = 0.0;
    return 0;
}
static const phf_model fake4s = {.abi_version = PHF_ABI_VERSION,
                                 .name = "fake4s",
                                 .n = 4,
                                 .m = 1,
                                 .n_params = 8,
                                 .law = fake4_law,
                                 .law_standard = fake_standard,
                                 .terms = fake_terms,
                                 .sz_arg = 7,
                                 .sz_res = 3,
                                 .sz_iw = 3,
                                 .sz_w = 4,
                                 .default_params = fake4_params,
                                 .period_s = 0.004,
                                 .fdot_cutoff_hz = 10.0,
                                 .jacobian = fake4_jacobian,
                                 .energy = fake_energy,
                                 .limits = &fake4_limits,
                                 .monitor = &fake_monitor,
                                 .estimator = &fake4_estimator,
                                 .step_factor = fake4s_factor,
                                 .step_law = fake4s_law};

int main(void) {
    phf_controller c;
    double work[64];
    double q[2] = {0.1, 0.2}, qd[2] = {0.3, 0.4}, f[1] = {5.0}, tau[2], sd[1];
    double fdot0[1] = {0.0}, sig0[1] = {0.0};
    double nan_q[2];
    double bad_params[6] = {1.0, 3.0, 0.0, 0.0, 0.0, 0.0};
    int i;
    double alpha, expect_fdot, expect_sigma;
    phf_model stale;
    phf_monitor mon_stale;

    /* sizes and argument checks */
    CHECK(phf_controller_size() == sizeof(phf_controller));
    CHECK(phf_work_size(NULL) == 0);
    CHECK(phf_work_size(&fake) ==
          4 * sizeof(double) + 3 * sizeof(phf_int) + 7 * sizeof(double *) + 3 * sizeof(double *));
    CHECK(phf_init(NULL, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_ERR_ARG);
    CHECK(phf_init(&c, &fake, (phf_mode)7, work, sizeof(work)) == PHF_ERR_ARG);
    CHECK(phf_init(&c, &fake, PHF_ROBUST, work, 8) == PHF_ERR_WORK);
    CHECK(phf_init(&c, &fake, PHF_ROBUST, (char *)work + 1, sizeof(work) - 8) == PHF_ERR_WORK);
    stale = fake; /* a model emitted for another runtime ABI */
    stale.abi_version = PHF_ABI_VERSION + 1;
    CHECK(phf_work_size(&stale) == 0);
    CHECK(phf_init(&c, &stale, PHF_ROBUST, work, sizeof(work)) == PHF_ERR_ABI);
    CHECK(phf_monitor_init(&mon_stale, &stale) == PHF_ERR_ABI);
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

    /* non-finite inputs: the safe torque -D qdot, status PHF_ERR_NONFINITE, sigma kept */
    memcpy(nan_q, q, sizeof(q));
    nan_q[1] = NAN;
    CHECK(phf_step(&c, nan_q, qd, f, 0.004, tau) == PHF_ERR_NONFINITE);
    CHECK(tau[0] == -0.5 * 0.3 && tau[1] == -0.25 * 0.4);
    CHECK(fabs(phf_sigma(&c)[0] - expect_sigma) < 1e-12);
    CHECK(phf_fdot(&c)[0] == 0.0); /* the estimator restarts */
    {
        double nan_qd[2] = {NAN, 0.4};
        CHECK(phf_step(&c, q, nan_qd, f, 0.004, tau) == PHF_ERR_NONFINITE);
        CHECK(tau[0] == 0.0 && tau[1] == -0.25 * 0.4); /* no damping on a non-finite qdot */
    }
    CHECK(phf_step(&c, q, qd, f, 0.0, tau) == PHF_ERR_NONFINITE);
    CHECK(phf_step(&c, q, qd, f, INFINITY, tau) == PHF_ERR_NONFINITE);
    bad_params[2] = NAN;
    CHECK(phf_set_params(&c, bad_params) == PHF_ERR_NONFINITE);

    /* safety: force range, conditioning, torque and rate limits, anti-windup */
    {
        double big_f[1] = {50.5}, sing_q[2] = {0.1, -0.999}, fast[2] = {1e3, -1e3}, law_tau[2];
        double sigma_before = phf_sigma(&c)[0];
        phf_limits lim = *phf_get_limits(&c);
        CHECK(phf_step(&c, q, qd, big_f, 0.004, tau) == PHF_ERR_FORCE_RANGE);
        CHECK(tau[0] == -0.15 && tau[1] == -0.1 && phf_sigma(&c)[0] == sigma_before);
        CHECK(phf_step(&c, sing_q, qd, f, 0.004, tau) == PHF_ERR_SINGULAR);
        CHECK(fabs(phf_cond_J(&c) - 1000.0) < 1e-6);
        CHECK(tau[0] == -0.15 && tau[1] == -0.1);
        /* safe torque is clamped to tau_max */
        CHECK(phf_step(&c, nan_q, fast, f, 0.004, tau) == PHF_ERR_NONFINITE);
        CHECK(tau[0] == -100.0 && tau[1] == 100.0);
        /* a good step: cond of diag(1, 1.2) is 1.2 */
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) >= PHF_OK);
        CHECK(fabs(phf_cond_J(&c) - 1.2) < 1e-12);
        /* torque bound: tau[0] = 0.1 + 0.6 + 5 + fdot + sigma > 2 -> the whole vector scaled
         * by alpha = 2 / tau[0] (tau[1] = 0.2 + 0.8 = 1 scaled by the same factor), sigma
         * integrated at the same scale */
        lim.tau_max[0] = 2.0;
        CHECK(phf_set_limits(&c, &lim) == PHF_OK);
        sigma_before = phf_sigma(&c)[0];
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_LIMIT_TAU);
        CHECK(tau[0] <= 2.0 && fabs(tau[0] - 2.0) < 1e-12);
        /* the law at the step's fdot and sigma */
        CHECK(phf_law(&c, q, qd, f, phf_fdot(&c), &sigma_before, law_tau, sd) == PHF_OK);
        CHECK(fabs(tau[1] - law_tau[1] * 2.0 / law_tau[0]) < 1e-12 && tau[1] < law_tau[1]);
        CHECK(sd[0] != 0.0 &&
              fabs(phf_sigma(&c)[0] - (sigma_before + 2.0 / law_tau[0] * 0.004 * sd[0])) < 1e-12);
        /* rate limit: from the previous 2.0, at most 10 * 0.004 per step */
        lim.tau_max[0] = 100.0;
        lim.tau_rate_max[0] = 10.0;
        CHECK(phf_set_limits(&c, &lim) == PHF_OK);
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_LIMIT_RATE);
        CHECK(fabs(tau[0] - 2.04) < 1e-12);
        /* anti-windup box */
        lim.tau_rate_max[0] = 1e5;
        lim.sigma_max[0] = 0.01;
        CHECK(phf_set_limits(&c, &lim) == PHF_OK);
        CHECK((phf_step(&c, q, qd, f, 0.004, tau) & PHF_LIMIT_SIGMA) != 0);
        CHECK(phf_sigma(&c)[0] == 0.01);
        /* bad limits are refused and change nothing */
        lim.cond_J_max = 0.5;
        CHECK(phf_set_limits(&c, &lim) == PHF_ERR_ARG);
        lim.cond_J_max = 100.0;
        lim.damping[1] = NAN;
        CHECK(phf_set_limits(&c, &lim) == PHF_ERR_ARG);
        lim.damping[1] = 0.25;
        lim.tau_max[1] = -1.0;
        CHECK(phf_set_limits(&c, &lim) == PHF_ERR_ARG);
        CHECK(phf_get_limits(&c)->sigma_max[0] == 0.01);
        lim = fake_limits;
        lim.cond_J_max = INFINITY; /* +INFINITY disables a limit */
        CHECK(phf_set_limits(&c, &lim) == PHF_OK);
        CHECK(phf_step(&c, sing_q, qd, f, 0.004, tau) >= PHF_OK);
        CHECK(phf_set_limits(&c, &fake_limits) == PHF_OK);
        /* a null input pointer: PHF_ERR_ARG and tau = 0 */
        CHECK(phf_step(&c, q, NULL, f, 0.004, tau) == PHF_ERR_ARG && tau[0] == 0.0);
    }

    /* conditioning by Jacobi rotations (n = 4) */
    {
        phf_controller c4;
        double w4[64], q4[4] = {1.0, -20.0, 3.0, 4.0}, qd4[4] = {0.0, 0.0, 0.0, 0.0}, tau4[4];
        CHECK(phf_init(&c4, &fake4, PHF_ROBUST, w4, sizeof(w4)) == PHF_OK);
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) == PHF_LIMIT_TAU);
        /* tau = q4 scaled as a whole into |tau_i| <= 9: by 9 / 20 */
        CHECK(fabs(tau4[0] - 0.45) < 1e-15 && fabs(tau4[1] + 9.0) < 1e-15 && fabs(tau4[2] - 1.35) < 1e-15 &&
              fabs(tau4[3] - 1.8) < 1e-15);
        CHECK(fabs(phf_cond_J(&c4) - 27.45326300653721) < 1e-9);
    }

    /* the two-stage robust law (step_factor, step_law): its cond, its torque, its refusals */
    {
        phf_controller c4;
        double w4[64], q4[4] = {1.0, -2.0, 3.0, 4.0}, qd4[4] = {0.0, 0.0, 0.0, 0.0}, tau4[4];
        CHECK(phf_init(&c4, &fake4s, PHF_ROBUST, w4, sizeof(w4)) == PHF_OK);
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) == PHF_OK);
        CHECK(tau4[0] == 1.5 && tau4[1] == -1.5 && fake4s_law_calls == 1);
        CHECK(phf_cond_J(&c4) == 27.0); /* step_factor's bound, not a recomputation */
        fake4s_cond = 31.0; /* above cond_J_max = 30: refused before the law */
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) == PHF_ERR_SINGULAR);
        CHECK(phf_cond_J(&c4) == 31.0 && fake4s_law_calls == 1 && tau4[0] == 0.0);
        fake4s_cond = 27.0;
        fake4s_status = PHF_FACTOR_NO_LAW; /* J and cond valid, no robust law at q */
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) == PHF_ERR_EVAL);
        CHECK(phf_cond_J(&c4) == 27.0 && fake4s_law_calls == 1);
        fake4s_status = PHF_FACTOR_FAILED; /* nothing valid: as a failed jacobian */
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) == PHF_ERR_SINGULAR);
        CHECK(isinf(phf_cond_J(&c4)) && fake4s_law_calls == 1);
        fake4s_status = PHF_FACTOR_READY;
        /* the standard mode does not use them: jacobian, cond2 and law_standard */
        CHECK(phf_init(&c4, &fake4s, PHF_STANDARD, w4, sizeof(w4)) == PHF_OK);
        CHECK(phf_step(&c4, q4, qd4, f, 0.004, tau4) >= PHF_OK && fake4s_law_calls == 1);
        CHECK(fabs(phf_cond_J(&c4) - 27.45326300653721) < 1e-9);
    }

    /* passivity monitor: Jcl = 1/2 |qdot|^2 + ... with y = qdot */
    {
        phf_monitor mon;
        double jcl, parts[3], y[2], k_hat[1] = {2.0}, d_hat[1] = {0.0}, sig[1] = {1.0};
        double slow[2] = {0.1, 0.0}, t0[2] = {0.0, 0.0};
        CHECK(phf_energy(&c, q, qd, f, sig, k_hat, d_hat, &jcl, parts, y) == PHF_OK);
        CHECK(fabs(jcl - (0.125 + 0.25)) < 1e-15 && y[1] == 0.4 && parts[2] == 0.25);
        CHECK(phf_monitor_init(&mon, &fake) == PHF_OK && mon.config.k_hat[0] == 2.0);
        CHECK(phf_reset(&c) == PHF_OK);
        CHECK(phf_monitor_update(&mon, &c, q, qd, f, t0, 0.004) == PHF_OK);
        CHECK(phf_monitor_update(&mon, &c, q, slow, f, t0, 0.004) == PHF_OK); /* decrease */
        CHECK(mon.increase < 0.0);
        CHECK(phf_monitor_update(&mon, &c, q, qd, f, t0, 0.004) == PHF_MONITOR_FLAG);
        CHECK(mon.flagged == 1 && mon.updates == 3 && mon.worst_excess > 0.1);
        /* the torque-change term of the bound: |y| |dtau| dt covers the increase */
        {
            double big_dtau[2] = {1e3, 0.0};
            CHECK(phf_monitor_update(&mon, &c, q, slow, f, t0, 0.004) == PHF_OK);
            CHECK(phf_monitor_update(&mon, &c, q, qd, f, big_dtau, 0.004) == PHF_OK);
        }
        CHECK(phf_monitor_update(&mon, &c, nan_q, qd, f, t0, 0.004) == PHF_ERR_NONFINITE);
    }

    /* estimator selection: Broyden (eq 47) fed r = x[:m] = q0, rdot = (J qdot)[:m] = qdot0 */
    {
        phf_estimator_config cfg = phf_get_estimator(&c)->config;
        double q2[2] = {0.2, 0.2}, f2[1] = {6.0}, s_expect;
        CHECK(cfg.kind == PHF_EST_SECANT && cfg.cutoff_hz == 10.0 && cfg.m == 1);
        cfg.kind = PHF_EST_BROYDEN;
        cfg.stiffness0[0] = 100.0;
        cfg.m = 2;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_ERR_ARG); /* m must match the model */
        cfg.m = 1;
        cfg.gamma = 1.5;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_ERR_ARG); /* gamma outside (0, 1] */
        CHECK(phf_get_estimator(&c)->config.kind == PHF_EST_SECANT);
        cfg.gamma = 0.2;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_OK);
        CHECK(phf_reset(&c) == PHF_OK);
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_OK);
        CHECK(fabs(phf_fdot(&c)[0] - 100.0 * 0.3) < 1e-12);
        CHECK(fabs(tau[0] - (0.1 + 0.6 + 5.0 + 30.0)) < 1e-12);
        CHECK(phf_step(&c, q2, qd, f2, 0.004, tau) == PHF_OK);
        s_expect = 100.0 + 0.2 * (1.0 - 100.0 * 0.1) * 0.1 /
                               (0.1 * 0.1 + PHF_DEFAULT_FDOT_DR_REG * PHF_DEFAULT_FDOT_DR_REG);
        CHECK(fabs(phf_get_estimator(&c)->S[0] - s_expect) < 1e-9);
        CHECK(fabs(phf_fdot(&c)[0] - s_expect * 0.3) < 1e-9);
        /* a fault restarts the sample but keeps the learnt stiffness */
        CHECK(phf_step(&c, nan_q, qd, f, 0.004, tau) == PHF_ERR_NONFINITE);
        CHECK(phf_fdot(&c)[0] == 0.0 && fabs(phf_get_estimator(&c)->S[0] - s_expect) < 1e-9);
        /* back to the model's secant */
        cfg.kind = PHF_EST_SECANT;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_OK);
    }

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

    /* contract: parameter ranges, the estimator's k_eta, non-finite values in the pure entry
     * points, a diverged estimator reset on a fault, a failed init */
    CHECK(phf_init(&c, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
    {
        double p[6] = {1.0, 3.0, 0.5, 0.0, 0.0, 0.0};
        double big_q[2] = {1e308, 0.0}, big_qd[2] = {1e308, 0.0}, big_f[1] = {1e308};
        double nan_f[1] = {NAN}, x[2], jcl, parts[3], y[2];
        double k_hat[1] = {2.0}, d_hat[1] = {0.0}, nan_s[1] = {NAN}, huge_qd[2] = {1e200, 0.0};
        phf_estimator_config cfg = phf_get_estimator(&c)->config;
        CHECK(phf_set_params(&c, p) == PHF_OK);
        p[0] = -1.0;
        CHECK(phf_set_params(&c, p) == PHF_ERR_ARG); /* kf < 0 */
        p[0] = 1.0;
        p[2] = 0.0;
        CHECK(phf_set_params(&c, p) == PHF_ERR_ARG); /* kpi <= 0 */
        p[2] = 0.5;
        p[3] = -1.0;
        CHECK(phf_set_params(&c, p) == PHF_ERR_ARG); /* ksigma < 0 */
        p[3] = 0.0;
        CHECK(phf_set_params(&c, p) == PHF_OK);

        cfg.kind = PHF_EST_GRADIENT;
        cfg.k_eta = 2.0;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_ERR_ARG); /* k_eta outside (0, 2) */
        cfg.k_eta = 1.99;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_OK);

        CHECK(phf_law(&c, nan_q, qd, f, fdot0, sig0, tau, sd) == PHF_ERR_NONFINITE);
        CHECK(phf_law(&c, q, qd, nan_f, fdot0, sig0, tau, sd) == PHF_ERR_NONFINITE);
        CHECK(phf_law(&c, big_q, big_qd, f, fdot0, sig0, tau, sd) == PHF_ERR_EVAL); /* tau inf */
        CHECK(phf_law_standard(&c, nan_q, qd, f, tau) == PHF_ERR_NONFINITE);
        CHECK(phf_init(&c, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
        p[0] = 10.0;
        CHECK(phf_set_params(&c, p) == PHF_OK);
        CHECK(phf_law_standard(&c, q, qd, big_f, tau) == PHF_ERR_EVAL); /* -10 * 1e308 */
        CHECK(phf_terms(&c, nan_q, qd, x, NULL, NULL, NULL, NULL, NULL, NULL) ==
              PHF_ERR_NONFINITE);
        CHECK(phf_terms(&c, q, qd, x, NULL, NULL, NULL, NULL, NULL, NULL) == PHF_OK);
        CHECK(phf_energy(&c, q, qd, f, nan_s, k_hat, d_hat, &jcl, parts, y) == PHF_ERR_NONFINITE);
        CHECK(phf_energy(&c, q, huge_qd, f, sig0, k_hat, d_hat, &jcl, parts, y) == PHF_ERR_EVAL);
        CHECK(phf_energy(&c, q, qd, f, sig0, k_hat, d_hat, &jcl, NULL, NULL) == PHF_OK);

        /* a diverged estimator (S or eta not finite) restarts from its initial state on a fault */
        cfg.kind = PHF_EST_BROYDEN;
        cfg.stiffness0[0] = 7.0;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_OK);
        c.est.S[0] = INFINITY;
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_ERR_EVAL); /* fdot = S rdot = inf */
        CHECK(phf_get_estimator(&c)->S[0] == 7.0);
        for (i = 0; i < 2; ++i) CHECK(isfinite(tau[i]));
        cfg.kind = PHF_EST_GRADIENT;
        cfg.eta0[0] = 5.0;
        CHECK(phf_set_estimator(&c, &cfg) == PHF_OK);
        c.est.eta[1] = NAN;
        CHECK(phf_step(&c, nan_q, qd, f, 0.004, tau) == PHF_ERR_NONFINITE);
        CHECK(phf_get_estimator(&c)->eta[0] == 5.0 && phf_get_estimator(&c)->eta[1] == 0.0);

        /* a failed init leaves a controller every call refuses */
        CHECK(phf_init(&c, &fake, (phf_mode)7, work, sizeof(work)) == PHF_ERR_ARG);
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_ERR_ARG);
        CHECK(phf_law(&c, q, qd, f, fdot0, sig0, tau, sd) == PHF_ERR_ARG);
        CHECK(phf_law_standard(&c, q, qd, f, tau) == PHF_ERR_ARG);
        CHECK(phf_terms(&c, q, qd, x, NULL, NULL, NULL, NULL, NULL, NULL) == PHF_ERR_ARG);
        CHECK(phf_energy(&c, q, qd, f, sig0, k_hat, d_hat, &jcl, NULL, NULL) == PHF_ERR_ARG);
        CHECK(phf_set_params(&c, p) == PHF_ERR_ARG);
        CHECK(phf_reset(&c) == PHF_ERR_ARG);
        CHECK(phf_set_limits(&c, &fake_limits) == PHF_ERR_ARG);
        CHECK(phf_init(&c, &fake, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
        CHECK(phf_init(&c, &fake, PHF_ROBUST, work, 8) == PHF_ERR_WORK);
        CHECK(phf_step(&c, q, qd, f, 0.004, tau) == PHF_ERR_ARG);
    }

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
