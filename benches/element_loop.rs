//! The cost per chain element of the generated right-hand side of `chain_sprocket` (n = 1730) and of
//! its Jacobian, side by side with the same rhs in the plain form and hand-written loops of the same
//! equations, at two states: the chain at rest (every element's friction `tanh(v/v_eps)` in its
//! computed range) and the chain running at 1.65 m/s (every element's friction saturated). Run with
//! `cargo bench --bench element_loop`.
//!
//! `generated rhs` is the product's vector form (the loop in blocks of passes, AVX2 where the
//! processor has it: `codegen::emit::Options::vector_loops`); `generated, plain` is the same model
//! emitted one row per iteration for the x86-64 baseline, as every rhs was before the vector form
//! (built as `generated::fixtures::chain_sprocket_plain`), checked to give the same bits.
//!
//! The hand-written loops, each checked against the generated rhs first:
//! - `hand, libm tanh`: the equations as one would write them in Rust, one tension per link carried
//!   to the next element, `f64::tanh`;
//! - `hand, runtime tanh`: the same with `afc_runtime::tanh` (the generated code's, which answers
//!   the saturated range inline and equals `f64::tanh` to the bit): the difference between the two
//!   is what the inline range is worth;
//! - `hand, split`: the loop split so that its main pass has no call and no carried value (the
//!   tensions and the friction's tanh in passes of their own, into scratch arrays), the form a
//!   compiler can vectorise: what the machine can do with these equations.
//!
//! Every time is the median of 41 interleaved rounds, so that the machine's drift hits all rows
//! alike; quote the ratios.

use std::hint::black_box;

use generated::chain_sprocket as cs;
use generated::fixtures::chain_sprocket_plain as plain;

mod timing;

/// The model's inputs, in its order: theta_MG, w_MG, theta_TG, w_TG, v_sh, M_jam, r_blk, F_jam.
struct Inputs {
    theta_mg: f64,
    w_mg: f64,
    theta_tg: f64,
    w_tg: f64,
    v_sh: f64,
    m_jam: f64,
    r_blk: f64,
    f_jam: f64,
}

impl Inputs {
    fn of(u: &[f64]) -> Self {
        Inputs {
            theta_mg: u[0],
            w_mg: u[1],
            theta_tg: u[2],
            w_tg: u[3],
            v_sh: u[4],
            m_jam: u[5],
            r_blk: u[6],
            f_jam: u[7],
        }
    }
}

/// What every element's equations read that does not depend on the element: models/chain_sprocket.model's
/// `let`s, computed once.
struct Shared {
    n: usize,
    delta: f64,
    l: f64,
    l_chain: f64,
    l_w: f64,
    sin_a: f64,
    cos_a: f64,
    l_d: f64,
    r_sh: f64,
    r_adv: f64,
}

impl Shared {
    fn of(p: &cs::Params, u: &Inputs) -> Self {
        let l_w = std::f64::consts::PI * p.PCD / 2.0;
        let l_chain = 2.0 * p.L_afc + 2.0 * l_w;
        let n = p.n as usize;
        let h = if u.v_sh >= 0.0 { p.eta_l * p.H_cut } else { p.H_flit };
        let r_adv =
            if u.v_sh < 0.0 { (1.0 - p.eta_l) * p.rho_c * p.H_cut * p.w_web * u.v_sh.abs() } else { 0.0 };
        Shared {
            n,
            delta: p.F_pre / p.k,
            l: l_chain / p.n,
            l_chain,
            l_w,
            sin_a: p.grad / (1.0 + p.grad * p.grad).sqrt(),
            cos_a: 1.0 / (1.0 + p.grad * p.grad).sqrt(),
            l_d: l_w / (1.0 / p.f_cb).ln(),
            r_sh: p.rho_c * p.w_web * u.v_sh.abs() * h,
            r_adv,
        }
    }
}

/// Link tension between element `i` and the next (the last link closes the loop).
#[inline(always)]
fn tension(p: &cs::Params, s: &Shared, xs: &[f64], vs: &[f64], i: usize) -> f64 {
    let (j, close) = if i + 1 == s.n { (0, s.n as f64 * s.delta) } else { (i + 1, 0.0) };
    let e = xs[j] - xs[i] + close;
    if e >= 0.0 {
        p.k * e + p.c * (vs[j] - vs[i])
    } else {
        0.0
    }
}

/// Everything of element `i`'s equations but the two tensions: (the force on it without the
/// tensions, its mass, its load's rate).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn element(
    p: &cs::Params,
    s: &Shared,
    u: &Inputs,
    x_sh: f64,
    i: usize,
    x: f64,
    v: f64,
    m_load: f64,
    th: f64,
) -> (f64, f64, f64) {
    let j = i as f64;
    let y = j * s.l + x;
    let big_x = y - afc_runtime::floor(y / s.l_chain) * s.l_chain;
    let (l_afc, l_w, l_chain) = (p.L_afc, s.l_w, s.l_chain);
    let sat = |z: f64| z.clamp(0.0, 1.0);
    let on_mg = big_x >= l_afc && big_x < l_afc + l_w;
    let on_tg = big_x >= l_chain - l_w;
    let top = big_x < l_afc;
    let s_mg = sat((big_x - l_afc).min(l_afc + l_w - big_x) / p.L_eng);
    let s_tg = sat((big_x - (l_chain - l_w)).min(l_chain - big_x) / p.L_eng);
    let gap_mg = j * s.delta + p.PCD / 2.0 * u.theta_mg - x;
    let gap_tg = j * s.delta + p.PCD / 2.0 * u.theta_tg - x;
    let f_mg = if on_mg && gap_mg >= 0.0 {
        s_mg * s_mg * (3.0 - 2.0 * s_mg) * (p.k_t * gap_mg + p.c_t * (p.PCD / 2.0 * u.w_mg - v))
    } else {
        0.0
    };
    let f_tg = if on_tg && gap_tg >= 0.0 {
        s_tg * s_tg * (3.0 - 2.0 * s_tg) * (p.k_t * gap_tg + p.c_t * (p.PCD / 2.0 * u.w_tg - v))
    } else {
        0.0
    };
    let d = if top {
        1.0
    } else if big_x >= l_afc + l_w && big_x < l_chain - l_w {
        -1.0
    } else {
        0.0
    };
    let mu_l = if top { p.mu_coal } else { p.mu_cb };
    let jam = p.jam[i];
    let m_add = m_load + jam * u.m_jam;
    let mass = p.m + m_add;
    let near = top && (big_x - x_sh).abs() < s.l / 2.0;
    let r_near = if near { s.r_sh + s.r_adv } else { 0.0 };
    let f_near = if near { s.r_sh * (v - u.v_sh) + s.r_adv * v } else { 0.0 };
    let r_out = if on_mg { v.max(0.0) * m_load / s.l_d } else { 0.0 };
    let f_g = d * mass * p.g * s.sin_a;
    let f_f = d.abs() * (p.mu_c * p.m + mu_l * m_add) * p.g * s.cos_a * th;
    let blk = p.blk[i];
    let force = f_mg + f_tg + f_g - f_f + p.F_ext[i] - f_near - blk * u.r_blk * v - jam * u.f_jam;
    (force, mass, r_near + blk * u.r_blk - r_out)
}

/// The state's parts (X_sh, x, v, m_load) and the derivative's (dx, dv, dm_load), with dX_sh set.
struct Parts<'a> {
    n: usize,
    x_sh: f64,
    xs: &'a [f64],
    vs: &'a [f64],
    ms: &'a [f64],
    dxs: &'a mut [f64],
    dvs: &'a mut [f64],
    dms: &'a mut [f64],
}

impl<'a> Parts<'a> {
    fn of(p: &cs::Params, x: &'a [f64], dx: &'a mut [f64], u: &Inputs) -> Self {
        assert_eq!(p.snake, 0.0, "the hand-written loops leave the snaking force out");
        let n = p.n as usize;
        let (xs, rest) = x[1..].split_at(n);
        let (vs, ms) = rest.split_at(n);
        dx[0] = u.v_sh;
        let (dxs, rest) = dx[1..].split_at_mut(n);
        let (dvs, dms) = rest.split_at_mut(n);
        Parts { n, x_sh: x[0], xs, vs, ms, dxs, dvs, dms }
    }
}

/// The split loops' scratch: one tension per link and one friction `tanh` per element.
struct Scratch {
    tensions: Vec<f64>,
    tanhs: Vec<f64>,
}

/// What a split loop's main pass reads: the inputs, the shared values, the state's parts, and the
/// passes that take the call and the carried value out of the element loop done (every link's
/// tension and every element's friction `tanh`, into the scratch).
struct Split<'a> {
    u: Inputs,
    s: Shared,
    parts: Parts<'a>,
    tensions: &'a [f64],
    tanhs: &'a [f64],
}

impl<'a> Split<'a> {
    fn of(x: &'a [f64], u: &[f64], p: &cs::Params, dx: &'a mut [f64], scratch: &'a mut Scratch) -> Self {
        let u = Inputs::of(u);
        let s = Shared::of(p, &u);
        let parts = Parts::of(p, x, dx, &u);
        let (n, xs, vs) = (s.n, parts.xs, parts.vs);
        let (tensions, tanhs) = (&mut scratch.tensions[..n], &mut scratch.tanhs[..n]);
        for i in 0..n - 1 {
            let e = xs[i + 1] - xs[i];
            tensions[i] = if e >= 0.0 { p.k * e + p.c * (vs[i + 1] - vs[i]) } else { 0.0 };
        }
        tensions[n - 1] = tension(p, &s, xs, vs, n - 1);
        for (t, &v) in tanhs.iter_mut().zip(vs) {
            *t = afc_runtime::tanh(v / p.v_eps);
        }
        Split { u, s, parts, tensions, tanhs }
    }
}

/// The straightforward loop: one tension per link, carried to the next element; `tanh` as given.
fn hand_rhs(x: &[f64], u: &[f64], p: &cs::Params, dx: &mut [f64], tanh: fn(f64) -> f64) {
    let u = Inputs::of(u);
    let s = Shared::of(p, &u);
    let Parts { n, x_sh, xs, vs, ms, dxs, dvs, dms } = Parts::of(p, x, dx, &u);
    let mut t_prev = tension(p, &s, xs, vs, n - 1);
    for i in 0..n {
        let t = tension(p, &s, xs, vs, i);
        let (force, mass, rate) = element(p, &s, &u, x_sh, i, xs[i], vs[i], ms[i], tanh(vs[i] / p.v_eps));
        dxs[i] = vs[i];
        dvs[i] = (t - t_prev + force) / mass;
        dms[i] = rate;
        t_prev = t;
    }
}

/// The loop in three passes: the tensions, the friction's tanh, then the elements without a call or
/// a value carried from one element to the next.
fn hand_rhs_split(x: &[f64], u: &[f64], p: &cs::Params, dx: &mut [f64], scratch: &mut Scratch) {
    let Split { u, s, parts: Parts { n, x_sh, xs, vs, ms, dxs, dvs, dms }, tensions, tanhs } =
        Split::of(x, u, p, dx, scratch);
    for i in 0..n {
        let (force, mass, rate) = element(p, &s, &u, x_sh, i, xs[i], vs[i], ms[i], tanhs[i]);
        let t_prev = if i == 0 { tensions[n - 1] } else { tensions[i - 1] };
        dxs[i] = vs[i];
        dvs[i] = (tensions[i] - t_prev + force) / mass;
        dms[i] = rate;
    }
}

/// The split loop's main pass without a branch: every `if` a select of two computed values, each
/// division by a per-run constant a product with its inverse. Not the generated code's arithmetic
/// (the inverses round differently), so it is checked to 1e-9 only: the machine's floor for these
/// equations in this form.
fn hand_rhs_branch_free(x: &[f64], u: &[f64], p: &cs::Params, dx: &mut [f64], scratch: &mut Scratch) {
    let Split { u, s, parts: Parts { n, x_sh, xs, vs, ms, dxs, dvs, dms }, tensions, tanhs } =
        Split::of(x, u, p, dx, scratch);
    let (xs, vs, ms, dxs, dvs, dms) =
        (&xs[..n], &vs[..n], &ms[..n], &mut dxs[..n], &mut dvs[..n], &mut dms[..n]);
    let (jam, blk, f_ext) = (&p.jam[..n], &p.blk[..n], &p.F_ext[..n]);
    let (l_afc, l_w, l_chain) = (p.L_afc, s.l_w, s.l_chain);
    let inv_l_chain = 1.0 / l_chain;
    let inv_l_eng = 1.0 / p.L_eng;
    let inv_l_d = 1.0 / s.l_d;
    let half_pcd = p.PCD / 2.0;
    let (v_mg, v_tg) = (half_pcd * u.w_mg, half_pcd * u.w_tg);
    let (x_mg, x_tg) = (half_pcd * u.theta_mg, half_pcd * u.theta_tg);
    let grav = p.g * s.sin_a;
    let fric = p.g * s.cos_a;
    let fric_chain = p.mu_c * p.m;
    let t_last = tensions[n - 1];
    let mut step = |i: usize, t_prev: f64| {
        let j = i as f64;
        let (x, v, m_load) = (xs[i], vs[i], ms[i]);
        let y = j * s.l + x;
        let big_x = y - afc_runtime::floor(y * inv_l_chain) * l_chain;
        let on_mg = big_x >= l_afc && big_x < l_afc + l_w;
        let on_tg = big_x >= l_chain - l_w;
        let top = big_x < l_afc;
        let bottom = big_x >= l_afc + l_w && big_x < l_chain - l_w;
        let s_mg = ((big_x - l_afc).min(l_afc + l_w - big_x) * inv_l_eng).clamp(0.0, 1.0);
        let s_tg = ((big_x - (l_chain - l_w)).min(l_chain - big_x) * inv_l_eng).clamp(0.0, 1.0);
        let gap_mg = j * s.delta + x_mg - x;
        let gap_tg = j * s.delta + x_tg - x;
        let f_mg = s_mg * s_mg * (3.0 - 2.0 * s_mg) * (p.k_t * gap_mg + p.c_t * (v_mg - v));
        let f_tg = s_tg * s_tg * (3.0 - 2.0 * s_tg) * (p.k_t * gap_tg + p.c_t * (v_tg - v));
        let f_mg = if on_mg & (gap_mg >= 0.0) { f_mg } else { 0.0 };
        let f_tg = if on_tg & (gap_tg >= 0.0) { f_tg } else { 0.0 };
        let d = if top {
            1.0
        } else if bottom {
            -1.0
        } else {
            0.0
        };
        let mu_l = if top { p.mu_coal } else { p.mu_cb };
        let m_add = m_load + jam[i] * u.m_jam;
        let mass = p.m + m_add;
        let near = top & ((big_x - x_sh).abs() < s.l / 2.0);
        let r_near = if near { s.r_sh + s.r_adv } else { 0.0 };
        let f_near = if near { s.r_sh * (v - u.v_sh) + s.r_adv * v } else { 0.0 };
        let r_out = if on_mg { v.max(0.0) * m_load * inv_l_d } else { 0.0 };
        let f_g = d * mass * grav;
        let f_f = d.abs() * (fric_chain + mu_l * m_add) * fric * tanhs[i];
        let force = f_mg + f_tg + f_g - f_f + f_ext[i] - f_near - blk[i] * u.r_blk * v - jam[i] * u.f_jam;
        dxs[i] = v;
        dvs[i] = (tensions[i] - t_prev + force) / mass;
        dms[i] = r_near + blk[i] * u.r_blk - r_out;
    };
    step(0, t_last);
    for i in 1..n {
        step(i, tensions[i - 1]);
    }
}

/// The largest difference between two derivative vectors, relative to 1 + the value.
fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b).abs() / (1.0 + b.abs())).fold(0.0, f64::max)
}

/// The state at rest (the initial state, moved by a hair) and the inputs, or the chain running at
/// `v_run` with its teeth just engaged and every element's speed and position disturbed a little.
fn state(p: &cs::Params, v_run: f64) -> (Vec<f64>, Vec<f64>) {
    let n = p.n as usize;
    let mut x = vec![0.0; cs::n_states(p)];
    cs::initial_state(p, &mut x);
    let mut u = cs::INPUT_DEFAULTS.to_vec();
    // An offset along the loop puts elements in both wraps and their ramps.
    let shift = 0.37;
    for i in 0..n {
        let wobble = ((i as f64) * 0.37).sin();
        x[1 + i] += shift + 1e-7 * wobble;
        x[1 + n + i] = v_run + 1e-4 * wobble;
        x[1 + 2 * n + i] = 5.0 * (1.0 + wobble);
    }
    u[0] = (shift + 2e-6) / (p.PCD / 2.0);
    u[2] = (shift + 2e-6) / (p.PCD / 2.0);
    u[1] = v_run / (p.PCD / 2.0);
    u[3] = v_run / (p.PCD / 2.0);
    u[4] = 0.1;
    (x, u)
}

fn main() {
    let p = cs::Params::default();
    let n = p.n as usize;
    let n_states = cs::n_states(&p);
    // CSR: row pointers and column indices, one value per column index.
    let (_, cols) = cs::jacobian_pattern(&p);
    let scratch = || Scratch { tensions: vec![0.0; n], tanhs: vec![0.0; n] };
    let (mut split_scratch, mut branch_free_scratch) = (scratch(), scratch());
    let plain_params = plain::Params::default();
    // Each right-hand side as the bench calls it, the generated one first (the ratios' baseline).
    type Rhs<'a> = Box<dyn FnMut(&[f64], &[f64], &mut [f64]) + 'a>;
    let mut variants: Vec<(&str, Rhs)> = vec![
        ("generated rhs", Box::new(|x, u, dx| cs::rhs(0.0, x, u, &p, dx))),
        ("generated, plain", Box::new(|x, u, dx| plain::rhs(0.0, x, u, &plain_params, dx))),
        ("hand, libm tanh", Box::new(|x, u, dx| hand_rhs(x, u, &p, dx, f64::tanh))),
        ("hand, runtime tanh", Box::new(|x, u, dx| hand_rhs(x, u, &p, dx, afc_runtime::tanh))),
        ("hand, split", Box::new(|x, u, dx| hand_rhs_split(x, u, &p, dx, &mut split_scratch))),
        (
            "hand, branch-free",
            Box::new(|x, u, dx| hand_rhs_branch_free(x, u, &p, dx, &mut branch_free_scratch)),
        ),
    ];
    println!("chain_sprocket, n = {n} elements, {n_states} states, {} Jacobian entries", cols.len());
    println!("median of 41 interleaved rounds; ns per element (ratio to the generated rhs)");
    for (label, v_run) in [("at rest", 0.0), ("running at 1.65 m/s", 1.65)] {
        let (x, u) = state(&p, v_run);
        let mut dx_gen = vec![0.0; n_states];
        let mut dx = vec![0.0; n_states];
        cs::rhs(0.0, &x, &u, &p, &mut dx_gen);
        for (name, rhs) in variants.iter_mut().skip(1) {
            rhs(&x, &u, &mut dx);
            if *name == "generated, plain" {
                let same = dx.iter().zip(&dx_gen).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "the plain form computes other bits than the vector form");
            }
            let d = max_rel_diff(&dx, &dx_gen);
            assert!(d < 1e-9, "the loop `{name}` computes something else than the generated rhs: {d:e}");
        }
        let mut jac = vec![0.0; cols.len()];
        let reps = 400;
        let n_variants = variants.len();
        let times = timing::interleaved_medians(41, n_variants + 1, |k| match variants.get_mut(k) {
            Some((_, rhs)) => {
                timing::per_call(reps, || rhs(black_box(&x), black_box(&u), black_box(&mut dx)))
            }
            None => timing::per_call(reps / 4, || {
                cs::jacobian(0.0, black_box(&x), black_box(&u), black_box(&p), black_box(&mut jac))
            }),
        });
        let med: Vec<f64> = times.into_iter().map(|t| t.as_secs_f64() * 1e9 / n as f64).collect();
        println!("{label}:");
        let names = variants.iter().map(|(name, _)| *name).chain(["generated Jacobian"]);
        for (k, name) in names.enumerate() {
            println!("  {name:<20} {:>7.2} ns per element ({:.2})", med[k], med[k] / med[0]);
        }
    }
}
