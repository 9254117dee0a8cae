//! Helpers of rata's integration tests: the built binaries and the repository's data.

use std::collections::BTreeSet;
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

/// The Rust files under `dir`, recursively, in order.
pub fn rust_files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    files.sort();
    files
}

/// The dependencies named in a crate's manifest (`[dependencies]` only).
pub fn dependencies(crate_dir: &str) -> Vec<String> {
    let manifest = repo().join(crate_dir).join("Cargo.toml");
    let text = std::fs::read_to_string(manifest).unwrap();
    let deps = text.split("[dependencies]").nth(1).unwrap();
    let deps = deps.split("\n[").next().unwrap();
    deps.lines()
        .filter_map(|l| l.split(['.', ' ', '=']).next())
        .filter(|name| !name.is_empty() && !name.starts_with('#'))
        .map(str::to_string)
        .collect()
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

/// `cargo build --quiet ARGS` in the test's own profile (release or debug); panics naming
/// `what` if it fails.
fn build_in_profile(args: &[&str], what: &str) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(repo())
        .args(["build", "--quiet"])
        .args(args);
    if profile_dir().file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    let status = cmd.status().expect("run cargo build");
    assert!(status.success(), "cargo build of {what} failed");
}

/// Path of a workspace binary (`rata` or `rata-agent`), built once per test process in the
/// test's own profile: `cargo test` builds only the test targets, not other packages' binaries.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        let mut args = vec!["-p", "rata", "-p", "rata-agent"];
        if cfg!(feature = "zenoh") {
            args.extend(["--features", "rata-core/zenoh"]);
        }
        build_in_profile(&args, "the binaries");
    });
    profile_dir().join(name)
}

/// Path of one of rata-core's examples, built in the test's own profile.
pub fn example(name: &str) -> PathBuf {
    build_in_profile(
        &["-p", "rata-core", "--example", name],
        &format!("example {name}"),
    );
    let path = profile_dir().join("examples").join(name);
    executable(&path);
    path
}

/// Makes sure `path` can be run by its owner: once, in a full run of the suite after a
/// rebuild, an example came out of its build at mode 0600 and cargo counted it fresh (the
/// cause was not found; every later run built it 0755).
fn executable(path: &Path) {
    use std::os::unix::fs::PermissionsExt;
    if let Ok(meta) = std::fs::metadata(path)
        && meta.permissions().mode() & 0o100 == 0
    {
        let mode = meta.permissions().mode() | 0o700;
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode));
    }
}

/// Runs example `name` with `args`; its stdout, once it has exited 0.
pub fn run_example(name: &str, args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(example(name))
        .args(args)
        .output()
        .expect("run the example");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "example {name}: {stderr}");
    String::from_utf8_lossy(&out.stdout).into_owned()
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
    success_json(&rata(args), &format!("rata {args:?}"))
}

/// stdout of `what`, which must have succeeded (else its stderr is shown), parsed.
pub fn success_json(out: &Output, what: &str) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{what} failed: {}\n{}",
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
    let mut cmd = Command::new(bin("rata"));
    cmd.args(args);
    spawn_command(cmd)
}

/// Starts a command, stdout piped, stderr watched.
pub fn spawn_command(mut cmd: Command) -> Watched {
    use std::io::BufRead;
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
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

    /// The next stderr line, trimmed; panics after `timeout`.
    pub fn next_line(&mut self, timeout: std::time::Duration) -> String {
        match self.lines.recv_timeout(timeout) {
            Ok(line) => {
                self.stderr.push(line.clone());
                line.trim().to_string()
            }
            Err(_) => {
                let _ = self.child.kill();
                panic!("no stderr line within {timeout:?}; saw {:?}", self.stderr);
            }
        }
    }

    /// Waits for the process to end (killing it after `timeout`); returns (status, stdout).
    pub fn finish(&mut self, timeout: std::time::Duration) -> (std::process::ExitStatus, String) {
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
        // The rest of stderr, for the caller's assertions.
        while let Ok(line) = self
            .lines
            .recv_timeout(std::time::Duration::from_millis(200))
        {
            self.stderr.push(line);
        }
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

/// The process of robot `robot` of run `run` (hex id), if alive.
pub fn robot_process(run: &str, robot: u32) -> Option<u32> {
    let id = robot.to_string();
    processes_with(&["--run", run]).into_iter().find(|&pid| {
        let raw = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
        args.windows(2)
            .any(|w| w[0] == b"--robot" && w[1] == id.as_bytes())
    })
}

/// The robot processes of run `run` (hex id) still alive.
pub fn robots_of(run: &str) -> Vec<u32> {
    processes_with(&["--run", run])
        .into_iter()
        .filter(|&p| p != std::process::id())
        .collect()
}

/// Files of run `run` (hex id): in shared memory, under iceoryx2's part of this user's
/// directory, and the run's lock and key files.
pub fn files_of(run: &str) -> Vec<String> {
    let run_number = u64::from_str_radix(run, 16).expect("a hex run id");
    let prefix = rata_core::transport::ipc::run_prefix(run_number);
    let mut out = Vec::new();
    let mut scan = |dir: &Path, prefix: &str| {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(prefix) {
                    out.push(e.path().display().to_string());
                }
            }
        }
    };
    scan(Path::new("/dev/shm"), &prefix);
    let root = rata_core::transport::runtime::user_root().expect("this user's directory");
    for sub in ["iceoryx2", "iceoryx2/nodes", "iceoryx2/services"] {
        scan(&root.join(sub), &prefix);
    }
    scan(&root.join("runs"), run);
    out
}

/// No robot process of run `run` alive, none of its files left.
pub fn assert_nothing_left(run: &str) {
    let robots = robots_of(run);
    assert!(
        robots.is_empty(),
        "robots of run {run} still alive: {robots:?}"
    );
    let files = files_of(run);
    assert!(files.is_empty(), "files of run {run} left: {files:?}");
}

/// The pid of robot `robot` of run `run` once it has stopped itself (`--freeze-at`:
/// state T); panics if it has not within `timeout`.
pub fn stopped_robot(run: &str, robot: u32, timeout: std::time::Duration) -> u32 {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        if let Some(pid) = robot_process(run, robot) {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            // The state follows the command name's closing parenthesis.
            let state = stat.rsplit_once(") ").map(|(_, rest)| rest.chars().next());
            if state == Some(Some('T')) {
                return pid;
            }
        }
        assert!(
            std::time::Instant::now() < deadline,
            "robot {robot} of run {run} did not stop within {timeout:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Files in shared memory or this user's directory that someone else may read or write.
pub fn loose_files() -> Vec<String> {
    use std::os::unix::fs::MetadataExt;
    let root = rata_core::transport::runtime::user_root().expect("this user's directory");
    let mut out = Vec::new();
    let mut dirs = vec![std::path::PathBuf::from("/dev/shm"), root];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let Ok(meta) = e.metadata() else { continue };
            let name = e.file_name().to_string_lossy().into_owned();
            let ours = name.starts_with("rata") || dir != Path::new("/dev/shm");
            if meta.is_dir() && dir != Path::new("/dev/shm") {
                dirs.push(e.path());
            }
            if ours
                && meta.uid() == rata_core::transport::runtime::uid()
                && meta.mode() & 0o006 != 0
            {
                out.push(format!(
                    "{} ({:o})",
                    e.path().display(),
                    meta.mode() & 0o777
                ));
            }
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

/// A directory of this test process's own.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rata-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A robot executable for `RATA_AGENT`: a shell script that runs the real `rata-agent`
/// after `prelude` (which sees the robot's arguments as "$@").
pub fn agent_wrapper(dir: &Path, name: &str, prelude: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join(name);
    let script = format!(
        "#!/bin/sh\n{prelude}\nexec {} \"$@\"\n",
        bin("rata-agent").display()
    );
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o700)).unwrap();
    path
}

/// Fails unless this process is root: for the tests that need it (a second user, a mount
/// or network namespace), each `#[ignore]`d with its reason. A plain `cargo test` lists them
/// as ignored; `-- --ignored` (as `.ci/run` does, as root) runs them, and there a test that
/// cannot do what it says fails instead of passing without testing anything.
pub fn require_root(what: &str) {
    let root = rata_core::transport::runtime::uid() == 0;
    assert!(
        root,
        "this test needs root ({what}): run it as root with -- --ignored"
    );
}

/// The leaf paths of a JSON document, `a.b` for fields and `a[].b` inside arrays of
/// objects; an empty array is `a[]`.
pub fn json_paths(v: &serde_json::Value, at: &str, out: &mut BTreeSet<String>) {
    use serde_json::Value;
    let join = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| json_paths(x, &join(k), out)),
        Value::Array(a) if a.iter().any(Value::is_object) => a
            .iter()
            .for_each(|x| json_paths(x, &format!("{at}[]"), out)),
        Value::Array(a) if a.is_empty() => {
            out.insert(format!("{at}[]"));
        }
        _ => {
            out.insert(at.to_string());
        }
    }
}

/// The paths docs/json.md documents under `## heading`: every `...` in the first column of
/// the section's table rows.
pub fn documented_paths(heading: &str) -> BTreeSet<String> {
    let doc = std::fs::read_to_string(repo().join("docs/json.md")).unwrap();
    let start = format!("## {heading}\n");
    let section = doc
        .split_once(&start)
        .unwrap_or_else(|| panic!("docs/json.md has no section {heading}"))
        .1;
    let section = section.split("\n## ").next().unwrap();
    section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .flat_map(|l| {
            let first = l.split('|').nth(1).unwrap();
            let paths: Vec<&str> = first.split('`').skip(1).step_by(2).collect();
            // `a.b.c`, `.d`: a path beginning with a dot continues the cell's first one.
            let parent = paths[0].rsplit_once('.').map_or("", |(p, _)| p);
            paths
                .iter()
                .map(|p| match p.strip_prefix('.') {
                    Some(rest) => format!("{parent}.{rest}"),
                    None => p.to_string(),
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Checks real documents against the section `heading` of docs/json.md both ways: every
/// path in `docs` is documented, and every documented path is in one of them. `normal`
/// maps a path onto the documented one it repeats (identity for most documents).
pub fn assert_documented(
    heading: &str,
    docs: &[serde_json::Value],
    normal: &dyn Fn(&str) -> String,
) {
    let documented = documented_paths(heading);
    let mut seen = BTreeSet::new();
    for d in docs {
        json_paths(d, "", &mut seen);
    }
    for p in &seen {
        let n = normal(p);
        let listed = documented.contains(&n)
            || (n.ends_with("[]") && documented.iter().any(|d| d.starts_with(&n)));
        assert!(
            listed,
            "{p} is in the output but not under {heading} in docs/json.md"
        );
    }
    for d in &documented {
        let found = seen
            .iter()
            .any(|p| normal(p) == *d || p.starts_with(&format!("{d}.")));
        assert!(
            found,
            "{d} is under {heading} in docs/json.md but in no output"
        );
    }
}
