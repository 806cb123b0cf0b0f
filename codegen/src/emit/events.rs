//! Events and discrete variables: `event_values`, `apply_event`, `reset_discretes`, `init_events`
//! and `discrete_values`.

use proc_macro2::TokenStream;
use quote::quote;

use super::context::Ctx;
use super::layout::Reads;
use super::rust_ident;
use super::straight_line::{preamble, slot_assigns};
use crate::expr::{float_literal_tokens, ExprId};
use crate::ir::FlatModel;

/// The functions of the discrete logic.
pub(super) fn events(ctx: &Ctx, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    let event_values_body = {
        let roots: Vec<ExprId> = model.events.iter().map(|e| e.g).collect();
        let (pre, assigns) =
            slot_assigns(ctx, model, &roots, "g", &|k| Some(format!("@@{}", model.events[k].description)));
        if model.events.is_empty() {
            quote!()
        } else {
            let reads = &reads.reads;
            quote!(#reads #pre #(#assigns)*)
        }
    };
    let apply_arms = apply_arms(ctx, reads);
    let starts_body = starts_body(ctx, reads);
    let discrete_resets: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let v = float_literal_tokens(d.init);
            quote!(p.#f = #v;)
        })
        .collect();
    let discrete_reads: Vec<TokenStream> = model
        .discretes
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let f = rust_ident(&d.name);
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            quote!(d[#lit] = p.#f;)
        })
        .collect();
    quote! {
        /// The event functions: event `k` fires when `g[k]` crosses from below zero to zero or
        /// above (`g.len() == N_EVENTS`).
        pub fn event_values(t: f64, x: &[f64], u: &[f64], p: &Params, g: &mut [f64]) {
            #event_values_body
        }

        /// Applies event `k` at `(t, x, u)`: evaluates every assigned value, then assigns them
        /// to the discrete variables in `p` (nothing happens when the event's guard is false).
        /// Panics if `k >= N_EVENTS`.
        pub fn apply_event(k: usize, t: f64, x: &[f64], u: &[f64], p: &mut Params) {
            match k {
                #(#apply_arms)*
                _ => panic!("`{}` has {} events; there is no event {}", NAME, N_EVENTS, k),
            }
        }

        /// Sets every discrete variable to its initial value.
        pub fn reset_discretes(p: &mut Params) {
            #(#discrete_resets)*
        }

        /// Starts a run at `(t, x, u)`: resets the discrete variables, then starts the timer of
        /// every `held(COND, DURATION)` whose condition already holds.
        pub fn init_events(t: f64, x: &[f64], u: &[f64], p: &mut Params) {
            reset_discretes(p);
            #starts_body
        }

        /// The discrete variables' values in `DISCRETES` order.
        pub fn discrete_values(p: &Params, d: &mut [f64]) {
            #(#discrete_reads)*
        }
    }
}

/// One arm of `apply_event` per event: the guard and the new values are computed with `p` borrowed
/// immutably, then assigned.
fn apply_arms(ctx: &Ctx, reads: &Reads) -> Vec<TokenStream> {
    let model = ctx.model;
    let reads = &reads.reads;
    model
        .events
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let roots: Vec<ExprId> = e.guard.iter().copied().chain(e.assigns.iter().map(|a| a.1)).collect();
            let (em, pre) = preamble(ctx, model, &roots, &roots);
            let guard = e.guard.map(|g| {
                let c = em.cond(g);
                quote!(if !#c { return; })
            });
            let values: Vec<TokenStream> = e.assigns.iter().map(|a| em.expr(a.1)).collect();
            let stores = discrete_stores(model, e.assigns.iter().map(|a| a.0));
            let n = e.assigns.len();
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let c = format!("@@{}", e.description);
            quote! {
                #lit => {
                    #[doc = #c]
                    let new: [f64; #n] = {
                        let p: &Params = &*p;
                        #reads
                        #pre
                        #guard
                        [#(#values),*]
                    };
                    #(#stores)*
                }
            }
        })
        .collect()
}

/// The part of `init_events` after the reset: the timers whose condition holds at the start.
fn starts_body(ctx: &Ctx, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    if model.starts.is_empty() {
        return quote!();
    }
    let reads = &reads.reads;
    let roots: Vec<ExprId> = model.starts.iter().map(|s| s.1).collect();
    let (em, pre) = preamble(ctx, model, &roots, &roots);
    let values: Vec<TokenStream> = model.starts.iter().map(|s| em.expr(s.1)).collect();
    let stores = discrete_stores(model, model.starts.iter().map(|a| a.0));
    let n = model.starts.len();
    quote! {
        let new: [f64; #n] = {
            let p: &Params = &*p;
            #reads
            #pre
            [#(#values),*]
        };
        #(#stores)*
    }
}

/// `p.d = new[j];` for the `j`-th discrete variable `d` assigned from the array `new`.
fn discrete_stores(model: &FlatModel, discretes: impl Iterator<Item = u32>) -> Vec<TokenStream> {
    discretes
        .enumerate()
        .map(|(j, d)| {
            let f = rust_ident(&model.discretes[d as usize].name);
            let lit = proc_macro2::Literal::usize_unsuffixed(j);
            quote!(p.#f = new[#lit];)
        })
        .collect()
}
