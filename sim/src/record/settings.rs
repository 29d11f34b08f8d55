//! The run's settings as the JSON document in the MCAP header, and the header itself.

use recordings::{FloorPatchInfo, RecordingError, RobotInfo, RunHeader, WallInfo};
use serde::{Deserialize, Serialize};
use worlds::{Override, World};

use crate::Simulation;
use crate::mrl::{FromWorld, MrlConfig};

use super::*;

/// The run's settings as the header's `settings_json` stores them: the world file's own text
/// and the overrides of the command line, so that `mrl replay` rebuilds exactly the node the
/// run had ([`RunSettings::mrl_config`]); plus a readable digest of the MRL configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// [`SETTINGS_FORMAT`].
    pub format: String,
    /// The world file as given on the command line.
    pub world_file: String,
    /// Its text.
    pub world_toml: String,
    /// The `--set KEY=VALUE` overrides applied to the text, in order.
    #[serde(default)]
    pub overrides: Vec<String>,
    /// The seed the run used (the world's or `--seed`).
    pub seed: u64,
    /// The simulated duration asked for, s.
    pub duration_s: f64,
    /// Digest of the MRL configuration (not read back; for people and other tools).
    pub mrl: Option<MrlDigest>,
}

/// The main MRL settings in plain words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MrlDigest {
    /// Estimators, in order.
    pub estimators: Vec<String>,
    /// The one feeding the controllers.
    pub active: String,
    /// MRL rate, Hz.
    pub rate_hz: f64,
    /// Particles of the particle filter.
    pub particles: usize,
    /// Seed of the particle filter's stream.
    pub pf_seed: u64,
    /// `σ_R` (Eq. 10.7).
    pub sigma_r: [f64; 6],
    /// Range window, s.
    pub range_window_s: f64,
    /// NIS gate probability.
    pub gate_probability: f64,
}

impl RunSettings {
    /// The settings of a run of `world` (already carrying the command line's seed and
    /// duration) read from `world_file` whose text is `world_toml`, with `overrides` applied.
    pub fn new(
        world_file: &str,
        world_toml: &str,
        overrides: &[Override],
        world: &World,
        mrl: Option<&MrlConfig>,
    ) -> Self {
        Self {
            format: SETTINGS_FORMAT.to_string(),
            world_file: world_file.to_string(),
            world_toml: world_toml.to_string(),
            overrides: overrides.iter().map(Override::as_arg).collect(),
            seed: world.settings.seed,
            duration_s: world.settings.duration_s,
            mrl: mrl.map(|c| MrlDigest {
                estimators: c.estimators.iter().map(|k| k.name().to_string()).collect(),
                active: c.active.name().to_string(),
                rate_hz: c.rate_hz,
                particles: c.particles,
                pf_seed: c.pf_seed,
                sigma_r: c.process.sigma_r,
                range_window_s: c.range_window_s,
                gate_probability: c.gate.probability,
            }),
        }
    }

    /// As JSON for [`RunHeader::settings_json`].
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| "{}".to_string())
    }

    /// Reads the settings of a recording's header. Errors: [`RecordingError::InvalidHeader`]
    /// when they are not settings this module wrote.
    pub fn from_header(header: &RunHeader) -> Result<Self, RecordingError> {
        let s: Self =
            serde_json::from_str(&header.settings_json).map_err(|e| RecordingError::InvalidHeader {
                reason: format!("settings_json is not an mrl run's settings: {e}"),
            })?;
        if s.format != SETTINGS_FORMAT {
            return Err(RecordingError::InvalidHeader {
                reason: format!("settings format {:?}, expected {SETTINGS_FORMAT:?}", s.format),
            });
        }
        Ok(s)
    }

    /// The world of the run (its text parsed again with the run's overrides, seed and
    /// duration).
    pub fn world(&self) -> Result<World, RecordingError> {
        let overrides = self
            .overrides
            .iter()
            .map(|arg| Override::from_arg(arg))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| RecordingError::InvalidHeader {
                reason: format!("a recorded override does not parse: {e}"),
            })?;
        let mut world =
            World::from_str_with(&self.world_toml, &self.world_file, &overrides).map_err(|e| {
                RecordingError::InvalidHeader {
                    reason: format!("the recorded world does not parse: {e}"),
                }
            })?;
        world.settings.seed = self.seed;
        world.settings.duration_s = self.duration_s;
        Ok(world)
    }

    /// The MRL node configuration of the run, exactly as [`Simulation::new`] built it.
    pub fn mrl_config(&self) -> Result<MrlConfig, RecordingError> {
        let world = self.world()?;
        MrlConfig::from_world(&world.localization, world.robots.len(), world.settings.seed).map_err(|e| {
            RecordingError::InvalidHeader {
                reason: format!("the recorded MRL settings are invalid: {e}"),
            }
        })
    }
}

/// The run header of `sim` (robots, walls, estimators) with `settings_json`.
pub fn run_header(sim: &Simulation, settings_json: String) -> RunHeader {
    let world = sim.world();
    let config = sim.mrl.as_ref().map(|n| n.config());
    RunHeader {
        world_name: world.settings.name.clone(),
        seed: world.settings.seed,
        robots: world
            .robots
            .iter()
            .map(|r| RobotInfo {
                id: r.id,
                radius_m: r.chassis.radius_m,
                height_m: r.chassis.height_m,
            })
            .collect(),
        walls: world
            .wall_segments()
            .iter()
            .map(|w| WallInfo {
                start_m: w.start_m,
                end_m: w.end_m,
                thickness_m: w.thickness_m,
                height_m: w.height_m,
            })
            .collect(),
        floor_patches: world
            .floor
            .patches
            .iter()
            .map(|p| FloorPatchInfo {
                min_m: p.min_m,
                max_m: p.max_m,
                mu: p.mu,
            })
            .collect(),
        uav_arm_length_m: world.quadrotor.as_ref().map_or(0.15, |q| q.params.arm_length_m),
        estimators: config.map_or_else(Vec::new, |c| {
            c.estimators.iter().map(|k| k.name().to_string()).collect()
        }),
        active_estimator: config.map_or_else(String::new, |c| c.active.name().to_string()),
        settings_json,
    }
}
