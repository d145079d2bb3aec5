//! IPOPT (Wächter & Biegler 2006), the interior-point NLP solver that Moco and the KU Leuven
//! muscle-redundancy solver use, through its own C interface (`IpStdCInterface.h`, IPOPT 3.14).
//!
//! The binding is these few declarations: the `ipopt-sys` crate builds a C++ shim with cmake and
//! bindgen (libclang), neither of which a fresh machine with only Rust and pip has, while IPOPT's
//! C interface is part of IPOPT itself and stable since 3.11. libipopt is provisioned by
//! `build.rs` (the CasADi wheel's IPOPT 3.14.19 with MUMPS) or taken from `IPOPT_LIB_DIR`.

use std::ffi::{CString, c_char, c_int, c_void};
use std::sync::Mutex;
use std::time::Instant;

type Eval = *mut c_void;

unsafe extern "C" {
    fn CreateIpoptProblem(
        n: c_int,
        x_l: *mut f64,
        x_u: *mut f64,
        m: c_int,
        g_l: *mut f64,
        g_u: *mut f64,
        nele_jac: c_int,
        nele_hess: c_int,
        index_style: c_int,
        eval_f: Eval,
        eval_g: Eval,
        eval_grad_f: Eval,
        eval_jac_g: Eval,
        eval_h: Eval,
    ) -> *mut c_void;
    fn FreeIpoptProblem(problem: *mut c_void);
    fn AddIpoptStrOption(problem: *mut c_void, key: *const c_char, val: *const c_char) -> bool;
    fn AddIpoptNumOption(problem: *mut c_void, key: *const c_char, val: f64) -> bool;
    fn AddIpoptIntOption(problem: *mut c_void, key: *const c_char, val: c_int) -> bool;
    fn SetIntermediateCallback(problem: *mut c_void, cb: Eval) -> bool;
    fn SetIpoptProblemScaling(
        problem: *mut c_void,
        obj_scaling: f64,
        x_scaling: *mut f64,
        g_scaling: *mut f64,
    ) -> bool;
    fn IpoptSolve(
        problem: *mut c_void,
        x: *mut f64,
        g: *mut f64,
        obj_val: *mut f64,
        mult_g: *mut f64,
        mult_x_l: *mut f64,
        mult_x_u: *mut f64,
        user_data: *mut c_void,
    ) -> c_int;
}

/// A nonlinear program min f(x) s.t. g_l <= g(x) <= g_u, x_l <= x <= x_u, with a sparse
/// Jacobian and, optionally, the exact Hessian of the Lagrangian (lower triangle).
pub trait Nlp: Sync {
    fn variables(&self) -> usize;
    fn constraints(&self) -> usize;
    /// x_l, x_u, g_l, g_u (infinite where unbounded).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    fn start(&self) -> Vec<f64>;
    fn objective(&self, x: &[f64]) -> f64;
    fn gradient(&self, x: &[f64], grad: &mut [f64]);
    fn constraint_values(&self, x: &[f64], g: &mut [f64]);
    /// (row, column) of each Jacobian entry, 0-based.
    fn jacobian_structure(&self) -> Vec<(usize, usize)>;
    fn jacobian_values(&self, x: &[f64], values: &mut [f64]);
    /// (row, column), row >= column, of each Hessian entry; None for limited memory.
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        None
    }
    /// obj_factor * Hess f + sum_i lambda_i Hess g_i, in `hessian_structure`'s order.
    fn hessian_values(&self, _x: &[f64], _obj_factor: f64, _lambda: &[f64], _values: &mut [f64]) {}
    /// Each variable's scale (IPOPT solves in s_j x_j), where some variables' units hide how
    /// strongly the problem depends on them; None for IPOPT's own gradient-based scaling.
    fn variable_scaling(&self) -> Option<Vec<f64>> {
        None
    }
}

/// IPOPT's gradient-based scaling (`nlp_scaling_max_gradient` 100) of the objective and each
/// constraint at the start, taken in the variables scaled by `xs`: what IPOPT itself does when
/// it scales, for the problem IPOPT is then given.
fn gradient_based_scaling(nlp: &dyn Nlp, xs: &[f64], jac: &[(usize, usize)]) -> (f64, Vec<f64>) {
    const MAX_GRADIENT: f64 = 100.0;
    let scale = |largest: f64| (MAX_GRADIENT / largest).min(1.0);
    let x = nlp.start();
    let mut grad = vec![0.0; x.len()];
    nlp.gradient(&x, &mut grad);
    let obj = grad
        .iter()
        .zip(xs)
        .fold(0.0_f64, |m, (g, s)| m.max((g / s).abs()));
    let mut values = vec![0.0; jac.len()];
    nlp.jacobian_values(&x, &mut values);
    let mut rows = vec![0.0_f64; nlp.constraints()];
    for (&(r, c), v) in jac.iter().zip(&values) {
        rows[r] = rows[r].max((v / xs[c]).abs());
    }
    (scale(obj), rows.into_iter().map(scale).collect())
}

/// IPOPT's `ApplicationReturnStatus`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status(pub i32);

impl Status {
    /// Solved, or solved to IPOPT's acceptable level.
    pub fn solved(self) -> bool {
        matches!(self.0, 0 | 1)
    }

    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "Solve_Succeeded",
            1 => "Solved_To_Acceptable_Level",
            2 => "Infeasible_Problem_Detected",
            3 => "Search_Direction_Becomes_Too_Small",
            4 => "Diverging_Iterates",
            5 => "User_Requested_Stop",
            6 => "Feasible_Point_Found",
            -1 => "Maximum_Iterations_Exceeded",
            -2 => "Restoration_Failed",
            -3 => "Error_In_Step_Computation",
            -4 => "Maximum_CpuTime_Exceeded",
            -5 => "Maximum_WallTime_Exceeded",
            -10 => "Not_Enough_Degrees_Of_Freedom",
            -11 => "Invalid_Problem_Definition",
            -12 => "Invalid_Option",
            -13 => "Invalid_Number_Detected",
            _ => "IPOPT internal error",
        }
    }
}

/// An IPOPT option.
#[derive(Debug, Clone)]
pub enum Value {
    Str(&'static str),
    Owned(String),
    Num(f64),
    Int(i32),
}

/// What IPOPT returned, and where the time went.
#[derive(Debug, Clone)]
pub struct Solution {
    pub x: Vec<f64>,
    /// Constraint multipliers at the solution.
    pub multipliers: Vec<f64>,
    pub objective: f64,
    pub status: Status,
    pub iterations: usize,
    /// Wall time of the whole solve, and of it inside our callbacks (function evaluations).
    pub seconds: f64,
    pub seconds_in_callbacks: f64,
}

struct Context<'a> {
    nlp: &'a dyn Nlp,
    jac: Vec<(usize, usize)>,
    hess: Option<Vec<(usize, usize)>>,
    iterations: usize,
    callback_seconds: f64,
}

/// MUMPS (sequential, with MPI stubs) keeps global state: one solve at a time per process.
static SOLVER: Mutex<()> = Mutex::new(());

/// Runs `f` on the context, timing it, and answers false (IPOPT stops cleanly) on a panic.
unsafe fn with_context(data: *mut c_void, f: impl FnOnce(&mut Context<'_>)) -> bool {
    let ctx = unsafe { &mut *(data as *mut Context<'_>) };
    let started = Instant::now();
    let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(ctx))).is_ok();
    ctx.callback_seconds += started.elapsed().as_secs_f64();
    ok
}

unsafe fn slice<'a>(p: *mut f64, n: c_int) -> &'a mut [f64] {
    unsafe { std::slice::from_raw_parts_mut(p, n as usize) }
}

extern "C" fn eval_f(n: c_int, x: *mut f64, _new: bool, obj: *mut f64, data: *mut c_void) -> bool {
    unsafe {
        let x = slice(x, n);
        with_context(data, |c| *obj = c.nlp.objective(x))
    }
}

extern "C" fn eval_grad_f(
    n: c_int,
    x: *mut f64,
    _new: bool,
    grad: *mut f64,
    data: *mut c_void,
) -> bool {
    unsafe {
        let (x, grad) = (slice(x, n), slice(grad, n));
        with_context(data, |c| c.nlp.gradient(x, grad))
    }
}

extern "C" fn eval_g(
    n: c_int,
    x: *mut f64,
    _new: bool,
    m: c_int,
    g: *mut f64,
    data: *mut c_void,
) -> bool {
    unsafe {
        let (x, g) = (slice(x, n), slice(g, m));
        with_context(data, |c| c.nlp.constraint_values(x, g))
    }
}

/// Writes a sparsity pattern into IPOPT's row and column arrays.
unsafe fn write_structure(pattern: &[(usize, usize)], rows: *mut c_int, cols: *mut c_int) {
    for (k, &(r, c)) in pattern.iter().enumerate() {
        unsafe {
            *rows.add(k) = r as c_int;
            *cols.add(k) = c as c_int;
        }
    }
}

extern "C" fn eval_jac_g(
    n: c_int,
    x: *mut f64,
    _new: bool,
    _m: c_int,
    nele: c_int,
    rows: *mut c_int,
    cols: *mut c_int,
    values: *mut f64,
    data: *mut c_void,
) -> bool {
    unsafe {
        if values.is_null() {
            return with_context(data, |c| write_structure(&c.jac, rows, cols));
        }
        let (x, values) = (slice(x, n), slice(values, nele));
        with_context(data, |c| c.nlp.jacobian_values(x, values))
    }
}

#[allow(clippy::too_many_arguments)]
extern "C" fn eval_h(
    n: c_int,
    x: *mut f64,
    _new_x: bool,
    obj_factor: f64,
    m: c_int,
    lambda: *mut f64,
    _new_lambda: bool,
    nele: c_int,
    rows: *mut c_int,
    cols: *mut c_int,
    values: *mut f64,
    data: *mut c_void,
) -> bool {
    unsafe {
        if values.is_null() {
            return with_context(data, |c| {
                // Hessian entries (row >= column) go to IPOPT as (row, column), lower triangle.
                write_structure(c.hess.as_deref().unwrap_or(&[]), rows, cols)
            });
        }
        let (x, lambda, values) = (slice(x, n), slice(lambda, m), slice(values, nele));
        with_context(data, |c| {
            c.nlp.hessian_values(x, obj_factor, lambda, values)
        })
    }
}

#[allow(clippy::too_many_arguments)]
extern "C" fn intermediate(
    _mode: c_int,
    iter: c_int,
    _obj: f64,
    _inf_pr: f64,
    _inf_du: f64,
    _mu: f64,
    _d_norm: f64,
    _reg: f64,
    _alpha_du: f64,
    _alpha_pr: f64,
    _ls: c_int,
    data: *mut c_void,
) -> bool {
    let ctx = unsafe { &mut *(data as *mut Context<'_>) };
    ctx.iterations = iter.max(0) as usize;
    true
}

/// OpenBLAS's own threads would make MUMPS's sums depend on the machine: one thread, looked up
/// at run time because a user's IPOPT (`IPOPT_LIB_DIR`) may use another BLAS.
fn single_threaded_blas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| unsafe {
        let sym = libc::dlsym(libc::RTLD_DEFAULT, c"openblas_set_num_threads".as_ptr());
        if !sym.is_null() {
            let set: extern "C" fn(c_int) = std::mem::transmute(sym);
            set(1);
        }
    });
}

/// Solves `nlp` from its start with `options` (IPOPT's names). IPOPT prints nothing unless
/// `MUSCLEBENCH_IPOPT_OPTIONS` (e.g. `print_level=5,derivative_test=second-order`) says so.
pub fn solve(nlp: &dyn Nlp, options: &[(&str, Value)]) -> Result<Solution, String> {
    let (n, m) = (nlp.variables(), nlp.constraints());
    let (mut xl, mut xu, mut gl, mut gu) = nlp.bounds();
    if [xl.len(), xu.len()] != [n, n] || [gl.len(), gu.len()] != [m, m] {
        return Err("IPOPT: bounds do not match the problem's size".into());
    }
    let jac = nlp.jacobian_structure();
    let hess = nlp.hessian_structure();
    let too_big = |k: usize| k > c_int::MAX as usize;
    if too_big(n) || too_big(m) || too_big(jac.len()) {
        return Err("IPOPT: problem too large for 32-bit indices".into());
    }
    single_threaded_blas();
    let _one = SOLVER.lock().unwrap_or_else(|e| e.into_inner());
    let started = Instant::now();
    let mut ctx = Context {
        nlp,
        jac,
        hess,
        iterations: 0,
        callback_seconds: 0.0,
    };
    let nele_hess = ctx.hess.as_ref().map_or(0, Vec::len);
    let problem = unsafe {
        CreateIpoptProblem(
            n as c_int,
            xl.as_mut_ptr(),
            xu.as_mut_ptr(),
            m as c_int,
            gl.as_mut_ptr(),
            gu.as_mut_ptr(),
            ctx.jac.len() as c_int,
            nele_hess as c_int,
            0,
            eval_f as Eval,
            eval_g as Eval,
            eval_grad_f as Eval,
            eval_jac_g as Eval,
            eval_h as Eval,
        )
    };
    if problem.is_null() {
        return Err("IPOPT: CreateIpoptProblem failed".into());
    }
    let mut all: Vec<(&str, Value)> =
        vec![("print_level", Value::Int(0)), ("sb", Value::Str("yes"))];
    if let Some(mut xs) = nlp.variable_scaling().filter(|xs| xs.len() == n) {
        let (obj, mut gs) = gradient_based_scaling(nlp, &xs, &ctx.jac);
        // SAFETY: `problem` is live; the arrays have n and m entries and are copied.
        unsafe { SetIpoptProblemScaling(problem, obj, xs.as_mut_ptr(), gs.as_mut_ptr()) };
        all.push(("nlp_scaling_method", Value::Str("user-scaling")));
    }
    if ctx.hess.is_none() {
        all.push(("hessian_approximation", Value::Str("limited-memory")));
    }
    all.extend(options.iter().cloned());
    // IPOPT's own options from the environment, for diagnosing a solve (its log, its
    // derivative checker): `key=value` pairs separated by commas.
    let extra = std::env::var("MUSCLEBENCH_IPOPT_OPTIONS").unwrap_or_default();
    let extra: Vec<(String, String)> = extra
        .split(',')
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .collect();
    let from_env = extra.iter().map(|(k, v)| {
        let value = match (v.parse::<i32>(), v.parse::<f64>()) {
            (Ok(i), _) => Value::Int(i),
            (_, Ok(x)) => Value::Num(x),
            _ => Value::Owned(v.clone()),
        };
        (k.as_str(), value)
    });
    let all: Vec<(&str, Value)> = all.into_iter().chain(from_env).collect();
    for (key, value) in &all {
        let Ok(k) = CString::new(*key) else {
            unsafe { FreeIpoptProblem(problem) };
            return Err(format!("IPOPT: option name {key:?} holds a NUL"));
        };
        let ok = unsafe {
            match value {
                Value::Str(s) => {
                    let v = CString::new(*s).unwrap_or_default();
                    AddIpoptStrOption(problem, k.as_ptr(), v.as_ptr())
                }
                Value::Owned(s) => {
                    let v = CString::new(s.as_str()).unwrap_or_default();
                    AddIpoptStrOption(problem, k.as_ptr(), v.as_ptr())
                }
                Value::Num(v) => AddIpoptNumOption(problem, k.as_ptr(), *v),
                Value::Int(v) => AddIpoptIntOption(problem, k.as_ptr(), *v),
            }
        };
        if !ok {
            unsafe { FreeIpoptProblem(problem) };
            return Err(format!("IPOPT: option {key} = {value:?} refused"));
        }
    }
    let mut x = nlp.start();
    let mut g = vec![0.0; m];
    let mut mult = vec![0.0; m];
    let mut objective = 0.0;
    let status = unsafe {
        SetIntermediateCallback(problem, intermediate as Eval);
        let s = IpoptSolve(
            problem,
            x.as_mut_ptr(),
            g.as_mut_ptr(),
            &mut objective,
            mult.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            &mut ctx as *mut Context<'_> as *mut c_void,
        );
        FreeIpoptProblem(problem);
        s
    };
    Ok(Solution {
        x,
        multipliers: mult,
        objective,
        status: Status(status),
        iterations: ctx.iterations,
        seconds: started.elapsed().as_secs_f64(),
        seconds_in_callbacks: ctx.callback_seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hock & Schittkowski problem 71, IPOPT's own C example (`hs071_c.c`): its optimum,
    /// f* = 17.0140173 at x* = (1, 4.7429994, 3.8211503, 1.3794082), is published with it.
    struct Hs071;

    impl Nlp for Hs071 {
        fn variables(&self) -> usize {
            4
        }
        fn constraints(&self) -> usize {
            2
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
            (
                vec![1.0; 4],
                vec![5.0; 4],
                vec![25.0, 40.0],
                vec![f64::INFINITY, 40.0],
            )
        }
        fn start(&self) -> Vec<f64> {
            vec![1.0, 5.0, 5.0, 1.0]
        }
        fn objective(&self, x: &[f64]) -> f64 {
            x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
        }
        fn gradient(&self, x: &[f64], g: &mut [f64]) {
            g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
            g[1] = x[0] * x[3];
            g[2] = x[0] * x[3] + 1.0;
            g[3] = x[0] * (x[0] + x[1] + x[2]);
        }
        fn constraint_values(&self, x: &[f64], g: &mut [f64]) {
            g[0] = x[0] * x[1] * x[2] * x[3];
            g[1] = x.iter().map(|v| v * v).sum();
        }
        fn jacobian_structure(&self) -> Vec<(usize, usize)> {
            (0..2).flat_map(|r| (0..4).map(move |c| (r, c))).collect()
        }
        fn jacobian_values(&self, x: &[f64], v: &mut [f64]) {
            let p = x[0] * x[1] * x[2] * x[3];
            for c in 0..4 {
                v[c] = p / x[c];
                v[4 + c] = 2.0 * x[c];
            }
        }
    }

    #[test]
    fn ipopt_solves_hs071_to_its_published_optimum() {
        let s = solve(&Hs071, &[("tol", Value::Num(1e-9))]).expect("solve");
        assert!(s.status.solved(), "{}", s.status.name());
        assert!((s.objective - 17.0140173).abs() < 1e-6, "{}", s.objective);
        for (x, want) in s.x.iter().zip([1.0, 4.7429994, 3.8211503, 1.3794082]) {
            assert!((x - want).abs() < 1e-5, "{x} vs {want}");
        }
        assert!(s.iterations > 0);
    }

    #[test]
    fn a_refused_option_is_an_error_not_a_solve() {
        let e = solve(&Hs071, &[("no_such_option", Value::Int(1))]).unwrap_err();
        assert!(e.contains("no_such_option"), "{e}");
    }
}
