//! Unit tests of the recorder adapter.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::estimator::Estimate;
use nalgebra::{Matrix3, Vector3};

use crate::mrl::{EstimatorKind, MrlStepOutput};

use super::*;

#[test]
fn fnv1a_changes_with_one_bit_of_a_belief() {
    let est = Estimate {
        position: Vector3::new(1.0, 2.0, 3.0),
        velocity: Vector3::zeros(),
        position_cov: Matrix3::identity(),
        velocity_cov: Matrix3::identity(),
    };
    let mut out = MrlStepOutput::before_first_step(&[EstimatorKind::Ekf], 0);
    out.initialised = true;
    out.estimators[0].estimate = Some(est);
    let a = beliefs_fnv1a(&out);
    if let Some(e) = out.estimators[0].estimate.as_mut() {
        e.position.x = f64::from_bits(e.position.x.to_bits() + 1);
    }
    let b = beliefs_fnv1a(&out);
    out.estimators[0].estimate = None;
    let c = beliefs_fnv1a(&out);
    assert_ne!(a, b, "one ulp must change the fingerprint");
    assert_ne!(a, c);
    assert_ne!(b, c);
}

#[test]
fn range_sigma_survives_its_square() {
    let mut s = 0.05f64;
    for _ in 0..10_000 {
        assert_eq!((s * s).sqrt().to_bits(), s.to_bits(), "sigma {s:e}");
        s = s * 1.000_731 + 1e-7;
    }
}
