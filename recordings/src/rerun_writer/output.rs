//! The stream's sinks: the `.rrd` file, a viewer's gRPC proxy, and the check that a viewer listens.

use std::path::Path;

use rerun::{RecordingStream, RecordingStreamBuilder};

use super::rr;
use crate::RecordingError;

/// A stream to an `.rrd` file and a viewer's gRPC proxy at once (`None`: the default URL).
pub(super) fn file_and_grpc(
    builder: RecordingStreamBuilder,
    path: &Path,
    url: Option<String>,
) -> Result<RecordingStream, RecordingError> {
    create_parent(path)?;
    let url = url.unwrap_or_else(default_viewer_url);
    let uri = viewer_reachable(&url)?;
    let rec = builder.buffered().map_err(rr)?;
    rec.set_sinks((file_sink(path)?, rerun::sink::GrpcSink::new(uri)));
    Ok(rec)
}

/// Where a viewer started with `rerun` listens.
pub(super) fn default_viewer_url() -> String {
    format!("rerun+http://127.0.0.1:{}/proxy", rerun::DEFAULT_SERVER_PORT)
}

/// How long [`viewer_reachable`] waits for a TCP connection to the viewer.
const VIEWER_CONNECT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// The viewer's proxy URI, once a TCP connection to it succeeded. Rerun's gRPC sink retries a
/// connection forever and holds 100 messages meanwhile; the 101st blocks the logging thread, so
/// a run streaming to a viewer that is not there would hang. Checked before the run instead.
pub(super) fn viewer_reachable(url: &str) -> Result<rerun::external::re_uri::ProxyUri, RecordingError> {
    use std::net::{TcpStream, ToSocketAddrs};
    let rerun::external::re_uri::RedapUri::Proxy(uri) =
        url.parse::<rerun::external::re_uri::RedapUri>().map_err(rr)?
    else {
        return Err(RecordingError::Rerun(format!("{url} is not a /proxy gRPC URL")));
    };
    let host = uri.origin.host.to_string();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let unreachable = |why: String| {
        RecordingError::Rerun(format!(
            "no Rerun viewer at {url} ({why}): start one with `rerun`, or use --spawn"
        ))
    };
    let addrs = (host, uri.origin.port)
        .to_socket_addrs()
        .map_err(|e| unreachable(e.to_string()))?;
    let mut last = "the host has no address".to_string();
    for addr in addrs {
        match TcpStream::connect_timeout(&addr, VIEWER_CONNECT_TIMEOUT) {
            Ok(_) => return Ok(uri),
            Err(e) => last = e.to_string(),
        }
    }
    Err(unreachable(last))
}

/// The `.rrd` file sink, without the footer's chunk manifest: Rerun's encoder keeps every chunk's
/// metadata in memory until the footer is written, which grew a run's memory by about 80 MB per
/// simulated hour. The file is valid RRD without it (the viewer and `rerun rrd verify` read it);
/// `rerun rrd optimize` adds a manifest afterwards.
pub(super) fn file_sink(path: &Path) -> Result<rerun::sink::FileSink, RecordingError> {
    rerun::sink::FileSink::with_options(path, rerun::sink::FileSinkOptions { write_footer: false })
        .map_err(rr)
}

pub(super) fn create_parent(path: &Path) -> Result<(), RecordingError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
    }
    Ok(())
}
