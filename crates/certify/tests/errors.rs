//! Bad input gives a typed error, never a panic or a certificate.

use nalgebra::{DMatrix, DVector};
use standstill_certify::{
    CertifyError, CertifyOptions, certified_ellipsoid, certified_ellipsoid_with,
    region_maximizing_gain,
};

fn plant() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    (
        DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.2, 1.0]),
        DMatrix::from_column_slice(2, 1, &[0.0, 0.1]),
        DMatrix::from_row_slice(1, 2, &[8.0, 5.0]),
        DVector::from_vec(vec![1.0, 0.0]),
    )
}

#[test]
fn the_plant_is_certifiable() {
    // The plant the errors below start from is a good one (so they test the input).
    let (a, b, k, d) = plant();
    assert!(certified_ellipsoid(&a, &b, &k, 1.0, &d).is_ok());
}

#[test]
fn wrong_shapes() {
    let (a, b, k, d) = plant();
    let r = certified_ellipsoid(&DMatrix::zeros(2, 3), &b, &k, 1.0, &d);
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
    let r = certified_ellipsoid(&a, &DMatrix::zeros(3, 1), &k, 1.0, &d);
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
    let r = certified_ellipsoid(&a, &DMatrix::zeros(2, 2), &k, 1.0, &d);
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
    let r = certified_ellipsoid(&a, &b, &DMatrix::zeros(1, 3), 1.0, &d);
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
    let r = certified_ellipsoid(&a, &b, &k, 1.0, &DVector::zeros(3));
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
    let r = region_maximizing_gain(
        &DMatrix::zeros(0, 0),
        &DMatrix::zeros(0, 1),
        1.0,
        &DVector::zeros(0),
    );
    assert!(matches!(r, Err(CertifyError::Shape { .. })), "{r:?}");
}

#[test]
fn non_finite_entries() {
    let (a, b, k, d) = plant();
    let mut bad = a.clone();
    bad[(0, 1)] = f64::NAN;
    let r = certified_ellipsoid(&bad, &b, &k, 1.0, &d);
    assert!(
        matches!(r, Err(CertifyError::NonFinite { what: "A" })),
        "{r:?}"
    );
    let mut bad = b.clone();
    bad[(1, 0)] = f64::INFINITY;
    let r = certified_ellipsoid(&a, &bad, &k, 1.0, &d);
    assert!(
        matches!(r, Err(CertifyError::NonFinite { what: "b" })),
        "{r:?}"
    );
    let mut bad = k.clone();
    bad[(0, 0)] = f64::NEG_INFINITY;
    let r = certified_ellipsoid(&a, &b, &bad, 1.0, &d);
    assert!(
        matches!(r, Err(CertifyError::NonFinite { what: "K" })),
        "{r:?}"
    );
    let r = certified_ellipsoid(&a, &b, &k, 1.0, &DVector::from_vec(vec![f64::NAN, 0.0]));
    assert!(matches!(r, Err(CertifyError::NonFinite { .. })), "{r:?}");
}

#[test]
fn out_of_range_arguments() {
    let (a, b, k, d) = plant();
    for u_max in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let r = certified_ellipsoid(&a, &b, &k, u_max, &d);
        assert!(
            matches!(r, Err(CertifyError::InvalidArgument { what: "u_max", .. })),
            "{r:?}"
        );
        let r = region_maximizing_gain(&a, &b, u_max, &d);
        assert!(
            matches!(r, Err(CertifyError::InvalidArgument { what: "u_max", .. })),
            "{r:?}"
        );
    }
    let r = certified_ellipsoid(&a, &b, &k, 1.0, &DVector::zeros(2));
    assert!(
        matches!(
            r,
            Err(CertifyError::InvalidArgument {
                what: "direction",
                ..
            })
        ),
        "{r:?}"
    );
    for margin in [-0.1, 1.0] {
        let options = CertifyOptions {
            margin,
            ..CertifyOptions::default()
        };
        let r = certified_ellipsoid_with(&a, &b, &k, 1.0, &d, &options);
        assert!(
            matches!(r, Err(CertifyError::InvalidArgument { what: "margin", .. })),
            "{r:?}"
        );
    }
}

#[test]
fn a_gain_that_does_not_stabilize_is_refused() {
    // A - b K unstable: no ellipsoid of this form exists, and none may be returned.
    let (a, b, _, d) = plant();
    let k = DMatrix::from_row_slice(1, 2, &[-5.0, 0.0]);
    let r = certified_ellipsoid(&a, &b, &k, 1.0, &d);
    assert!(
        matches!(
            r,
            Err(CertifyError::NotSolved { .. } | CertifyError::CheckFailed { .. })
        ),
        "{r:?}"
    );
}
