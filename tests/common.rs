//! Helpers of rata's integration tests: the built binaries and the repository's data.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The repository's top directory.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the repository")
        .to_path_buf()
}

pub fn scenario_path(name: &str) -> PathBuf {
    repo().join("scenarios").join(name)
}

/// target/<profile>, from where this test executable lives (target/<profile>/deps/...).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

/// Path of a workspace binary (`rata` or `rata-agent`), built once per test process in the
/// test's own profile: `cargo test` builds only the test targets, not other packages' binaries.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    let dir = profile_dir();
    BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(repo())
            .args(["build", "--quiet", "-p", "rata", "-p", "rata-agent"]);
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("run cargo build");
        assert!(status.success(), "cargo build of the binaries failed");
    });
    dir.join(name)
}

/// Runs `rata` with arguments; returns its output.
pub fn rata(args: &[&str]) -> Output {
    Command::new(bin("rata"))
        .args(args)
        .output()
        .expect("run rata")
}

/// stdout of a successful `rata ... --json`, parsed.
pub fn rata_json(args: &[&str]) -> serde_json::Value {
    let out = rata(args);
    assert!(
        out.status.success(),
        "rata {args:?} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

/// A `rata` process whose stderr is watched line by line.
pub struct Watched {
    pub child: std::process::Child,
    lines: std::sync::mpsc::Receiver<String>,
    pub stderr: Vec<String>,
}

/// Starts `rata` with arguments, stdout piped, stderr watched.
pub fn spawn_rata(args: &[&str]) -> Watched {
    use std::io::BufRead;
    let mut child = Command::new(bin("rata"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn rata");
    let (tx, lines) = std::sync::mpsc::channel();
    let err = child.stderr.take().expect("piped stderr");
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Watched {
        child,
        lines,
        stderr: Vec::new(),
    }
}

impl Watched {
    /// Waits for a stderr line containing `marker`; panics after `timeout`.
    pub fn wait_for(&mut self, marker: &str, timeout: std::time::Duration) -> String {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.stderr.push(line.clone());
                    if line.contains(marker) {
                        return line;
                    }
                }
                Err(_) => {
                    let _ = self.child.kill();
                    panic!(
                        "no {marker:?} on stderr within {timeout:?}; saw {:?}",
                        self.stderr
                    );
                }
            }
        }
    }

    /// Waits for the process to end (killing it after `timeout`); returns (status, stdout).
    pub fn finish(mut self, timeout: std::time::Duration) -> (std::process::ExitStatus, String) {
        use std::io::Read;
        let deadline = std::time::Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                break s;
            }
            if std::time::Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "rata did not finish within {timeout:?}; stderr {:?}",
                    self.stderr
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        let mut out = String::new();
        self.child
            .stdout
            .take()
            .expect("piped stdout")
            .read_to_string(&mut out)
            .expect("read stdout");
        (status, out)
    }
}

/// Processes whose command line contains every one of `parts`, by pid.
pub fn processes_with(parts: &[&str]) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if parts.iter().all(|p| args.iter().any(|a| a == p)) {
            // A zombie has an empty command line, so whatever matched is really running.
            pids.push(pid);
        }
    }
    pids
}

/// The robot processes of run `run` (hex id) still alive.
pub fn robots_of(run: &str) -> Vec<u32> {
    processes_with(&["--run", run])
        .into_iter()
        .filter(|&p| p != std::process::id())
        .collect()
}

/// Files of run `run` (hex id) in shared memory and under iceoryx2's directory.
pub fn files_of(run: &str) -> Vec<String> {
    let prefix = format!("rata_{run}_");
    let mut out = Vec::new();
    let mut scan = |dir: &Path| {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(&prefix) {
                    out.push(e.path().display().to_string());
                }
            }
        }
    };
    scan(Path::new("/dev/shm"));
    for root in ["/tmp/iceoryx2", rata_core::transport::ipc::ROOT] {
        for sub in ["", "nodes", "services"] {
            scan(&Path::new(root).join(sub));
        }
    }
    out
}

/// Signals a process.
pub fn kill(pid: u32, signal: &str) {
    let ok = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .expect("run kill")
        .success();
    assert!(ok, "kill {signal} {pid}");
}

/// A run id for a test: unique per test process and name.
pub fn run_id(name: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes().chain(std::process::id().to_le_bytes()) {
        h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
    }
    format!("{h:016x}")
}
