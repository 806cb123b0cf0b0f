//! The model's interpolation tables as constant arrays: knots, values and knot slopes, which the
//! equations pass to `afc_runtime::eval_table`.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::doc_attr;
use crate::expr::float_literal_tokens;
use crate::ir::FlatModel;

/// `TABLE_k_X`, `TABLE_k_Y` and `TABLE_k_D` for every table `k`.
pub(super) fn constants(model: &FlatModel) -> TokenStream {
    let tables: Vec<TokenStream> = model
        .tables
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let x = format_ident!("TABLE_{}_X", i);
            let y = format_ident!("TABLE_{}_Y", i);
            let d = format_ident!("TABLE_{}_D", i);
            let n = t.data.xs.len();
            let xs: Vec<TokenStream> = t.data.xs.iter().map(|&v| float_literal_tokens(v)).collect();
            let ys: Vec<TokenStream> = t.data.ys.iter().map(|&v| float_literal_tokens(v)).collect();
            let ds: Vec<TokenStream> = t.data.ds.iter().map(|&v| float_literal_tokens(v)).collect();
            let doc = doc_attr(&format!("Table `{}` ({}).", t.name, t.origin));
            quote! {
                #doc const #x: [f64; #n] = [#(#xs),*];
                const #y: [f64; #n] = [#(#ys),*];
                const #d: [f64; #n] = [#(#ds),*];
            }
        })
        .collect();
    quote!(#(#tables)*)
}
