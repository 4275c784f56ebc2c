//! Helpers shared by the embedding API's integration tests.

#[path = "../../../../tests/common/process.rs"]
mod process;
pub use process::in_own_process;
#[cfg(target_os = "linux")]
pub use process::rss_bytes;
