//! `initial_state`: the initial values of the model file, the array states' in a loop each that
//! wraps its offsets at run time (cold code, so no peeled rows).

use proc_macro2::TokenStream;
use quote::quote;

use super::context::{Ctx, Row};
use super::emitter::Emitter;
use super::layout::Reads;
use super::straight_line::preamble;
use crate::expr::ExprId;

/// The function `initial_state`.
pub(super) fn initial_state(ctx: &Ctx, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    let param_reads = &reads.param_reads;
    let roots: Vec<ExprId> = model.inits.iter().map(|o| o.rhs).collect();
    let all: Vec<ExprId> =
        roots.iter().copied().chain(model.loops.iter().flat_map(|l| l.inits.iter().map(|e| e.rhs))).collect();
    let (em, pre) = preamble(ctx, model, &all, &roots);
    let assigns: Vec<TokenStream> = model
        .inits
        .iter()
        .map(|eq| {
            let lit = proc_macro2::Literal::usize_unsuffixed(eq.state as usize);
            let v = em.expr(eq.rhs);
            quote!(x[#lit] = #v;)
        })
        .collect();
    let loops: Vec<TokenStream> = model
        .loops
        .iter()
        .filter(|lp| !lp.inits.is_empty())
        .map(|lp| {
            let mut em = Emitter::new(&model.arena, ctx);
            em.row = Row::Generic;
            em.loop_size = lp.size;
            let n = &ctx.size_locals[&lp.size];
            let assigns: Vec<TokenStream> = lp
                .inits
                .iter()
                .map(|eq| {
                    let v = em.expr(eq.rhs);
                    let off = &ctx.offset_locals[&eq.state];
                    quote!(x[#off + i] = #v;)
                })
                .collect();
            quote!(for i in 0..#n { #(#assigns)* })
        })
        .collect();
    quote! {
        /// The initial state of the model file (states without an initial value start at zero).
        pub fn initial_state(p: &Params, x: &mut [f64]) {
            #param_reads
            for v in x.iter_mut() { *v = 0.0; }
            let t = 0.0f64;
            #pre #(#assigns)* #(#loops)*
        }
    }
}
