//! Reading back what an engine wrote: its captures and logs, which may be gigabytes, are read
//! only at their end or as a stream of bounded lines, never whole. The runner
//! ([`super::process`]) writes the captures; the adapters and the status line read them here.

use std::ops::ControlFlow;
use std::path::Path;

/// The longest line [`each_line`] hands on: a longer one is cut there.
const MAX_LINE: usize = 4096;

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

#[cfg(test)]
mod tests {
    use super::*;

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
