//! Command-line front end. Each subcommand parses its flags, calls the library and prints; no grasp
//! logic lives here.

mod detect;
mod detect_batch;
mod eval;
mod flags;
mod input;
mod judge;
mod progress;
mod storage;
mod synth;
mod tune;
mod verdict_overlays;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Model-less grasp point estimation for bin picking, with automatic parameter tuning.
#[derive(Parser, Debug)]
#[command(name = "grasptune", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Find grasps in one depth image and print them as JSON (or write JSON / CSV / an overlay PNG).
    Detect(detect::DetectArgs),
    /// Write a simulated dataset: physics piles of one object type, sensor depth and ground truth.
    Synth(synth::SynthArgs),
    /// Score a parameter set on a dataset or on built-in synthetic scenes.
    Eval(eval::EvalArgs),
    /// Score grasps from any detector (detect JSON, one file per scene) against a dataset's truth
    /// (suction: with the cup of the dataset's object type, see docs/simulator-and-judge.md).
    Judge(judge::JudgeArgs),
    /// Tune the estimator's parameters per object type and export the config and reports.
    Tune(tune::TuneArgs),
}

/// Runs the CLI; returns the process exit status.
pub(crate) fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            // clap's messages carry usage and hints over several lines; the contract is one line.
            // Its first paragraph (the message, and for missing arguments the indented list of them)
            // is joined into that line.
            let rendered = e.to_string();
            let first: Vec<&str> = rendered
                .lines()
                .skip_while(|l| l.trim().is_empty())
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            let first = if first.is_empty() { "invalid arguments".to_string() } else { first.join(" ") };
            eprintln!("{first} (see --help)");
            return ExitCode::from(2);
        }
        Err(e) => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
    };
    let result = match cli.command {
        Command::Detect(args) => detect::run(args),
        Command::Synth(args) => synth::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Judge(args) => judge::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = flags::named_by_flags(e).to_string().replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::FAILURE
        }
    }
}
