//! What crossdem leaves behind, however it stops.
//!
//! Everything a run creates that must not outlive it is registered here while it exists: the
//! process group of every engine it started, every work directory, every partial output and
//! every lock. The runner, [`crate::adapters`]' work directory, [`PartialFile`], [`OutputSet`]
//! and [`DirLock`] register and unregister; so does the ParaView writer, whose collection a
//! signal's cleanup writes last ([`write_on_signal`]). Nothing else needs to.
//!
//! * **Signals.** [`install`] (called first thing by the binary) turns SIGINT, SIGTERM and
//!   SIGHUP into a clean exit: a thread (not the signal handler: nothing of this is
//!   async-signal-safe) takes the registry's lock for good, freezes and kills every process
//!   that descends from crossdem, sits in one of its engines' process groups or works in one of
//!   its work directories (Open MPI starts each rank in a group of its own, and a grandchild
//!   may leave the group), removes the work directories (unless kept), the partial files and
//!   the locks, writes the files a run asked to have written last ([`write_on_signal`]),
//!   prints one line and exits 128 + the signal. Holding the lock while it does so
//!   stops every other thread at its next registration, so none goes on to write, spawn or
//!   report an error meanwhile; a second signal finds the handler's pipe unread and is ignored.
//! * **Any other exit path** (success, failure, timeout) kills the same three kinds of process
//!   for its own engine ([`EngineGuard`]) and removes what it registered when dropped.
//! * **SIGKILL** cannot be caught. The engine crossdem started gets a SIGKILL from the kernel
//!   (`PR_SET_PDEATHSIG`, set by the runner); what else remains is named so that the next run
//!   can tell: partial files and staging folders are `.crossdem-partial-<pid>.<start>-…`
//!   (start: the process' start time, so a reused pid does not count as alive), work
//!   directories hold a `.crossdem-owner` file. The next run into the same folder removes such
//!   partials once their owner is dead; the next run that makes a work directory kills what
//!   still works in a dead run's directories and removes them. A lock is an `flock`, which the
//!   kernel releases with the process.

use crate::error::{Error, Result};
use std::collections::{BTreeMap, HashMap};
use std::ffi::CString;
use std::io::{self, Read, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};
use std::time::{Duration, Instant};

/// Name prefix of every partial file or staging folder.
pub const PARTIAL_PREFIX: &str = ".crossdem-partial-";
/// The lock file of a locked output folder.
pub const LOCK_FILE: &str = ".crossdem.lock";
/// The file in a work directory that names its owner (removed when the directory is kept).
pub const OWNER_FILE: &str = ".crossdem-owner";
/// The file in a work directory that names, one per line, directories its engine made in the
/// temporary directory outside it: libyade's `/tmp/yade-XXXXXX`, which it makes at import
/// whatever `TMPDIR` says (`src/adapters/yade/launch.py` writes this file). They go with the
/// work directory however the run ends, its signal and timeout included, and only while
/// empty: [`remove_outside`].
pub const OUTSIDE_FILE: &str = ".crossdem-outside";
/// Present in a work directory while its YADE launcher is importing yade and has not yet
/// written [`OUTSIDE_FILE`]: libyade may have made its directory, and nobody knows its name.
pub const OUTSIDE_PENDING_FILE: &str = ".crossdem-outside.pending";

/// How long a kill may take to freeze the processes it finds, then to see them gone: the
/// bound on a clean exit after a signal.
const KILL_PATIENCE: Duration = Duration::from_secs(2);
/// How long a kill lets a YADE launcher run on to name its directory ([`OUTSIDE_PENDING_FILE`]):
/// it takes 0.03 s unloaded, from libyade's `mkdtemp` to the name.
const NAMING_PATIENCE: Duration = Duration::from_secs(5);

enum Item {
    Engine {
        leader: i32,
    },
    WorkDir {
        path: PathBuf,
        keep: bool,
    },
    Partial(PathBuf),
    /// A lock file, and the folders its lock made ([`DirLock`]).
    Lock {
        path: PathBuf,
        made: Vec<PathBuf>,
    },
    /// A file a run keeps whole in memory and writes now and then ([`write_on_signal`]).
    LastWrite {
        path: PathBuf,
        text: LastText,
    },
}

/// The current text of a [`Item::LastWrite`]'s file, or `None` if it cannot be had at once.
type LastText = Box<dyn Fn() -> Option<String> + Send>;

struct Registry {
    next: u64,
    items: BTreeMap<u64, Item>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    next: 0,
    items: BTreeMap::new(),
});

impl Registry {
    fn insert(&mut self, item: Item) -> Registration {
        let id = self.next;
        self.next += 1;
        self.items.insert(id, item);
        Registration(id)
    }
}

/// The registry, also after a panic elsewhere: what it lists must still be cleaned up.
fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(PoisonError::into_inner)
}

/// One registered thing; unregistered when dropped.
#[must_use]
struct Registration(u64);

impl Registration {
    /// Makes the thing and registers it in one step under the lock, so that a signal's
    /// cleanup sees either neither or both.
    fn with<T>(make: impl FnOnce() -> io::Result<(T, Item)>) -> io::Result<(T, Registration)> {
        let mut r = registry();
        let (t, item) = make()?;
        Ok((t, r.insert(item)))
    }

    /// Undoes or completes the thing and unregisters it in one step under the lock.
    fn release_with<T>(self, f: impl FnOnce() -> T) -> T {
        let mut r = registry();
        let t = f();
        r.items.remove(&self.0);
        std::mem::forget(self);
        t
    }
}

impl Drop for Registration {
    fn drop(&mut self) {
        registry().items.remove(&self.0);
    }
}

// ---------------------------------------------------------------------------------------------
// Signals

static INSTALLED: AtomicBool = AtomicBool::new(false);

/// Turns SIGINT, SIGTERM and SIGHUP into a clean exit with 130, 143 or 129 (module doc), and
/// makes crossdem the reaper of its orphans so that a grandchild whose parent died is still
/// found as its descendant. Idempotent.
pub fn install() {
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return;
    }
    // SAFETY: prctl(2) with an integer option on this process; no memory is passed.
    unsafe {
        libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0);
    }
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("crossdem: warning: cannot handle signals ({e}); a Ctrl-C may leave engines running");
            return;
        }
    };
    let spawned = std::thread::Builder::new()
        .name("crossdem-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                shutdown(sig);
            }
        });
    if let Err(e) = spawned {
        eprintln!("crossdem: warning: cannot start the signal thread ({e})");
    }
}

/// Called by the binary once everything it registered is gone, just before it exits: a signal
/// arriving from now on waits for the exit instead of racing it with a different exit code.
pub fn settle() {
    std::mem::forget(registry());
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        _ => "signal",
    }
}

/// Whether a status line ([`crate::adapters::progress`]) is on the terminal now. A signal's
/// cleanup takes this lock for good, so no line is drawn after its last one, and erases the line
/// it finds rather than leave half of it before its own.
static STATUS: Mutex<bool> = Mutex::new(false);

/// Draws on the status line under its lock; `draw` says whether a line is left on the terminal.
pub fn draw_status(draw: impl FnOnce() -> bool) {
    let mut shown = STATUS.lock().unwrap_or_else(PoisonError::into_inner);
    *shown = draw();
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The cleanup after a signal; never returns. Runs on the signal thread and keeps the
/// registry locked until the process is gone.
fn shutdown(sig: i32) -> ! {
    let reg = registry();
    // Before any engine is killed: the thread waiting for it would erase its status line
    // when it ends, and this line would then follow an empty one.
    let status = STATUS.lock().unwrap_or_else(PoisonError::into_inner);
    let me = std::process::id() as i32;
    let mut targets = Targets {
        pgids: Vec::new(),
        roots: vec![me],
        dirs: Vec::new(),
    };
    for item in reg.items.values() {
        match item {
            Item::Engine { leader } => targets.pgids.push(*leader),
            Item::WorkDir { path, .. } => targets.dirs.push(path.clone()),
            _ => {}
        }
    }
    let killed = kill_tree(&targets, &[]);
    let (mut dirs, mut partials, mut locks) = (0, 0, 0);
    let mut kept = Vec::new();
    for item in reg.items.values() {
        if let Item::WorkDir { path, .. } = item {
            // An engine's own directory outside the work directory goes, kept or not.
            remove_outside(path);
        }
        match item {
            Item::WorkDir { path, keep: true } => {
                let _ = std::fs::remove_file(path.join(OWNER_FILE));
                kept.push(path.display().to_string());
            }
            Item::WorkDir { path, keep: false } => {
                if std::fs::remove_dir_all(path).is_ok() {
                    dirs += 1;
                }
            }
            Item::Partial(p) => {
                if remove_any(p).is_ok() {
                    partials += 1;
                }
            }
            Item::Lock { path, made } => {
                if std::fs::remove_file(path).is_ok() {
                    locks += 1;
                }
                remove_made(made);
            }
            Item::Engine { .. } | Item::LastWrite { .. } => {}
        }
    }
    // After the partials are gone: a frame being written when the signal came is in neither
    // the folder nor the collection.
    let mut written = Vec::new();
    for item in reg.items.values() {
        if let Item::LastWrite { path, text } = item {
            if text().is_some_and(|t| write_unregistered(path, &t).is_ok()) {
                written.push(path.display().to_string());
            }
        }
    }
    let code = 128 + sig;
    let stopped = if killed.is_empty() {
        "no engine was running".to_string()
    } else {
        let names: Vec<String> = killed.iter().map(|(p, c)| format!("{c} {p}")).collect();
        format!(
            "killed {} ({})",
            plural(killed.len(), "engine process", "engine processes"),
            names.join(", ")
        )
    };
    let mut line = format!(
        "crossdem: stopped by {}: {stopped}; removed {}, {} and {}",
        signal_name(sig),
        plural(dirs, "work directory", "work directories"),
        plural(partials, "partial output", "partial outputs"),
        plural(locks, "lock", "locks"),
    );
    if !kept.is_empty() {
        line.push_str(&format!("; work files kept in {}", kept.join(", ")));
    }
    if !written.is_empty() {
        line.push_str(&format!("; wrote {}", written.join(", ")));
    }
    line.push_str(&format!("; exit {code}\n"));
    use std::io::IsTerminal;
    if *status {
        // Over the engine's status line and the ^C the terminal echoed after it.
        line.insert_str(0, "\r\x1b[2K");
    } else if std::io::stderr().is_terminal() {
        // Past a progress bar or the terminal's echoed ^C.
        line.insert(0, '\n');
    }
    // Held until the exit: a waiting thread draws no line after this one.
    std::mem::forget(status);
    let _ = std::io::stderr().write_all(line.as_bytes());
    // SAFETY: _exit(2) ends the process at once: no destructor or atexit handler runs while
    // other threads are stopped mid-way (they are, on the registry's lock).
    unsafe { libc::_exit(code) }
}

/// Flushes everything written to the filesystem that holds `dir` (`syncfs(2)`): one call that
/// makes a whole directory of files written by [`PartialFile::commit_unsynced`] durable, before
/// the file that lists them is written.
pub fn sync_fs(dir: &Path) -> Result<()> {
    use std::os::fd::AsRawFd;
    let d = std::fs::File::open(dir).map_err(|e| Error::io(dir, e))?;
    // SAFETY: syncfs only reads the descriptor, which `d` keeps open across the call.
    if unsafe { libc::syncfs(d.as_raw_fd()) } != 0 {
        return Err(Error::io(dir, io::Error::last_os_error()));
    }
    Ok(())
}

/// A whole file written under a partial name and renamed onto `path`, registering nothing: for
/// the signal's cleanup, which holds the registry (a dead partial is the next run's to sweep).
fn write_unregistered(path: &Path, text: &str) -> io::Result<()> {
    // A last write lists files written beside it unsynced (a collection's frames): they are
    // made durable first, as the writer's own writes of it do.
    let _ = sync_fs(parent_of(path));
    let partial = partial_path(path);
    let done = std::fs::write(&partial, text).and_then(|()| std::fs::rename(&partial, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    done
}

/// Keeps `path` current if a signal stops the run: the cleanup writes `text()` there (whole,
/// by rename) after removing the partial files, until the returned guard is dropped. For a file
/// a run rewrites only now and then, such as a ParaView collection (once a second), so that a
/// Ctrl-C does not cost the last second of it. `text` runs on the signal's thread while every
/// other thread may be stopped anywhere, at its next registration: it must not wait for a lock
/// a stopped thread could hold (use `try_lock`; `None` leaves the file as it was).
pub fn write_on_signal(
    path: &Path,
    text: impl Fn() -> Option<String> + Send + 'static,
) -> OnSignal {
    OnSignal {
        _registration: registry().insert(Item::LastWrite {
            path: path.to_path_buf(),
            text: Box::new(text),
        }),
    }
}

/// Unregisters its [`write_on_signal`] when dropped.
#[must_use]
pub struct OnSignal {
    _registration: Registration,
}

fn remove_any(p: &Path) -> io::Result<()> {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
        Err(e) => Err(e),
    }
}

// ---------------------------------------------------------------------------------------------
// Processes

/// What one line of `/proc/<pid>/stat` says about a process.
struct Proc {
    pid: i32,
    ppid: i32,
    pgid: i32,
    zombie: bool,
    start: u64,
    comm: String,
}

fn stat_of(pid: &str) -> Option<Proc> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is in parentheses and may itself hold spaces and parentheses.
    let open = stat.find('(')?;
    let close = stat.rfind(')')?;
    let comm = stat.get(open + 1..close)?.to_string();
    let f: Vec<&str> = stat.get(close + 1..)?.split_whitespace().collect();
    Some(Proc {
        pid: stat.get(..open)?.trim().parse().ok()?,
        ppid: f.get(1)?.parse().ok()?,
        pgid: f.get(2)?.parse().ok()?,
        zombie: matches!(*f.first()?, "Z" | "X"),
        start: f.get(19)?.parse().ok()?,
        comm,
    })
}

fn processes() -> Vec<Proc> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            let name = name.to_str()?;
            name.bytes()
                .all(|b| b.is_ascii_digit())
                .then(|| stat_of(name))?
        })
        .collect()
}

/// This process' start time (clock ticks after boot), which with the pid names it uniquely.
fn my_start() -> u64 {
    static START: OnceLock<u64> = OnceLock::new();
    *START.get_or_init(|| stat_of("self").map_or(0, |p| p.start))
}

/// Whether `<pid>.<start>` names a process that has ended. Anything unreadable (a marker being
/// written, a name crossdem did not make) counts as alive: a sweep removes only what is
/// certainly stale.
fn owner_dead(owner: &str) -> bool {
    let Some((pid, start)) = owner.trim().split_once('.') else {
        return false;
    };
    let (Ok(pid), Ok(start)) = (pid.parse::<u32>(), start.parse::<u64>()) else {
        return false;
    };
    !stat_of(&pid.to_string()).is_some_and(|p| p.start == start && !p.zombie)
}

fn owner_tag() -> String {
    format!("{}.{}", std::process::id(), my_start())
}

/// Who must die: members of these process groups, descendants of these pids (themselves
/// included), processes whose working directory is in one of these directories.
struct Targets {
    pgids: Vec<i32>,
    roots: Vec<i32>,
    dirs: Vec<PathBuf>,
}

/// Freezes every target (SIGSTOP, so that none forks or is reparented away meanwhile; a
/// process forked before the freeze is found by the next scan, its parent being stopped),
/// then kills them all and waits until they are gone. Returns (pid, command) of each.
/// `not_reaped` are children whose exit status someone else collects.
fn kill_tree(t: &Targets, not_reaped: &[i32]) -> Vec<(i32, String)> {
    let mut held: BTreeMap<i32, String> = BTreeMap::new();
    freeze(t, &mut held);
    // A YADE launcher caught between libyade's making its directory and its naming it would
    // leave the directory behind, unnamed (measured: a SIGINT 0.40–0.45 s into `run
    // drop-elastic --engine yade` left one each time). Frozen, nothing can enter that window
    // unseen; so the frozen ones run on until the name is written, then are frozen again.
    let naming = || t.dirs.iter().any(|d| d.join(OUTSIDE_PENDING_FILE).exists());
    if !held.is_empty() && naming() {
        signal_all(&held, libc::SIGCONT);
        let deadline = Instant::now() + NAMING_PATIENCE;
        let running = |pid: &i32| stat_of(&pid.to_string()).is_some_and(|s| !s.zombie);
        while naming() && held.keys().any(running) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        signal_all(&held, libc::SIGSTOP);
        freeze(t, &mut held);
    }
    for &pid in held.keys() {
        // SAFETY: kill(2) on a process of this run; no memory is touched.
        unsafe {
            libc::kill(pid, libc::SIGKILL);
        }
    }
    for &g in &t.pgids {
        // SAFETY: kill(2) on a process group this run started.
        unsafe {
            libc::kill(-g, libc::SIGKILL);
        }
    }
    // An orphan handed to crossdem (the subreaper), or the engine itself after a signal, is
    // crossdem's to collect: left unreaped it would show as a zombie of init after the exit.
    let reap = || {
        for &pid in held.keys() {
            if !not_reaped.contains(&pid) {
                // SAFETY: waitpid(2) on one pid, without a status pointer.
                unsafe {
                    libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG);
                }
            }
        }
    };
    // Done when each is gone from the process table, not when each is a zombie: a zombie
    // shows as one in /proc a moment before its new parent (crossdem, after the engine that
    // started it died) can collect it, and one left then is init's for good where init does
    // not reap (measured: an `orted` left in 2 of 4 SIGTERMs of a live LIGGGHTS run). Those
    // another waiter collects need only be dead.
    let pending = |pid: &i32| match stat_of(&pid.to_string()) {
        None => false,
        Some(s) if not_reaped.contains(pid) => !s.zombie,
        Some(_) => true,
    };
    let deadline = Instant::now() + KILL_PATIENCE;
    loop {
        reap();
        if !held.keys().any(pending) || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    held.into_iter().collect()
}

/// Stops (SIGSTOP) every target process not yet in `held`, rescanning until a scan finds
/// no new one (or [`KILL_PATIENCE`] is spent), and adds each to `held`.
fn freeze(t: &Targets, held: &mut BTreeMap<i32, String>) {
    let me = std::process::id() as i32;
    let start = Instant::now();
    loop {
        let procs = processes();
        let parent: HashMap<i32, i32> = procs.iter().map(|p| (p.pid, p.ppid)).collect();
        let mut found = Vec::new();
        for p in &procs {
            if p.pid == me || p.zombie || held.contains_key(&p.pid) {
                continue;
            }
            let mut hit = t.pgids.contains(&p.pgid);
            let mut cur = p.pid;
            for _ in 0..256 {
                if hit || t.roots.contains(&cur) || held.contains_key(&cur) {
                    hit = true;
                    break;
                }
                match parent.get(&cur) {
                    Some(&pp) if pp > 1 && cur != me => cur = pp,
                    _ => break,
                }
            }
            if !hit && !t.dirs.is_empty() {
                if let Ok(cwd) = std::fs::read_link(format!("/proc/{}/cwd", p.pid)) {
                    hit = t.dirs.iter().any(|d| cwd.starts_with(d));
                }
            }
            if hit {
                found.push((p.pid, p.comm.clone()));
            }
        }
        if found.is_empty() {
            break;
        }
        for (pid, comm) in found {
            // SAFETY: kill(2) on a process of this run; no memory is touched.
            unsafe {
                libc::kill(pid, libc::SIGSTOP);
            }
            held.insert(pid, comm);
        }
        if start.elapsed() > KILL_PATIENCE {
            break;
        }
    }
}

fn signal_all(held: &BTreeMap<i32, String>, sig: i32) {
    for &pid in held.keys() {
        // SAFETY: kill(2) on a process of this run; no memory is touched.
        unsafe {
            libc::kill(pid, sig);
        }
    }
}

/// A started engine: its process group is registered until the guard is finished.
pub struct EngineGuard {
    leader: i32,
    dir: Option<PathBuf>,
    reg: Option<Registration>,
}

/// Starts `cmd` (which must put the child into a process group of its own) and registers the
/// group; `dir` is the child's working directory, whose processes count as the engine's when
/// it lies in a registered work directory.
pub fn spawn(cmd: &mut Command, dir: &Path) -> io::Result<(Child, EngineGuard)> {
    // The directory is the engine's only if crossdem made it for this run: a scan by working
    // directory must never reach beyond that.
    let dir = dir.canonicalize().ok().filter(|d| {
        registry()
            .items
            .values()
            .any(|i| matches!(i, Item::WorkDir { path, .. } if d.starts_with(path)))
    });
    let (child, reg) = Registration::with(|| {
        let child = cmd.spawn()?;
        let leader = child.id() as i32;
        Ok((child, Item::Engine { leader }))
    })?;
    let leader = child.id() as i32;
    Ok((
        child,
        EngineGuard {
            leader,
            dir,
            reg: Some(reg),
        },
    ))
}

impl EngineGuard {
    /// Kills the engine and everything it started (while the leader is not yet reaped, its
    /// descendants are found through it). Returns how many processes were killed.
    pub fn kill(&self) -> usize {
        kill_tree(&self.targets(true), &[self.leader]).len()
    }

    /// Descendants are followed from the leader only while it is unreaped: after that its pid
    /// names nobody of this run (its children were handed to crossdem, the subreaper).
    fn targets(&self, unreaped: bool) -> Targets {
        Targets {
            pgids: vec![self.leader],
            roots: if unreaped { vec![self.leader] } else { vec![] },
            dirs: self.dir.iter().cloned().collect(),
        }
    }

    /// After the leader was reaped: kills what is left of the engine (MPI ranks, grandchildren
    /// in its directory or group) and unregisters it. Returns how many were left.
    pub fn finish(mut self) -> usize {
        let n = kill_tree(&self.targets(false), &[self.leader]).len();
        drop(self.reg.take());
        reap_orphans();
        n
    }
}

impl Drop for EngineGuard {
    fn drop(&mut self) {
        if self.reg.is_some() {
            kill_tree(&self.targets(true), &[self.leader]);
        }
    }
}

/// Collects the exit status of orphans handed to crossdem (the subreaper) that ended by
/// themselves, such as the `orted` a single-rank LIGGGHTS starts: unreaped, each would stay a
/// zombie until crossdem exits. A child of crossdem that is no registered engine is such an
/// orphan: engines stay registered until their own waiter has reaped them.
fn reap_orphans() {
    let me = std::process::id() as i32;
    let r = registry();
    for p in processes() {
        let engine = r
            .items
            .values()
            .any(|i| matches!(i, Item::Engine { leader } if *leader == p.pid));
        if p.ppid == me && p.zombie && !engine {
            // SAFETY: waitpid(2) on one pid, without a status pointer.
            unsafe {
                libc::waitpid(p.pid, std::ptr::null_mut(), libc::WNOHANG);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Work directories

/// A registered work directory: removed (after its processes are dead) when dropped, unless
/// kept.
pub struct WorkDirEntry {
    dir: Option<tempfile::TempDir>,
    path: PathBuf,
    keep: bool,
    reg: Option<Registration>,
}

/// Creates `crossdem-<label>-XXXXXX` in the temporary directory, registered; first removes
/// such directories left by dead runs (once per process).
pub fn work_dir(label: &str, keep: bool) -> Result<WorkDirEntry> {
    static SWEPT: AtomicBool = AtomicBool::new(false);
    let tmp = std::env::temp_dir();
    if !SWEPT.swap(true, Ordering::SeqCst) {
        sweep_work_dirs(&tmp);
    }
    // The label is for people reading /tmp; it is made a safe file name whatever it holds
    // (a scene name is an identifier after validation, but this must not depend on that).
    let label: String = label
        .chars()
        .take(48)
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_.-@".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let ((dir, path), reg) = Registration::with(|| {
        let dir = tempfile::Builder::new()
            .prefix(&format!("crossdem-{label}-"))
            .tempdir()?;
        std::fs::write(dir.path().join(OWNER_FILE), owner_tag())?;
        let path = dir.path().canonicalize()?;
        let item = Item::WorkDir {
            path: path.clone(),
            keep,
        };
        Ok(((dir, path), item))
    })
    .map_err(|e| Error::io(&tmp, e))?;
    Ok(WorkDirEntry {
        dir: Some(dir),
        path,
        keep,
        reg: Some(reg),
    })
}

fn sweep_work_dirs(tmp: &Path) {
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return;
    };
    for e in entries.flatten() {
        if !e.file_name().as_bytes().starts_with(b"crossdem-") {
            continue;
        }
        let Ok(owner) = std::fs::read_to_string(e.path().join(OWNER_FILE)) else {
            continue;
        };
        if owner_dead(&owner) {
            // Its run was SIGKILLed: an MPI rank or a grandchild may still be working there.
            if let Ok(dir) = e.path().canonicalize() {
                kill_tree(
                    &Targets {
                        pgids: vec![],
                        roots: vec![],
                        dirs: vec![dir],
                    },
                    &[],
                );
            }
            remove_outside(&e.path());
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Removes the directories that `work`'s [`OUTSIDE_FILE`] names, each only if it is empty
/// (`rmdir`: what an engine saved there stays) and directly in `/tmp` or the temporary
/// directory (the file is the engine's writing, so nothing else is touched on its word).
pub fn remove_outside(work: &Path) {
    let Ok(text) = std::fs::read_to_string(work.join(OUTSIDE_FILE)) else {
        return;
    };
    let tmp = std::env::temp_dir();
    for line in text.lines() {
        let dir = Path::new(line);
        let in_tmp = dir
            .parent()
            .is_some_and(|p| p == Path::new("/tmp") || p == tmp);
        if dir.is_absolute() && in_tmp && dir.file_name().is_some() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

impl WorkDirEntry {
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Kept (and returned) or removed.
    pub fn finish(mut self) -> Option<PathBuf> {
        self.end()
    }

    fn end(&mut self) -> Option<PathBuf> {
        let dir = self.dir.take()?;
        let keep = self.keep;
        let reg = self.reg.take()?;
        reg.release_with(|| {
            remove_outside(dir.path());
            if keep {
                let _ = std::fs::remove_file(dir.path().join(OWNER_FILE));
                Some(dir.keep())
            } else {
                drop(dir);
                None
            }
        })
    }
}

impl Drop for WorkDirEntry {
    fn drop(&mut self) {
        self.end();
    }
}

// ---------------------------------------------------------------------------------------------
// Partial outputs

/// `DIR/.crossdem-partial-<pid>.<start>-<name>-<n>`: the partial twin of `DIR/<name>`.
fn partial_path(target: &Path) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = parent_of(target);
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Leave room in a 255-byte name for the prefix and the numbers.
    let name: String = name.chars().take(120).collect();
    dir.join(format!(
        "{PARTIAL_PREFIX}{}-{name}-{}",
        owner_tag(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

fn parent_of(p: &Path) -> &Path {
    p.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Removes the partial files and staging folders in `dir` (and `depth` levels below) whose
/// run is dead. Returns how many.
pub fn sweep_partials(dir: &Path, depth: usize) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut n = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if let Some(rest) = name.strip_prefix(PARTIAL_PREFIX) {
            let owner = rest.split('-').next().unwrap_or("");
            if owner_dead(owner) && remove_any(&e.path()).is_ok() {
                n += 1;
            }
        } else if depth > 0 && e.file_type().is_ok_and(|t| t.is_dir()) {
            n += sweep_partials(&e.path(), depth - 1);
        }
    }
    n
}

/// [`sweep_partials`] of `dir` the first time this process writes a file there. A sweep reads
/// the whole directory, so sweeping before every file made writing n files into one directory
/// (a run's ParaView frames) cost n²/2 directory entries read: 17,000 frames of `drop-damped`
/// took 2 minutes. Partials that a run dying meanwhile leaves are the next process's to sweep.
fn sweep_once(dir: &Path) {
    static SWEPT: Mutex<Option<std::collections::HashSet<PathBuf>>> = Mutex::new(None);
    let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    let first = SWEPT
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get_or_insert_with(Default::default)
        .insert(key);
    if first {
        sweep_partials(dir, 0);
    }
}

/// Makes output folder `dir` and its parents. Where a path component is a file, the error
/// names that component ("out: exists and is not a directory") rather than the folder asked
/// for with the bare "File exists" that `create_dir_all` gives.
pub fn make_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        let file = dir
            .ancestors()
            .find(|p| std::fs::metadata(p).is_ok_and(|m| !m.is_dir()));
        match file {
            Some(f) => Error::io(
                f,
                io::Error::other("exists and is not a directory (an output folder goes there)"),
            ),
            None => Error::io(dir, e),
        }
    })
}

/// A file being written under its partial name beside `target`, renamed onto it by
/// [`PartialFile::commit`] and removed if dropped uncommitted (or on a signal).
pub struct PartialFile {
    file: std::fs::File,
    partial: PathBuf,
    target: PathBuf,
    reg: Option<Registration>,
}

impl PartialFile {
    pub fn create(target: &Path) -> Result<PartialFile> {
        let dir = parent_of(target);
        make_dir(dir)?;
        sweep_once(dir);
        let partial = partial_path(target);
        let (file, reg) = Registration::with(|| {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&partial)?;
            Ok((f, Item::Partial(partial.clone())))
        })
        // The file asked for, not its folder: "/proc: No such file" read as if /proc were gone.
        .map_err(|e| Error::io(target, e))?;
        Ok(PartialFile {
            file,
            partial,
            target: target.to_path_buf(),
            reg: Some(reg),
        })
    }

    pub fn file(&mut self) -> &mut std::fs::File {
        &mut self.file
    }

    /// Where the bytes go until committed.
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    /// Flushes to disk and renames onto the target.
    pub fn commit(self) -> Result<()> {
        self.file
            .sync_all()
            .map_err(|e| Error::io(&self.target, e))?;
        self.commit_unsynced()
    }

    /// Renames onto the target without flushing first: whole for every reader (and after a
    /// kill), but not yet durable across a crash of the machine. For one of many files that a
    /// later write lists and commits, after a [`sync_fs`] of their directory: a ParaView
    /// collection and its frames. An fsync of each of `drop-damped`'s 80,000 frames took
    /// 20 s of a 24 s run.
    pub fn commit_unsynced(self) -> Result<()> {
        self.commit_unsynced_then(|| ())
    }

    /// [`PartialFile::commit_unsynced`], and `listed` run after the rename in the same hold of
    /// the lifecycle's lock: a signal's cleanup, which holds that lock, sees the file renamed
    /// and listed, or neither. (Listed after the lock, a frame renamed just before a Ctrl-C was
    /// on disk but missing from the collection the cleanup wrote: once in a full test run
    /// under load, once the frames no longer waited for an fsync each.) `listed` must not
    /// wait on anything a signal's cleanup holds beyond `try_lock`s.
    pub fn commit_unsynced_then(mut self, listed: impl FnOnce()) -> Result<()> {
        // Outputs are ordinary files others may read, whatever the umask.
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = self
                .file
                .set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        let reg = self.reg.take().expect("committed once");
        let (partial, target) = (self.partial.clone(), self.target.clone());
        reg.release_with(|| match std::fs::rename(&partial, &target) {
            Ok(()) => {
                listed();
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&partial);
                Err(Error::io(&target, e))
            }
        })
    }
}

impl Write for PartialFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        if let Some(reg) = self.reg.take() {
            let p = self.partial.clone();
            reg.release_with(|| {
                let _ = std::fs::remove_file(p);
            });
        }
    }
}

/// A set of files that replaces a folder as a whole (`DIR/<engine>/` with `trace.csv`,
/// `summary.json`, `meta.json`): written into a fresh staging folder beside it, then swapped
/// with it in one `renameat2(RENAME_EXCHANGE)`, so a reader sees the old set or the new one,
/// never a mixture.
pub struct OutputSet {
    staging: PathBuf,
    target: PathBuf,
    reg: Option<Registration>,
}

impl OutputSet {
    pub fn begin(target: &Path) -> Result<OutputSet> {
        if std::fs::symlink_metadata(target).is_ok_and(|m| !m.is_dir()) {
            return Err(Error::io(
                target,
                io::Error::other("exists and is not a directory (an output folder goes there)"),
            ));
        }
        let dir = parent_of(target);
        make_dir(dir)?;
        sweep_partials(dir, 0);
        let staging = partial_path(target);
        let ((), reg) = Registration::with(|| {
            std::fs::create_dir(&staging)?;
            Ok(((), Item::Partial(staging.clone())))
        })
        .map_err(|e| Error::io(dir, e))?;
        Ok(OutputSet {
            staging,
            target: target.to_path_buf(),
            reg: Some(reg),
        })
    }

    /// The staging folder the set's files go into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Puts the set in place of the target folder and removes the old one.
    pub fn commit(mut self) -> Result<()> {
        sync_dir(&self.staging).map_err(|e| Error::io(&self.staging, e))?;
        let reg = self.reg.take().expect("committed once");
        let (staging, target) = (self.staging.clone(), self.target.clone());
        // Under the registry's lock: a signal's cleanup finds the staging path holding either
        // the new set (not swapped yet) or the old one (swapped), and removes it in both cases.
        reg.release_with(|| match exchange(&staging, &target) {
            Ok(swapped) => {
                if swapped {
                    // The old set. Should this fail, its partial name gets it swept later.
                    let _ = remove_any(&staging);
                }
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&staging);
                Err(Error::io(&target, e))
            }
        })?;
        sync_dir(parent_of(&target)).map_err(|e| Error::io(&target, e))
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if let Some(reg) = self.reg.take() {
            let p = self.staging.clone();
            reg.release_with(|| {
                let _ = std::fs::remove_dir_all(p);
            });
        }
    }
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

fn cstr(p: &Path) -> io::Result<CString> {
    CString::new(p.as_os_str().as_bytes()).map_err(|_| io::Error::other("path holds a NUL byte"))
}

/// Swaps `from` into `to`'s place: `Ok(true)` when an old `to` now sits at `from`, `Ok(false)`
/// when there was none (a plain rename). On a file system without RENAME_EXCHANGE the old
/// folder is first moved aside: for a moment there is no set, but never a mixed one.
fn exchange(from: &Path, to: &Path) -> io::Result<bool> {
    let (f, t) = (cstr(from)?, cstr(to)?);
    // SAFETY: renameat2(2) with two NUL-terminated paths that outlive the call.
    let rc = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            f.as_ptr(),
            libc::AT_FDCWD,
            t.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        return Ok(true);
    }
    let e = io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::ENOENT) if std::fs::symlink_metadata(to).is_err() => {
            std::fs::rename(from, to).map(|()| false)
        }
        Some(libc::EINVAL) | Some(libc::ENOSYS) | Some(libc::EOPNOTSUPP) => {
            let aside = partial_path(to);
            std::fs::rename(to, &aside)?;
            std::fs::rename(from, to)?;
            std::fs::rename(&aside, from)?;
            Ok(true)
        }
        _ => Err(e),
    }
}

// ---------------------------------------------------------------------------------------------
// Locks

/// An exclusive lock on a folder crossdem writes into, held until dropped (or until the
/// process dies: an `flock` goes with its holder, even on SIGKILL).
pub struct DirLock {
    path: PathBuf,
    made: Vec<PathBuf>,
    _file: std::fs::File,
    reg: Option<Registration>,
}

/// The folders that making `dir` will create, deepest first.
fn missing_dirs(dir: &Path) -> Vec<PathBuf> {
    dir.ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .map(Path::to_path_buf)
        .collect()
}

/// Removes the folders a lock made, deepest first, each only while empty: a run that ends
/// before it writes anything (a scene refused after the lock was taken) leaves no empty folder.
fn remove_made(made: &[PathBuf]) {
    for d in made {
        if std::fs::remove_dir(d).is_err() {
            break;
        }
    }
}

/// Locks `dir` (creating it) through `dir/.crossdem.lock`, or refuses at once with
/// [`Error::Busy`] naming the holder; then removes what dead runs left in it.
pub fn lock_dir(dir: &Path) -> Result<DirLock> {
    let made = missing_dirs(dir);
    make_dir(dir)?;
    let path = dir.join(LOCK_FILE);
    let io_err = |e| Error::io(&path, e);
    // A lock file is unlinked by its holder at the end, so the one opened may be gone by the
    // time it is locked: retry on a fresh one until the locked file is the one at the path.
    for _ in 0..20 {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err)?;
        // SAFETY: flock(2) on a descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(io_err(e));
            }
            return Err(Error::Busy {
                dir: dir.to_path_buf(),
                holder: holder(&mut file),
            });
        }
        use std::os::unix::fs::MetadataExt;
        let mine = file.metadata().map_err(io_err)?;
        match std::fs::metadata(&path) {
            Ok(m) if m.ino() == mine.ino() && m.dev() == mine.dev() => {}
            _ => continue,
        }
        let argv: Vec<String> = std::env::args().collect();
        let text = format!("{}\n{}\n", std::process::id(), argv.join(" "));
        file.set_len(0).map_err(io_err)?;
        (&file).write_all(text.as_bytes()).map_err(io_err)?;
        let item = Item::Lock {
            path: path.clone(),
            made: made.clone(),
        };
        let ((), reg) = Registration::with(|| Ok(((), item))).map_err(io_err)?;
        sweep_partials(dir, 2);
        return Ok(DirLock {
            path,
            made,
            _file: file,
            reg: Some(reg),
        });
    }
    Err(io_err(io::Error::other(
        "the lock file kept being replaced while locking it",
    )))
}

/// "pid N: COMMAND" from a held lock file (the holder writes it just after locking, so wait a
/// moment for it).
fn holder(file: &mut std::fs::File) -> String {
    use std::io::Seek;
    for _ in 0..50 {
        let mut s = String::new();
        let _ = file.rewind();
        let _ = file.take(4096).read_to_string(&mut s);
        let mut lines = s.lines();
        if let (Some(pid), cmd) = (lines.next().filter(|p| !p.is_empty()), lines.next()) {
            return match cmd {
                Some(c) => format!("pid {pid}: `{c}`"),
                None => format!("pid {pid}"),
            };
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    "pid unknown".into()
}

impl Drop for DirLock {
    fn drop(&mut self) {
        if let Some(reg) = self.reg.take() {
            // Unlinked while still locked: a run that opened it meanwhile fails the inode
            // check above and locks a fresh file.
            let (p, made) = (self.path.clone(), std::mem::take(&mut self.made));
            reg.release_with(|| {
                let _ = std::fs::remove_file(p);
                remove_made(&made);
            });
        }
    }
}

/// `root/name` for a name that is one plain path component: output folders are built from scene
/// names, and a name like `../../x` or `/abs` must not write outside `root` even if it got past
/// validation (which accepts identifiers only).
pub fn confined(root: &Path, name: &str) -> Result<PathBuf> {
    use std::path::Component;
    let mut parts = Path::new(name).components();
    match (parts.next(), parts.next()) {
        (Some(Component::Normal(_)), None) => Ok(root.join(name)),
        _ => Err(Error::Usage(format!(
            "`{}` cannot name a folder under {}: it is not a single plain file name",
            name.escape_debug(),
            root.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_set_replaces_the_folder_as_a_whole() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("crossdem");
        let set = OutputSet::begin(&target).unwrap();
        std::fs::write(set.path().join("a"), "1").unwrap();
        set.commit().unwrap();
        assert_eq!(std::fs::read_to_string(target.join("a")).unwrap(), "1");
        let set = OutputSet::begin(&target).unwrap();
        std::fs::write(set.path().join("b"), "2").unwrap();
        // Not yet committed: the old set is whole and alone.
        assert!(target.join("a").exists() && !target.join("b").exists());
        set.commit().unwrap();
        assert!(!target.join("a").exists());
        assert_eq!(std::fs::read_to_string(target.join("b")).unwrap(), "2");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        // Dropped uncommitted: nothing changes, nothing is left.
        let set = OutputSet::begin(&target).unwrap();
        std::fs::write(set.path().join("c"), "3").unwrap();
        drop(set);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(target.join("b").exists());
    }

    #[test]
    fn partials_of_dead_runs_are_swept_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = dir
            .path()
            .join(format!("{PARTIAL_PREFIX}{dead}.1-trace.csv-0"));
        std::fs::write(&stale, "x").unwrap();
        let stale_dir = dir.path().join(format!("{PARTIAL_PREFIX}{dead}.1-yade-3"));
        std::fs::create_dir(&stale_dir).unwrap();
        std::fs::write(stale_dir.join("trace.csv"), "x").unwrap();
        let live = dir
            .path()
            .join(format!("{PARTIAL_PREFIX}{}-x-0", owner_tag()));
        std::fs::write(&live, "x").unwrap();
        // Not crossdem's making: left alone.
        let odd = dir.path().join(format!("{PARTIAL_PREFIX}notes"));
        std::fs::write(&odd, "x").unwrap();
        assert_eq!(sweep_partials(dir.path(), 0), 2);
        assert!(!stale.exists() && !stale_dir.exists() && live.exists() && odd.exists());
    }

    #[test]
    fn a_partial_file_is_invisible_until_committed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("t.csv");
        let mut p = PartialFile::create(&target).unwrap();
        p.write_all(b"abc").unwrap();
        assert!(!target.exists());
        assert!(p
            .partial_path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with(PARTIAL_PREFIX));
        p.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"abc");
        drop(PartialFile::create(&target).unwrap());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_locked_folder_refuses_a_second_lock_and_is_free_after() {
        let dir = tempfile::tempdir().unwrap();
        let lock = lock_dir(dir.path()).unwrap();
        let again = lock_dir(dir.path()).err().expect("second lock refused");
        let msg = again.to_string();
        assert!(
            msg.contains(&format!("pid {}", std::process::id())),
            "{msg}"
        );
        drop(lock);
        assert!(!dir.path().join(LOCK_FILE).exists());
        drop(lock_dir(dir.path()).unwrap());
    }

    /// The folders a lock made go with it while nothing was written into them; a folder that
    /// was there before, or that holds an output, stays.
    #[test]
    fn a_lock_takes_the_empty_folders_it_made_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let deep = dir.path().join("a/b/c");
        drop(lock_dir(&deep).unwrap());
        assert!(!dir.path().join("a").exists());
        let lock = lock_dir(&deep).unwrap();
        std::fs::write(dir.path().join("a/b/out.csv"), "x").unwrap();
        drop(lock);
        assert!(!deep.exists() && dir.path().join("a/b/out.csv").exists());
        drop(lock_dir(dir.path()).unwrap());
        assert!(dir.path().exists());
    }

    #[test]
    fn a_work_dir_takes_the_empty_tmp_directories_its_note_names_and_nothing_else() {
        let made = |tag: &str| {
            tempfile::Builder::new()
                .prefix(&format!("crossdem-test-outside-{tag}-"))
                .tempdir_in("/tmp")
                .unwrap()
                .keep()
        };
        let (empty, full) = (made("empty"), made("full"));
        std::fs::write(full.join("saved"), "kept").unwrap();
        // Empty, but not directly in a temporary directory: not the engine's to name.
        let deep = made("deep").join("inner");
        std::fs::create_dir(&deep).unwrap();
        let w = work_dir("outside-test", false).unwrap();
        let note = [
            &empty,
            &full,
            &deep,
            Path::new("relative/dir"),
            Path::new("/tmp/.."),
        ]
        .map(|p| p.display().to_string())
        .join("\n");
        std::fs::write(w.path().join(OUTSIDE_FILE), note).unwrap();
        let work = w.path().to_path_buf();
        drop(w);
        assert!(
            !work.exists() && !empty.exists(),
            "the note's empty directory left"
        );
        assert!(
            full.join("saved").exists(),
            "an engine's saved file removed"
        );
        assert!(
            deep.exists(),
            "a directory outside /tmp's own entries removed"
        );
        std::fs::remove_dir_all(&full).unwrap();
        std::fs::remove_dir_all(deep.parent().unwrap()).unwrap();
    }
}
