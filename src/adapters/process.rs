//! Running an external engine: a child process in its own process group, in a work directory,
//! with stdout and stderr captured to files and a wall-clock timeout. However the run ends
//! (success, failure, timeout), what the engine started dies with it: its group, its
//! descendants and whatever works in its directory ([`crate::lifecycle::EngineGuard`]; Open
//! MPI starts each rank in a process group of its own). Only the tail of each capture is read
//! back: an engine may write gigabytes.

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How many trailing lines of stderr an error shows.
pub const TAIL_LINES: usize = 20;

/// How much of the end of each capture file is read back.
pub const TAIL_BYTES: u64 = 64 * 1024;

/// The capture of the engine's stdout in its work directory.
pub const STDOUT_FILE: &str = "stdout.txt";

/// The engine's temporary directory (its `TMPDIR`), inside its work directory.
pub const ENGINE_TMP: &str = "tmp";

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

/// Runs the invocation to completion or timeout.
pub fn run(inv: &Invocation) -> Result<Finished, Failed> {
    run_watched(inv, None)
}

/// [`run`], with `watch`'s status line redrawn on stderr while it waits (on a terminal only,
/// see [`crate::adapters::progress`]) and erased before it returns, however the run ended.
pub fn run_watched(
    inv: &Invocation,
    watch: Option<crate::adapters::progress::Watch>,
) -> Result<Finished, Failed> {
    let out_path = inv.dir.join(STDOUT_FILE);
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
    // The engine's own temporary files go into its work directory, which the lifecycle
    // removes however the run ends. Left to themselves they stay for good: every LIGGGHTS run
    // without mpirun leaves an Open MPI session directory (about 1 MB, `/tmp/ompi.<host>.<uid>/
    // pid.N`); 5.3 GB had piled up after a few days of CI. Measured with Open MPI 4.1.4 and
    // PMIx 4.2: one process and `mpirun -np 2` run with a `TMPDIR` 208 bytes long, so a
    // socket path's length limit is not in the way. (YADE 2023.02a ignores `TMPDIR`: its
    // empty `/tmp/yade-XXXXXX` is a fixed template in libyade; its adapter's launcher removes
    // it, `yade::LAUNCHER`.)
    let tmp = inv.dir.join(ENGINE_TMP);
    std::fs::create_dir_all(&tmp).map_err(|e| Failed {
        failure: Failure::Missing(format!("cannot create {}: {e}", tmp.display())),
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
        .process_group(0)
        .env("TMPDIR", &tmp);
    for (k, v) in &inv.env {
        cmd.env(k, v);
    }
    // No handler sees a SIGKILL of crossdem: the kernel then kills the engine itself (what
    // the engine started is swept by the next run, see `lifecycle`). The death signal follows
    // the spawning thread, which here is the main thread or a pool thread that lives as long.
    let parent = std::process::id() as i32;
    // SAFETY: the closure runs between fork and exec and makes only async-signal-safe calls.
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL, 0, 0, 0);
            if libc::getppid() != parent {
                // crossdem died before the death signal was armed.
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let (mut child, engine) = crate::lifecycle::spawn(&mut cmd, &inv.dir).map_err(|e| Failed {
        failure: Failure::Missing(format!("cannot start {}: {e}", inv.program.display())),
        stdout: String::new(),
        stderr: String::new(),
    })?;
    let mut ticker = crate::adapters::progress::Ticker::on_stderr(watch);
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Ok(s),
            Ok(None) => {}
            Err(e) => break Err(Failure::Crashed(format!("waiting failed: {e}"))),
        }
        if start.elapsed() > inv.timeout {
            engine.kill();
            let _ = child.wait();
            break Err(Failure::TimedOut(inv.timeout));
        }
        ticker.tick(start.elapsed(), &mut std::io::stderr());
        std::thread::sleep(Duration::from_millis(5));
    };
    ticker.finish(&mut std::io::stderr());
    // Also after a success: an MPI rank or a grandchild may outlive the process waited for.
    engine.finish();
    let wall = start.elapsed();
    let stdout = super::capture::read_tail(&out_path, TAIL_BYTES);
    let stderr = super::capture::read_tail(&err_path, TAIL_BYTES);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_engine_keeps_its_temporary_files_in_its_work_directory() {
        let dir = tempfile::tempdir().unwrap();
        let inv = Invocation {
            program: "/bin/sh".into(),
            args: vec!["-c".into(), "mktemp -d".into()],
            env: vec![],
            dir: dir.path().to_path_buf(),
            timeout: Duration::from_secs(20),
        };
        let done = run(&inv).unwrap();
        let made = std::path::PathBuf::from(done.stdout.trim());
        assert!(made.starts_with(dir.path().join(ENGINE_TMP)), "{made:?}");
        assert!(made.is_dir());
    }
}
