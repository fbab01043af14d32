/*
 * Unit tests of the runtime's dense linear algebra (runtime/src/linalg.c, phforce_linalg.h) on
 * their own: Cholesky and its solves, the fixed-sweep Jacobi eigensolver (reconstruction,
 * orthogonality, residual, odd n, degenerate spectra, badly conditioned matrices,
 * non-positive-definite input), the lockstep pair of eigensolvers (bit-identical to the two
 * separate calls), and the Sylvester identity T X + X T = G. Every n from 1 to 8. Prints "N passed, N failed"; exits non-zero on a failure.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "phforce_linalg.h"

#include "check.h"

#define MAXN 8
#define IDX(i, j, n) ((i) + (j) * (n))

/* a small deterministic generator (no libc rand: reproducible everywhere) */
static unsigned long long rng_state = 88172645463325252ULL;
static double urand(void) {
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 9007199254740992.0 - 0.5;
}

/* a random orthogonal matrix (Gram-Schmidt of a random one) */
static void random_orthogonal(int n, double *q) {
    int i, j, k;
    for (i = 0; i < n * n; ++i) q[i] = urand();
    for (j = 0; j < n; ++j) {
        double nrm = 0.0;
        for (k = 0; k < j; ++k) {
            double d = 0.0;
            for (i = 0; i < n; ++i) d += q[IDX(i, j, n)] * q[IDX(i, k, n)];
            for (i = 0; i < n; ++i) q[IDX(i, j, n)] -= d * q[IDX(i, k, n)];
        }
        for (i = 0; i < n; ++i) nrm += q[IDX(i, j, n)] * q[IDX(i, j, n)];
        nrm = sqrt(nrm);
        for (i = 0; i < n; ++i) q[IDX(i, j, n)] /= nrm;
    }
}

/* a = Q diag(l) Q' */
/* a = Q diag(l) Q', exactly symmetric (the upper triangle, mirrored), as the eigensolvers'
 * callers build their matrices */
static void spd_from(int n, const double *q, const double *l, double *a) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += q[IDX(i, k, n)] * l[k] * q[IDX(j, k, n)];
            a[IDX(i, j, n)] = s;
            a[IDX(j, i, n)] = s;
        }
}

static double max_abs(int len, const double *a) {
    double m = 0.0;
    int i;
    for (i = 0; i < len; ++i) m = fabs(a[i]) > m ? fabs(a[i]) : m;
    return m;
}

static void test_chol(int n) {
    double q[MAXN * MAXN], l[MAXN], a[MAXN * MAXN], L[MAXN * MAXN], b[MAXN * 2], x[MAXN * 2];
    double g[MAXN * MAXN];
    int i, j, k;
    random_orthogonal(n, q);
    for (i = 0; i < n; ++i) l[i] = 0.5 + i;
    spd_from(n, q, l, a);
    CHECK(phf_la_chol(n, a, L) == 0);
    for (j = 0; j < n; ++j) /* L L' = a, L lower */
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += L[IDX(i, k, n)] * L[IDX(j, k, n)];
            CHECK(fabs(s - a[IDX(i, j, n)]) < 1e-12 * n);
            if (i < j) CHECK(L[IDX(i, j, n)] == 0.0);
        }
    for (i = 0; i < 2 * n; ++i) b[i] = x[i] = urand();
    phf_la_chol_solve(n, L, x, 2);
    for (k = 0; k < 2; ++k)
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (j = 0; j < n; ++j) s += a[IDX(i, j, n)] * x[j + k * n];
            CHECK(fabs(s - b[i + k * n]) < 1e-12 * n);
        }
    /* not positive definite */
    memcpy(g, a, sizeof(double) * (size_t)(n * n));
    g[IDX(n - 1, n - 1, n)] = -1.0;
    CHECK(phf_la_chol(n, g, L) == -1);

}

/* eigendecomposition of Q diag(l) Q' with `sweeps` sweeps: |A - V L V'|, |V'V - I|, residual */
static void check_eig(int n, const double *l, int sweeps, double tol_rel, double res_max) {
    double q[MAXN * MAXN], a[MAXN * MAXN], w[MAXN * MAXN], v[MAXN * MAXN], lam[MAXN];
    double rec[MAXN * MAXN], res, err = 0.0, orth = 0.0, scale;
    int i, j, k;
    random_orthogonal(n, q);
    spd_from(n, q, l, a);
    memcpy(w, a, sizeof(double) * (size_t)(n * n));
    res = phf_la_jacobi(n, w, v, lam, sweeps);
    if (!(res <= res_max))
        fprintf(stderr, "n=%d sweeps=%d residual %g > %g\n", n, sweeps, res, res_max);
    CHECK(res <= res_max);
    spd_from(n, v, lam, rec);
    scale = max_abs(n * n, a);
    for (i = 0; i < n * n; ++i) err = fabs(rec[i] - a[i]) > err ? fabs(rec[i] - a[i]) : err;
    CHECK(err <= tol_rel * scale);
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += v[IDX(k, i, n)] * v[IDX(k, j, n)];
            s -= i == j ? 1.0 : 0.0;
            orth = fabs(s) > orth ? fabs(s) : orth;
        }
    CHECK(orth < 1e-13 * n);
}

static void test_jacobi(int n) {
    double l[MAXN] = {0}, a[MAXN * MAXN] = {0}, v[MAXN * MAXN], lam[MAXN];
    int i, sweeps = n < 4 ? 4 : n; /* the generator's default: max(4, n) */
    for (i = 0; i < n; ++i) l[i] = 1.0 + i; /* well conditioned */
    check_eig(n, l, sweeps, 1e-13, 1e-12);
    for (i = 0; i < n; ++i) l[i] = pow(10.0, 6.0 * i / (n > 1 ? n - 1 : 1)); /* cond 1e6 */
    l[0] = 3.0;
    check_eig(n, l, sweeps, 1e-13, 1e-10);
    for (i = 0; i < n; ++i) l[i] = 2.0; /* a multiple of I: already diagonal */
    check_eig(n, l, sweeps, 1e-13, 1e-15);
    for (i = 0; i < n; ++i) l[i] = i < 2 ? 1.0 + 1e-12 * i : 10.0 * i; /* near-degenerate pair */
    check_eig(n, l, sweeps, 1e-13, 1e-10);
    /* a diagonal input stays exact, one sweep suffices */
    memset(a, 0, sizeof(a));
    for (i = 0; i < n; ++i) a[IDX(i, i, n)] = 1.0 + i;
    CHECK(phf_la_jacobi(n, a, v, lam, 1) == 0.0);
    for (i = 0; i < n; ++i) CHECK(lam[i] == 1.0 + i);
    /* not positive definite: the residual is +INFINITY (the runtime reports it) */
    if (n > 1) {
        for (i = 0; i < n; ++i) l[i] = i == 0 ? -1.0 : 1.0 + i;
        {
            double q[MAXN * MAXN];
            random_orthogonal(n, q);
            spd_from(n, q, l, a);
        }
        CHECK(isinf(phf_la_jacobi(n, a, v, lam, sweeps)));
    }
    /* too few sweeps on a hard matrix leave a residual the runtime sees */
    if (n >= 6) {
        double q[MAXN * MAXN];
        for (i = 0; i < n; ++i) l[i] = pow(10.0, 6.0 * i / (n - 1));
        random_orthogonal(n, q);
        spd_from(n, q, l, a);
        CHECK(phf_la_jacobi(n, a, v, lam, 1) > 1e-6);
    }
}

static void test_sylvester(int n) {
    double q[MAXN * MAXN], l[MAXN], s[MAXN], t[MAXN * MAXN], g[MAXN * MAXN], x[MAXN * MAXN];
    double tmp[MAXN * MAXN];
    int i, j, k;
    random_orthogonal(n, q);
    for (i = 0; i < n; ++i) {
        l[i] = 0.3 + i * i;
        s[i] = sqrt(l[i]);
    }
    spd_from(n, q, s, t); /* T = Q diag(sqrt l) Q' */
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) g[IDX(i, j, n)] = g[IDX(j, i, n)] = urand();
    phf_la_sylvester(n, q, s, g, x, tmp);
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double r = -g[IDX(i, j, n)];
            for (k = 0; k < n; ++k)
                r += t[IDX(i, k, n)] * x[IDX(k, j, n)] + x[IDX(i, k, n)] * t[IDX(k, j, n)];
            CHECK(fabs(r) < 1e-13 * n);
        }
    /* V diag(d) V' helper and matrix products against a direct evaluation */
    phf_la_vdvt(n, q, s, x);
    for (i = 0; i < n * n; ++i) CHECK(fabs(x[i] - t[i]) < 1e-14 * n);
    phf_la_mm(n, t, 1, g, 0, x); /* T' G = T G */
    phf_la_mm(n, t, 0, g, 0, tmp);
    for (i = 0; i < n * n; ++i) CHECK(fabs(x[i] - tmp[i]) < 1e-13 * n);
    phf_la_mv(n, t, 0, s, x);
    phf_la_mv(n, t, 1, s, tmp);
    for (i = 0; i < n; ++i) CHECK(fabs(x[i] - tmp[i]) < 1e-13 * n);
}

/* the same bits, except that any two NaNs match (their sign and payload carry nothing) */
static int same(const double *x, const double *y, int len) {
    int i;
    for (i = 0; i < len; ++i)
        if (!(isnan(x[i]) && isnan(y[i])) && memcmp(x + i, y + i, sizeof(double)) != 0) {
            printf("  [%d]: %.17g != %.17g\n", i, x[i], y[i]);
            return 0;
        }
    return 1;
}

/* phf_la_jacobi_pair_i against phf_la_jacobi_i + phf_la_jacobi_eig_i: the same bits, for equal
 * and unequal sweep counts, spread, degenerate and already-diagonal spectra, and a NaN entry */
static void test_pair(int n) {
    static const int sweeps[5][2] = {{6, 6}, {4, 5}, {5, 4}, {0, 3}, {8, 8}};
    double q[MAXN * MAXN], l[MAXN], a0[MAXN * MAXN], g0[MAXN * MAXN];
    double a1[MAXN * MAXN], g1[MAXN * MAXN], v1[MAXN * MAXN], lam1[MAXN];
    double a2[MAXN * MAXN], g2[MAXN * MAXN], v2[MAXN * MAXN], lam2[MAXN];
    int c, k, i;
    for (c = 0; c < 4; ++c)
        for (k = 0; k < 5; ++k) {
            for (i = 0; i < n; ++i) l[i] = c == 1 ? 2.0 : pow(10.0, 4.0 * urand());
            random_orthogonal(n, q);
            spd_from(n, q, l, a0);
            for (i = 0; i < n; ++i) l[i] = pow(10.0, 6.0 * urand());
            random_orthogonal(n, q);
            spd_from(n, q, l, g0);
            if (c == 2) /* a already diagonal: every rotation of lane 0 is the identity */
                for (i = 0; i < n * n; ++i) a0[i] = i % (n + 1) == 0 ? l[i / (n + 1)] : 0.0;
            if (c == 3 && n > 1) g0[IDX(0, 1, n)] = g0[IDX(1, 0, n)] = NAN;
            memcpy(a1, a0, sizeof(a0));
            memcpy(g1, g0, sizeof(g0));
            memcpy(a2, a0, sizeof(a0));
            memcpy(g2, g0, sizeof(g0));
            phf_la_jacobi_pair_i(n, a1, g1, v1, lam1, sweeps[k][0], sweeps[k][1]);
            phf_la_jacobi_i(n, a2, v2, lam2, sweeps[k][0]);
            phf_la_jacobi_eig_i(n, g2, sweeps[k][1]);
            CHECK(same(a1, a2, n * n));
            CHECK(same(v1, v2, n * n));
            CHECK(same(lam1, lam2, n));
            CHECK(same(g1, g2, n * n));
        }
}

/* phf_la_jacobi_pair_vu_i (the warm start's lockstep sweeps, from non-identity v and u) against
 * phf_la_jacobi_sweeps_i on each matrix: the same bits for a, v, g and u (u following the first
 * u_sweeps sweeps); phf_la_orthonormalize_i makes a perturbed orthogonal matrix orthonormal */
static void test_pair_vu(int n) {
    static const int sweeps[4][2] = {{3, 2}, {3, 3}, {1, 0}, {2, 5}};
    double q[MAXN * MAXN], l[MAXN], a0[MAXN * MAXN], g0[MAXN * MAXN], v0[MAXN * MAXN];
    double u0[MAXN * MAXN], a1[MAXN * MAXN], g1[MAXN * MAXN], v1[MAXN * MAXN], u1[MAXN * MAXN];
    double a2[MAXN * MAXN], g2[MAXN * MAXN], v2[MAXN * MAXN], u2[MAXN * MAXN];
    int k, i, j, r;
    for (k = 0; k < 4; ++k) {
        const int su = sweeps[k][1] < sweeps[k][0] ? sweeps[k][1] : sweeps[k][0];
        for (i = 0; i < n; ++i) l[i] = pow(10.0, 4.0 * urand());
        random_orthogonal(n, q);
        spd_from(n, q, l, a0);
        random_orthogonal(n, q);
        spd_from(n, q, l, g0);
        random_orthogonal(n, v0);
        random_orthogonal(n, u0);
        memcpy(a1, a0, sizeof(a0));
        memcpy(g1, g0, sizeof(g0));
        memcpy(v1, v0, sizeof(v0));
        memcpy(u1, u0, sizeof(u0));
        memcpy(a2, a0, sizeof(a0));
        memcpy(g2, g0, sizeof(g0));
        memcpy(v2, v0, sizeof(v0));
        memcpy(u2, u0, sizeof(u0));
        phf_la_jacobi_pair_vu_i(n, a1, g1, v1, u1, sweeps[k][0], sweeps[k][1]);
        phf_la_jacobi_sweeps_i(n, a2, v2, sweeps[k][0]);
        phf_la_jacobi_sweeps_i(n, g2, u2, su);
        phf_la_jacobi_sweeps_i(n, g2, NULL, sweeps[k][0] - su);
        CHECK(same(a1, a2, n * n));
        CHECK(same(v1, v2, n * n));
        CHECK(same(g1, g2, n * n));
        CHECK(same(u1, u2, n * n));
    }
    /* orthonormalising: Q + 1e-6 noise becomes orthonormal to rounding, and stays near Q */
    random_orthogonal(n, q);
    for (i = 0; i < n * n; ++i) v0[i] = q[i] + 1e-6 * (urand() - 0.5);
    phf_la_orthonormalize_i(n, v0);
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double d = 0.0;
            for (r = 0; r < n; ++r) d += v0[r + i * n] * v0[r + j * n];
            CHECK(fabs(d - (i == j ? 1.0 : 0.0)) < 4e-16 * n);
        }
    for (i = 0; i < n * n; ++i) CHECK(fabs(v0[i] - q[i]) < 1e-5);
}

int main(void) {
    int n;
#ifdef PHF_LA_PAIR_SSE2
    printf("pair: sse2\n");
#else
    printf("pair: scalar\n");
#endif
    for (n = 1; n <= MAXN; ++n) {
        test_chol(n);
        test_jacobi(n);
        test_pair(n);
        test_pair_vu(n);
        test_sylvester(n);
    }
    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
