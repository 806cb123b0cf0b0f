//! The JIT backend: the flat model compiled to machine code at load time with Cranelift.
//!
//! [`Jitted`] compiles the same IR and the same groups of expressions as the interpreter
//! ([`crate::interp`]): the scalar and loop right-hand sides, the Jacobian's entries, the outputs
//! and indexed outputs, the initial state, the event functions and assignments, and the body of
//! every sum. Each group becomes one kernel (module `kernel`), a function that loops over the elements
//! of its array at run time, so the code size and the compile time do not depend on the array
//! sizes. The drivers here fill the kernels' environment (`env::Env`), call them in the
//! interpreter's order and place the Jacobian's entries; parameters, sizes and the CSR pattern are
//! the interpreter's, which stays the reference. Values agree with the interpreter's to rounding:
//! the operations and their order are the same, and math functions call the same Rust functions.

mod env;
mod kernel;
mod symbols;

use std::cell::RefCell;
use std::collections::HashMap;

use cranelift_codegen::ir::{types, AbiParam, UserFuncName};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{default_libcall_names, FuncId, Linkage, Module};

use crate::expr::ExprId;
use crate::interp::{Interpreted, ParamValues};
use crate::ir::FlatModel;
use crate::sparsity::{self, Col, Structure};
use crate::table::TableData;
use env::{ArraySlot, Env};
use kernel::{Imports, Mode};

type KernelFn = unsafe extern "C" fn(*const Env, u64, u64, *const *mut f64);

/// Why the JIT could not compile a model. Each says it in one line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JitError {
    /// Cranelift has no code generator for this machine.
    Host(String),
    /// Cranelift refused a code-generation setting.
    Setting { name: String, value: String, reason: String },
    /// Cranelift could not compile one of the kernels (its number, in compile order).
    Kernel { kernel: usize, reason: String },
    /// Declaring, linking or finalising the kernels failed.
    Module(String),
}

/// One line of a Cranelift message that may have several (a verifier's list of errors).
fn one_line(text: &str) -> String {
    text.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ")
}

impl std::fmt::Display for JitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JitError::Host(why) => write!(f, "Cranelift does not support this machine: {}", one_line(why)),
            JitError::Setting { name, value, reason } => {
                write!(f, "Cranelift refused the setting {name} = {value}: {}", one_line(reason))
            }
            JitError::Kernel { kernel, reason } => {
                write!(f, "Cranelift could not compile kernel {kernel}: {}", one_line(reason))
            }
            JitError::Module(why) => write!(f, "Cranelift: {}", one_line(why)),
        }
    }
}

impl std::error::Error for JitError {}

/// The Cranelift settings of every compilation, before the caller's own
/// ([`Jitted::with_settings`]). The kernels are optimised where they are built (each node once,
/// invariants before the loops, the interior without index wraps); Cranelift's e-graph pass
/// (`opt_level = speed`) places pure instructions at their uses again, and with three loops in a
/// kernel it puts the invariant arithmetic back inside the loop bodies: chain_sprocket's rhs
/// measures 148 us with it against 115 us without (same build, one machine).
const SETTINGS: [(&str, &str); 3] =
    [("opt_level", "none"), ("use_colocated_libcalls", "false"), ("is_pic", "false")];

/// One compiled group of expressions.
#[derive(Clone, Copy)]
struct Kernel {
    f: KernelFn,
    n_roots: usize,
}

/// The layout at some parameter values, and the Jacobian placement that follows from it.
struct Layout {
    /// The sizes it was made for: the value of each size parameter (`Jitted::size_params`).
    sizes_key: Vec<usize>,
    offsets: Vec<usize>,
    sizes: Vec<usize>,
    n_states: usize,
    n_nonzeros: usize,
    /// CSR slot of each scalar entry (`usize::MAX` for none), in kernel order.
    place_scalar: Vec<usize>,
    /// Per dense range entry: the CSR slot of each element.
    place_range: Vec<Vec<usize>>,
    /// Per loop: the CSR slot of entry `k` of element `i` at `i * entries + k`.
    place_loop: Vec<Vec<usize>>,
    /// The offset in `x` of the state of each scalar equation, and of each loop's equations.
    rhs_scalar: Vec<usize>,
    rhs_loops: Vec<Vec<usize>>,
}

#[derive(Default)]
struct Scratch {
    layout: Option<Layout>,
    u: Vec<f64>,
    discretes: Vec<f64>,
    sums: Vec<f64>,
    arrays: Vec<ArraySlot>,
    dst: Vec<*mut f64>,
    out: Vec<f64>,
}

/// A model compiled to machine code. Its methods mirror [`Interpreted`]'s evaluation methods and
/// take the same [`ParamValues`].
pub struct Jitted {
    model: FlatModel,
    structure: Structure,
    tables: Vec<TableData>,
    module: Option<JITModule>,
    scalar_rhs: Kernel,
    loop_rhs: Vec<Kernel>,
    scalar_jac: Kernel,
    range_jac: Vec<(u32, u32, Kernel)>,
    loop_jac: Vec<Kernel>,
    outputs: Kernel,
    array_outputs: Vec<Kernel>,
    inits: Kernel,
    loop_inits: Vec<Kernel>,
    event_g: Kernel,
    event_apply: Vec<Kernel>,
    starts: Kernel,
    sum_kernels: Vec<Kernel>,
    sums_rhs: Vec<u32>,
    /// For each loop, the sums its right-hand side kernel accumulates ([`crate::fusion`]), which
    /// `sums_rhs` leaves out.
    fused_rhs: Vec<Vec<u32>>,
    sums_jac: Vec<u32>,
    sums_outputs: Vec<u32>,
    sums_array_outputs: Vec<Vec<u32>>,
    sums_inits: Vec<u32>,
    sums_events: Vec<u32>,
    /// The parameters that size arrays: the layout depends on these values alone.
    size_params: Vec<u32>,
    /// The array parameters, whose slots the environment fills.
    array_params: Vec<usize>,
    scratch: RefCell<Scratch>,
}

impl Drop for Jitted {
    fn drop(&mut self) {
        if let Some(m) = self.module.take() {
            // SAFETY: the kernels are plain function pointers into this module's memory, held
            // only by `self`, which is going away; nothing can call them after this.
            unsafe { m.free_memory() };
        }
    }
}

/// The message of a failed kernel compilation: a verifier's errors, or what else went wrong.
fn kernel_error(e: cranelift_module::ModuleError) -> String {
    match e {
        cranelift_module::ModuleError::Compilation(cranelift_codegen::CodegenError::Verifier(errors)) => {
            errors.to_string()
        }
        e => e.to_string(),
    }
}

/// Declares the Rust functions and compiles kernels into one module.
struct Compiler {
    module: JITModule,
    imports: Imports,
    ctx: cranelift_codegen::Context,
    fctx: FunctionBuilderContext,
    pending: Vec<(FuncId, usize)>,
}

impl Compiler {
    fn new(extra: &[(&str, &str)]) -> Result<Compiler, JitError> {
        let mut flags = settings::builder();
        for (name, value) in SETTINGS.iter().chain(extra) {
            flags.set(name, value).map_err(|e| JitError::Setting {
                name: name.to_string(),
                value: value.to_string(),
                reason: e.to_string(),
            })?;
        }
        let isa = cranelift_native::builder()
            .map_err(|e| JitError::Host(e.to_string()))?
            .finish(settings::Flags::new(flags))
            .map_err(|e| JitError::Host(e.to_string()))?;
        let mut jb = JITBuilder::with_isa(isa, default_libcall_names());
        let unary = symbols::unary();
        let binary = symbols::binary();
        for (_, sym, addr) in unary.iter().chain(&binary) {
            jb.symbol(*sym, *addr);
        }
        jb.symbol("afc_jit_powi", symbols::afc_jit_powi as *const u8);
        jb.symbol("afc_jit_table", symbols::afc_jit_table as *const u8);
        let mut module = JITModule::new(jb);
        let err = |e: cranelift_module::ModuleError| JitError::Module(e.to_string());
        let ptr = module.target_config().pointer_type();
        let sig = |module: &JITModule, params: &[types::Type]| {
            let mut s = module.make_signature();
            s.params.extend(params.iter().map(|t| AbiParam::new(*t)));
            s.returns.push(AbiParam::new(types::F64));
            s
        };
        let s1 = sig(&module, &[types::F64]);
        let s2 = sig(&module, &[types::F64, types::F64]);
        let mut f1 = HashMap::new();
        for (name, sym, _) in &unary {
            f1.insert(*name, module.declare_function(sym, Linkage::Import, &s1).map_err(err)?);
        }
        let mut f2 = HashMap::new();
        for (name, sym, _) in &binary {
            f2.insert(*name, module.declare_function(sym, Linkage::Import, &s2).map_err(err)?);
        }
        let spowi = sig(&module, &[types::F64, types::I32]);
        let powi = module.declare_function("afc_jit_powi", Linkage::Import, &spowi).map_err(err)?;
        let stable = sig(&module, &[ptr, types::I64, types::I64, types::F64]);
        let table = module.declare_function("afc_jit_table", Linkage::Import, &stable).map_err(err)?;
        let ctx = module.make_context();
        Ok(Compiler {
            module,
            imports: Imports { f1, f2, powi, table },
            ctx,
            fctx: FunctionBuilderContext::new(),
            pending: Vec::new(),
        })
    }

    /// Compiles one kernel; its address is known after [`Compiler::finish`].
    fn kernel(&mut self, model: &FlatModel, roots: &[ExprId], mode: Mode) -> Result<usize, JitError> {
        self.define(roots.len(), |b, module, imports| {
            kernel::build(b, module, imports, &model.arena, &model.tables, roots, mode)
        })
    }

    /// Defines the next kernel (of `n_roots` roots) with the body `body` builds.
    fn define(
        &mut self,
        n_roots: usize,
        body: impl FnOnce(FunctionBuilder<'_>, &mut JITModule, &Imports),
    ) -> Result<usize, JitError> {
        let k = self.pending.len();
        let sig = kernel::kernel_signature(&self.module);
        let name = format!("kernel_{k}");
        let id = self
            .module
            .declare_function(&name, Linkage::Local, &sig)
            .map_err(|e| JitError::Module(e.to_string()))?;
        self.module.clear_context(&mut self.ctx);
        self.ctx.func.signature = sig;
        self.ctx.func.name = UserFuncName::user(0, k as u32);
        body(FunctionBuilder::new(&mut self.ctx.func, &mut self.fctx), &mut self.module, &self.imports);
        self.module
            .define_function(id, &mut self.ctx)
            .map_err(|e| JitError::Kernel { kernel: k, reason: kernel_error(e) })?;
        self.pending.push((id, n_roots));
        Ok(k)
    }

    fn finish(mut self) -> Result<(JITModule, Vec<Kernel>), JitError> {
        self.module.finalize_definitions().map_err(|e| JitError::Module(e.to_string()))?;
        let kernels = self
            .pending
            .iter()
            .map(|&(id, n_roots)| {
                let p = self.module.get_finalized_function(id);
                // SAFETY: the function was defined with `kernel_signature`, which is this type.
                let f = unsafe { std::mem::transmute::<*const u8, KernelFn>(p) };
                Kernel { f, n_roots }
            })
            .collect();
        Ok((self.module, kernels))
    }
}

/// The roots of the interpreter's groups, compiled in this order.
struct Plan {
    scalar_rhs: usize,
    loop_rhs: Vec<usize>,
    scalar_jac: usize,
    range_jac: Vec<(u32, u32, usize)>,
    loop_jac: Vec<usize>,
    outputs: usize,
    array_outputs: Vec<usize>,
    inits: usize,
    loop_inits: Vec<usize>,
    event_g: usize,
    event_apply: Vec<usize>,
    starts: usize,
    sums: Vec<usize>,
}

impl Jitted {
    /// Compiles every group of the interpreter's model; on failure, why.
    pub fn new(interp: &Interpreted) -> Result<Jitted, JitError> {
        Jitted::with_settings(interp, &[])
    }

    /// [`Jitted::new`] with Cranelift settings (name, value) applied after this module's own,
    /// for example `("enable_verifier", "true")` to have Cranelift's verifier check every
    /// kernel. A setting Cranelift does not know or refuses is a [`JitError::Setting`].
    pub fn with_settings(interp: &Interpreted, settings: &[(&str, &str)]) -> Result<Jitted, JitError> {
        let model = interp.model.clone();
        let structure = interp.structure.clone();
        let mut c = Compiler::new(settings)?;
        let m = &model;
        let store = |c: &mut Compiler, roots: Vec<ExprId>| c.kernel(m, &roots, Mode::Store);
        // The sums fused into each loop of the right-hand side, as the emitted `rhs` has them.
        let fused_rhs = crate::fusion::rhs_fusion(m, &structure);
        let plan = Plan {
            scalar_rhs: store(&mut c, m.equations.iter().map(|e| e.rhs).collect())?,
            loop_rhs: m
                .loops
                .iter()
                .zip(&fused_rhs)
                .map(|(l, sums)| {
                    let mut roots: Vec<ExprId> = l.equations.iter().map(|e| e.rhs).collect();
                    roots.extend(sums.iter().map(|&k| m.arena.sum_info(k).body));
                    c.kernel(m, &roots, Mode::StoreAndAccumulate(sums.len()))
                })
                .collect::<Result<_, _>>()?,
            scalar_jac: store(
                &mut c,
                structure
                    .scalar_rows
                    .iter()
                    .flat_map(|r| r.entries.iter().filter(|e| !matches!(e.0, Col::Range(_))).map(|e| e.1))
                    .collect(),
            )?,
            range_jac: structure
                .scalar_rows
                .iter()
                .flat_map(|r| {
                    r.entries.iter().filter_map(move |e| match e.0 {
                        Col::Range(a) => Some((r.state, a, e.1)),
                        _ => None,
                    })
                })
                .map(|(s, a, e)| Ok((s, a, store(&mut c, vec![e])?)))
                .collect::<Result<_, JitError>>()?,
            loop_jac: structure
                .loops
                .iter()
                .map(|lr| store(&mut c, lr.rows.iter().flat_map(|r| r.entries.iter().map(|e| e.1)).collect()))
                .collect::<Result<_, _>>()?,
            outputs: store(&mut c, m.outputs.iter().map(|o| o.expr).collect())?,
            array_outputs: m
                .array_outputs
                .iter()
                .map(|o| store(&mut c, vec![o.expr]))
                .collect::<Result<_, _>>()?,
            inits: store(&mut c, m.inits.iter().map(|e| e.rhs).collect())?,
            loop_inits: m
                .loops
                .iter()
                .map(|l| store(&mut c, l.inits.iter().map(|e| e.rhs).collect()))
                .collect::<Result<_, _>>()?,
            event_g: store(&mut c, m.events.iter().map(|e| e.g).collect())?,
            event_apply: m
                .events
                .iter()
                .map(|e| {
                    store(&mut c, e.guard.iter().copied().chain(e.assigns.iter().map(|a| a.1)).collect())
                })
                .collect::<Result<_, _>>()?,
            starts: store(&mut c, m.starts.iter().map(|s| s.1).collect())?,
            sums: (0..m.arena.n_sums() as u32)
                .map(|k| c.kernel(m, &[m.arena.sum_info(k).body], Mode::Accumulate))
                .collect::<Result<_, _>>()?,
        };
        let (module, ks) = c.finish()?;
        let arena = &model.arena;
        let all = |roots: Vec<ExprId>| arena.sums_needed(&roots);
        let sums_rhs = crate::fusion::sums_before_loops(&model, &fused_rhs);
        let sums_jac = all(structure
            .scalar_rows
            .iter()
            .chain(structure.loops.iter().flat_map(|l| l.rows.iter()))
            .flat_map(|r| r.entries.iter().map(|e| e.1))
            .collect());
        let sums_outputs = all(model.outputs.iter().map(|o| o.expr).collect());
        let sums_array_outputs = model.array_outputs.iter().map(|o| arena.sums_needed(&[o.expr])).collect();
        let sums_inits = all(model
            .inits
            .iter()
            .chain(model.loops.iter().flat_map(|l| l.inits.iter()))
            .map(|e| e.rhs)
            .collect());
        let sums_events = all(model
            .events
            .iter()
            .flat_map(|e| std::iter::once(e.g).chain(e.guard).chain(e.assigns.iter().map(|a| a.1)))
            .chain(model.starts.iter().map(|s| s.1))
            .collect());
        let tables = model.tables.iter().map(|t| t.data.clone()).collect();
        let k = |i: usize| ks[i];
        Ok(Jitted {
            scalar_rhs: k(plan.scalar_rhs),
            loop_rhs: plan.loop_rhs.iter().map(|&i| k(i)).collect(),
            scalar_jac: k(plan.scalar_jac),
            range_jac: plan.range_jac.iter().map(|&(s, a, i)| (s, a, k(i))).collect(),
            loop_jac: plan.loop_jac.iter().map(|&i| k(i)).collect(),
            outputs: k(plan.outputs),
            array_outputs: plan.array_outputs.iter().map(|&i| k(i)).collect(),
            inits: k(plan.inits),
            loop_inits: plan.loop_inits.iter().map(|&i| k(i)).collect(),
            event_g: k(plan.event_g),
            event_apply: plan.event_apply.iter().map(|&i| k(i)).collect(),
            starts: k(plan.starts),
            sum_kernels: plan.sums.iter().map(|&i| k(i)).collect(),
            sums_rhs,
            fused_rhs,
            sums_jac,
            sums_outputs,
            sums_array_outputs,
            sums_inits,
            sums_events,
            size_params: (0..model.params.len() as u32)
                .filter(|&k| model.params[k as usize].is_size)
                .collect(),
            array_params: (0..model.params.len()).filter(|&k| model.params[k].size.is_some()).collect(),
            tables,
            module: Some(module),
            model,
            structure,
            scratch: RefCell::new(Scratch::default()),
        })
    }

    /// The flat model this was compiled from.
    pub fn model(&self) -> &FlatModel {
        &self.model
    }

    fn layout_for(&self, p: &ParamValues) -> Layout {
        let (offsets, n_states) = sparsity::layout(&self.model, &p.scalars);
        let sizes = self
            .model
            .states
            .iter()
            .map(|s| s.size.map_or(1, |k| self.model.size_of(&p.scalars, k)))
            .collect();
        let (row_ptr, col_idx) = sparsity::csr(&self.model, &self.structure, &p.scalars);
        let slot = |row: usize, col: usize| {
            let cols = &col_idx[row_ptr[row]..row_ptr[row + 1]];
            cols.binary_search(&col).map_or(usize::MAX, |k| row_ptr[row] + k)
        };
        let mut place_scalar = Vec::new();
        for r in &self.structure.scalar_rows {
            let row = offsets[r.state as usize];
            for (c, _) in &r.entries {
                if let Col::Range(_) = c {
                    continue;
                }
                place_scalar.push(slot(row, sparsity::col_of(&self.model, &p.scalars, &offsets, *c, 0)));
            }
        }
        let place_range = self
            .range_jac
            .iter()
            .map(|(state, a, _)| {
                let row = offsets[*state as usize];
                let n = self.model.size_of(&p.scalars, self.model.states[*a as usize].size.unwrap_or(0));
                (0..n).map(|i| slot(row, offsets[*a as usize] + i)).collect()
            })
            .collect();
        let place_loop = self
            .structure
            .loops
            .iter()
            .map(|lr| {
                let n = self.model.size_of(&p.scalars, lr.size);
                let mut v = Vec::new();
                for i in 0..n {
                    for r in &lr.rows {
                        let row = offsets[r.state as usize] + i;
                        for (c, _) in &r.entries {
                            v.push(slot(row, sparsity::col_of(&self.model, &p.scalars, &offsets, *c, i)));
                        }
                    }
                }
                v
            })
            .collect();
        let rhs_scalar = self.model.equations.iter().map(|e| offsets[e.state as usize]).collect();
        let rhs_loops = self
            .model
            .loops
            .iter()
            .map(|lp| lp.equations.iter().map(|e| offsets[e.state as usize]).collect())
            .collect();
        Layout {
            sizes_key: self.size_params.iter().map(|&k| self.model.size_of(&p.scalars, k)).collect(),
            offsets,
            sizes,
            n_states,
            n_nonzeros: col_idx.len(),
            place_scalar,
            place_range,
            place_loop,
            rhs_scalar,
            rhs_loops,
        }
    }

    /// Fills the scratch's layout, inputs, discretes and array slots for a call at `p`; returns
    /// the environment (its `x` and `t` still to be set).
    fn prepare(&self, s: &mut Scratch, u: &[f64], p: &ParamValues) -> Env {
        let same_sizes = |l: &Layout| {
            self.size_params.iter().zip(&l.sizes_key).all(|(&k, &n)| self.model.size_of(&p.scalars, k) == n)
        };
        if s.layout.as_ref().is_none_or(|l| !same_sizes(l)) {
            s.layout = Some(self.layout_for(p));
        }
        // The caller's inputs and discretes when there are enough of them, else a copy padded
        // with NaN (what the interpreter reads for a missing one).
        let padded = |have: &[f64], n: usize, buf: &mut Vec<f64>| -> *const f64 {
            if have.len() >= n {
                return have.as_ptr();
            }
            buf.clear();
            buf.extend((0..n).map(|k| have.get(k).copied().unwrap_or(f64::NAN)));
            buf.as_ptr()
        };
        let u_ptr = padded(u, self.model.inputs.len(), &mut s.u);
        let discretes_ptr = padded(&p.discretes, self.model.discretes.len(), &mut s.discretes);
        if s.sums.len() < self.sum_kernels.len() {
            s.sums.resize(self.sum_kernels.len(), f64::NAN);
        }
        // One slot per parameter, by its index; only the array parameters' slots are read.
        s.arrays.resize(self.model.params.len(), ArraySlot { ptr: std::ptr::null(), len: 0 });
        for &k in &self.array_params {
            s.arrays[k] = p.arrays.get(k).map_or(ArraySlot { ptr: std::ptr::null(), len: 0 }, |a| {
                ArraySlot { ptr: a.as_ptr(), len: a.len() }
            });
        }
        let l = s.layout.as_ref().expect("layout set above");
        Env {
            t: 0.0,
            x: std::ptr::null(),
            u: u_ptr,
            scalars: p.scalars.as_ptr(),
            arrays: s.arrays.as_ptr(),
            discretes: discretes_ptr,
            sums: s.sums.as_ptr(),
            offsets: l.offsets.as_ptr(),
            sizes: l.sizes.as_ptr(),
            tables: self.tables.as_ptr(),
            nan: f64::NAN,
        }
    }

    /// Runs kernel `k` over `n` elements of a loop of size `n_loop`, root `r` into `dst[r]`.
    ///
    /// # Safety
    /// `env` points at live data for this model at these parameters, `x` has the layout's
    /// length, and each `dst[r]` has room for `n` values (one for `Accumulate`).
    unsafe fn run(env: &Env, k: Kernel, n: usize, n_loop: usize, dst: &[*mut f64]) {
        debug_assert!(dst.len() >= k.n_roots);
        // SAFETY: as the function's contract says; the kernel reads nothing else.
        unsafe { (k.f)(env, n as u64, n_loop as u64, dst.as_ptr()) }
    }

    fn sums(&self, s: &mut Scratch, env: &Env, needed: &[u32], p: &ParamValues) {
        let base = s.sums.as_mut_ptr();
        for &k in needed {
            let n = self.model.size_of(&p.scalars, self.model.arena.sum_info(k).size);
            // SAFETY: `base` has one slot per sum; the kernel reads the environment only.
            unsafe { Self::run(env, self.sum_kernels[k as usize], n, n, &[base.add(k as usize)]) };
        }
    }

    /// Runs a scalar kernel into `s.out` (resized to its roots).
    fn scalar_into_out(s: &mut Scratch, env: &Env, k: Kernel) {
        s.out.clear();
        s.out.resize(k.n_roots, 0.0);
        let base = s.out.as_mut_ptr();
        s.dst.clear();
        // SAFETY: each root has its slot in `out`.
        s.dst.extend((0..k.n_roots).map(|r| unsafe { base.add(r) }));
        // SAFETY: as above.
        unsafe { Self::run(env, k, 1, 0, &s.dst) };
    }

    fn check_x(&self, s: &Scratch, x: &[f64], what: &str) {
        let n = s.layout.as_ref().map_or(0, |l| l.n_states);
        assert!(x.len() >= n, "{what} has {} values, but the model has {n} states", x.len());
    }

    pub fn rhs(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, dx: &mut [f64]) {
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        self.check_x(s, dx, "dx");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_rhs, p);
        let l = s.layout.as_ref().expect("prepared");
        let base = dx.as_mut_ptr();
        let sums = s.sums.as_mut_ptr();
        // The loops first: they accumulate the sums that the scalar equations read.
        for (((lp, k), offsets), fused) in
            self.model.loops.iter().zip(&self.loop_rhs).zip(&l.rhs_loops).zip(&self.fused_rhs)
        {
            let n = self.model.size_of(&p.scalars, lp.size);
            s.dst.clear();
            // SAFETY: each loop state's `n` elements start at its offset inside `dx`.
            s.dst.extend(offsets.iter().map(|&o| unsafe { base.add(o) }));
            for &k in fused {
                // SAFETY: `sums` has one slot per sum of the model; zero is the total of no elements.
                unsafe { *sums.add(k as usize) = 0.0 };
                s.dst.push(unsafe { sums.add(k as usize) });
            }
            // SAFETY: as above.
            unsafe { Self::run(&env, *k, n, n, &s.dst) };
        }
        s.dst.clear();
        // SAFETY: every state's offset is inside `dx`, checked above.
        s.dst.extend(l.rhs_scalar.iter().map(|&o| unsafe { base.add(o) }));
        // SAFETY: one element per scalar equation.
        unsafe { Self::run(&env, self.scalar_rhs, 1, 0, &s.dst) };
    }

    /// The Jacobian's values in the CSR order of [`Interpreted::jacobian_pattern`].
    pub fn jacobian(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, values: &mut [f64]) {
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        values.iter_mut().for_each(|v| *v = 0.0);
        self.sums(s, &env, &self.sums_jac, p);
        let nnz = values.len().min(s.layout.as_ref().map_or(0, |l| l.n_nonzeros));
        let place = |values: &mut [f64], slot: usize, v: f64| {
            if slot < nnz {
                values[slot] += v;
            }
        };
        Self::scalar_into_out(s, &env, self.scalar_jac);
        let l = s.layout.as_ref().expect("prepared");
        for (slot, v) in l.place_scalar.iter().zip(&s.out) {
            place(values, *slot, *v);
        }
        for ((_, _, k), slots) in self.range_jac.iter().zip(&l.place_range) {
            s.out.clear();
            s.out.resize(slots.len(), 0.0);
            let n = slots.len();
            // SAFETY: `out` has one slot per element.
            unsafe { Self::run(&env, *k, n, n, &[s.out.as_mut_ptr()]) };
            for (slot, v) in slots.iter().zip(&s.out) {
                place(values, *slot, *v);
            }
        }
        for ((lr, k), slots) in self.structure.loops.iter().zip(&self.loop_jac).zip(&l.place_loop) {
            let n = self.model.size_of(&p.scalars, lr.size);
            let e = k.n_roots;
            s.out.clear();
            s.out.resize(n * e, 0.0);
            let base = s.out.as_mut_ptr();
            s.dst.clear();
            // SAFETY: entry `r` of the elements is the column `r * n .. (r + 1) * n` of `out`.
            s.dst.extend((0..e).map(|r| unsafe { base.add(r * n) }));
            // SAFETY: as above.
            unsafe { Self::run(&env, *k, n, n, &s.dst) };
            for i in 0..n {
                for r in 0..e {
                    place(values, slots[i * e + r], s.out[r * n + i]);
                }
            }
        }
    }

    pub fn outputs(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, y: &mut [f64]) {
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_outputs, p);
        Self::scalar_into_out(s, &env, self.outputs);
        for (yi, v) in y.iter_mut().zip(&s.out) {
            *yi = *v;
        }
    }

    /// Writes every element of indexed output `k` into `y[..n]`, as
    /// [`Interpreted::array_output`] does. Panics if there is no indexed output `k` or `y` is
    /// too short.
    pub fn array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], p: &ParamValues, y: &mut [f64]) {
        let info = &self.model.array_outputs[k];
        let n = self.model.size_of(&p.scalars, info.size);
        assert!(
            y.len() >= n,
            "indexed output `{}` has {n} elements, but `y` has room for {}",
            info.name,
            y.len()
        );
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_array_outputs[k], p);
        // SAFETY: `y` has room for the `n` elements, checked above.
        unsafe { Self::run(&env, self.array_outputs[k], n, n, &[y.as_mut_ptr()]) };
    }

    pub fn initial_state(&self, p: &ParamValues, x: &mut [f64]) {
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, &[], p);
        self.check_x(s, x, "x");
        x.iter_mut().for_each(|v| *v = 0.0);
        let zeros = vec![0.0; x.len()];
        env.x = zeros.as_ptr();
        self.sums(s, &env, &self.sums_inits, p);
        let l = s.layout.as_ref().expect("prepared");
        let base = x.as_mut_ptr();
        s.dst.clear();
        // SAFETY: every state's offset is inside `x`, checked above.
        s.dst.extend(self.model.inits.iter().map(|e| unsafe { base.add(l.offsets[e.state as usize]) }));
        // SAFETY: as above.
        unsafe { Self::run(&env, self.inits, 1, 0, &s.dst) };
        for (lp, k) in self.model.loops.iter().zip(&self.loop_inits) {
            let n = self.model.size_of(&p.scalars, lp.size);
            s.dst.clear();
            // SAFETY: each loop state's `n` elements start at its offset inside `x`.
            s.dst.extend(lp.inits.iter().map(|e| unsafe { base.add(l.offsets[e.state as usize]) }));
            // SAFETY: as above.
            unsafe { Self::run(&env, *k, n, n, &s.dst) };
        }
    }

    /// The event functions, as [`Interpreted::event_values`].
    pub fn event_values(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, g: &mut [f64]) {
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_events, p);
        Self::scalar_into_out(s, &env, self.event_g);
        for (gi, v) in g.iter_mut().zip(&s.out) {
            *gi = *v;
        }
    }

    /// Applies event `k`, as [`Interpreted::apply_event`]. Panics if there is no event `k`.
    pub fn apply_event(&self, k: usize, t: f64, x: &[f64], u: &[f64], p: &mut ParamValues) {
        let event = &self.model.events[k];
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_events, p);
        Self::scalar_into_out(s, &env, self.event_apply[k]);
        let guarded = usize::from(event.guard.is_some());
        if guarded == 1 && !crate::expr::truth(s.out[0]) {
            return;
        }
        for ((d, _), v) in event.assigns.iter().zip(&s.out[guarded..]) {
            p.discretes[*d as usize] = *v;
        }
    }

    /// Starts a run, as [`Interpreted::init_events`].
    pub fn init_events(&self, t: f64, x: &[f64], u: &[f64], p: &mut ParamValues) {
        p.discretes.clear();
        p.discretes.extend(self.model.discretes.iter().map(|d| d.init));
        if self.model.starts.is_empty() {
            return;
        }
        let s = &mut *self.scratch.borrow_mut();
        let mut env = self.prepare(s, u, p);
        self.check_x(s, x, "x");
        env.t = t;
        env.x = x.as_ptr();
        self.sums(s, &env, &self.sums_events, p);
        Self::scalar_into_out(s, &env, self.starts);
        for ((d, _), v) in self.model.starts.iter().zip(&s.out) {
            p.discretes[*d as usize] = *v;
        }
    }
}

#[cfg(test)]
mod tests {
    use cranelift_codegen::ir::InstBuilder;
    use cranelift_module::Module;

    use super::{Compiler, JitError};

    /// A kernel that Cranelift's verifier rejects (it adds two floating-point values with the
    /// integer add) is a `JitError::Kernel` that says which kernel and what the verifier found,
    /// in one line.
    #[test]
    fn a_kernel_the_verifier_rejects_is_a_kernel_error_in_one_line() {
        let mut c = Compiler::new(&[("enable_verifier", "true")]).expect("the host is supported");
        let e = c
            .define(0, |mut b, module, _| {
                let entry = b.create_block();
                b.append_block_params_for_function_params(entry);
                b.switch_to_block(entry);
                let x = b.ins().f64const(1.0);
                b.ins().iadd(x, x);
                b.ins().return_(&[]);
                b.seal_all_blocks();
                b.finalize(module.target_config());
            })
            .expect_err("the verifier rejects it");
        let JitError::Kernel { kernel, .. } = &e else { panic!("not a kernel error: {e:?}") };
        assert_eq!(*kernel, 0);
        let text = e.to_string();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(text.starts_with("Cranelift could not compile kernel 0: "), "{text}");
        assert!(text.contains("iadd"), "the verifier's message names the instruction: {text}");
    }

    /// A setting Cranelift does not know is a `JitError::Setting` naming it.
    #[test]
    fn an_unknown_setting_is_a_setting_error() {
        let e = Compiler::new(&[("no_such_setting", "1")]).err().expect("refused");
        assert!(matches!(&e, JitError::Setting { name, .. } if name == "no_such_setting"), "{e:?}");
    }
}
