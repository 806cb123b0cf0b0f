//! Rust emission with proc-macro2 and quote.
//!
//! A [`FlatModel`] and its [`Structure`] become one Rust module: a parameter struct with the file's
//! defaults, the state layout, `rhs`, `jacobian` with its CSR pattern, `outputs` and
//! `initial_state`. Shared subexpressions are bound to locals once (common subexpression
//! elimination over the hash-consed DAG), loop-invariant ones are hoisted out of the loops, and an
//! indexed equation becomes one loop over the interior rows plus a fixed number of peeled boundary
//! rows where a cyclic stencil wraps round: the code's size does not depend on the array sizes. The
//! rhs's interior rows run in blocks of vectorisable passes, with a copy of `rhs` for AVX2
//! ([`Options::vector_loops`]).
//! The output is parsed back with syn and formatted with prettyplease; it is deterministic, and every
//! generated function names the model file and line it came from.
//!
//! Discrete variables are fields of `Params` beside the parameters (so `rhs` reads `p.tripped`),
//! and the events become `event_values`, `apply_event`, `reset_discretes` and `init_events`.
//!
//! The module's sections are emitted by one file each, in the order they appear in the module:
//! `metadata`, `tables`, `params`, `layout`, `rhs`, `jacobian`, `outputs`, `events`, `model_impl`
//! and `initial`; `registry` follows the modules of a model set. Expressions are emitted by
//! `emitter` against a `context`, in loops (`loops`) or in straight-line blocks (`straight_line`).

mod context;
mod emitter;
mod events;
mod initial;
mod jacobian;
mod layout;
mod loops;
mod metadata;
mod model_impl;
mod outputs;
mod params;
mod registry;
mod rhs;
mod straight_line;
mod tables;

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::ir::FlatModel;
use crate::sparsity::Structure;
pub use registry::registry;

/// The local slice holding an array state's (`xs`) or an array parameter's (`pa`) elements.
fn slice_ident(kind: &str, name: &str) -> Ident {
    format_ident!("{}_{}", kind, rust_ident(name).to_string().trim_start_matches("r#"))
}

/// A Rust identifier for a model name: dots become `__`, keywords get a raw prefix.
pub fn rust_ident(name: &str) -> Ident {
    let s: String = name.replace('.', "__");
    const STRICT: &[&str] = &["self", "Self", "super", "crate", "_"];
    const KEYWORDS: &[&str] = &[
        "as", "break", "const", "continue", "else", "enum", "extern", "false", "fn", "for", "if", "impl",
        "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "static", "struct",
        "trait", "true", "type", "unsafe", "use", "where", "while", "async", "await", "dyn", "abstract",
        "become", "box", "do", "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield",
        "try", "gen",
    ];
    if STRICT.contains(&s.as_str()) {
        format_ident!("{}_", s)
    } else if KEYWORDS.contains(&s.as_str()) {
        Ident::new_raw(&s, Span::call_site())
    } else {
        Ident::new(&s, Span::call_site())
    }
}

/// Choices in how a model is emitted; [`Options::default`] is what the build uses.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// The loops of the rhs and of the sums in blocks of vectorisable passes
    /// (`loops::Form::Blocked`), and `rhs` and `outputs` compiled for AVX2 too, taken where the
    /// processor has it. Without: one row per iteration, as the Jacobian's equation loops are, for
    /// the x86-64 baseline only. The same values to the bit; the plain form is kept for
    /// `benches/element_loop.rs` to measure the vector form against.
    pub vector_loops: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { vector_loops: true }
    }
}

/// The generated module of one model, as formatted Rust source.
pub fn emit_module(model: &FlatModel, st: &Structure) -> Result<String, String> {
    emit_module_with(model, st, Options::default())
}

/// Like [`emit_module`], with the choices of `options`.
pub fn emit_module_with(model: &FlatModel, st: &Structure, options: Options) -> Result<String, String> {
    let tokens = module_tokens_with(model, st, options);
    let text = tokens.to_string();
    let file: syn::File = syn::parse_str(&text).map_err(|e| {
        let at = e.span().start();
        let line = text.lines().nth(at.line.saturating_sub(1)).unwrap_or("");
        let lo = at.column.saturating_sub(120);
        let snippet: String = line.chars().skip(lo).take(240).collect();
        format!(
            "internal error: the code generated for `{}` does not parse: {e}\n  near: {snippet}\n",
            model.name
        )
    })?;
    // Statement comments travel as doc attributes with a marker; they become plain comments here.
    Ok(prettyplease::unparse(&file).replace("///@@", "// "))
}

/// The public function `name(t, x, u, p, out)` (rhs, outputs) running `body`. Where the model is
/// emitted for vectors ([`Options::vector_loops`]) the body is compiled twice, for the x86-64
/// baseline and for AVX2, and the function runs the AVX2 copy where the processor has it: wider
/// vectors for the blocked loops, the same operations (Rust does not fuse a product and a sum into
/// one FMA), so both copies agree to the bit.
fn multiversioned(
    ctx: &context::Ctx,
    doc: TokenStream,
    name: &str,
    out: &str,
    body: TokenStream,
) -> TokenStream {
    let f = format_ident!("{}", name);
    let out = format_ident!("{}", out);
    if !ctx.vector_loops {
        return quote! {
            #doc
            pub fn #f(t: f64, x: &[f64], u: &[f64], p: &Params, #out: &mut [f64]) { #body }
        };
    }
    let avx2 = format_ident!("{}_avx2", name);
    let inner = format_ident!("{}_body", name);
    let avx2_doc = format!(" `{name}` compiled for AVX2.");
    let safety = format!("@@SAFETY: the processor has AVX2, the one feature `{name}_avx2` is compiled for.");
    quote! {
        #doc
        pub fn #f(t: f64, x: &[f64], u: &[f64], p: &Params, #out: &mut [f64]) {
            #[cfg(target_arch = "x86_64")]
            if ::std::is_x86_feature_detected!("avx2") {
                #[doc = #safety]
                return unsafe { #avx2(t, x, u, p, #out) };
            }
            #inner(t, x, u, p, #out)
        }
        #[doc = #avx2_doc]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn #avx2(t: f64, x: &[f64], u: &[f64], p: &Params, #out: &mut [f64]) {
            #inner(t, x, u, p, #out)
        }
        #[inline(always)]
        fn #inner(t: f64, x: &[f64], u: &[f64], p: &Params, #out: &mut [f64]) { #body }
    }
}

/// A doc attribute; one whose text starts with `@@` becomes a plain comment (see [`emit_module`]).
fn doc_attr(text: &str) -> TokenStream {
    quote!(#[doc = #text])
}

/// The tokens of the generated module of one model: its sections in order.
pub fn module_tokens(model: &FlatModel, st: &Structure) -> TokenStream {
    module_tokens_with(model, st, Options::default())
}

/// Like [`module_tokens`], with the choices of `options`.
pub fn module_tokens_with(model: &FlatModel, st: &Structure, options: Options) -> TokenStream {
    let mut ctx = context::Ctx::new(model);
    ctx.vector_loops = options.vector_loops;
    let reads = layout::Reads::new(&ctx);
    let mod_name = rust_ident(&model.name);
    let mdoc = doc_attr(&format!(" {} (generated from {}).", model.doc, model.origin));
    let metadata = metadata::constants(model);
    let tables = tables::constants(model);
    let params = params::params(model, st);
    let layout = layout::layout_functions(&reads);
    let rhs = rhs::rhs(&ctx, st, &reads);
    let jacobian = jacobian::jacobian(&ctx, st, &reads);
    let outputs = outputs::outputs(&ctx, &reads);
    let events = events::events(&ctx, &reads);
    let model_impl = model_impl::model_impl();
    let initial_state = initial::initial_state(&ctx, &reads);
    quote! {
        #mdoc
        #[allow(non_snake_case, unused_variables, unused_mut, unused_parens, clippy::all)]
        pub mod #mod_name {
            #metadata
            #tables
            #params
            #layout
            #rhs
            #jacobian
            #outputs
            #events
            #model_impl
            #initial_state
        }
    }
}
