/*
 * phforce runtime: small dense linear algebra for a run-time n (see linalg.h). The routines are
 * the inline ones of phforce_linalg.h, which generated code instantiates for a compile-time n.
 * C99, no
 * allocation, no I/O.
 */
#include "linalg.h"

#include <math.h>

#include "phforce_linalg.h"

/* the run-time-n wrappers recompute the reciprocal diagonals the inline solvers take */
static void recip_diag(int n, const double *a, double *rd) {
    int i;
    for (i = 0; i < n; ++i) rd[i] = 1.0 / PHF_AT(a, n, i, i);
}

int phf_la_chol(int n, const double *a, double *l) {
    double rd[PHF_LA_MAX_N];
    return phf_la_chol_i(n, a, l, rd);
}

void phf_la_chol_solve(int n, const double *l, double *b, int nrhs) {
    double rd[PHF_LA_MAX_N];
    recip_diag(n, l, rd);
    phf_la_chol_solve_i(n, l, rd, b, nrhs);
}

double phf_la_jacobi(int n, double *a, double *v, double *lam, int sweeps) {
    double is[PHF_LA_MAX_N];
    int i;
    phf_la_jacobi_i(n, a, v, lam, sweeps);
    for (i = 0; i < n; ++i) is[i] = lam[i] > 0.0 ? 1.0 / sqrt(lam[i]) : 0.0;
    return phf_la_offdiag_i(n, a, lam, is);
}

void phf_la_mm(int n, const double *a, int ta, const double *b, int tb, double *c) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) {
                double aik = ta ? PHF_AT(a, n, k, i) : PHF_AT(a, n, i, k);
                double bkj = tb ? PHF_AT(b, n, j, k) : PHF_AT(b, n, k, j);
                s += aik * bkj;
            }
            PHF_AT(c, n, i, j) = s;
        }
}

void phf_la_mv(int n, const double *a, int ta, const double *x, double *y) {
    double xc[PHF_LA_MAX_N]; /* the inline products take restrict pointers: y may be x here */
    int i;
    for (i = 0; i < n; ++i) xc[i] = x[i];
    if (ta)
        phf_la_mv_t_i(n, a, xc, y);
    else
        phf_la_mv_n_i(n, a, xc, y);
}

void phf_la_vdvt(int n, const double *v, const double *d, double *out) {
    phf_la_vdvt_i(n, v, d, out);
}

void phf_la_sylvester(int n, const double *v, const double *s, const double *g, double *x,
                      double *tmp) {
    int i, k;
    phf_la_mm_tn_i(n, v, g, tmp); /* tmp = V' G */
    phf_la_mm_nn_i(n, tmp, v, x); /* x = V' G V */
    for (k = 0; k < n; ++k)
        for (i = 0; i < n; ++i) PHF_AT(x, n, i, k) /= s[i] + s[k];
    phf_la_mm_nn_i(n, v, x, tmp); /* tmp = V X~ */
    phf_la_mm_nt_i(n, tmp, v, x); /* x = V X~ V' */
}
