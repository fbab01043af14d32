/*
 * Unit tests of the wrist-sensor path (runtime/src/wrench.c, phf_step_wrench) on a fake 4-joint
 * model with m = 4 (so f is all of f_x and J' f = Jg' w can be checked), a fixed J that needs
 * row exchanges, a tool rotated 90 degrees about z, and a singular twin.
 */
#include "check.h"
#include "phforce.h"

#include <math.h>
#include <string.h>

/* J (column-major): J[0][0] = 0, so the first elimination step must exchange rows */
static const double wf_J[16] = {0.0, 2.0, 0.5, 0.1, 1.0, 0.0, 0.0, 3.0,
                                0.3, 1.0, 2.0, 0.0, 0.0, 0.5, 1.0, 1.5};
/* the same with its third column zero: singular */
static const double wf_Js[16] = {0.0, 2.0, 0.5, 0.1, 1.0, 0.0, 0.0, 3.0,
                                 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.5};
/* Jg (6 x 4, column-major) */
static const double wf_Jg[24] = {1.0, 0.0, 0.2, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.3, 1.0, 0.0,
                                 0.1, 0.0, 1.0, 0.0, 0.2, 0.0, 0.0, 0.4, 0.0, 1.0, 0.0, 0.5};
/* R: 90 degrees about z (column-major) */
static const double wf_R[9] = {0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0};
static const double wf_g[3] = {0.0, 0.0, -9.81};

static int wf_write_jacobian(const double *src, double **res) {
    memcpy(res[0], src, 16 * sizeof(double));
    if (res[1] != NULL) memset(res[1], 0, 4 * sizeof(double));
    return 0;
}
static int wf_jacobian(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)arg;
    (void)iw;
    (void)w;
    (void)mem;
    return wf_write_jacobian(wf_J, res);
}
static int wf_jacobian_singular(const double **arg, double **res, phf_int *iw, double *w,
                                int mem) {
    (void)arg;
    (void)iw;
    (void)w;
    (void)mem;
    return wf_write_jacobian(wf_Js, res);
}
static int wf_tool(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)arg;
    (void)iw;
    (void)w;
    (void)mem;
    res[0][0] = 0.1;
    res[0][1] = 0.2;
    res[0][2] = 0.3;
    memcpy(res[1], wf_R, sizeof(wf_R));
    memcpy(res[2], wf_Jg, sizeof(wf_Jg));
    memcpy(res[3], wf_g, sizeof(wf_g));
    return 0;
}
/* tau = q + (f, as far as it goes), sigma_dot = 0 */
static int wf_law(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    int i;
    (void)iw;
    (void)w;
    (void)mem;
    for (i = 0; i < 4; ++i) res[0][i] = arg[0][i] + arg[2][i];
    if (res[1] != NULL) memset(res[1], 0, 4 * sizeof(double));
    return 0;
}
static int wf_unused(const double **arg, double **res, phf_int *iw, double *w, int mem) {
    (void)arg;
    (void)res;
    (void)iw;
    (void)w;
    (void)mem;
    return 1;
}

static const double wf_params[4] = {1.0, 1.0, 1.0, 1.0};
static const phf_limits wf_limits = {1e6,
                                     {1e3, 1e3, 1e3, 1e3},
                                     {1e3, 1e3, 1e3, 1e3},
                                     {1e3, 1e3, 1e3, 1e3},
                                     {INFINITY, INFINITY, INFINITY, INFINITY},
                                     {1.0, 2.0, 3.0, 4.0}};
static const phf_monitor_config wf_monitor = {{1.0, 1.0, 1.0, 1.0}, {0.0}, 0.0, 0.0};
static const phf_estimator_config wf_estimator = {
    PHF_EST_SECANT, 4, 10.0, 0.2, 1e-3, {0.0}, 0.05, 1e-3, {0.0}};
static const phf_model wf = {.abi_version = PHF_ABI_VERSION,
                             .name = "wf",
                             .n = 4,
                             .m = 4,
                             .n_params = 4,
                             .law = wf_law,
                             .law_standard = wf_law,
                             .terms = wf_unused,
                             .sz_arg = 7,
                             .sz_res = 4,
                             .sz_iw = 1,
                             .sz_w = 1,
                             .default_params = wf_params,
                             .period_s = 0.001,
                             .fdot_cutoff_hz = 10.0,
                             .jacobian = wf_jacobian,
                             .energy = wf_unused,
                             .limits = &wf_limits,
                             .monitor = &wf_monitor,
                             .estimator = &wf_estimator,
                             .step_factor = NULL,
                             .step_law = NULL,
                             .tool = wf_tool};

/* max_j |(J' f - Jg' w)_j| for the fixed J and Jg */
static double residual(const double *J, const double *f, const double *w) {
    double worst = 0.0;
    int i, j;
    for (j = 0; j < 4; ++j) {
        double a = 0.0, b = 0.0;
        for (i = 0; i < 4; ++i) a += J[i + 4 * j] * f[i];
        for (i = 0; i < 6; ++i) b += wf_Jg[i + 6 * j] * w[i];
        if (fabs(a - b) > worst) worst = fabs(a - b);
    }
    return worst;
}

int main(void) {
    phf_controller c, twin;
    double work[64], work2[64];
    double q[4] = {0.1, 0.2, 0.3, 0.4}, qd[4] = {1.0, -1.0, 0.5, 0.25};
    double force[3] = {1.0, 2.0, 3.0}, torque[3] = {0.1, 0.2, 0.3};
    double f[4], w[6], tau[4], tau2[4], f_used[4], bad[3] = {1.0, NAN, 0.0};
    double rest_f[3], rest_t[3], g_s[3];
    phf_sensor_mount mount = {{0.0, 0.0, 0.0}, {1, 0, 0, 0, 1, 0, 0, 0, 1}};
    phf_payload pl = {0.0, {0.0}, {0.0}, {0.0}};
    phf_model singular = wf, toolless = wf;
    int i;

    singular.jacobian = wf_jacobian_singular;
    toolless.tool = NULL;
    CHECK(phf_init(&c, &wf, PHF_ROBUST, work, sizeof(work)) == PHF_OK);

    /* defaults: identity mount, no payload */
    CHECK(phf_get_sensor_mount(&c)->rotation[0] == 1.0 &&
          phf_get_sensor_mount(&c)->rotation[4] == 1.0 &&
          phf_get_sensor_mount(&c)->rotation[8] == 1.0 &&
          phf_get_sensor_mount(&c)->rotation[1] == 0.0);
    CHECK(phf_get_payload(&c)->mass == 0.0);

    /* w = [R F; R tau] (R: 90 deg about z) and J' f = Jg' w */
    CHECK(phf_wrench_force(&c, q, force, torque, f, w) == PHF_OK);
    CHECK(w[0] == -2.0 && w[1] == 1.0 && w[2] == 3.0);
    CHECK(fabs(w[3] + 0.2) < 1e-16 && fabs(w[4] - 0.1) < 1e-16 && fabs(w[5] - 0.3) < 1e-16);
    CHECK(residual(wf_J, f, w) < 1e-14);

    /* a mount offset adds p_s x F at the tool origin; the mount's axes rotate the reading */
    mount.position[2] = 0.1;
    CHECK(phf_set_sensor_mount(&c, &mount) == PHF_OK);
    {
        double fx[3] = {1.0, 0.0, 0.0}, t0[3] = {0.0, 0.0, 0.0};
        CHECK(phf_wrench_force(&c, q, fx, t0, f, w) == PHF_OK);
        /* p_s x F = (0, 0.1, 0) in the tool frame, R of it = (-0.1, 0, 0) */
        CHECK(fabs(w[3] + 0.1) < 1e-16 && fabs(w[4]) < 1e-16 && fabs(w[5]) < 1e-16);
    }
    /* sensor axes: 180 deg about x; a payload's reading at rest compensates to w = 0 */
    {
        phf_sensor_mount flip = {{0.02, -0.01, 0.05}, {1, 0, 0, 0, -1, 0, 0, 0, -1}};
        CHECK(phf_set_sensor_mount(&c, &flip) == PHF_OK);
        pl.mass = 2.0;
        pl.com[0] = 0.01;
        pl.com[2] = 0.1;
        pl.bias_force[1] = 0.5;
        pl.bias_torque[2] = -0.05;
        CHECK(phf_set_payload(&c, &pl) == PHF_OK);
        /* g_s = R_s' g_tool = (0, 0, +9.81); the reading F = b_F - m g_s, tau = b_tau + com x F */
        g_s[0] = 0.0;
        g_s[1] = 0.0;
        g_s[2] = 9.81;
        for (i = 0; i < 3; ++i) rest_f[i] = pl.bias_force[i] - pl.mass * g_s[i];
        rest_t[0] = pl.bias_torque[0] + (pl.com[1] * (-pl.mass * g_s[2]) - 0.0);
        rest_t[1] = pl.bias_torque[1] + (0.0 - pl.com[0] * (-pl.mass * g_s[2]));
        rest_t[2] = pl.bias_torque[2];
        CHECK(phf_wrench_force(&c, q, rest_f, rest_t, f, w) == PHF_OK);
        for (i = 0; i < 6; ++i) CHECK(fabs(w[i]) < 1e-13);
        for (i = 0; i < 4; ++i) CHECK(fabs(f[i]) < 1e-12);
    }

    /* validation: a reflection, a scaled matrix, a negative mass, a NaN: nothing changes */
    {
        phf_sensor_mount refl = {{0, 0, 0}, {1, 0, 0, 0, 1, 0, 0, 0, -1}};
        phf_sensor_mount scaled = {{0, 0, 0}, {1.001, 0, 0, 0, 1.001, 0, 0, 0, 1.001}};
        phf_payload neg = pl;
        neg.mass = -1.0;
        CHECK(phf_set_sensor_mount(&c, &refl) == PHF_ERR_ARG);
        CHECK(phf_set_sensor_mount(&c, &scaled) == PHF_ERR_ARG);
        CHECK(phf_set_payload(&c, &neg) == PHF_ERR_ARG);
        neg.mass = 1.0;
        neg.com[1] = NAN;
        CHECK(phf_set_payload(&c, &neg) == PHF_ERR_ARG);
        CHECK(phf_get_payload(&c)->mass == 2.0);
        CHECK(phf_get_sensor_mount(&c)->rotation[8] == -1.0);
        CHECK(phf_set_sensor_mount(NULL, &refl) == PHF_ERR_ARG);
        CHECK(phf_set_payload(&c, NULL) == PHF_ERR_ARG);
    }

    /* phf_step_wrench = phf_step with the mapped f, bit for bit, on a twin controller */
    CHECK(phf_init(&twin, &wf, PHF_ROBUST, work2, sizeof(work2)) == PHF_OK);
    CHECK(phf_set_sensor_mount(&twin, phf_get_sensor_mount(&c)) == PHF_OK);
    CHECK(phf_set_payload(&twin, phf_get_payload(&c)) == PHF_OK);
    CHECK(phf_step_wrench(&c, q, qd, force, torque, 0.001, tau, f_used) == PHF_OK);
    CHECK(phf_wrench_force(&twin, q, force, torque, f, NULL) == PHF_OK);
    CHECK(phf_step(&twin, q, qd, f, 0.001, tau2) == PHF_OK);
    CHECK(memcmp(tau, tau2, sizeof(tau)) == 0 && memcmp(f, f_used, sizeof(f)) == 0);

    /* faults: the safe torque -D qdot */
    CHECK(phf_wrench_force(&c, q, bad, torque, f, w) == PHF_ERR_NONFINITE);
    CHECK(phf_step_wrench(&c, q, qd, force, bad, 0.001, tau, NULL) == PHF_ERR_NONFINITE);
    for (i = 0; i < 4; ++i) CHECK(tau[i] == -wf_limits.damping[i] * qd[i]);
    CHECK(phf_init(&c, &singular, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
    CHECK(phf_wrench_force(&c, q, force, torque, f, w) == PHF_ERR_SINGULAR);
    CHECK(phf_step_wrench(&c, q, qd, force, torque, 0.001, tau, NULL) == PHF_ERR_SINGULAR);
    for (i = 0; i < 4; ++i) CHECK(tau[i] == -wf_limits.damping[i] * qd[i]);

    /* a model without a tool function, and null pointers */
    CHECK(phf_init(&c, &toolless, PHF_ROBUST, work, sizeof(work)) == PHF_OK);
    CHECK(phf_wrench_force(&c, q, force, torque, f, w) == PHF_ERR_ARG);
    tau[0] = 7.0;
    CHECK(phf_step_wrench(&c, q, qd, force, torque, 0.001, tau, NULL) == PHF_ERR_ARG);
    CHECK(tau[0] == 0.0);
    CHECK(phf_wrench_force(&c, q, NULL, torque, f, w) == PHF_ERR_ARG);
    CHECK(phf_step_wrench(NULL, q, qd, force, torque, 0.001, tau, NULL) == PHF_ERR_ARG);

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
