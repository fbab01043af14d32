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
 * Timing: phf_step() takes the same path on every call that returns PHF_OK or a positive
 * PHF_LIMIT_* combination (the limits are applied with comparisons, not with extra work), with
 * one exception on kernels-path models in the robust mode: its eigensolver is warm-started
 * from the previous step's eigenvectors (a fixed PHF_WARM_SWEEPS sweeps) and runs the cold
 * fixed-sweep solve as well where the warm result's residual is above PHF_WARM_TOL (and on the
 * first step, after phf_reset() and after a fault): at most one extra solve per call
 * (phf_model.step_factor, phforce_kernels_law.h).
 *
 * Safety: phf_step() never writes a non-finite torque. Every call checks its inputs and the
 * robot's conditioning against the limits of the model (the spec's [safety] table, phf_limits)
 * and returns one status code:
 *   PHF_OK (0)               the law's torque, within every limit;
 *   > 0, PHF_LIMIT_* flags   the law's torque with a limit applied (OR-ed flags):
 *       PHF_LIMIT_TAU        the whole torque vector scaled by alpha = min_i tau_max[i] / |tau_i|
 *                            (< 1) into |tau_i| <= tau_max[i], keeping the law's direction;
 *       PHF_LIMIT_RATE       rate-limited to |tau_i - tau_prev_i| <= tau_rate_max[i] dt (optional:
 *                            off, +INFINITY, by default; a lag the torque bound's argument in
 *                            docs/safety-limits.md does not cover);
 *       PHF_LIMIT_SIGMA      the integral state hit its anti-windup box |sigma_i| <= sigma_max[i];
 *       (anti-windup: on a scaled step sigma is integrated at the same scale, sigma += alpha dt
 *       sigma_dot, keeping eq 37's z-sigma coupling; on a rate-limited step not at all);
 *   < 0, a fault             the SAFE TORQUE was written instead of the law's:
 *       PHF_ERR_NONFINITE    a non-finite q, qdot or f, or dt not finite and > 0;
 *       PHF_ERR_FORCE_RANGE  |f_i| > force_range[i] (beyond the sensor's range);
 *       PHF_ERR_SINGULAR     cond_2(J(q)) > cond_J_max (J near singular), or J not finite;
 *       PHF_ERR_EVAL         the generated law failed or returned a non-finite value;
 *       PHF_ERR_ARG          a null pointer (tau = 0 when tau and c are valid).
 * The safe torque is damping injection only, tau_i = -D_i qdot_i with D = limits.damping
 * (diagonal, >= 0; the spec's [safety] safe_damping, default diag(B)), 0 for a joint whose qdot_i
 * is not finite, clamped to |tau_i| <= tau_max[i]. Each joint's torque opposes its own velocity,
 * so the safe torque only removes energy (the loop stays passive). It is not rate-limited: a
 * fault drops the torque at once. After a fault sigma is kept as it was (not integrated), the
 * force-rate estimator restarts (fdot = 0, no previous sample; Broyden's S and the gradient's
 * eta are kept while finite: a diverged, non-finite S or eta goes back to its configuration's
 * initial state, as phf_estimator_reset() does) and the rate limit (where one is set) of the
 * next step starts from the safe torque. After phf_init() and phf_reset() the previous torque
 * is 0.
 *
 * Passivity monitor: phf_energy() evaluates the generated closed-loop energy Jcl (eq 38, online
 * form: see <robot>_energy in derive/monitor.py and phf_monitor below) and phf_monitor_update()
 * flags a step whose increase of Jcl exceeds the discrete-time bound.
 *
 * Units: SI. Vectors: q, qdot, tau have n entries; f, fdot, sigma have m entries; params has
 * model->n_params entries laid out as [kf, ks, kpi, ksigma, f*(m), s*(n - m), w(n - m)]: the
 * spring of free coordinate i (eq 26) is ks w_i (w weights positions against rotations).
 */
#ifndef PHFORCE_H
#define PHFORCE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/**
 * PHF_API marks the public functions: the runtime and the generated code are compiled with
 * -fvisibility=hidden, so a shared library exports these and its <robot>_* entry points only.
 */
#if defined(__GNUC__) || defined(__clang__)
#define PHF_API __attribute__((visibility("default")))
#else
#define PHF_API
#endif

/**
 * Version of the binary interface between generated code and this runtime: the layout of
 * phf_model and of the structs it points to. Generated code stores the value it was emitted for in
 * phf_model.abi_version (its first field); phf_init() and phf_monitor_init() refuse a model with
 * another value (PHF_ERR_ABI) and phf_work_size() returns 0 for it: regenerate that robot's C.
 * A change of the calling convention of a phf_model function (the arguments phf_step() passes
 * to it) also changes the version: 3 passes step_factor its warm-start bases (arg[1], res[3]).
 */
#define PHF_ABI_VERSION 3

/** Largest supported number of joints, constrained directions and parameters. */
#define PHF_MAX_N 8
#define PHF_MAX_M 8
#define PHF_MAX_PARAMS (4 + 2 * PHF_MAX_N)

/** Integer type of CasADi's work arrays (the generated code is emitted with it). */
typedef long long int phf_int;

/** Signature of a function emitted by CasADi (arg/res pointer arrays, integer and real work). */
typedef int (*phf_casadi_fn)(const double **arg, double **res, phf_int *iw, double *w, int mem);

/*
 * Force-rate estimator types (Appendix C; the functions are declared in "Force-rate
 * estimators" below). The kind and the defaults come before the records, which use them.
 */
/** Which estimator (phforce/core/estimator_kinds.py: the same names, values and defaults). */
typedef enum {
    PHF_EST_SECANT = 0,   /**< eq 46: (f - f_prev) / dt through a first-order low-pass */
    PHF_EST_BROYDEN = 1,  /**< eq 47: rank-one stiffness update, fdot = S rdot */
    PHF_EST_GRADIENT = 2  /**< eq 48: normalised gradient descent on a cubic model */
} phf_estimator_kind;

/** Defaults of the estimator parameters: the fallback settings of a model without its own
 * (phf_model.estimator NULL) and the spec loader's defaults of `[servo] fdot_*` (the same
 * values; tests/test_estimator_kinds.py checks that they agree): the paper's Broyden gain (eq 47),
 * regularisation lengths sized for 0.05 N force noise at a 4 ms period, a normalised gradient
 * step well inside its stable range (0, 2). */
#define PHF_DEFAULT_FDOT_GAMMA 0.2
#define PHF_DEFAULT_FDOT_DR_REG 3e-3
#define PHF_DEFAULT_FDOT_K_ETA 0.05
#define PHF_DEFAULT_FDOT_W_REG 3e-3

/* BEGIN RECORDS: generated from phforce/core/records.py by
 * `python -m phforce.core.records`; do not edit by hand. */

/**
 * Safety limits applied inside phf_step() (see "Safety" above). The generated model carries the
 * spec's [safety] values; phf_set_limits() replaces them. +INFINITY disables a limit (not D).
 */
typedef struct {
    double cond_J_max;              /**< bound on the 2-norm condition number of J (> 1) */
    double force_range[PHF_MAX_M];  /**< |f_i| <= force_range[i], N (> 0): the sensor's range */
    double sigma_max[PHF_MAX_M];    /**< anti-windup box |sigma_i| <= sigma_max[i], N (> 0) */
    double tau_max[PHF_MAX_N];      /**< |tau_i| <= tau_max[i] (vector scaled), N m (> 0) */
    double tau_rate_max[PHF_MAX_N]; /**< |tau_i - tau_prev_i| <= tau_rate_max[i] dt, N m/s (> 0) */
    double damping[PHF_MAX_N];      /**< D of the safe torque -D qdot, N m s/rad (finite, >= 0) */
} phf_limits;

/** Defaults of the passivity monitor (the spec's [monitor] table). */
typedef struct {
    double k_hat[PHF_MAX_M]; /**< environment stiffness estimate in the online Jcl, N/m (> 0) */
    double d_hat[PHF_MAX_M]; /**< calibration-offset estimate in the online Jcl, N */
    double tol_abs;          /**< absolute tolerance of the per-step increase bound, J (>= 0) */
    double tol_rel;          /**< tolerance relative to |Jcl| of the previous step (>= 0) */
} phf_monitor_config;

/** Estimator settings (all used kinds' fields must be valid; see phf_estimator_init). */
typedef struct {
    phf_estimator_kind kind;      /**< which estimator */
    int m;                        /**< constrained directions (1..PHF_MAX_M) */
    double cutoff_hz;             /**< secant: low-pass cutoff, Hz (> 0) */
    double gamma;                 /**< Broyden: gain, 0 < gamma <= 1 */
    double dr_reg;                /**< Broyden: denominator dr'dr + dr_reg^2, m (> 0) */
    double stiffness0[PHF_MAX_M]; /**< Broyden: initial diagonal of S, N/m */
    double k_eta;                 /**< gradient: normalised step, 0 < k_eta < 2 (stability) */
    double w_reg;                 /**< gradient: denominator |W|^2 + w_reg^2, m (> 0) */
    double eta0[3 * PHF_MAX_M];   /**< gradient: initial cubic coefficients per direction */
} phf_estimator_config;

/** Estimator state. Treat as opaque. */
typedef struct {
    phf_estimator_config config;     /**< the settings it was initialised with */
    double f_prev[PHF_MAX_M];        /**< the previous sample's force */
    double r_prev[PHF_MAX_M];        /**< the previous sample's r */
    double fdot[PHF_MAX_M];          /**< the last estimate */
    double S[PHF_MAX_M * PHF_MAX_M]; /**< Broyden: stiffness estimate (row-major m x m) */
    double eta[3 * PHF_MAX_M];       /**< gradient: cubic coefficients, 3 per direction */
    double have_prev;                /**< 0 before the first update, 1 after */
} phf_estimator;

/** A generated robot: sizes, compiled laws and defaults. Filled by generated code; read-only. */
typedef struct {
    int abi_version;                   /**< PHF_ABI_VERSION of the runtime it was emitted for */
    const char *name;                  /**< robot name (the prefix of every generated symbol) */
    int n;                             /**< joints = task coordinates */
    int m;                             /**< constrained task coordinates r */
    int n_params;                      /**< length of the parameter vector */
    /** law(q, qdot, f, fdot, sigma, params) -> (tau, sigma_dot): robust law, eqs 27-34. */
    phf_casadi_fn law;
    /** law_standard(q, qdot, f, params) -> tau: standard energy shaping, eq 16. */
    phf_casadi_fn law_standard;
    /** terms(q, qdot) -> (x, J, M, T, pi, C_skew, C_sym): the model, for checks. */
    phf_casadi_fn terms;
    size_t sz_arg;                     /**< work size: argument pointers (max over functions) */
    size_t sz_res;                     /**< work size: result pointers (max over functions) */
    size_t sz_iw;                      /**< work size: integer work (max over functions) */
    size_t sz_w;                       /**< work size: real work (max over functions) */
    const double *default_params;      /**< the spec's gains and targets */
    double period_s;                   /**< the spec's servo period */
    double fdot_cutoff_hz;             /**< the spec's secant force-rate low-pass cutoff, Hz */
    /**
     * jacobian(q) -> (J (n*n, column-major), x (n)): the task Jacobian, for the conditioning check,
     * and the task coordinates x = [r; s] (the estimators' r = x[:m], rdot = (J qdot)[:m]).
     */
    phf_casadi_fn jacobian;
    /** energy(q, qdot, f, sigma, params, k_hat, d_hat) -> (Jcl, parts (3), y (n)): monitor. */
    phf_casadi_fn energy;
    const phf_limits *limits;          /**< the spec's [safety] limits */
    const phf_monitor_config *monitor; /**< the spec's [monitor] defaults */
    /**
     * The spec's force-rate estimator ([servo] fdot_estimator and its parameters; m = this m).
     * NULL: the secant with fdot_cutoff_hz (phf_init fills the other fields with defaults).
     */
    const phf_estimator_config *estimator;
    /**
     * Optional (NULL: phf_step() evaluates jacobian, computes the conditioning bound and then calls
     * law): phf_step()'s robust law in two stages that share one evaluation and factorisation of
     * the model at q (kernels-path models, phforce_kernels_law.h). step_factor(q, basis0) -> (J
     * (n*n, column-major), x (n), cond (1), basis) writes what jacobian writes and the same bound
     * on cond_2(J) that phf_step() computes otherwise (bit-identical where the compiler fuses no
     * multiply-adds, as under -std=c99, when basis0 is NULL), keeps the factors in the work and
     * returns PHF_FACTOR_*. basis0 (2 n^2 doubles, or NULL for the cold solve) is the previous
     * call's basis: the eigenvectors of A = J M^-1 J' and of J'J there, from which the eigensolver
     * is warm-started (PHF_WARM_SWEEPS sweeps; the cold fixed-sweep solve where that leaves a
     * residual above PHF_WARM_TOL: phforce_kernels_law.h); basis (2 n^2 + 1 doubles, or NULL) gets
     * this call's, then 1.0 where the warm result was kept, 0.0 where the cold solve ran; both may
     * be the same buffer. A warm-started bound and law agree with the cold ones to rounding, not
     * bit for bit.
     */
    phf_casadi_fn step_factor;
    /**
     * law's signature and result, finished from step_factor's factors: call it only right after a
     * PHF_FACTOR_READY step_factor at the same q, with the same work and nothing evaluated in
     * between (NULL with step_factor).
     */
    phf_casadi_fn step_law;
    /**
     * tool(q) -> (p (3), R (9, column-major), Jg (6*n, column-major), g_tool (3)): the end-effector
     * frame's origin p and orientation R in the task frame, its geometric Jacobian [v; omega] = Jg
     * qdot (task frame) and the spec's gravity vector in the end-effector frame (derive/wrench.py),
     * for phf_wrench_force().
     */
    phf_casadi_fn tool;
} phf_model;

/**
 * Where a wrist force/torque sensor sits on the tool link (the end-effector frame, ee_frame): its
 * origin and axes in the end-effector frame. Fixed; set once with phf_set_sensor_mount().
 */
typedef struct {
    double position[3]; /**< sensor origin in the end-effector frame, m */
    double rotation[9]; /**< sensor axes in the end-effector frame (3 x 3 column-major, det +1) */
} phf_sensor_mount;

/**
 * What the sensor carries beyond its measuring plane (the tool), in the sensor frame, and its bias:
 * set once with phf_set_payload() (phforce.reference.payload identifies them from static poses).
 */
typedef struct {
    double mass;           /**< payload mass, kg (>= 0) */
    double com[3];         /**< payload centre of mass in the sensor frame, m */
    double bias_force[3];  /**< the sensor's force reading with no load, N (sensor frame) */
    double bias_torque[3]; /**< the sensor's torque reading with no load, N m (sensor frame) */
} phf_payload;

/**
 * State of the runtime passivity monitor (phf_monitor_init(), phf_monitor_update(): see "Runtime
 * passivity monitor" below).
 */
typedef struct {
    phf_monitor_config config;  /**< k_hat, d_hat, tolerances (from the model; may be edited) */
    double jcl;                 /**< Jcl at the last update */
    double parts[3];            /**< its terms: 1/2 z.z, U, 1/(2 ksigma) |sigma - d_hat|^2 */
    double increase;            /**< Jcl - Jcl_prev at the last update (0 on the first) */
    double bound;               /**< the bound it was compared with */
    double worst_excess;        /**< largest increase - bound over the flagged updates */
    unsigned long updates;      /**< updates since init */
    unsigned long flagged;      /**< updates that returned PHF_MONITOR_FLAG */
    double y[PHF_MAX_N];        /**< passive output J^-1 T z at the last update */
    double tau_prev[PHF_MAX_N]; /**< tau at the last update */
    double have_prev;           /**< 0 before the first update, 1 after */
} phf_monitor;

/** The records above for phf_record_layout(): R(record) then F(record, field) for each
 * field, in order. */
#define PHF_RECORD_FIELDS(R, F) \
    R(phf_limits) \
    F(phf_limits, cond_J_max) \
    F(phf_limits, force_range) \
    F(phf_limits, sigma_max) \
    F(phf_limits, tau_max) \
    F(phf_limits, tau_rate_max) \
    F(phf_limits, damping) \
    R(phf_monitor_config) \
    F(phf_monitor_config, k_hat) \
    F(phf_monitor_config, d_hat) \
    F(phf_monitor_config, tol_abs) \
    F(phf_monitor_config, tol_rel) \
    R(phf_estimator_config) \
    F(phf_estimator_config, kind) \
    F(phf_estimator_config, m) \
    F(phf_estimator_config, cutoff_hz) \
    F(phf_estimator_config, gamma) \
    F(phf_estimator_config, dr_reg) \
    F(phf_estimator_config, stiffness0) \
    F(phf_estimator_config, k_eta) \
    F(phf_estimator_config, w_reg) \
    F(phf_estimator_config, eta0) \
    R(phf_estimator) \
    F(phf_estimator, config) \
    F(phf_estimator, f_prev) \
    F(phf_estimator, r_prev) \
    F(phf_estimator, fdot) \
    F(phf_estimator, S) \
    F(phf_estimator, eta) \
    F(phf_estimator, have_prev) \
    R(phf_model) \
    F(phf_model, abi_version) \
    F(phf_model, name) \
    F(phf_model, n) \
    F(phf_model, m) \
    F(phf_model, n_params) \
    F(phf_model, law) \
    F(phf_model, law_standard) \
    F(phf_model, terms) \
    F(phf_model, sz_arg) \
    F(phf_model, sz_res) \
    F(phf_model, sz_iw) \
    F(phf_model, sz_w) \
    F(phf_model, default_params) \
    F(phf_model, period_s) \
    F(phf_model, fdot_cutoff_hz) \
    F(phf_model, jacobian) \
    F(phf_model, energy) \
    F(phf_model, limits) \
    F(phf_model, monitor) \
    F(phf_model, estimator) \
    F(phf_model, step_factor) \
    F(phf_model, step_law) \
    F(phf_model, tool) \
    R(phf_sensor_mount) \
    F(phf_sensor_mount, position) \
    F(phf_sensor_mount, rotation) \
    R(phf_payload) \
    F(phf_payload, mass) \
    F(phf_payload, com) \
    F(phf_payload, bias_force) \
    F(phf_payload, bias_torque) \
    R(phf_monitor) \
    F(phf_monitor, config) \
    F(phf_monitor, jcl) \
    F(phf_monitor, parts) \
    F(phf_monitor, increase) \
    F(phf_monitor, bound) \
    F(phf_monitor, worst_excess) \
    F(phf_monitor, updates) \
    F(phf_monitor, flagged) \
    F(phf_monitor, y) \
    F(phf_monitor, tau_prev) \
    F(phf_monitor, have_prev)

/* END RECORDS */

/** Return values of phf_model.step_factor. */
#define PHF_FACTOR_READY 0  /**< J, x and cond written; step_law may follow */
#define PHF_FACTOR_NO_LAW 1 /**< J, x and cond written, but the robust law is undefined at q */
#define PHF_FACTOR_FAILED 2 /**< nothing valid written (a kernel failed, or a NULL argument) */

/** Which law phf_step() runs. */
typedef enum { PHF_ROBUST = 0, PHF_STANDARD = 1 } phf_mode;

/**
 * Status codes. Every function returns one; PHF_OK is 0, errors (faults) are negative. Positive
 * values are flags, OR-ed: phf_step()'s PHF_LIMIT_* (the law's torque with a limit applied) and
 * phf_monitor_update()'s PHF_MONITOR_FLAG. See "Safety" above for phf_step()'s safe torque.
 */
typedef enum {
    PHF_OK = 0,
    PHF_LIMIT_TAU = 1,        /**< step: torque vector scaled into tau_max */
    PHF_LIMIT_RATE = 2,       /**< step: torque rate-limited to tau_rate_max */
    PHF_LIMIT_SIGMA = 4,      /**< step: sigma clamped to its anti-windup box sigma_max */
    PHF_MONITOR_FLAG = 8,     /**< monitor: Jcl rose by more than the discrete-time bound */
    PHF_ERR_ARG = -1,         /**< a null pointer, a bad size, a bad limit or an unknown mode */
    PHF_ERR_WORK = -2,        /**< the work buffer is too small or misaligned */
    PHF_ERR_NONFINITE = -3,   /**< a non-finite input (step: safe torque, sigma kept) */
    PHF_ERR_EVAL = -4,        /**< the generated function failed or gave a non-finite value */
    PHF_ERR_FORCE_RANGE = -5, /**< step: |f_i| > force_range[i] (safe torque, sigma kept) */
    PHF_ERR_SINGULAR = -6,    /**< step: cond_2(J) > cond_J_max or J not finite (safe torque) */
    PHF_ERR_ABI = -7          /**< init: the model's abi_version is not PHF_ABI_VERSION */
} phf_status;

/**
 * The name of a status code ("PHF_OK", "PHF_ERR_SINGULAR", ...), or of an OR of the positive flags
 * ("PHF_LIMIT_TAU|PHF_LIMIT_RATE"); "PHF_UNKNOWN_STATUS" for any other value. A pointer to static
 * storage (never NULL, never to be freed); no allocation.
 */
PHF_API const char *phf_status_str(int status);

/** Controller state. Treat as opaque; the layout may change between versions. */
typedef struct {
    const phf_model *model;
    phf_mode mode;
    double params[PHF_MAX_PARAMS];
    double sigma[PHF_MAX_M];     /**< integral force state (eq 34) */
    phf_estimator est;           /**< the force-rate estimator (Appendix C, eqs 46-48) */
    phf_limits limits;           /**< the limits phf_step() applies */
    double tau_prev[PHF_MAX_N];  /**< torque written by the previous step (rate limit) */
    double sigma_sample[PHF_MAX_M]; /**< sigma at the last step's sample (before integration) */
    double cond_J;               /**< cond_2(J) at the last step's q (0 before the first) */
    phf_sensor_mount sensor;     /**< the wrist sensor's pose on the tool (phf_step_wrench) */
    phf_payload payload;         /**< the payload and bias it compensates (phf_step_wrench) */
    /** phf_step's eigenbases for step_factor's warm start ([V, U], then the kept flag) */
    double eig_basis[2 * PHF_MAX_N * PHF_MAX_N + 1];
    int eig_have_basis;          /**< 1 when eig_basis is from the previous step (0 after a
                                      fault, phf_init() and phf_reset(): the next step is cold) */
    long long eig_warm_steps;    /**< steps whose warm-started eigensolver result was kept */
    const double **arg;          /**< work: CasADi argument pointers */
    double **res;                /**< work: CasADi result pointers */
    phf_int *iw;                 /**< work: CasADi integer work */
    double *w;                   /**< work: CasADi real work */
} phf_controller;

/** Size of phf_controller in bytes (for bindings that allocate it opaquely). */
PHF_API size_t phf_controller_size(void);

/** Bytes of work buffer a controller for `model` needs (0 for a null model or one whose
 * abi_version is not PHF_ABI_VERSION). */
PHF_API size_t phf_work_size(const phf_model *model);

/**
 * Initialise `c` for `model` and `mode` with the model's default parameters, sigma = 0 and an
 * empty estimator. `work` (phf_work_size(model) bytes, double-aligned) must outlive `c`.
 * PHF_ERR_ABI when model->abi_version is not PHF_ABI_VERSION (checked before any other field).
 * On a failure (PHF_ERR_ABI, PHF_ERR_ARG, PHF_ERR_WORK) `c` is left with no model: every later
 * call on it returns PHF_ERR_ARG (phf_step() writes nothing to tau: without a model n is
 * unknown), the accessors return NULL and phf_cond_J() 0, until an init succeeds.
 */
PHF_API int phf_init(phf_controller *c, const phf_model *model, phf_mode mode, void *work,
             size_t work_bytes);

/**
 * Replace the parameter vector (model->n_params entries): PHF_ERR_NONFINITE for a non-finite
 * entry, PHF_ERR_ARG for kf < 0, kpi <= 0 or ksigma < 0 (and then nothing changes).
 */
PHF_API int phf_set_params(phf_controller *c, const double *params);

/**
 * Set the low-pass cutoff (Hz, > 0) of the secant force-rate estimate (the estimator's
 * cutoff_hz; its state is kept).
 */
PHF_API int phf_set_fdot_cutoff(phf_controller *c, double cutoff_hz);

/**
 * Replace the force-rate estimator (any kind; cfg->m must equal the model's m). Validated as
 * phf_estimator_init does, and k_eta must lie in (0, 2), the normalised gradient step's stable
 * range (PHF_ERR_ARG, and then nothing changes); the estimator restarts from cfg's initial state
 * (S = diag(stiffness0), eta = eta0, no previous sample).
 */
PHF_API int phf_set_estimator(phf_controller *c, const phf_estimator_config *cfg);

/** The controller's estimator (config, S, eta, the last estimate); NULL for a null controller
 * or one without a model (a failed init). */
PHF_API const phf_estimator *phf_get_estimator(const phf_controller *c);

/**
 * Replace the limits phf_step() applies (validated: see phf_limits; PHF_ERR_ARG when one is out
 * of range or NaN, and then nothing changes).
 */
PHF_API int phf_set_limits(phf_controller *c, const phf_limits *limits);

/** The limits phf_step() applies (NULL for a null controller or one without a model). */
PHF_API const phf_limits *phf_get_limits(const phf_controller *c);

/** Reset sigma, the estimator (to its configuration's initial state) and the previous torque. */
PHF_API int phf_reset(phf_controller *c);

/**
 * One servo step: check the inputs and cond_2(J(q)) against the limits, estimate fdot with the
 * controller's estimator (Appendix C: the low-pass filtered secant of eq 46 by default, or
 * Broyden, eq 47, or gradient descent, eq 48, fed r = x(q)[:m] and rdot = (J(q) qdot)[:m] from
 * the model's jacobian function), evaluate the law at the current sigma, apply the torque bound
 * (the vector scaled) and the optional torque-rate limit, write the joint torque to `tau` (n),
 * then integrate sigma over `dt` (forward Euler, sigma += alpha dt sigma_dot, robust mode only;
 * alpha the torque bound's scale, 0 when the torque was rate-limited) and clamp it to its
 * anti-windup box. Returns PHF_OK, PHF_LIMIT_* flags or a fault with
 * the safe torque (see "Safety" above); `tau` is always finite.
 */
PHF_API int phf_step(phf_controller *c, const double *q, const double *qdot, const double *f, double dt,
             double *tau);

/* ---------------------------------------------------------------------------------------------
 * Wrist force/torque sensor. A sensor between the arm's last link and the tool measures the
 * wrench (force, torque about its origin) that the arm side exerts on the tool side, in the
 * sensor frame: the environment's reaction, plus the tool's weight (and inertia), plus a bias.
 * phf_wrench_force() compensates the bias and the payload's weight and maps the wrench to the
 * force f conjugate to the constrained task coordinates r (eqs 12-13), with the sign of the
 * MuJoCo plant's f (phforce/sim/plant.py): at rest f = dV/dr, the force the arm applies to the
 * environment (f = +k (r - L0) for a stretched spring).
 * ------------------------------------------------------------------------------------------- */

/**
 * Set the sensor's pose on the tool link (see phf_sensor_mount). PHF_ERR_ARG (nothing changes)
 * for a non-finite entry or a rotation that is not orthonormal with det +1 to 1e-9 (entries of
 * R'R - I and det R - 1). After phf_init() the mount is the identity (the sensor frame is the
 * end-effector frame).
 */
PHF_API int phf_set_sensor_mount(phf_controller *c, const phf_sensor_mount *mount);

/**
 * Set the payload and bias (see phf_payload). PHF_ERR_ARG (nothing changes) for a non-finite
 * entry or a negative mass. After phf_init() the payload is zero (mass 0, no bias); phf_reset()
 * keeps the mount and the payload.
 */
PHF_API int phf_set_payload(phf_controller *c, const phf_payload *payload);

/** The controller's sensor mount and payload (NULL for a null controller). */
PHF_API const phf_sensor_mount *phf_get_sensor_mount(const phf_controller *c);
PHF_API const phf_payload *phf_get_payload(const phf_controller *c);

/**
 * The force f (m) from a sensor wrench (force, torque: 3 each, sensor frame, about the sensor
 * origin) at joint angles q. With g_s = R_s' g_tool the gravity vector in the sensor frame
 * (R_s = mount rotation, g_tool from the model's tool kernel):
 *   compensated:  F_c = force - bias_force - F_p,  tau_c = torque - bias_torque - com x F_p,
 *                 F_p = -mass g_s (the reading the payload's weight causes at rest);
 *   at the tool origin, task frame (p_s = mount position, R = tool orientation):
 *                 F = R R_s F_c,  tau = R (R_s tau_c + p_s x (R_s F_c));
 *   generalized:  J' f_x = Jg' [F; tau]  (f_x = J^-T Jg' w, Gaussian elimination with partial
 *                 pivoting), f = f_x[:m]  (polar/spherical: the force along the distance;
 *                 cartesian/pose: the force components; torques for rotation coordinates).
 * J is the task Jacobian (the model's jacobian function), Jg the tool's geometric Jacobian.
 * wrench (6, may be NULL) receives [F; tau], the compensated wrench at the tool origin in the
 * task frame. Pure (the controller's mount, payload and work only). Returns PHF_OK,
 * PHF_ERR_ARG (a null pointer, a model without a tool function), PHF_ERR_NONFINITE (q or the
 * wrench), PHF_ERR_EVAL (a kernel failed or wrote a non-finite value) or PHF_ERR_SINGULAR (J
 * singular: a zero pivot); f is then not to be used.
 */
PHF_API int phf_wrench_force(phf_controller *c, const double *q, const double *force,
                     const double *torque, double *f, double *wrench);

/**
 * phf_step() fed with the force f of phf_wrench_force(q, force, torque). A failure of the
 * mapping is a fault like phf_step()'s, with the same safe torque and its status
 * (PHF_ERR_NONFINITE for a non-finite wrench, PHF_ERR_EVAL or PHF_ERR_SINGULAR as above,
 * PHF_ERR_ARG for a null pointer or a model without a tool function: tau = 0 when tau and c
 * are valid). f_out (m, may be NULL) receives the force the step used (not written after a
 * fault of the mapping). The mapping evaluates the model's jacobian kernel, and phf_step()
 * evaluates it (or step_factor) once more: the same work on every call.
 */
PHF_API int phf_step_wrench(phf_controller *c, const double *q, const double *qdot, const double *force,
                    const double *torque, double dt, double *tau, double *f_out);

/*
 * The pure entry points below (phf_law, phf_law_standard, phf_terms, phf_energy) return
 * PHF_ERR_NONFINITE for a non-finite input and PHF_ERR_EVAL when the generated function fails or
 * writes a non-finite output (the outputs are then not to be used).
 */

/** Pure robust law (eqs 27-34): tau (n) and sigma_dot (m) for the given state; no side effects. */
PHF_API int phf_law(phf_controller *c, const double *q, const double *qdot, const double *f,
            const double *fdot, const double *sigma, double *tau, double *sigma_dot);

/** Pure standard law (eq 16): tau (n); no side effects. */
PHF_API int phf_law_standard(phf_controller *c, const double *q, const double *qdot, const double *f,
                     double *tau);

/**
 * Model terms for checks: x (n), J (n*n), M (n*n), T (n*n), pi (n), C_skew (n*n), C_sym (n*n);
 * matrices column-major (CasADi's layout). Any output pointer may be NULL.
 */
PHF_API int phf_terms(phf_controller *c, const double *q, const double *qdot, double *x, double *J,
              double *M, double *T, double *pi, double *C_skew, double *C_sym);

/** The integral state sigma (m entries); NULL for a null controller or one without a model. */
PHF_API const double *phf_sigma(const phf_controller *c);

/** The current force-rate estimate (m entries); NULL for a null controller or one without a
 * model. */
PHF_API const double *phf_fdot(const phf_controller *c);

/** cond_2(J) at the last phf_step()'s q (0 before the first step; +INFINITY when singular).
 * n <= 2 in closed form; n > 2 an upper bound by a fixed-sweep Jacobi eigensolver on J'J and
 * Weyl's inequality, equal to cond_2(J) to the rounding of J'J (relative eps cond_2(J)^2). */
PHF_API double phf_cond_J(const phf_controller *c);

/** How many phf_step() calls since phf_init() or phf_reset() kept the warm-started eigensolver's
 * result (kernels-path models in the robust mode: phf_model.step_factor); the others ran the
 * cold fixed-sweep solve (the first step, the step after a fault, a warm residual above
 * PHF_WARM_TOL) or have no eigensolver. 0 for a null controller. */
PHF_API long long phf_eig_warm_steps(const phf_controller *c);

/**
 * Closed-loop energy, online form (eq 38): Jcl = 1/2 z.z + U + 1/(2 ksigma) |sigma - d_hat|^2,
 * with U = sum_i K/(2 k_hat_i) (f_i - f*_i)^2 + 1/2 ks |s - s*|^2 (exact for a linear environment
 * f = k (r - L0) with k_hat = k), z = pi + kpi dU/dx' (eq 27). parts (3, may be NULL) = the three
 * terms; y (n, may be NULL) = J^-1 T z, the passive output (a torque perturbation dtau adds
 * y'dtau to dJcl/dt). Pure: uses the controller's parameters and work buffer only.
 */
PHF_API int phf_energy(phf_controller *c, const double *q, const double *qdot, const double *f,
               const double *sigma, const double *k_hat, const double *d_hat, double *jcl,
               double *parts, double *y);

/**
 * Runtime passivity monitor. Call phf_monitor_update() once per period right after phf_step(),
 * with the same q, qdot, f and the tau that phf_step() wrote; it evaluates Jcl at that sample
 * (with the sigma the step used) and compares its increase since the previous update with the
 * discrete-time bound
 *     bound = tol_abs + tol_rel |Jcl_prev| + dt max(|y_prev|, |y|) |tau - tau_prev|
 * (2-norms). The last term bounds, to first order, the energy a zero-order hold injects: over a
 * period the held torque differs from the continuous-time law by up to |tau - tau_prev|, and a
 * torque perturbation enters dJcl/dt through y (continuous time, dJcl/dt <= 0, eq 39). It is not
 * a proof: the force-rate estimate (Assumption 2), k_hat, d_hat and a nonlinear environment are
 * covered by the tolerances only, and an external push does raise Jcl (and is flagged).
 */

/** Initialise a monitor with the model's [monitor] defaults (PHF_ERR_ABI as phf_init). */
PHF_API int phf_monitor_init(phf_monitor *mon, const phf_model *model);

/**
 * One monitor update (see phf_monitor): PHF_OK, PHF_MONITOR_FLAG when Jcl rose by more than the
 * bound, or an error (non-finite input or energy: the monitor restarts at the next update).
 */
PHF_API int phf_monitor_update(phf_monitor *mon, phf_controller *c, const double *q, const double *qdot,
                       const double *f, const double *tau, double dt);

/* ---------------------------------------------------------------------------------------------
 * Force-rate estimators (Appendix C). Each estimates fdot (m entries) from the measured force f
 * and the constrained task coordinates r and their rate rdot (from the model, x(q) and J qdot).
 * Allocation-free; the kind is fixed at init, so every update takes the same path.
 * ------------------------------------------------------------------------------------------- */

/** Initialise from cfg; PHF_ERR_ARG when a field is outside its documented range. */
PHF_API int phf_estimator_init(phf_estimator *e, const phf_estimator_config *cfg);

/** Back to the initial state of its configuration. */
PHF_API int phf_estimator_reset(phf_estimator *e);

/**
 * One update with the current f, r, rdot (m each) and the time since the previous update; writes
 * the estimate to fdot. The first update only stores f and r (estimate 0, or S rdot for Broyden).
 * Non-finite input: PHF_ERR_NONFINITE, fdot = the previous estimate, state unchanged. A kind
 * phf_estimator_init does not accept (a state it did not set up): PHF_ERR_ARG, likewise.
 */
PHF_API int phf_estimator_update(phf_estimator *e, const double *f, const double *r, const double *rdot,
                         double dt, double *fdot);

/**
 * Layout of the records above as this runtime was compiled (runtime/src/layout.c): one entry
 * per record (field NULL, size = its sizeof) followed by one per field (its offsetof and sizeof),
 * in the order of PHF_RECORD_FIELDS and PHF_KERNELS_RECORD_FIELDS. A binding that mirrors the
 * records (phforce/binding/controller.py) compares it with its own layout before it reads any of them.
 */
typedef struct {
    const char *record; /**< the struct's name, e.g. "phf_limits" */
    const char *field;  /**< a field's name; NULL in the entry of the struct's sizeof */
    size_t offset;      /**< offsetof(record, field); 0 in the struct's entry */
    size_t size;        /**< sizeof the field, or of the struct */
} phf_record_field;

/** The layout table (static storage) and its number of entries in *count (count may be NULL). */
PHF_API const phf_record_field *phf_record_layout(size_t *count);

#ifdef __cplusplus
}
#endif

#endif /* PHFORCE_H */
