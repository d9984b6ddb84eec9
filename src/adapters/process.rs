//! Running an external engine: a child process in its own process group, in a work directory,
//! with stdout and stderr captured to files and a wall-clock timeout. However the run ends
//! (success, failure, timeout), what the engine started dies with it: its group, its
//! descendants and whatever works in its directory ([`crate::lifecycle::EngineGuard`]; Open
//! MPI starts each rank in a process group of its own). Only the tail of each capture is read
//! back: an engine may write gigabytes.

use std::ops::ControlFlow;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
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

/// The longest line [`first_line_starting`] keeps.
const MAX_LINE: usize = 4096;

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

/// The last `max` bytes of a file (at most), and how many bytes came before them; `None`
/// when it cannot be read. An engine's capture may be gigabytes: only its end is read.
pub fn tail_bytes(p: &Path, max: u64) -> Option<(Vec<u8>, u64)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(p).ok()?;
    let len = f.metadata().ok()?.len();
    let skip = len.saturating_sub(max);
    let mut buf = Vec::new();
    f.seek(SeekFrom::Start(skip)).ok()?;
    f.take(max).read_to_end(&mut buf).ok()?;
    Some((buf, skip))
}

/// The last `max` bytes of a file from its last full line on, lossily decoded, with a first
/// line saying how much came before.
pub fn read_tail(p: &Path, max: u64) -> String {
    let Some((buf, skip)) = tail_bytes(p, max) else {
        return String::new();
    };
    if skip == 0 {
        return String::from_utf8_lossy(&buf).into_owned();
    }
    // Start at a line boundary (when there is one) so that the first line shown is whole.
    let from = buf.iter().position(|&b| b == b'\n').map_or(0, |i| i + 1);
    format!(
        "[{} earlier bytes of {} not kept]\n{}",
        skip + from as u64,
        p.file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        String::from_utf8_lossy(&buf[from..])
    )
}

/// The first `max` bytes of a file, lossily decoded.
pub fn read_head(p: &Path, max: u64) -> String {
    use std::io::Read;
    let mut buf = Vec::new();
    match std::fs::File::open(p).map(|f| f.take(max).read_to_end(&mut buf)) {
        Ok(Ok(_)) => String::from_utf8_lossy(&buf).into_owned(),
        _ => String::new(),
    }
}

/// Calls `f` on every line of a file, trimmed and lossily decoded, read as a stream: a log
/// of any size is scanned in constant memory, a line being cut at [`MAX_LINE`] bytes (a line
/// without end costs no memory). `f` stops the scan by returning `Break`. A read error ends
/// it too, after the lines before it.
fn each_line(p: &Path, mut f: impl FnMut(&str) -> ControlFlow<()>) {
    use std::io::{BufRead, BufReader};
    let Ok(file) = std::fs::File::open(p) else {
        return;
    };
    let mut r = BufReader::with_capacity(64 * 1024, file);
    let mut line: Vec<u8> = Vec::new();
    let mut call = |line: &[u8]| f(String::from_utf8_lossy(line).trim());
    loop {
        let chunk = match r.fill_buf() {
            Ok([]) => {
                let _ = call(&line);
                return;
            }
            Ok(c) => c,
            Err(_) => return,
        };
        let (used, end) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, Some(i)),
            None => (chunk.len(), None),
        };
        let part = &chunk[..end.unwrap_or(used)];
        let room = MAX_LINE.saturating_sub(line.len());
        line.extend_from_slice(&part[..part.len().min(room)]);
        r.consume(used);
        if end.is_some() {
            if call(&line).is_break() {
                return;
            }
            line.clear();
        }
    }
}

/// The first line of a file that starts with `prefix` once trimmed (see [`each_line`]).
pub fn first_line_starting(p: &Path, prefix: &str) -> Option<String> {
    let mut found = None;
    each_line(p, |t| {
        if t.starts_with(prefix) {
            found = Some(t.to_string());
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    found
}

/// Every line of a file that starts with `prefix` once trimmed, in order (see [`each_line`]).
pub fn lines_starting(p: &Path, prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    each_line(p, |t| {
        if t.starts_with(prefix) {
            found.push(t.to_string());
        }
        ControlFlow::Continue(())
    });
    found
}

/// The last `n` lines of a file that start with one of `prefixes` (see [`each_line`]).
pub fn last_lines_starting(p: &Path, prefixes: &[&str], n: usize) -> Vec<String> {
    let mut kept: std::collections::VecDeque<String> = std::collections::VecDeque::new();
    each_line(p, |t| {
        if prefixes.iter().any(|p| t.starts_with(p)) {
            kept.push_back(t.to_string());
            if kept.len() > n {
                kept.pop_front();
            }
        }
        ControlFlow::Continue(())
    });
    kept.into()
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
    // empty `/tmp/yade-XXXXXX` is a fixed template in libyade, removed only by
    // `O.exitNoBacktrace()`, which the generated scripts do not call.)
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
    let stdout = read_tail(&out_path, TAIL_BYTES);
    let stderr = read_tail(&err_path, TAIL_BYTES);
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

    #[test]
    fn only_the_tail_of_a_big_capture_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("stderr.txt");
        let mut text = String::new();
        for i in 0..100_000 {
            text.push_str(&format!("line {i}\n"));
        }
        std::fs::write(&p, &text).unwrap();
        let t = read_tail(&p, 1000);
        assert!(t.len() < 1100, "{}", t.len());
        assert!(t.starts_with('[') && t.contains("earlier bytes of stderr.txt not kept"));
        assert!(t.ends_with("line 99999\n"));
        // The first line kept is a whole one.
        let first = t.lines().nth(1).unwrap();
        assert!(first.starts_with("line "), "{first}");
        assert_eq!(read_tail(&dir.path().join("none"), 10), "");
        std::fs::write(&p, "short\n").unwrap();
        assert_eq!(read_tail(&p, 1000), "short\n");
    }

    #[test]
    fn the_first_error_line_is_found_in_a_stream() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("log.lammps");
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        use std::io::Write;
        // A line longer than the buffer, then noise, then the error, then another.
        f.write_all(&vec![b'x'; 200_000]).unwrap();
        f.write_all(b"\nthermo 1 2\n").unwrap();
        f.write_all(b"  ERROR: Lost atoms (\xff./src/thermo.cpp:100)\nERROR: second\n")
            .unwrap();
        drop(f);
        let e = first_line_starting(&p, "ERROR").unwrap();
        assert!(e.starts_with("ERROR: Lost atoms"), "{e}");
        std::fs::write(&p, "no error\nERROR at the end").unwrap();
        assert_eq!(
            first_line_starting(&p, "ERROR").as_deref(),
            Some("ERROR at the end")
        );
        std::fs::write(&p, "fine\n").unwrap();
        assert_eq!(first_line_starting(&p, "ERROR"), None);
    }
}
