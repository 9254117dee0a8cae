//! What a process that must die at once (SIGBUS on a full /dev/shm) can still do for the
//! runs it hosts: remove their files, with system calls alone (nothing here allocates,
//! locks or formats: a signal handler may call it).
//!
//! iceoryx2 writes into the pages of a segment it has just sized while it creates a
//! service; with /dev/shm filled by another process after the run's check, that raises
//! SIGBUS in the auctioneer before anything of Rust can clean up. Without this, such a run
//! left hundreds of files for the next run's cleanup (seen in the soak).

use std::ffi::CString;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Runs this process hosts (0: a free slot); `rata study --jobs N` hosts up to N at once.
static RUNS: [AtomicU64; 64] = [const { AtomicU64::new(0) }; 64];
/// The directories a run's files lie in: iceoryx2's root with its `services` and `nodes`
/// (whose subdirectories are one per node), /dev/shm, and the user's `runs` (its lock and
/// key files, named by the run alone).
static DIRS: OnceLock<Vec<CString>> = OnceLock::new();
/// Where in `DIRS` the node directories and the run files are.
const NODES: usize = 2;
const RUN_FILES: usize = 4;
/// This user's id, as the file prefix writes it (`rata<uid>_<run>_`).
static UID: OnceLock<u32> = OnceLock::new();

/// Registers `run` as hosted here until `Hosted` is dropped; `iceoryx2_root` is where
/// iceoryx2 keeps its files, `runs` where the run's lock and key files are.
pub fn host(run: u64, iceoryx2_root: &std::path::Path, runs: &std::path::Path) -> Hosted {
    let _ = UID.set(super::runtime::uid());
    let _ = DIRS.set(
        ["", "services", "nodes"]
            .iter()
            .map(|sub| iceoryx2_root.join(sub))
            .chain([std::path::PathBuf::from("/dev/shm"), runs.to_path_buf()])
            .filter_map(|p| CString::new(p.into_os_string().into_encoded_bytes()).ok())
            .collect(),
    );
    let slot = RUNS.iter().position(|r| {
        r.compare_exchange(0, run, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    });
    Hosted { slot }
}

/// A run hosted by this process (see `host`).
pub struct Hosted {
    slot: Option<usize>,
}

impl Drop for Hosted {
    fn drop(&mut self) {
        if let Some(k) = self.slot {
            RUNS[k].store(0, Ordering::SeqCst);
        }
    }
}

/// `rata<uid>_<run as 16 hex digits>_` into `out`; its length.
fn prefix(uid: u32, run: u64, out: &mut [u8; 48]) -> usize {
    let mut n = 0;
    let mut put = |b: u8| {
        out[n] = b;
        n += 1;
    };
    b"rata".iter().for_each(|&b| put(b));
    let mut digits = [0u8; 10];
    let (mut v, mut k) = (uid, 0);
    loop {
        digits[k] = b'0' + (v % 10) as u8;
        k += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    digits[..k].iter().rev().for_each(|&b| put(b));
    put(b'_');
    for shift in (0..16).rev() {
        put(b"0123456789abcdef"[((run >> (shift * 4)) & 0xf) as usize]);
    }
    put(b'_');
    n
}

/// Removes every file of the hosted runs (and empty node directories). Async-signal-safe.
pub fn remove_hosted_runs_files() {
    let (Some(dirs), Some(&uid)) = (DIRS.get(), UID.get()) else {
        return;
    };
    for run in RUNS
        .iter()
        .map(|r| r.load(Ordering::SeqCst))
        .filter(|&r| r != 0)
    {
        let mut buf = [0u8; 48];
        let len = prefix(uid, run, &mut buf);
        for (k, dir) in dirs.iter().enumerate() {
            // The run's lock and key files start with its 16 hex digits alone.
            let names = match k {
                RUN_FILES => &buf[len - 17..len - 1],
                _ => &buf[..len],
            };
            // SAFETY: a NUL-terminated path that lives for the whole process.
            let fd = unsafe { libc::open(dir.as_ptr(), libc::O_RDONLY | libc::O_DIRECTORY) };
            if fd >= 0 {
                let _ = unlink_in(fd, names, k == NODES);
                // SAFETY: closing the descriptor just opened.
                unsafe { libc::close(fd) };
            }
        }
    }
}

/// Unlinks the files of `dir` whose names start with `prefix`; with `nodes`, also looks
/// one level into its subdirectories and removes those it emptied (never one that held
/// none of the run's: another run's node may be making it). Returns how many it unlinked.
fn unlink_in(dir: libc::c_int, prefix: &[u8], nodes: bool) -> usize {
    let mut unlinked = 0;
    let mut buf = [0u8; 4096];
    loop {
        // SAFETY: getdents64 fills at most `buf.len()` bytes of `buf`.
        let n = unsafe { libc::syscall(libc::SYS_getdents64, dir, buf.as_mut_ptr(), buf.len()) };
        if n <= 0 {
            return unlinked;
        }
        let mut at = 0usize;
        while at < n as usize {
            // linux_dirent64: ino u64, off i64, reclen u16, type u8, name (NUL-terminated).
            let reclen = u16::from_ne_bytes([buf[at + 16], buf[at + 17]]) as usize;
            let kind = buf[at + 18];
            let name = &buf[at + 19..at + reclen];
            let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
            let name_ptr = name.as_ptr() as *const libc::c_char;
            if name[..end].starts_with(prefix) {
                // SAFETY: a NUL-terminated name inside `buf`, relative to `dir`.
                if unsafe { libc::unlinkat(dir, name_ptr, 0) } == 0 {
                    unlinked += 1;
                }
            } else if nodes && kind == libc::DT_DIR && name[0] != b'.' {
                // SAFETY: as above; the subdirectory is closed before the next entry.
                unsafe {
                    let sub = libc::openat(dir, name_ptr, libc::O_RDONLY | libc::O_DIRECTORY);
                    if sub >= 0 {
                        let emptied = unlink_in(sub, prefix, false);
                        libc::close(sub);
                        if emptied > 0 {
                            libc::unlinkat(dir, name_ptr, libc::AT_REMOVEDIR);
                        }
                    }
                }
            }
            at += reclen;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prefix_is_the_one_file_names_carry() {
        let mut buf = [0u8; 48];
        let n = prefix(1000, 0x00ab_cdef_0123_4567, &mut buf);
        assert_eq!(&buf[..n], b"rata1000_00abcdef01234567_");
        let n = prefix(super::super::runtime::uid(), 7, &mut buf);
        assert_eq!(&buf[..n], super::super::ipc::run_prefix(7).as_bytes());
    }

    #[test]
    fn a_hosted_runs_files_go_and_no_others() {
        let run = 0x1a57_0000_0000_0000 | u64::from(std::process::id());
        let root = std::env::temp_dir().join(format!("rata-last-words-{}", std::process::id()));
        std::fs::create_dir_all(root.join("nodes/123")).unwrap();
        // Another run's node, made an instant ago: no file yet.
        std::fs::create_dir_all(root.join("nodes/456")).unwrap();
        std::fs::create_dir_all(root.join("services")).unwrap();
        std::fs::create_dir_all(root.join("runs")).unwrap();
        let mine = super::super::ipc::run_prefix(run);
        let files = [
            format!("/dev/shm/{mine}x.data"),
            root.join(format!("services/{mine}s.service"))
                .display()
                .to_string(),
            root.join(format!("nodes/123/{mine}node.details"))
                .display()
                .to_string(),
            root.join(format!("runs/{run:016x}.lock"))
                .display()
                .to_string(),
        ];
        let other = format!("/dev/shm/{}y.data", super::super::ipc::run_prefix(run + 1));
        for f in files.iter().chain([&other]) {
            std::fs::write(f, b"x").unwrap();
        }
        let hosted = host(run, &root, &root.join("runs"));
        remove_hosted_runs_files();
        drop(hosted);
        for f in &files {
            assert!(!std::path::Path::new(f).exists(), "{f}");
        }
        assert!(
            !root.join("nodes/123").exists(),
            "the emptied node directory goes"
        );
        assert!(
            root.join("nodes/456").exists(),
            "another run's new node stays"
        );
        assert!(std::path::Path::new(&other).exists());
        std::fs::remove_file(other).unwrap();
        std::fs::remove_dir_all(root).unwrap();
    }
}
