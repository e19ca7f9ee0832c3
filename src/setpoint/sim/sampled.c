/* The sampled-data closed loop, for setpoint (appended to dopri5.c, whose
 * sp_integrate it calls between events; setpoint.sim.sampled drives it).
 *
 * The plant is a model library whose controlled inputs are runtime slots
 * p[slot[j]]: the loop writes the held command there and integrates the
 * continuous plant up to the next event, never across one.  Events, all at
 * times t0 + k*Ts + offset computed afresh (never accumulated):
 *   snapshot   t0 + m*Ts - Ty[i]     the measured output i, delayed by Ty[i]
 *                                     (times before t0: the initial state)
 *   sample     t0 + k*Ts              the controller reads y, computes u[k]
 *   apply      t0 + (k+d)*Ts + Tu[j]  input j takes u[k] (zero-order hold;
 *                                     d the computation delay, Tu the dead time)
 * so a delay is exact: a ZOH command delayed by any T is piecewise constant
 * with known switch instants, and a delayed measurement is the plant's state
 * at a known earlier instant.  Events at one instant run in the order above;
 * the recorded values at an event time are the right limit (after it).
 *
 * The controller is discrete: x[k+1] = A x[k] + B v[k], du[k] = C x[k] + D v[k],
 * v = [r; y_q - ybar], then per command: u_c = ubar + du, saturation to
 * [min, max], rate limit |u - u_prev| <= rate*Ts, quantization to a multiple of
 * the resolution (round half away from zero), saturation again (a quantized
 * level past a limit is the limit).  Anti-windup: back-calculation adds
 * L (u - u_c) to x[k+1]; conditional integration keeps x[k+1] = x[k] while a
 * command is past a limit and the update would push it further out.
 * setpoint.export.c_controller writes the same arithmetic, in the same order,
 * as the C controller a user runs on the target.
 */

typedef struct {
    int nk, ne, nc;         /* controller order, inputs v = [r; y], outputs (commands) */
    int nsamp;              /* samples k = 0 .. nsamp-1 */
    int delay;              /* computation delay: 0 or 1 sample */
    int antiwindup;         /* 0 none, 1 back-calculation, 2 conditional integration */
    double Ts;
    const double *ctrl;     /* A (nk x nk), B (nk x ne), C (nc x nk), D (nc x ne), L (nk x nc) */
    const int *src;         /* per input of v: -1 - i for reference i, else the output's record index */
    const double *ybar, *yres, *ydelay;                    /* per input of v (0: none) */
    const int *slot;        /* per command: the p slot of the plant input */
    const double *ubar, *umin, *umax, *urate, *ures, *udelay;   /* per command (0 rate/res: none) */
} sp_loop;

int sp_sampled_abi(void) { return 1; }

static double sp_quantize(double v, double q) { return q > 0 ? q * round(v / q) : v; }

static double sp_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* u[k] from v[k]: the commands (limited) in u, unlimited in uc, x advanced */
static void sp_control(const sp_loop *L, double *xk, const double *v, double *uprev,
                       double *u, double *uc) {
    const int nk = L->nk, ne = L->ne, nc = L->nc;
    const double *A = L->ctrl, *B = A + nk * nk, *C = B + nk * ne, *D = C + nc * nk,
                 *G = D + nc * ne;
    double xn[nk > 0 ? nk : 1];
    int freeze = 0;
    for (int j = 0; j < nc; j++) {
        double du = 0.0;
        for (int c = 0; c < nk; c++) du += C[j * nk + c] * xk[c];
        for (int c = 0; c < ne; c++) du += D[j * ne + c] * v[c];
        double w = L->ubar[j] + du, s = sp_clamp(w, L->umin[j], L->umax[j]);
        if (L->urate[j] > 0) {
            double step = L->urate[j] * L->Ts;
            s = sp_clamp(s, uprev[j] - step, uprev[j] + step);
        }
        s = sp_clamp(sp_quantize(s, L->ures[j]), L->umin[j], L->umax[j]);
        uc[j] = w;
        u[j] = uprev[j] = s;
    }
    for (int r = 0; r < nk; r++) {
        double s = 0.0;
        for (int c = 0; c < nk; c++) s += A[r * nk + c] * xk[c];
        for (int c = 0; c < ne; c++) s += B[r * ne + c] * v[c];
        if (L->antiwindup == 1)
            for (int j = 0; j < nc; j++) s += G[r * nc + j] * (u[j] - uc[j]);
        xn[r] = s;
    }
    if (L->antiwindup == 2)
        for (int j = 0; j < nc; j++) {
            double out = uc[j] > L->umax[j] ? 1.0 : (uc[j] < L->umin[j] ? -1.0 : 0.0);
            double grow = 0.0;
            for (int c = 0; c < nk; c++) grow += C[j * nk + c] * (xn[c] - xk[c]);
            if (out * grow > 0) freeze = 1;
        }
    if (!freeze)
        for (int r = 0; r < nk; r++) xk[r] = xn[r];
}

/* One run.  p: the run's parameters (np of them; room for np + nq + 1), ref: its
 * references; tg[0..npts-1] the output grid (tg[0] = t0, tg[npts-1] the end).
 * Writes the plant state and the record (outputs, then applied inputs) at the grid
 * points reached (xout, yout, *nout), and per sample k: the command u[k] (ucmd),
 * the unlimited ubar + du[k] (uraw), v[k] (vout) and x[k] (xkout).  Workspace:
 * snap (nsamp x ne), lg (npts + 2), lx ((npts + 2) x n).  Returns dopri5's status. */
int sp_sampled(const sp_model *m, const double *pin, const sp_loop *L, const double *ref,
               const double *x0, int npts, const double *tg, const double *opt,
               double *xout, double *yout, int *nout, double *ucmd, double *uraw,
               double *vout, double *xkout, double *snap, double *lg, double *lx,
               double *tfail, volatile int *stop) {
    const int n = m->n, ny = m->ny, nk = L->nk, ne = L->ne, nc = L->nc, ns = L->nsamp;
    const double t0 = tg[0], tf = tg[npts - 1], Ts = L->Ts;
    /* the times compared lie in [t0, tf]: a Ts far past the run must not widen the
     * tolerance (Ts = 1e16 made it 142 s and ended a 30 s run at its start, "ok") */
    const double tol = 64 * 2.220446049250313e-16
                     * fmax(fmax(fabs(t0), fabs(tf)), fmin(Ts, tf - t0));
    const size_t size = sizeof(double) * (size_t)n;
    double p[m->np + m->nq + 1], x[n], rec[ny > 0 ? ny : 1], xk[nk > 0 ? nk : 1];
    double uprev[nc > 0 ? nc : 1], v[ne > 0 ? ne : 1], h = 0.0;
    int next_apply[nc > 0 ? nc : 1], next_snap[ne > 0 ? ne : 1], ks = 0, io = 0;
    double t = t0;

    memcpy(p, pin, sizeof(double) * (size_t)m->np);
    for (int j = 0; j < nc; j++) {
        p[L->slot[j]] = L->ubar[j];
        uprev[j] = L->ubar[j];
        next_apply[j] = 0;
    }
    for (int i = 0; i < ne; i++) next_snap[i] = 0;
    for (int r = 0; r < nk; r++) xk[r] = 0.0;
    m->setup(p);
    memcpy(x, x0, size);
    *nout = 0;
    *tfail = t0;
    if (!sp_finite(n, x)) return SP_BADINIT;
    for (;;) {
        int changed = 0;
        /* snapshots of delayed measurements due now */
        for (int i = 0; i < ne; i++) {
            if (L->src[i] < 0 || !(L->ydelay[i] > 0)) continue;
            while (next_snap[i] < ns && t0 + next_snap[i] * Ts - L->ydelay[i] <= t + tol) {
                m->record(t, x, p, L->ctrl, rec);
                snap[(long)next_snap[i] * ne + i] = rec[L->src[i]];
                next_snap[i]++;
            }
        }
        /* the sample due now */
        if (ks < ns && t0 + ks * Ts <= t + tol) {
            m->record(t, x, p, L->ctrl, rec);
            for (int i = 0; i < ne; i++) {
                int s = L->src[i];
                double y = s < 0 ? 0.0
                         : (L->ydelay[i] > 0 ? snap[(long)ks * ne + i] : rec[s]);
                v[i] = s < 0 ? ref[-1 - s] : sp_quantize(y, L->yres[i]) - L->ybar[i];
            }
            memcpy(xkout + (long)ks * nk, xk, sizeof(double) * (size_t)nk);
            memcpy(vout + (long)ks * ne, v, sizeof(double) * (size_t)ne);
            sp_control(L, xk, v, uprev, ucmd + (long)ks * nc, uraw + (long)ks * nc);
            ks++;
        }
        /* commands that reach the plant now */
        for (int j = 0; j < nc; j++)
            while (next_apply[j] < ks
                   && t0 + (next_apply[j] + L->delay) * Ts + L->udelay[j] <= t + tol) {
                p[L->slot[j]] = ucmd[(long)next_apply[j] * nc + j];
                next_apply[j]++;
                changed = 1;
            }
        if (changed) m->setup(p);
        /* grid points at this instant: the right limit */
        while (io < npts && tg[io] <= t + tol) {
            memcpy(xout + (long)io * n, x, size);
            m->record(tg[io], x, p, L->ctrl, yout + (long)io * ny);
            io++;
        }
        *nout = io;
        if (t >= tf - tol) return SP_OK;
        if (stop && *stop) { *tfail = t; return SP_STOPPED; }
        /* the next event */
        double tn = tf;
        if (ks < ns) tn = fmin(tn, t0 + ks * Ts);
        for (int j = 0; j < nc; j++)
            if (next_apply[j] < ns)
                tn = fmin(tn, t0 + (next_apply[j] + L->delay) * Ts + L->udelay[j]);
        for (int i = 0; i < ne; i++)
            if (L->src[i] >= 0 && L->ydelay[i] > 0 && next_snap[i] < ns)
                tn = fmin(tn, t0 + next_snap[i] * Ts - L->ydelay[i]);
        /* integrate to it, through the grid points strictly inside */
        int nl = 1, got = 0;
        lg[0] = t;
        for (int g = io; g < npts && tg[g] < tn - tol; g++) lg[nl++] = tg[g];
        lg[nl++] = tn;
        int status = sp_integrate(m, p, L->ctrl, x, nl, lg, 0, 0, opt, lx, &got, tfail,
                                  stop, &h);
        for (int g = 1; g < got && g < nl - 1; g++) {
            memcpy(xout + (long)io * n, lx + (long)g * n, size);
            m->record(tg[io], lx + (long)g * n, p, L->ctrl, yout + (long)io * ny);
            io++;
        }
        *nout = io;
        if (status != SP_OK) return status;
        memcpy(x, lx + (long)(nl - 1) * n, size);
        t = tn;
    }
}
