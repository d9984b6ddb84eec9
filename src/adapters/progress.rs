//! What a person at a terminal sees while an external engine runs: which engine and case, the
//! time since it started and, where the engine's output shows it, the step it has reached. An
//! engine run takes seconds to an hour and writes nothing crossdem passes on until it ends.
//!
//! One line on stderr, redrawn in place about once a second, erased when the run ends (or by a
//! signal's cleanup, [`crate::lifecycle::draw_status`]). Nothing at all is written when stderr
//! is not a terminal: test output and CI logs stay free of carriage returns.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How often the line is redrawn; also how long a run goes before the line first appears (a
/// shorter run needs none, and no flicker).
pub const EVERY: Duration = Duration::from_secs(1);

/// How much of the end of the engine's screen capture is read for the step it reached: a few
/// thermo rows of the widest deck.
const SCREEN_TAIL: u64 = 16 * 1024;

/// What to show for one engine run.
#[derive(Debug, Clone)]
pub struct Watch {
    /// The engine and the case, `liggghts stack9`.
    pub label: String,
    /// The steps the scene plans.
    pub steps: u64,
    /// The plan is an upper bound: a staged scene ends when its last stage does.
    pub at_most: bool,
    /// A capture of the engine's screen whose rows start with the step (LIGGGHTS' thermo
    /// output, line-buffered); `None` where the engine keeps its rows until the end (YADE's
    /// recorder writes its file when the run is over).
    pub screen: Option<PathBuf>,
}

/// `m:ss` under an hour, `h:mm:ss` from one on.
pub fn elapsed_text(d: Duration) -> String {
    let s = d.as_secs();
    let (h, m, s) = (s / 3600, s / 60 % 60, s % 60);
    if h > 0 {
        format!("{h}:{m:02}:{s:02}")
    } else {
        format!("{m}:{s:02}")
    }
}

/// The status line: `liggghts stack9: step 12000/50000 (24%), 0:07 elapsed`, or without a step
/// `yade stack9: running, 0:07 elapsed`.
pub fn status_text(w: &Watch, elapsed: Duration, reached: Option<u64>) -> String {
    let time = elapsed_text(elapsed);
    match reached {
        Some(step) if w.steps > 0 => {
            let bound = if w.at_most { " at most" } else { "" };
            let pct = (100 * step.min(w.steps)) / w.steps;
            format!(
                "{}: step {step}/{}{bound} ({pct}%), {time} elapsed",
                w.label, w.steps
            )
        }
        _ => format!("{}: running, {time} elapsed", w.label),
    }
}

/// The step of the last whole thermo row in the tail of `screen`: the last complete line whose
/// fields are all numbers, at least two, the first a whole one (`9 atoms` and the run's
/// closing statistics are not rows).
pub fn last_step(screen: &Path) -> Option<u64> {
    let (buf, _) = super::capture::tail_bytes(screen, SCREEN_TAIL)?;
    // What follows the last newline is a row still being written.
    let whole = &buf[..buf.iter().rposition(|&b| b == b'\n')?];
    String::from_utf8_lossy(whole)
        .lines()
        .rev()
        .find_map(row_step)
}

fn row_step(line: &str) -> Option<u64> {
    let mut fields = line.split_whitespace();
    let step = fields.next()?.parse::<u64>().ok()?;
    let mut rest = 0;
    for f in fields {
        f.parse::<f64>().ok()?;
        rest += 1;
    }
    (rest > 0).then_some(step)
}

/// The line of one run, drawn while it is waited for.
pub struct Ticker {
    watch: Option<Watch>,
    /// The terminal's width in columns.
    width: usize,
    /// When the line is next due, counted from the run's start.
    next: Duration,
    drawn: bool,
}

impl Ticker {
    /// A ticker that draws only with a watch and a terminal, `terminal` its width (`None` when
    /// stderr is not one: the caller asks, so that a test can say).
    pub fn new(watch: Option<Watch>, terminal: Option<usize>) -> Ticker {
        Ticker {
            watch: watch.filter(|_| terminal.is_some()),
            width: terminal.unwrap_or(80),
            next: EVERY,
            drawn: false,
        }
    }

    /// A ticker for stderr as it is.
    pub fn on_stderr(watch: Option<Watch>) -> Ticker {
        use std::io::IsTerminal;
        Ticker::new(watch, std::io::stderr().is_terminal().then(terminal_width))
    }

    /// Redraws the line on `out` when it is due; a no-op between times and without a watch,
    /// so the wait loop can call it at every turn.
    pub fn tick(&mut self, elapsed: Duration, out: &mut impl Write) {
        let Some(w) = &self.watch else {
            return;
        };
        if elapsed < self.next {
            return;
        }
        self.next = elapsed + EVERY;
        let reached = w.screen.as_deref().and_then(last_step);
        let text = fit(&status_text(w, elapsed, reached), self.width);
        crate::lifecycle::draw_status(|| {
            let _ = write!(out, "\r\x1b[2K{text}");
            let _ = out.flush();
            true
        });
        self.drawn = true;
    }

    /// Erases the line if it was drawn: the run is over, what follows starts on a clean line.
    pub fn finish(&mut self, out: &mut impl Write) {
        if std::mem::take(&mut self.drawn) {
            crate::lifecycle::draw_status(|| {
                let _ = write!(out, "\r\x1b[2K");
                let _ = out.flush();
                false
            });
        }
    }
}

/// The text cut to one column less than the terminal is wide: a line that wraps cannot be
/// redrawn in place.
fn fit(text: &str, width: usize) -> String {
    text.chars().take(width.saturating_sub(1)).collect()
}

/// The width of the terminal on stderr; 80 when it cannot be told.
fn terminal_width() -> usize {
    // SAFETY: TIOCGWINSZ writes one winsize into the struct given; fd 2 is only queried.
    let mut ws: libc::winsize = unsafe { std::mem::zeroed() };
    let ok = unsafe { libc::ioctl(2, libc::TIOCGWINSZ, &mut ws) } == 0;
    if ok && ws.ws_col > 0 {
        ws.ws_col as usize
    } else {
        80
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watch(screen: Option<PathBuf>) -> Watch {
        Watch {
            label: "liggghts stack9".into(),
            steps: 50_000,
            at_most: false,
            screen,
        }
    }

    #[test]
    fn the_line_names_the_run_its_step_and_its_time() {
        assert_eq!(elapsed_text(Duration::from_millis(7_900)), "0:07");
        assert_eq!(elapsed_text(Duration::from_secs(3599)), "59:59");
        assert_eq!(elapsed_text(Duration::from_secs(3600 + 62)), "1:01:02");
        let w = watch(None);
        assert_eq!(
            status_text(&w, Duration::from_secs(7), Some(12_000)),
            "liggghts stack9: step 12000/50000 (24%), 0:07 elapsed"
        );
        assert_eq!(
            status_text(&w, Duration::from_secs(65), None),
            "liggghts stack9: running, 1:05 elapsed"
        );
        let staged = Watch { at_most: true, ..w };
        assert_eq!(
            status_text(&staged, Duration::ZERO, Some(60_000)),
            "liggghts stack9: step 60000/50000 at most (100%), 0:00 elapsed"
        );
        assert_eq!(fit("abcdefghijklmnopqrstuvwxyz", 80).len(), 26);
        assert_eq!(fit(&"x".repeat(200), 80).len(), 79);
    }

    #[test]
    fn the_step_is_the_last_whole_thermo_row() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("stdout.txt");
        assert_eq!(last_step(&p), None);
        let head = "LIGGGHTS (Version 3.8.0)\n  9 atoms\n  1 by 1 by 1 MPI processor grid\n    \
                    Step             t1\n";
        std::fs::write(&p, head).unwrap();
        assert_eq!(last_step(&p), None, "the set-up's lines are not rows");
        std::fs::write(
            &p,
            format!("{head}       0 8.5 0\n     100 8.49 -1e-3\n     2"),
        )
        .unwrap();
        assert_eq!(last_step(&p), Some(100), "a row being written is not read");
        std::fs::write(
            &p,
            format!("{head}     100 8.49 -1e-3\nLoop time of 0.5 on 1 procs\n"),
        )
        .unwrap();
        assert_eq!(last_step(&p), Some(100));
    }

    #[test]
    fn nothing_is_drawn_off_a_terminal_and_the_line_is_erased_at_the_end() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("stdout.txt");
        std::fs::write(&p, "     300 1 2\n").unwrap();
        let mut out = Vec::new();
        let mut off = Ticker::new(Some(watch(Some(p.clone()))), None);
        for s in 0..5 {
            off.tick(Duration::from_secs(s), &mut out);
        }
        off.finish(&mut out);
        assert!(out.is_empty(), "{:?}", String::from_utf8_lossy(&out));

        let mut on = Ticker::new(Some(watch(Some(p))), Some(80));
        on.tick(Duration::from_millis(500), &mut out);
        assert!(out.is_empty(), "a run under a second shows nothing");
        on.tick(Duration::from_millis(1000), &mut out);
        on.tick(Duration::from_millis(1500), &mut out);
        on.tick(Duration::from_millis(2100), &mut out);
        on.finish(&mut out);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(
            text,
            "\r\x1b[2Kliggghts stack9: step 300/50000 (0%), 0:01 elapsed\
             \r\x1b[2Kliggghts stack9: step 300/50000 (0%), 0:02 elapsed\
             \r\x1b[2K"
        );
    }
}
