/* Dormand–Prince 5(4) with Hairer's dense output, for setpoint.
 *
 * This file is appended to generated code that defines
 *   SP_N   number of states (plant + controller)
 *   SP_NY  number of recorded values (outputs, then inputs)
 *   SP_NP, SP_NQ  runtime parameters, and constants derived from them per run
 *   static void sp_setup(double *p);   p[SP_NP + j] from p[0 .. SP_NP-1]
 *   static void sp_rhs(double t, const double *x, const double *p,
 *                      const double *k, double *dx);
 *   static void sp_record(double t, const double *x, const double *p,
 *                         const double *k, double *y);
 * so one translation unit holds the model and the integrator and the
 * compiler can inline the right-hand side into the stages.
 *
 * Step-size control and the dense output follow Hairer, Nørsett & Wanner,
 * "Solving ODEs I" (the DOPRI5 code): error norm sqrt(mean((e/sk)^2)) with
 * sk = atol + rtol*max(|y0|,|y1|), Lund stabilization beta = 0.04.
 * Breakpoints (the t0 of step(t - t0) inputs) end a step exactly; the stages
 * at a breakpoint see the left limit (t just below it), the next step the
 * right limit, so a step input costs no rejected steps and no accuracy.
 */
#include <math.h>
#include <string.h>

enum {
    SP_OK = 0, SP_NONFINITE = 1, SP_BLOWUP = 2, SP_UNDERFLOW = 3,
    SP_MAXSTEPS = 4, SP_STOPPED = 5, SP_BADINIT = 6
};

#define SP_SAFE 0.9
#define SP_BETA 0.04
#define SP_EXPO1 (0.2 - SP_BETA * 0.75)
#define SP_FACC1 5.0    /* 1/fac1: h shrinks at most 5x per step */
#define SP_FACC2 0.1    /* 1/fac2: h grows at most 10x per step */

static int sp_finite(const double *v) {
    for (int i = 0; i < SP_N; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static double sp_hinit(double t, const double *x, const double *f0, const double *p,
                       const double *k, double rtol, double atol, double hmax, double tleft) {
    double dnf = 0.0, dny = 0.0, h, x1[SP_N], f1[SP_N], der2 = 0.0, der12, h1;
    for (int i = 0; i < SP_N; i++) {
        double sk = atol + rtol * fabs(x[i]);
        dnf += (f0[i] / sk) * (f0[i] / sk);
        dny += (x[i] / sk) * (x[i] / sk);
    }
    h = (dnf <= 1e-10 || dny <= 1e-10) ? 1e-6 : sqrt(dny / dnf) * 0.01;
    if (h > hmax) h = hmax;
    for (int i = 0; i < SP_N; i++) x1[i] = x[i] + h * f0[i];
    sp_rhs(t + h < tleft ? t + h : tleft, x1, p, k, f1);
    if (!sp_finite(f1)) return h * 0.01;
    for (int i = 0; i < SP_N; i++) {
        double sk = atol + rtol * fabs(x[i]);
        der2 += ((f1[i] - f0[i]) / sk) * ((f1[i] - f0[i]) / sk);
    }
    der2 = sqrt(der2) / h;
    der12 = fmax(fabs(der2), sqrt(dnf));
    h1 = der12 <= 1e-15 ? fmax(1e-6, h * 1e-3) : pow(0.01 / der12, 0.2);
    h = fmin(100.0 * h, h1);
    return fmin(h, hmax);
}

/* One run on the grid tg[0..npts-1] (tg[0] is the initial time).
 * Writes the state at every grid point reached into xout (npts x SP_N) and
 * the number of points written into *nout; returns a status code and the
 * time of failure in *tfail. */
static int sp_integrate(const double *p, const double *k, const double *x0,
                        int npts, const double *tg, const double *brk, int nbrk,
                        const double *opt, double *xout, int *nout, double *tfail,
                        volatile int *stop) {
    const double rtol = opt[0], atol = opt[1], blowup = opt[3];
    const long maxsteps = (long)opt[4];
    const double t0 = tg[0], tf = tg[npts - 1];
    const double hmax = opt[2] > 0 ? opt[2] : (tf - t0);
    static const double
        c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9,
        a21 = 1.0 / 5,
        a31 = 3.0 / 40, a32 = 9.0 / 40,
        a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9,
        a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729,
        a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
        a65 = -5103.0 / 18656,
        a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784,
        a76 = 11.0 / 84,
        e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
        e6 = 22.0 / 525, e7 = -1.0 / 40,
        d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
        d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
        d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;
    double x[SP_N], y1[SP_N], ys[SP_N];
    double k1[SP_N], k2[SP_N], k3[SP_N], k4[SP_N], k5[SP_N], k6[SP_N], k7[SP_N];
    double t = t0, h, facold = 1e-4, tb, tbl;
    int io = 0, ib = 0, reject = 0, last;
    long nstep = 0;

    memcpy(x, x0, sizeof x);
    *tfail = t0;
    while (ib < nbrk && brk[ib] <= t0) ib++;
    tb = ib < nbrk && brk[ib] < tf ? brk[ib] : tf;
    tbl = nextafter(tb, t0);
    if (!sp_finite(x)) { *nout = 0; return SP_BADINIT; }
    memcpy(xout, x, sizeof x);
    io = 1;
    *nout = 1;
    sp_rhs(t, x, p, k, k1);
    if (!sp_finite(k1)) return SP_NONFINITE;
    h = sp_hinit(t, x, k1, p, k, rtol, atol, hmax, tbl);

    while (t < tf) {
        if (++nstep > maxsteps) { *tfail = t; return SP_MAXSTEPS; }
        if ((nstep & 255) == 0 && stop && *stop) { *tfail = t; return SP_STOPPED; }
        last = 0;
        if (t + 1.01 * h >= tb) { h = tb - t; last = 1; }
        if (!(h > 16.0 * 2.220446049250313e-16 * fmax(fabs(t), 1e-300))) {
            *tfail = t; return SP_UNDERFLOW;
        }
        double ts;
        for (int i = 0; i < SP_N; i++) ys[i] = x[i] + h * a21 * k1[i];
        sp_rhs(t + c2 * h, ys, p, k, k2);
        for (int i = 0; i < SP_N; i++) ys[i] = x[i] + h * (a31 * k1[i] + a32 * k2[i]);
        sp_rhs(t + c3 * h, ys, p, k, k3);
        for (int i = 0; i < SP_N; i++)
            ys[i] = x[i] + h * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
        sp_rhs(t + c4 * h, ys, p, k, k4);
        for (int i = 0; i < SP_N; i++)
            ys[i] = x[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
        ts = t + c5 * h;
        sp_rhs(ts < tbl ? ts : tbl, ys, p, k, k5);
        for (int i = 0; i < SP_N; i++)
            ys[i] = x[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i]
                                + a65 * k5[i]);
        ts = last ? tbl : t + h;
        sp_rhs(ts, ys, p, k, k6);
        for (int i = 0; i < SP_N; i++)
            y1[i] = x[i] + h * (a71 * k1[i] + a73 * k3[i] + a74 * k4[i] + a75 * k5[i]
                                + a76 * k6[i]);
        sp_rhs(ts, y1, p, k, k7);

        double err = 0.0;
        int bad = 0;
        for (int i = 0; i < SP_N; i++) {
            double ei = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i]
                             + e7 * k7[i]);
            double sk = atol + rtol * fmax(fabs(x[i]), fabs(y1[i]));
            double q = ei / sk;
            if (!isfinite(q) || !isfinite(y1[i])) bad = 1;
            err += q * q;
        }
        if (bad) {
            /* A NaN or Inf in a stage: maybe a trial point left the domain
             * (sqrt of a negative); shrink and retry, and report it once
             * the step cannot shrink further. */
            h *= 0.25;
            reject = 1;
            if (!(h > 16.0 * 2.220446049250313e-16 * fmax(fabs(t), 1e-300))) {
                *tfail = t; return SP_NONFINITE;
            }
            continue;
        }
        err = sqrt(err / SP_N);
        double fac11 = pow(err, SP_EXPO1), hnew;
        if (err <= 1.0) {
            double fac = fac11 / pow(facold, SP_BETA);
            fac = fmax(SP_FACC2, fmin(SP_FACC1, fac / SP_SAFE));
            hnew = h / fac;
            facold = fmax(err, 1e-4);
            double tnew = last ? tb : t + h;
            /* dense output on the grid points in (t, tnew] */
            while (io < npts && tg[io] <= tnew) {
                double th = (tg[io] - t) / h, th1 = 1.0 - th;
                double *o = xout + (long)io * SP_N;
                for (int i = 0; i < SP_N; i++) {
                    double ydiff = y1[i] - x[i];
                    double bspl = h * k1[i] - ydiff;
                    double r4 = ydiff - h * k7[i] - bspl;
                    double r5 = h * (d1 * k1[i] + d3 * k3[i] + d4 * k4[i] + d5 * k5[i]
                                     + d6 * k6[i] + d7 * k7[i]);
                    o[i] = x[i] + th * (ydiff + th1 * (bspl + th * (r4 + th1 * r5)));
                }
                io++;
            }
            *nout = io;
            memcpy(x, y1, sizeof x);
            memcpy(k1, k7, sizeof k1);
            t = tnew;
            for (int i = 0; i < SP_N; i++)
                if (fabs(x[i]) > blowup) { *tfail = t; return SP_BLOWUP; }
            if (last && t < tf) {
                /* crossed a breakpoint: restart from the right limit */
                ib++;
                while (ib < nbrk && brk[ib] <= t) ib++;
                tb = ib < nbrk && brk[ib] < tf ? brk[ib] : tf;
                tbl = nextafter(tb, t);
                sp_rhs(t, x, p, k, k1);
                if (!sp_finite(k1)) { *tfail = t; return SP_NONFINITE; }
            }
            if (reject) hnew = fmin(hnew, h);
            reject = 0;
            h = fmin(hnew, hmax);
        } else {
            hnew = h / fmin(SP_FACC1, fac11 / SP_SAFE);
            reject = 1;
            h = hnew;
        }
    }
    return SP_OK;
}

/* nrun runs: parameters P (nrun x pstride), controller arrays K (stride
 * kstride, 0 = shared), initial states X0 (stride xstride, 0 = shared).
 * Outputs: X (nrun x npts x SP_N), Y (nrun x npts x SP_NY), status, tfail,
 * nout per run.  *done counts finished runs (read by a progress bar);
 * a nonzero *stop ends the batch early (Ctrl-C). */
int sp_batch(int nrun, const double *P, int pstride, const double *K, int kstride,
             const double *X0, int xstride, int npts, const double *tg,
             const double *brk, int nbrk, const double *opt,
             double *X, double *Y, int *status, double *tfail, int *nout,
             volatile int *stop, volatile int *done) {
    int r;
    for (r = 0; r < nrun; r++) {
        if (stop && *stop) break;
        const double *k = K + (long)r * kstride;
        /* the run's parameters, then the constants derived from them (sp_setup) */
        double p[SP_NP + SP_NQ + 1];
        memcpy(p, P + (long)r * pstride, sizeof(double) * SP_NP);
        sp_setup(p);
        double *xo = X + (long)r * npts * SP_N, *yo = Y + (long)r * npts * SP_NY;
        status[r] = sp_integrate(p, k, X0 + (long)r * xstride, npts, tg, brk, nbrk, opt,
                                 xo, nout + r, tfail + r, stop);
        for (int i = 0; i < nout[r]; i++)
            sp_record(tg[i], xo + (long)i * SP_N, p, k, yo + (long)i * SP_NY);
        if (done) (*done)++;
    }
    return r;
}

int sp_nstates(void) { return SP_N; }
int sp_nrecord(void) { return SP_NY; }
