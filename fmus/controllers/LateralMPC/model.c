/* LateralMPC: the lane-change / obstacle MPC of paper 2 in C (model.yaml).
 *
 * The computation of controllers/lateral/mpc.py, every sample_period, with what depends on the
 * operating speed computed at export for every speed of the export's grid (lat_config.h: the
 * augmented model A_a, B_a, C_a, the Kalman gain M, F = (I - M C_a) A_a, F_b = (I - M C_a) B_a,
 * the prediction Psi, G'W and the QP's P and A):
 *
 *   model      vx_key = max(round(vx / res) res, vx_min) (vx_lin with a fixed model), the grid's
 *              entry at vx_key (the nearest one, with a warning, if the grid does not have it);
 *   estimate   z = F z + F_b delta_{k-1} + M [Y, psi] (the same model as the last sample), else
 *              z^- = A_a' z + B_a' delta_{k-1} (the last model), z = z^- + M ([Y, psi] - C_a z^-);
 *              the first sample (or estimator none) takes the measured state;
 *   preview    Y_ref, psi_ref = atan(dY/dX), psidot_ref = vx Y'' / (1 + Y'^2) at X_i = X + vx i T_s
 *              of the lane change or the obstacle's avoiding transition (latched at detection),
 *              soft bounds: the road edges, and beside the obstacle the passing side's bound;
 *   QP         e = Psi z - r, q = [2 G'W e - 2 w_ddelta delta_{-1} e_1 (+ 2 w_delta d_delta H_N 1),
 *              rho_lin], c = e'We + w_ddelta delta_{-1}^2 (+ w_delta N d_delta^2); bounds: angles,
 *              rates (the first from delta_{-1}), soft Y bounds minus the free response, slack >= 0;
 *   solve      OSQP (generated into lat_*), warm-started from the plan with its first Nc - 1 angles
 *              shifted (the last repeated, the slack kept) and the previous duals; on failure the
 *              shifted plan is held (fallback = 1, warning) for at most max_consecutive_fallbacks
 *              samples, after which, or without any plan, doStep fails with the status;
 *   apply      ddelta = clip(x_0 - delta_{-1}), delta = clip(delta_{-1} + ddelta), ddelta again.
 *
 * The solver workspace lives in static memory: once per process, no FMU state. */
#include "lat_config.h"
#include "sampled_controller.h"

#define N LAT_N
#define NC LAT_NC
#define NT LAT_NT
#define NZ LAT_NZ
#define NX (NC + 1)
#define MC (2 * NC + 2 * N + 1)
#define NO_OBSTACLE 1.0e6
#define BIG 1.0e30 /* OSQP_INFTY */

enum { SCENARIO_LANE_KEEP = 1, SCENARIO_LANE_CHANGE = 2, SCENARIO_OBSTACLE = 3 };
enum { SHAPE_QUINTIC = 1, SHAPE_COSINE = 2 };
enum { SOURCE_COMMAND = 1, SOURCE_MEASURED = 2 };

typedef struct {
    int active;
    double X_start, length, Y_from, Y_to;
} Transition;

static struct {
    const ModelVariables *owner;
    int have_plan, failures, have_z, grid_in_qp, grid_prev, detected, side, warned_grid;
    double plan[NX], duals[MC], z[NZ];
    double delta_prev, clearance_min;
    SampleClock clock;
    Transition lane_change, avoid;
    double Y_min, Y_max, obstacle_Y;
    Verdict v;
} ctl;

static double centre(const ModelVariables *m, int lane) { return (double)(lane - m->start_lane) * m->lane_width; }

int model_validate(const ModelVariables *m, char *message, size_t size) {
    double half = 0.5 * m->car_width + m->boundary_margin;
    if (ctl.owner != NULL && ctl.owner != m) {
        snprintf(message, size, "another instance of this FMU is alive in this process: its OSQP workspace "
                 "exists once per process (canBeInstantiatedOnlyOncePerProcess)");
        return 1;
    }
    if (m->start_lane >= m->lanes || m->target_lane >= m->lanes || m->obstacle_lane >= m->lanes) {
        snprintf(message, size, "lanes: start_lane (%d), target_lane (%d) and obstacle_lane (%d) must be below "
                 "lanes (%d)", m->start_lane, m->target_lane, m->obstacle_lane, m->lanes);
        return 1;
    }
    if (fabs(m->delta_initial) > m->delta_max) {
        snprintf(message, size, "parameter |delta_initial| (%g) must be <= delta_max (%g)", m->delta_initial,
                 m->delta_max);
        return 1;
    }
    if (m->scenario == SCENARIO_LANE_CHANGE && m->target_lane == m->start_lane) {
        snprintf(message, size, "the lane change needs target_lane != start_lane");
        return 1;
    }
    if (-(m->start_lane + 0.5) * m->lane_width + half > (m->lanes - m->start_lane - 0.5) * m->lane_width - half) {
        snprintf(message, size, "the car (with the boundary margin) is wider than the road");
        return 1;
    }
    if (!(m->eps_abs > 0.0 || m->eps_rel > 0.0)) {
        snprintf(message, size, "parameters eps_abs and eps_rel cannot both be 0: OSQP would never stop");
        return 1;
    }
    return 0;
}

static void load_grid(int g) {
    osqp_update_data_mat(&LAT_SOLVER, GRID_PX[g], OSQP_NULL, LAT_P_NNZ, GRID_AX[g], OSQP_NULL, LAT_A_NNZ);
    ctl.grid_in_qp = g;
}

static void reset_solver(const ModelVariables *m) {
    OSQPFloat q[NX], l[MC], u[MC];
    int i;
    for (i = 0; i < NX; i++) q[i] = 0.0;
    for (i = 0; i < MC; i++) l[i] = 0.0, u[i] = 1.0;
    osqp_update_data_vec(&LAT_SOLVER, q, l, u);
    load_grid(LAT_SETUP_GRID);
    osqp_update_rho(&LAT_SOLVER, LAT_RHO);
    apply_settings(&LAT_SOLVER, m->eps_abs, m->eps_rel, m->max_iter, m->check_termination, m->warm_start);
    osqp_cold_start(&LAT_SOLVER);
}

void model_initialize(ModelVariables *m) {
    double half = 0.5 * m->car_width + m->boundary_margin;
    ctl.owner = m;
    ctl.have_plan = ctl.failures = ctl.have_z = ctl.detected = ctl.side = ctl.warned_grid = 0;
    ctl.grid_prev = -1;
    memset(ctl.plan, 0, sizeof ctl.plan);
    memset(ctl.duals, 0, sizeof ctl.duals);
    memset(ctl.z, 0, sizeof ctl.z);
    ctl.delta_prev = m->delta_initial;
    ctl.clearance_min = NO_OBSTACLE;
    sample_clock_reset(&ctl.clock, LAT_SAMPLE_PERIOD);
    ctl.v.verdict = VERDICT_OK;
    ctl.Y_min = -(m->start_lane + 0.5) * m->lane_width + half;
    ctl.Y_max = (m->lanes - m->start_lane - 0.5) * m->lane_width - half;
    ctl.obstacle_Y = centre(m, m->obstacle_lane);
    ctl.lane_change.active = m->scenario == SCENARIO_LANE_CHANGE;
    ctl.lane_change.X_start = m->lane_change_X_start;
    ctl.lane_change.length = m->lane_change_length;
    ctl.lane_change.Y_from = centre(m, m->start_lane);
    ctl.lane_change.Y_to = centre(m, m->target_lane);
    ctl.avoid.active = 0;
    reset_solver(m);
}

void model_release(ModelVariables *m) {
    if (ctl.owner == m) ctl.owner = NULL;
}

void model_outputs(ModelVariables *m, double time) {
    (void)m;
    (void)time;
}

/* (Y, dY/dX, d^2Y/dX^2) of a transition at X (LaneTransition.evaluate). */
static void evaluate(const Transition *t, int shape, double X, double out[3]) {
    double L = t->length, dY = t->Y_to - t->Y_from;
    double xi = clip((X - t->X_start) * (1.0 / L), 0.0, 1.0);
    if (shape == SHAPE_QUINTIC) {
        double x2 = xi * xi, x3 = x2 * xi, x4 = x3 * xi, x5 = x4 * xi;
        out[0] = t->Y_from + dY * 10.0 * x3 + dY * -15.0 * x4 + dY * 6.0 * x5;
        out[1] = dY / L * 30.0 * x2 + dY / L * -60.0 * x3 + dY / L * 30.0 * x4;
        out[2] = dY / (L * L) * 60.0 * xi + dY / (L * L) * -180.0 * x2 + dY / (L * L) * 120.0 * x3;
    } else {
        int inside = X > t->X_start && X < t->X_start + L;
        out[0] = t->Y_from + dY * (0.5 * (1.0 - cos(M_PI_VALUE * xi)));
        out[1] = (0.5 * M_PI_VALUE * dY / L) * sin(M_PI_VALUE * xi);
        out[2] = inside ? (0.5 * M_PI_VALUE * M_PI_VALUE * dY / (L * L)) * cos(M_PI_VALUE * xi) : 0.0;
    }
}

static void detect(const ModelVariables *m, double X_now) {
    int lane = m->start_lane, target;
    double Y_lane = centre(m, lane), Y_to, X_end;
    if (ctl.detected || X_now < m->obstacle_X - m->detection_distance) return;
    ctl.detected = 1;
    if (fabs(Y_lane - ctl.obstacle_Y) > m->safe_zone_half_width) return; /* not in the car's lane */
    target = lane + 1 < m->lanes ? lane + 1 : lane - 1;
    if (target < 0) {
        snprintf(ctl.v.message, sizeof ctl.v.message, "the obstacle blocks a one-lane road: there is no lane to pass in");
        ctl.v.verdict = VERDICT_ERROR;
        return;
    }
    Y_to = centre(m, target);
    ctl.side = Y_to > ctl.obstacle_Y ? 1 : -1;
    X_end = m->obstacle_X - m->safe_zone_half_length;
    ctl.avoid.active = 1;
    ctl.avoid.X_start = X_now;
    ctl.avoid.length = fmax(X_end - X_now, 1e-3 * m->lane_width);
    ctl.avoid.Y_from = Y_lane;
    ctl.avoid.Y_to = Y_to;
}

/* LateralReference.preview: r (interleaved Y, psi[, psidot]), the soft bounds and the values now. */
static void preview(const ModelVariables *m, double X_now, double vx, double r[N * NT], double lo[N], double hi[N],
                    double now[2]) {
    double step = vx * LAT_SAMPLE_PERIOD, X_end = X_now + step * N;
    const Transition *t = NULL;
    int i;
    if (m->scenario == SCENARIO_OBSTACLE) detect(m, X_now);
    if (m->scenario == SCENARIO_LANE_CHANGE) t = &ctl.lane_change;
    else if (ctl.avoid.active) t = &ctl.avoid;
    if (t == NULL || X_end <= t->X_start || X_now >= t->X_start + t->length) {
        double Y0 = t == NULL ? 0.0 : (X_end <= t->X_start ? t->Y_from : t->Y_to);
        for (i = 0; i < N; i++) {
            r[i * NT] = Y0;
            r[i * NT + 1] = 0.0;
            if (NT > 2) r[i * NT + 2] = 0.0;
        }
        now[0] = Y0, now[1] = 0.0;
    } else {
        double value[3];
        evaluate(t, m->transition, X_now, value);
        now[0] = value[0], now[1] = atan(value[1]);
        for (i = 0; i < N; i++) {
            evaluate(t, m->transition, X_now + step * (i + 1), value);
            r[i * NT] = value[0];
            r[i * NT + 1] = atan(value[1]);
            if (NT > 2) r[i * NT + 2] = vx * value[2] / (1.0 + value[1] * value[1]);
        }
    }
    for (i = 0; i < N; i++) lo[i] = ctl.Y_min, hi[i] = ctl.Y_max;
    if (ctl.side != 0 && X_end >= m->obstacle_X - m->safe_zone_half_length && X_now + step <= m->obstacle_X + m->safe_zone_half_length) {
        double offset = 0.5 * m->obstacle_width + 0.5 * m->car_width + m->min_clearance;
        for (i = 0; i < N; i++) {
            if (fabs(X_now + step * (i + 1) - m->obstacle_X) > m->safe_zone_half_length) continue;
            if (ctl.side > 0) lo[i] = fmax(ctl.Y_min, ctl.obstacle_Y + offset);
            else hi[i] = fmin(ctl.Y_max, ctl.obstacle_Y - offset);
        }
    }
}

static double point_to_box(double dx, double dy, double c, double s, double hl, double hw) {
    double a = fabs(dx * c + dy * s) - hl, b = fabs(dy * c - dx * s) - hw;
    if (a <= 0.0) return fmax(b, 0.0);
    if (b <= 0.0) return a;
    return sqrt(a * a + b * b);
}

/* rectangle_clearance: signed distance between the rotated body and the obstacle. */
static double clearance(const ModelVariables *m, double X, double Y, double psi) {
    double c = cos(psi), s = sin(psi), ac = fabs(c), as = fabs(s);
    double hl = 0.5 * m->car_length, hw = 0.5 * m->car_width, ol = 0.5 * m->obstacle_length, ow = 0.5 * m->obstacle_width;
    double dx = m->obstacle_X - X, dy = ctl.obstacle_Y - Y;
    double o[4], least, lx = c * hl, ly = s * hl, wx = -s * hw, wy = c * hw, d = 1.0 / 0.0;
    static const double signs[4][2] = {{1.0, 1.0}, {-1.0, 1.0}, {-1.0, -1.0}, {1.0, -1.0}};
    int i;
    o[0] = ac * hl + as * hw + ol - fabs(dx);
    o[1] = as * hl + ac * hw + ow - fabs(dy);
    o[2] = hl + ac * ol + as * ow - fabs(dx * c + dy * s);
    o[3] = hw + as * ol + ac * ow - fabs(dy * c - dx * s);
    least = fmin(fmin(o[0], o[1]), fmin(o[2], o[3]));
    if (least > 0.0) return -least;
    for (i = 0; i < 4; i++) {
        double sx = signs[i][0], sy = signs[i][1];
        d = fmin(d, fmin(point_to_box(sx * lx + sy * wx - dx, sx * ly + sy * wy - dy, 1.0, 0.0, ol, ow),
                         point_to_box(dx + sx * ol, dy + sy * ow, c, s, hl, hw)));
    }
    return d;
}

/* The grid entry of the operating speed vx_key (DiscreteModelCache.operating_speed). */
static int grid_index(double vx) {
    double key = LAT_VX_RESOLUTION > 0.0 ? round(vx / LAT_VX_RESOLUTION) * LAT_VX_RESOLUTION : vx;
    int g, best = 0;
    key = fmax(key, LAT_VX_MIN);
    for (g = 0; g < LAT_N_GRID; g++)
        if (fabs(GRID_VX[g] - key) < fabs(GRID_VX[best] - key)) best = g;
    if (fabs(GRID_VX[best] - key) > 1e-9 * fmax(1.0, key) && !ctl.warned_grid) {
        snprintf(ctl.v.message, sizeof ctl.v.message, "speed %.6g m/s (operating speed %.6g) is not on the export's speed "
                 "grid: using the model of %.6g m/s", vx, key, GRID_VX[best]);
        ctl.v.verdict = MODEL_CHECK_WARNING;
        ctl.warned_grid = 1;
    }
    return best;
}

static void matvec(const double *A, int rows, int cols, const double *x, double *y) {
    int i, j;
    for (i = 0; i < rows; i++) {
        double sum = 0.0;
        for (j = 0; j < cols; j++) sum += A[i * cols + j] * x[j];
        y[i] = sum;
    }
}

static void estimate(const ModelVariables *m, int g, double z[NZ]) {
    double u, meas[2], prior[NZ], innovation[2], a[NZ], b[NZ];
    int i, prev;
    if (!LAT_KALMAN || !ctl.have_z) {
        memset(z, 0, NZ * sizeof(double));
        z[0] = m->Y, z[1] = m->ydot, z[2] = m->psi, z[3] = m->psidot;
        return;
    }
    u = m->delta_source == SOURCE_COMMAND ? ctl.delta_prev : m->delta;
    meas[0] = m->Y, meas[1] = m->psi;
    if (ctl.grid_prev == g) { /* z = (I - MC)(A z + B u) + M y */
        matvec(GRID_F[g], NZ, NZ, ctl.z, a);
        matvec(GRID_GAIN[g], NZ, 2, meas, b);
        for (i = 0; i < NZ; i++) z[i] = a[i] + GRID_FB[g][i] * u + b[i];
        return;
    }
    prev = ctl.grid_prev < 0 ? g : ctl.grid_prev; /* (never < 0 here: have_z is set with it) */
    matvec(GRID_AA[prev], NZ, NZ, ctl.z, prior); /* the model of the last interval */
    for (i = 0; i < NZ; i++) prior[i] += GRID_AB[prev][i] * u;
    matvec(GRID_AC[g], 2, NZ, prior, innovation);
    innovation[0] = meas[0] - innovation[0];
    innovation[1] = meas[1] - innovation[1];
    matvec(GRID_GAIN[g], NZ, 2, innovation, b);
    for (i = 0; i < NZ; i++) z[i] = prior[i] + b[i];
}

static void hold_shifted(void) { /* _AngleShift: drop delta_0, repeat the last angle, keep the slack */
    int i;
    for (i = 0; i + 1 < NC; i++) ctl.plan[i] = ctl.plan[i + 1];
}

static void sample(ModelVariables *m) {
    double z[NZ], r[N * NT], lo[N], hi[N], now[2], e[N * NT], free_[N * NT], c, J, d_delta;
    double dm = m->delta_rate_max * LAT_SAMPLE_PERIOD, am = m->delta_max, x0[NX], vx = m->vx;
    OSQPFloat q[NX], l[MC], u[MC];
    int g, i, j, solved;
    if (!(isfinite(m->Y) && isfinite(m->ydot) && isfinite(m->psi) && isfinite(m->psidot) && isfinite(m->X) &&
          isfinite(vx))) {
        snprintf(ctl.v.message, sizeof ctl.v.message, "inputs must be finite, got Y=%g, ydot=%g, psi=%g, psidot=%g, X=%g, "
                 "vx=%g", m->Y, m->ydot, m->psi, m->psidot, m->X, vx);
        ctl.v.verdict = VERDICT_ERROR;
        return;
    }
    if (!(vx > 0.0)) {
        snprintf(ctl.v.message, sizeof ctl.v.message, "vx must be > 0 (the bicycle model has 1/vx terms), got %g", vx);
        ctl.v.verdict = VERDICT_ERROR;
        return;
    }
    g = grid_index(LAT_SCHEDULED ? vx : LAT_VX_LIN);
    estimate(m, g, z);
    preview(m, m->X, vx, r, lo, hi, now);
    if (ctl.v.verdict == VERDICT_ERROR) return;
    d_delta = LAT_STEERING >= 0 ? z[LAT_STEERING] : 0.0;
    matvec(GRID_PSI[g], N * NT, NZ, z, free_);
    for (i = 0; i < N * NT; i++) e[i] = free_[i] - r[i];
    matvec(GRID_GTW[g], NC, N * NT, e, q);
    for (i = 0; i < NC; i++) q[i] *= 2.0;
    q[0] -= 2.0 * LAT_W_DDELTA * ctl.delta_prev;
    q[NC] = LAT_RHO_LIN;
    c = 0.0;
    for (i = 0; i < N * NT; i++) c += e[i] * (LAT_WEIGHTS[i % NT] * e[i]);
    c += LAT_W_DDELTA * ctl.delta_prev * ctl.delta_prev;
    if (LAT_W_DELTA != 0.0) {
        for (i = 0; i < NC; i++) q[i] += 2.0 * LAT_W_DELTA * d_delta * (i == NC - 1 ? (double)(N - NC + 1) : 1.0);
        c += LAT_W_DELTA * N * d_delta * d_delta;
    }
    for (i = 0; i < NC; i++) l[i] = -am, u[i] = am;
    for (i = NC; i < 2 * NC; i++) l[i] = -dm, u[i] = dm;
    l[NC] += ctl.delta_prev;
    u[NC] += ctl.delta_prev;
    for (i = 0; i < N; i++) {
        l[2 * NC + i] = lo[i] - free_[i * NT];
        u[2 * NC + i] = BIG;
        l[2 * NC + N + i] = -BIG;
        u[2 * NC + N + i] = hi[i] - free_[i * NT];
    }
    l[MC - 1] = 0.0, u[MC - 1] = BIG;
    osqp_update_data_vec(&LAT_SOLVER, q, l, u);
    if (g != ctl.grid_in_qp) load_grid(g);
    if (m->warm_start && ctl.have_plan) {
        for (i = 0; i < NX; i++) x0[i] = ctl.plan[i];
        for (i = 0; i + 1 < NC; i++) x0[i] = ctl.plan[i + 1];
        osqp_warm_start(&LAT_SOLVER, x0, ctl.duals);
    } else {
        osqp_cold_start(&LAT_SOLVER);
    }
    solved = solve_with_policy(&LAT_SOLVER, NX, MC, ctl.plan, ctl.duals, &ctl.have_plan, &ctl.failures,
                               m->max_consecutive_fallbacks < 0 ? NC : m->max_consecutive_fallbacks,
                               m->accept_inaccurate, &ctl.v, &m->iterations, &m->solve_time, &m->status);
    if (solved < 0) return;
    if (solved) {
        J = LAT_SOLVER.info->obj_val + c;
        m->fallback = 0.0;
    } else {
        double Px_full[NX][NX];
        int k = 0;
        hold_shifted();
        memset(Px_full, 0, sizeof Px_full);
        for (j = 0; j < NX; j++) /* P from its CSC upper triangle */
            for (i = 0; i < NX; i++)
                if (GRID_P_MASK[i][j]) Px_full[i][j] = Px_full[j][i] = GRID_PX[g][k++];
        J = c;
        for (i = 0; i < NX; i++) {
            J += q[i] * ctl.plan[i];
            for (j = 0; j < NX; j++) J += 0.5 * ctl.plan[i] * Px_full[i][j] * ctl.plan[j];
        }
        m->fallback = 1.0;
    }
    m->ddelta = clip(ctl.plan[0] - ctl.delta_prev, -dm, dm);
    m->delta_cmd = clip(ctl.delta_prev + m->ddelta, -am, am);
    m->ddelta = clip(m->delta_cmd - ctl.delta_prev, -dm, dm);
    m->y_ref = now[0];
    m->psi_ref = now[1];
    if (m->scenario == SCENARIO_OBSTACLE) {
        m->clearance = clearance(m, m->X, m->Y, m->psi);
        ctl.clearance_min = fmin(ctl.clearance_min, m->clearance);
    } else {
        m->clearance = NO_OBSTACLE;
    }
    m->clearance_min = ctl.clearance_min;
    m->slack = fmax(ctl.plan[NC], 0.0);
    m->J = J;
    m->d_delta = d_delta;
    m->d_psi = z[LAT_HEADING];
    m->vx_model = GRID_VX[g];
    memcpy(ctl.z, z, sizeof ctl.z);
    ctl.have_z = 1;
    ctl.grid_prev = g;
    ctl.delta_prev = m->delta_cmd;
}

void model_step(ModelVariables *m, double time, double h) {
    if (ctl.v.verdict == VERDICT_ERROR) return;
    ctl.v.verdict = VERDICT_OK;
    if (sample_due(&ctl.clock, &ctl.v, time, h) == 1) sample(m);  /* else: hold the outputs */
}

int model_check(const ModelVariables *m, double time, char *message, size_t size) {
    (void)m;
    (void)time;
    return verdict_report(&ctl.v, message, size);
}
