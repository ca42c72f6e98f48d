//! The `cobot-track` command line.

//!
//! Parses arguments, calls the library's [`cobot_track::pipeline`], prints, and maps the
//! outcome to an exit code: 0 success, 1 an error or a diverged run or a failed check, 2 bad
//! arguments, 130 interrupted (a checkpoint was written).

mod args;
mod dispatch;
mod errors;

use std::process::ExitCode;

use clap::Parser;

use cobot_track::pipeline::{self, Outcome};

use args::Cli;
use dispatch::dispatch;
use errors::{flag, listed, one_line_panics, print_error, usage_error};

fn main() -> ExitCode {
    // The library's messages name options as the flags a user types.
    cobot_track::util::opt::spell_options_with(flag);
    // Signals are answered from the start: during set-up and runs they remove the staging
    // and end the process; learning and sweep loops stop at a checkpoint.
    pipeline::install_interrupt_handler();
    one_line_panics();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => return usage_error(&e),
    };
    // Where `package://` meshes are searched, and the notices about loaded files printed.
    let load = pipeline::LoadOptions {
        package_paths: cli.package_path.clone(),
        notices: Some(cobot_track::io::urdf_files::NoticeSink::new(|n| {
            cobot_track::errln!("note: {n}")
        })),
    };
    let Some(command) = &cli.command else {
        cobot_track::errln!("error: a command is required (see cobot-track --help)");
        return ExitCode::from(2);
    };
    match dispatch(command, &load) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(130),
        Ok(Outcome::Diverged(names)) => {
            print_error(&format!("diverged: {}", listed(&names)));
            ExitCode::FAILURE
        }
        Ok(Outcome::CheckFailed(failed)) => {
            print_error(&format!(
                "{} values outside tolerance or missing: {}",
                failed.len(),
                listed(&failed)
            ));
            ExitCode::FAILURE
        }
        Err(e) => {
            print_error(&format!("{e:#}"));
            ExitCode::FAILURE
        }
    }
}
