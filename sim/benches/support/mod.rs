//! What the benches share: a whole `mrl run`-like run of a world, recorded or bare.

use std::hint::black_box;
use std::time::{Duration, Instant};

use recordings::{McapConfig, RerunOutput};
use sim::Simulation;
use sim::record::{RecordOptions, RunRecorder, RunSettings, run_header};
use worlds::World;

/// The whole run of `world` (its `duration_s`), recorded to files in `dir` when
/// `record`, as `mrl run` runs them; the wall time from before the recorder starts to after
/// it finishes (the simulation is built outside the timed part).
#[allow(dead_code)] // not every user of this module times whole runs
pub fn timed_run(world: &World, toml: &str, dir: &std::path::Path, record: bool) -> Duration {
    timed_run_split(world, toml, dir, record).1
}

/// [`timed_run`], with the time the step loop took (the simulation thread's part) beside the
/// whole: `(loop, whole)`; the rest is the recorder's `finish`.
#[allow(dead_code)] // not every user of this module looks at the split
pub fn timed_run_split(
    world: &World,
    toml: &str,
    dir: &std::path::Path,
    record: bool,
) -> (Duration, Duration) {
    let mut sim = Simulation::with_mrl_input_log(world, record).unwrap();
    let steps = (world.settings.duration_s / sim.dt_s()).round() as u64;
    let started = Instant::now();
    let mut recorder = record.then(|| start_recorder(&mut sim, world, toml, dir));
    for _ in 0..steps {
        sim.step().unwrap();
        if let Some(r) = recorder.as_mut() {
            r.record(&mut sim).unwrap();
        }
    }
    let looped = started.elapsed();
    if let Some(r) = recorder {
        black_box(r.finish("run finished").unwrap());
    }
    (looped, started.elapsed())
}

/// A recorder of `sim` (built from `world`, whose text is `toml`) to `run.mcap` and `run.rrd` in
/// `dir`, as `mrl run` starts it.
pub fn start_recorder(sim: &mut Simulation, world: &World, toml: &str, dir: &std::path::Path) -> RunRecorder {
    let settings = RunSettings::new(
        &format!("{}.toml", world.settings.name),
        toml,
        &[],
        world,
        sim.mrl.as_ref().map(|n| n.config()),
    );
    let header = run_header(sim, settings.to_json());
    let options = RecordOptions {
        mcap_path: Some(dir.join("run.mcap")),
        rerun: Some(RerunOutput::File(dir.join("run.rrd"))),
        mcap: McapConfig::default(),
    };
    RunRecorder::start(sim, header, &options).unwrap()
}

/// The replay settings the replay benches compare: the recording's own, and 5000 particles
/// with all of the run's estimators and with the particle filter alone (`mrl replay
/// --particles 5000 [--estimator pf]`).
#[allow(dead_code)] // the replay benches only
pub fn replay_configs(recording: &recordings::Recording) -> [sim::mrl::MrlConfig; 3] {
    let own = RunSettings::from_header(&recording.header)
        .expect("the recording's header")
        .mrl_config()
        .expect("the recording's MRL settings");
    let mut all_5000 = own.clone();
    all_5000.particles = 5000;
    let mut pf_5000 = all_5000.clone();
    pf_5000.estimators = vec![sim::mrl::EstimatorKind::Pf];
    pf_5000.active = sim::mrl::EstimatorKind::Pf;
    [own, all_5000, pf_5000]
}

/// The median of `v` (the upper one of an even count).
#[allow(dead_code)] // the examples that compare rounds
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
