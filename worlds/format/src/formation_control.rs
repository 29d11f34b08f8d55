//! `[formation_control]`: the formation command `u_C` that keeps the quadrotor solvable
//! (Sec. 8.3, Eq. 8.3-8.12, Sec. 9.3): the `localization` crate's
//! [`FormationControllerConfig`] plus the keys only a world needs (`enabled`, `rate_hz`).

use std::fmt;

use ::localization::LocalizationError;
use ::localization::formation::FormationControllerConfig;
use serde::Deserialize;
use serde::de::value::{MapAccessDeserializer, StrDeserializer};
use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, Visitor};

use crate::check::{self, Check};
use crate::field_path::FieldPath;
use crate::robot::THESIS_ROBOT_SPEED_MPS;

/// Default rate of the formation controller \[Hz\] (chosen; DESIGN.md's 20 Hz loop).
pub const DEFAULT_FORMATION_RATE_HZ: f64 = 20.0;

/// Every key `[formation_control]` accepts, for error messages: the world's two, then the
/// fields of [`FormationControllerConfig`] but `dt_s` (which is `1 / rate_hz`). Parsing itself
/// is the config's own serde; this list only names the allowed keys.
const ALL_KEYS: [&str; 13] = [
    "enabled",
    "rate_hz",
    "mode",
    "heading_rule",
    "k_xy",
    "follow_distance_m",
    "k_omega",
    "max_omega_rad_s",
    "max_speed_m_s",
    "solvability_threshold",
    "angle_tolerance_rad",
    "search_samples",
    "retarget_margin",
];

/// `[formation_control]`: one flat table. `enabled` and `rate_hz` are the world's; every other
/// key is a field of [`FormationControllerConfig`] (the controller's own serde parses them, so
/// their names, defaults and meaning are the `localization` crate's):
///
/// ```toml
/// [formation_control]
/// enabled = true
/// rate_hz = 20.0
/// mode = "combined"             # "none", "linear", "angular", "combined" (Fig. 9.17)
/// heading_rule = "max-solvability"
/// solvability_threshold = 0.97
/// ```
///
/// Two values differ from the controller's own defaults: `dt_s` (delta_t of Eq. 8.5/8.9) is
/// always `1 / rate_hz` and cannot be written, and `max_speed_m_s` defaults to 0.1 m/s, the
/// robot speed of Sec. 10.1 (the controller's default is "no limit", which TOML, without a
/// null, could not write back).
#[derive(Debug, Clone, PartialEq)]
pub struct FormationControl {
    /// Run the formation controller. Default false: robots follow their own paths only. It acts
    /// on the localisation estimate, so it needs `[localization] enabled = true`.
    pub enabled: bool,
    /// Rate of the controller loop \[Hz\]. Default 20.
    pub rate_hz: f64,
    /// The controller's parameters; `dt_s = 1 / rate_hz`.
    pub controller: FormationControllerConfig,
}

impl Default for FormationControl {
    fn default() -> Self {
        Self {
            enabled: false,
            rate_hz: DEFAULT_FORMATION_RATE_HZ,
            controller: FormationControllerConfig {
                max_speed_m_s: Some(THESIS_ROBOT_SPEED_MPS),
                dt_s: 1.0 / DEFAULT_FORMATION_RATE_HZ,
                ..FormationControllerConfig::default()
            },
        }
    }
}

impl FormationControl {
    pub(crate) fn validate(&self, path: &FieldPath, physics_step_s: f64) -> Check {
        check::step_rate(&path.key("rate_hz"), self.rate_hz, physics_step_s)?;
        self.controller.validate().map_err(|e| match e {
            LocalizationError::InvalidParameter { name, value, reason } => {
                check::out_of_range(path.key(name), format!("{reason}, got {value}"))
            }
            other => check::inconsistent(path.clone(), other.to_string()),
        })
    }
}

impl<'de> Deserialize<'de> for FormationControl {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(SectionVisitor)
    }
}

/// Visits the `[formation_control]` table: the world's keys are taken here, the others are
/// passed through, one by one and with their spans, to the controller config's `Deserialize`.
struct SectionVisitor;

impl<'de> Visitor<'de> for SectionVisitor {
    type Value = FormationControl;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a [formation_control] table")
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<FormationControl, A::Error> {
        let mut split = SplitMap {
            inner: map,
            own: OwnValues::default(),
            max_speed_written: false,
        };
        let mut controller = FormationControllerConfig::deserialize(MapAccessDeserializer::new(&mut split))?;
        // The config's visitor stops at the end of the table, so every key has been seen.
        let own = split.own;
        let defaults = FormationControl::default();
        let rate_hz = own.rate_hz.unwrap_or(defaults.rate_hz);
        if !split.max_speed_written {
            controller.max_speed_m_s = defaults.controller.max_speed_m_s;
        }
        controller.dt_s = 1.0 / rate_hz;
        Ok(FormationControl {
            enabled: own.enabled.unwrap_or(defaults.enabled),
            rate_hz,
            controller,
        })
    }
}

/// Values of the world's keys (`enabled`, `rate_hz`) as written.
#[derive(Default)]
struct OwnValues {
    enabled: Option<bool>,
    rate_hz: Option<f64>,
}

/// One of the world's keys (`enabled`, `rate_hz`).
#[derive(Clone, Copy)]
enum OwnKey {
    Enabled,
    RateHz,
}

/// The table as the controller config sees it: the world's keys (`enabled`, `rate_hz`) removed (and stored in `own`).
struct SplitMap<A> {
    inner: A,
    own: OwnValues,
    max_speed_written: bool,
}

/// One key of the table, sorted by who owns it. An own key hands the unused seed `K` back.
enum SplitKey<K, V> {
    Own(OwnKey, K),
    Controller(V),
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for SplitMap<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        let mut seed = seed;
        loop {
            match self.inner.next_key_seed(KeySeed(seed))? {
                None => return Ok(None),
                Some((SplitKey::Controller(key), is_max_speed)) => {
                    self.max_speed_written |= is_max_speed;
                    return Ok(Some(key));
                }
                Some((SplitKey::Own(key, unused), _)) => {
                    match key {
                        OwnKey::Enabled => self.own.enabled = Some(self.inner.next_value()?),
                        OwnKey::RateHz => self.own.rate_hz = Some(self.inner.next_value()?),
                    }
                    seed = unused;
                }
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.inner.next_value_seed(seed)
    }
}

/// Deserialises a key: one of the world's keys (`enabled`, `rate_hz`), or a controller key through the config's seed `K`.
/// The flag is whether the key is `max_speed_m_s`.
struct KeySeed<K>(K);

impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for KeySeed<K> {
    type Value = (SplitKey<K, K::Value>, bool);

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<Self::Value, D::Error> {
        deserializer.deserialize_identifier(KeyVisitor(self.0))
    }
}

/// The visitor of [`KeySeed`].
struct KeyVisitor<K>(K);

impl<'de, K: DeserializeSeed<'de>> Visitor<'de> for KeyVisitor<K> {
    type Value = (SplitKey<K, K::Value>, bool);

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a [formation_control] key")
    }

    fn visit_str<E: de::Error>(self, key: &str) -> Result<Self::Value, E> {
        match key {
            "enabled" => return Ok((SplitKey::Own(OwnKey::Enabled, self.0), false)),
            "rate_hz" => return Ok((SplitKey::Own(OwnKey::RateHz, self.0), false)),
            "dt_s" => {
                return Err(E::custom(
                    "unknown field `dt_s`: [formation_control] sets it to 1 / rate_hz; write `rate_hz`",
                ));
            }
            _ => {}
        }
        let parsed = self
            .0
            .deserialize(StrDeserializer::<E>::new(key))
            .map_err(|_| E::unknown_field(key, &ALL_KEYS))?;
        Ok((SplitKey::Controller(parsed), key == "max_speed_m_s"))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_key_is_a_controller_or_world_key() {
        assert_eq!(ALL_KEYS[..2], ["enabled", "rate_hz"]);
        // A known key with a value of the wrong type fails on the type, an unknown one on the name.
        for key in &ALL_KEYS[2..] {
            let text = format!("{key} = [[1]]\n");
            let err = toml::from_str::<FormationControllerConfig>(&text).unwrap_err();
            assert!(
                !err.message().starts_with("unknown field"),
                "{key}: {}",
                err.message()
            );
        }
        let err = toml::from_str::<FormationControllerConfig>("no_such_key = 1\n").unwrap_err();
        assert!(err.message().starts_with("unknown field"), "{}", err.message());
    }
}
