//! `[localization]`: the multi-robot localisation of the quadrotor (MRL): which estimators run,
//! which one is reported, their noise, and how the robot triad is chosen (Ch. 5, 8.2, 10.1).
//!
//! `[localization.triad]` is the `localization` crate's [`TriadPolicy`] itself, tagged by `kind`:
//!
//! ```toml
//! [localization.triad]
//! kind = "dop-threshold"        # or "nearest" (default), "min-sep", "max-solvability"
//! threshold = 3.0               # DOP_thres of Sec. 9.1 (the default)
//! order = [1, 7, 10, 2, 4, 3, 8, 9, 6, 5]   # Table 9.1 numbers, required
//! ```

use std::fmt;

use ::localization::particle_filter::{MAX_PARTICLES, Refill};
use ::localization::triad::{Triad, TriadPolicy, TriadSelector, triad_count};
use serde::Deserialize;
use serde::de::value::{MapAccessDeserializer, StrDeserializer};
use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, Visitor};

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Robot poses the MRL node keeps per robot (`localization::mrl::DEFAULT_POSE_HISTORY_LEN`):
/// `range_window_s` may span at most `MRL_POSE_HISTORY_LEN - 1` robot-loop periods.
pub use ::localization::mrl::DEFAULT_POSE_HISTORY_LEN as MRL_POSE_HISTORY_LEN;

/// One MRL estimator as world files name it (`"ekf"`, `"pf"`, `"range_ekf"`): the node's own
/// [`localization::mrl::EstimatorKind`].
pub use ::localization::mrl::EstimatorKind as Estimator;

/// Largest `sigma_r` accepted (m per 10 ms step).
pub const MAX_SIGMA_R: f64 = 100.0;

/// `[localization]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Localization {
    /// Run the MRL. Default true; needs at least three robots, the camera and a quadrotor.
    pub enabled: bool,
    /// Estimators that run side by side, each at most once. Default all three.
    pub estimators: Vec<Estimator>,
    /// The estimator that is reported and fed back (`[quadrotor] feedback = "estimate"`).
    /// Default `"ekf"`; must be one of `estimators`.
    pub active: Estimator,
    /// Rate of the MRL loop \[Hz\]. Default 100 (Sec. 10).
    pub rate_hz: f64,
    /// Particles of the PF. Default 1000.
    pub particles: u32,
    /// How the PF refills its particles after resampling: `"optimal_proposal"` (default; the
    /// consistent filter Alg. 4's weights and refill covariance are built from) or
    /// `"thesis_mean"` (Alg. 4 steps 14-18 as printed, duplicates replaced about the set's mean;
    /// overconfident, kept for comparison). See `localization::particle_filter::Refill`.
    pub pf_refill: Refill,
    /// Process noise sigma of the 6-state (position, velocity) model, all components
    /// (`sigma_R`, Eq. 10.7). Default 0.05.
    pub sigma_r: f64,
    /// Ranges younger than this are combined into one triad measurement \[s\]. Default 0.2
    /// (chosen: one period of the slowest, 5 Hz, camera).
    pub range_window_s: f64,
    /// Probability mass inside the chi-square innovation gate, in (0, 1); measurements outside
    /// are rejected. Default 0.997 (chosen, a "3 sigma" gate).
    pub gate_probability: f64,
    /// Triad selection, `[localization.triad]`. Default `kind = "nearest"` (Eq. 8.2).
    #[serde(deserialize_with = "deserialize_triad")]
    pub triad: TriadPolicy,
}

impl Default for Localization {
    fn default() -> Self {
        Self {
            enabled: true,
            estimators: vec![Estimator::Ekf, Estimator::Pf, Estimator::RangeEkf],
            active: Estimator::Ekf,
            rate_hz: 100.0,
            particles: 1000,
            pf_refill: Refill::OptimalProposal,
            sigma_r: 0.05,
            range_window_s: 0.2,
            gate_probability: 0.997,
            triad: TriadPolicy::Nearest,
        }
    }
}

impl Localization {
    /// Checks the section's own values (the triad numbers need the robots: see
    /// [`Localization::validate_triad`]).
    pub(crate) fn validate(&self, path: &FieldPath, physics_step_s: f64) -> Check {
        if self.estimators.is_empty() {
            return Err(check::out_of_range(
                path.key("estimators"),
                "needs at least one estimator (or set enabled = false)",
            ));
        }
        for (i, e) in self.estimators.iter().enumerate() {
            if self.estimators[..i].contains(e) {
                return Err(check::inconsistent(
                    path.key("estimators").index(i),
                    format!("\"{}\" is listed twice", e.name()),
                ));
            }
        }
        if !self.estimators.contains(&self.active) {
            return Err(check::inconsistent(
                path.key("active"),
                format!(
                    "\"{}\" is not one of the estimators [{}]",
                    self.active.name(),
                    self.estimators
                        .iter()
                        .map(|e| format!("\"{}\"", e.name()))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        check::step_rate(&path.key("rate_hz"), self.rate_hz, physics_step_s)?;
        // The particle filter refuses more than MAX_PARTICLES (memory).
        if self.estimators.contains(&Estimator::Pf)
            && (self.particles < 10 || self.particles as usize > MAX_PARTICLES)
        {
            return Err(check::out_of_range(
                path.key("particles"),
                format!("must be in [10, {MAX_PARTICLES}], got {}", self.particles),
            ));
        }
        check::positive(&path.key("sigma_r"), self.sigma_r)?;
        // Far beyond any motion per 10 ms step; its square stays finite in the covariances.
        check::in_left_open(&path.key("sigma_r"), self.sigma_r, 0.0, MAX_SIGMA_R)?;
        check::positive(&path.key("range_window_s"), self.range_window_s)?;
        check::in_open(&path.key("gate_probability"), self.gate_probability, 0.0, 1.0)?;
        if let TriadPolicy::DopThreshold { threshold, order } = &self.triad {
            let triad = path.key("triad");
            // DOP (Eq. 6.8) is at least 0: a threshold of 0 or less is never met.
            check::positive(&triad.key("threshold"), *threshold)?;
            if order.is_empty() {
                return Err(check::out_of_range(
                    triad.key("order"),
                    "needs at least one triad number (Table 9.1)",
                ));
            }
        }
        Ok(())
    }

    /// Checks the triad policy against the world's `n_robots` robots (at least three): every
    /// number of a `dop-threshold` order must be one of their C(n,3) triads, numbered as in
    /// Table 9.1, and listed once.
    pub(crate) fn validate_triad(&self, path: &FieldPath, n_robots: usize) -> Check {
        let policy = &self.triad;
        if let TriadPolicy::DopThreshold { order, .. } = policy {
            Self::validate_order(path, order, n_robots)?;
        }
        // Whatever the checks above miss, the selector itself refuses.
        TriadSelector::new(policy.clone(), n_robots)
            .map(|_| ())
            .map_err(|e| check::inconsistent(path.clone(), e.to_string()))
    }

    fn validate_order(path: &FieldPath, order: &[usize], n_robots: usize) -> Check {
        let count = triad_count(n_robots);
        for (i, number) in order.iter().enumerate() {
            let at = path.key("order").index(i);
            match Triad::from_number(*number, n_robots) {
                Ok(triad) => {
                    if let Some(j) = order[..i].iter().position(|n| n == number) {
                        return Err(check::inconsistent(
                            at,
                            format!("triad {number} ({triad}) is already listed at order[{}]", j + 1),
                        ));
                    }
                }
                Err(_) => {
                    return Err(check::inconsistent(
                        at,
                        format!(
                            "triad number {number} is outside 1 to {count}, the triads of the \
                             world's {n_robots} robots numbered as in Table 9.1"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// [`TriadPolicy`]'s own serde, plus the check serde skips: the internally tagged unit kinds
/// (`nearest`, `min-sep`, `max-solvability`) ignore extra keys despite `deny_unknown_fields`,
/// so a stray `threshold` under `kind = "nearest"` would pass unnoticed.
fn deserialize_triad<'de, D: Deserializer<'de>>(deserializer: D) -> Result<TriadPolicy, D::Error> {
    deserializer.deserialize_map(TriadVisitor)
}

/// The visitor of [`deserialize_triad`].
struct TriadVisitor;

impl<'de> Visitor<'de> for TriadVisitor {
    type Value = TriadPolicy;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a [localization.triad] table with a `kind`")
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<TriadPolicy, A::Error> {
        let mut recorder = KeyRecorder {
            inner: map,
            keys: Vec::new(),
        };
        let policy = TriadPolicy::deserialize(MapAccessDeserializer::new(&mut recorder))?;
        let unit = matches!(
            policy,
            TriadPolicy::Nearest | TriadPolicy::MinSep | TriadPolicy::MaxSolvability
        );
        if unit && let Some(extra) = recorder.keys.iter().find(|k| *k != "kind") {
            return Err(de::Error::unknown_field(extra, &["kind"]));
        }
        Ok(policy)
    }
}

/// A map that passes everything through and remembers the keys it saw.
struct KeyRecorder<A> {
    inner: A,
    keys: Vec<String>,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for KeyRecorder<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        self.inner.next_key_seed(RecordSeed {
            seed,
            keys: &mut self.keys,
        })
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.inner.next_value_seed(seed)
    }
}

/// A key seed that records the key, then hands it to the wrapped seed.
struct RecordSeed<'k, K> {
    seed: K,
    keys: &'k mut Vec<String>,
}

impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for RecordSeed<'_, K> {
    type Value = K::Value;

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<K::Value, D::Error> {
        deserializer.deserialize_str(self)
    }
}

impl<'de, K: DeserializeSeed<'de>> Visitor<'de> for RecordSeed<'_, K> {
    type Value = K::Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a key")
    }

    fn visit_str<E: de::Error>(self, key: &str) -> Result<K::Value, E> {
        self.keys.push(key.to_owned());
        self.seed.deserialize(StrDeserializer::<E>::new(key))
    }
}
