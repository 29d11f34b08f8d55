//! `[robot.wheel_contact]`: the wheel-floor contact imperfection the encoders cannot see.

use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Largest accepted [`WheelContact::radius_sigma`]: a 20 % radius wobble is no longer a
/// small contact imperfection but a broken wheel.
pub const MAX_RADIUS_SIGMA: f64 = 0.2;

/// Default [`WheelContact::radius_sigma`] (1.8 %), calibrated against Eq. (4.23), the thesis'
/// measured odometry error of its real robots in the UMB tests against OptiTrack (Fig. 4.14).
/// The thesis fits a Gaussian to the error *time series* of those runs (Fig. 4.15: "due to the
/// error being incremental, the Gaussian fit is not exact"), so the calibration uses the same
/// statistic: the standard deviation of the odometry pose error sampled over the whole of the
/// six UMB square runs of `sim::calibration` (2 m squares, four 90-degree turns, 0.1 m/s; the
/// thesis does not give its squares' size, 2 m is assumed, the 2 x 2 m area of Sec. 10.3), on a
/// robot calibrated with Table 4.1 and with the Eq. (4.22) encoder noise on.
///
/// One parameter cannot match all three sigmas (this model's heading-to-position ratio is
/// higher than the thesis' 0.06 / 0.095): it is fitted to the heading, 0.06 rad, because the
/// heading error is what makes the position drift grow on long paths. Over 12 seeds x 6 runs
/// (seeds 1000-1011) the runs then give x 0.077 m, y 0.071 m, heading 0.061 rad (the position
/// about 22 % below the thesis' 0.095 m; the spread at the runs' end is 0.117 m, 0.118 m,
/// 0.087 rad). Two other readings, measured on the same runs: matching the end-of-run spread
/// to Eq. (4.23) gives 1.0 % (half the drift); the least-squares compromise over the three
/// log ratios gives 2.1 % (heading 18 % high). Without the contact model the runs end with
/// 0.038 m, 0.038 m, 0.023 rad: white encoder noise alone is far too little. The test
/// `sim/tests/wheel_contact.rs` re-measures it on other seeds; `sim/examples/umb_sweep.rs` is the
/// sweep. The rt_* outcomes played no part in the choice.
pub const DEFAULT_RADIUS_SIGMA: f64 = 0.018;

/// Default [`WheelContact::correlation_length_m`]: 0.3 m (chosen, see the field doc). With
/// independent wheels the ratio of heading to position error hardly depends on it below 1 m
/// (0.73 rad/m at 0.1-0.5 m, 0.82 at 1 m, 0.95 at 3 m, UMB squares as above); the thesis' ratio
/// 0.06 / 0.095 = 0.63 asks for the short end.
pub const DEFAULT_CORRELATION_LENGTH_M: f64 = 0.3;

/// `[robot.wheel_contact]`: each wheel's *effective rolling radius* wanders about its true
/// radius, `r_eff,i = r_i (1 + eps_i)`, and the encoders do not see it.
///
/// What it models: the ground speed a wheel's rim produces per radian is not the radius of the
/// hub's circle. The omni wheel's contact jumps from roller to roller (roller gaps), the
/// rollers' elastic covers and the tyre deform under the load, the load shares of the three
/// wheels move as the floor is not flat, and the floor itself (tiles, joints, dust) has
/// unevenness on the scale of decimetres to metres. All of these change the rim-to-ground
/// ratio a little and slowly as the wheel rolls on, and none of them changes the encoder count.
/// It is the reason why calibrated real odometry still drifts: Table 4.1's UMB correction
/// removes the *constant* part of the diameter and arm errors, not this wandering part (the
/// thesis: the wheel readings "have an offset when compared against the reference speed",
/// Fig. 4.9, and "the calibration is not accurate if the robot rotates", Sec. 4.1).
///
/// The thesis gives no contact model. `eps_i` is a first-order Gauss-Markov process (an
/// Ornstein-Uhlenbeck process) *in the distance the wheel's rim has rolled*, not in time, because
/// floor unevenness and roller sequence are spatial: a robot standing still does not drift, and
/// the error per metre does not depend on the speed. With rolled distance `s`,
/// `eps(s + ds) = a eps(s) + sqrt(1 - a^2) radius_sigma n`, `a = exp(-|ds| / correlation_length_m)`,
/// `n ~ N(0, 1)` drawn from the world's seed (one `sim::rng` stream per robot). `eps` starts in
/// its stationary distribution `N(0, radius_sigma^2)`: the wheels are imperfect from the start.
///
/// Off by default, so worlds that do not ask for it (the Ch. 9 simulations, the physics worlds)
/// have exact contact. With `enabled = true` and no other key the calibrated defaults apply.
///
/// ```toml
/// [robot_defaults.wheel_contact]
/// enabled = true
/// radius_sigma = 0.021
/// correlation_length_m = 0.3
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelContact {
    /// Whether the effective rolling radii wander. Default false.
    pub enabled: bool,
    /// Stationary standard deviation of the relative radius error `eps_i`, in
    /// `[0, MAX_RADIUS_SIGMA]`. Default [`DEFAULT_RADIUS_SIGMA`], the Eq. (4.23) calibration.
    pub radius_sigma: f64,
    /// Rolled distance over which `eps_i` decorrelates (1/e) \[m\], > 0. Default
    /// [`DEFAULT_CORRELATION_LENGTH_M`] = 0.3 m: chosen, the side of a standard floor tile and
    /// about 1.6 turns of the 60 mm wheel, longer than the roller pitch (centimetres, averaged out
    /// within a turn) and shorter than the 2 m UMB legs (a wander much longer than a leg would be
    /// a fixed diameter error, which the UMB calibration removes).
    pub correlation_length_m: f64,
}

impl Default for WheelContact {
    fn default() -> Self {
        Self {
            enabled: false,
            radius_sigma: DEFAULT_RADIUS_SIGMA,
            correlation_length_m: DEFAULT_CORRELATION_LENGTH_M,
        }
    }
}

impl WheelContact {
    /// Whether the contact is perturbed at all (enabled with a non-zero sigma).
    pub fn is_active(&self) -> bool {
        self.enabled && self.radius_sigma > 0.0
    }

    /// The wander as the robot's software models it for its EKF's process noise; `None` when
    /// inactive.
    pub fn contact_noise(&self) -> Option<robots::ContactNoise> {
        self.is_active().then_some(robots::ContactNoise {
            radius_sigma: self.radius_sigma,
            correlation_length_m: self.correlation_length_m,
        })
    }

    /// The spectral density of the rim-distance error of a wheel rolling at `rim_speed_mps`
    /// ([`robots::ContactNoise::rim_speed_noise_density`]) [(m/s)^2 s]; zero when inactive.
    pub fn rim_speed_noise_density(&self, rim_speed_mps: f64) -> f64 {
        self.contact_noise()
            .map_or(0.0, |c| c.rim_speed_noise_density(rim_speed_mps))
    }

    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        check::in_closed(
            &path.key("radius_sigma"),
            self.radius_sigma,
            0.0,
            MAX_RADIUS_SIGMA,
        )?;
        check::positive(&path.key("correlation_length_m"), self.correlation_length_m)
    }
}
