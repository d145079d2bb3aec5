//! Feature `rl`: the provisioned libtorch loads and computes (CPU).
#![cfg(feature = "rl")]

/// A matrix product and a reduction against their values worked by hand.
#[test]
fn libtorch_computes_on_the_cpu() {
    let a = tch::Tensor::from_slice(&[1.0f64, 2.0, 3.0, 4.0]).reshape([2, 2]);
    let b = tch::Tensor::from_slice(&[5.0f64, 6.0, 7.0, 8.0]).reshape([2, 2]);
    // [[1 2][3 4]] [[5 6][7 8]] = [[19 22][43 50]]
    let c = a.matmul(&b);
    let got: Vec<f64> = Vec::try_from(c.flatten(0, -1)).expect("f64 values");
    assert_eq!(got, vec![19.0, 22.0, 43.0, 50.0]);
    assert_eq!(
        f64::try_from(c.sum(tch::Kind::Double)).expect("scalar"),
        134.0
    );
}
