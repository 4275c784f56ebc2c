//! Whole-process helpers for integration tests: running one ignored test alone in a process of its
//! own, and reading the process's resident set. Only `std`; included by `#[path]` into the support
//! modules of the integration binaries that measure memory (the JIT's and the facade's).

/// Runs the `#[ignore]`d test `name` (its full path in this binary) alone in a new process of this
/// test binary and asserts that it ran and passed. For measurements of the whole process (resident
/// memory), which the other tests of the binary would disturb if they ran beside it on other threads.
pub fn in_own_process(name: &str) {
    let exe = std::env::current_exe().expect("the test binary");
    let out = std::process::Command::new(exe)
        .args([
            name,
            "--exact",
            "--ignored",
            "--test-threads=1",
            "--nocapture",
        ])
        .output()
        .expect("run the test binary");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success() && text.contains("test result: ok. 1 passed"),
        "`{name}` in its own process:\n{text}"
    );
}

/// Resident set size of this process in bytes, from `/proc/self/statm` (second field, in pages of
/// 4 KiB on the Linux targets this project runs on).
#[cfg(target_os = "linux")]
pub fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm");
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("resident field of statm");
    pages * 4096
}
