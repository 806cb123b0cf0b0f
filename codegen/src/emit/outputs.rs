//! `outputs`, and the indexed outputs: `array_output_len` and `array_output`, one arm per output,
//! a loop over its elements like a sum's.

use proc_macro2::TokenStream;
use quote::quote;

use super::context::Ctx;
use super::emitter::Emitter;
use super::layout::Reads;
use super::loops::elem_loop;
use super::straight_line::{preamble, slot_assigns, sum_defs};
use super::{multiversioned, rust_ident};
use crate::expr::ExprId;

/// The functions `outputs`, `output_bases`, `array_output_len` and `array_output`.
pub(super) fn outputs(ctx: &Ctx, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    let outputs_body = {
        let roots: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
        let (pre, assigns) = slot_assigns(ctx, model, &roots, "y", &|_| None);
        quote!(#pre #(#assigns)*)
    };
    let bases_body = {
        let param_reads = &reads.param_reads;
        let with_base: Vec<(usize, ExprId)> =
            model.outputs.iter().enumerate().filter_map(|(k, o)| o.base.map(|b| (k, b))).collect();
        let roots: Vec<ExprId> = with_base.iter().map(|(_, b)| *b).collect();
        let (em, pre) = preamble(ctx, model, &roots, &roots);
        let assigns = with_base.iter().map(|(k, b)| {
            let lit = proc_macro2::Literal::usize_unsuffixed(*k);
            let v = em.expr(*b);
            quote!(y[#lit] = #v;)
        });
        quote!(#param_reads for v in y.iter_mut() { *v = f64::NAN; } #pre #(#assigns)*)
    };
    let reads = &reads.reads;
    let array_output_arms = array_output_arms(ctx);
    let array_output_lens: Vec<TokenStream> = model
        .array_outputs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let f = rust_ident(&model.params[o.size as usize].name);
            quote!(#lit => p.#f as usize,)
        })
        .collect();
    let outputs = multiversioned(
        ctx,
        quote!(#[doc = " The outputs at a state."]),
        "outputs",
        "y",
        quote!(#reads #outputs_body),
    );
    quote! {
        #outputs

        /// The per-unit base of each output at these parameters (`base EXPR` in the model file),
        /// NaN for an output without one.
        pub fn output_bases(p: &Params, y: &mut [f64]) {
            #bases_body
        }

        /// The number of elements of indexed output `k` at these parameters. Panics if
        /// `k >= N_ARRAY_OUTPUTS`.
        pub fn array_output_len(k: usize, p: &Params) -> usize {
            match k {
                #(#array_output_lens)*
                _ => panic!("`{}` has {} indexed outputs; there is no output {}", NAME, N_ARRAY_OUTPUTS, k),
            }
        }

        /// Writes every element of indexed output `k` (`ARRAY_OUTPUTS[k]`) into
        /// `y[..array_output_len(k, p)]`, element `i` (0-based) at `y[i]`. Panics if
        /// `k >= N_ARRAY_OUTPUTS` or `y` is too short.
        pub fn array_output(k: usize, t: f64, x: &[f64], u: &[f64], p: &Params, y: &mut [f64]) {
            #reads
            match k {
                #(#array_output_arms)*
                _ => panic!("`{}` has {} indexed outputs; there is no output {}", NAME, N_ARRAY_OUTPUTS, k),
            }
        }
    }
}

/// One arm of `array_output` per indexed output: the sums it reads, then the loop over its
/// elements.
fn array_output_arms(ctx: &Ctx) -> Vec<TokenStream> {
    let model = ctx.model;
    model
        .array_outputs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let expr = o.expr;
            let sums = sum_defs(ctx, model, &[expr]);
            let n = &ctx.size_locals[&o.size];
            let lp = elem_loop(
                ctx,
                &model.arena,
                o.size,
                &[expr],
                &|em: &Emitter| {
                    let v = em.expr(expr);
                    quote!(y[i] = #v;)
                },
                &[],
            );
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let c = format!("@@{}[i] ({})", o.name, o.origin);
            quote! {
                #lit => {
                    #[doc = #c]
                    let y = &mut y[..#n];
                    #sums
                    #lp
                }
            }
        })
        .collect()
}
