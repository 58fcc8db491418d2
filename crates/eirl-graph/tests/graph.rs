//! The WNFG and the fused graph convolution against their definitions (docs/method.md §2–§3).

use eirl_graph::{Domain, Error, graph_conv, spectrum, wnfg};
use proptest::prelude::*;

/// A deterministic pseudo-random window of Bonn-like scale.
fn window(seed: u64, len: usize) -> Vec<f32> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..len)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) % 2001) as f32 - 1000.0
        })
        .collect()
}

/// The dense θᵀA with A built densely from the definition, in f64.
fn dense_reference(x: &[f32], theta: &[f32], n: usize) -> Vec<f64> {
    let len = x.len();
    let mut a = vec![0.0f64; len * len];
    for i in 0..len {
        for j in 0..len {
            let d = i.abs_diff(j);
            if (1..=n).contains(&d) {
                a[i * len + j] = (f64::from(x[i]) - f64::from(x[j])) / d as f64;
            }
        }
    }
    (0..len).map(|j| (0..len).map(|i| f64::from(theta[i]) * a[i * len + j]).sum()).collect()
}

#[test]
fn csr_has_exactly_the_edges_of_the_definition() {
    for &(len, n) in &[(256usize, 10usize), (16, 3), (5, 4), (2, 1)] {
        let x = window(len as u64, len);
        let a = wnfg(&x, n, Domain::Time).unwrap();
        assert_eq!(a.size, len);
        assert_eq!(a.indptr.len(), len + 1);
        let mut edges = 0;
        for i in 0..len {
            let row: Vec<(usize, f32)> = a.row(i).collect();
            let want: Vec<usize> = (0..len).filter(|&j| (1..=n).contains(&i.abs_diff(j))).collect();
            assert_eq!(row.iter().map(|r| r.0).collect::<Vec<_>>(), want, "row {i}");
            for (j, v) in row {
                assert_eq!(v, (x[i] - x[j]) / i.abs_diff(j) as f32, "A[{i},{j}]");
            }
            edges += want.len();
        }
        assert_eq!(a.nnz(), edges);
    }
    // 2n per interior row, n(n+1) fewer in all at the two ends: 2nN − n(n+1).
    let a = wnfg(&window(1, 256), 10, Domain::Time).unwrap();
    assert_eq!(a.nnz(), 2 * 10 * 256 - 10 * 11);
    // antisymmetric
    let d = a.to_dense();
    for i in 0..256 {
        for j in 0..256 {
            assert_eq!(d[i * 256 + j], -d[j * 256 + i]);
        }
    }
}

#[test]
fn frequency_domain_graph_is_built_on_the_spectrum() {
    let x = window(9, 64);
    let s = spectrum(&x);
    assert_eq!(wnfg(&x, 5, Domain::Freq).unwrap(), wnfg(&s, 5, Domain::Time).unwrap());
    assert_eq!(graph_conv(&x, &x, 5, Domain::Freq).unwrap(), graph_conv(&s, &x, 5, Domain::Time).unwrap());
    // |FFT| of a pure cosine has two peaks of N/2
    let c: Vec<f32> = (0..64).map(|t| (2.0 * std::f32::consts::PI * 4.0 * t as f32 / 64.0).cos()).collect();
    let m = spectrum(&c);
    assert!((m[4] - 32.0).abs() < 1e-3 && (m[60] - 32.0).abs() < 1e-3 && m[10].abs() < 1e-3);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn fused_graph_conv_equals_dense_theta_a(seed in 0u64..10_000, n in 1usize..20, tseed in 0u64..1000) {
        let len = 256;
        let x = window(seed, len);
        let theta: Vec<f32> = window(tseed, len).iter().map(|v| v / 1000.0).collect();
        let fused = graph_conv(&x, &theta, n, Domain::Time).unwrap();
        let dense = dense_reference(&x, &theta, n);
        let csr = wnfg(&x, n, Domain::Time).unwrap().left_mul(&theta);
        let scale = dense.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for j in 0..len {
            prop_assert!((f64::from(fused[j]) - dense[j]).abs() <= 1e-5 * scale, "fused {} dense {}", fused[j], dense[j]);
            prop_assert!((f64::from(csr[j]) - dense[j]).abs() <= 1e-5 * scale);
        }
    }
}

#[test]
fn bad_graph_inputs_are_typed_errors() {
    let x = window(3, 32);
    assert!(matches!(wnfg(&x, 0, Domain::Time), Err(Error::Field { n: 0, .. })));
    assert!(matches!(wnfg(&x, 32, Domain::Time), Err(Error::Field { n: 32, max: 31, .. })));
    assert!(matches!(wnfg(&[], 1, Domain::Time), Err(Error::Field { .. })));
    let mut bad = x.clone();
    bad[7] = f32::NAN;
    assert!(matches!(wnfg(&bad, 3, Domain::Time), Err(Error::NonFinite { index: 7, .. })));
    bad[7] = f32::INFINITY;
    assert!(matches!(graph_conv(&bad, &x, 3, Domain::Time), Err(Error::NonFinite { index: 7, .. })));
    assert!(matches!(
        graph_conv(&x, &x[..31], 3, Domain::Time),
        Err(Error::ThetaLength { got: 31, expected: 32 })
    ));
    assert!(matches!("spectral".parse::<Domain>(), Err(Error::Domain(_))));
    let msg = wnfg(&x, 40, Domain::Time).unwrap_err().to_string();
    assert!(msg.contains("40"), "{msg}");
}
