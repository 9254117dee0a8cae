//! Where a user's runs keep their files, and how a run's processes know each other alive.
//!
//! The trust boundary is the user account. Everything a run makes lives in a per-user
//! directory: `$XDG_RUNTIME_DIR/rata` when the session has one, else `/dev/shm/rata-<uid>`
//! (tmpfs: a run creates and removes thousands of files). It is created 0700 and refused
//! unless it is a real directory owned by this user that nobody else can write to. Every
//! process of rata runs with umask 077, so nothing it creates is readable or writable by
//! another user.
//!
//! Each run holds a lock, `runs/<run>.lock` (flock, exclusive), for as long as it lives:
//! robots test it to know their auctioneer alive, and cleanup touches only runs whose lock
//! it can take, so a cleanup never removes a run that is live or just starting.

use std::fs::{DirBuilder, File, OpenOptions};
use std::io::Write;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Restricts what this process creates to its own user (umask 077). Called first thing by
/// `rata` and `rata-agent`.
pub fn private_umask() {
    // SAFETY: umask only sets the process's file-creation mask.
    unsafe {
        libc::umask(0o077);
    }
}

/// The effective user id.
pub fn uid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// Why the per-user directory, a run's lock or a key file could not be had.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A file or directory could not be made, read, opened or renamed.
    #[error("{}: {doing}{source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done, as the message says it (`cannot create: `, or empty).
        doing: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A directory that is not private to this user, so not used.
    #[error("{}: {why}: refusing it", path.display())]
    NotPrivate {
        /// The directory.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// Another process holds the lock being taken.
    #[error("{}: cannot lock", path.display())]
    Locked {
        /// The lock file.
        path: PathBuf,
    },
    /// The run's lock exists: the run is live, or was killed and not cleaned.
    #[error("run {run:016x} exists already ({}); pick another --run-id", path.display())]
    RunExists {
        /// The run.
        run: u64,
        /// Its lock file.
        path: PathBuf,
    },
}

/// An I/O error on `path`, while `doing` what the message says.
fn io<'a>(path: &'a Path, doing: &'static str) -> impl FnOnce(std::io::Error) -> RuntimeError + 'a {
    move |source| RuntimeError::Io {
        path: path.to_path_buf(),
        doing,
        source,
    }
}

/// The directory this user's runs live in, made if missing, checked always.
pub fn user_root() -> Result<PathBuf, RuntimeError> {
    let candidate = match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if Path::new(&dir).is_absolute() && owned_private_dir(Path::new(&dir)) => {
            Path::new(&dir).join("rata")
        }
        _ if Path::new("/dev/shm").is_dir() => PathBuf::from(format!("/dev/shm/rata-{}", uid())),
        _ => std::env::temp_dir().join(format!("rata-{}", uid())),
    };
    ensure_private_dir(&candidate)?;
    Ok(candidate)
}

/// A directory owned by this user that nobody else can write to.
fn owned_private_dir(path: &Path) -> bool {
    std::fs::symlink_metadata(path)
        .is_ok_and(|m| m.is_dir() && m.uid() == uid() && m.mode() & 0o022 == 0)
}

/// Makes `path` (0700) if missing; refuses it unless it is a directory (not a link) owned by
/// this user with no write access for anyone else.
pub fn ensure_private_dir(path: &Path) -> Result<(), RuntimeError> {
    match DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io(path, "cannot create: ")(e)),
    }
    let meta = std::fs::symlink_metadata(path).map_err(io(path, ""))?;
    let refuse = |why: String| {
        Err(RuntimeError::NotPrivate {
            path: path.to_path_buf(),
            why,
        })
    };
    if !meta.is_dir() {
        return refuse("not a directory".into());
    }
    if meta.uid() != uid() {
        return refuse(format!(
            "owned by uid {}, not by this user (uid {})",
            meta.uid(),
            uid()
        ));
    }
    if meta.mode() & 0o022 != 0 {
        return refuse(format!(
            "others can write to it (mode {:o})",
            meta.mode() & 0o777
        ));
    }
    Ok(())
}

fn runs_dir(root: &Path) -> Result<PathBuf, RuntimeError> {
    let dir = root.join("runs");
    ensure_private_dir(&dir)?;
    Ok(dir)
}

/// The lock file of run `run` under `root`.
pub fn lock_path(root: &Path, run: u64) -> PathBuf {
    root.join("runs").join(format!("{run:016x}.lock"))
}

/// The key file of robot `robot` of run `run` (for robots started by hand).
pub fn key_path(root: &Path, run: u64, robot: u32) -> PathBuf {
    root.join("runs")
        .join(format!("{run:016x}-robot-{robot}.key"))
}

fn flock(file: &File, op: libc::c_int) -> bool {
    // SAFETY: flock on a descriptor we own.
    unsafe { libc::flock(file.as_raw_fd(), op) == 0 }
}

/// A run's lock, held by its auctioneer from before its first file to after its last.
pub struct RunLock {
    file: File,
    path: PathBuf,
    root: PathBuf,
    run: u64,
}

impl RunLock {
    /// Takes the lock of run `run`; fails if that run exists (live or not yet cleaned).
    pub fn acquire(run: u64) -> Result<Self, RuntimeError> {
        let root = user_root()?;
        let dir = runs_dir(&root)?;
        let path = lock_path(&root, run);
        // Locked under a temporary name, then renamed into place: nobody ever sees the
        // lock file of a live run unlocked.
        let temp = dir.join(format!(".{run:016x}.{}.lock", std::process::id()));
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&temp)
            .map_err(io(&temp, ""))?;
        if !flock(&file, libc::LOCK_EX | libc::LOCK_NB) {
            let _ = std::fs::remove_file(&temp);
            return Err(RuntimeError::Locked { path: temp });
        }
        if path.exists() {
            let _ = std::fs::remove_file(&temp);
            return Err(RuntimeError::RunExists { run, path });
        }
        std::fs::rename(&temp, &path).map_err(io(&path, ""))?;
        Ok(RunLock {
            file,
            path,
            root,
            run,
        })
    }

    /// The per-user directory the lock is under.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Writes robot `robot`'s credentials to its key file (0600) for a robot started by hand.
    pub fn write_key_file(&self, robot: u32, text: &str) -> Result<PathBuf, RuntimeError> {
        let path = key_path(&self.root, self.run, robot);
        let mut f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&path)
            .map_err(io(&path, ""))?;
        f.write_all(text.as_bytes()).map_err(io(&path, ""))?;
        Ok(path)
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        remove_key_files(&self.root, self.run);
        // Unlinked while still held: a cleaner never finds it unlocked and live.
        let _ = std::fs::remove_file(&self.path);
        flock(&self.file, libc::LOCK_UN);
    }
}

fn remove_key_files(root: &Path, run: u64) -> usize {
    let prefix = format!("{run:016x}-robot-");
    let Ok(entries) = std::fs::read_dir(root.join("runs")) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// What robots hold to tell whether their auctioneer still lives.
pub struct RunWatch {
    file: File,
}

impl RunWatch {
    /// Opens the lock of run `run` (None if there is none: the run never existed or ended).
    pub fn open(run: u64) -> Option<Self> {
        let root = user_root().ok()?;
        let file = File::open(lock_path(&root, run)).ok()?;
        Some(RunWatch { file })
    }

    /// False once the auctioneer's lock is free: it ended, however it ended.
    pub fn alive(&self) -> bool {
        if flock(&self.file, libc::LOCK_SH | libc::LOCK_NB) {
            flock(&self.file, libc::LOCK_UN);
            false
        } else {
            true
        }
    }
}

/// A run found dead by `dead_runs`: its lock is held here until dropped, so nobody
/// starts or cleans it meanwhile.
pub struct DeadRun {
    /// The run.
    pub run: u64,
    file: File,
    path: PathBuf,
    root: PathBuf,
}

impl DeadRun {
    /// Removes the lock and key files (call after the run's other files are gone);
    /// returns how many files went.
    pub fn finish(self) -> usize {
        let keys = remove_key_files(&self.root, self.run);
        let lock = usize::from(std::fs::remove_file(&self.path).is_ok());
        flock(&self.file, libc::LOCK_UN);
        keys + lock
    }
}

/// Runs whose lock exists and is free (their auctioneer is gone), each held locked.
pub fn dead_runs() -> Vec<DeadRun> {
    let Ok(root) = user_root() else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(root.join("runs")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(hex) = name.strip_suffix(".lock").filter(|h| h.len() == 16) else {
            continue;
        };
        let Ok(run) = u64::from_str_radix(hex, 16) else {
            continue;
        };
        let Ok(file) = File::open(e.path()) else {
            continue;
        };
        if flock(&file, libc::LOCK_EX | libc::LOCK_NB) {
            out.push(DeadRun {
                run,
                file,
                path: e.path(),
                root: root.clone(),
            });
        }
    }
    out
}

/// Whether run `run` has a lock file (live or dead).
pub fn has_lock(run: u64) -> bool {
    user_root().is_ok_and(|root| lock_path(&root, run).exists())
}

/// Raises this process's soft limit on open files to the hard limit (the estimate of what
/// a swarm holds is an estimate: running out of descriptors mid-run fails silently inside
/// iceoryx2, as robots that are never woken), and checks it holds at least `needed`; says
/// how many it has, or why that is too few.
pub fn raise_open_files(needed: u64) -> Result<u64, OpenFileLimit> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit with a valid rlimit struct.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) != 0 {
            return Err(OpenFileLimit::Unreadable);
        }
        // An unlimited hard limit can't be the soft one (the kernel caps it at nr_open).
        let target = match limit.rlim_max {
            libc::RLIM_INFINITY => (2 * needed).max(1 << 16),
            max => max,
        };
        if limit.rlim_cur < target {
            let raised = libc::rlimit {
                rlim_cur: target,
                rlim_max: limit.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                limit.rlim_cur = raised.rlim_cur;
            }
        }
    }
    if limit.rlim_cur < needed {
        return Err(OpenFileLimit::TooLow {
            needed,
            hard: limit.rlim_max,
        });
    }
    Ok(limit.rlim_cur)
}

/// Why the open-file limit cannot hold a swarm.
#[derive(Debug, thiserror::Error)]
pub enum OpenFileLimit {
    /// getrlimit failed.
    #[error("cannot read the open-file limit")]
    Unreadable,
    /// The hard limit is below what the swarm holds.
    #[error(
        "needs about {needed} open files, and the hard limit is {hard} (raise it: ulimit -Hn, or /etc/security/limits.conf)"
    )]
    TooLow {
        /// Descriptors the swarm holds (estimated).
        needed: u64,
        /// The hard limit.
        hard: u64,
    },
}

/// Makes every descriptor of this process above stderr close on exec, so a process it
/// spawns next inherits none of them (iceoryx2 opens its files without close-on-exec).
/// This process keeps them all open. Async-signal-safe (system calls only).
pub fn cloexec_above_stderr() -> std::io::Result<()> {
    // SAFETY: close_range only changes descriptor flags.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_close_range,
            3 as libc::c_uint,
            libc::c_uint::MAX,
            libc::CLOSE_RANGE_CLOEXEC as libc::c_uint,
        )
    };
    if rc == 0 {
        return Ok(());
    }
    // Kernels before 5.11: one fcntl per descriptor up to the limit.
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: as above; fcntl on a descriptor that may not exist just fails.
    unsafe {
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit);
        for fd in 3..limit.rlim_cur.min(1 << 20) as libc::c_int {
            libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC);
        }
    }
    Ok(())
}

/// A robot's exit status when it could not join its run (its services, its node).
pub const EXIT_CANNOT_JOIN: i32 = 69;
/// A process's exit status when shared memory ran out under it (SIGBUS on a page of a
/// full /dev/shm): see `exit_on_sigbus`.
pub const EXIT_SHM_EXHAUSTED: i32 = 71;

static SIGBUS_MESSAGE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();

extern "C" fn on_sigbus(_: libc::c_int) {
    // Async-signal-safe only: the hosted runs' files (system calls), write(2), _exit(2).
    super::last_words::remove_hosted_runs_files();
    if let Some(m) = SIGBUS_MESSAGE.get() {
        // SAFETY: writing a buffer that lives for the whole process.
        unsafe {
            libc::write(2, m.as_ptr().cast(), m.len());
        }
    }
    // SAFETY: _exit ends the process at once; nothing else runs.
    unsafe { libc::_exit(EXIT_SHM_EXHAUSTED) }
}

/// A process that touches a page of a shared-memory segment /dev/shm has no room for gets
/// SIGBUS, which would kill it with no word. Instead it says so (`who` names it) and exits
/// with `EXIT_SHM_EXHAUSTED`, which its auctioneer reports as such.
pub fn exit_on_sigbus(who: &str) {
    let text = format!("{who}: shared memory ran out (/dev/shm is full): exiting\n");
    let _ = SIGBUS_MESSAGE.set(text.into_bytes());
    // SAFETY: installing a handler that only calls async-signal-safe functions.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_sigbus as *const () as libc::sighandler_t;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGBUS, &action, std::ptr::null_mut());
    }
}

/// How a robot process ended, for the reason it is dropped.
pub fn exit_reason(status: std::process::ExitStatus) -> String {
    match status.code() {
        Some(EXIT_CANNOT_JOIN) => "robot could not join the run (its stderr says why)".into(),
        Some(EXIT_SHM_EXHAUSTED) => "robot ran out of shared memory (/dev/shm is full)".into(),
        _ => format!("robot process exited ({status})"),
    }
}

/// Restricts an existing file to its owner (0600), if it is ours.
pub fn make_private(path: &Path) {
    if let Ok(meta) = std::fs::symlink_metadata(path)
        && meta.is_file()
        && meta.uid() == uid()
        && meta.mode() & 0o077 != 0
    {
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_private_dir_is_refused_once_others_can_write_it() {
        let dir = std::env::temp_dir().join(format!("rata-private-{}", std::process::id()));
        let _ = std::fs::remove_dir(&dir);
        ensure_private_dir(&dir).unwrap();
        let mode = std::fs::metadata(&dir).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o700);
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let err = ensure_private_dir(&dir).unwrap_err().to_string();
        assert!(
            err.ends_with("others can write to it (mode 777): refusing it"),
            "{err}"
        );
        std::fs::remove_dir(&dir).unwrap();
        let link = std::env::temp_dir().join(format!("rata-link-{}", std::process::id()));
        std::os::unix::fs::symlink("/tmp", &link).unwrap();
        let err = ensure_private_dir(&link).unwrap_err();
        assert!(
            matches!(&err, RuntimeError::NotPrivate { why, .. } if why == "not a directory"),
            "{err}"
        );
        std::fs::remove_file(&link).unwrap();
    }

    #[test]
    fn a_live_run_is_never_dead_and_its_lock_goes_with_it() {
        let run = 0xfeed_0000_0000_0000 | std::process::id() as u64;
        let lock = RunLock::acquire(run).unwrap();
        assert!(RunLock::acquire(run).is_err(), "one run per id");
        let watch = RunWatch::open(run).unwrap();
        assert!(watch.alive());
        assert!(dead_runs().iter().all(|d| d.run != run));
        drop(lock);
        assert!(!watch.alive());
        assert!(!has_lock(run));
    }
}
