//! A sweep's job array and collect job on a real Slurm cluster (`.ci/slurm.sh start`): every
//! task runs with its own shard index, the collect job starts after all of them, also when one
//! failed, and waiting reports how a job ended. Skipped without a cluster, unless
//! `MRL_REQUIRE_SLURM=1`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use sim::sweep::slurm::{self, JobEnd, SlurmJob};

/// Between two `scontrol` queries.
const POLL: Duration = Duration::from_millis(200);
/// A trivial job ends about 1 s after its submission on the loopback cluster.
const TIMEOUT: Duration = Duration::from_secs(120);

/// A new empty folder whose name needs quoting in a shell and escaping in `#SBATCH` lines.
fn out_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let dir = std::env::temp_dir()
        .join(format!("mrl_slurm_{name}_{}_{nanos}", std::process::id()))
        .join("sweep 100% it's");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sh(script: &str, name: &str, dir: &Path) -> Vec<String> {
    let dir = dir.to_str().unwrap();
    ["/bin/sh", "-c", script, name, dir].map(String::from).to_vec()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_task_runs_its_own_shard_and_collect_runs_after_all_even_when_one_failed() {
    let Some(_cluster) = slurm::cluster_for_tests().unwrap() else {
        return;
    };
    let dir = out_dir("shards");
    // Task i writes "i ARG" to shard-i.txt, where ARG follows the appended `--shard`; task 1
    // then fails, as a shard with a failed run does.
    let shard = r#"[ "$2" = --shard ] || exit 64
printf '%s %s\n' "$SLURM_ARRAY_TASK_ID" "$3" > "$1/shard-$SLURM_ARRAY_TASK_ID.txt"
[ "$SLURM_ARRAY_TASK_ID" != 1 ] || exit 3"#;
    // What the shards had written when the collect job started.
    let collect = r#"cat "$1"/shard-*.txt > "$1/collected.txt""#;
    let job = SlurmJob {
        out_dir: dir.clone(),
        shards: 3,
        sbatch_args: vec!["--partition=debug".into(), "--time=5".into()],
        shard_argv: sh(shard, "shard", &dir),
        collect_argv: sh(collect, "collect", &dir),
        name: "mrl test sweep".into(),
    };
    let submitted = slurm::submit(&job).unwrap();

    let collect_end = slurm::wait_for(&submitted.collect_job_id, POLL, Some(TIMEOUT)).unwrap();
    let collect_log = dir.join("slurm/collect.err");
    assert!(
        collect_end.succeeded(),
        "collect job ended {collect_end:?}, expected COMPLETED 0; its stderr: {}",
        read(&collect_log)
    );
    let collected = read(&dir.join("collected.txt"));
    assert_eq!(
        collected, "0 0/3\n1 1/3\n2 2/3\n",
        "shard files seen by the collect job: {collected:?}, expected one per task with its own index"
    );
    let array_end = slurm::wait_for(&submitted.array_job_id, POLL, Some(TIMEOUT)).unwrap();
    let expected = JobEnd {
        state: "FAILED".into(),
        exit_code: 3,
        signal: 0,
    };
    assert_eq!(
        array_end, expected,
        "the array ended {array_end:?}, expected task 1's {expected:?}"
    );
    for i in 0..3 {
        let log = dir.join(format!("slurm/shard-{i}.out"));
        assert!(log.is_file(), "no Slurm log {}", log.display());
    }
    assert_eq!(submitted.array_script, dir.join("slurm/sweep.sbatch"));
    assert_eq!(submitted.collect_script, dir.join("slurm/collect.sbatch"));
}

#[test]
fn waiting_reports_the_exit_code_of_a_failed_collect_job() {
    let Some(_cluster) = slurm::cluster_for_tests().unwrap() else {
        return;
    };
    let dir = out_dir("collect_fails");
    let job = SlurmJob {
        out_dir: dir.clone(),
        shards: 1,
        sbatch_args: Vec::new(),
        shard_argv: sh("exit 0", "shard", &dir),
        collect_argv: sh("exit 7", "collect", &dir),
        name: "mrl-test-collect-fails".into(),
    };
    let submitted = slurm::submit(&job).unwrap();
    let end = slurm::wait_for(&submitted.collect_job_id, POLL, Some(TIMEOUT)).unwrap();
    assert_eq!(
        (end.state.as_str(), end.exit_code, end.exit_status()),
        ("FAILED", 7, 7),
        "collect job ended {end:?}, expected FAILED with exit code 7"
    );
}

#[test]
fn an_unknown_job_is_an_error_not_a_wait() {
    let Some(_cluster) = slurm::cluster_for_tests().unwrap() else {
        return;
    };
    let result = slurm::wait_for("999999999", POLL, Some(TIMEOUT));
    assert!(
        matches!(result, Err(slurm::SlurmError::UnknownJob { .. })),
        "waiting for a job never submitted: {result:?}, expected UnknownJob"
    );
}
