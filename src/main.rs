//! The `grasptune` command: a thin clap front end over the library. Every error ends as one line on
//! stderr and a non-zero exit status.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`grasptune eval ... | head`) would panic;
    // a command-line tool should end quietly instead, as every Unix filter does.
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    cli::main()
}
