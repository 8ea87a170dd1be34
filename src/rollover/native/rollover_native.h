/* rollover_native.h -- indices shared by rollover_native.c and its ctypes wrapper (native.py). */
#pragma once

enum { PHASE_SSP = 0, PHASE_DSP = 1 };

/* step outcome; the Python side maps these onto rollover.errors.Status */
enum {
    STATUS_OK = 0,
    STATUS_NO_HS = 2,          /* no heel strike within OPT_TMAX_SSP of single stance */
    STATUS_FALL = 3,           /* hip below OPT_MIN_HIP */
    STATUS_LEAD_LIFT = 4,      /* leading foot lifts (N2 < 0) in double stance before toe-off */
    STATUS_FLIGHT = 5,         /* N1 < 0 in single stance */
    STATUS_DSP_TIMEOUT = 6,    /* double stance longer than OPT_TMAX_DSP */
    STATUS_INTERNAL = 8,       /* non-finite state, singular mass matrix, step size underflow */
    STATUS_NEG_IMPULSE = 9,    /* Lambda1_y < 0, or N1 or N2 <= 0 just after heel strike */
    STATUS_PSI_BACK = 11       /* swing leg fell back behind the hip (psi < 0) with the foot clear */
};

/* options vector */
enum {
    OPT_RTOL, OPT_ATOL, OPT_TMAX_SSP, OPT_TMAX_DSP, OPT_MIN_HIP, OPT_BAUMGARTE,
    OPT_H0, OPT_HMAX, OPT_SAMPLE_DT, OPT_IMPULSE_TOL, OPT_SIZE
};

/* output vector of one step */
enum {
    OUT_STATUS = 0,
    OUT_X_NEXT = 1,            /* 8: state after toe-off and leg swap (start of next step) */
    OUT_T_HS = 9,
    OUT_T_TO = 10,
    OUT_X_HS_MINUS = 11,       /* 8 */
    OUT_X_HS_PLUS = 19,        /* 8 */
    OUT_X_TO = 27,             /* 8: at toe-off, before the swap */
    OUT_LAMBDA2 = 35,          /* 2: HS impulse on the leading foot, N s, slope frame */
    OUT_LAMBDA1 = 37,          /* 2: HS impulse on the trailing foot */
    OUT_DE_IMPACT = 39,        /* J */
    OUT_EDAMP_SSP = 40,        /* J dissipated in the dampers during single stance */
    OUT_EDAMP_TOTAL = 41,      /* J over the whole step */
    OUT_PEAK_N2 = 42,          /* N: peak normal force on the leading foot over double stance */
    OUT_PEAK_N_STANCE = 43,    /* N: max N1 over SSP and max(N1, N2) over DSP */
    OUT_MAX_FRICTION = 44,     /* max |Fx/N| where N > 0.05 Mtot g */
    OUT_MIN_GAP = 45,          /* m: deepest swing-foot penetration (scuffing, ignored) */
    OUT_N1_POST = 46,          /* N just after HS */
    OUT_N2_POST = 47,
    OUT_NSTEPS = 48,
    OUT_NRHS = 49,
    OUT_FAIL_TIME = 50,
    OUT_SIZE = 51
};

/* one time-series sample: t, phase, y[9] (q, q', E_damp), F1x, F1y, F2x, F2y */
#define SAMPLE_WIDTH 15

int rollover_step(const double *P, const double *opt, const double *x_in, double *out,
                  double *samples, int cap, int *nsamples);
int rollover_eval(const double *P, const double *opt, int phase, const double *x, double *dy, double *aux);
int rollover_step_many(const double *P, const double *opt, int n, const double *x_in, double *x_out, int *status,
                       int nthreads);
