/*
 * phforce real-time loop example: a generated controller and the phforce runtime in a fixed-period
 * servo loop against MuJoCo (C API), with step latency, wake-up lateness and period jitter.
 *
 *   rt_loop PLANT.xml [--period S] [--duration S] [--mode robust|standard] [--json FILE]
 *                     [--free-run] [--fifo PRIO] [--d-hat N] [--quiet]
 *
 * PLANT.xml is written by `phforce export-plant SPEC PLANT.xml`: the robot, its joint damping,
 * gravity, the force sensor and, for the chain tasks, the elastic chain (a spatial tendon), with
 * <custom><numeric> fields for what the plant applies at run time (phf_force_offset, phf_q0,
 * phf_push, phf_period; phf_dims for the chain; phf_spring, phf_axes, phf_origin for the axis
 * springs of the 6-DOF arms; see phforce/sim/export.py). The plant here mirrors phforce/sim/plant.py step
 * by step. Two environments:
 *   chain (a tendon phf_chain in the model; planar_elbow): MuJoCo applies it, r = the distance
 *     from phf_anchor to phf_tool over the axes phf_dims;
 *   axis spring (phf_spring; ur5, jaco2): r = g' (p - o), g = phf_axes, o = phf_origin, p the
 *     tool site; every physics substep the spring force F = -(k e + k2 e^2 + k3 e^3) g,
 *     e = r - L0, is applied at the tool site through xfrc_applied of the tool body (which acts
 *     at the body's centre of mass: torque (p - p_com) x F), as Plant._apply does.
 * Both read the force as f = g' R_site s, g = dr/dp (unit), s the force sensor reading.
 *
 * The loop: wait for the absolute deadline (clock_nanosleep, CLOCK_MONOTONIC, TIMER_ABSTIME),
 * read q, qdot and the force, run phf_step (timed), run the passivity monitor (timed), then let
 * MuJoCo advance the plant by one period holding the torque (in a real robot this is the
 * hardware). --free-run skips the sleep (for valgrind and sanitizers). --fifo PRIO asks for
 * SCHED_FIFO and mlockall (needs the privilege; reported and ignored when refused).
 *
 * The controller, the monitor and the plant state are set up before the loop; the loop itself
 * allocates nothing. Exit code: 0, 1 when a phf_step fault occurred or the force diverged, 2 on
 * bad arguments or a model that does not load.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include <mujoco/mujoco.h>

#include "phforce.h"
#include PHF_ROBOT_MODEL_H /* "<robot>_model.h", set by the Makefile */

#define NS_PER_S 1000000000LL

typedef struct {
    double median, p99, max;
} stats3;

typedef struct {
    const mjModel *m;
    mjData *d;
    int n, m_r;
    int tool_site, anchor_site, tool_body, sensor_adr;
    int dims[3], n_dims;
    int axis_spring;          /* 1: the axis spring below, 0: the chain (a MuJoCo tendon) */
    double spring[4];         /* k (N/m), L0 (m), k2, k3 */
    double axis[3], origin[3]; /* g (world, unit) and the task frame's origin o */
    double offset;            /* calibration error d along r (N) */
    double tau[PHF_MAX_N];    /* held torque */
    double *jacp;             /* 3 x nv, allocated once */
    long k;                   /* physics steps since reset */
    long push_k0, push_k1;    /* push window in physics steps (k0 == k1: none) */
    double push[3];
    int push_on;
} plant;

static const double *numeric(const mjModel *m, const char *name, int size) {
    int id = mj_name2id(m, mjOBJ_NUMERIC, name);
    if (id < 0 || m->numeric_size[id] != size) return NULL;
    return m->numeric_data + m->numeric_adr[id];
}

/* u = dr/dp (a unit vector, world frame) at the current kinematics; returns r. Chain: from the
 * anchor to the tool over the distance's axes; axis spring: the axis g, r = g' (p - o). */
static double unit_r(const plant *p, double u[3]) {
    const double *tool = p->d->site_xpos + 3 * p->tool_site;
    const double *anchor;
    double r2 = 0.0, r;
    int i;
    if (p->axis_spring) {
        r = 0.0;
        for (i = 0; i < 3; ++i) {
            u[i] = p->axis[i];
            r += p->axis[i] * (tool[i] - p->origin[i]);
        }
        return r;
    }
    anchor = p->d->site_xpos + 3 * p->anchor_site;
    u[0] = u[1] = u[2] = 0.0;
    for (i = 0; i < p->n_dims; ++i) {
        double dx = tool[p->dims[i]] - anchor[p->dims[i]];
        u[p->dims[i]] = dx;
        r2 += dx * dx;
    }
    r = sqrt(r2);
    for (i = 0; i < 3; ++i) u[i] = r > 0.0 ? u[i] / r : 0.0;
    return r;
}

/* qfrc_applied = tau + d J_pos' u_r (current kinematics); the axis spring's wrench at the tool
 * site and the push inside its window (xfrc_applied of the tool body, at its centre of mass) */
static void apply(plant *p) {
    double u[3];
    int j;
    double r = unit_r(p, u);
    mj_jacSite(p->m, p->d, p->jacp, NULL, p->tool_site);
    for (j = 0; j < p->n; ++j) {
        double g = u[0] * p->jacp[j] + u[1] * p->jacp[p->m->nv + j] +
                   u[2] * p->jacp[2 * p->m->nv + j];
        p->d->qfrc_applied[j] = p->tau[j] + p->offset * g;
    }
    if (p->axis_spring) {
        const double *tool = p->d->site_xpos + 3 * p->tool_site;
        const double *com = p->d->xipos + 3 * p->tool_body;
        double *xfrc = p->d->xfrc_applied + 6 * p->tool_body;
        double e = r - p->spring[1], mag, F[3], a[3];
        int on = p->push_k0 <= p->k && p->k < p->push_k1;
        mag = -e * (p->spring[0] + e * (p->spring[2] + e * p->spring[3]));
        for (j = 0; j < 3; ++j) {
            F[j] = mag * u[j];
            a[j] = tool[j] - com[j];
        }
        xfrc[3] = a[1] * F[2] - a[2] * F[1]; /* (p - p_com) x F */
        xfrc[4] = a[2] * F[0] - a[0] * F[2];
        xfrc[5] = a[0] * F[1] - a[1] * F[0];
        for (j = 0; j < 3; ++j) xfrc[j] = F[j] + (on ? p->push[j] : 0.0);
        p->push_on = on;
    } else if (p->push_k1 > p->push_k0) {
        int on = p->push_k0 <= p->k && p->k < p->push_k1;
        if (on != p->push_on) {
            for (j = 0; j < 3; ++j)
                p->d->xfrc_applied[6 * p->tool_body + j] = on ? p->push[j] : 0.0;
            p->push_on = on;
        }
    }
}

static void refresh(plant *p) {
    mj_kinematics(p->m, p->d);
    mj_comPos(p->m, p->d);
    apply(p);
    mj_forward(p->m, p->d);
}

static void plant_reset(plant *p, const double *q0) {
    int j;
    mj_resetData(p->m, p->d);
    for (j = 0; j < p->n; ++j) {
        p->d->qpos[j] = q0[j];
        p->d->qvel[j] = 0.0;
        p->tau[j] = 0.0;
    }
    p->k = 0;
    p->push_on = 0;
    refresh(p);
}

static void plant_step(plant *p, const double *tau, int substeps) {
    int s;
    memcpy(p->tau, tau, (size_t)p->n * sizeof(double));
    for (s = 0; s < substeps; ++s) {
        mj_step1(p->m, p->d);
        apply(p);
        mj_step2(p->m, p->d);
        p->k += 1;
    }
    p->d->time = (double)p->k * p->m->opt.timestep;
    refresh(p);
}

/* measured force along r: u_r' R_site s (eqs 12-13), as phforce/sim/plant.py */
static double tension(const plant *p) {
    double u[3], fw[3];
    const double *s = p->d->sensordata + p->sensor_adr;
    const double *R = p->d->site_xmat + 9 * p->tool_site;
    int i;
    unit_r(p, u);
    for (i = 0; i < 3; ++i) fw[i] = R[3 * i] * s[0] + R[3 * i + 1] * s[1] + R[3 * i + 2] * s[2];
    return u[0] * fw[0] + u[1] * fw[1] + u[2] * fw[2];
}

static long long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * NS_PER_S + t.tv_nsec;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* median, p99 and max of v (sorted in place) */
static stats3 summarize(double *v, long len) {
    stats3 s = {0.0, 0.0, 0.0};
    long i99;
    if (len <= 0) return s;
    qsort(v, (size_t)len, sizeof(double), cmp_double);
    i99 = (long)ceil(0.99 * (double)len) - 1;
    s.median = len % 2 ? v[len / 2] : 0.5 * (v[len / 2 - 1] + v[len / 2]);
    s.p99 = v[i99 < 0 ? 0 : i99];
    s.max = v[len - 1];
    return s;
}

static void usage(void) {
    fprintf(stderr,
            "usage: rt_loop PLANT.xml [--period S] [--duration S] [--mode robust|standard]\n"
            "               [--json FILE] [--free-run] [--fifo PRIO] [--d-hat N] [--quiet]\n");
}

int main(int argc, char **argv) {
    const phf_model *model = PHF_ROBOT_MODEL_FN();
    const char *xml = NULL, *json = NULL;
    double period = model->period_s, duration = 10.0, d_hat = NAN;
    int mode = PHF_ROBUST, free_run = 0, quiet = 0, fifo = 0;
    char err[1000] = "";
    mjModel *m;
    plant p;
    phf_controller c;
    phf_monitor mon;
    double *work;
    double q[PHF_MAX_N], qd[PHF_MAX_N], f[PHF_MAX_M], tau[PHF_MAX_N];
    double *lat, *mon_lat, *late, *jit;
    const double *q0, *off, *dims, *push, *f_star, *spring, *axis, *origin;
    long steps, k, status_ok = 0, status_limited = 0, status_fault = 0, overruns = 0;
    long last_second, first_fault = -1;
    int substeps, i, exit_code = 0, sensor;
    double ferr_sum = 0.0, ferr_final, jcl0 = 0.0;
    long long t_next, t_prev_wake = 0, period_ns;
    stats3 s_lat, s_mon, s_late, s_jit;
    FILE *out;

    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--period") && i + 1 < argc) period = atof(argv[++i]);
        else if (!strcmp(argv[i], "--duration") && i + 1 < argc) duration = atof(argv[++i]);
        else if (!strcmp(argv[i], "--json") && i + 1 < argc) json = argv[++i];
        else if (!strcmp(argv[i], "--fifo") && i + 1 < argc) fifo = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--d-hat") && i + 1 < argc) d_hat = atof(argv[++i]);
        else if (!strcmp(argv[i], "--free-run")) free_run = 1;
        else if (!strcmp(argv[i], "--quiet")) quiet = 1;
        else if (!strcmp(argv[i], "--mode") && i + 1 < argc) {
            ++i;
            if (!strcmp(argv[i], "robust")) mode = PHF_ROBUST;
            else if (!strcmp(argv[i], "standard")) mode = PHF_STANDARD;
            else {
                usage();
                return 2;
            }
        } else if (argv[i][0] != '-' && xml == NULL) xml = argv[i];
        else {
            usage();
            return 2;
        }
    }
    if (xml == NULL || !(period > 0.0) || !(duration >= period)) {
        usage();
        return 2;
    }

    m = mj_loadXML(xml, NULL, err, (int)sizeof(err));
    if (m == NULL) {
        fprintf(stderr, "rt_loop: cannot load %s: %s\n", xml, err);
        return 2;
    }
    memset(&p, 0, sizeof(p));
    p.m = m;
    p.n = model->n;
    p.m_r = model->m;
    p.tool_site = mj_name2id(m, mjOBJ_SITE, "phf_tool");
    p.anchor_site = mj_name2id(m, mjOBJ_SITE, "phf_anchor");
    sensor = mj_name2id(m, mjOBJ_SENSOR, "phf_force");
    q0 = numeric(m, "phf_q0", model->n);
    off = numeric(m, "phf_force_offset", model->m);
    push = numeric(m, "phf_push", 5);
    spring = numeric(m, "phf_spring", 4);
    axis = numeric(m, "phf_axes", 3);
    origin = numeric(m, "phf_origin", 3);
    p.axis_spring = mj_name2id(m, mjOBJ_TENDON, "phf_chain") < 0 && spring != NULL;
    dims = numeric(m, "phf_dims", 2);
    p.n_dims = 2;
    if (dims == NULL) {
        dims = numeric(m, "phf_dims", 3);
        p.n_dims = 3;
    }
    if (p.tool_site < 0 || sensor < 0 || q0 == NULL || off == NULL || push == NULL ||
        (p.axis_spring ? axis == NULL || origin == NULL : p.anchor_site < 0 || dims == NULL) ||
        m->nv != model->n || m->nq != model->n || model->m != 1) {
        fprintf(stderr, "rt_loop: %s is not a phforce plant for %s (n = %d, m = 1; see "
                        "`phforce export-plant`)\n", xml, model->name, model->n);
        mj_deleteModel(m);
        return 2;
    }
    substeps = (int)floor(period / m->opt.timestep + 0.5);
    if (substeps < 1 || fabs(substeps * m->opt.timestep - period) > 1e-9 * period) {
        fprintf(stderr, "rt_loop: period %g s is not a multiple of the physics step %g s\n",
                period, m->opt.timestep);
        mj_deleteModel(m);
        return 2;
    }
    if (p.axis_spring) {
        memcpy(p.spring, spring, sizeof(p.spring));
        memcpy(p.axis, axis, sizeof(p.axis));
        memcpy(p.origin, origin, sizeof(p.origin));
    } else {
        for (i = 0; i < p.n_dims; ++i) p.dims[i] = (int)dims[i];
    }
    p.tool_body = m->site_bodyid[p.tool_site];
    p.sensor_adr = m->sensor_adr[sensor];
    p.offset = off[0];
    p.push_k0 = (long)floor(push[0] / m->opt.timestep + 0.5);
    p.push_k1 = push[1] > 0.0 ? p.push_k0 + (long)fmax(1.0, floor(push[1] / m->opt.timestep + 0.5))
                              : p.push_k0;
    memcpy(p.push, push + 2, sizeof(p.push));
    p.d = mj_makeData(m);
    p.jacp = (double *)calloc((size_t)(3 * m->nv), sizeof(double));
    steps = (long)floor(duration / period + 0.5);
    work = (double *)malloc(phf_work_size(model) + sizeof(double));
    lat = (double *)calloc((size_t)steps, sizeof(double));
    mon_lat = (double *)calloc((size_t)steps, sizeof(double));
    late = (double *)calloc((size_t)steps, sizeof(double));
    jit = (double *)calloc((size_t)steps, sizeof(double));
    if (p.d == NULL || p.jacp == NULL || work == NULL || lat == NULL || mon_lat == NULL ||
        late == NULL || jit == NULL) {
        fprintf(stderr, "rt_loop: out of memory\n");
        return 2;
    }
    if (phf_init(&c, model, (phf_mode)mode, work, phf_work_size(model)) != PHF_OK ||
        phf_monitor_init(&mon, model) != PHF_OK) {
        fprintf(stderr, "rt_loop: phf_init failed\n");
        return 2;
    }
    mon.config.d_hat[0] = isnan(d_hat) ? p.offset : d_hat; /* known in simulation */
    f_star = model->default_params + 4;

    if (fifo > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof(sp));
        sp.sched_priority = fifo;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0 || mlockall(MCL_CURRENT | MCL_FUTURE))
            fprintf(stderr, "rt_loop: SCHED_FIFO %d / mlockall refused (%s); running without\n",
                    fifo, strerror(errno));
    }

    plant_reset(&p, q0);
    period_ns = (long long)floor(period * 1e9 + 0.5);
    last_second = steps - (long)floor(1.0 / period + 0.5);
    if (last_second < 0) last_second = 0;
    t_next = now_ns() + period_ns;
    for (k = 0; k < steps; ++k) {
        long long t0, t1, t2, wake;
        int st;
        if (!free_run) {
            struct timespec ts;
            ts.tv_sec = (time_t)(t_next / NS_PER_S);
            ts.tv_nsec = (long)(t_next % NS_PER_S);
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
            }
        }
        wake = now_ns();
        late[k] = free_run ? 0.0 : (double)(wake - t_next) * 1e-3;
        jit[k] = k > 0 && !free_run ? fabs((double)(wake - t_prev_wake - period_ns)) * 1e-3 : 0.0;
        if (!free_run && wake - t_next > period_ns) overruns += 1;
        t_prev_wake = wake;
        t_next += period_ns;

        for (i = 0; i < p.n; ++i) {
            q[i] = p.d->qpos[i];
            qd[i] = p.d->qvel[i];
        }
        f[0] = tension(&p);
        t0 = now_ns();
        st = phf_step(&c, q, qd, f, period, tau);
        t1 = now_ns();
        phf_monitor_update(&mon, &c, q, qd, f, tau, period);
        t2 = now_ns();
        lat[k] = (double)(t1 - t0) * 1e-3;
        mon_lat[k] = (double)(t2 - t1) * 1e-3;
        if (k == 0) jcl0 = mon.jcl;
        if (st == PHF_OK) status_ok += 1;
        else if (st > 0) status_limited += 1;
        else {
            status_fault += 1;
            if (first_fault < 0) first_fault = k;
        }
        if (k >= last_second) ferr_sum += fabs(f[0] - f_star[0]);
        plant_step(&p, tau, substeps);
    }
    ferr_final = ferr_sum / (double)(steps - last_second);
    s_lat = summarize(lat, steps);
    s_mon = summarize(mon_lat, steps);
    s_late = summarize(late, steps);
    s_jit = summarize(jit, steps);
    if (status_fault > 0 || !isfinite(ferr_final)) exit_code = 1;

    if (!quiet) {
        printf("phforce rt_loop: %s (%s) against MuJoCo %s, period %.3f ms, %.1f s (%ld steps)%s\n",
               model->name, mode == PHF_ROBUST ? "robust" : "standard", mj_versionString(),
               period * 1e3, duration, steps, free_run ? ", free-running" : "");
        printf("step latency (phf_step):       median %7.2f us  p99 %7.2f us  max %8.2f us\n",
               s_lat.median, s_lat.p99, s_lat.max);
        printf("monitor (phf_monitor_update):  median %7.2f us  p99 %7.2f us  max %8.2f us\n",
               s_mon.median, s_mon.p99, s_mon.max);
        printf("wake-up lateness:              median %7.2f us  p99 %7.2f us  max %8.2f us\n",
               s_late.median, s_late.p99, s_late.max);
        printf("period jitter |T_k - T|:       median %7.2f us  p99 %7.2f us  max %8.2f us"
               "  (overruns %ld)\n", s_jit.median, s_jit.p99, s_jit.max, overruns);
        printf("control: |f - f*| over the last second %.4f N (f* = %g N); steps ok %ld, limited "
               "%ld, faults %ld; Jcl %.4g -> %.4g J, monitor flagged %lu\n",
               ferr_final, f_star[0], status_ok, status_limited, status_fault, jcl0, mon.jcl,
               mon.flagged);
    }
    if (json != NULL) {
        out = fopen(json, "w");
        if (out == NULL) {
            fprintf(stderr, "rt_loop: cannot write %s\n", json);
            exit_code = 2;
        } else {
            fprintf(out,
                    "{\n  \"robot\": \"%s\",\n  \"mode\": \"%s\",\n  \"mujoco\": \"%s\",\n"
                    "  \"period_s\": %.9g,\n  \"duration_s\": %.9g,\n  \"steps\": %ld,\n"
                    "  \"free_run\": %s,\n",
                    model->name, mode == PHF_ROBUST ? "robust" : "standard", mj_versionString(),
                    period, duration, steps, free_run ? "true" : "false");
            fprintf(out, "  \"latency_us\": {\"median\": %.4f, \"p99\": %.4f, \"max\": %.4f},\n",
                    s_lat.median, s_lat.p99, s_lat.max);
            fprintf(out,
                    "  \"monitor_latency_us\": {\"median\": %.4f, \"p99\": %.4f, \"max\": %.4f},\n",
                    s_mon.median, s_mon.p99, s_mon.max);
            fprintf(out,
                    "  \"wakeup_lateness_us\": {\"median\": %.4f, \"p99\": %.4f, \"max\": %.4f},\n",
                    s_late.median, s_late.p99, s_late.max);
            fprintf(out,
                    "  \"period_jitter_us\": {\"median\": %.4f, \"p99\": %.4f, \"max\": %.4f},\n"
                    "  \"overruns\": %ld,\n",
                    s_jit.median, s_jit.p99, s_jit.max, overruns);
            fprintf(out,
                    "  \"force_error_final_N\": %.9g,\n  \"status\": {\"ok\": %ld, \"limited\": "
                    "%ld, \"fault\": %ld, \"first_fault_step\": %ld},\n",
                    ferr_final, status_ok, status_limited, status_fault, first_fault);
            fprintf(out,
                    "  \"monitor\": {\"jcl_initial\": %.9g, \"jcl_final\": %.9g, \"flagged\": %lu, "
                    "\"worst_excess_J\": %.9g}\n}\n",
                    jcl0, mon.jcl, mon.flagged, mon.worst_excess);
            fclose(out);
        }
    }
    free(lat);
    free(mon_lat);
    free(late);
    free(jit);
    free(work);
    free(p.jacp);
    mj_deleteData(p.d);
    mj_deleteModel(m);
    return exit_code;
}
