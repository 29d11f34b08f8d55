//! `mrl report RECORDING.mcap`: the metrics table of a run computed from its recording alone
//! (the recorded truth and estimates), the same table `mrl run` printed.

use std::path::PathBuf;
use std::time::Instant;

use recordings::Records;

use super::{CliError, bad_input, failed};
use crate::metrics::{MetricsConfig, RunInfo};
use crate::record::{RecordedMetrics, RunSettings, recorded_end_s, step_output};

/// Arguments of `mrl report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// An MCAP file written by `mrl run`.
    pub recording: PathBuf,
    /// Also write the summary as JSON (the run's `summary.json` format) to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Read a damaged or cut recording (a killed run) as far as it is intact: skip the chunks
    /// whose CRC fails and say on stderr which, where and which times they held.
    #[arg(long)]
    pub salvage: bool,
}

/// Prints the summary of a recorded run.
///
/// The summary is the one `mrl run` wrote, recomputed: every recorded MRL step (beliefs,
/// updates, triad, fix, ranges) with the recorded truth at its time, the quadrotor's setpoint
/// and the robots' poses as they pushed them to the node. Its wall time is the report's own,
/// so the table's "x real time" says how fast the report ran.
pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let kinds = [
        Records::Truth,
        Records::MrlSteps,
        Records::MrlInputs,
        Records::Events,
    ];
    let recording = super::recording::read(&args.recording, &kinds, args.salvage)?;
    let name = args.recording.display();
    let settings =
        RunSettings::from_header(&recording.header).map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
    let config = settings
        .mrl_config()
        .map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
    if recording.mrl_steps.is_empty() {
        return Err(bad_input(anyhow::anyhow!(
            "{name} holds no MRL steps (the world ran no localisation): nothing to report"
        )));
    }
    let header = &recording.header;
    if let Some(unknown) = header
        .estimators
        .iter()
        .find(|n| !config.estimators.iter().any(|k| k.name() == n.as_str()))
    {
        return Err(bad_input(anyhow::anyhow!(
            "{name}: estimator {unknown:?} of the recording is not one the recorded settings run"
        )));
    }
    let mut metrics = RecordedMetrics::new(&recording, MetricsConfig::for_node(&config));
    let mut inputs_at = recording.mrl_inputs.iter().peekable();
    for frame in &recording.mrl_steps {
        // The inputs frame of the step's time (the two streams hold one frame per step).
        while inputs_at.next_if(|f| f.t_ns < frame.t_ns).is_some() {}
        let inputs = inputs_at.peek().copied().filter(|f| f.t_ns == frame.t_ns);
        let out = step_output(frame, header).map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
        metrics
            .observe(&out, inputs)
            .map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    let mut summary = metrics.summary(&RunInfo {
        world: header.world_name.clone(),
        seed: header.seed,
        sim_time_s: recorded_end_s(&recording),
        wall_time_s: wall_s,
        active_estimator: config.active,
    });
    summary.overrides = settings.overrides.clone();
    println!("recording        {name}");
    println!("world            {}", header.world_name);
    println!("seed             {}", header.seed);
    println!("simulated time   {:.3} s", summary.sim_time_s);
    println!("MRL steps        {}", recording.mrl_steps.len());
    println!("report time      {wall_s:.3} s");
    println!();
    print!("{}", summary.table());
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&summary).map_err(failed)?;
        std::fs::write(path, json + "\n")
            .map_err(|e| failed(anyhow::anyhow!("cannot write {}: {e}", path.display())))?;
        println!("summary written to {}", path.display());
    }
    Ok(())
}
