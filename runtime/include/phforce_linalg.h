/*
 * phforce runtime: small dense linear algebra as inline functions of n (internal: used by the
 * runtime's general-n law and by generated kernels-path code, which instantiates them with a
 * compile-time n; not part of the servo-loop API of phforce.h). runtime/src/linalg.c exports the
 * same routines for a run-time n (phf_la_*, declared in runtime/src/linalg.h, for tests).
 *
 * Column-major n x n matrices (a[i + j * n]), n <= PHF_LA_MAX_N. No allocation; every routine has
 * a fixed operation count for a given n (the eigensolver runs a fixed number of sweeps).
 *
 * Define PHF_LA_UNROLL (e.g. to _Pragma("GCC unroll 8")) before including this header to unroll
 * the inner loops of a compile-time-n instantiation; by default it is empty.
 */
#ifndef PHFORCE_LINALG_H_INLINE
#define PHFORCE_LINALG_H_INLINE

#include <math.h>
#include <stddef.h>
#include <string.h>

#define PHF_LA_MAX_N 8

#ifndef PHF_LA_UNROLL
#define PHF_LA_UNROLL
#endif

#if defined(__GNUC__)
#define PHF_LA_INLINE static inline __attribute__((always_inline))
#else
#define PHF_LA_INLINE static inline
#endif

#define PHF_AT(a, n, i, j) ((a)[(i) + (j) * (n)])

/* Cholesky a = L L' (L lower, upper part zeroed); rd[i] = 1 / L_ii. 0, or -1 if not SPD. */
PHF_LA_INLINE int phf_la_chol_i(const int n, const double *a, double *l, double *rd) {
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double d = PHF_AT(a, n, j, j), r;
        for (k = 0; k < j; ++k) d -= PHF_AT(l, n, j, k) * PHF_AT(l, n, j, k);
        if (!(d > 0.0) || !isfinite(d)) return -1;
        d = sqrt(d);
        r = 1.0 / d;
        PHF_AT(l, n, j, j) = d;
        rd[j] = r;
        for (i = 0; i < j; ++i) PHF_AT(l, n, i, j) = 0.0;
        for (i = j + 1; i < n; ++i) {
            double s = PHF_AT(a, n, i, j);
            for (k = 0; k < j; ++k) s -= PHF_AT(l, n, i, k) * PHF_AT(l, n, j, k);
            PHF_AT(l, n, i, j) = s * r;
        }
    }
    return 0;
}

/* (L L') X = B in place for the n x nrhs column-major B (rd from phf_la_chol_i) */
PHF_LA_INLINE void phf_la_chol_solve_i(const int n, const double *l, const double *rd, double *b,
                                       int nrhs) {
    int i, k, c;
    for (c = 0; c < nrhs; ++c) {
        double *x = b + c * n;
        for (i = 0; i < n; ++i) { /* L y = b */
            double s = x[i];
            for (k = 0; k < i; ++k) s -= PHF_AT(l, n, i, k) * x[k];
            x[i] = s * rd[i];
        }
        for (i = n - 1; i >= 0; --i) { /* L' x = y */
            double s = x[i];
            for (k = i + 1; k < n; ++k) s -= PHF_AT(l, n, k, i) * x[k];
            x[i] = s * rd[i];
        }
    }
}

/* X (L L') = B for the n x n B (X = B M^-1 with M = L L'), column by column: every step is an
 * axpy on a contiguous column (vectorisable), unlike the row-by-row substitution. Column j is
 * built in a local (registers for a compile-time n), stored once. x, b: n*n, not overlapping. */
PHF_LA_INLINE void phf_la_chol_solve_right_i(const int n, const double *restrict l,
                                             const double *restrict rd,
                                             const double *restrict b, double *restrict x) {
    int i, j, k;
    double acc[PHF_LA_MAX_N] = {0.0}; /* every entry below n is set before it is read */
    for (j = 0; j < n; ++j) { /* Y L' = B */
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) acc[i] = PHF_AT(b, n, i, j);
        for (k = 0; k < j; ++k) {
            const double ljk = PHF_AT(l, n, j, k);
            PHF_LA_UNROLL
            for (i = 0; i < n; ++i) acc[i] -= PHF_AT(x, n, i, k) * ljk;
        }
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) PHF_AT(x, n, i, j) = acc[i] * rd[j];
    }
    for (j = n - 1; j >= 0; --j) { /* X L = Y */
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) acc[i] = PHF_AT(x, n, i, j);
        for (k = j + 1; k < n; ++k) {
            const double lkj = PHF_AT(l, n, k, j);
            PHF_LA_UNROLL
            for (i = 0; i < n; ++i) acc[i] -= PHF_AT(x, n, i, k) * lkj;
        }
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) PHF_AT(x, n, i, j) = acc[i] * rd[j];
    }
}

/*
 * x <- c x - s y, y <- s x + c y for two disjoint n-vectors (V's columns in the eigensolver).
 * With GCC, groups of four rows as 4-double vectors (one AVX operation where the function is
 * compiled for AVX, e.g. a target_clones x86-64-v3 clone; two SSE2 operations otherwise), then a
 * pair as a 2-double vector, then an odd n's last row in plain C; memcpy: no alignment assumed.
 * Every row gets the same two products and one sum as in plain C, so the result does not depend
 * on the grouping.
 */
#if defined(__GNUC__) && !defined(__clang__) && !defined(PHF_LA_NO_VECTOR)
typedef double phf_la_v2d __attribute__((vector_size(16)));
typedef double phf_la_v4d __attribute__((vector_size(32)));
PHF_LA_INLINE void phf_la_rotate_columns_i(const int n, double *x, double *y, const double c,
                                           const double s) {
    const phf_la_v4d cw = {c, c, c, c}, sw = {s, s, s, s};
    const phf_la_v2d cv = {c, c}, sv = {s, s};
    int i;
    PHF_LA_UNROLL
    for (i = 0; i + 3 < n; i += 4) {
        phf_la_v4d a, b, na, nb;
        memcpy(&a, x + i, sizeof a);
        memcpy(&b, y + i, sizeof b);
        na = cw * a - sw * b;
        nb = sw * a + cw * b;
        memcpy(x + i, &na, sizeof na);
        memcpy(y + i, &nb, sizeof nb);
    }
    if (n & 2) {
        const int j = n & ~3;
        phf_la_v2d a, b, na, nb;
        memcpy(&a, x + j, sizeof a);
        memcpy(&b, y + j, sizeof b);
        na = cv * a - sv * b;
        nb = sv * a + cv * b;
        memcpy(x + j, &na, sizeof na);
        memcpy(y + j, &nb, sizeof nb);
    }
    if (n & 1) {
        const double a = x[n - 1], b = y[n - 1];
        x[n - 1] = c * a - s * b;
        y[n - 1] = s * a + c * b;
    }
}
#else
PHF_LA_INLINE void phf_la_rotate_columns_i(const int n, double *x, double *y, const double c,
                                           const double s) {
    int i;
    PHF_LA_UNROLL
    for (i = 0; i < n; ++i) {
        const double a = x[i], b = y[i];
        x[i] = c * a - s * b;
        y[i] = s * a + c * b;
    }
}
#endif

/*
 * One round of cyclic Jacobi in round-robin ("parallel") order: the n'/2 disjoint index pairs of
 * round r (n' = n rounded up to even; the pairs are (n' - 1, r) and ((r + k) mod (n' - 1),
 * (r - k) mod (n' - 1)), k = 1 .. n'/2 - 1; a pair with index n' - 1 = n, for an odd n, is
 * skipped) are rotated together: A <- R' A R, V <- V R. The rotation angles are computed from
 * the same A (independent, so the CPU overlaps their divide/sqrt chains), each pair's 2 x 2
 * diagonal block gets its exact rotated values, and only the 2 x 2 blocks between pairs are
 * transformed (X <- R_k' X R_l, symmetric storage kept). v may be NULL: a alone is rotated.
 */
PHF_LA_INLINE void phf_la_jacobi_round_i(const int n, double *a, double *v, const int r) {
    const int ne = n + (n & 1), half = ne / 2 < 4 ? ne / 2 : 4; /* n <= PHF_LA_MAX_N = 8 */
    int k, l;
    double cc[4] = {1.0, 1.0, 1.0, 1.0}, ss[4] = {0.0, 0.0, 0.0, 0.0};
    int pp[4] = {0, 0, 0, 0}, qq[4] = {0, 0, 0, 0};
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) {
        int p = k == 0 ? ne - 1 : (r + k) % (ne - 1);
        int q = k == 0 ? r : (r - k + ne - 1) % (ne - 1);
        double apq, app, aqq, h, a2, b, r, inv, sg, c, sn, tapq;
        if (p > q) {
            int tmp = p;
            p = q;
            q = tmp;
        }
        pp[k] = p;
        qq[k] = q;
        cc[k] = 1.0;
        ss[k] = 0.0;
        if (q >= n) continue; /* the dummy index of an odd n */
        apq = PHF_AT(a, n, p, q);
        app = PHF_AT(a, n, p, p);
        aqq = PHF_AT(a, n, q, q);
        /*
         * The rotation that zeroes a_pq (|angle| <= pi/4): with h = a_qq - a_pp, b = 2 a_pq,
         * r = sqrt(h^2 + b^2) and sg = sign(h) (+1 at 0), t = tan = sg b / (|h| + r) (Rutishauser's
         * t = sign(theta) / (|theta| + sqrt(theta^2 + 1)), theta = h / b), c = 1 / sqrt(1 + t^2)
         * = (|h| + r) inv and s = t c = sg b inv with inv = 1 / sqrt(2 r (|h| + r)); t a_pq =
         * sg b a_pq 2 r inv^2. One sqrt less and one divide less than the textbook form.
         */
        h = aqq - app;
        b = 2.0 * apq;
        sg = h < 0.0 ? -1.0 : 1.0;
        a2 = fabs(h);
        r = sqrt(h * h + b * b);
        inv = 1.0 / sqrt(2.0 * r * (a2 + r));
        c = (a2 + r) * inv;
        sn = sg * b * inv;
        tapq = sg * b * apq * 2.0 * r * inv * inv;
        if (apq == 0.0) { /* already diagonal in (p, q) (inv may be infinite) */
            c = 1.0;
            sn = 0.0;
            tapq = 0.0;
        }
        cc[k] = c;
        ss[k] = sn;
        PHF_AT(a, n, p, p) = app - tapq;
        PHF_AT(a, n, q, q) = aqq + tapq;
        PHF_AT(a, n, p, q) = 0.0;
        PHF_AT(a, n, q, p) = 0.0;
    }
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) {
        PHF_LA_UNROLL
        for (l = k + 1; l < half; ++l) {
            const int pk = pp[k], qk = qq[k], pl = pp[l], ql = qq[l];
            const double ck = cc[k], sk = ss[k], cl = cc[l], sl = ss[l];
            if (qk >= n) { /* pk unpaired: the row a[pk, (pl, ql)] R_l */
                double x0 = PHF_AT(a, n, pk, pl), x1 = PHF_AT(a, n, pk, ql);
                double y0 = cl * x0 - sl * x1, y1 = sl * x0 + cl * x1;
                PHF_AT(a, n, pk, pl) = PHF_AT(a, n, pl, pk) = y0;
                PHF_AT(a, n, pk, ql) = PHF_AT(a, n, ql, pk) = y1;
            } else if (ql >= n) { /* pl unpaired: R_k' a[(pk, qk), pl] */
                double x0 = PHF_AT(a, n, pk, pl), x1 = PHF_AT(a, n, qk, pl);
                double y0 = ck * x0 - sk * x1, y1 = sk * x0 + ck * x1;
                PHF_AT(a, n, pk, pl) = PHF_AT(a, n, pl, pk) = y0;
                PHF_AT(a, n, qk, pl) = PHF_AT(a, n, pl, qk) = y1;
            } else {
                double x00 = PHF_AT(a, n, pk, pl), x01 = PHF_AT(a, n, pk, ql);
                double x10 = PHF_AT(a, n, qk, pl), x11 = PHF_AT(a, n, qk, ql);
                double y00 = cl * x00 - sl * x01, y01 = sl * x00 + cl * x01;
                double y10 = cl * x10 - sl * x11, y11 = sl * x10 + cl * x11;
                double z00 = ck * y00 - sk * y10, z10 = sk * y00 + ck * y10;
                double z01 = ck * y01 - sk * y11, z11 = sk * y01 + ck * y11;
                PHF_AT(a, n, pk, pl) = PHF_AT(a, n, pl, pk) = z00;
                PHF_AT(a, n, pk, ql) = PHF_AT(a, n, ql, pk) = z01;
                PHF_AT(a, n, qk, pl) = PHF_AT(a, n, pl, qk) = z10;
                PHF_AT(a, n, qk, ql) = PHF_AT(a, n, ql, qk) = z11;
            }
        }
    }
    if (v == NULL) return; /* eigenvalues only (phf_la_jacobi_eig_i) */
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) { /* V <- V R (columns p, q) */
        const int p = pp[k], q = qq[k];
        const double c = cc[k], s = ss[k];
        if (q >= n) continue;
        phf_la_rotate_columns_i(n, v + p * n, v + q * n, c, s);
    }
}

/* `sweeps` sweeps of n' - 1 round-robin rounds on a (every pair (p, q) once per sweep); v, when
 * not NULL, accumulates the rotations (V <- V R) */
PHF_LA_INLINE void phf_la_jacobi_sweeps_i(const int n, double *a, double *v, int sweeps) {
    const int ne = n + (n & 1);
    int r, sweep;
    if (n == 1) sweeps = 0;
    for (sweep = 0; sweep < sweeps; ++sweep) {
        PHF_LA_UNROLL
        for (r = 0; r < ne - 1; ++r) phf_la_jacobi_round_i(n, a, v, r);
    }
}

/*
 * Cyclic Jacobi eigendecomposition of the symmetric a: exactly `sweeps` sweeps of n' - 1
 * round-robin rounds (every pair (p, q) once per sweep; convergence is quadratic like the
 * row-cyclic order's). a's diagonal becomes lam, v the eigenvectors: a_in = V diag(lam) V'.
 */
PHF_LA_INLINE void phf_la_jacobi_i(const int n, double *a, double *v, double *lam, int sweeps) {
    int i, j;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) PHF_AT(v, n, i, j) = i == j ? 1.0 : 0.0;
    phf_la_jacobi_sweeps_i(n, a, v, sweeps);
    for (i = 0; i < n; ++i) lam[i] = PHF_AT(a, n, i, i);
}

/*
 * The same sweeps without eigenvectors: a <- Q' a Q (Q the product of the rotations, not formed).
 * Afterwards a's diagonal holds the eigenvalue estimates and its off-diagonal part E the residual.
 */
PHF_LA_INLINE void phf_la_jacobi_eig_i(const int n, double *a, int sweeps) {
    phf_la_jacobi_sweeps_i(n, a, NULL, sweeps);
}

/*
 * Round-robin Jacobi sweeps on G = J'J of phf_step's conditioning check for n > 2 (the kernels
 * law's own count is max(4, n)). Fixed, so every call takes the same path; an unconverged result
 * only makes the reported bound (phf_la_cond_bound_i) larger, never smaller. UR5 over 200000 random poses with
 * cond(J) <= 2e3: 5 sweeps leave some bounds infinite, 6 at most 2.5e-10 above the converged
 * value (docs/design-general-n.md); `python benchmarks/check_cond_sweeps.py`: over 14314
 * poses of the +-pi box (half near the elbow singularity) with cond(J) <= 2e3, at most 0.21 x
 * the accuracy tests/test_cond_general.py asks for, and 1.1e-12 relative where cond(J) <= 100
 * (UR5's cond_J_max). The seventh sweep this used to run bought nothing measurable.
 */
#define PHF_COND_SWEEPS(n) ((n) < 4 ? 5 : (n))

/* g = J'J (n x n column-major): the upper triangle, mirrored */
PHF_LA_INLINE void phf_la_gram_i(const int n, const double *J, double *g) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            double acc = 0.0;
            for (k = 0; k < n; ++k) acc += J[k + i * n] * J[k + j * n];
            g[i + j * n] = acc;
            g[j + i * n] = acc;
        }
}

/*
 * An upper bound on cond_2(J) = sqrt(cond(G)) from G = J'J after Jacobi sweeps G <- Q'GQ (a's
 * diagonal d, off-diagonal part E left): by Weyl's inequality every eigenvalue of G lies within
 * ||E||_2 <= ||E||_F = e of the diagonal, so lmin >= dmin - e and lmax <= dmax + e, and
 * sqrt((dmax + e) / (dmin - e)) bounds cond_2(J) from above (up to the rounding of the rotations,
 * relative eps cond(J)^2); it equals cond_2(J) to that rounding once E is negligible. +INFINITY
 * when dmin <= e.
 */
PHF_LA_INLINE double phf_la_cond_bound_i(const int n, const double *g) {
    double dmin, dmax, off = 0.0, e;
    int i, j;
    dmin = dmax = g[0];
    for (j = 1; j < n; ++j) {
        double d = PHF_AT(g, n, j, j);
        dmin = d < dmin ? d : dmin;
        dmax = d > dmax ? d : dmax;
        for (i = 0; i < j; ++i) off += PHF_AT(g, n, i, j) * PHF_AT(g, n, i, j);
    }
    e = sqrt(2.0 * off);
    dmin -= e;
    dmax += e;
    if (!(dmin > 0.0) || !isfinite(dmax)) return INFINITY;
    return sqrt(dmax / dmin);
}

/* phf_step's bound on cond_2(J) from G = J'J (overwritten): PHF_COND_SWEEPS(n) eigenvalue-only
 * sweeps, then phf_la_cond_bound_i */
PHF_LA_INLINE double phf_la_cond_gram_i(const int n, double *g) {
    phf_la_jacobi_eig_i(n, g, PHF_COND_SWEEPS(n));
    return phf_la_cond_bound_i(n, g);
}

/*
 * Two symmetric matrices in lockstep: phf_la_jacobi_i(n, a, v, lam, sweeps_a) and
 * phf_la_jacobi_eig_i(n, g, sweeps_g) in one pass (min(sweeps_a, sweeps_g) sweeps together, the
 * rest on the matrix that needs them). The round-robin order does not depend on the
 * data, so both matrices take the same rotation pairs (p, q) and each lane computes its own
 * angles; with SSE2 (GCC, x86-64) the two matrices are interleaved as the two lanes of 2-double
 * vectors, and g's eigenvalues cost little more than a's eigendecomposition alone. Every lane
 * does exactly the scalar routine's operations in the same order, so a, v, lam and g are
 * bit-identical to the two separate calls (which are the fallback: other compilers, or
 * PHF_LA_NO_VECTOR) for exactly symmetric a and g (every caller's: the vector rounds read and
 * update the upper triangles only, and a and g get them mirrored).
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__SSE2__) && !defined(PHF_LA_NO_VECTOR)
#include <emmintrin.h>
#define PHF_LA_PAIR_SSE2 1 /* (for tests: which phf_la_jacobi_pair_i is compiled) */

/* the index of entry (i, j) of a symmetric n x n matrix kept in its upper triangle */
#define PHF_LA_UP(n, i, j) ((i) < (j) ? (i) + (j) * (n) : (j) + (i) * (n))

/* one round of phf_la_jacobi_round_i on both lanes of ag (column-major, n x n 2-vectors, only
 * the upper triangle read and written: the round's indices are compile-time constants once
 * unrolled, so PHF_LA_UP costs nothing); v follows lane 0's rotations */
PHF_LA_INLINE void phf_la_jacobi_round2_i(const int n, __m128d *ag, double *v, double *u,
                                          const int r) {
    const int ne = n + (n & 1), half = ne / 2 < 4 ? ne / 2 : 4; /* n <= PHF_LA_MAX_N = 8 */
    const __m128d one = _mm_set1_pd(1.0), zero = _mm_setzero_pd(), two = _mm_set1_pd(2.0);
    const __m128d sign = _mm_set1_pd(-0.0);
    int k, l;
    __m128d cc[4], ss[4];
    int pp[4] = {0, 0, 0, 0}, qq[4] = {0, 0, 0, 0};
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) {
        int p = k == 0 ? ne - 1 : (r + k) % (ne - 1);
        int q = k == 0 ? r : (r - k + ne - 1) % (ne - 1);
        __m128d apq, app, aqq, h, a2, b, sgb, rr, inv, c, sn, tapq, nz;
        if (p > q) {
            int tmp = p;
            p = q;
            q = tmp;
        }
        pp[k] = p;
        qq[k] = q;
        cc[k] = one;
        ss[k] = zero;
        if (q >= n) continue; /* the dummy index of an odd n */
        apq = ag[p + q * n];
        app = ag[p + p * n];
        aqq = ag[q + q * n];
        /* phf_la_jacobi_round_i's formulas; sg b as b with its sign flipped where h < 0 */
        h = aqq - app;
        b = two * apq;
        sgb = _mm_xor_pd(b, _mm_and_pd(sign, _mm_cmplt_pd(h, zero)));
        a2 = _mm_andnot_pd(sign, h);
        rr = _mm_sqrt_pd(h * h + b * b);
        inv = one / _mm_sqrt_pd(two * rr * (a2 + rr));
        c = (a2 + rr) * inv;
        sn = sgb * inv;
        tapq = sgb * apq * two * rr * inv * inv;
        nz = _mm_cmpneq_pd(apq, zero); /* apq == 0: already diagonal in (p, q) */
        c = _mm_or_pd(_mm_and_pd(nz, c), _mm_andnot_pd(nz, one));
        sn = _mm_and_pd(nz, sn);
        tapq = _mm_and_pd(nz, tapq);
        cc[k] = c;
        ss[k] = sn;
        ag[p + p * n] = app - tapq;
        ag[q + q * n] = aqq + tapq;
        ag[p + q * n] = zero;
    }
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) {
        PHF_LA_UNROLL
        for (l = k + 1; l < half; ++l) {
            const int pk = pp[k], qk = qq[k], pl = pp[l], ql = qq[l];
            const __m128d ck = cc[k], sk = ss[k], cl = cc[l], sl = ss[l];
            if (qk >= n) {
                __m128d x0 = ag[PHF_LA_UP(n, pk, pl)], x1 = ag[PHF_LA_UP(n, pk, ql)];
                __m128d y0 = cl * x0 - sl * x1, y1 = sl * x0 + cl * x1;
                ag[PHF_LA_UP(n, pk, pl)] = y0;
                ag[PHF_LA_UP(n, pk, ql)] = y1;
            } else if (ql >= n) {
                __m128d x0 = ag[PHF_LA_UP(n, pk, pl)], x1 = ag[PHF_LA_UP(n, qk, pl)];
                __m128d y0 = ck * x0 - sk * x1, y1 = sk * x0 + ck * x1;
                ag[PHF_LA_UP(n, pk, pl)] = y0;
                ag[PHF_LA_UP(n, qk, pl)] = y1;
            } else {
                __m128d x00 = ag[PHF_LA_UP(n, pk, pl)], x01 = ag[PHF_LA_UP(n, pk, ql)];
                __m128d x10 = ag[PHF_LA_UP(n, qk, pl)], x11 = ag[PHF_LA_UP(n, qk, ql)];
                __m128d y00 = cl * x00 - sl * x01, y01 = sl * x00 + cl * x01;
                __m128d y10 = cl * x10 - sl * x11, y11 = sl * x10 + cl * x11;
                __m128d z00 = ck * y00 - sk * y10, z10 = sk * y00 + ck * y10;
                __m128d z01 = ck * y01 - sk * y11, z11 = sk * y01 + ck * y11;
                ag[PHF_LA_UP(n, pk, pl)] = z00;
                ag[PHF_LA_UP(n, pk, ql)] = z01;
                ag[PHF_LA_UP(n, qk, pl)] = z10;
                ag[PHF_LA_UP(n, qk, ql)] = z11;
            }
        }
    }
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) { /* V <- V R (lane 0's rotations) */
        if (qq[k] >= n) continue;
        phf_la_rotate_columns_i(n, v + pp[k] * n, v + qq[k] * n, _mm_cvtsd_f64(cc[k]),
                                _mm_cvtsd_f64(ss[k]));
    }
    if (u == NULL) return;
    PHF_LA_UNROLL
    for (k = 0; k < half; ++k) { /* U <- U R (lane 1's rotations) */
        if (qq[k] >= n) continue;
        phf_la_rotate_columns_i(n, u + pp[k] * n, u + qq[k] * n,
                                _mm_cvtsd_f64(_mm_unpackhi_pd(cc[k], cc[k])),
                                _mm_cvtsd_f64(_mm_unpackhi_pd(ss[k], ss[k])));
    }
}

/* lanes 0 and 1 of ag's upper triangle into the full symmetric a and g */
PHF_LA_INLINE void phf_la_store_pair_i(const int n, const __m128d *ag, double *a, double *g) {
    int i, j;
    PHF_LA_UNROLL
    for (j = 0; j < n; ++j) {
        PHF_LA_UNROLL
        for (i = 0; i <= j; ++i) {
            _mm_storel_pd(a + i + j * n, ag[i + j * n]);
            _mm_storeh_pd(g + i + j * n, ag[i + j * n]);
            _mm_storel_pd(a + j + i * n, ag[i + j * n]);
            _mm_storeh_pd(g + j + i * n, ag[i + j * n]);
        }
    }
}

PHF_LA_INLINE void phf_la_jacobi_pair_i(const int n, double *a, double *g, double *v,
                                        double *lam, const int sweeps_a, const int sweeps_g) {
    const int ne = n + (n & 1);
    const int both = n == 1 ? 0 : (sweeps_a < sweeps_g ? sweeps_a : sweeps_g);
    __m128d ag[PHF_LA_MAX_N * PHF_LA_MAX_N];
    int i, j, r, sweep;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) PHF_AT(v, n, i, j) = i == j ? 1.0 : 0.0;
    PHF_LA_UNROLL
    for (i = 0; i < n * n; ++i) ag[i] = _mm_set_pd(g[i], a[i]); /* lane 0: a, lane 1: g */
    for (sweep = 0; sweep < both; ++sweep) {
        PHF_LA_UNROLL
        for (r = 0; r < ne - 1; ++r) phf_la_jacobi_round2_i(n, ag, v, NULL, r);
    }
    phf_la_store_pair_i(n, ag, a, g);
    phf_la_jacobi_sweeps_i(n, a, v, sweeps_a - both);
    phf_la_jacobi_sweeps_i(n, g, NULL, sweeps_g - both);
    for (i = 0; i < n; ++i) lam[i] = PHF_AT(a, n, i, i);
}

/* `sweeps` sweeps on a and g in lockstep, v accumulating a's rotations and u g's rotations of
 * the first `u_sweeps` sweeps (V <- V R, U <- U R from the v and u given): a, v and g are
 * bit-identical to phf_la_jacobi_sweeps_i(n, a, v, sweeps) and (n, g, NULL, sweeps) */
PHF_LA_INLINE void phf_la_jacobi_pair_vu_i(const int n, double *a, double *g, double *v,
                                           double *u, const int sweeps, const int u_sweeps) {
    const int ne = n + (n & 1);
    __m128d ag[PHF_LA_MAX_N * PHF_LA_MAX_N];
    int i, r, sweep;
    if (n == 1) return;
    PHF_LA_UNROLL
    for (i = 0; i < n * n; ++i) ag[i] = _mm_set_pd(g[i], a[i]);
    for (sweep = 0; sweep < u_sweeps && sweep < sweeps; ++sweep) {
        PHF_LA_UNROLL
        for (r = 0; r < ne - 1; ++r) phf_la_jacobi_round2_i(n, ag, v, u, r);
    }
    for (; sweep < sweeps; ++sweep) {
        PHF_LA_UNROLL
        for (r = 0; r < ne - 1; ++r) phf_la_jacobi_round2_i(n, ag, v, NULL, r);
    }
    phf_la_store_pair_i(n, ag, a, g);
}
#else
PHF_LA_INLINE void phf_la_jacobi_pair_i(const int n, double *a, double *g, double *v,
                                        double *lam, const int sweeps_a, const int sweeps_g) {
    phf_la_jacobi_i(n, a, v, lam, sweeps_a);
    phf_la_jacobi_eig_i(n, g, sweeps_g);
}

PHF_LA_INLINE void phf_la_jacobi_pair_vu_i(const int n, double *a, double *g, double *v,
                                           double *u, const int sweeps, const int u_sweeps) {
    const int su = u_sweeps < sweeps ? u_sweeps : sweeps;
    phf_la_jacobi_sweeps_i(n, a, v, sweeps);
    phf_la_jacobi_sweeps_i(n, g, u, su);
    phf_la_jacobi_sweeps_i(n, g, NULL, sweeps - su);
}
#endif

/*
 * Modified Gram-Schmidt on v's columns, in place (a warm start's previous eigenbasis: the
 * rotations it accumulated are orthogonal only to rounding, and this keeps that rounding from
 * adding up over many steps). A zero or non-finite column leaves non-finite entries.
 */
PHF_LA_INLINE void phf_la_orthonormalize_i(const int n, double *v) {
    int i, j, k;
    double vj[PHF_LA_MAX_N] = {0.0}; /* column j, in registers for a compile-time n; stored once */
    for (j = 0; j < n; ++j) {
        double nrm = 0.0, inv;
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) vj[i] = v[i + j * n];
        for (k = 0; k < j; ++k) {
            const double *vk = v + k * n;
            double d = 0.0;
            PHF_LA_UNROLL
            for (i = 0; i < n; ++i) d += vk[i] * vj[i];
            PHF_LA_UNROLL
            for (i = 0; i < n; ++i) vj[i] -= d * vk[i];
        }
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) nrm += vj[i] * vj[i];
        inv = 1.0 / sqrt(nrm);
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) v[i + j * n] = vj[i] * inv;
    }
}

/* max_{p<q} |a_pq| / sqrt(lam_p lam_q), given is = 1 / sqrt(lam); +INFINITY if lam is not > 0 */
PHF_LA_INLINE double phf_la_offdiag_i(const int n, const double *a, const double *lam,
                                      const double *is) {
    int p, q;
    double worst = 0.0;
    for (p = 0; p < n; ++p)
        if (!(lam[p] > 0.0) || !isfinite(lam[p])) return INFINITY;
    for (q = 1; q < n; ++q)
        for (p = 0; p < q; ++p) {
            double e = fabs(PHF_AT(a, n, p, q)) * is[p] * is[q];
            worst = e > worst ? e : worst;
        }
    return worst == worst ? worst : INFINITY;
}

/* y = a x with x's entries `incx` apart (a column, or with incx = n a row, of a matrix). The
 * products below keep their accumulators in locals (registers once n is a compile-time constant)
 * and take restrict pointers: the output must not overlap an input. */
PHF_LA_INLINE void phf_la_mv_n_inc_i(const int n, const double *restrict a,
                                     const double *restrict x, const int incx,
                                     double *restrict y) {
    int i, k;
    double acc[PHF_LA_MAX_N];
    PHF_LA_UNROLL
    for (i = 0; i < n; ++i) acc[i] = 0.0;
    PHF_LA_UNROLL
    for (k = 0; k < n; ++k) {
        const double xk = x[k * incx];
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) acc[i] += PHF_AT(a, n, i, k) * xk;
    }
    PHF_LA_UNROLL
    for (i = 0; i < n; ++i) y[i] = acc[i];
}

/* y = a x */
PHF_LA_INLINE void phf_la_mv_n_i(const int n, const double *restrict a, const double *restrict x,
                                 double *restrict y) {
    phf_la_mv_n_inc_i(n, a, x, 1, y);
}

/* y = a' x */
PHF_LA_INLINE void phf_la_mv_t_i(const int n, const double *restrict a, const double *restrict x,
                                 double *restrict y) {
    int i, k;
    PHF_LA_UNROLL
    for (i = 0; i < n; ++i) {
        double s = 0.0;
        PHF_LA_UNROLL
        for (k = 0; k < n; ++k) s += PHF_AT(a, n, k, i) * x[k];
        y[i] = s;
    }
}

/* c = a b, column by column */
PHF_LA_INLINE void phf_la_mm_nn_i(const int n, const double *restrict a, const double *restrict b,
                                  double *restrict c) {
    int j;
    for (j = 0; j < n; ++j) phf_la_mv_n_inc_i(n, a, b + j * n, 1, c + j * n);
}

/* c = a b': column j of c is a times row j of b */
PHF_LA_INLINE void phf_la_mm_nt_i(const int n, const double *restrict a, const double *restrict b,
                                  double *restrict c) {
    int j;
    for (j = 0; j < n; ++j) phf_la_mv_n_inc_i(n, a, b + j, n, c + j * n);
}

/* c = a' b */
PHF_LA_INLINE void phf_la_mm_tn_i(const int n, const double *restrict a, const double *restrict b,
                                  double *restrict c) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        PHF_LA_UNROLL
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            PHF_LA_UNROLL
            for (k = 0; k < n; ++k) s += PHF_AT(a, n, k, i) * PHF_AT(b, n, k, j);
            PHF_AT(c, n, i, j) = s;
        }
}

/* c = a' b where the product is known to be symmetric: the upper triangle, mirrored */
PHF_LA_INLINE void phf_la_mm_tn_sym_i(const int n, const double *restrict a,
                                      const double *restrict b, double *restrict c) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            double s = 0.0;
            PHF_LA_UNROLL
            for (k = 0; k < n; ++k) s += PHF_AT(a, n, k, i) * PHF_AT(b, n, k, j);
            PHF_AT(c, n, i, j) = s;
            PHF_AT(c, n, j, i) = s;
        }
}

/* y = X diag(d) Y' x (tmp: n) */
PHF_LA_INLINE void phf_la_xdyt_mv_i(const int n, const double *x_mat, const double *d,
                                    const double *y_mat, const double *x, double *y,
                                    double *tmp) {
    int i;
    phf_la_mv_t_i(n, y_mat, x, tmp);
    for (i = 0; i < n; ++i) tmp[i] *= d[i];
    phf_la_mv_n_i(n, x_mat, tmp, y);
}

/* y = V diag(d) V' x (tmp: n) */
PHF_LA_INLINE void phf_la_vdvt_mv_i(const int n, const double *v, const double *d, const double *x,
                                    double *y, double *tmp) {
    phf_la_xdyt_mv_i(n, v, d, v, x, y, tmp);
}

/* out = V diag(d) V' */
PHF_LA_INLINE void phf_la_vdvt_i(const int n, const double *v, const double *d, double *out) {
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += PHF_AT(v, n, i, k) * d[k] * PHF_AT(v, n, j, k);
            PHF_AT(out, n, i, j) = s;
            PHF_AT(out, n, j, i) = s;
        }
}

#endif /* PHFORCE_LINALG_H_INLINE */
