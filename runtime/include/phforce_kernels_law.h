/*
 * phforce runtime: the general-n robust law as inline functions of n (internal). Included by
 * runtime/src/law_general.c (run-time n) and by generated kernels-path <robot>_model.c files,
 * which instantiate phf_kernels_law_i() for their compile-time n (unrolled loops).
 *
 * Notation (method notes; column-major n x n matrices): W = M^-1 J', A = J W = V diag(l) V',
 * s = sqrt(l), T = V diag(s) V', y = J^-T p, pi = T y, D = dpi/dq at fixed p, S(X) = T X + X T,
 * Z = W V, and a tilde for coordinates in A's eigenbasis (y~ = V' y). Then
 *   D u    = dT[u] y - T J^-T dJ[u]' y,   dT[u] y = V [(V' dA[u] V) o H] y~,  H_ik = 1/(s_i + s_k),
 *            V' dA[u] V = V' dJ[u] Z + (V' dJ[u] Z)' - Z' dM[u] Z
 *   D' w   = grad_q(<GJ, J> + <GM, M>),  GJ = 2 V X~ Z' - y u',  GM = -Z X~ Z',
 *            X~ = V' S^-1(sym(w y')) V = sym(w~ y~') o H,  u = J^-1 T w
 *   C(x, pi) w = C_skew w + C_sym w = T J^-T (D' w + B u) - D u          (eqs 7, 8)
 * J is never factored: J^-1 = W A^-1 = Z diag(1/l) V' and J^-T = V diag(1/l) Z' (A = J W), so
 *   y~ = diag(1/l) Z' p,  u = Z diag(1/s) w~,  T J^-T b = V diag(1/s) Z' b,
 * and V' C w = diag(1/s) Z' (D' w + B u + dJ[u]' y) - [(V' dA[u] V) o H] y~.
 * The robust law costs one k0 and one kda evaluation (forward and reverse mode fused) plus
 * O(n^3) dense algebra.
 */
#ifndef PHFORCE_KERNELS_LAW_H
#define PHFORCE_KERNELS_LAW_H

#include <math.h>
#include <string.h>

#include "phforce_kernels.h"
#include "phforce_linalg.h"

/* phf_step's warm-started eigensolver (phf_kernels_factor_i): sweeps from the previous step's
 * eigenbases, and the relative residual under which their result is kept */
#define PHF_WARM_SWEEPS 3
#define PHF_WARM_TOL 1e-14

#define PHF_KN PHF_MAX_N
#define PHF_KNN (PHF_MAX_N * PHF_MAX_N)

/* runtime scratch, placed in the caller's real work after the kernels' own work */
typedef struct {
    double x[PHF_KN], J[PHF_KNN], M[PHF_KNN], g[PHF_KN], cq[PHF_KN], sq[PHF_KN];
    double L[PHF_KNN], W[PHF_KNN] /* W' */, A[PHF_KNN], V[PHF_KNN], Z[PHF_KNN], H[PHF_KNN];
    double lam[PHF_KN], s[PHF_KN], is[PHF_KN], il[PHF_KN], rl[PHF_KN];
    double p[PHF_KN], y[PHF_KN], yt[PHF_KN], pi[PHF_KN], xdot[PHF_KN], du[PHF_KN];
    double w[PHF_KN], wt[PHF_KN], u[PHF_KN];
    double b1[PHF_KN], b2[PHF_KN], b3[PHF_KN], cwt[PHF_KN], dtw[PHF_KN], e[PHF_KN];
    double Xt[PHF_KNN], P[PHF_KNN], GJ[PHF_KNN], GM[PHF_KNN], dJ[PHF_KNN], dM[PHF_KNN];
    double R1[PHF_KNN], R2[PHF_KNN], R3[PHF_KNN], D[PHF_KNN];
    double G[PHF_KNN]; /* J'J of phf_step's conditioning bound (step_factor) */
    double U[PHF_KNN], A0[PHF_KNN], G0[PHF_KNN]; /* G's eigenvectors; A, G before a warm start */
} phf_kernels_ws;

/* compile-time check: the scratch fits PHF_KERNELS_WORK doubles */
typedef char
    phf_kernels_ws_fits[(sizeof(phf_kernels_ws) <= PHF_KERNELS_WORK * sizeof(double)) ? 1 : -1];

PHF_LA_INLINE phf_kernels_ws *phf_kernels_scratch(const phf_kernels *k, double *w) {
    return (phf_kernels_ws *)(void *)(w + k->sz_w);
}

/* cos(q), sin(q) into s->cq, s->sq, then k0(q, cos q, sin q). n = k->n (a compile-time constant
 * in generated code). q[i] is read once into a local: the compiler then fuses cos and sin of the
 * same angle into one sincos call (it would not if the stores might alias q). */
PHF_LA_INLINE int phf_kernels_eval_k0(const int n, const phf_kernels *k, const double *q,
                                      phf_int *iw, double *w, phf_kernels_ws *s) {
    const double *arg[8];
    double *res[8];
    int i;
    for (i = 0; i < n; ++i) {
        const double qi = q[i];
        s->cq[i] = cos(qi);
        s->sq[i] = sin(qi);
    }
    arg[0] = q;
    arg[1] = s->cq;
    arg[2] = s->sq;
    res[0] = s->x;
    res[1] = s->J;
    res[2] = s->M;
    res[3] = s->g;
    return k->k0(arg, res, iw, w, 0) == 0 ? PHF_KERNELS_OK : PHF_KERNELS_EKERNEL;
}

/* kda(q, cos q, sin q, u, GJ, GM), with the sines and cosines of the last eval_k0 at this q */
PHF_LA_INLINE int phf_kernels_eval_kda(const phf_kernels *k, const double *q, const double *u,
                                       const double *gj, const double *gm, phf_int *iw, double *w,
                                       phf_kernels_ws *s) {
    const double *arg[8];
    double *res[8];
    arg[0] = q;
    arg[1] = s->cq;
    arg[2] = s->sq;
    arg[3] = u;
    arg[4] = gj;
    arg[5] = gm;
    res[0] = s->dJ;
    res[1] = s->dM;
    res[2] = s->dtw;
    return k->kda(arg, res, iw, w, 0) == 0 ? PHF_KERNELS_OK : PHF_KERNELS_EKERNEL;
}

/*
 * k0 at q, then L = chol(M), W = M^-1 J', A = J W = V diag(l) V' (fixed sweeps), s, 1/s, 1/l,
 * H and Z = W V. *residual gets the eigensolver's relative off-diagonal residual (+INFINITY when
 * A is not positive definite or cond(A) > cond_A_max: J singular or nearly, PHF_KERNELS_EJAC);
 * with check != 0 a residual above the model's tolerance is an error (PHF_KERNELS_EEIG).
 * With cond != NULL, also phf_step's bound on cond_2(J) (phf_la_cond_bound_i after
 * PHF_COND_SWEEPS(n) sweeps on G = J'J, as controller.c's cond2 computes it), its eigensolver
 * run in lockstep with A's (phf_la_jacobi_pair_i); written whenever k0 succeeded, also when M is
 * not positive definite.
 *
 * Warm start (cond != NULL and warm != NULL: phf_step's basis from its previous step, warm = [V0,
 * U0], the eigenvectors of A and of G there, 2 n^2 doubles): V0 and U0 are orthonormalised, A and
 * G rotated into them (V0' A V0, U0' G U0) and PHF_WARM_SWEEPS lockstep sweeps run on both from
 * there. The warm result is kept when A's relative residual is at most PHF_WARM_TOL and G's
 * off-diagonal part e = ||E||_F at most PHF_WARM_TOL dmin (so the Weyl bound is within about
 * 2 PHF_WARM_TOL of cond_2(J)); otherwise the cold solve above runs on the original A and G (the
 * fallback: at most one extra solve per call, no other data-dependent loop). With basis != NULL,
 * [V, U] of this call are written there when the call returns PHF_KERNELS_OK.
 */
PHF_LA_INLINE int phf_kernels_warm_i(const int n, const double *warm, phf_kernels_ws *s) {
    const int nn = n * n;
    int i, j;
    double worst = 0.0, off = 0.0, dmin;
    memcpy(s->A0, s->A, (size_t)nn * sizeof(double));
    memcpy(s->G0, s->G, (size_t)nn * sizeof(double));
    memcpy(s->V, warm, (size_t)nn * sizeof(double));
    memcpy(s->U, warm + nn, (size_t)nn * sizeof(double));
    phf_la_orthonormalize_i(n, s->V);
    phf_la_orthonormalize_i(n, s->U);
    phf_la_mm_nn_i(n, s->A0, s->V, s->R1);
    phf_la_mm_tn_sym_i(n, s->V, s->R1, s->A);
    phf_la_mm_nn_i(n, s->G0, s->U, s->R1);
    phf_la_mm_tn_sym_i(n, s->U, s->R1, s->G);
    /* U, only the next step's starting point, follows the first PHF_WARM_SWEEPS - 1 sweeps */
    phf_la_jacobi_pair_vu_i(n, s->A, s->G, s->V, s->U, PHF_WARM_SWEEPS, PHF_WARM_SWEEPS - 1);
    dmin = s->G[0];
    for (j = 0; j < n; ++j) {
        const double ajj = PHF_AT(s->A, n, j, j), gjj = PHF_AT(s->G, n, j, j);
        dmin = gjj < dmin ? gjj : dmin;
        s->lam[j] = ajj;
        for (i = 0; i < j; ++i) {
            const double apq = PHF_AT(s->A, n, i, j), gpq = PHF_AT(s->G, n, i, j);
            const double e = fabs(apq) / sqrt(fabs(PHF_AT(s->A, n, i, i) * ajj));
            worst = e > worst ? e : worst;
            off += gpq * gpq;
        }
    }
    /* not kept (NaN included): a residual above the tolerance, G's bound loose */
    return worst <= PHF_WARM_TOL && sqrt(2.0 * off) <= PHF_WARM_TOL * dmin;
}

PHF_LA_INLINE int phf_kernels_factor_i(const int n, const phf_kernels *k, const double *q,
                                       phf_int *iw, double *w, phf_kernels_ws *s, int check,
                                       double *residual, double *cond, const double *warm,
                                       double *basis) {
    int i, j, st, singular, kept = 0;
    double res;
    st = phf_kernels_eval_k0(n, k, q, iw, w, s);
    if (st != PHF_KERNELS_OK) return st;
    if (cond != NULL) phf_la_gram_i(n, s->J, s->G);
    if (phf_la_chol_i(n, s->M, s->L, s->rl) != 0) {
        if (cond != NULL) *cond = phf_la_cond_gram_i(n, s->G); /* a fault follows */
        return PHF_KERNELS_EMASS;
    }
    phf_la_chol_solve_right_i(n, s->L, s->rl, s->J, s->W); /* s->W holds W' = J M^-1 */
    for (j = 0; j < n; ++j) /* A = J W, symmetric: the upper triangle, mirrored */
        for (i = 0; i <= j; ++i) {
            double acc = 0.0;
            int r;
            for (r = 0; r < n; ++r) acc += s->J[i + r * n] * s->W[j + r * n];
            s->A[i + j * n] = acc;
            s->A[j + i * n] = acc;
        }
    if (cond != NULL) {
        kept = warm != NULL && phf_kernels_warm_i(n, warm, s);
        if (!kept) {
            if (warm != NULL) { /* the cold fallback, from the original A and G */
                memcpy(s->A, s->A0, (size_t)(n * n) * sizeof(double));
                memcpy(s->G, s->G0, (size_t)(n * n) * sizeof(double));
            }
            if (basis == NULL) {
                phf_la_jacobi_pair_i(n, s->A, s->G, s->V, s->lam, k->jacobi_sweeps,
                                     PHF_COND_SWEEPS(n));
            } else { /* the same sweeps (the same A, G and V), accumulating U as well */
                const int sa = k->jacobi_sweeps, sg = PHF_COND_SWEEPS(n);
                const int both = sa < sg ? sa : sg;
                for (j = 0; j < n; ++j)
                    for (i = 0; i < n; ++i)
                        PHF_AT(s->V, n, i, j) = PHF_AT(s->U, n, i, j) = i == j ? 1.0 : 0.0;
                phf_la_jacobi_pair_vu_i(n, s->A, s->G, s->V, s->U, both, both);
                phf_la_jacobi_sweeps_i(n, s->A, s->V, sa - both);
                phf_la_jacobi_sweeps_i(n, s->G, s->U, sg - both);
                for (i = 0; i < n; ++i) s->lam[i] = PHF_AT(s->A, n, i, i);
            }
        }
        *cond = phf_la_cond_bound_i(n, s->G);
    } else {
        phf_la_jacobi_i(n, s->A, s->V, s->lam, k->jacobi_sweeps);
    }
    for (i = 0; i < n; ++i) {
        s->s[i] = sqrt(s->lam[i]);
        s->is[i] = 1.0 / s->s[i];
        s->il[i] = s->is[i] * s->is[i];
    }
    res = phf_la_offdiag_i(n, s->A, s->lam, s->is);
    {
        double lmin = s->lam[0], lmax = s->lam[0];
        for (i = 1; i < n; ++i) {
            lmin = s->lam[i] < lmin ? s->lam[i] : lmin;
            lmax = s->lam[i] > lmax ? s->lam[i] : lmax;
        }
        /* A not positive definite or too badly conditioned: J (near) singular, refuse */
        singular = !(lmin > 0.0) || !(lmax <= k->cond_A_max * lmin);
        if (singular) res = INFINITY;
    }
    for (j = 0; j < n; ++j) /* H_ij = 1 / (s_i + s_j): the Sylvester operator in A's eigenbasis */
        for (i = 0; i <= j; ++i) s->H[i + j * n] = s->H[j + i * n] = 1.0 / (s->s[i] + s->s[j]);
    if (residual != NULL) *residual = res;
    if (singular) return PHF_KERNELS_EJAC;
    if (!isfinite(res) || (check && !(res <= k->jacobi_tol))) return PHF_KERNELS_EEIG;
    phf_la_mm_tn_i(n, s->W, s->V, s->Z); /* Z = W V = (W')' V */
    if (basis != NULL) {
        memcpy(basis, s->V, (size_t)(n * n) * sizeof(double));
        memcpy(basis + n * n, s->U, (size_t)(n * n) * sizeof(double));
        basis[2 * n * n] = kept ? 1.0 : 0.0;
    }
    return PHF_KERNELS_OK;
}

/* out = T v = V diag(s) V' v (and with d = s->is: T^-1 v) */
PHF_LA_INLINE void phf_kernels_apply_sym_i(const int n, const phf_kernels_ws *s, const double *d,
                                           const double *v, double *out, double *tmp) {
    phf_la_vdvt_mv_i(n, s->V, d, v, out, tmp);
}

/* out = J^-1 T b = Z diag(1/s) V' b (tmp: n) */
PHF_LA_INLINE void phf_kernels_jinv_t_i(const int n, const phf_kernels_ws *s, const double *b,
                                        double *out, double *tmp) {
    phf_la_xdyt_mv_i(n, s->Z, s->is, s->V, b, out, tmp);
}

/* p = M qdot, y~ = V' J^-T p = diag(1/l) Z' p, y = V y~, pi = T y = V (s o y~) */
PHF_LA_INLINE void phf_kernels_momenta_i(const int n, const double *qdot, phf_kernels_ws *s) {
    int i;
    phf_la_mv_n_i(n, s->M, qdot, s->p);
    phf_la_mv_t_i(n, s->Z, s->p, s->yt);
    for (i = 0; i < n; ++i) {
        s->yt[i] *= s->il[i];
        s->b1[i] = s->s[i] * s->yt[i];
    }
    phf_la_mv_n_i(n, s->V, s->yt, s->y);
    phf_la_mv_n_i(n, s->V, s->b1, s->pi);
}

/* s->e = [(V' dA[u] V) o H] y~ = V' dT[u] y, from dJ[u], dM[u] in s->dJ, s->dM (needs
 * momenta_i): V' dA V = Q + Q' with Q = (V' dJ - Z' dM / 2) Z (= V' dJ Z - Z' dM Z / 2) */
PHF_LA_INLINE void phf_kernels_dt_y_i(const int n, phf_kernels_ws *s) {
    int i, j;
    phf_la_mm_tn_i(n, s->V, s->dJ, s->R1);
    phf_la_mm_tn_i(n, s->Z, s->dM, s->R2);
    for (i = 0; i < n * n; ++i) s->R1[i] -= 0.5 * s->R2[i];
    phf_la_mm_nn_i(n, s->R1, s->Z, s->R3);
    for (i = 0; i < n; ++i) {
        double acc = 0.0;
        for (j = 0; j < n; ++j)
            acc += (s->R3[i + j * n] + s->R3[j + i * n]) * s->H[i + j * n] * s->yt[j];
        s->e[i] = acc;
    }
}

/* out = D u = dT[u] y - T J^-T dJ[u]' y = V (e - diag(1/s) Z' dJ[u]' y) (needs momenta_i) */
PHF_LA_INLINE void phf_kernels_d_times_i(const int n, phf_kernels_ws *s, double *out) {
    int i;
    phf_kernels_dt_y_i(n, s);
    phf_la_mv_t_i(n, s->dJ, s->y, s->b1); /* dJ' y */
    phf_la_mv_t_i(n, s->Z, s->b1, s->b2);
    for (i = 0; i < n; ++i) s->b2[i] = s->e[i] - s->is[i] * s->b2[i];
    phf_la_mv_n_i(n, s->V, s->b2, out);
}

/*
 * s->cwt = V' C(x, pi) w for the w in s->w (needs factor_i and momenta_i): one kda call, forward
 * along u = J^-1 T w, reverse with the seeds GJ, GM of D' w; then
 * V' C w = diag(1/s) Z' (D' w + B u + dJ[u]' y) - e (C w = T J^-T (D' w + B u) - D u).
 */
PHF_LA_INLINE int phf_kernels_c_times_i(const int n, const phf_kernels *k, const double *q,
                                        phf_int *iw, double *w, phf_kernels_ws *s) {
    int i, j, st;
    phf_la_mv_t_i(n, s->V, s->w, s->wt);
    for (i = 0; i < n; ++i) s->b1[i] = s->is[i] * s->wt[i];
    phf_la_mv_n_i(n, s->Z, s->b1, s->u); /* u = J^-1 T w = Z diag(1/s) w~ */
    for (j = 0; j < n; ++j) /* X~ = sym(w~ y~') o H */
        for (i = 0; i < n; ++i)
            s->Xt[i + j * n] =
                0.5 * (s->wt[i] * s->yt[j] + s->yt[i] * s->wt[j]) * s->H[i + j * n];
    phf_la_mm_nt_i(n, s->Xt, s->Z, s->P); /* P = X~ Z' */
    phf_la_mm_nn_i(n, s->V, s->P, s->GJ); /* V X~ Z' */
    phf_la_mm_nn_i(n, s->Z, s->P, s->GM); /* Z X~ Z' */
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            s->GJ[i + j * n] = 2.0 * s->GJ[i + j * n] - s->y[i] * s->u[j];
            s->GM[i + j * n] = -s->GM[i + j * n];
        }
    st = phf_kernels_eval_kda(k, q, s->u, s->GJ, s->GM, iw, w, s);
    if (st != PHF_KERNELS_OK) return st;
    phf_kernels_dt_y_i(n, s);                  /* e = V' dT[u] y */
    phf_la_mv_t_i(n, s->dJ, s->y, s->b2);      /* dJ[u]' y */
    phf_la_mv_n_i(n, k->damping, s->u, s->b1); /* B u */
    for (i = 0; i < n; ++i) s->b1[i] += s->dtw[i] + s->b2[i];
    phf_la_mv_t_i(n, s->Z, s->b1, s->b2);
    for (i = 0; i < n; ++i) s->cwt[i] = s->is[i] * s->b2[i] - s->e[i];
    return PHF_KERNELS_OK;
}

/* params = [kf, ks, kpi, ksigma, f* (m), s* (n - m), w (n - m)]: free coordinate i's spring is
 * ks w[i - m] (eq 26) */
#define PHF_KERNELS_KS_WEIGHT(params, n, m, i) ((params)[4 + (n) + (i) - (m)])

/* v_std = -[kf (f - f*) - f*; ks w (s - s*)] (eq 16 with vext = 0) into out */
PHF_LA_INLINE void phf_kernels_v_standard(int n, int m, const double *f, const double *params,
                                          const double *x, double *out) {
    int i;
    double kf = params[0], ks = params[1];
    const double *f_star = params + 4, *s_star = params + 4 + m;
    for (i = 0; i < m; ++i) out[i] = -(kf * (f[i] - f_star[i]) - f_star[i]);
    for (i = m; i < n; ++i)
        out[i] = -ks * PHF_KERNELS_KS_WEIGHT(params, n, m, i) * (x[i] - s_star[i - m]);
}

/* dU/dx' = [K (f - f*); ks w (s - s*)] (eq 26) into out */
PHF_LA_INLINE void phf_kernels_grad_u(int n, int m, const double *f, const double *params,
                                      const double *x, double *out) {
    int i;
    double big_k = params[0] + 1.0, ks = params[1];
    const double *f_star = params + 4, *s_star = params + 4 + m;
    for (i = 0; i < m; ++i) out[i] = big_k * (f[i] - f_star[i]);
    for (i = m; i < n; ++i)
        out[i] = ks * PHF_KERNELS_KS_WEIGHT(params, n, m, i) * (x[i] - s_star[i - m]);
}

/*
 * The robust law after phf_kernels_factor_i succeeded at arg[0] = q with this work (the factors
 * are in the scratch): momenta, C w (one kda call) and eqs 27-34. Signature of phf_model.law.
 */
PHF_LA_INLINE int phf_kernels_law_finish_i(const int n, const phf_kernels *k, const double **arg,
                                           double **res, phf_int *iw, double *w) {
    const double *q = arg[0], *qdot = arg[1], *f = arg[2], *fdot = arg[3], *sigma = arg[4];
    const double *params = arg[5];
    const int m = k->m;
    int i, st;
    double kpi, ksigma, big_k, ks;
    phf_kernels_ws *s = phf_kernels_scratch(k, w);
    if (q == NULL || qdot == NULL || f == NULL || fdot == NULL || sigma == NULL || params == NULL)
        return PHF_KERNELS_EARG;
    ks = params[1];
    kpi = params[2];
    ksigma = params[3];
    big_k = params[0] + 1.0;
    phf_kernels_momenta_i(n, qdot, s);
    phf_la_mv_n_i(n, s->J, qdot, s->xdot);
    phf_kernels_grad_u(n, m, f, params, s->x, s->du);
    for (i = 0; i < n; ++i) s->w[i] = kpi * s->du[i];
    st = phf_kernels_c_times_i(n, k, q, iw, w, s);
    if (st != PHF_KERNELS_OK) return st;
    /* vext = -T^-1 (C w + kpi [K fdot; ks w sdot]) + mu,  mu = [-sigma; 0]  (eq 31), with
     * T^-1 b = V diag(1/s) V' b and V' C w in s->cwt */
    for (i = 0; i < m; ++i) s->b1[i] = kpi * big_k * fdot[i];
    for (i = m; i < n; ++i)
        s->b1[i] = kpi * ks * PHF_KERNELS_KS_WEIGHT(params, n, m, i) * s->xdot[i];
    phf_la_mv_t_i(n, s->V, s->b1, s->b3);
    for (i = 0; i < n; ++i) s->b3[i] = s->is[i] * (s->b3[i] + s->cwt[i]);
    phf_la_mv_n_i(n, s->V, s->b3, s->b2);
    phf_kernels_v_standard(n, m, f, params, s->x, s->b1);
    /* two loops, not one with (i < m ? sigma[i] : 0.0): vectorised for AVX, that form builds
     * [sigma, 0] with a register-to-register vmovq, which valgrind 3.19 cannot decode */
    for (i = 0; i < m; ++i) s->b1[i] -= s->b2[i] + sigma[i];
    for (i = m; i < n; ++i) s->b1[i] -= s->b2[i];
    if (res[0] != NULL) { /* tau = J' (v_std + vext) + g */
        phf_la_mv_t_i(n, s->J, s->b1, res[0]);
        for (i = 0; i < n; ++i) res[0][i] += s->g[i];
    }
    if (res[1] != NULL) { /* sigma_dot = ksigma (T z)[:m],  z = pi + kpi dU (eqs 27, 34) */
        for (i = 0; i < n; ++i) s->b1[i] = s->pi[i] + s->w[i];
        phf_kernels_apply_sym_i(n, s, s->s, s->b1, s->b2, s->b3);
        for (i = 0; i < m; ++i) res[1][i] = ksigma * s->b2[i];
    }
    return PHF_KERNELS_OK;
}

/* The robust law, signature of phf_model.law: factor at q, then phf_kernels_law_finish_i. */
PHF_LA_INLINE int phf_kernels_law_i(const int n, const phf_kernels *k, const double **arg,
                                    double **res, phf_int *iw, double *w) {
    int st;
    if (arg[0] == NULL) return PHF_KERNELS_EARG;
    st = phf_kernels_factor_i(n, k, arg[0], iw, w, phf_kernels_scratch(k, w), 1, NULL, NULL, NULL,
                              NULL);
    if (st != PHF_KERNELS_OK) return st;
    return phf_kernels_law_finish_i(n, k, arg, res, iw, w);
}

/*
 * phf_model.step_factor (phforce.h): (q, basis0) -> (J (n x n), x (n), cond (1), basis). Factors
 * the model at q for phf_kernels_law_finish_i and bounds cond_2(J) in lockstep
 * (phf_kernels_factor_i), warm-started from basis0 (2 n^2 doubles, or NULL: cold); a non-NULL
 * basis (2 n^2 + 1 doubles) gets this call's [V, U] after a PHF_FACTOR_READY, then 1 where the
 * warm result was kept and 0 where the cold solve ran. Returns
 * PHF_FACTOR_READY, PHF_FACTOR_NO_LAW (J, x and the bound written, but M is not positive
 * definite, A is singular or the eigensolver's residual is above tolerance: no robust law at
 * q), or PHF_FACTOR_FAILED (a kernel failed or an argument is NULL: nothing valid written).
 */
PHF_LA_INLINE int phf_kernels_step_factor_i(const int n, const phf_kernels *k,
                                            const double **arg, double **res, phf_int *iw,
                                            double *w) {
    phf_kernels_ws *s = phf_kernels_scratch(k, w);
    double cond = INFINITY;
    int st;
    if (arg[0] == NULL || res[0] == NULL || res[1] == NULL || res[2] == NULL)
        return PHF_FACTOR_FAILED;
    st = phf_kernels_factor_i(n, k, arg[0], iw, w, s, 1, NULL, &cond, arg[1], res[3]);
    if (st == PHF_KERNELS_EKERNEL) return PHF_FACTOR_FAILED;
    memcpy(res[0], s->J, (size_t)(n * n) * sizeof(double));
    memcpy(res[1], s->x, (size_t)n * sizeof(double));
    res[2][0] = cond;
    return st == PHF_KERNELS_OK ? PHF_FACTOR_READY : PHF_FACTOR_NO_LAW;
}

#endif /* PHFORCE_KERNELS_LAW_H */
