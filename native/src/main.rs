//! The `dipolar` command. Everything lives in the library (`lib.rs`); this is its entry.

fn main() -> std::process::ExitCode {
    dipolar::run()
}
