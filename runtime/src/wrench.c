/*
 * phforce runtime: the wrist force/torque sensor path (phforce.h, "Wrist force/torque sensor"):
 * bias and payload compensation, the wrench moved to the tool origin in the task frame, and its
 * generalized force conjugate to the task coordinates, f_x = J^-T Jg' w, f = f_x[:m].
 * C99, no allocation, no I/O; the same operations on every call.
 */
#include "phforce.h"

#include <math.h>
#include <string.h>

/* largest accepted |R'R - I| entry and |det R - 1| of a mount rotation */
#define PHF_MOUNT_TOL 1e-9

static int finite_all(const double *v, int len) {
    int i;
    for (i = 0; i < len; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* out = a x b */
static void cross3(const double *a, const double *b, double *out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* out = R v (tr = 0) or R' v (tr = 1), R 3 x 3 column-major */
static void rot3(const double *r, int tr, const double *v, double *out) {
    int i;
    for (i = 0; i < 3; ++i)
        out[i] = tr ? r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2]
                    : r[i] * v[0] + r[i + 3] * v[1] + r[i + 6] * v[2];
}

int phf_set_sensor_mount(phf_controller *c, const phf_sensor_mount *mount) {
    int i, j, k;
    const double *r;
    double det;
    if (c == NULL || c->model == NULL || mount == NULL) return PHF_ERR_ARG;
    if (!finite_all(mount->position, 3) || !finite_all(mount->rotation, 9)) return PHF_ERR_ARG;
    r = mount->rotation;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            double acc = 0.0;
            for (k = 0; k < 3; ++k) acc += r[k + 3 * i] * r[k + 3 * j];
            if (!(fabs(acc - (i == j ? 1.0 : 0.0)) <= PHF_MOUNT_TOL)) return PHF_ERR_ARG;
        }
    det = r[0] * (r[4] * r[8] - r[7] * r[5]) - r[3] * (r[1] * r[8] - r[7] * r[2]) +
          r[6] * (r[1] * r[5] - r[4] * r[2]);
    if (!(fabs(det - 1.0) <= PHF_MOUNT_TOL)) return PHF_ERR_ARG;
    c->sensor = *mount;
    return PHF_OK;
}

int phf_set_payload(phf_controller *c, const phf_payload *payload) {
    if (c == NULL || c->model == NULL || payload == NULL) return PHF_ERR_ARG;
    if (!isfinite(payload->mass) || !(payload->mass >= 0.0) || !finite_all(payload->com, 3) ||
        !finite_all(payload->bias_force, 3) || !finite_all(payload->bias_torque, 3))
        return PHF_ERR_ARG;
    c->payload = *payload;
    return PHF_OK;
}

const phf_sensor_mount *phf_get_sensor_mount(const phf_controller *c) {
    return c == NULL ? NULL : &c->sensor;
}

const phf_payload *phf_get_payload(const phf_controller *c) {
    return c == NULL ? NULL : &c->payload;
}

/*
 * Solve A x = b in place (A n x n row-major, overwritten; b becomes x): Gaussian elimination
 * with partial pivoting, every row and column visited whatever the pivots. PHF_ERR_SINGULAR for
 * a zero (or non-finite) pivot.
 */
static int solve_pivot(int n, double *a, double *b) {
    int i, j, k, bad = 0;
    for (k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(a[k * n + k]);
        for (i = k + 1; i < n; ++i)
            if (fabs(a[i * n + k]) > best) {
                best = fabs(a[i * n + k]);
                p = i;
            }
        if (p != k) {
            double t;
            for (j = 0; j < n; ++j) {
                t = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = t;
            }
            t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        if (!(best > 0.0) || !isfinite(best)) {
            bad = 1;
            continue;
        }
        for (i = k + 1; i < n; ++i) {
            double l = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; ++j) a[i * n + j] -= l * a[k * n + j];
            b[i] -= l * b[k];
        }
    }
    if (bad) return PHF_ERR_SINGULAR;
    for (i = n - 1; i >= 0; --i) {
        double acc = b[i];
        for (j = i + 1; j < n; ++j) acc -= a[i * n + j] * b[j];
        b[i] = acc / a[i * n + i];
    }
    return PHF_OK;
}

int phf_wrench_force(phf_controller *c, const double *q, const double *force,
                     const double *torque, double *f, double *wrench) {
    int n, m, i, j, st;
    double p[3], rot[9], jg[6 * PHF_MAX_N], g_tool[3];
    double J[PHF_MAX_N * PHF_MAX_N], x[PHF_MAX_N], y[PHF_MAX_N];
    double g_s[3], fp[3], tp[3], fc[3], tc[3], v[3], u[3], w[6];
    const phf_payload *pl;
    const phf_sensor_mount *mt;
    if (c == NULL || c->model == NULL || c->model->tool == NULL || q == NULL || force == NULL ||
        torque == NULL || f == NULL)
        return PHF_ERR_ARG;
    n = c->model->n;
    m = c->model->m;
    if (!finite_all(q, n) || !finite_all(force, 3) || !finite_all(torque, 3))
        return PHF_ERR_NONFINITE;
    c->arg[0] = q;
    c->res[0] = p;
    c->res[1] = rot;
    c->res[2] = jg;
    c->res[3] = g_tool;
    if (c->model->tool(c->arg, c->res, c->iw, c->w, 0) != 0 || !finite_all(p, 3) ||
        !finite_all(rot, 9) || !finite_all(jg, 6 * n) || !finite_all(g_tool, 3))
        return PHF_ERR_EVAL;
    c->arg[0] = q;
    c->res[0] = J;
    c->res[1] = x;
    if (c->model->jacobian(c->arg, c->res, c->iw, c->w, 0) != 0 || !finite_all(J, n * n))
        return PHF_ERR_EVAL;

    /* compensation, sensor frame: F_p = -mass g_s, its torque com x F_p */
    pl = &c->payload;
    mt = &c->sensor;
    rot3(mt->rotation, 1, g_tool, g_s);
    for (i = 0; i < 3; ++i) fp[i] = -pl->mass * g_s[i];
    cross3(pl->com, fp, tp);
    for (i = 0; i < 3; ++i) {
        fc[i] = force[i] - pl->bias_force[i] - fp[i];
        tc[i] = torque[i] - pl->bias_torque[i] - tp[i];
    }
    /* to the tool origin (end-effector frame), then the task frame */
    rot3(mt->rotation, 0, fc, v);             /* R_s F_c */
    rot3(mt->rotation, 0, tc, u);             /* R_s tau_c */
    cross3(mt->position, v, tp);              /* p_s x R_s F_c */
    for (i = 0; i < 3; ++i) u[i] += tp[i];
    rot3(rot, 0, v, w);
    rot3(rot, 0, u, w + 3);
    /* y = Jg' w (the joint torque of w), then J' f_x = y; J column-major is J' row-major */
    for (j = 0; j < n; ++j) {
        double acc = 0.0;
        for (i = 0; i < 6; ++i) acc += jg[i + 6 * j] * w[i];
        y[j] = acc;
    }
    st = solve_pivot(n, J, y);
    if (st != PHF_OK) return st;
    if (!finite_all(y, n)) return PHF_ERR_SINGULAR;
    for (i = 0; i < m; ++i) f[i] = y[i];
    if (wrench != NULL) memcpy(wrench, w, sizeof(w));
    return PHF_OK;
}
