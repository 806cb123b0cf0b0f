//! The generated `rhs` and `jacobian` allocate nothing: a counting global allocator watches every
//! compiled model's calls at its default parameters (the chain at its full 1730 elements).

mod alloc_count;
use alloc_count::allocations;

#[test]
fn rhs_and_jacobian_do_not_allocate() {
    for name in generated::NAMES {
        let m = generated::by_name(name).expect("registered");
        let n = m.n_states();
        let mut x = vec![0.0; n];
        m.initial_state(&mut x);
        let u: Vec<f64> = m.inputs().iter().map(|i| i.default).collect();
        let mut dx = vec![0.0; n];
        let nnz = m.jacobian_pattern().1.len();
        let mut values = vec![0.0; nnz];
        let before = allocations();
        for _ in 0..3 {
            m.rhs(0.1, &x, &u, &mut dx);
            m.jacobian(0.1, &x, &u, &mut values);
        }
        let after = allocations();
        assert_eq!(after, before, "`{name}`: rhs or jacobian allocated {} times", after - before);
    }
}
