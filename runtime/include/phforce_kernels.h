/*
 * phforce runtime: the general-n law (any non-redundant arm). ABI between generated code and the
 * runtime; a servo loop does not need this header (it uses phforce.h and <robot>_model()).
 *
 * For a robot derived with `[derive] law = "kernels"` (the default for n != 2) phforce emits only
 * compact CasADi kernels of the rigid-body model and its derivatives:
 *
 *   k0(q, c, s) -> (x, J, M, g)        task coordinates, J = dx/dq, mass matrix, gravity
 *   kda(q, c, s, u, GJ, GM) -> (dJ[u], dM[u], r)   forward directional derivatives along u, and
 *                                      the reverse-mode gradient r = grad_q(<GJ, J> + <GM, M>)
 *
 * with c = cos(q), s = sin(q) computed once by the runtime (the kernels call no trigonometry for
 * the joint angles; their derivatives along q are total, through c and s as well).
 *
 * and the runtime (law_general.c) does the matrix functions: Cholesky of M, W = M^-1 J', A = J W,
 * a cyclic Jacobi eigendecomposition A = V diag(l) V' with a fixed sweep count, T = V sqrt(l) V',
 * T^-1, and C(x, pi) w for w = kpi dU/dx' without forming dT/dq (Sylvester identity in A's
 * eigenbasis; see docs/design-general-n.md). The generated <robot>_model.c wraps these entry
 * points in functions with CasADi's signature, so phf_model and the controller are unchanged.
 *
 * Work: a wrapper uses its real work `w` as [kernels' work (sz_w doubles) | runtime scratch
 * (PHF_KERNELS_WORK doubles)]; the generated descriptor's sz_w covers both.
 *
 * Return codes of the entry points (nonzero = failure; phf_step then writes its safe torque):
 * PHF_KERNELS_OK, or one of PHF_KERNELS_E*.
 */
#ifndef PHFORCE_KERNELS_H
#define PHFORCE_KERNELS_H

#include "phforce.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Doubles of runtime scratch a kernels-path function needs after the kernels' own work. */
#define PHF_KERNELS_WORK 2048

/** Return codes of the phf_kernels_* entry points. */
#define PHF_KERNELS_OK 0
#define PHF_KERNELS_EKERNEL 1 /**< a CasADi kernel reported an error */
#define PHF_KERNELS_EMASS 2   /**< M(q) is not positive definite (or not finite) */
#define PHF_KERNELS_EJAC 3    /**< J(q) singular or nearly: A = J M^-1 J' not positive definite
                                   or cond(A) above the model's cond_A_max */
#define PHF_KERNELS_EEIG 4    /**< the eigensolver's relative off-diagonal residual above the
                                   model's tolerance (or not finite) */
#define PHF_KERNELS_EARG 5    /**< a required argument is NULL */

/* BEGIN RECORDS: generated from phforce/core/records.py by
 * `python -m phforce.core.records`; do not edit by hand. */

/** A kernels-path robot: filled by generated code; read-only. */
typedef struct {
    int n;                 /**< joints = task coordinates */
    int m;                 /**< constrained task coordinates r (the first m entries of x) */
    phf_casadi_fn k0;      /**< k0(q, cos q, sin q) -> (x, J, M, g) */
    phf_casadi_fn kda;     /**< kda(q, cos q, sin q, u, GJ, GM) -> (dJ[u], dM[u], grad) */
    size_t sz_w;           /**< real work of the kernels; the runtime scratch follows it */
    const double *damping; /**< B, n x n column-major */
    int jacobi_sweeps;     /**< fixed number of cyclic Jacobi sweeps */
    double jacobi_tol;     /**< largest accepted relative off-diagonal residual */
    double cond_A_max;     /**< largest accepted cond(A) = l_max / l_min (near-singular J) */
} phf_kernels;

/** The records above for phf_record_layout(): R(record) then F(record, field) for each
 * field, in order. */
#define PHF_KERNELS_RECORD_FIELDS(R, F) \
    R(phf_kernels) \
    F(phf_kernels, n) \
    F(phf_kernels, m) \
    F(phf_kernels, k0) \
    F(phf_kernels, kda) \
    F(phf_kernels, sz_w) \
    F(phf_kernels, damping) \
    F(phf_kernels, jacobi_sweeps) \
    F(phf_kernels, jacobi_tol) \
    F(phf_kernels, cond_A_max)

/* END RECORDS */

/** Robust law, signature of phf_model.law: (q, qdot, f, fdot, sigma, params) -> (tau, sdot). */
PHF_API int phf_kernels_law(const phf_kernels *k, const double **arg, double **res, phf_int *iw, double *w);

/** Standard law, signature of phf_model.law_standard: (q, qdot, f, params) -> tau. */
PHF_API int phf_kernels_law_standard(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                             double *w);

/** Terms, signature of phf_model.terms: (q, qdot) -> (x, J, M, T, pi, C_skew, C_sym). */
PHF_API int phf_kernels_terms(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                      double *w);

/**
 * Closed-loop energy, signature of phf_model.energy (derive/monitor.py):
 * (q, qdot, f, sigma, params, k_hat, d_hat) -> (Jcl, parts (3), y (n)).
 */
PHF_API int phf_kernels_energy(const phf_kernels *k, const double **arg, double **res, phf_int *iw,
                       double *w);

/**
 * The eigensolver's relative off-diagonal residual at q (for the off-line convergence check):
 * writes it to *residual; returns a PHF_KERNELS_* code (EEIG is not raised here).
 */
PHF_API int phf_kernels_residual(const phf_kernels *k, const double *q, phf_int *iw, double *w,
                         double *residual);

#ifdef __cplusplus
}
#endif

#endif /* PHFORCE_KERNELS_H */
