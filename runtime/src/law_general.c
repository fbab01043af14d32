/*
 * phforce runtime: the general-n laws on top of the generated kernels (phforce_kernels.h), for a
 * run-time n: the robust law (generated code instantiates it for its compile-time n instead, see
 * phforce_kernels_law.h, where the algorithm is described), the standard law, the terms for
 * checks, the closed-loop energy and the eigensolver residual. C99, no allocation, no I/O.
 */
#include <math.h>
#include <string.h>

#include "phforce_kernels_law.h"

/* one out-of-line copy of each inline step for the run-time-n entry points (compile time) */
static int factor_rt(const phf_kernels *k, const double *q, phf_int *iw, double *w,
                     phf_kernels_ws *s, int check, double *residual) {
    return phf_kernels_factor_i(k->n, k, q, iw, w, s, check, residual, NULL, NULL, NULL);
}

static void momenta_rt(int n, const double *qdot, phf_kernels_ws *s) {
    phf_kernels_momenta_i(n, qdot, s);
}

static void d_times_rt(int n, phf_kernels_ws *s, double *out) { phf_kernels_d_times_i(n, s, out); }

int phf_kernels_law(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                    double *w) {
    if (k == NULL || arg == NULL || res == NULL || w == NULL) return PHF_KERNELS_EARG;
    if (k->n < 1 || k->n > PHF_LA_MAX_N || k->m < 1 || k->m > k->n) return PHF_KERNELS_EARG;
    return phf_kernels_law_i(k->n, k, arg, res, iw, w);
}

int phf_kernels_law_standard(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                             double *w) {
    const double *q, *f, *params;
    int n, i, st;
    phf_kernels_ws *s;
    if (k == NULL || arg == NULL || res == NULL || w == NULL) return PHF_KERNELS_EARG;
    q = arg[0];
    f = arg[2];
    params = arg[3];
    n = k->n;
    s = phf_kernels_scratch(k, w);
    if (q == NULL || f == NULL || params == NULL) return PHF_KERNELS_EARG;
    st = phf_kernels_eval_k0(n, k, q, iw, w, s);
    if (st != PHF_KERNELS_OK) return st;
    phf_kernels_v_standard(n, k->m, f, params, s->x, s->b1);
    if (res[0] != NULL) {
        phf_la_mv_t_i(n, s->J, s->b1, res[0]);
        for (i = 0; i < n; ++i) res[0][i] += s->g[i];
    }
    return PHF_KERNELS_OK;
}

static void copy_out(double *dst, const double *src, int len) {
    if (dst != NULL) memcpy(dst, src, (size_t)len * sizeof(double));
}

/* the terms (checks, not real-time): run-time n */
int phf_kernels_terms(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                      double *w) {
    const double *q, *qdot;
    int n, i, j, c, st;
    phf_kernels_ws *s;
    if (k == NULL || arg == NULL || res == NULL || w == NULL) return PHF_KERNELS_EARG;
    q = arg[0];
    qdot = arg[1];
    n = k->n;
    s = phf_kernels_scratch(k, w);
    if (q == NULL || qdot == NULL) return PHF_KERNELS_EARG;
    st = factor_rt(k, q, iw, w, s, 1, NULL);
    if (st != PHF_KERNELS_OK) return st;
    momenta_rt(n, qdot, s);
    copy_out(res[0], s->x, n);
    copy_out(res[1], s->J, n * n);
    copy_out(res[2], s->M, n * n);
    if (res[3] != NULL) phf_la_vdvt_i(n, s->V, s->s, res[3]);
    copy_out(res[4], s->pi, n);
    /* E = J^-1 T = Z diag(1/s) V', for C_skew = (D E)' - D E and C_sym = E' B E */
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) s->R3[i + j * n] = s->is[i] * s->V[j + i * n];
    phf_la_mm_nn_i(n, s->Z, s->R3, s->P);
    if (res[5] != NULL) {
        /* D column by column: D e_c from kda along e_c (zero reverse seeds) */
        memset(s->GJ, 0, sizeof(s->GJ));
        memset(s->GM, 0, sizeof(s->GM));
        for (c = 0; c < n; ++c) {
            memset(s->u, 0, sizeof(s->u));
            s->u[c] = 1.0;
            st = phf_kernels_eval_kda(k, q, s->u, s->GJ, s->GM, iw, w, s);
            if (st != PHF_KERNELS_OK) return st;
            d_times_rt(n, s, s->D + c * n);
        }
        phf_la_mm_nn_i(n, s->D, s->P, s->Xt); /* D J^-1 T; T J^-T D' is its transpose */
        for (j = 0; j < n; ++j)
            for (i = 0; i < n; ++i) res[5][i + j * n] = s->Xt[j + i * n] - s->Xt[i + j * n];
    }
    if (res[6] != NULL) {
        phf_la_mm_nn_i(n, k->damping, s->P, s->R1);
        phf_la_mm_tn_i(n, s->P, s->R1, s->R2);
        copy_out(res[6], s->R2, n * n);
    }
    return PHF_KERNELS_OK;
}

int phf_kernels_energy(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                       double *w) {
    const double *q, *qdot, *f, *sigma, *params, *k_hat, *d_hat, *f_star, *s_star;
    int n, m, i, st;
    double kinetic = 0.0, potential = 0.0, integral = 0.0, big_k, ks, kpi, ksigma;
    phf_kernels_ws *s;
    if (k == NULL || arg == NULL || res == NULL || w == NULL) return PHF_KERNELS_EARG;
    q = arg[0];
    qdot = arg[1];
    f = arg[2];
    sigma = arg[3];
    params = arg[4];
    k_hat = arg[5];
    d_hat = arg[6];
    n = k->n;
    m = k->m;
    s = phf_kernels_scratch(k, w);
    if (q == NULL || qdot == NULL || f == NULL || sigma == NULL || params == NULL ||
        k_hat == NULL || d_hat == NULL)
        return PHF_KERNELS_EARG;
    big_k = params[0] + 1.0;
    ks = params[1];
    kpi = params[2];
    ksigma = params[3];
    f_star = params + 4;
    s_star = params + 4 + m;
    st = factor_rt(k, q, iw, w, s, 1, NULL);
    if (st != PHF_KERNELS_OK) return st;
    momenta_rt(n, qdot, s);
    phf_kernels_grad_u(n, m, f, params, s->x, s->du);
    for (i = 0; i < n; ++i) {
        double z = s->pi[i] + kpi * s->du[i];
        s->w[i] = z;
        kinetic += 0.5 * z * z;
    }
    for (i = 0; i < m; ++i) {
        double fe = f[i] - f_star[i], se = sigma[i] - d_hat[i];
        potential += 0.5 * big_k * fe * fe / k_hat[i];
        integral += se * se / (2.0 * ksigma);
    }
    for (i = m; i < n; ++i) {
        double se = s->x[i] - s_star[i - m];
        potential += 0.5 * ks * PHF_KERNELS_KS_WEIGHT(params, n, m, i) * se * se;
    }
    if (res[0] != NULL) res[0][0] = kinetic + potential + integral;
    if (res[1] != NULL) {
        res[1][0] = kinetic;
        res[1][1] = potential;
        res[1][2] = integral;
    }
    if (res[2] != NULL) phf_kernels_jinv_t_i(n, s, s->w, res[2], s->b3); /* J^-1 T z */
    return PHF_KERNELS_OK;
}

int phf_kernels_residual(const phf_kernels *k, const double *q, phf_int *iw, double *w,
                         double *residual) {
    if (k == NULL || q == NULL || w == NULL || residual == NULL) return PHF_KERNELS_EARG;
    return factor_rt(k, q, iw, w, phf_kernels_scratch(k, w), 0, residual);
}
