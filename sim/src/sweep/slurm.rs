//! A sharded sweep on a Slurm cluster: the sbatch scripts of the shard array and of the
//! collect job, their submission, and waiting for a job to end.
//!
//! `mrl sweep SWEEP.toml --slurm` submits N shards as one job array, task `i` running
//! `mrl sweep SWEEP.toml --out DIR --shard i/N`, and a collect job (`mrl sweep collect DIR`)
//! that starts once every task has ended. Both scripts are written to `DIR/slurm/` before
//! they are submitted, so they can be read, and resubmitted by hand, after any failure.
//!
//! Without an accounting database `sacct` knows nothing, so jobs are followed with
//! `scontrol show job`, which sees a job until `MinJobAge` (300 s by default) after it ended.
//! The tests that submit real jobs run on the loopback cluster of `.ci/slurm.sh`; they ask
//! [`cluster_for_tests`] whether to run.

use std::io;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use thiserror::Error;

/// The variable that turns a missing Slurm cluster from a skipped test into a failed one
/// (`MRL_REQUIRE_SLURM=1`, set by `.ci/run`).
pub const REQUIRE_SLURM_VAR: &str = "MRL_REQUIRE_SLURM";

/// How to bring up the loopback cluster that the tests submit to.
pub const START_TEST_CLUSTER: &str = "bash .ci/slurm.sh start && source /tmp/mrl-slurm/env";

/// Consecutive failed `scontrol` queries [`wait_for`] lets pass (a controller restarting)
/// before it gives up.
const MAX_FAILED_QUERIES: u32 = 10;

/// Slurm's job states after which a job never runs again.
const ENDED_STATES: [&str; 9] = [
    "BOOT_FAIL",
    "CANCELLED",
    "COMPLETED",
    "DEADLINE",
    "FAILED",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "PREEMPTED",
    "TIMEOUT",
];

/// What can go wrong writing, submitting or following the jobs.
#[derive(Debug, Error)]
pub enum SlurmError {
    /// A Slurm command is not installed or not on `PATH`.
    #[error(
        "{program} not found: is Slurm installed and on PATH? (a local test cluster: {START_TEST_CLUSTER})"
    )]
    CommandMissing {
        /// The command, e.g. `sbatch`.
        program: &'static str,
    },
    /// A Slurm command could not be started for another reason.
    #[error("starting {program}: {source}")]
    Spawn {
        /// The command.
        program: &'static str,
        /// Why it did not start.
        source: io::Error,
    },
    /// A Slurm command ran and failed.
    #[error("{command} failed ({status}): {stderr}")]
    CommandFailed {
        /// The command line.
        command: String,
        /// Its exit status.
        status: String,
        /// What it printed on standard error.
        stderr: String,
    },
    /// `sbatch --parsable` printed something other than `ID` or `ID;CLUSTER`.
    #[error("sbatch printed no job id: {stdout:?}")]
    UnparsableJobId {
        /// What it printed.
        stdout: String,
    },
    /// `scontrol show job` printed a record without a job state.
    #[error("scontrol show job {job_id}: no JobState in {record:?}")]
    UnparsableJobRecord {
        /// The job.
        job_id: String,
        /// The record.
        record: String,
    },
    /// A script or its folder could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why not.
        source: io::Error,
    },
    /// A sweep of zero shards.
    #[error("a sweep needs at least one shard")]
    NoShards,
    /// A command line without a program.
    #[error("the {what} command line is empty")]
    EmptyArgv {
        /// `shard` or `collect`.
        what: &'static str,
    },
    /// The output folder is relative: the tasks would resolve it against whatever folder
    /// they start in.
    #[error("the output folder {path} is not absolute")]
    RelativeOutDir {
        /// The folder.
        path: PathBuf,
    },
    /// A path the scripts must spell is not UTF-8.
    #[error("the path {path:?} is not UTF-8")]
    NonUtf8Path {
        /// The path.
        path: PathBuf,
    },
    /// A value with a newline, a double quote or a backslash, which an `#SBATCH` line cannot
    /// carry.
    #[error("the {field} {value:?} cannot go on an #SBATCH line (newline, double quote or backslash)")]
    UnscriptableValue {
        /// The option, e.g. `job name`.
        field: &'static str,
        /// Its value.
        value: String,
    },
    /// The array was submitted but its collect job was not: the shards run, and
    /// `DIR/slurm/collect.sbatch` can be submitted by hand once they ended.
    #[error("the shard array was submitted as job {array_job_id}, but the collect job was not: {source}")]
    CollectNotSubmitted {
        /// The array's job id.
        array_job_id: String,
        /// Why the collect job was not submitted.
        source: Box<SlurmError>,
    },
    /// The controller knows no such job: never submitted, or ended longer than `MinJobAge` ago.
    #[error("job {job_id} is unknown to slurmctld (never submitted, or ended more than MinJobAge ago)")]
    UnknownJob {
        /// The job.
        job_id: String,
    },
    /// The job waits on a dependency that can no longer be met, and would pend forever.
    #[error("job {job_id} waits on a dependency that can never be satisfied")]
    DependencyNeverSatisfied {
        /// The job.
        job_id: String,
    },
    /// The job had not ended when the wait's time limit ran out.
    #[error("job {job_id} still {state} after {waited_s:.0} s")]
    WaitTimedOut {
        /// The job.
        job_id: String,
        /// Its state then.
        state: String,
        /// How long was waited.
        waited_s: f64,
    },
    /// A test needs a Slurm cluster, none answers, and `MRL_REQUIRE_SLURM=1`.
    #[error("no Slurm cluster ({REQUIRE_SLURM_VAR}=1): {why}; start one with {START_TEST_CLUSTER}")]
    ClusterRequired {
        /// What is missing.
        why: String,
    },
}

/// What to submit: the N shards of a sweep as one job array, and the job that collects them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmJob {
    /// The sweep's output folder `DIR`: absolute, on storage that every node mounts at that
    /// path. The scripts and Slurm's logs of the tasks go to `DIR/slurm/`.
    pub out_dir: PathBuf,
    /// The number of shards N: array tasks 0 to N-1.
    pub shards: usize,
    /// Options for both `sbatch` calls (partition, time limit, account, CPUs per task),
    /// placed on its command line, where they override the scripts' `#SBATCH` lines.
    pub sbatch_args: Vec<String>,
    /// One shard's command line without its `--shard` flag, with absolute paths, e.g.
    /// `[mrl, "sweep", SWEEP.toml, "--out", DIR]`: task `i` runs it followed by
    /// `--shard i/N`.
    pub shard_argv: Vec<String>,
    /// The collect job's command line, e.g. `[mrl, "sweep", "collect", DIR]`.
    pub collect_argv: Vec<String>,
    /// The array's job name; the collect job is named this and `-collect`.
    pub name: String,
}

impl SlurmJob {
    /// `DIR/slurm/`: the scripts and the tasks' standard output and error.
    pub fn slurm_dir(&self) -> PathBuf {
        self.out_dir.join("slurm")
    }

    /// `DIR/slurm/sweep.sbatch`: the array's script.
    pub fn array_script_path(&self) -> PathBuf {
        self.slurm_dir().join("sweep.sbatch")
    }

    /// `DIR/slurm/collect.sbatch`: the collect job's script.
    pub fn collect_script_path(&self) -> PathBuf {
        self.slurm_dir().join("collect.sbatch")
    }
}

/// The two jobs a sweep became.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submitted {
    /// The job id of the shard array (its tasks are `ID_0` to `ID_{N-1}`).
    pub array_job_id: String,
    /// The job id of the collect job.
    pub collect_job_id: String,
    /// The array's script as submitted.
    pub array_script: PathBuf,
    /// The collect job's script as submitted.
    pub collect_script: PathBuf,
}

/// How a job ended, as `scontrol show job` reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobEnd {
    /// Slurm's final state: `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`, `NODE_FAIL`, ...
    pub state: String,
    /// The batch script's exit code (the `3` of `ExitCode=3:0`).
    pub exit_code: i32,
    /// The signal that ended it, 0 for none (the `15` of `ExitCode=0:15`).
    pub signal: i32,
}

impl JobEnd {
    /// True for a job that completed with exit code 0.
    pub fn succeeded(&self) -> bool {
        self.state == "COMPLETED" && self.exit_code == 0 && self.signal == 0
    }

    /// The exit status of a process that stands for this job (`mrl sweep --wait`): its exit
    /// code; else 128 plus its signal, as a shell reports a killed child; else 1 for a job
    /// that failed without either (cancelled before it started, say).
    pub fn exit_status(&self) -> i32 {
        if self.exit_code != 0 {
            self.exit_code
        } else if self.signal != 0 {
            128 + self.signal
        } else if self.succeeded() {
            0
        } else {
            1
        }
    }
}

/// A Slurm cluster that answered, for the tests that submit to it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TestCluster {
    /// What `sinfo -h -o "%P %T %N"` printed: partitions, node states, node names.
    pub sinfo: String,
}

/// Quotes `arg` as one word for a POSIX shell: as is when it holds only characters no shell
/// treats specially, else in single quotes, each `'` written as `'\''`.
pub fn shell_quote(arg: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-+=:,./@%".contains(c);
    if !arg.is_empty() && arg.chars().all(plain) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

/// `argv` as a shell command line, each word quoted by [`shell_quote`].
fn shell_line(argv: &[String]) -> String {
    argv.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

/// A value for an `#SBATCH` line: sbatch splits these at white space and strips double
/// quotes, so a value with white space goes in double quotes; there is no escape for a
/// newline or a double quote, and a backslash would stop sbatch's `%` replacements.
fn sbatch_value(field: &'static str, value: &str) -> Result<String, SlurmError> {
    if value.contains(['\n', '\r', '"', '\\']) {
        return Err(SlurmError::UnscriptableValue {
            field,
            value: value.to_string(),
        });
    }
    if value.contains(char::is_whitespace) {
        Ok(format!("\"{value}\""))
    } else {
        Ok(value.to_string())
    }
}

/// An output file under `DIR/slurm/` for `#SBATCH --output`: a `%` of the folder doubled, as
/// sbatch reads `%a`, `%j`, ... in these names as replacements; `file` may use them.
fn sbatch_output(job: &SlurmJob, file: &str) -> Result<String, SlurmError> {
    let dir = utf8(&job.slurm_dir())?.replace('%', "%%");
    sbatch_value("output path", &format!("{dir}/{file}"))
}

fn utf8(path: &Path) -> Result<&str, SlurmError> {
    path.to_str().ok_or_else(|| SlurmError::NonUtf8Path {
        path: path.to_path_buf(),
    })
}

fn check(job: &SlurmJob) -> Result<(), SlurmError> {
    if job.shards == 0 {
        return Err(SlurmError::NoShards);
    }
    if job.shard_argv.is_empty() {
        return Err(SlurmError::EmptyArgv { what: "shard" });
    }
    if job.collect_argv.is_empty() {
        return Err(SlurmError::EmptyArgv { what: "collect" });
    }
    if !job.out_dir.is_absolute() {
        return Err(SlurmError::RelativeOutDir {
            path: job.out_dir.clone(),
        });
    }
    Ok(())
}

/// The array's script: tasks `0-(N-1)`, each logging to `DIR/slurm/shard-%a.out` and
/// `.err`, each replaced by the shard's command and `--shard "$SLURM_ARRAY_TASK_ID/N"`.
pub fn array_script(job: &SlurmJob) -> Result<String, SlurmError> {
    check(job)?;
    let n = job.shards;
    Ok(format!(
        "#!/bin/bash\n\
         # Shard $SLURM_ARRAY_TASK_ID of {n} of the sweep in {dir}, written by mrl.\n\
         # Options on sbatch's command line override these.\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output={out}\n\
         #SBATCH --error={err}\n\
         exec {argv} --shard \"$SLURM_ARRAY_TASK_ID/{n}\"\n",
        dir = utf8(&job.out_dir)?,
        name = sbatch_value("job name", &job.name)?,
        last = n - 1,
        out = sbatch_output(job, "shard-%a.out")?,
        err = sbatch_output(job, "shard-%a.err")?,
        argv = shell_line(&job.shard_argv),
    ))
}

/// The collect job's script, logging to `DIR/slurm/collect.out` and `.err`.
pub fn collect_script(job: &SlurmJob) -> Result<String, SlurmError> {
    check(job)?;
    Ok(format!(
        "#!/bin/bash\n\
         # Collects the {n} shards of the sweep in {dir}, written by mrl.\n\
         # Options on sbatch's command line override these.\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --output={out}\n\
         #SBATCH --error={err}\n\
         exec {argv}\n",
        n = job.shards,
        dir = utf8(&job.out_dir)?,
        name = sbatch_value("job name", &format!("{}-collect", job.name))?,
        out = sbatch_output(job, "collect.out")?,
        err = sbatch_output(job, "collect.err")?,
        argv = shell_line(&job.collect_argv),
    ))
}

/// Writes `DIR/slurm/sweep.sbatch` and `DIR/slurm/collect.sbatch` (creating the folders) and
/// returns their paths, array's first.
pub fn write_scripts(job: &SlurmJob) -> Result<(PathBuf, PathBuf), SlurmError> {
    let array = array_script(job)?;
    let collect = collect_script(job)?;
    let dir = job.slurm_dir();
    std::fs::create_dir_all(&dir).map_err(|source| SlurmError::Write {
        path: dir.clone(),
        source,
    })?;
    let write = |path: PathBuf, text: &str| {
        std::fs::write(&path, text)
            .map(|()| path.clone())
            .map_err(|source| SlurmError::Write { path, source })
    };
    Ok((
        write(job.array_script_path(), &array)?,
        write(job.collect_script_path(), &collect)?,
    ))
}

/// Writes the scripts and submits the array, then the collect job with
/// `--dependency=afterany:ARRAY`.
///
/// `afterany`, not `afterok`: a shard exits non-zero when one of its runs failed, and under
/// `afterok` a single failed task leaves the collect job pending forever
/// (`DependencyNeverSatisfied`), so no report is written and `--wait` never returns. Under
/// `afterany` the collect job starts once every task has ended, however it ended
/// (completed, failed, cancelled, timed out, lost with its node); it therefore has to find
/// out itself which shards left no results and say so in its report and its exit status.
///
/// Both calls are `sbatch SBATCH_ARGS --parsable [--dependency=...] SCRIPT`, in the current
/// folder and environment (sbatch passes the environment on to the jobs).
pub fn submit(job: &SlurmJob) -> Result<Submitted, SlurmError> {
    let (array_script, collect_script) = write_scripts(job)?;
    let array_job_id = sbatch(&job.sbatch_args, None, &array_script)?;
    let dependency = format!("--dependency=afterany:{array_job_id}");
    let collect_job_id = sbatch(&job.sbatch_args, Some(&dependency), &collect_script).map_err(|source| {
        SlurmError::CollectNotSubmitted {
            array_job_id: array_job_id.clone(),
            source: Box::new(source),
        }
    })?;
    Ok(Submitted {
        array_job_id,
        collect_job_id,
        array_script,
        collect_script,
    })
}

/// `sbatch ARGS --parsable [DEPENDENCY] SCRIPT`, returning the job id.
fn sbatch(args: &[String], dependency: Option<&str>, script: &Path) -> Result<String, SlurmError> {
    let mut command = Command::new("sbatch");
    command.args(args).arg("--parsable");
    command.args(dependency);
    command.arg(script);
    let output = run("sbatch", &mut command)?;
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    parse_job_id(&stdout).ok_or(SlurmError::UnparsableJobId { stdout })
}

/// The job id of `sbatch --parsable`'s `ID` or `ID;CLUSTER` line.
fn parse_job_id(stdout: &str) -> Option<String> {
    let id = stdout.trim().split(';').next()?;
    (!id.is_empty() && id.bytes().all(|b| b.is_ascii_digit())).then(|| id.to_string())
}

/// Runs `command` (no standard input); its output when it exits 0.
fn run(program: &'static str, command: &mut Command) -> Result<Output, SlurmError> {
    let output = command
        .stdin(Stdio::null())
        .output()
        .map_err(|source| match source.kind() {
            io::ErrorKind::NotFound => SlurmError::CommandMissing { program },
            _ => SlurmError::Spawn { program, source },
        })?;
    if output.status.success() {
        Ok(output)
    } else {
        Err(SlurmError::CommandFailed {
            command: format!("{command:?}"),
            status: output.status.to_string(),
            stderr: String::from_utf8_lossy(&output.stderr).trim().to_string(),
        })
    }
}

/// One record of `scontrol show job -o`: a job, or some tasks of an array.
#[derive(Debug, Clone, PartialEq, Eq)]
struct JobRecord {
    state: String,
    reason: String,
    exit_code: i32,
    signal: i32,
}

impl JobRecord {
    fn ended(&self) -> bool {
        ENDED_STATES.contains(&self.state.as_str())
    }

    fn end(&self) -> JobEnd {
        JobEnd {
            state: self.state.clone(),
            exit_code: self.exit_code,
            signal: self.signal,
        }
    }
}

/// The value of `KEY=` in one `scontrol -o` record of space-separated `KEY=VALUE` words
/// (`JobName`, which may hold spaces, comes before the keys read here).
fn field<'a>(record: &'a str, key: &str) -> Option<&'a str> {
    record
        .split_whitespace()
        .find_map(|word| word.strip_prefix(key)?.strip_prefix('='))
}

/// The records of `scontrol show job -o ID`: one line for a job, one per task or range of
/// pending tasks for an array.
fn parse_job_records(job_id: &str, text: &str) -> Result<Vec<JobRecord>, SlurmError> {
    text.lines()
        .filter(|line| !line.trim().is_empty())
        .map(|line| {
            let state = field(line, "JobState").ok_or_else(|| SlurmError::UnparsableJobRecord {
                job_id: job_id.to_string(),
                record: line.to_string(),
            })?;
            let (exit_code, signal) = field(line, "ExitCode")
                .and_then(|code| code.split_once(':'))
                .and_then(|(code, signal)| Some((code.parse().ok()?, signal.parse().ok()?)))
                .unwrap_or((0, 0));
            Ok(JobRecord {
                state: state.to_string(),
                reason: field(line, "Reason").unwrap_or_default().to_string(),
                exit_code,
                signal,
            })
        })
        .collect()
}

/// How the job's records add up once all have ended: the first task that did not succeed,
/// else the first; `None` while any runs or pends.
fn job_end(records: &[JobRecord]) -> Option<JobEnd> {
    if records.is_empty() || !records.iter().all(JobRecord::ended) {
        return None;
    }
    let ends: Vec<JobEnd> = records.iter().map(JobRecord::end).collect();
    ends.iter().find(|end| !end.succeeded()).or(ends.first()).cloned()
}

/// `scontrol show job -o ID`'s records, `None` for a job the controller does not know.
fn query_job(job_id: &str) -> Result<Option<Vec<JobRecord>>, SlurmError> {
    let mut command = Command::new("scontrol");
    command.args(["show", "job", "-o", job_id]);
    match run("scontrol", &mut command) {
        Ok(output) => {
            let records = parse_job_records(job_id, &String::from_utf8_lossy(&output.stdout))?;
            Ok((!records.is_empty()).then_some(records))
        }
        Err(SlurmError::CommandFailed { stderr, .. }) if stderr.contains("Invalid job id") => Ok(None),
        Err(error) => Err(error),
    }
}

/// Waits until job `job_id` (a job, or all tasks of an array) has ended, asking
/// `scontrol show job` every `poll`, for at most `timeout` when given; returns how it ended
/// (for an array, its first task that did not succeed).
///
/// Polling rather than `sbatch --wait`: sbatch's wait sleeps 2 s, then 8, then 32 s between
/// its queries (a three-task array of `true` returned after 10 s on the loopback cluster), it
/// must be the call that submits the job, and it reports an exit code but not the state
/// (timeout, cancellation). Here the interval is the caller's, and any job id can be
/// followed. `poll` must stay well below the cluster's `MinJobAge` (300 s by default), after
/// which an ended job is forgotten ([`SlurmError::UnknownJob`]). Up to ten failed queries in a
/// row are retried, for a controller that restarts. A job pending on a dependency that can
/// never be met fails at once with [`SlurmError::DependencyNeverSatisfied`].
pub fn wait_for(job_id: &str, poll: Duration, timeout: Option<Duration>) -> Result<JobEnd, SlurmError> {
    let start = Instant::now();
    let mut failed_queries = 0;
    loop {
        let state = match query_job(job_id) {
            Ok(None) => {
                return Err(SlurmError::UnknownJob {
                    job_id: job_id.to_string(),
                });
            }
            Ok(Some(records)) => {
                failed_queries = 0;
                if let Some(end) = job_end(&records) {
                    return Ok(end);
                }
                if records.iter().any(|r| r.reason == "DependencyNeverSatisfied") {
                    return Err(SlurmError::DependencyNeverSatisfied {
                        job_id: job_id.to_string(),
                    });
                }
                records
                    .iter()
                    .find(|r| !r.ended())
                    .map_or_else(String::new, |r| r.state.clone())
            }
            Err(error @ SlurmError::CommandMissing { .. }) => return Err(error),
            Err(error) => {
                failed_queries += 1;
                if failed_queries > MAX_FAILED_QUERIES {
                    return Err(error);
                }
                String::from("unknown (scontrol failed)")
            }
        };
        let waited = start.elapsed();
        let mut sleep = poll;
        if let Some(timeout) = timeout {
            if waited >= timeout {
                return Err(SlurmError::WaitTimedOut {
                    job_id: job_id.to_string(),
                    state,
                    waited_s: waited.as_secs_f64(),
                });
            }
            sleep = sleep.min(timeout - waited);
        }
        std::thread::sleep(sleep);
    }
}

/// True when `sbatch` is on `PATH`. Whether a cluster answers is another question: even
/// `sbatch --version` fails without a configuration.
pub fn sbatch_available() -> bool {
    Command::new("sbatch")
        .arg("--version")
        .stdin(Stdio::null())
        .output()
        .is_ok()
}

/// The one rule of the tests that submit real jobs: the cluster when `sbatch` is installed
/// and `sinfo` shows a node that can run jobs; else `None`, after printing how to start the
/// loopback cluster, or [`SlurmError::ClusterRequired`] when `MRL_REQUIRE_SLURM=1` (as in
/// CI), so a missing cluster fails there rather than skipping.
///
/// Asked once per process: `sinfo` takes about 9 s to give up on a controller that is down.
pub fn cluster_for_tests() -> Result<Option<TestCluster>, SlurmError> {
    static ANSWER: OnceLock<Result<TestCluster, String>> = OnceLock::new();
    let why = match ANSWER.get_or_init(answering_cluster) {
        Ok(cluster) => return Ok(Some(cluster.clone())),
        Err(why) => why.clone(),
    };
    if std::env::var(REQUIRE_SLURM_VAR).is_ok_and(|v| v == "1") {
        return Err(SlurmError::ClusterRequired { why });
    }
    eprintln!("skipping a Slurm test: {why}. To run it: {START_TEST_CLUSTER}");
    Ok(None)
}

/// The cluster `sinfo` shows with a usable node, or why there is none.
fn answering_cluster() -> Result<TestCluster, String> {
    if !sbatch_available() {
        return Err("sbatch is not installed".to_string());
    }
    // Without either, sinfo would look the controller up in DNS (SRV records).
    if std::env::var_os("SLURM_CONF").is_none() && !Path::new("/etc/slurm/slurm.conf").exists() {
        return Err(
            "no Slurm configuration: SLURM_CONF is unset and /etc/slurm/slurm.conf missing".to_string(),
        );
    }
    let mut command = Command::new("sinfo");
    command.args(["-h", "-o", "%P %T %N"]);
    let output = run("sinfo", &mut command).map_err(|e| e.to_string())?;
    let sinfo = String::from_utf8_lossy(&output.stdout).trim().to_string();
    // Node states that take jobs; a trailing `*` marks a node that does not respond.
    let usable = ["idle", "mixed", "allocated", "completing"];
    let up = sinfo.lines().any(|line| {
        line.split_whitespace()
            .nth(1)
            .is_some_and(|state| usable.contains(&state))
    });
    if up {
        Ok(TestCluster { sinfo })
    } else {
        Err(format!("sinfo shows no node that takes jobs: {sinfo:?}"))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn job(out_dir: &str) -> SlurmJob {
        SlurmJob {
            out_dir: PathBuf::from(out_dir),
            shards: 4,
            sbatch_args: vec!["--partition=debug".to_string()],
            shard_argv: ["/opt/mrl bin/mrl", "sweep", "/data/it's.toml", "--out", out_dir]
                .map(String::from)
                .to_vec(),
            collect_argv: ["/opt/mrl bin/mrl", "sweep", "collect", out_dir]
                .map(String::from)
                .to_vec(),
            name: "mrl-sweep".to_string(),
        }
    }

    #[test]
    fn shell_quote_leaves_plain_words_and_single_quotes_the_rest() {
        assert_eq!(shell_quote("/usr/bin/mrl"), "/usr/bin/mrl");
        assert_eq!(shell_quote("--shard=1/4"), "--shard=1/4");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn shell_quoted_words_reach_the_program_unchanged() {
        let words = [
            "plain",
            "",
            "two words",
            "it's",
            "$HOME `id` \"q\" \\ *",
            "new\nline",
            "ü",
        ];
        let line = words.iter().map(|w| shell_quote(w)).collect::<Vec<_>>().join(" ");
        let out = Command::new("/bin/sh")
            .args(["-c", &format!("for w in {line}; do printf '%s\\0' \"$w\"; done")])
            .output()
            .unwrap();
        let printed: Vec<&str> = std::str::from_utf8(&out.stdout)
            .unwrap()
            .split_terminator('\0')
            .collect();
        assert_eq!(
            printed, words,
            "words through sh -c: {printed:?}, expected {words:?}"
        );
    }

    #[test]
    fn array_script_runs_tasks_zero_to_n_minus_one_with_their_shard() {
        let script = array_script(&job("/shared/sweep")).unwrap();
        let expected = "#!/bin/bash\n\
            # Shard $SLURM_ARRAY_TASK_ID of 4 of the sweep in /shared/sweep, written by mrl.\n\
            # Options on sbatch's command line override these.\n\
            #SBATCH --job-name=mrl-sweep\n\
            #SBATCH --array=0-3\n\
            #SBATCH --output=/shared/sweep/slurm/shard-%a.out\n\
            #SBATCH --error=/shared/sweep/slurm/shard-%a.err\n\
            exec '/opt/mrl bin/mrl' sweep '/data/it'\\''s.toml' --out /shared/sweep \
            --shard \"$SLURM_ARRAY_TASK_ID/4\"\n";
        assert_eq!(script, expected, "got\n{script}\nexpected\n{expected}");
    }

    #[test]
    fn collect_script_runs_the_collect_command_into_its_own_log() {
        let script = collect_script(&job("/shared/sweep")).unwrap();
        assert!(
            script.contains("#SBATCH --job-name=mrl-sweep-collect\n"),
            "{script}"
        );
        assert!(
            script.contains("#SBATCH --output=/shared/sweep/slurm/collect.out\n"),
            "{script}"
        );
        assert!(
            script.contains("#SBATCH --error=/shared/sweep/slurm/collect.err\n"),
            "{script}"
        );
        assert!(
            script.ends_with("\nexec '/opt/mrl bin/mrl' sweep collect /shared/sweep\n"),
            "{script}"
        );
        assert!(!script.contains("--array"), "{script}");
    }

    #[test]
    fn output_paths_with_spaces_are_double_quoted_and_percent_doubled() {
        let script = array_script(&job("/shared/100% it's")).unwrap();
        assert!(
            script.contains("#SBATCH --output=\"/shared/100%% it's/slurm/shard-%a.out\"\n"),
            "{script}"
        );
    }

    #[test]
    fn rejects_what_an_sbatch_line_cannot_carry() {
        let mut bad = job("/shared/sweep");
        bad.name = "two\nlines".to_string();
        assert!(matches!(
            array_script(&bad),
            Err(SlurmError::UnscriptableValue { .. })
        ));
        let bad = job("/shared/a\"quote");
        assert!(matches!(
            collect_script(&bad),
            Err(SlurmError::UnscriptableValue { .. })
        ));
        let bad = job("relative/dir");
        assert!(matches!(
            array_script(&bad),
            Err(SlurmError::RelativeOutDir { .. })
        ));
        let mut bad = job("/shared/sweep");
        bad.shards = 0;
        assert!(matches!(array_script(&bad), Err(SlurmError::NoShards)));
        let mut bad = job("/shared/sweep");
        bad.shard_argv.clear();
        assert!(matches!(
            array_script(&bad),
            Err(SlurmError::EmptyArgv { what: "shard" })
        ));
    }

    #[test]
    fn parses_sbatch_parsable_job_ids() {
        assert_eq!(parse_job_id("42\n").as_deref(), Some("42"));
        assert_eq!(parse_job_id("42;cluster\n").as_deref(), Some("42"));
        assert_eq!(parse_job_id("Submitted batch job 42\n"), None);
        assert_eq!(parse_job_id(""), None);
    }

    #[test]
    fn an_array_ends_with_its_first_failed_task() {
        // `scontrol show job -o` of a three-task array, shortened, one task failed.
        let text = "JobId=33 ArrayJobId=32 ArrayTaskId=2 JobName=wrap JobState=COMPLETED Reason=None ExitCode=0:0\n\
                    JobId=34 ArrayJobId=32 ArrayTaskId=1 JobName=wrap JobState=FAILED Reason=NonZeroExitCode ExitCode=3:0\n\
                    JobId=32 ArrayJobId=32 ArrayTaskId=0 JobName=wrap JobState=COMPLETED Reason=None ExitCode=0:0\n";
        let records = parse_job_records("32", text).unwrap();
        let end = job_end(&records).unwrap();
        assert_eq!(
            end,
            JobEnd {
                state: "FAILED".into(),
                exit_code: 3,
                signal: 0
            }
        );
        assert_eq!(end.exit_status(), 3);
    }

    #[test]
    fn an_array_with_pending_tasks_has_not_ended() {
        let text = "JobId=32 ArrayJobId=32 ArrayTaskId=0 JobState=COMPLETED Reason=None ExitCode=0:0\n\
                    JobId=32 ArrayJobId=32 ArrayTaskId=1-2 JobState=PENDING Reason=Resources ExitCode=0:0\n";
        assert_eq!(job_end(&parse_job_records("32", text).unwrap()), None);
    }

    #[test]
    fn a_signalled_job_exits_with_128_plus_the_signal() {
        let end = JobEnd {
            state: "CANCELLED".into(),
            exit_code: 0,
            signal: 15,
        };
        assert_eq!(end.exit_status(), 143);
        let end = JobEnd {
            state: "CANCELLED".into(),
            exit_code: 0,
            signal: 0,
        };
        assert_eq!(end.exit_status(), 1);
        let end = JobEnd {
            state: "COMPLETED".into(),
            exit_code: 0,
            signal: 0,
        };
        assert_eq!(end.exit_status(), 0);
    }

    #[test]
    fn a_record_without_a_state_is_an_error() {
        assert!(matches!(
            parse_job_records("7", "JobId=7 JobName=x\n"),
            Err(SlurmError::UnparsableJobRecord { .. })
        ));
    }
}
