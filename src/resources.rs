//! What a run will cost before it starts: memory (spheres, contacts, the trace rows held in
//! memory) and disk (the trace file), estimated from the scene alone and held against limits the
//! user can raise (`--max-memory`, `--max-disk`). A scene that would exhaust the machine is
//! refused at `check` with the estimate and the knob that lowers it, instead of aborting hours in
//! (or at once: a 1e9-sphere grid used to SIGABRT on allocation).
//!
//! The per-item costs were measured on this build (`/usr/bin/time -f %M` of `crossdem run`):
//! 1e6 grid spheres without contacts peak at 363 MB (≈ 360 B each: positions, velocities, spins,
//! forces, torques, masses, radii, the cell list and the scene's own record; 378 MB since the
//! core keeps its own sphere order, whose permutation it holds both ways); 64,000 explicit
//! spheres with 187,200 contacts (tangential and rolling slots on) at 313 MB against 161 MB
//! without contacts, ≈ 810 B per contact (its history, mixed parameters, the neighbour list and
//! the per-step response). Those figures, rounded up, are the constants below.

use std::fmt;

/// Bytes per sphere (measured ≈ 380).
pub const BYTES_PER_SPHERE: u64 = 400;
/// Bytes per contact with every slot (measured ≈ 810).
pub const BYTES_PER_CONTACT: u64 = 850;
/// Contacts per sphere the estimate allows for: 6, i.e. a mean coordination of 12, the densest
/// packing of equal spheres. Random dense packings reach about 6 (3 per sphere); a polydisperse
/// packing can exceed 12 around its largest spheres, which this does not cover.
pub const CONTACTS_PER_SPHERE: u64 = 6;
/// Bytes per trace value held in memory (an f64).
pub const BYTES_PER_VALUE: u64 = 8;
/// Bytes per trace value on disk, an upper bound: the longest shortest-round-trip f64
/// (`-1.2345678901234567e-308`, 24 characters) and its separator.
pub const BYTES_PER_CELL: u64 = 25;

/// Default memory limit: 4 GB, a sixth of this 24 GiB machine, so that `verify`'s parallel
/// cases and the engines beside them stay in RAM.
pub const DEFAULT_MAX_MEMORY: u64 = 4_000_000_000;
/// Default limit of one trace file: 16 GB.
pub const DEFAULT_MAX_DISK: u64 = 16_000_000_000;
/// A trace larger than this gets a note at `check` and `run` (the run goes on).
pub const NOTE_DISK: u64 = 1_000_000_000;

/// Limits a run is held to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    pub memory: u64,
    pub disk: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            memory: DEFAULT_MAX_MEMORY,
            disk: DEFAULT_MAX_DISK,
        }
    }
}

/// A byte count for people: 1.2 GB, 350 MB, 12 kB (decimal units, three digits).
pub struct Bytes(pub f64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = self.0;
        for (unit, scale) in [("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)] {
            if b >= scale {
                return write!(f, "{:.3} {unit}", b / scale);
            }
        }
        write!(f, "{b:.0} B")
    }
}

/// A limit as given on the command line: `4G`, `512M`, `2.5GB`, `1e9` (bytes), `16GiB`.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    // The unit is the trailing run of letters (`1e9` has none: its `e` is followed by digits).
    let num = t.trim_end_matches(|c: char| c.is_ascii_alphabetic());
    let unit = &t[num.len()..];
    let x: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a size (e.g. 4G, 512M, 2.5GB, 1e9)"))?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024f64.powi(2),
        "gib" => 1024f64.powi(3),
        "tib" => 1024f64.powi(4),
        u => {
            return Err(format!(
                "unknown unit `{u}` in `{s}` (use B, k, M, G, T or KiB…TiB)"
            ))
        }
    };
    let bytes = x * scale;
    if (1.0..1.8e19).contains(&bytes) {
        Ok(bytes as u64)
    } else {
        Err(format!("`{s}` must be between 1 B and 18 EB"))
    }
}

/// What a scene will cost. Counts are f64 so that absurd scenes (1e10 steps × every step) are
/// estimated without overflow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub spheres: f64,
    pub contacts: f64,
    pub rows: f64,
    /// Columns of the trace file.
    pub columns: f64,
    /// Columns held in memory during the run (all of them, unless the run streams its trace).
    pub columns_in_memory: f64,
}

impl Estimate {
    pub fn memory(&self) -> f64 {
        self.spheres * BYTES_PER_SPHERE as f64
            + self.contacts * BYTES_PER_CONTACT as f64
            + self.rows * self.columns_in_memory * BYTES_PER_VALUE as f64
    }
    pub fn trace_memory(&self) -> f64 {
        self.rows * self.columns_in_memory * BYTES_PER_VALUE as f64
    }
    pub fn disk(&self) -> f64 {
        self.rows * (self.columns * BYTES_PER_CELL as f64)
    }

    /// The breakdown, one line, for `check` and messages.
    pub fn describe(&self) -> String {
        format!(
            "memory ≤ {} ({} spheres × {BYTES_PER_SPHERE} B, ≤ {} contacts × {BYTES_PER_CONTACT} B, \
             trace {} rows × {} columns × {BYTES_PER_VALUE} B); trace file ≤ {} ({} columns × \
             ≤ {BYTES_PER_CELL} B per row)",
            Bytes(self.memory()),
            count(self.spheres),
            count(self.contacts),
            count(self.rows),
            count(self.columns_in_memory),
            Bytes(self.disk()),
            count(self.columns),
        )
    }

    /// Which part dominates, and what lowers it: the field a refusal names, and the advice.
    pub fn knob(&self, every: u64) -> (&'static str, String) {
        let bodies = self.memory() - self.trace_memory();
        if self.trace_memory() >= bodies || self.disk() > self.memory() {
            // The trace: fewer rows.
            let target = (self.rows / 1e6).round().max(2.0);
            (
                "output.every",
                format!(
                    "write fewer rows: output.every = {} (now {every}) keeps about {} rows",
                    count((every as f64 * target).min(1e18)),
                    count((self.rows / target).ceil())
                ),
            )
        } else {
            (
                "spheres",
                "use fewer spheres, or raise --max-memory if the machine has the memory".into(),
            )
        }
    }

    /// `Err((field, message))` when the estimate exceeds a limit.
    pub fn check(&self, limits: &Limits, every: u64) -> Result<(), (&'static str, String)> {
        let (field, advice) = self.knob(every);
        if self.memory() > limits.memory as f64 {
            return Err((
                field,
                format!(
                    "needs an estimated {} of memory, above the limit of {} (--max-memory): {}; \
                     {advice}",
                    Bytes(self.memory()),
                    Bytes(limits.memory as f64),
                    self.describe()
                ),
            ));
        }
        if self.disk() > limits.disk as f64 {
            return Err((
                "output.every",
                format!(
                    "its trace file would take up to {}, above the limit of {} (--max-disk): {}; \
                     {}",
                    Bytes(self.disk()),
                    Bytes(limits.disk as f64),
                    self.describe(),
                    self.knob(every).1
                ),
            ));
        }
        Ok(())
    }
}

/// A count for people: 1,000,000 below 1e9, 1.0e10 above.
pub fn count(x: f64) -> String {
    if x < 1e9 {
        let n = x.round() as u64;
        let s = n.to_string();
        let mut out = String::new();
        for (i, c) in s.chars().enumerate() {
            if i > 0 && (s.len() - i).is_multiple_of(3) {
                out.push(',');
            }
            out.push(c);
        }
        out
    } else {
        format!("{x:.1e}")
    }
}

/// The most spheres [`check_spheres`] admits under these limits: what bounds a packing file
/// before it is read.
pub fn max_spheres(limits: &Limits) -> u64 {
    limits.memory / (BYTES_PER_SPHERE + CONTACTS_PER_SPHERE * BYTES_PER_CONTACT)
}

/// The estimate's sphere and contact part alone, before any sphere is generated: refuses a grid
/// whose spheres could not even be allocated.
pub fn check_spheres(spheres: f64, limits: &Limits) -> Result<(), String> {
    let e = Estimate {
        spheres,
        contacts: spheres * CONTACTS_PER_SPHERE as f64,
        rows: 0.0,
        columns: 0.0,
        columns_in_memory: 0.0,
    };
    if e.memory() > limits.memory as f64 {
        Err(format!(
            "{} spheres need an estimated {} of memory ({BYTES_PER_SPHERE} B per sphere and up to \
             {CONTACTS_PER_SPHERE} contacts × {BYTES_PER_CONTACT} B each), above the limit of {} \
             (--max-memory); use fewer spheres, or raise --max-memory if the machine has the memory",
            count(spheres),
            Bytes(e.memory()),
            Bytes(limits.memory as f64)
        ))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_decimal_and_binary_units() {
        assert_eq!(parse_size("4G"), Ok(4_000_000_000));
        assert_eq!(parse_size("4GiB"), Ok(4 << 30));
        assert_eq!(parse_size("512 MB"), Ok(512_000_000));
        assert_eq!(parse_size("1e9"), Ok(1_000_000_000));
        assert!(parse_size("nan").is_err());
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("4Q").is_err());
        assert!(parse_size("1e30").is_err());
    }

    #[test]
    fn a_billion_spheres_are_refused_and_a_million_fit() {
        let l = Limits::default();
        let e = check_spheres(1e9, &l).unwrap_err();
        assert!(
            e.contains("1.0e9 spheres") && e.contains("--max-memory"),
            "{e}"
        );
        assert!(check_spheres(5e5, &l).is_ok());
    }

    #[test]
    fn a_long_trace_names_output_every() {
        let e = Estimate {
            spheres: 1.0,
            contacts: 1.0,
            rows: 1e10,
            columns: 10.0,
            columns_in_memory: 10.0,
        };
        let (field, msg) = e.check(&Limits::default(), 1).unwrap_err();
        assert_eq!(field, "output.every");
        assert!(
            msg.contains("output.every = 10,000 (now 1) keeps about 1,000,000 rows"),
            "{msg}"
        );
    }

    #[test]
    fn bytes_and_counts_read_as_people_write_them() {
        assert_eq!(Bytes(1.5e9).to_string(), "1.500 GB");
        assert_eq!(Bytes(12.0).to_string(), "12 B");
        assert_eq!(count(1234567.0), "1,234,567");
        assert_eq!(count(1e10), "1.0e10");
    }
}
