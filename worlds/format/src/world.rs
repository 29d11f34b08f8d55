//! [`World`]: a whole world file, its loading ([`World::from_file`], [`World::from_str`]) and the
//! checks that span sections (robot ids, formation placement, overlaps, what localisation needs).

use std::path::Path;

use nalgebra::Vector3;
use robots::scan_match::{ScanMatcher, Segment};
use robots::{ReferencePath, RobotsError};
use serde::Deserialize;

use crate::check::{self, Check, Issue};
use crate::document::Document;
use crate::error::WorldError;
use crate::field_path::FieldPath;
use crate::floor::Floor;
use crate::formation::FormationSpec;
use crate::formation_control::FormationControl;
use crate::localization::{Localization, MRL_POSE_HISTORY_LEN};
use crate::overrides::{Override, OverrideSpans};
use crate::quadrotor::{Feedback, QuadrotorSpec};
use crate::recording::Recording;
use crate::robot::{Pose2, RobotSpec};
use crate::sensors::Sensors;
use crate::walls::{Corridor, Wall, WallSegment};

/// Time step at which robot paths are sampled for the wall check of [`World::from_str`] \[s\]
/// (0.5 cm of travel at the thesis' 0.1 m/s).
pub const PATH_CHECK_STEP_S: f64 = 0.05;

/// The most `[[robot]]`s a world may have: the triads the `localization` crate enumerates
/// ([`localization::triad::MAX_STATIONS`]).
pub const MAX_ROBOTS: usize = localization::triad::MAX_STATIONS;

/// The most wall segments a world may have, `[[wall]]`s and corridor walls together: every one
/// is a collider, four scan-matcher faces and a term of the path checks at check time.
pub const MAX_WALLS: usize = 256;

/// Physics steps the simulator supports \[s\].
pub const PHYSICS_STEPS_S: [f64; 2] = [0.001, 0.002];

/// `[world]`: name, seed, length and time step of a run.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSettings {
    /// A short name for recordings and reports. Required, not empty.
    pub name: String,
    /// Seed of the world's one RNG. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Simulated time \[s\]. Default 60.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Fixed physics step \[s\]: 0.002 (default) or 0.001.
    #[serde(default = "default_physics_step")]
    pub physics_step_s: f64,
    /// Rate of each robot's control loop: encoders, odometry, wheel PID \[Hz\]. Default 100
    /// (Sec. 4.1, Fig. 4.4).
    #[serde(default = "default_robot_loop")]
    pub robot_loop_hz: f64,
}

fn default_duration() -> f64 {
    60.0
}

fn default_physics_step() -> f64 {
    0.002
}

fn default_robot_loop() -> f64 {
    100.0
}

/// A wall segment with the table it comes from (`wall[k]` or `corridor[k]`) and that table's
/// thickness key.
struct NamedWall {
    source: FieldPath,
    thickness_key: &'static str,
    segment: WallSegment,
}

/// A validated world file. Build it with [`World::from_file`] or [`World::from_str`]; every
/// value in it has been checked. TOML names of the fields are given in brackets.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// `[world]`.
    #[serde(rename = "world")]
    pub settings: WorldSettings,
    /// `[floor]` with `[[floor.patch]]`.
    #[serde(default)]
    pub floor: Floor,
    /// `[[wall]]`.
    #[serde(default, rename = "wall")]
    pub walls: Vec<Wall>,
    /// `[[corridor]]`.
    #[serde(default, rename = "corridor")]
    pub corridors: Vec<Corridor>,
    /// `[formation]`: places robots 1-3 when present.
    #[serde(default)]
    pub formation: Option<FormationSpec>,
    /// `[[robot]]`, in file order (`[robot_defaults]` already merged in).
    #[serde(default, rename = "robot")]
    pub robots: Vec<RobotSpec>,
    /// `[quadrotor]`, if there is one.
    #[serde(default)]
    pub quadrotor: Option<QuadrotorSpec>,
    /// `[sensors]`.
    #[serde(default)]
    pub sensors: Sensors,
    /// `[localization]`.
    #[serde(default)]
    pub localization: Localization,
    /// `[formation_control]`.
    #[serde(default)]
    pub formation_control: FormationControl,
    /// `[recording]`.
    #[serde(default)]
    pub recording: Recording,
}

impl World {
    /// Reads and validates a world file. Errors name `path` as the file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<World, WorldError> {
        Self::from_file_with(path, &[])
    }

    /// [`World::from_file`] with `overrides` (see [`World::from_str_with`]).
    pub fn from_file_with(path: impl AsRef<Path>, overrides: &[Override]) -> Result<World, WorldError> {
        let path = path.as_ref();
        let text = crate::read_file(path)?;
        Self::from_str_with(&text, &path.display().to_string(), overrides)
    }

    /// Parses and validates world-file text; `source_name` is the file name used in errors.
    ///
    /// Steps: TOML parse (syntax errors), merge of `[robot_defaults]` under every `[[robot]]`
    /// (its tables merge key by key; a robot's own `path` replaces the default whole), serde
    /// (unknown keys, missing keys, wrong types), value checks, cross-section checks and the
    /// resolution of each robot's [`RobotSpec::start_pose`]. The first problem found is returned.
    pub fn from_str(text: &str, source_name: &str) -> Result<World, WorldError> {
        Self::from_str_with(text, source_name, &[])
    }

    /// [`World::from_str`] with `overrides` applied, in order, to the file's table before
    /// anything is checked, as if their values were written in the file; an error about an
    /// overridden value names the override (`--set KEY=VALUE: field: message`).
    pub fn from_str_with(text: &str, source_name: &str, overrides: &[Override]) -> Result<World, WorldError> {
        let (combined, layout) = OverrideSpans::layout(text, overrides);
        let doc = Document::parse(&combined, source_name, layout, overrides)?;
        let de = toml::de::Deserializer::from(doc.merged_table());
        let mut world = World::deserialize(de).map_err(|e| doc.serde_error(&e))?;
        world.validate().map_err(|issue| doc.issue_error(issue))?;
        Ok(world)
    }

    /// Every wall: the `[[wall]]` segments in file order, then each `[[corridor]]` expanded
    /// ([`Corridor::wall_segments`]). A corridor that fails to expand contributes nothing (a
    /// `World` from [`World::from_str`] has none).
    pub fn wall_segments(&self) -> Vec<WallSegment> {
        let mut out = self.walls.clone();
        for corridor in &self.corridors {
            if let Ok(segments) = corridor.wall_segments() {
                out.extend(segments);
            }
        }
        out
    }

    /// The robot with thesis number `id`.
    pub fn robot(&self, id: u32) -> Option<&RobotSpec> {
        self.robots.iter().find(|r| r.id == id)
    }

    fn validate(&mut self) -> Result<(), Issue> {
        let root = FieldPath::root();
        let step_s = self.validate_settings(&root.key("world"))?;
        let duration_s = self.settings.duration_s;
        self.floor.validate(&root.key("floor"))?;
        self.check_sizes()?;
        for (i, wall) in self.walls.iter().enumerate() {
            wall.validate(&root.key("wall").index(i))?;
        }
        for (i, corridor) in self.corridors.iter().enumerate() {
            corridor.validate(&root.key("corridor").index(i))?;
        }
        if let Some(formation) = &self.formation {
            formation.validate(&root.key("formation"))?;
        }
        for (i, robot) in self.robots.iter().enumerate() {
            robot.validate(&root.key("robot").index(i), duration_s)?;
        }
        if let Some(quad) = &self.quadrotor {
            quad.validate(&root.key("quadrotor"), duration_s)?;
        }
        self.sensors.validate(&root.key("sensors"), step_s)?;
        self.localization.validate(&root.key("localization"), step_s)?;
        self.formation_control
            .validate(&root.key("formation_control"), step_s)?;
        self.recording.validate(&root.key("recording"), step_s)?;

        self.check_robot_ids()?;
        self.resolve_start_poses()?;
        for (i, robot) in self.robots.iter().enumerate() {
            robot.validate_path_start(&root.key("robot").index(i))?;
        }
        self.check_overlaps()?;
        self.check_paths_clear_of_walls()?;
        self.check_quadrotor_clear_of_walls()?;
        self.check_scan_matcher()?;
        self.check_needs()
    }

    fn validate_settings(&self, path: &FieldPath) -> Result<f64, Issue> {
        let s = &self.settings;
        if s.name.trim().is_empty() {
            return Err(check::out_of_range(path.key("name"), "must not be empty"));
        }
        // The name is a folder under `[recording] output_dir`: it must stay one.
        if s.name == "." || s.name == ".." || s.name.chars().any(|c| c == '/' || c == '\\' || c.is_control())
        {
            return Err(check::out_of_range(
                path.key("name"),
                format!(
                    "{:?}: must be one folder name (no `/`, `\\`, control characters, not `.` or `..`): recordings go to <output_dir>/<name>/",
                    s.name
                ),
            ));
        }
        if s.seed > i64::MAX as u64 {
            return Err(check::out_of_range(
                path.key("seed"),
                format!("must be at most 2^63 - 1 = {}, got {}", i64::MAX, s.seed),
            ));
        }
        check::in_left_open(&path.key("duration_s"), s.duration_s, 0.0, 1e6)?;
        if !PHYSICS_STEPS_S
            .iter()
            .any(|step| (s.physics_step_s - step).abs() < 1e-12)
        {
            return Err(check::out_of_range(
                path.key("physics_step_s"),
                format!("must be 0.002 or 0.001 (2 ms or 1 ms), got {}", s.physics_step_s),
            ));
        }
        check::step_rate(&path.key("robot_loop_hz"), s.robot_loop_hz, s.physics_step_s)?;
        Ok(s.physics_step_s)
    }

    /// At most [`MAX_ROBOTS`] robots and [`MAX_WALLS`] wall segments (`[[wall]]`s plus the walls
    /// the `[[corridor]]`s expand to), so a run's memory and time stay bounded; reported at the
    /// first table beyond the limit.
    fn check_sizes(&self) -> Check {
        let root = FieldPath::root();
        if self.robots.len() > MAX_ROBOTS {
            return Err(check::out_of_range(
                root.key("robot").index(MAX_ROBOTS),
                format!(
                    "at most {MAX_ROBOTS} [[robot]]s, got {}: triad selection scores all C(n,3) \
                     triads every MRL step",
                    self.robots.len()
                ),
            ));
        }
        if self.walls.len() > MAX_WALLS {
            return Err(check::out_of_range(
                root.key("wall").index(MAX_WALLS),
                format!("at most {MAX_WALLS} walls, got {} [[wall]]s", self.walls.len()),
            ));
        }
        let mut count = self.walls.len();
        for (k, corridor) in self.corridors.iter().enumerate() {
            count += corridor.wall_segments().map_or(0, |w| w.len());
            if count > MAX_WALLS {
                return Err(check::out_of_range(
                    root.key("corridor").index(k),
                    format!(
                        "at most {MAX_WALLS} walls, and the [[wall]]s with the [[corridor]]s up to \
                         this one make {count}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Robot ids must be 1, 2, ..., n in file order: triads (`f123`, the numbers of a
    /// `[localization.triad]` order, Table 9.1) and the MRL's stations number the robots by their
    /// position in the file, while `[formation]` places robots 1-3 by `id`; with ids equal to
    /// positions both mean the same robot.
    fn check_robot_ids(&self) -> Check {
        for (k, robot) in self.robots.iter().enumerate() {
            let expected = k + 1;
            if robot.id as usize != expected {
                let duplicate = self.robots[..k]
                    .iter()
                    .position(|r| r.id == robot.id)
                    .map(|i| format!(" (robot[{}] already has id {})", i + 1, robot.id))
                    .unwrap_or_default();
                return Err(check::inconsistent(
                    FieldPath::root().key("robot").index(k).key("id"),
                    format!(
                        "must be {expected}, got {}{duplicate}: robot ids are 1, 2, ..., n in file \
                         order, because triads like f123 (and [localization.triad] order numbers) \
                         are numbered by file order while [formation] places robots by id",
                        robot.id
                    ),
                ));
            }
        }
        Ok(())
    }

    fn resolve_start_poses(&mut self) -> Check {
        let robots_path = FieldPath::root().key("robot");
        let placed = match &self.formation {
            Some(formation) => {
                let poses = formation.place().map_err(|e| {
                    check::inconsistent(
                        FieldPath::root().key("formation"),
                        format!("the sides form no usable triangle: {e}"),
                    )
                })?;
                for id in 1..=3u32 {
                    if self.robot(id).is_none() {
                        return Err(check::inconsistent(
                            FieldPath::root().key("formation"),
                            format!("places robots 1, 2 and 3 but there is no [[robot]] with id = {id}"),
                        ));
                    }
                }
                Some(poses)
            }
            None => None,
        };
        for (i, robot) in self.robots.iter_mut().enumerate() {
            let from_formation = placed
                .as_ref()
                .filter(|_| (1..=3).contains(&robot.id))
                .map(|poses| poses[robot.id as usize - 1]);
            robot.start_pose = match (robot.pose, from_formation) {
                (Some(pose), None) => pose,
                (None, Some(pose)) => pose,
                (Some(_), Some(_)) => {
                    return Err(check::inconsistent(
                        robots_path.index(i).key("pose"),
                        format!(
                            "robot {} is placed by [formation]; remove its pose or the [formation]",
                            robot.id
                        ),
                    ));
                }
                (None, None) => {
                    let why = if placed.is_some() {
                        "[formation] places only robots 1-3"
                    } else {
                        "there is no [formation]"
                    };
                    return Err(check::inconsistent(
                        robots_path.index(i),
                        format!("robot {} has no pose and {why}", robot.id),
                    ));
                }
            };
        }
        Ok(())
    }

    /// Where to report something about robot `i`'s start position.
    fn pose_path(&self, i: usize) -> FieldPath {
        if self.robots[i].pose.is_some() {
            FieldPath::root().key("robot").index(i).key("pose")
        } else {
            FieldPath::root().key("formation")
        }
    }

    fn check_overlaps(&self) -> Check {
        for j in 0..self.robots.len() {
            let b = &self.robots[j];
            for a in &self.robots[..j] {
                let gap = a.start_pose.distance_m(&b.start_pose);
                let min = a.chassis.radius_m + b.chassis.radius_m;
                if gap < min {
                    return Err(check::inconsistent(
                        self.pose_path(j),
                        format!(
                            "robots {} and {} start {gap:.3} m apart, closer than their chassis \
                             radii allow ({min:.3} m)",
                            a.id, b.id
                        ),
                    ));
                }
            }
            let r = b.chassis.radius_m;
            let p = b.start_pose;
            for NamedWall {
                source, segment: w, ..
            } in self.named_walls()
            {
                let d = w.centreline_distance_m(p.x_m, p.y_m);
                if d < r + w.thickness_m / 2.0 {
                    return Err(check::inconsistent(
                        self.pose_path(j),
                        format!(
                            "robot {} starts at ({:.3}, {:.3}) m, {d:.3} m from the centreline of \
                             {source}: its chassis (radius {r} m) is inside the wall",
                            b.id, p.x_m, p.y_m
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every wall segment, in [`World::wall_segments`] order, with where it comes from.
    fn named_walls(&self) -> Vec<NamedWall> {
        let mut walls: Vec<NamedWall> = self
            .walls
            .iter()
            .enumerate()
            .map(|(k, w)| NamedWall {
                source: FieldPath::root().key("wall").index(k),
                thickness_key: "thickness_m",
                segment: *w,
            })
            .collect();
        for (k, corridor) in self.corridors.iter().enumerate() {
            for w in corridor.wall_segments().unwrap_or_default() {
                walls.push(NamedWall {
                    source: FieldPath::root().key("corridor").index(k),
                    thickness_key: "wall_thickness_m",
                    segment: w,
                });
            }
        }
        walls
    }

    /// Each robot's reference path, sampled every [`PATH_CHECK_STEP_S`] up to its end or the
    /// world's duration, must keep the chassis out of every wall (so a corridor is wide enough
    /// for the formation that drives it). Formation control may still steer robots off their
    /// paths; that is the simulator's to handle.
    fn check_paths_clear_of_walls(&self) -> Check {
        let walls = self.named_walls();
        if walls.is_empty() {
            return Ok(());
        }
        for (i, robot) in self.robots.iter().enumerate() {
            let path = ReferencePath::from(robot.world_path());
            let end_s = path
                .spec()
                .duration_s()
                .map_or(self.settings.duration_s, |d| d.min(self.settings.duration_s));
            let r = robot.chassis.radius_m;
            // The duration is validated to be at most 1e6 s, so the count is small and exact.
            let steps = (end_s / PATH_CHECK_STEP_S).ceil() as usize;
            for k in 0..=steps {
                let t_s = (k as f64 * PATH_CHECK_STEP_S).min(end_s);
                let p = path.sample(t_s).position;
                for NamedWall {
                    source, segment: w, ..
                } in &walls
                {
                    if let Some(d) = w.centreline_distance_below_m(p.x, p.y, r + w.thickness_m / 2.0) {
                        return Err(check::inconsistent(
                            FieldPath::root().key("robot").index(i).key("path"),
                            format!(
                                "robot {} reaches ({:.3}, {:.3}) m at t = {t_s:.2} s, {d:.3} m from \
                                 the centreline of {source}: its chassis (radius {r} m) would be \
                                 inside the wall",
                                robot.id, p.x, p.y
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The quadrotor's start and its reference path, sampled every [`PATH_CHECK_STEP_S`] up to
    /// the path's end or the world's duration, must keep its body out of every wall: below a
    /// wall's top, the body's square (half side `arm_length_m / sqrt 2`, as the simulator builds
    /// it) may not reach the wall's box. A quadrotor started or held inside a wall is pushed out
    /// by the contact solver or stuck, which no world means.
    fn check_quadrotor_clear_of_walls(&self) -> Check {
        let Some(quad) = &self.quadrotor else {
            return Ok(());
        };
        let walls = self.named_walls();
        if walls.is_empty() {
            return Ok(());
        }
        let body_half_m = quad.params.arm_length_m * std::f64::consts::FRAC_1_SQRT_2;
        let inside = |p: Vector3<f64>| {
            walls.iter().find_map(
                |NamedWall {
                     source, segment: w, ..
                 }| {
                    let d = w.centreline_distance_below_m(p.x, p.y, body_half_m + w.thickness_m / 2.0)?;
                    (p.z < w.height_m).then(|| (source.clone(), d))
                },
            )
        };
        let quad_path = FieldPath::root().key("quadrotor");
        let s = &quad.start;
        if let Some((source, d)) = inside(Vector3::new(s.x_m, s.y_m, s.z_m)) {
            return Err(check::inconsistent(
                quad_path.key("start"),
                format!(
                    "the quadrotor starts at ({:.3}, {:.3}, {:.3}) m, {d:.3} m from the centreline \
                     of {source} and below its top: its body (half side {body_half_m:.3} m) is \
                     inside the wall",
                    s.x_m, s.y_m, s.z_m
                ),
            ));
        }
        let path = ReferencePath::from(quad.path.clone());
        let end_s = path
            .spec()
            .duration_s()
            .map_or(self.settings.duration_s, |d| d.min(self.settings.duration_s));
        // The duration is validated to be at most 1e6 s, so the count is small and exact.
        let steps = (end_s / PATH_CHECK_STEP_S).ceil() as usize;
        for k in 0..=steps {
            let t_s = (k as f64 * PATH_CHECK_STEP_S).min(end_s);
            let p = path.sample(t_s).position;
            if let Some((source, d)) = inside(p) {
                return Err(check::inconsistent(
                    quad_path.key("path"),
                    format!(
                        "the quadrotor's path reaches ({:.3}, {:.3}, {:.3}) m at t = {t_s:.2} s, \
                         {d:.3} m from the centreline of {source} and below its top: its body \
                         (half side {body_half_m:.3} m) would be inside the wall",
                        p.x, p.y, p.z
                    ),
                ));
            }
        }
        Ok(())
    }

    /// What the simulator builds for every robot that fuses its LRF (`lrf = true`, the LRF
    /// enabled) in a world with walls: the `robots` scan matcher with
    /// [`crate::LrfSensor::scan_match_config`] on every wall's [`WallSegment::faces`]. Its own
    /// check (`ScanMatcher::new`, which `mrl run` applies) decides; its field names are turned
    /// into the world's keys.
    fn check_scan_matcher(&self) -> Check {
        let lrf = &self.sensors.lrf;
        let walls = self.named_walls();
        if !lrf.enabled || walls.is_empty() || !self.robots.iter().any(|r| r.lrf) {
            return Ok(());
        }
        let faces: Vec<Segment> = walls.iter().flat_map(|w| w.segment.faces()).collect();
        let config = lrf.scan_match_config();
        let Err(error) = ScanMatcher::new(config.clone(), &faces) else {
            return Ok(());
        };
        let lrf_path = FieldPath::root().key("sensors").key("lrf");
        let matcher = "the scan matcher of every robot that fuses its LRF in a world with walls";
        let RobotsError::InvalidParameter { field, message } = &error else {
            return Err(check::inconsistent(
                lrf_path,
                format!("{matcher} refuses it: {error}"),
            ));
        };
        let wall = field
            .strip_prefix("walls[")
            .and_then(|rest| rest.strip_suffix(']'))
            .and_then(|i| i.parse::<usize>().ok())
            .and_then(|face| walls.get(face / 4));
        Err(match (field.as_str(), wall) {
            ("range_sigma_m", _) => check::out_of_range(
                lrf_path.key(field),
                format!(
                    "{message}: {matcher} weighs the beams by it (exact beams, 0, need the LRF off, \
                     no walls or lrf = false on every robot)"
                ),
            ),
            ("min_range_m", _) => check::inconsistent(
                lrf_path.key("max_range_m"),
                format!(
                    "must exceed the {} m shortest range of {matcher}, got {}",
                    config.min_range_m, lrf.max_range_m
                ),
            ),
            (_, Some(w)) => check::out_of_range(
                w.source.key(w.thickness_key),
                format!(
                    "{matcher} gets each wall's four faces, two of them as long as the wall is \
                     thick ({} m), and refuses them: {message}",
                    w.segment.thickness_m
                ),
            ),
            _ => check::inconsistent(lrf_path, format!("{matcher} refuses it: {error}")),
        })
    }

    /// What localisation, estimate feedback and formation control need from the rest.
    fn check_needs(&self) -> Check {
        let root = FieldPath::root();
        let loc = &self.localization;
        if loc.enabled {
            let enabled = root.key("localization").key("enabled");
            if self.robots.len() < 3 {
                return Err(check::inconsistent(
                    enabled,
                    format!(
                        "localisation needs at least three robots to trilaterate, the world has {} \
                         (set [localization] enabled = false)",
                        self.robots.len()
                    ),
                ));
            }
            if self.quadrotor.is_none() {
                return Err(check::inconsistent(
                    enabled,
                    "localisation needs a [quadrotor] to localise (set [localization] enabled = false)",
                ));
            }
            if !self.sensors.camera.enabled {
                return Err(check::inconsistent(
                    enabled,
                    "localisation needs the range cameras ([sensors.camera] enabled = true)",
                ));
            }
            loc.validate_triad(&root.key("localization").key("triad"), self.robots.len())?;
            // Each range's station is interpolated in the MRL node's history of robot poses; a
            // window reaching past it would give old ranges the oldest pose kept.
            let span_s = (MRL_POSE_HISTORY_LEN - 1) as f64 / self.settings.robot_loop_hz;
            if loc.range_window_s > span_s {
                return Err(check::inconsistent(
                    root.key("localization").key("range_window_s"),
                    format!(
                        "{} s is longer than the {span_s:.2} s that the MRL node's history of \
                         {MRL_POSE_HISTORY_LEN} robot poses spans at the {} Hz robot loop \
                         (world.robot_loop_hz)",
                        loc.range_window_s, self.settings.robot_loop_hz
                    ),
                ));
            }
        }
        if let Some(quad) = &self.quadrotor
            && quad.feedback == Feedback::Estimate
            && !loc.enabled
        {
            return Err(check::inconsistent(
                root.key("quadrotor").key("feedback"),
                "\"estimate\" feedback needs [localization] enabled = true",
            ));
        }
        if self.formation_control.enabled && !loc.enabled {
            return Err(check::inconsistent(
                root.key("formation_control").key("enabled"),
                "formation control acts on the localisation estimate and needs \
                 [localization] enabled = true",
            ));
        }
        if self.formation_control.enabled && self.robots.len() != 3 {
            // Sec. 8.3 defines the formation heading psi_C "for a formation with only three
            // elements" (perpendicular to p2 - p1); with more robots it would ignore the others.
            return Err(check::inconsistent(
                root.key("formation_control").key("enabled"),
                format!(
                    "formation control (Sec. 8.3) is defined for a formation of three robots; \
                     this world has {}",
                    self.robots.len()
                ),
            ));
        }
        Ok(())
    }

    /// Start poses of all robots, in `robots` order.
    pub fn start_poses(&self) -> Vec<Pose2> {
        self.robots.iter().map(|r| r.start_pose).collect()
    }
}
