//! `mrl calibrate WORLD`: UMB calibration of a robot in simulation (Sec. 4.1).

use std::path::PathBuf;

use super::{CliError, bad_input, failed};

/// Arguments of `mrl calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// The world file (its robot's true deviations are what is calibrated).
    pub world: PathBuf,
    /// Which robot (1-based id).
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// Overrides the world's seed (the encoder noise and wheel-contact streams derive from it).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overrides one key of the world before it is validated (repeatable, as for `mrl run`),
    /// e.g. `--set sensors.encoder.noise=true`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Runs the eight UMB runs and prints the estimated factors next to the truth.
pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let overrides = super::run::parse_overrides(&args.set)?;
    let world = super::run::LoadedWorld::load(&args.world, overrides, args.seed, None)?.world;
    let spec = world.robot(args.robot).ok_or_else(|| {
        bad_input(anyhow::anyhow!(
            "{}: no robot with id {}",
            args.world.display(),
            args.robot
        ))
    })?;
    let result = crate::calibration::calibrate(&world, args.robot).map_err(failed)?;
    let c = &result.calibration.correction;
    println!(
        "UMB calibration of robot {} ({} runs, {} m squares, seed {}, encoder noise {})",
        args.robot,
        8,
        result.measurements.side_m,
        world.settings.seed,
        if world.sensors.encoder.noise { "on" } else { "off" }
    );
    println!("wheel  c_umb (est)  c_umb (true)  error     E_b (est)  E_b (true)  error");
    for i in 0..3 {
        let (cd, td) = (c.c_umb[i], spec.deviations.diameter_factor[i]);
        let (ca, ta) = (c.e_b[i], spec.deviations.arm_factor[i]);
        println!(
            "{:>5}  {cd:>11.5}  {td:>12.5}  {:>+7.3}%  {ca:>9.5}  {ta:>10.5}  {:>+7.3}%",
            i + 1,
            100.0 * (cd / td - 1.0),
            100.0 * (ca / ta - 1.0)
        );
    }
    println!("world file lines for the calibrated robot:");
    println!("[robot.umb_correction]");
    println!(
        "c_umb = [{:.5}, {:.5}, {:.5}]",
        c.c_umb[0], c.c_umb[1], c.c_umb[2]
    );
    println!("e_b = [{:.5}, {:.5}, {:.5}]", c.e_b[0], c.e_b[1], c.e_b[2]);
    Ok(())
}
