//! What the command-line benches share: running `adaptid identify` on a log
//! and the median of timings.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// A bench's error: any failure ends the bench with its message.
pub type Fault = Box<dyn std::error::Error>;

/// `adaptid identify` on a log with a config; returns its final θ̂ from summary.json.
pub fn command(bin: &Path, data: &Path, config: &Path, out: &Path) -> Result<Vec<f64>, Fault> {
    let status = Command::new(bin)
        .arg("identify")
        .arg(data)
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .status()?;
    if !status.success() {
        return Err(format!("adaptid identify exited with {status}").into());
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json"))?)?;
    let theta = summary["theta_hat_final"]
        .as_array()
        .ok_or("summary.json has no theta_hat_final")?
        .iter()
        .map(|v| v.as_f64().ok_or("a non-numeric θ̂ entry"))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(theta)
}

/// The median of timings.
pub fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}
