/* rollover_native.c -- the hot path of the step map P = T o f2 o f1 (paper eqs. 13-25).
 *
 * Owns: the foot support function D(angle) (eqs. 6-12), the single-stance ODE (eq. 13), the
 * heel-strike impact, the double-stance index-1 DAE (eqs. 20-22, acceleration-level KKT with
 * Baumgarte stabilisation), their events (eqs. 14-16, toe-off), the leg swap T (eq. 24), and an
 * adaptive Dormand-Prince 8(5,3) integrator (the tableau scipy's DOP853 uses) with exact event
 * location. The model terms themselves are generated from the Lagrangian (model_gen.h).
 *
 * No Python here: the ctypes wrapper is rollover/native.py. Units SI, angles rad.
 * State y = (theta, psi, L1, L2, theta', psi', L1', L2', E_damp[J]).
 */
#include <math.h>
#include <pthread.h>
#include <string.h>

#include "model_gen.h"
#include "dop853_tableau.h"
#include "rollover_native.h"

#define NY 9

typedef struct {
    const double *P;      /* generated-code parameter vector (12) */
    double ra, rb, Mtot;
    double alpha, beta;   /* Baumgarte constants for double stance, 1/s */
    long nrhs;
} model_t;

/* ---- foot geometry (MODEL.md sec. 2): support function and its derivatives ---------------- */
static void foot_D(double ra, double rb, double ang, double *out)
{
    const double s = sin(ang), c = cos(ang);
    const double D2 = ra * ra * s * s + rb * rb * c * c;
    if (D2 <= 0.0) { out[0] = out[1] = out[2] = 0.0; return; }   /* point foot */
    const double D = sqrt(D2);
    const double d = ra * ra - rb * rb;
    const double D1 = d * s * c / D;                                /* eq. 11 */
    out[0] = D;
    out[1] = D1;
    out[2] = d * (c * c - s * s) / D - D1 * D1 / D;               /* eq. 12 */
}

static void foot_terms(const model_t *md, const double *y, double *f)
{
    foot_D(md->ra, md->rb, y[0], f);        /* stance foot at theta */
    foot_D(md->ra, md->rb, -y[1], f + 3);   /* swing foot at -psi   */
}

/* ---- small dense linear algebra: Cholesky of the SPD mass matrix --------------------------- */
static int chol4(const double *A, double *Lc)
{
    memset(Lc, 0, 16 * sizeof(double));
    for (int j = 0; j < 4; ++j) {
        double s = A[4 * j + j];
        for (int k = 0; k < j; ++k) s -= Lc[4 * j + k] * Lc[4 * j + k];
        if (!(s > 0.0)) return -1;
        Lc[4 * j + j] = sqrt(s);
        for (int i = j + 1; i < 4; ++i) {
            double t = A[4 * i + j];
            for (int k = 0; k < j; ++k) t -= Lc[4 * i + k] * Lc[4 * j + k];
            Lc[4 * i + j] = t / Lc[4 * j + j];
        }
    }
    return 0;
}

static void chol4_solve(const double *Lc, const double *b, double *x)
{
    double z[4];
    for (int i = 0; i < 4; ++i) {
        double s = b[i];
        for (int k = 0; k < i; ++k) s -= Lc[4 * i + k] * z[k];
        z[i] = s / Lc[4 * i + i];
    }
    for (int i = 3; i >= 0; --i) {
        double s = z[i];
        for (int k = i + 1; k < 4; ++k) s -= Lc[4 * k + i] * x[k];
        x[i] = s / Lc[4 * i + i];
    }
}

/* Solve the 2x2 system S z = r; returns -1 when singular. */
static int solve2(const double *S, const double *r, double *z)
{
    const double det = S[0] * S[3] - S[1] * S[2];
    if (!(fabs(det) > 1e-300)) return -1;
    z[0] = (S[3] * r[0] - S[1] * r[1]) / det;
    z[1] = (S[0] * r[1] - S[2] * r[0]) / det;
    return 0;
}

/* ---- right-hand sides --------------------------------------------------------------------
 * aux (out, may be NULL): F1x, F1y, F2x, F2y (ground forces on the stance / swing foot, N, slope
 * frame), gap (m), hip height (m).  Returns 0, or -1 if M(q) is not positive definite. */
static int rhs(model_t *md, int phase, const double *y, double *dy, double *aux)
{
    double f[6], Mq[16], Lc[16], h[4], qdd[4], lam[2] = {0.0, 0.0};
    double Pit[8], pib[2], gap = 0.0;
    md->nrhs++;
    foot_terms(md, y, f);
    gen_mass_matrix(y, md->P, f, Mq);
    gen_bias(y, md->P, f, h);
    if (chol4(Mq, Lc)) return -1;
    const double mh[4] = {-h[0], -h[1], -h[2], -h[3]};
    chol4_solve(Lc, mh, qdd);                         /* single stance: M q'' = -(C q' + K + G) */
    if (phase == PHASE_DSP || aux) gen_contact2(y, md->P, f, Pit, pib, &gap);
    if (phase == PHASE_DSP) {
        /* eqs. 20-22: M q'' + bias = Pi lam,  Pi^T q'' + Pi'^T q' = -2 alpha s' - beta^2 (0, s_y) */
        double W[8], S[4], r[2];
        for (int c = 0; c < 2; ++c) {
            double col[4] = {Pit[4 * c], Pit[4 * c + 1], Pit[4 * c + 2], Pit[4 * c + 3]};
            chol4_solve(Lc, col, W + 4 * c);                       /* W = M^-1 Pi */
        }
        for (int i = 0; i < 2; ++i) {
            double sd = 0.0, acc = 0.0;
            for (int j = 0; j < 4; ++j) { sd += Pit[4 * i + j] * y[4 + j]; acc += Pit[4 * i + j] * qdd[j]; }
            r[i] = -pib[i] - 2.0 * md->alpha * sd - acc;
            for (int c = 0; c < 2; ++c) {
                double s = 0.0;
                for (int j = 0; j < 4; ++j) s += Pit[4 * i + j] * W[4 * c + j];
                S[2 * i + c] = s;
            }
        }
        r[1] -= md->beta * md->beta * gap;
        if (solve2(S, r, lam)) return -1;
        for (int j = 0; j < 4; ++j) qdd[j] += W[j] * lam[0] + W[4 + j] * lam[1];
    }
    for (int j = 0; j < 4; ++j) { dy[j] = y[4 + j]; dy[4 + j] = qdd[j]; }
    dy[8] = md->P[4] * (y[6] * y[6] + y[7] * y[7]);                /* damper power b (L1'^2 + L2'^2) */
    if (aux) {
        double Jf[8], hf[2], Ft[2], yh;
        gen_grf(y, md->P, f, Jf, hf);
        for (int i = 0; i < 2; ++i) {
            Ft[i] = hf[i];
            for (int j = 0; j < 4; ++j) Ft[i] += Jf[4 * i + j] * qdd[j];
        }
        Ft[0] += md->Mtot * md->P[7] * md->P[8];                  /* - Mtot g_vec, g_vec = -g (sa, ca) */
        Ft[1] += md->Mtot * md->P[7] * md->P[9];
        aux[0] = Ft[0] - lam[0];
        aux[1] = Ft[1] - lam[1];
        aux[2] = lam[0];
        aux[3] = lam[1];
        aux[4] = gap;
        gen_hip_height(y, md->P, f, &yh);
        aux[5] = yh;
    }
    return 0;
}

/* ---- one Dormand-Prince 8(5,3) step: y1 = y0 + h sum b_i k_i, error norm as in scipy --------- */
static int dop_step(model_t *md, int phase, const double *y0, const double *f0, double hstep,
                    double *y1, double *f1, const double *scale_base, double rtol, double *errnorm)
{
    double K[DOP_STAGES + 1][NY], yt[NY];
    memcpy(K[0], f0, sizeof(double) * NY);
    for (int s = 1; s < DOP_STAGES; ++s) {
        for (int i = 0; i < NY; ++i) {
            double acc = 0.0;
            for (int j = 0; j < s; ++j) acc += DOP_A[DOP_STAGES * s + j] * K[j][i];
            yt[i] = y0[i] + hstep * acc;
        }
        if (rhs(md, phase, yt, K[s], NULL)) return -1;
    }
    for (int i = 0; i < NY; ++i) {
        double acc = 0.0;
        for (int j = 0; j < DOP_STAGES; ++j) acc += DOP_B[j] * K[j][i];
        y1[i] = y0[i] + hstep * acc;
        if (!isfinite(y1[i])) return -1;
    }
    if (rhs(md, phase, y1, K[DOP_STAGES], NULL)) return -1;
    memcpy(f1, K[DOP_STAGES], sizeof(double) * NY);
    if (errnorm) {
        double e5 = 0.0, e3 = 0.0;
        for (int i = 0; i < NY; ++i) {
            double a5 = 0.0, a3 = 0.0;
            for (int j = 0; j <= DOP_STAGES; ++j) { a5 += DOP_E5[j] * K[j][i]; a3 += DOP_E3[j] * K[j][i]; }
            const double sc = scale_base[i] + rtol * fmax(fabs(y0[i]), fabs(y1[i]));
            e5 += (a5 / sc) * (a5 / sc);
            e3 += (a3 / sc) * (a3 / sc);
        }
        *errnorm = (e5 == 0.0 && e3 == 0.0) ? 0.0 : fabs(hstep) * e5 / sqrt((e5 + 0.01 * e3) * NY);
    }
    return 0;
}

/* ---- event functions on a state -------------------------------------------------------------- */
enum { EV_GAP, EV_PSI, EV_N1 };

static double event_value(model_t *md, int phase, int which, const double *y)
{
    double dy[NY], aux[6];
    if (which == EV_PSI) return y[1];
    if (rhs(md, phase, y, dy, aux)) return NAN;
    return which == EV_GAP ? aux[4] : aux[1];
}

/* Locate the root of an event function inside the accepted step [0, h] from y0 by the Illinois
 * variant of regula falsi, each trial a true Dormand-Prince step from y0 (full order, no dense
 * output), to |dt| < 1e-13 s.  g0 = g(0) and g1 = g(h) bracket the root. Writes the state there. */
static int locate(model_t *md, int phase, int which, const double *y0, const double *f0, double h,
                  double g0, double g1, double *tau_out, double *yev)
{
    double a = 0.0, b = h, ga = g0, gb = g1, f1[NY], yt[NY];
    int side = 0;
    double tau = h;
    memcpy(yev, y0, sizeof(double) * NY);
    for (int it = 0; it < 200; ++it) {
        tau = (ga * b - gb * a) / (ga - gb);
        if (!(tau > a && tau < b)) tau = 0.5 * (a + b);
        if (dop_step(md, phase, y0, f0, tau, yt, f1, NULL, 0.0, NULL)) return -1;
        const double gt = event_value(md, phase, which, yt);
        if (!isfinite(gt)) return -1;
        memcpy(yev, yt, sizeof(double) * NY);
        if (gt == 0.0) break;
        if ((gt > 0) == (ga > 0)) {
            a = tau; ga = gt;
            if (side == -1) gb *= 0.5;
            side = -1;
        } else {
            b = tau; gb = gt;
            if (side == 1) ga *= 0.5;
            side = 1;
        }
        if (b - a < 1e-13) break;
    }
    *tau_out = tau;
    return 0;
}

/* ---- impact (MODEL.md 5.2): plastic, the swing foot's material contact point stops ----------- */
static int heel_strike(model_t *md, double *y, double *out)
{
    double f[6], Mq[16], Lc[16], Pit[8], pib[2], gap, W[8], S[4], r[2], lam[2];
    foot_terms(md, y, f);
    gen_mass_matrix(y, md->P, f, Mq);
    gen_contact2(y, md->P, f, Pit, pib, &gap);
    if (chol4(Mq, Lc)) return -1;
    for (int c = 0; c < 2; ++c) {
        double col[4] = {Pit[4 * c], Pit[4 * c + 1], Pit[4 * c + 2], Pit[4 * c + 3]};
        chol4_solve(Lc, col, W + 4 * c);
    }
    for (int i = 0; i < 2; ++i) {
        r[i] = 0.0;
        for (int j = 0; j < 4; ++j) r[i] -= Pit[4 * i + j] * y[4 + j];   /* -Pi^T q'- */
        for (int c = 0; c < 2; ++c) {
            double s = 0.0;
            for (int j = 0; j < 4; ++j) s += Pit[4 * i + j] * W[4 * c + j];
            S[2 * i + c] = s;
        }
    }
    if (solve2(S, r, lam)) return -1;                                  /* Lambda2, N s */
    double Tm = 0.0, Tp = 0.0, dq[4];
    for (int j = 0; j < 4; ++j) dq[j] = W[j] * lam[0] + W[4 + j] * lam[1];
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            Tm += 0.5 * y[4 + i] * Mq[4 * i + j] * y[4 + j];
            Tp += 0.5 * (y[4 + i] + dq[i]) * Mq[4 * i + j] * (y[4 + j] + dq[j]);
        }
    double Jf[8], hf[2];
    gen_grf(y, md->P, f, Jf, hf);
    for (int i = 0; i < 2; ++i) {                                     /* Lambda1 = sum m J dq' - Lambda2 */
        double s = 0.0;
        for (int j = 0; j < 4; ++j) s += Jf[4 * i + j] * dq[j];
        out[OUT_LAMBDA1 + i] = s - lam[i];
        out[OUT_LAMBDA2 + i] = lam[i];
    }
    for (int j = 0; j < 4; ++j) y[4 + j] += dq[j];
    out[OUT_DE_IMPACT] = Tm - Tp;
    return 0;
}

/* ---- sampling for time series ---------------------------------------------------------------- */
typedef struct {
    double *buf;
    int cap, n;
    double dt, next;     /* sample period (s); next sample time (s, step-local) */
    double t_offset;
} sampler_t;

static void sample(model_t *md, sampler_t *sp, int phase, double t, const double *y)
{
    if (!sp || !sp->buf || sp->n >= sp->cap) return;
    double dy[NY], aux[6];
    double *row = sp->buf + (long)sp->n * SAMPLE_WIDTH;
    rhs(md, phase, y, dy, aux);
    row[0] = t + sp->t_offset;
    row[1] = phase;
    memcpy(row + 2, y, sizeof(double) * NY);
    memcpy(row + 2 + NY, aux, sizeof(double) * 4);
    sp->n++;
}

/* ---- integrate one phase until its event ------------------------------------------------------
 * Returns STATUS_OK with the event state in y and time in *t, or a failure status. */
static int integrate_phase(model_t *md, int phase, double *y, double *t, const double *opt,
                           double *out, sampler_t *sp)
{
    const double rtol = opt[OPT_RTOL], atol = opt[OPT_ATOL];
    const double tmax = *t + (phase == PHASE_SSP ? opt[OPT_TMAX_SSP] : opt[OPT_TMAX_DSP]);
    double f0[NY], f1[NY], y1[NY], aux0[6], aux1[6], scale[NY];
    for (int i = 0; i < NY; ++i) scale[i] = atol;
    scale[8] = atol * 1e3;   /* E_damp is a quadrature in J: an absolute 1e-8 J is plenty */
    if (rhs(md, phase, y, f0, aux0)) return STATUS_INTERNAL;
    double hprop = opt[OPT_H0] > 0 ? opt[OPT_H0] : 1e-3;
    const double hmax = opt[OPT_HMAX] > 0 ? opt[OPT_HMAX] : 0.05;
    int rejected = 0;
    if (sp && sp->buf && sp->n == 0) sample(md, sp, phase, *t, y);
    for (long nstep = 0; nstep < 200000; ++nstep) {
        double h = fmin(hprop, hmax);
        int clamped = 0;
        if (sp && sp->buf && sp->next - *t < h * (1 + 1e-12)) {
            h = sp->next - *t;
            clamped = 1;
        }
        if (*t + h > tmax) h = tmax - *t + 1e-12;
        double err;
        if (dop_step(md, phase, y, f0, h, y1, f1, scale, rtol, &err)) {
            hprop *= 0.25; rejected = 1;
            if (hprop < 1e-12) return STATUS_INTERNAL;
            continue;
        }
        if (err > 1.0) {
            hprop = h * fmax(0.2, 0.9 * pow(err, -1.0 / 8.0));
            rejected = 1;
            if (hprop < 1e-12) return STATUS_INTERNAL;
            continue;
        }
        double fac = err == 0.0 ? 10.0 : fmin(10.0, 0.9 * pow(err, -1.0 / 8.0));
        if (rejected) fac = fmin(1.0, fac);
        if (!clamped || h * fac > hprop) hprop = h * fac;
        rejected = 0;
        out[OUT_NSTEPS] += 1;
        /* accepted step [t, t+h]: events */
        if (rhs(md, phase, y1, f1, aux1)) return STATUS_INTERNAL;
        const double tn = *t + h;
        if (phase == PHASE_SSP) {
            const double g0 = aux0[4], g1 = aux1[4];
            if (g1 < out[OUT_MIN_GAP] && y1[1] < 0) out[OUT_MIN_GAP] = g1;
            if (y[1] > 0.0 && y1[1] > 0.0 && g0 > 0.0 && g1 <= 0.0) {     /* eqs. 14-16 */
                double tau, yev[NY];
                if (locate(md, phase, EV_GAP, y, f0, h, g0, g1, &tau, yev)) return STATUS_INTERNAL;
                memcpy(y, yev, sizeof(y1));
                *t += tau;
                return STATUS_OK;
            }
            if (y[1] <= 0.0 && y1[1] > 0.0 && g1 <= 0.0 && g0 > 0.0) {
                /* the swing foot cleared and came down within one step as psi crossed 0: find where
                 * psi = 0, and strike after it if the foot was still clear there */
                double tau, yev[NY];
                if (locate(md, phase, EV_PSI, y, f0, h, y[1], y1[1], &tau, yev)) return STATUS_INTERNAL;
                const double gz = event_value(md, phase, EV_GAP, yev);
                if (gz > 0.0) {
                    double fz[NY], tau2, yev2[NY];
                    rhs(md, phase, yev, fz, NULL);
                    if (locate(md, phase, EV_GAP, yev, fz, h - tau, gz, g1, &tau2, yev2)) return STATUS_INTERNAL;
                    memcpy(y, yev2, sizeof(y1));
                    *t += tau + tau2;
                    return STATUS_OK;
                }
            }
            if (y[1] > 0.0 && y1[1] <= 0.0 && (g0 > 0.0 || g1 > 0.0)) { *t = tn; return STATUS_PSI_BACK; }
            if (aux1[1] < 0.0) { *t = tn; return STATUS_FLIGHT; }
            if (aux1[1] > out[OUT_PEAK_N_STANCE]) out[OUT_PEAK_N_STANCE] = aux1[1];
            if (aux1[1] > 0.05 * md->Mtot * md->P[7])
                out[OUT_MAX_FRICTION] = fmax(out[OUT_MAX_FRICTION], fabs(aux1[0] / aux1[1]));
            if (aux1[5] < opt[OPT_MIN_HIP]) { *t = tn; return STATUS_FALL; }
            if (tn >= tmax) { *t = tn; return STATUS_NO_HS; }
        } else {
            const double n0 = aux0[1], n1 = aux1[1];
            if (n1 <= 0.0 && n0 > 0.0) {                                 /* toe-off: N1 -> 0 */
                double tau, yev[NY];
                if (locate(md, phase, EV_N1, y, f0, h, n0, n1, &tau, yev)) return STATUS_INTERNAL;
                memcpy(y, yev, sizeof(y1));
                *t += tau;
                return STATUS_OK;
            }
            if (aux1[3] < 0.0) { *t = tn; return STATUS_LEAD_LIFT; }
            if (aux1[3] > out[OUT_PEAK_N2]) out[OUT_PEAK_N2] = aux1[3];
            const double nm = fmax(aux1[1], aux1[3]);
            if (nm > out[OUT_PEAK_N_STANCE]) out[OUT_PEAK_N_STANCE] = nm;
            for (int ft = 0; ft < 2; ++ft) {
                const double N = aux1[1 + 2 * ft], F = aux1[2 * ft];
                if (N > 0.05 * md->Mtot * md->P[7]) out[OUT_MAX_FRICTION] = fmax(out[OUT_MAX_FRICTION], fabs(F / N));
            }
            if (aux1[5] < opt[OPT_MIN_HIP]) { *t = tn; return STATUS_FALL; }
            if (tn >= tmax) { *t = tn; return STATUS_DSP_TIMEOUT; }
        }
        memcpy(y, y1, sizeof(y1));
        memcpy(f0, f1, sizeof(f1));
        memcpy(aux0, aux1, sizeof(aux1));
        *t = tn;
        if (clamped) {
            sample(md, sp, phase, *t, y);
            sp->next += sp->dt;
        }
    }
    return STATUS_INTERNAL;
}

static void init_model(model_t *md, const double *P, const double *opt)
{
    md->P = P;
    md->ra = P[10];
    md->rb = P[11];
    md->Mtot = P[0] + 2.0 * P[1];
    md->alpha = opt[OPT_BAUMGARTE];
    md->beta = opt[OPT_BAUMGARTE];
    md->nrhs = 0;
}

/* One step of the walker: x_in (8) at the start of single stance -> out (see OUT_* in the header).
 * samples (may be NULL): rows of SAMPLE_WIDTH at the period opt[OPT_SAMPLE_DT], step-local time. */
int rollover_step(const double *P, const double *opt, const double *x_in, double *out,
                  double *samples, int cap, int *nsamples)
{
    model_t md;
    init_model(&md, P, opt);
    memset(out, 0, sizeof(double) * OUT_SIZE);
    out[OUT_MIN_GAP] = INFINITY;
    double y[NY], t = 0.0;
    memcpy(y, x_in, sizeof(double) * 8);
    y[8] = 0.0;
    for (int i = 0; i < 8; ++i)
        if (!isfinite(y[i])) { out[OUT_STATUS] = STATUS_INTERNAL; return STATUS_INTERNAL; }
    sampler_t sp = {samples, cap, 0, opt[OPT_SAMPLE_DT], opt[OPT_SAMPLE_DT], 0.0};
    sampler_t *spp = (samples && cap > 0 && opt[OPT_SAMPLE_DT] > 0) ? &sp : NULL;
    int st = integrate_phase(&md, PHASE_SSP, y, &t, opt, out, spp);
    out[OUT_T_HS] = t;
    memcpy(out + OUT_X_HS_MINUS, y, sizeof(double) * 8);
    if (st == STATUS_OK) {
        if (heel_strike(&md, y, out)) st = STATUS_INTERNAL;
    }
    if (st == STATUS_OK) {
        memcpy(out + OUT_X_HS_PLUS, y, sizeof(double) * 8);
        out[OUT_EDAMP_SSP] = y[8];
        double dy[NY], aux[6];
        if (rhs(&md, PHASE_DSP, y, dy, aux)) st = STATUS_INTERNAL;
        else {
            out[OUT_N1_POST] = aux[1];
            out[OUT_N2_POST] = aux[3];
            out[OUT_PEAK_N2] = aux[3];
            out[OUT_PEAK_N_STANCE] = fmax(out[OUT_PEAK_N_STANCE], fmax(aux[1], aux[3]));
            /* Lambda1_y < 0 would lift the trailing foot during the impact. Below a tolerance
             * relative to the leading impulse the lift is a micro-bounce (velocity ~ |Lambda1|/Mtot)
             * that the finite N1 > 0 checked next closes at once; it is not a failure. */
            const double tol = opt[OPT_IMPULSE_TOL] * hypot(out[OUT_LAMBDA2], out[OUT_LAMBDA2 + 1]);
            if (out[OUT_LAMBDA1 + 1] < -tol) st = STATUS_NEG_IMPULSE;
            else if (aux[1] <= 0.0 || aux[3] <= 0.0) st = STATUS_NEG_IMPULSE;
        }
        if (spp) { sample(&md, spp, PHASE_DSP, t, y); }
    }
    if (st == STATUS_OK) {
        st = integrate_phase(&md, PHASE_DSP, y, &t, opt, out, spp);
        out[OUT_T_TO] = t;
        memcpy(out + OUT_X_TO, y, sizeof(double) * 8);
        out[OUT_EDAMP_TOTAL] = y[8];
        if (st == STATUS_OK && spp) sample(&md, spp, PHASE_DSP, t, y);
    }
    if (st == STATUS_OK) {
        /* leg swap T (eq. 24) in the ordering (theta, psi, L1, L2, rates) */
        const double *xt = out + OUT_X_TO;
        double *xn = out + OUT_X_NEXT;
        xn[0] = -xt[1]; xn[1] = -xt[0]; xn[2] = xt[3]; xn[3] = xt[2];
        xn[4] = -xt[5]; xn[5] = -xt[4]; xn[6] = xt[7]; xn[7] = xt[6];
    }
    out[OUT_FAIL_TIME] = t;
    out[OUT_NRHS] = (double)md.nrhs;
    out[OUT_STATUS] = st;
    if (nsamples) *nsamples = spp ? sp.n : 0;
    return st;
}

/* Right-hand side and ground forces at one state, for tests and outputs. */
int rollover_eval(const double *P, const double *opt, int phase, const double *x, double *dy, double *aux)
{
    model_t md;
    init_model(&md, P, opt);
    double y[NY];
    memcpy(y, x, sizeof(double) * 8);
    y[8] = 0.0;
    return rhs(&md, phase, y, dy, aux);
}

/* Many step maps at once (finite-difference Jacobian columns): x_in (n x 8) -> x_out (n x 8),
 * status (n), spread over `nthreads` POSIX threads created for this call only (none outlive it,
 * so a process may fork afterwards). The step map has no global state: rows are independent. */
typedef struct {
    const double *P, *opt, *x_in;
    double *x_out;
    int *status;
    int begin, end;
} batch_t;

static void *run_batch(void *arg)
{
    batch_t *b = (batch_t *)arg;
    double out[OUT_SIZE];
    for (int i = b->begin; i < b->end; ++i) {
        b->status[i] = rollover_step(b->P, b->opt, b->x_in + 8 * i, out, NULL, 0, NULL);
        memcpy(b->x_out + 8 * i, out + OUT_X_NEXT, sizeof(double) * 8);
    }
    return NULL;
}

int rollover_step_many(const double *P, const double *opt, int n, const double *x_in, double *x_out,
                       int *status, int nthreads)
{
    if (nthreads < 1) nthreads = 1;
    if (nthreads > 16) nthreads = 16;
    if (nthreads > n) nthreads = n > 0 ? n : 1;
    batch_t b[16];
    pthread_t th[16];
    int started[16] = {0};
    for (int k = 0; k < nthreads; ++k) {
        b[k] = (batch_t){P, opt, x_in, x_out, status, (int)((long)n * k / nthreads), (int)((long)n * (k + 1) / nthreads)};
        if (k > 0) started[k] = pthread_create(&th[k], NULL, run_batch, &b[k]) == 0;
    }
    run_batch(&b[0]);
    for (int k = 1; k < nthreads; ++k) {
        if (started[k]) pthread_join(th[k], NULL);
        else run_batch(&b[k]);               /* no thread to be had: do it here */
    }
    int bad = 0;
    for (int i = 0; i < n; ++i) bad |= status[i];
    return bad;
}
