/*
 * phforce runtime: the public C API (C99). This is the only header a servo loop includes.
 *
 * A generated robot (generated/<robot>/) provides `const phf_model *<robot>_model(void)`: the
 * robot's compiled control laws (emitted by CasADi) with their sizes and default parameters. The
 * runtime wraps a model in a controller object that holds the integral state sigma (eq 34) and
 * the force-rate estimator state (Appendix C), and steps it once per servo period.
 *
 * Memory: nothing is allocated by the runtime. The caller owns the controller object
 * (phf_controller_size() bytes, or a `phf_controller` variable) and a work buffer of
 * phf_work_size(model) bytes, aligned for double, that outlives the controller.
 *
 * Timing: phf_step() takes the same path on every call that returns PHF_OK.
 *
 * Units: SI. Vectors: q, qdot, tau have n entries; f, fdot, sigma have m entries; params has
 * model->n_params entries laid out as [kf, ks, kpi, ksigma, f*(m), s*(n - m)].
 */
#ifndef PHFORCE_H
#define PHFORCE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Largest supported number of joints, constrained directions and parameters. */
#define PHF_MAX_N 8
#define PHF_MAX_M 8
#define PHF_MAX_PARAMS (4 + PHF_MAX_N)

/** Integer type of CasADi's work arrays (the generated code is emitted with it). */
typedef long long int phf_int;

/** Signature of a function emitted by CasADi (arg/res pointer arrays, integer and real work). */
typedef int (*phf_casadi_fn)(const double **arg, double **res, phf_int *iw, double *w, int mem);

/** A generated robot: sizes, compiled laws and defaults. Filled by generated code; read-only. */
typedef struct {
    const char *name;          /**< robot name (the prefix of every generated symbol) */
    int n;                     /**< joints = task coordinates */
    int m;                     /**< constrained task coordinates r */
    int n_params;              /**< length of the parameter vector */
    /** law(q, qdot, f, fdot, sigma, params) -> (tau, sigma_dot): robust law, eqs 27-34. */
    phf_casadi_fn law;
    /** law_standard(q, qdot, f, params) -> tau: standard energy shaping, eq 16. */
    phf_casadi_fn law_standard;
    /** terms(q, qdot) -> (x, J, M, T, pi, C_skew, C_sym): the model, for checks. */
    phf_casadi_fn terms;
    size_t sz_arg, sz_res, sz_iw, sz_w; /**< work sizes: maxima over the three functions */
    const double *default_params; /**< the spec's gains and targets */
    double period_s;           /**< the spec's servo period */
    double fdot_cutoff_hz;     /**< the spec's low-pass cutoff of the secant force-rate estimate */
} phf_model;

/** Which law phf_step() runs. */
typedef enum { PHF_ROBUST = 0, PHF_STANDARD = 1 } phf_mode;

/** Status codes. Every function returns one; PHF_OK is 0, errors are negative. */
typedef enum {
    PHF_OK = 0,
    PHF_ERR_ARG = -1,       /**< a null pointer, a bad size or an unknown mode */
    PHF_ERR_WORK = -2,      /**< the work buffer is too small or misaligned */
    PHF_ERR_NONFINITE = -3, /**< a non-finite input (tau is set to 0, state is kept) */
    PHF_ERR_EVAL = -4       /**< the generated function reported an error */
} phf_status;

/** Controller state. Treat as opaque; the layout may change between versions. */
typedef struct {
    const phf_model *model;
    phf_mode mode;
    double params[PHF_MAX_PARAMS];
    double sigma[PHF_MAX_M];     /**< integral force state (eq 34) */
    double f_prev[PHF_MAX_M];    /**< force at the previous step (secant estimator) */
    double fdot[PHF_MAX_M];      /**< low-pass filtered force-rate estimate (eq 46) */
    double have_prev;            /**< 0 before the first step, 1 after */
    double cutoff_hz;            /**< low-pass cutoff of the force-rate estimate */
    const double **arg;          /**< work: CasADi argument pointers */
    double **res;                /**< work: CasADi result pointers */
    phf_int *iw;                 /**< work: CasADi integer work */
    double *w;                   /**< work: CasADi real work */
} phf_controller;

/** Size of phf_controller in bytes (for bindings that allocate it opaquely). */
size_t phf_controller_size(void);

/** Bytes of work buffer a controller for `model` needs (0 for a null model). */
size_t phf_work_size(const phf_model *model);

/**
 * Initialise `c` for `model` and `mode` with the model's default parameters, sigma = 0 and an
 * empty estimator. `work` (phf_work_size(model) bytes, double-aligned) must outlive `c`.
 */
int phf_init(phf_controller *c, const phf_model *model, phf_mode mode, void *work,
             size_t work_bytes);

/** Replace the parameter vector (model->n_params entries); rejects non-finite entries. */
int phf_set_params(phf_controller *c, const double *params);

/** Set the low-pass cutoff (Hz, > 0) of the secant force-rate estimate. */
int phf_set_fdot_cutoff(phf_controller *c, double cutoff_hz);

/** Reset sigma and the estimator state. */
int phf_reset(phf_controller *c);

/**
 * One servo step: estimate fdot with the low-pass filtered secant of Appendix C (eq 46), evaluate
 * the law at the current sigma, write the joint torque to `tau` (n), then integrate sigma over
 * `dt` (forward Euler, sigma += dt * sigma_dot; robust mode only).
 */
int phf_step(phf_controller *c, const double *q, const double *qdot, const double *f, double dt,
             double *tau);

/** Pure robust law (eqs 27-34): tau (n) and sigma_dot (m) for the given state; no side effects. */
int phf_law(phf_controller *c, const double *q, const double *qdot, const double *f,
            const double *fdot, const double *sigma, double *tau, double *sigma_dot);

/** Pure standard law (eq 16): tau (n); no side effects. */
int phf_law_standard(phf_controller *c, const double *q, const double *qdot, const double *f,
                     double *tau);

/**
 * Model terms for checks: x (n), J (n*n), M (n*n), T (n*n), pi (n), C_skew (n*n), C_sym (n*n);
 * matrices column-major (CasADi's layout). Any output pointer may be NULL.
 */
int phf_terms(phf_controller *c, const double *q, const double *qdot, double *x, double *J,
              double *M, double *T, double *pi, double *C_skew, double *C_sym);

/** The integral state sigma (m entries). */
const double *phf_sigma(const phf_controller *c);

/** The current force-rate estimate (m entries). */
const double *phf_fdot(const phf_controller *c);

#ifdef __cplusplus
}
#endif

#endif /* PHFORCE_H */
