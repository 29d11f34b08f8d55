//! Closed-loop flights of the cascaded quadrotor controller on a simple rigid-body model (tests only).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{UnitQuaternion, Vector3, Vector4};
use robots::GRAVITY_MPS2;
use robots::{
    Mixer, PathSpec, QuadrotorController, QuadrotorGains, QuadrotorParams, QuadrotorSetpoint, QuadrotorState,
    RotorLag,
};

const DT_S: f64 = 0.002;

/// Rigid body driven by four lagged rotors; semi-implicit Euler at 2 ms; a flat floor at z = 0.
struct Body {
    params: QuadrotorParams,
    mixer: Mixer,
    rotors: RotorLag,
    state: QuadrotorState,
}

impl Body {
    fn new(position: Vector3<f64>, hovering: bool) -> Self {
        let params = QuadrotorParams::default();
        let speed = if hovering {
            params.hover_rotor_speed_rad_s()
        } else {
            0.0
        };
        Self {
            mixer: Mixer::new(&params).unwrap(),
            rotors: RotorLag::new(&params, Vector4::repeat(speed)).unwrap(),
            params,
            state: QuadrotorState::at_rest(position),
        }
    }

    fn step(&mut self, command: &Vector4<f64>) {
        let speeds = *self.rotors.step(command, DT_S).unwrap();
        let (thrust, torque) = self.mixer.wrench_from_speeds(&speeds);
        let s = &mut self.state;
        let acc = s.attitude * Vector3::new(0.0, 0.0, thrust / self.params.mass_kg)
            - Vector3::new(0.0, 0.0, GRAVITY_MPS2);
        s.velocity_mps += acc * DT_S;
        s.position_m += s.velocity_mps * DT_S;
        if s.position_m.z < 0.0 {
            s.position_m.z = 0.0;
            s.velocity_mps = Vector3::zeros();
        }
        let j = self.params.inertia();
        let w = s.body_rate_rad_s;
        let w_dot = (torque - w.cross(&j.component_mul(&w))).component_div(&j);
        s.body_rate_rad_s += w_dot * DT_S;
        s.attitude *= UnitQuaternion::from_scaled_axis(s.body_rate_rad_s * DT_S);
    }
}

/// Flies `seconds` with the controller every step; `estimate` maps the true state to what the
/// controller is fed. Returns (time, true position, setpoint position) per step.
fn fly(
    body: &mut Body,
    path: &PathSpec,
    seconds: f64,
    estimate: impl Fn(&QuadrotorState) -> QuadrotorState,
) -> Vec<(f64, Vector3<f64>, Vector3<f64>)> {
    fly_at(body, path, seconds, 1, estimate)
}

/// As [`fly`] with the controller run every `control_every` physics steps (command held between).
fn fly_at(
    body: &mut Body,
    path: &PathSpec,
    seconds: f64,
    control_every: usize,
    estimate: impl Fn(&QuadrotorState) -> QuadrotorState,
) -> Vec<(f64, Vector3<f64>, Vector3<f64>)> {
    let mut ctrl = QuadrotorController::new(QuadrotorParams::default(), QuadrotorGains::default()).unwrap();
    let mut trace = Vec::new();
    let mut command = body.rotors.speeds_rad_s().to_owned();
    let control_dt = DT_S * control_every as f64;
    for k in 0..(seconds / DT_S).round() as usize {
        let t = k as f64 * DT_S;
        if k % control_every == 0 {
            let setpoint = QuadrotorSetpoint::from(&path.sample(t));
            command = ctrl
                .update(&estimate(&body.state), &setpoint, control_dt)
                .unwrap()
                .rotor_speeds_rad_s;
        }
        body.step(&command);
        trace.push((t + DT_S, body.state.position_m, path.sample(t + DT_S).position));
    }
    trace
}

fn hold(z: f64) -> PathSpec {
    PathSpec::Hold {
        position: [0.0, 0.0, z],
        heading_rad: 0.0,
    }
}

fn worst_error_after(trace: &[(f64, Vector3<f64>, Vector3<f64>)], t0: f64) -> f64 {
    trace
        .iter()
        .filter(|s| s.0 >= t0)
        .map(|s| (s.1 - s.2).norm())
        .fold(0.0, f64::max)
}

/// The 1 m radius, 0.5 m/s circle at 1.5 m, two laps, starting at (1, 0, 1.5).
fn circle() -> PathSpec {
    PathSpec::Circle {
        center: [0.0, 0.0, 1.5],
        radius_m: 1.0,
        speed_mps: 0.5,
        accel_mps2: None,
        start_angle_rad: 0.0,
        clockwise: false,
        laps: Some(2.0),
        start_time_s: 0.0,
        heading_rad: 0.0,
        yaw_rate_rad_s: 0.0,
    }
}

fn rms_error(trace: &[(f64, Vector3<f64>, Vector3<f64>)]) -> f64 {
    let n = trace.len() as f64;
    (trace.iter().map(|s| (s.1 - s.2).norm_squared()).sum::<f64>() / n).sqrt()
}

#[test]
fn climbs_from_the_ground_and_hovers_at_1p5_m_within_2_cm_after_3_s() {
    let mut body = Body::new(Vector3::zeros(), false);
    let trace = fly(&mut body, &hold(1.5), 6.0, |s| *s);
    let worst = worst_error_after(&trace, 3.0);
    let overshoot = trace.iter().map(|s| s.1.z).fold(0.0, f64::max) - 1.5;
    println!(
        "from ground: worst error after 3 s {:.4} m, overshoot {:.3} m",
        worst, overshoot
    );
    assert!(worst < 0.02, "worst error after 3 s: {worst} m");
}

#[test]
fn hovering_at_1_m_moves_up_to_1p5_m_within_2_cm_after_3_s() {
    let mut body = Body::new(Vector3::new(0.0, 0.0, 1.0), true);
    let trace = fly(&mut body, &hold(1.5), 6.0, |s| *s);
    let worst = worst_error_after(&trace, 3.0);
    println!("from 1 m: worst error after 3 s {:.4} m", worst);
    assert!(worst < 0.02, "worst error after 3 s: {worst} m");
}

#[test]
fn follows_a_1_m_circle_at_0p5_mps_within_5_cm_rms() {
    let path = circle();
    let mut body = Body::new(Vector3::new(1.0, 0.0, 1.5), true);
    let trace = fly(&mut body, &path, path.duration_s().unwrap(), |s| *s);
    let rms = rms_error(&trace);
    let worst = worst_error_after(&trace, 0.0);
    let lap = path.duration_s().unwrap() / 2.0;
    let second_lap = worst_error_after(&trace, lap);
    println!("circle: RMS error {rms:.4} m, worst {worst:.4} m, worst on the second lap {second_lap:.4} m");
    assert!(rms < 0.05, "RMS error {rms} m");
    // Once the start transient is gone it tracks as tightly as it hovers.
    assert!(second_lap < 0.02, "worst error on the second lap {second_lap} m");
}

#[test]
fn holds_where_the_fed_estimate_says_not_where_it_truly_is() {
    // A position estimate biased by +10 cm in x makes the vehicle hover 10 cm short in x.
    let mut body = Body::new(Vector3::new(0.0, 0.0, 1.5), true);
    let bias = Vector3::new(0.1, 0.0, 0.0);
    let trace = fly(&mut body, &hold(1.5), 8.0, |s| QuadrotorState {
        position_m: s.position_m + bias,
        ..*s
    });
    let end = trace.last().unwrap().1;
    println!("biased estimate: true end x {:.4} m, y {:.4} m", end.x, end.y);
    assert!((end.x + 0.1).abs() < 0.005, "true x {} vs -0.1", end.x);
}

#[test]
fn turns_to_a_new_yaw_without_leaving_the_hover_point() {
    let path = PathSpec::Hold {
        position: [0.0, 0.0, 1.5],
        heading_rad: 1.5,
    };
    let mut body = Body::new(Vector3::new(0.0, 0.0, 1.5), true);
    let trace = fly(&mut body, &path, 5.0, |s| *s);
    let yaw = body.state.attitude.euler_angles().2;
    let drift = worst_error_after(&trace, 0.0);
    println!("yaw step: final yaw {yaw:.4} rad, worst position error {drift:.4} m");
    assert!((yaw - 1.5).abs() < 0.01, "yaw {yaw}");
    assert!(drift < 0.05, "position error during the turn {drift} m");
}

#[test]
fn hover_and_circle_also_work_with_the_controller_at_100_hz() {
    let mut body = Body::new(Vector3::zeros(), false);
    let trace = fly_at(&mut body, &hold(1.5), 6.0, 5, |s| *s);
    let worst = worst_error_after(&trace, 3.0);
    println!("100 Hz from ground: worst error after 3 s {worst:.4} m");
    assert!(worst < 0.02, "worst error after 3 s: {worst} m");
    let path = circle();
    let mut body = Body::new(Vector3::new(1.0, 0.0, 1.5), true);
    let trace = fly_at(&mut body, &path, path.duration_s().unwrap(), 5, |s| *s);
    let rms = rms_error(&trace);
    println!("100 Hz circle: RMS error {rms:.4} m");
    assert!(rms < 0.05, "RMS error {rms} m");
}
