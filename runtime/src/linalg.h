/*
 * phforce runtime: small dense linear algebra for the general-n law (law_general.c). Private to
 * the runtime (and its C tests); not part of the public API in phforce.h.
 *
 * Matrices are n x n (n <= PHF_MAX_N), column-major (a[i + j * n] is row i, column j), the layout
 * of CasADi's outputs. Nothing allocates; every routine has a fixed operation count for a given n
 * (the eigensolver runs a fixed number of sweeps), so the law takes the same path on every call.
 */
#ifndef PHFORCE_LINALG_H
#define PHFORCE_LINALG_H

#ifdef __cplusplus
extern "C" {
#endif

/** Cholesky factor L (lower, upper part zeroed) of the SPD a; 0, or -1 if a is not SPD. */
int phf_la_chol(int n, const double *a, double *l);

/** Solve (L L') X = B in place for the n x nrhs column-major B. */
void phf_la_chol_solve(int n, const double *l, double *b, int nrhs);

/**
 * Eigendecomposition of the symmetric a by cyclic Jacobi rotations in round-robin order, exactly
 * `sweeps` sweeps (each pair (p, q) rotated once per sweep): a is overwritten (its diagonal
 * becomes the eigenvalues, lam),
 * v receives the orthogonal eigenvectors (a_in = V diag(lam) V'). Returns the relative
 * off-diagonal residual max_{p<q} |a_pq| / sqrt(a_pp a_qq) after the last sweep (+INFINITY when a
 * diagonal entry is <= 0 or not finite, i.e. a is not positive definite).
 */
double phf_la_jacobi(int n, double *a, double *v, double *lam, int sweeps);

/** c = op(a) op(b), op(x) = x or x' (ta, tb nonzero for the transpose); c must not alias. */
void phf_la_mm(int n, const double *a, int ta, const double *b, int tb, double *c);

/** y = op(a) x (ta nonzero for a'); y must not alias x. */
void phf_la_mv(int n, const double *a, int ta, const double *x, double *y);

/** V diag(d) V' for symmetric-function evaluation (out must not alias v). */
void phf_la_vdvt(int n, const double *v, const double *d, double *out);

/**
 * The solution X of T X + X T = G for T = V diag(s) V' (s > 0), in A's eigenbasis:
 * X = V [(V' G V)_ik / (s_i + s_k)] V' (the Sylvester identity of the method notes). tmp: n*n.
 */
void phf_la_sylvester(int n, const double *v, const double *s, const double *g, double *x,
                      double *tmp);

#ifdef __cplusplus
}
#endif

#endif /* PHFORCE_LINALG_H */
