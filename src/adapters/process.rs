//! Running an external engine: a child process in its own process group, in a work directory,
//! with stdout and stderr captured to files and a wall-clock timeout that kills the whole group.
//! (Open MPI starts each rank in a process group of its own, so the group kill does not reach
//! them: the LIGGGHTS adapter kills leftover ranks by their working directory.)

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How many trailing lines of stderr an error shows.
pub const TAIL_LINES: usize = 20;

#[derive(Debug, Clone)]
pub struct Invocation {
    pub program: PathBuf,
    pub args: Vec<String>,
    pub env: Vec<(String, String)>,
    pub dir: PathBuf,
    pub timeout: Duration,
}

impl Invocation {
    /// The command as a person would type it (for meta.json and error messages).
    pub fn display(&self) -> String {
        let mut parts: Vec<String> = self.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        parts.push(self.program.display().to_string());
        parts.extend(self.args.iter().cloned());
        parts.join(" ")
    }
}

#[derive(Debug, Clone)]
pub struct Finished {
    pub stdout: String,
    pub stderr: String,
    pub wall: Duration,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// The program could not be started (missing, not executable).
    Missing(String),
    /// It exited with a non-zero status or was killed by a signal.
    Crashed(String),
    /// It ran past the timeout and was killed.
    TimedOut(Duration),
}

#[derive(Debug, Clone)]
pub struct Failed {
    pub failure: Failure,
    pub stdout: String,
    pub stderr: String,
}

pub fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

fn read_lossy(p: &Path) -> String {
    std::fs::read(p)
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default()
}

/// Runs the invocation to completion or timeout.
pub fn run(inv: &Invocation) -> Result<Finished, Failed> {
    let out_path = inv.dir.join("stdout.txt");
    let err_path = inv.dir.join("stderr.txt");
    let files =
        std::fs::File::create(&out_path).and_then(|o| Ok((o, std::fs::File::create(&err_path)?)));
    let (out, err) = files.map_err(|e| Failed {
        failure: Failure::Missing(format!(
            "cannot create capture files in {}: {e}",
            inv.dir.display()
        )),
        stdout: String::new(),
        stderr: String::new(),
    })?;
    let start = Instant::now();
    let mut cmd = Command::new(&inv.program);
    cmd.args(&inv.args)
        .current_dir(&inv.dir)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .process_group(0);
    for (k, v) in &inv.env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().map_err(|e| Failed {
        failure: Failure::Missing(format!("cannot start {}: {e}", inv.program.display())),
        stdout: String::new(),
        stderr: String::new(),
    })?;
    let pgid = child.id() as i32;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Ok(s),
            Ok(None) => {}
            Err(e) => break Err(Failure::Crashed(format!("waiting failed: {e}"))),
        }
        if start.elapsed() > inv.timeout {
            // SAFETY: kill(2) on our own child's process group; no memory is touched.
            unsafe {
                libc::kill(-pgid, libc::SIGKILL);
            }
            let _ = child.wait();
            break Err(Failure::TimedOut(inv.timeout));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let wall = start.elapsed();
    let stdout = read_lossy(&out_path);
    let stderr = read_lossy(&err_path);
    match status {
        Ok(s) if s.success() => Ok(Finished {
            stdout,
            stderr,
            wall,
        }),
        Ok(s) => Err(Failed {
            failure: Failure::Crashed(match s.code() {
                Some(c) => format!("exit status {c}"),
                None => {
                    use std::os::unix::process::ExitStatusExt;
                    format!("killed by signal {}", s.signal().unwrap_or(0))
                }
            }),
            stdout,
            stderr,
        }),
        Err(failure) => Err(Failed {
            failure,
            stdout,
            stderr,
        }),
    }
}

/// The sha256 of some bytes, as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let d = sha2::Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}
