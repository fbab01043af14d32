/*
 * phforce runtime: the controller object (sigma, force-rate estimator) around a generated model.
 * C99, no allocation, no I/O.
 */
#include "phforce.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#define PHF_PI 3.14159265358979323846

size_t phf_controller_size(void) { return sizeof(phf_controller); }

size_t phf_work_size(const phf_model *model) {
    if (model == NULL) return 0;
    return model->sz_w * sizeof(double) + model->sz_iw * sizeof(phf_int) +
           model->sz_arg * sizeof(const double *) + model->sz_res * sizeof(double *);
}

static int all_finite(const double *v, int len) {
    int ok = 1;
    int i;
    for (i = 0; i < len; ++i) ok &= isfinite(v[i]) ? 1 : 0;
    return ok;
}

int phf_init(phf_controller *c, const phf_model *model, phf_mode mode, void *work,
             size_t work_bytes) {
    unsigned char *bytes = (unsigned char *)work;
    if (c == NULL || model == NULL || work == NULL) return PHF_ERR_ARG;
    if (model->n < 1 || model->n > PHF_MAX_N || model->m < 1 || model->m > PHF_MAX_M ||
        model->m > model->n || model->n_params > PHF_MAX_PARAMS || model->law == NULL ||
        model->law_standard == NULL || model->terms == NULL)
        return PHF_ERR_ARG;
    if (mode != PHF_ROBUST && mode != PHF_STANDARD) return PHF_ERR_ARG;
    if (work_bytes < phf_work_size(model) || ((uintptr_t)work % sizeof(double)) != 0)
        return PHF_ERR_WORK;
    memset(c, 0, sizeof(*c));
    c->model = model;
    c->mode = mode;
    /* layout: reals, then integers, then pointer arrays (each aligned by the one before) */
    c->w = (double *)(void *)bytes;
    bytes += model->sz_w * sizeof(double);
    c->iw = (phf_int *)(void *)bytes;
    bytes += model->sz_iw * sizeof(phf_int);
    c->arg = (const double **)(void *)bytes;
    bytes += model->sz_arg * sizeof(const double *);
    c->res = (double **)(void *)bytes;
    memcpy(c->params, model->default_params, (size_t)model->n_params * sizeof(double));
    c->cutoff_hz = model->fdot_cutoff_hz;
    return phf_reset(c);
}

int phf_set_params(phf_controller *c, const double *params) {
    if (c == NULL || c->model == NULL || params == NULL) return PHF_ERR_ARG;
    if (!all_finite(params, c->model->n_params)) return PHF_ERR_NONFINITE;
    memcpy(c->params, params, (size_t)c->model->n_params * sizeof(double));
    return PHF_OK;
}

int phf_set_fdot_cutoff(phf_controller *c, double cutoff_hz) {
    if (c == NULL || c->model == NULL) return PHF_ERR_ARG;
    if (!(cutoff_hz > 0.0) || !isfinite(cutoff_hz)) return PHF_ERR_ARG;
    c->cutoff_hz = cutoff_hz;
    return PHF_OK;
}

int phf_reset(phf_controller *c) {
    if (c == NULL || c->model == NULL) return PHF_ERR_ARG;
    memset(c->sigma, 0, sizeof(c->sigma));
    memset(c->f_prev, 0, sizeof(c->f_prev));
    memset(c->fdot, 0, sizeof(c->fdot));
    c->have_prev = 0.0;
    return PHF_OK;
}

static int eval_law(phf_controller *c, const double *q, const double *qdot, const double *f,
                    const double *fdot, const double *sigma, double *tau, double *sigma_dot) {
    c->arg[0] = q;
    c->arg[1] = qdot;
    c->arg[2] = f;
    c->arg[3] = fdot;
    c->arg[4] = sigma;
    c->arg[5] = c->params;
    c->res[0] = tau;
    c->res[1] = sigma_dot;
    return c->model->law(c->arg, c->res, c->iw, c->w, 0) == 0 ? PHF_OK : PHF_ERR_EVAL;
}

static int eval_standard(phf_controller *c, const double *q, const double *qdot, const double *f,
                         double *tau) {
    c->arg[0] = q;
    c->arg[1] = qdot;
    c->arg[2] = f;
    c->arg[3] = c->params;
    c->res[0] = tau;
    return c->model->law_standard(c->arg, c->res, c->iw, c->w, 0) == 0 ? PHF_OK : PHF_ERR_EVAL;
}

int phf_step(phf_controller *c, const double *q, const double *qdot, const double *f, double dt,
             double *tau) {
    int n, m, i, status;
    double sigma_dot[PHF_MAX_M];
    double alpha, tau_lp;
    if (c == NULL || c->model == NULL || q == NULL || qdot == NULL || f == NULL || tau == NULL)
        return PHF_ERR_ARG;
    n = c->model->n;
    m = c->model->m;
    if (!all_finite(q, n) || !all_finite(qdot, n) || !all_finite(f, m) || !isfinite(dt) ||
        !(dt > 0.0)) {
        for (i = 0; i < n; ++i) tau[i] = 0.0;
        return PHF_ERR_NONFINITE;
    }
    /* secant force rate (eq 46), first-order low-pass: fdot += alpha (raw - fdot) */
    tau_lp = 1.0 / (2.0 * PHF_PI * c->cutoff_hz);
    alpha = dt / (dt + tau_lp);
    for (i = 0; i < m; ++i) {
        double raw = c->have_prev * (f[i] - c->f_prev[i]) / dt;
        c->fdot[i] += alpha * (raw - c->fdot[i]);
        c->f_prev[i] = f[i];
    }
    c->have_prev = 1.0;
    if (c->mode == PHF_STANDARD) {
        status = eval_standard(c, q, qdot, f, tau);
        for (i = 0; i < m; ++i) sigma_dot[i] = 0.0;
    } else {
        status = eval_law(c, q, qdot, f, c->fdot, c->sigma, tau, sigma_dot);
    }
    if (status != PHF_OK || !all_finite(tau, n) || !all_finite(sigma_dot, m)) {
        for (i = 0; i < n; ++i) tau[i] = 0.0;
        return PHF_ERR_EVAL;
    }
    for (i = 0; i < m; ++i) c->sigma[i] += dt * sigma_dot[i];
    return PHF_OK;
}

int phf_law(phf_controller *c, const double *q, const double *qdot, const double *f,
            const double *fdot, const double *sigma, double *tau, double *sigma_dot) {
    if (c == NULL || c->model == NULL || q == NULL || qdot == NULL || f == NULL || fdot == NULL ||
        sigma == NULL || tau == NULL || sigma_dot == NULL)
        return PHF_ERR_ARG;
    return eval_law(c, q, qdot, f, fdot, sigma, tau, sigma_dot);
}

int phf_law_standard(phf_controller *c, const double *q, const double *qdot, const double *f,
                     double *tau) {
    if (c == NULL || c->model == NULL || q == NULL || qdot == NULL || f == NULL || tau == NULL)
        return PHF_ERR_ARG;
    return eval_standard(c, q, qdot, f, tau);
}

int phf_terms(phf_controller *c, const double *q, const double *qdot, double *x, double *J,
              double *M, double *T, double *pi, double *C_skew, double *C_sym) {
    if (c == NULL || c->model == NULL || q == NULL || qdot == NULL) return PHF_ERR_ARG;
    c->arg[0] = q;
    c->arg[1] = qdot;
    c->res[0] = x;
    c->res[1] = J;
    c->res[2] = M;
    c->res[3] = T;
    c->res[4] = pi;
    c->res[5] = C_skew;
    c->res[6] = C_sym;
    return c->model->terms(c->arg, c->res, c->iw, c->w, 0) == 0 ? PHF_OK : PHF_ERR_EVAL;
}

const double *phf_sigma(const phf_controller *c) { return c == NULL ? NULL : c->sigma; }

const double *phf_fdot(const phf_controller *c) { return c == NULL ? NULL : c->fdot; }
