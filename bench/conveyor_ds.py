"""The DiffSL model of the coupled conveyor (models/afc_fluid_coupling.model with the chain of
models/chain_sprocket.model), generated for a chain size n and a jam group: DiffSL has no loops
over an index with neighbours and no `mod`, so the text is written out by this script.

How the afc model's constructs are written in DiffSL (0.12):
- x[i+1], T[i-1] (the cyclic neighbours): products with constant sparse shift matrices, next_ij * x_j;
- sum(i in 1..n, F[i]): a product with a 1 x n matrix of ones, then its one element as a scalar;
- X[i] = mod((i-1)*l + x[i], L_chain): with a = (i-1)*l + x[i],
  X = a + L_chain*(1 - heaviside(a)) - L_chain*heaviside(a - L_chain), exactly mod for a in
  [-L_chain, 2*L_chain) (heaviside(0) = 1, so a = 0 and a = L_chain map to 0 as mod does). Over the
  jam run the chain moves about 25 m forwards and x[1] stays above -1e-6 m, so a stays in
  [-1e-6, L_chain + 25 m]; the bench checks that after every run (range_ok);
- `if c { a } else { b }` with c a comparison: c01*a + (1 - c01)*b with c01 = heaviside(...) (exactly
  0 or 1, so the product selects exactly): X >= L is heaviside(X - L), X < L is 1 - heaviside(X - L).
  At X = L exactly both agree with afc; only at e = 0 exactly (T = 0 either way) can the form differ.
- min(a, b) the same way: h*a + (1 - h)*b with h = heaviside(b - a) (a where a <= b, as afc's min;
  at a = b both are the same number), max(a, 0) as heaviside(a)*a, and so the tooth forces' ramp
  sat(q, 0, 1) = min(max(q, 0), 1) as h1*r + (1 - h1) with r = heaviside(q)*q, h1 = heaviside(1 - r):
  every selection is exact, so the smoothstep weight s*s*(3 - 2*s) is afc's to round-off;
- The shearer terms are left out: this scenario has v_sh = 0 (bench/jam.py checks the scenario has
  no v_sh input), and then r_sh = r_adv = 0, so near[i] multiplies zero, and der(X_sh) = 0. Snaking
  (snake = 0), blockage (blk = 0) and F_ext (0) are left out for the same reason.
- The fill schedule is interp1d over the scenario's points (linear, clamped at the ends, afc's
  schedule semantics); the jam mass is M_jam*heaviside(t - t_jam) (from t_jam on, as afc's step).
  With `inputs=True` fill and M_jam are inputs instead (the equivalence check sets them).
- tanh(v/v_eps): DiffSL's tanh gives NaN for arguments above about 355 (it overflows inside), so the
  argument is clamped to [-20, 20]; beyond 20, tanh is 1 in double precision anyway.
DiffSL names cannot hold underscores, so names are contracted. States in afc's order.

Two forms for the implicit methods (generate's `dae` and `scaled`):
- dae: the drives' sums of the n tooth forces make the two shaft rows of the Jacobian depend on every
  chain state, and a row that touches every column forces diffsol's Jacobian colouring to one colour
  per chain column (3460 Jacobian-vector products a Jacobian). With dae the sums are 2n algebraic
  states, the prefix sums S[i] = S[i-1] + F[i] (0 = S[i] - S[i-1] - F[i], a zero row of the mass
  matrix), and the shafts read S[n]: every row then has a few entries, so a few colours do. Index 1
  (each S[i] appears in its own equation with coefficient 1), consistent at y0 (tooth_forces).
- scaled: every state in units of its nominal size (jam.NOMINAL; SUM_NOMINAL for the sums), the
  physical quantity as nominal * state and each derivative divided by it, so that pydiffsol's one
  atol is absolute in each state's scale (afc's [integrator.nominal] with rtol = 0).
"""
import math

import numpy as np

import common as C
import jam as J

SUM_NOMINAL = 1e5        # N: the prefix sums' scale (a wrap's tooth forces add up to some 100 kN)


def tooth_forces(p, y):
    """The tooth forces F_MG[i], F_TG[i] at the state y (afc's order): the arrays common.chain_forces
    sums, taken from its two calls of ops.sum."""
    taken = []

    class Taking(C.NumpyChainOps):
        sum = staticmethod(lambda a: taken.append(np.asarray(a, float)) or np.sum(a))

    n = p.n
    C.chain_forces(Taking, p, y[21:21 + n], y[21 + n:21 + 2 * n], y[21 + 2 * n:], y[2], y[0], y[11] / p.mg.N, y[1], y[20] / p.tg.N,
                   0.0, 0.0, 0.0)
    return taken[0], taken[1]


def model_scale(n, dae=False, scaled=False):
    """Each model state's unit, in the model's order (afc's states, then in the DAE form the two
    prefix sums): its nominal size where scaled, else 1."""
    nominal = J.nominal_vector(n) if scaled else np.ones(21 + 3 * n)
    if not dae:
        return nominal
    return np.concatenate([nominal, np.full(2 * n, SUM_NOMINAL if scaled else 1.0)])


def model_state(p, s, dae=False, scaled=False):
    """The model's state for afc's state s: s, in the DAE form with the prefix sums consistent with
    it appended, each in its unit (model_scale)."""
    u = np.asarray(s, float)
    if dae:
        F_MG, F_TG = tooth_forces(p, u)
        u = np.concatenate([u, np.cumsum(F_MG), np.cumsum(F_TG)])
    return u / model_scale(p.n, dae, scaled)


def vec(values):
    return "{ " + ", ".join(repr(float(v)) for v in values) + " }"


def generate(n, jam, fill_points=None, t_jam=None, M_jam=None, inputs=False, y0=None, dae=False, scaled=False):
    """The DiffSL text; y0: the initial state (default: the model's, the chain at rest). dae: the two
    tooth-force sums as algebraic prefix sums (2n more states, see the module text); scaled: every
    state in units of its nominal size (jam.NOMINAL, SUM_NOMINAL for the sums), y = x / nominal."""
    p = C.ChainParams(n=n, jam=jam)
    y0 = p.x0() if y0 is None else y0
    mg, tg = p.mg, p.tg
    L = []
    w = L.append
    w(f"// Generated by bench/conveyor_ds.py: n = {n}, jam elements {jam}.")
    if inputs:
        w("in_i { fillin = 0.0, mjamin = 0.0 }")
    # Constants.
    consts = dict(k=p.k, c=p.c, kt=p.k_t, ct=p.c_t, m=p.m, delta=p.delta, l=p.l, lc=p.L_chain, lafc=p.L_afc,
                  lw=p.L_w, pcdh=p.PCD / 2, etasp=p.eta_sp, g=p.g, sina=p.sin_a, cosa=p.cos_a, muc=p.mu_c,
                  mucoal=p.mu_coal, mucb=p.mu_cb, veps=p.v_eps, ld=p.l_d, ts=p.T_s, ndelta=n * p.delta, leng=p.L_eng)
    for k_, v_ in consts.items():
        w(f"{k_} {{ {v_!r} }}")
    w(f"izero_i {vec(range(n))}")
    w(f"jam_i {vec(p.jam)}")
    w(f"last_i {vec([0.0] * (n - 1) + [1.0])}")
    w("next_ij { " + ", ".join(f"({i}, {(i + 1) % n}): 1.0" for i in range(n)) + " }")
    w("prev_ij { " + ", ".join(f"({i}, {(i - 1) % n}): 1.0" for i in range(n)) + " }")
    w(f"ones_ij {{ (0:1, 0:{n}): 1.0 }}")
    # Drive constants (motor per unit, shafts); mg carries half the MG sprocket, tg the whole TG one.
    dp = mg
    for k_, v_ in dict(wb=dp.w_b, tb=dp.T_b, rsta=dp.r_s, rrot=dp.r_r, xls=dp.x_ls, xlr=dp.x_lr, xmm=dp.x_M, mm=dp.M_m,
                       gbn=dp.N, be=dp.b_e, wd=dp.w_d, wsmall=dp.w_small, shold=dp.s_hold,
                       mtmg=mg.M_t, mttg=tg.M_t).items():
        w(f"{k_} {{ {v_!r} }}")
    for k_, v_ in zip(("da", "db", "dc", "dd"), C.TD_D):
        w(f"{k_} {{ {v_!r} }}")
    # States: (DiffSL name, index or index range in the model's state, derivative); the DAE form's
    # prefix sums S[i] = S[i-1] + F[i] of the tooth forces (S[0] = F[0]) after afc's states.
    drive = ["thm", "wm", "thv", "psqs", "psds", "psqr", "psdr", "tht", "wt"]
    o = 21
    states = [("thmg", 0, "wmg"), ("thtg", 1, "wtg"), ("xsh", 2, "0.0")]
    for k_, (pre, mt, tl) in enumerate((("a", "mtmg", "tloada"), ("b", "mttg", "tloadb"))):   # a = mg, b = tg
        d = [f"wm{pre}", f"(te{pre} - tfc{pre}) / mm", repr(2 * math.pi * 50.0),
             f"wb * (cos(thv{pre}) - rsta * iqs{pre})", f"wb * (-sin(thv{pre}) - rsta * ids{pre})",
             f"wb * (wr{pre} / wb * psdr{pre} - rrot * iqr{pre})", f"wb * (-wr{pre} / wb * psqr{pre} - rrot * idr{pre})",
             f"wt{pre}", f"(tfc{pre} - {tl} / gbn - be * wt{pre}) / {mt}"]
        states += [(f"{s}{pre}", 3 + 9 * k_ + j, d[j]) for j, s in enumerate(drive)]
    states += [("x", slice(o, o + n), "v_i"), ("v", slice(o + n, o + 2 * n), "dv_i"), ("ml", slice(o + 2 * n, o + 3 * n), "dm_i")]
    if dae:
        states += [("smgp", slice(o + 3 * n, o + 4 * n), "smgp_i - smgpprev_i - fmg_i"),
                   ("stgp", slice(o + 4 * n, o + 5 * n), "stgp_i - stgpprev_i - ftg_i")]
    u0, unit = model_state(p, y0, dae, scaled), model_scale(n, dae, scaled)
    scale = lambda ix: float(unit[ix.start] if isinstance(ix, slice) else unit[ix])   # one unit per block
    u = (lambda name: name + "u") if scaled else (lambda name: name)       # the state's own name
    for name, ix, _ in states:          # DiffSL's u_i takes a tensor's name, not a list, for a block
        if isinstance(ix, slice):
            w(f"{name}zero_i {vec(u0[ix])}")
    w("u_i {")
    for name, ix, _ in states:
        if isinstance(ix, slice):
            w(f"  ({ix.start}:{ix.stop}): {u(name)} = {name}zero_i,")
        else:
            w(f"  {u(name)} = {float(u0[ix])!r},")
    w("}")
    if dae:
        w("dudt_i {")
        for name, ix, _ in states:
            w(f"  ({ix.start}:{ix.stop}): d{name}dt = 0.0," if isinstance(ix, slice) else f"  d{name}dt = 0.0,")
        w("}")
        w("M_i {")
        for name, ix, _ in states[:-2]:
            w(f"  d{name}dt_i," if isinstance(ix, slice) else f"  d{name}dt,")
        w(f"  ({o + 3 * n}:{o + 5 * n}): 0.0,")       # the prefix sums' rows: algebraic
        w("}")
        # S[i-1] in row i; the explicit zero on the last diagonal gives the matrix its n x n shape.
        w("open_ij { " + ", ".join(f"({i}, {i - 1}): 1.0" for i in range(1, n)) + f", ({n - 1}, {n - 1}): 0.0 }}")
        w(f"lastrow_ij {{ (0, {n - 1}): 1.0 }}")
    if scaled:                          # the physical quantities from the scaled states
        for name, ix, _ in states:
            if isinstance(ix, slice):
                w(f"{name}_i {{ {scale(ix)!r} * {u(name)}_i }}")
            else:
                w(f"{name} {{ {scale(ix)!r} * {u(name)} }}")
    # Inputs as functions of t.
    if inputs:
        w("fill { fillin }")
        w("mjam { mjamin }")
    else:
        xs, ys = [q[0] for q in fill_points], [q[1] for q in fill_points]
        xs2, ys2 = [], []
        for a, b in zip(xs, ys):          # interp1d needs strictly increasing x: drop repeated points
            if xs2 and a <= xs2[-1]:
                continue
            xs2.append(a), ys2.append(b)
        w(f"fillx_i {vec(xs2)}")
        w(f"filly_i {vec(ys2)}")
        w("fill { interp1d(fillx_i, filly_i, t) }")
        w(f"mjam {{ {M_jam!r} * heaviside(t - {t_jam!r}) }}")
    # Chain.
    w("xn_i { next_ij * x_j }")
    w("vn_i { next_ij * v_j }")
    w("e_i { xn_i - x_i + last_i * ndelta }")
    w("tt_i { heaviside(e_i) * (k * e_i + c * (vn_i - v_i)) }")
    w("tp_i { prev_ij * tt_j }")
    w("aa_i { izero_i * l + x_i }")
    w("xx_i { aa_i + lc * (1.0 - heaviside(aa_i)) - lc * heaviside(aa_i - lc) }")
    w("wmg { wta / gbn }")
    w("wtg { wtb / gbn }")
    w("gapmg_i { izero_i * delta + pcdh * thmg - x_i }")
    w("gaptg_i { izero_i * delta + pcdh * thtg - x_i }")
    w("onmg_i { heaviside(xx_i - lafc) * (1.0 - heaviside(xx_i - (lafc + lw))) }")
    # The engagement ramps (common.engagement_ramp): s = sat(min(ua, ub)/L_eng, 0, 1), w = s^2*(3 - 2s).
    for sp, ua, ub in (("mg", "xx_i - lafc", "lafc + lw - xx_i"), ("tg", "xx_i - (lc - lw)", "lc - xx_i")):
        w(f"ua{sp}_i {{ {ua} }}")
        w(f"ub{sp}_i {{ {ub} }}")
        w(f"hmin{sp}_i {{ heaviside(ub{sp}_i - ua{sp}_i) }}")
        w(f"q{sp}_i {{ (hmin{sp}_i * ua{sp}_i + (1.0 - hmin{sp}_i) * ub{sp}_i) / leng }}")
        w(f"r{sp}_i {{ heaviside(q{sp}_i) * q{sp}_i }}")
        w(f"hone{sp}_i {{ heaviside(1.0 - r{sp}_i) }}")
        w(f"se{sp}_i {{ hone{sp}_i * r{sp}_i + (1.0 - hone{sp}_i) }}")
        w(f"weng{sp}_i {{ se{sp}_i * se{sp}_i * (3.0 - 2.0 * se{sp}_i) }}")
    w("fmg_i { onmg_i * heaviside(gapmg_i) * (wengmg_i * (kt * gapmg_i + ct * (pcdh * wmg - v_i))) }")
    w("ftg_i { heaviside(xx_i - (lc - lw)) * heaviside(gaptg_i) * (wengtg_i * (kt * gaptg_i + ct * (pcdh * wtg - v_i))) }")
    w("top_i { 1.0 - heaviside(xx_i - lafc) }")
    w("bot_i { heaviside(xx_i - (lafc + lw)) * (1.0 - heaviside(xx_i - (lc - lw))) }")
    w("mul_i { top_i * mucoal + (1.0 - top_i) * mucb }")
    w("madd_i { ml_i + jam_i * mjam }")
    w("mass_i { m + madd_i }")
    w("th_i { tanh(min(max(v_i / veps, -20.0), 20.0)) }")
    w("fg_i { (top_i - bot_i) * mass_i * g * sina }")
    w("ff_i { (top_i + bot_i) * (muc * m + mul_i * madd_i) * g * cosa * th_i }")
    w("dv_i { (tt_i - tp_i + fmg_i + ftg_i + fg_i - ff_i) / mass_i }")
    w("dm_i { -onmg_i * max(v_i, 0.0) * ml_i / ld }")
    if dae:                 # a contraction in its own tensor: DiffSL sums a whole expression over j
        w("smgpprev_i { open_ij * smgp_j }")
        w("stgpprev_i { open_ij * stgp_j }")
        w("smgv_i { lastrow_ij * smgp_j }")
        w("stgv_i { lastrow_ij * stgp_j }")
    else:
        w("smgv_i { ones_ij * fmg_j }")
        w("stgv_i { ones_ij * ftg_j }")
    w("smg { smgv_i }")
    w("stg { stgv_i }")
    w("tloada { pcdh * smg / etasp / 2.0 }")
    w("tloadb { pcdh * stg / etasp }")
    w("exv_i { ones_ij * exp(tt_j / ts) }")
    w("tmax { ts * log(exv_i) }")
    w("vsum_i { ones_ij * v_j }")
    w(f"vmean {{ vsum_i / {float(n)!r} }}")
    # Drives (fc_drive.model: induction_motor_em, fluid coupling with the pchip table, gearbox).
    h1, h2, h3 = 0.078, 0.672, 0.25
    for pre, mt in (("a", "mtmg"), ("b", "mttg")):
        P = lambda s: s + pre
        w(f"{P('psmq')} {{ xmm * ({P('psqs')} / xls + {P('psqr')} / xlr) }}")
        w(f"{P('psmd')} {{ xmm * ({P('psds')} / xls + {P('psdr')} / xlr) }}")
        w(f"{P('iqs')} {{ ({P('psqs')} - {P('psmq')}) / xls }}")
        w(f"{P('ids')} {{ ({P('psds')} - {P('psmd')}) / xls }}")
        w(f"{P('iqr')} {{ ({P('psqr')} - {P('psmq')}) / xlr }}")
        w(f"{P('idr')} {{ ({P('psdr')} - {P('psmd')}) / xlr }}")
        w(f"{P('wr')} {{ 2.0 * {P('wm')} }}")
        w(f"{P('te')} {{ ({P('psds')} * {P('iqs')} - {P('psqs')} * {P('ids')}) * tb }}")
        w(f"{P('sl')} {{ min(({P('wm')} - {P('wt')}) / max(abs({P('wm')}), wsmall), shold) }}")
        s_ = P('sl')
        w(f"{P('pa')} {{ {s_} * (da + {s_} * ((3.0 * (5122.0 / {h1}) - 2.0 * da - db) / {h1} + {s_} * (da + db - 2.0 * (5122.0 / {h1})) / ({h1} * {h1}))) }}")
        w(f"{P('sb')} {{ {s_} - 0.078 }}")
        w(f"{P('sc')} {{ {s_} - 0.75 }}")
        sb, sc = P('sb'), P('sc')
        w(f"{P('pb')} {{ 5122.0 + {sb} * (db + {sb} * ((3.0 * (7808.0 / {h2}) - 2.0 * db - dc) / {h2} + {sb} * (db + dc - 2.0 * (7808.0 / {h2})) / ({h2} * {h2}))) }}")
        w(f"{P('pc')} {{ 12930.0 + {sc} * (dc + {sc} * ((3.0 * (-1530.0 / {h3}) - 2.0 * dc - dd) / {h3} + {sc} * (dc + dd - 2.0 * (-1530.0 / {h3})) / ({h3} * {h3}))) }}")
        w(f"{P('tdc')} {{ {P('pc')} + heaviside(0.75 - {s_}) * ({P('pb')} - {P('pc')}) }}")
        w(f"{P('tdb')} {{ {P('tdc')} + heaviside(0.078 - {s_}) * ({P('pa')} - {P('tdc')}) }}")
        w(f"{P('td')} {{ {P('tdb')} + heaviside(-{s_}) * (da * {s_} - {P('tdb')}) }}")
        w(f"{P('tfc')} {{ fill * {P('td')} * ({P('wm')} / wd) * ({P('wm')} / wd) }}")
    w(f"out_i {{ tmax, tea, teb, wta / gbn, vmean, aa_i[0], aa_i[{n - 1}] }}")
    w("F_i {")
    for name, ix, deriv in states:
        w(f"  {deriv}," if scale(ix) == 1.0 else f"  ({deriv}) / {scale(ix)!r},")
    w("}")
    return "\n".join(L) + "\n"
