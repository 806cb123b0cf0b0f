//! Conveyor-level regression runs: the coupled conveyors (afc_fluid_coupling, afc_cst) run as their
//! scenarios run them, shortened, and their steady state checked against a force balance derived by
//! hand from the chain's equations (models/chain_sprocket.model, docs/physics.md §6-9), not against
//! numbers from earlier runs.
//!
//! The runs use 600 elements instead of 1730 (pitch 0.88 m) and hold the fluid couplings full
//! (`--set fill=1`) or the CST's speed reference at its final value from the start, so a run to
//! 12-14 s takes seconds. 600 is about the fewest that keep the
//! teeth driving: with a pitch above the sprocket wrap (pi*PCD/2 = 1.02 m) a wrap can hold no
//! element, and at 400 elements the chain never moves at all. Per-metre quantities (the pre-fill,
//! the shearer's loading) keep their values; the chain's mass per metre falls with n (the element
//! mass m is a parameter of its own).
//!
//! The balance: summed over the elements, the link tensions cancel around the loop, so at a steady
//! speed the sprockets' tooth forces S_MG + S_TG (the outputs T_sp = (PCD/2) S / eta_sp) carry the
//! races' Coulomb friction, the loading force at the shearer and the load's weight along the
//! gradient:
//!
//! S = g cos(a) (mu_c m n_race + mu_coal M_top + mu_cb M_bottom) + r_sh (v - v_sh)
//!     - g sin(a) (m (n_top - n_bottom) + M_top - M_bottom) + (n m + M_load) dv/dt.
//!
//! Averaged over many element passages, n_race = n 2 L_afc / L_chain and n_top = n_bottom.

mod common;

use afc_runtime::Model;
use common::{afc_command, column, text};

const N: f64 = 600.0;

/// Runs a scenario with 600 elements and more arguments to `t_end`; its signals.csv.
fn run(scenario: &str, args: &[&str], t_end: f64) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut cmd = afc_command();
    cmd.args(["run", scenario, "--set", &format!("chain.n={N}"), "--t-end", &t_end.to_string()]);
    cmd.args(args);
    let o = cmd.arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    std::fs::read_to_string(out.join("signals.csv")).unwrap()
}

/// The samples of `header` in `[a, b]`.
fn window(csv: &str, header: &str, a: f64, b: f64) -> Vec<f64> {
    column(csv, header).into_iter().filter(|(t, _)| *t >= a && *t <= b).map(|(_, v)| v).collect()
}

/// The window from `a` over the largest whole number of element passages before the run's end:
/// the number of elements on the races (and in the wraps) is periodic in the chain's travel with
/// the pitch as its period, so over whole passages its time average is the share of the loop the
/// races take, exactly (up to the speed's ripple, 3e-4). The travel is element 1's displacement.
fn passages(csv: &str, a: f64, pitch: f64) -> (f64, f64) {
    let x = column(csv, "chain.x[1] [m]");
    let start = x.iter().position(|(t, _)| *t >= a).expect("the run reaches the window");
    let whole = ((x[x.len() - 1].1 - x[start].1) / pitch).floor();
    assert!(whole >= 5.0, "only {whole} passages after {a} s");
    let end = x.iter().position(|(_, s)| *s >= x[start].1 + whole * pitch).expect("within the run");
    (x[start].0, x[end].0)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// A parameter of the conveyor as the model file gives it.
fn param(name: &str) -> f64 {
    let model = generated::afc_fluid_coupling::Model::default();
    model.get(name, None).unwrap_or_else(|| panic!("no parameter {name}"))
}

/// The chain's parameters as the model file gives them.
struct Chain {
    m: f64,
    g: f64,
    cos_a: f64,
    sin_a: f64,
    mu_c: f64,
    mu_coal: f64,
    mu_cb: f64,
    pcd: f64,
    eta_sp: f64,
    race_share: f64,
    pitch: f64,
}

impl Chain {
    fn of_the_model() -> Chain {
        let grad = param("chain.grad");
        let (pcd, l_afc) = (param("chain.PCD"), param("chain.L_afc"));
        let l_w = std::f64::consts::PI * pcd / 2.0;
        Chain {
            m: param("chain.m"),
            g: param("chain.g"),
            cos_a: 1.0 / (1.0 + grad * grad).sqrt(),
            sin_a: grad / (1.0 + grad * grad).sqrt(),
            mu_c: param("chain.mu_c"),
            mu_coal: param("chain.mu_coal"),
            mu_cb: param("chain.mu_cb"),
            pcd,
            eta_sp: param("chain.eta_sp"),
            race_share: 2.0 * l_afc / (2.0 * l_afc + 2.0 * l_w),
            pitch: (2.0 * l_afc + 2.0 * l_w) / N,
        }
    }

    /// The tooth forces S_MG + S_TG at each sample, from the sprocket torques.
    fn tooth_forces(&self, csv: &str, a: f64, b: f64) -> Vec<f64> {
        let (mg, tg) = (window(csv, "T_sp_MG [N*m]", a, b), window(csv, "T_sp_TG [N*m]", a, b));
        mg.iter().zip(&tg).map(|(x, y)| (x + y) * self.eta_sp / (self.pcd / 2.0)).collect()
    }
}

/// The unloaded balance of one run: the tooth forces less the chain's momentum change against
/// the races' friction, mu_c m g cos(a) n 2 L_afc / L_chain (81.4 kN here), relative.
fn unloaded_residual(csv: &str) -> f64 {
    let c = Chain::of_the_model();
    let (a, b) = passages(csv, 6.0, c.pitch);
    let s = mean(&c.tooth_forces(csv, a, b));
    let expected = c.mu_c * c.m * c.g * c.cos_a * N * c.race_share;
    let v = window(csv, "v_mean [m/s]", a, b);
    assert!(v[0] > 1.6, "the chain runs at its speed: {} m/s", v[0]);
    // Every element has the mass m: the chain's momentum is n m v_mean.
    let acceleration = N * c.m * (v[v.len() - 1] - v[0]) / (b - a);
    (s - acceleration) / expected - 1.0
}

/// Unloaded, after the start-up (fluid couplings full from the start): the tooth forces carry the
/// races' friction; gravity cancels between the races. Measured -4e-5 over whole passages from 6 s
/// (-8e-5 from 8 s; 6e-5 over [6, 12] s, not whole passages). The tolerance, 3e-4, is what the
/// hand balance leaves out and the sampled mean cannot resolve: the top and bottom counts differ
/// by one element at a time (22 N along the gradient, 2.7e-4 at most, near zero on average) and the
/// 1 ms samples of a tooth force with a 3.6 % ripple. Leaving out cos(a) (8e-4) or the sprocket
/// efficiency (15 %) fails.
#[test]
fn the_unloaded_chain_s_drive_force_is_the_friction_of_its_races() {
    let residual = unloaded_residual(&run("afc_fc_startup", &["--set", "fill=1"], 12.0));
    assert!(residual.abs() < 3e-4, "tooth forces against the races' friction: {residual:e}");
}

/// The same with the CST drives (afc_cst_startup with the speed reference held at 5.2 rad/s from
/// the start), whose load-sharing controllers keep switching (267 events to 14 s): measured 2e-5
/// from 6 s (3.7e-4 from 8 s, where 11 passages do not yet average the controllers' oscillation
/// out; hence the window from 6 s), within the bound above. Velocity Verlet with its stiff-state
/// update at its largest step, half its stability bound (`--step 1e-4`; the scenario's 3.1e-5 s
/// would take twice as long): the balance is a property of the steady state, not of the transient
/// the method's accuracy is about.
#[test]
fn the_unloaded_chain_s_drive_force_is_the_friction_of_its_races_with_cst_drives() {
    let residual = unloaded_residual(&run(
        "afc_cst_startup",
        &["--set", "w_ref=5.2", "--method", "verlet", "--step", "1e-4"],
        14.0,
    ));
    assert!(residual.abs() < 3e-4, "tooth forces against the races' friction: {residual:e}");
}

/// Loaded (afc_fc_loaded's pre-fill, the shearer cutting at 0.27 m/s from the start): the tooth
/// forces carry the chain's friction, the coal's (mu_coal on the top race, M_top; mu_cb on the
/// carry-back, M_load - M_top), the loading force r_sh (v - v_sh) with r_sh = eta_l rho_c w_web
/// H_cut v_sh, less the load's weight along the gradient (the top race runs downhill to the MG),
/// with the chain's acceleration. Measured -1.1e-3. The hand balance counts the coal in the MG
/// wrap, which is being discharged and rubs on nothing, as carry-back on the bottom race: at most
/// the load of the 1.16 elements a wrap holds (830 kg), whose friction and weight, 2.8 kN, are
/// 4.4e-3 of the 638 kN; so the balance is one-sided, -4.4e-3 to +3e-4 (the unloaded tests'
/// bound). A chain whose coal did not rub would give -0.93, one with mu_cb for mu_coal on the top
/// race -0.31 (the coal's friction is 593 kN of the 638 kN).
/// The loaded balance of one run with the shearer at `v_sh` from the start, loading `r_sh` onto
/// the element beside it and, while flitting, `r_adv` (the spilt coal) at rest: the tooth forces
/// against the hand balance, relative; checks the loading rate on the way.
fn loaded_residual(scenario: &str, v_sh: f64, r_sh: f64, r_adv: f64) -> f64 {
    let c = Chain::of_the_model();
    let csv = run(scenario, &["--set", "fill=1", "--set", &format!("v_sh={v_sh}")], 12.0);
    let (a, b) = passages(&csv, 6.0, c.pitch);
    let s = mean(&c.tooth_forces(&csv, a, b));
    let (m_top, m_load) = (window(&csv, "M_top [kg]", a, b), window(&csv, "M_load [kg]", a, b));
    let v = window(&csv, "v_mean [m/s]", a, b);
    let r_load = mean(&window(&csv, "r_load [kg/s]", a, b));
    assert!(
        (r_load / (r_sh + r_adv) - 1.0).abs() < 1e-12,
        "the shearer loads {r_load} kg/s, not {}",
        r_sh + r_adv
    );
    let balance: Vec<f64> = (0..v.len())
        .map(|k| {
            let m_bottom = m_load[k] - m_top[k];
            c.g * c.cos_a * (c.mu_c * c.m * N * c.race_share + c.mu_coal * m_top[k] + c.mu_cb * m_bottom)
                + r_sh * (v[k] - v_sh)
                + r_adv * v[k]
                - c.g * c.sin_a * (m_top[k] - m_bottom)
        })
        .collect();
    let acceleration = (N * c.m + mean(&m_load)) * (v[v.len() - 1] - v[0]) / (b - a);
    assert!(mean(&m_top) > 1e4, "the top race is loaded: {} kg", mean(&m_top));
    let expected = mean(&balance) + acceleration;
    eprintln!("{scenario}: tooth forces {s:.0} N against the balance {expected:.0} N");
    s / expected - 1.0
}

#[test]
fn the_loaded_chain_s_drive_force_balances_friction_gravity_and_loading() {
    let v_sh = 0.27;
    let r_sh =
        param("chain.eta_l") * param("chain.rho_c") * param("chain.w_web") * param("chain.H_cut") * v_sh;
    let residual = loaded_residual("afc_fc_loaded", v_sh, r_sh, 0.0);
    assert!((-4.4e-3..3e-4).contains(&residual), "tooth forces against the balance: {residual:e}");
}

/// Flitting (afc_fc_flitting's pre-fill, the shearer travelling back to the TG at 33 m/min from the
/// start): the element at the shearer receives the flitting cut, r_sh = rho_c w_web H_flit |v_sh|,
/// which arrives with the shearer's speed, and the coal the shearing pass spilt there,
/// r_adv = (1 - eta_l) rho_c H_cut w_web |v_sh|, loaded from rest by the advancement (thesis
/// §5.3.3): the loading force is r_sh (v - v_sh) + r_adv v. Measured -2.2e-3, inside the shearing
/// pass's one-sided bound (the coal in the MG wrap). It catches the flitting pass loaded with the
/// shearing cut (+1.1e-2) or the loading force's sign turned (-1.7e-2); the spilt coal's share of
/// the force (200 N, 7e-4) is within the bound, and tests/conveyor.rs checks it per element
/// (`loading_momentum_matches_the_hand_derivation`).
#[test]
fn the_flitting_chain_s_drive_force_balances_friction_gravity_and_loading() {
    let v_sh: f64 = -0.55;
    let cut = param("chain.rho_c") * param("chain.w_web") * v_sh.abs();
    let (r_sh, r_adv) =
        (cut * param("chain.H_flit"), (1.0 - param("chain.eta_l")) * cut * param("chain.H_cut"));
    let residual = loaded_residual("afc_fc_flitting", v_sh, r_sh, r_adv);
    assert!((-4.4e-3..3e-4).contains(&residual), "tooth forces against the balance: {residual:e}");
}
