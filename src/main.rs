//! The `grasptune` command: a thin clap front end over the library. Every error ends as one line on
//! stderr and a non-zero exit status.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    cli::main()
}
