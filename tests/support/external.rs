//! Tests that need a tool we did not write (urdfdom's `check_urdf`, the PyPI package
//! example-robot-data, the Rerun CLI) skip when it is absent — unless
//! `VINEBENCH_REQUIRE_EXTERNAL=1` (which `.ci/run` sets), where a missing tool fails
//! the test. Shared by the three crates' tests through `#[path]`.

/// Whether missing external tools must fail the tests.
pub fn required() -> bool {
    std::env::var("VINEBENCH_REQUIRE_EXTERNAL").is_ok_and(|v| v == "1")
}

/// Reports a missing external tool: a panic when they are required, else a SKIPPED line.
pub fn missing(what: &str, how: &str) {
    if required() {
        panic!("{what} is missing, and VINEBENCH_REQUIRE_EXTERNAL=1 requires it ({how})");
    }
    eprintln!("SKIPPED: {what} is not installed ({how}; .ci/run does)");
}
