"""The MATLAB/Octave script's loop for a discrete controller: the continuous
controller discretized by ``c2d`` with the design's method (Tustin prewarped at the
same frequency), checked against setpoint's discrete matrices; the plant sampled by
``c2d(..., 'zoh')`` with the dead time in whole samples; discrete margins
(``margin`` on L(z)), closed-loop poles and the sampled step (setpoint.design.closed_loop
and design.sampling compute the same in Python)."""

from __future__ import annotations

from ..render.quote import matlab_comment


def discrete_loop(w, lin, K, hw, iu: int, measured: list[int], reference: float, band: float,
                  t_final: float, settling) -> None:
    """``hw``: the design's HardwareReport (sample time, method, prewarp, the
    continuous controller); ``settling(w, t, y, yf, out)`` writes the settling time."""
    from .matlab import _mat, _num
    ts = K.sample_time
    iy = measured[0]
    im = "[" + " ".join(str(i + 1) for i in measured) + "]"
    w("")
    w(f"%% Discrete controller every Ts = {_num(ts)} (x[k+1] = Ak x[k] + Bk v[k], "
      "du[k] = Ck x[k] + Dk v[k], v = [r; dy])")
    w(f"Ts = {_num(ts)};")
    k = K.system
    w(f"Ak = {_mat(k.A)}; Bk = {_mat(k.B)}; Ck = {_mat(k.C)}; Dk = {_mat(k.D)};")
    w(f"nk = {K.order}; n = {lin.n}; iu = {iu + 1}; im = {im}; iy = {iy + 1};")
    Kc = getattr(hw, "continuous_controller", None) if hw is not None else None
    if Kc is not None:
        _c2d_check(w, Kc, hw)
    else:
        w("c2d_error = 0;   % the controller was given in z: nothing to discretize")
    delay = getattr(hw, "delay", 0.0) or 0.0
    comp = getattr(hw, "computation_delay", 0) or 0
    total = delay / ts + comp
    whole = int(round(total))
    w("")
    w("%% The plant sampled through a zero-order hold, the dead time in whole samples")
    w("b = B(:, iu); Cm = C(im, :); dm = D(im, iu);")
    w("Gd = c2d(ss(A, b, Cm, dm), Ts, 'zoh');")
    if abs(total - whole) > 1e-9:
        w(matlab_comment(f"the dead time is {total:g} samples: the script rounds it to "
                         f"{whole} (setpoint's own check splits the hold interval exactly)"))
    if whole:
        w(f"Gd = Gd * ss(tf(1, [1, zeros(1, {whole})], Ts));   "
          + matlab_comment(f"{whole} sample(s) of delay (dead time and computation)"))
    w("[Ad, bd, Cd, dd] = ssdata(Gd); c = Cd(1, :); d = dd(1, :);")
    w("Bkr = Bk(:, 1); Bky = Bk(:, 2:end); Dkr = Dk(:, 1); Dky = Dk(:, 2:end);")
    w("")
    w("%% Discrete margins of the loop broken at the plant input: L(z) = -K_y(z) G(z)")
    w("if nk > 0, Ky = ss(Ak, Bky, Ck, Dky, Ts); else, Ky = ss(Dky, Ts); end")
    w("Lo = -Ky * Gd;")
    w("% Every crossover on z = e^{jw Ts}, 0 < w < pi/Ts: sign changes on a dense grid, each")
    w("% refined by fzero; of several, the one nearest instability (as setpoint reports it)")
    w("% L from its state space (the polynomials of an 8th-order L(z) with poles near z = 1")
    w("% lose digits), one frequency at a time")
    w("[Al, Bl, Cl, Dl] = ssdata(Lo); nl = size(Al, 1);")
    w("Lat = @(x) arrayfun(@(v) Cl * ((exp(1i * v * Ts) * eye(nl) - Al) \\ Bl) + Dl, x);")
    w("wg = logspace(log10(pi / Ts) - 6, log10((1 - 1e-6) * pi / Ts), 20000); Lg = Lat(wg);")
    w("fm = @(x) log(abs(Lat(x))); fi = @(x) imag(Lat(x)); zo = optimset('TolX', 1e-15);")
    w("pms = []; wcs = []; gms = []; wps = [];")
    w("for k = find(diff(sign(log(abs(Lg)))) ~= 0)")
    w("  x = fzero(fm, [wg(k), wg(k + 1)], zo); wcs(end + 1) = x;")
    w("  pms(end + 1) = mod(180 + angle(Lat(x)) * 180 / pi + 180, 360) - 180;")
    w("end")
    w("for k = find(diff(sign(imag(Lg))) ~= 0)")
    w("  if real(Lg(k)) >= 0 && real(Lg(k + 1)) >= 0, continue; end")
    w("  x = fzero(fi, [wg(k), wg(k + 1)], zo);")
    w("  if real(Lat(x)) < 0, wps(end + 1) = x; gms(end + 1) = 1 / abs(Lat(x)); end")
    w("end")
    w("if isempty(gms), gm = Inf; wcg = NaN; else, [~, k] = min(abs(log(gms))); "
      "gm = gms(k); wcg = wps(k); end")
    w("if isempty(pms), pm = Inf; wcp = NaN; else, [~, k] = min(abs(pms)); "
      "pm = pms(k); wcp = wcs(k); end")
    w("")
    w("%% Discrete closed loop: z[k+1] = Acl z[k] + Bcl r")
    w("nd = size(Ad, 1); q = 1 / (1 - Dky * dd);")
    w("Ux = q * Dky * Cd; Uk = q * Ck; Ur = q * Dkr;")
    w("Acl = [Ad + bd * Ux, bd * Uk; Bky * (Cd + dd * Ux), Ak + Bky * dd * Uk];")
    w("Bcl = [bd * Ur; Bkr + Bky * dd * Ur];")
    w("Cu = [Ux, Uk]; Cy = [c, zeros(1, nk)] + d * Cu; Dy = d * Ur; Du = Ur;")
    w("closed_poles = eig(Acl);")
    w(f"r = {_num(reference)};   % reference step amplitude")
    w(f"band = {_num(band)};")
    w(f"t = (0:floor({_num(t_final)} / Ts + 1e-9))' * Ts;")
    w("zs = zeros(size(Acl, 1), 1); ylin = zeros(numel(t), 1);")
    w("for k = 1:numel(t), ylin(k) = Cy * zs + Dy * r; zs = Acl * zs + Bcl * r; end")
    w("yfinal = r * (Dy + Cy * ((eye(size(Acl)) - Acl) \\ Bcl));")
    settling(w, "t", "ylin", "yfinal", "ts_lin")
    w("overshoot_lin = max(0, max(sign(yfinal) * (ylin - yfinal))) / abs(yfinal);")
    w("ystep_toolbox = step(ss(Acl, Bcl, Cy, Dy, Ts) * r, t(end));")
    w("step_toolbox_error = max(abs(ystep_toolbox(1:numel(ylin)) - ylin));")


def _c2d_check(w, Kc, hw) -> None:
    """c2d of the continuous controller by the design's method, compared with
    setpoint's discrete one on the unit circle (realizations may differ)."""
    from .matlab import _mat, _num
    method = hw.method
    w(matlab_comment("the continuous controller the design discretized"))
    kc = Kc.system
    w(f"Akc = {_mat(kc.A)}; Bkc = {_mat(kc.B)}; Ckc = {_mat(kc.C)}; Dkc = {_mat(kc.D)};")
    w("if size(Akc, 1) > 0, Kcs = ss(Akc, Bkc, Ckc, Dkc); else, Kcs = ss(Dkc); end")
    if method == "tustin" and hw.prewarp:
        w(f"wp = {_num(hw.prewarp)};   % Tustin prewarped at the continuous crossover")
        w("if exist('OCTAVE_VERSION', 'builtin'), Kc2d = c2d(Kcs, Ts, 'prewarp', wp);")
        w("else, Kc2d = c2d(Kcs, Ts, c2dOptions('Method', 'tustin', 'PrewarpFrequency', wp)); end")
    else:
        w(f"Kc2d = c2d(Kcs, Ts, '{method}');")
    w("if nk > 0, Ks = ss(Ak, Bk, Ck, Dk, Ts); else, Ks = ss(Dk, Ts); end")
    w("zz = exp(1i * [0.01; 0.1; 0.5; 1; 2] * pi / Ts / 3);")
    w("c2d_error = 0;")
    w("for j = 1:size(Dk, 2)")
    w("  [n1, d1] = tfdata(tf(Kc2d(1, j)), 'v'); [n2, d2] = tfdata(tf(Ks(1, j)), 'v');")
    w("  g1 = polyval(n1, zz) ./ polyval(d1, zz); g2 = polyval(n2, zz) ./ polyval(d2, zz);")
    w("  c2d_error = max(c2d_error, max(abs(g1 - g2) ./ max(abs(g2), 1e-300)));")
    w("end")


def results(w) -> None:
    """The numbers the discrete loop prints (between the script's markers)."""
    w("fprintf('c2d_error %.17g\\n', c2d_error);")
    w("fprintf('gain_margin %.17g\\n', gm);")
    w("fprintf('gain_crossover %.17g\\n', wcg);")
    w("fprintf('phase_margin %.17g\\n', pm);")
    w("fprintf('phase_crossover %.17g\\n', wcp);")
    w("for k = 1:numel(closed_poles), fprintf('closed_pole %.17g %.17g\\n', "
      "real(closed_poles(k)), imag(closed_poles(k))); end")
    w("fprintf('settling_time %.17g\\n', ts_lin);")
    w("fprintf('overshoot %.17g\\n', overshoot_lin);")
    w("fprintf('step_toolbox_error %.17g\\n', step_toolbox_error);")

