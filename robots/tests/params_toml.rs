//! The parameter structs embedded in world files: defaults round-trip through TOML, an empty
//! table is the defaults, unknown fields are rejected, and the defaults pass their own validation.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use robots::{
    EncoderParams, MotorParams, OdometryNoise, OmniGeometry, PidGains, QuadrotorGains, QuadrotorParams,
    UmbCorrection, WheelDeviations,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

fn round_trips_and_rejects_unknown<
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug + Default,
>(
    value: T,
) {
    // A table takes the default of every key it omits (world files write only what they change).
    assert_eq!(toml::from_str::<T>("").unwrap(), T::default(), "an empty table");
    let text = toml::to_string(&value).unwrap();
    let back: T = toml::from_str(&text).unwrap();
    assert_eq!(back, value, "round trip of\n{text}");
    let extra = format!("{text}\nnot_a_field = 1\n");
    let err = toml::from_str::<T>(&extra).unwrap_err();
    assert!(
        err.to_string().contains("not_a_field"),
        "error does not name the field: {err}"
    );
}

#[test]
fn defaults_round_trip_and_unknown_fields_are_rejected() {
    round_trips_and_rejects_unknown(OmniGeometry::default());
    round_trips_and_rejects_unknown(WheelDeviations::default());
    round_trips_and_rejects_unknown(EncoderParams::default());
    round_trips_and_rejects_unknown(PidGains::default());
    round_trips_and_rejects_unknown(MotorParams::default());
    round_trips_and_rejects_unknown(OdometryNoise::default());
    round_trips_and_rejects_unknown(UmbCorrection::default());
    round_trips_and_rejects_unknown(QuadrotorParams::default());
    round_trips_and_rejects_unknown(QuadrotorGains::default());
}

#[test]
fn defaults_are_valid_and_hold_the_thesis_values() {
    OmniGeometry::default().validate().unwrap();
    WheelDeviations::default().validate().unwrap();
    EncoderParams::default().validate().unwrap();
    PidGains::default().validate().unwrap();
    MotorParams::default().validate().unwrap();
    OdometryNoise::default().validate().unwrap();
    UmbCorrection::default().validate().unwrap();
    QuadrotorParams::default().validate().unwrap();
    QuadrotorGains::default().validate().unwrap();
    // Table 4.1 and Eq. 4.22-4.23.
    assert_eq!(UmbCorrection::default().c_umb, [1.01378, 1.01060, 1.00719]);
    assert_eq!(UmbCorrection::default().e_b, [1.00056, 0.99883, 0.99605]);
    assert_eq!(
        WheelDeviations::default().diameter_factor,
        UmbCorrection::default().c_umb
    );
    assert_eq!(OdometryNoise::default().sigma_r, [0.0075, 0.0075, 0.007]);
    assert_eq!(OdometryNoise::default().sigma_q, [0.095, 0.095, 0.06]);
}

#[test]
fn invalid_fields_are_named() {
    let field_of = |r: Result<(), robots::RobotsError>| match r {
        Err(robots::RobotsError::InvalidParameter { field, .. }) => field,
        other => panic!("expected InvalidParameter, got {other:?}"),
    };
    let dev = WheelDeviations {
        arm_factor: [1.0, f64::NAN, 1.0],
        ..WheelDeviations::default()
    };
    assert_eq!(field_of(dev.validate()), "arm_factor[1]");
    let gains = QuadrotorGains {
        rate_kp_per_s: [20.0, 0.0, 8.0],
        ..QuadrotorGains::default()
    };
    assert_eq!(field_of(gains.validate()), "rate_kp_per_s[1]");
    let motor = MotorParams {
        resistance_ohm: 0.0,
        ..MotorParams::default()
    };
    assert_eq!(field_of(motor.validate()), "resistance_ohm");
}
