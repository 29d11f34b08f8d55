//! The OWMR's 100 Hz wheel-speed loop (Fig. 4.4): speed command -> wheel speed setpoints -> PID -> motor voltages.

use crate::{OmniGeometry, OmniKinematics, Pid, PidGains, RobotsError};
use nalgebra::Vector3;

/// Three wheel-speed PIDs behind the inverse plant `P_GL^{-1}` (Eq. 4.16-4.17).
///
/// Setpoints come from the *nominal* geometry: Sec. 4.1 applies the UMB correction only to the
/// odometry ("an inverted calibration": the robot does not drive straighter, it knows better where
/// it is), so a robot with wheel deviations drives off its command exactly as in the thesis.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelSpeedLoop {
    kinematics: OmniKinematics,
    pids: [Pid; 3],
}

impl WheelSpeedLoop {
    /// A loop at rest for the nominal `geometry`, the same `gains` on each wheel.
    pub fn new(geometry: &OmniGeometry, gains: &PidGains) -> Result<Self, RobotsError> {
        let pid = Pid::new(gains.clone())?;
        Ok(Self {
            kinematics: OmniKinematics::nominal(geometry)?,
            pids: [pid.clone(), pid.clone(), pid],
        })
    }

    /// Wheel speed setpoints [rad/s] for local speeds `u = v_npsi` (Eq. 4.13, 4.17).
    pub fn setpoints_from_local(&self, v_npsi: &Vector3<f64>) -> Vector3<f64> {
        self.kinematics.wheel_rates_from_local(v_npsi)
    }

    /// Wheel speed setpoints [rad/s] for world speeds `u = v_xypsi` at heading `psi` (Eq. 4.12, 4.16).
    pub fn setpoints_from_world(&self, psi_rad: f64, v_xypsi: &Vector3<f64>) -> Vector3<f64> {
        self.kinematics
            .wheel_rates_from_rim(&self.kinematics.rim_from_world(psi_rad, v_xypsi))
    }

    /// One 100 Hz period: motor voltages \[V\] from setpoints and measured wheel speeds [rad/s].
    pub fn update(
        &mut self,
        setpoints_rad_s: &Vector3<f64>,
        measured_rad_s: &Vector3<f64>,
        dt_s: f64,
    ) -> Result<Vector3<f64>, RobotsError> {
        let mut out = Vector3::zeros();
        for (i, pid) in self.pids.iter_mut().enumerate() {
            out[i] = pid.update(setpoints_rad_s[i], measured_rad_s[i], dt_s)?;
        }
        Ok(out)
    }

    /// Resets the three PIDs.
    pub fn reset(&mut self) {
        self.pids.iter_mut().for_each(Pid::reset);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::{DcMotor, Encoder, EncoderParams, MotorParams};

    /// One wheel carrying its share of a 3 kg robot: effective mass 2/3 m for motion along a
    /// wheel's drive direction (kinetic energy of wheels 1, 2, 3 moving at v, -v/2, -v/2).
    /// Physics at 2 ms, PID at 100 Hz fed by the quantised encoder.
    fn simulate_wheel(setpoint_rad_s: f64, load_torque_nm: f64, t_end_s: f64) -> Vec<(f64, f64)> {
        let enc_params = EncoderParams::default();
        let mut motor = DcMotor::new(MotorParams::default(), enc_params.gear_ratio).unwrap();
        let mut pid = Pid::new(PidGains::default()).unwrap();
        let r = OmniGeometry::default().wheel_radius_m;
        let inertia = 2.0 / 3.0 * 3.0 * r * r + 2.0e-5 + motor.reflected_inertia_kg_m2();
        let mut encoder = Encoder::new(&enc_params, 0.0).unwrap();
        let (dt, control_every) = (0.002, 5);
        let (mut angle, mut omega, mut volts) = (0.0, 0.0, 0.0);
        let mut trace = Vec::new();
        for k in 0..((t_end_s / dt) as usize) {
            if k % control_every == 0 {
                let counts = encoder.read(angle).unwrap();
                let measured = enc_params.wheel_speed_rad_s(counts, dt * 5.0).unwrap();
                volts = pid.update(setpoint_rad_s, measured, dt * 5.0).unwrap();
            }
            let torque = motor.step(volts, omega, dt).unwrap() - load_torque_nm;
            omega += torque / inertia * dt;
            angle += omega * dt;
            trace.push((dt * (k + 1) as f64, omega));
        }
        trace
    }

    #[test]
    fn wheel_pid_settles_on_a_0p1_mps_step_with_small_overshoot() {
        // The thesis' PID test speed: 0.1 m/s on a 30 mm wheel = 3.33 rad/s.
        let target = 0.1 / OmniGeometry::default().wheel_radius_m;
        let trace = simulate_wheel(target, 0.0, 1.0);
        let peak = trace.iter().map(|s| s.1).fold(f64::MIN, f64::max);
        let overshoot = (peak - target) / target;
        println!("overshoot {:.2} %", overshoot * 100.0);
        assert!(overshoot < 0.15, "overshoot {:.1} %", overshoot * 100.0);
        let settled = trace
            .iter()
            .filter(|s| s.0 >= 0.2)
            .map(|s| (s.1 - target).abs() / target)
            .fold(0.0, f64::max);
        println!("max error after 0.2 s {:.2} %", settled * 100.0);
        assert!(settled < 0.05, "error after 0.2 s: {:.2} %", settled * 100.0);
    }

    #[test]
    fn wheel_pid_rejects_load_torque_and_recovers_from_saturation() {
        // A large setpoint saturates at 12 V; anti-windup keeps the overshoot small after the climb.
        let target = 25.0;
        let trace = simulate_wheel(target, 0.3, 2.0);
        let peak = trace.iter().map(|s| s.1).fold(f64::MIN, f64::max);
        println!(
            "saturated climb: peak {peak:.3}, final {:.3}",
            trace.last().unwrap().1
        );
        assert!(peak < target * 1.08, "peak {peak} vs target {target}");
        let last = trace.last().unwrap().1;
        assert!((last - target).abs() < 0.02 * target, "final {last} vs {target}");
    }

    #[test]
    fn setpoints_follow_inverse_plant() {
        let geo = OmniGeometry::default();
        let drive = WheelSpeedLoop::new(&geo, &PidGains::default()).unwrap();
        let world = drive.setpoints_from_world(std::f64::consts::FRAC_PI_2, &Vector3::new(-0.1, 0.0, 0.0));
        let local = drive.setpoints_from_local(&Vector3::new(0.0, 0.1, 0.0));
        assert!((world - local).norm() < 1e-12, "{world} vs {local}");
        assert!((local[0] - 0.1 / geo.wheel_radius_m).abs() < 1e-12);
    }
}
