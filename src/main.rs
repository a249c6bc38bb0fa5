//! The `posefix` binary: parse, dispatch, and map the outcome to an exit code; and on Ctrl-C or
//! SIGTERM, remove the temporary outputs before the signal ends the process.
//!
//! Exit codes: 0 ok, 1 error, 2 usage, 3 finished with warnings.

mod cli;
mod commands;

use clap::Parser;
use cli::Cli;
use commands::{dispatch, Outcome, UsageError};
use std::process::ExitCode;

/// mimalloc: many small allocations per scan, many freed on another thread than the one that
/// made them (the README's performance section has the figures).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    remove_temporaries_on_signals();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match dispatch(cli.command) {
        Ok(Outcome::Ok) => ExitCode::SUCCESS,
        Ok(Outcome::Warnings) => ExitCode::from(3),
        // a closed pipe (`posefix eval OUT | head`, `posefix run IN -o - | head -c 100`): the
        // reader has what it wanted, so end quietly, as ripgrep and other tools do
        Err(e) if closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<UsageError>() {
            Some(UsageError(message)) => {
                let _ = clap::Error::raw(
                    clap::error::ErrorKind::ArgumentConflict,
                    format!("{message}\n"),
                )
                .print();
                ExitCode::from(2)
            }
            None => {
                eprintln!("posefix: error: {e:#}");
                ExitCode::from(1)
            }
        },
    }
}

/// Ctrl-C (SIGINT) and SIGTERM: a thread removes the temporary outputs not yet renamed into
/// place (`.NAME.posefix-PID.tmp`, hundreds of MB for a big log), then ends the process as the
/// signal would have (the exit status says killed by it). The one thread the binary starts
/// itself; without the handler (it cannot be installed) a signal ends the process as before.
fn remove_temporaries_on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            posefix::io::sink::remove_temporaries();
            let _ = signal_hook::low_level::emulate_default_handler(signal);
        }
    });
}

/// Whether an error comes from writing into a pipe whose reader has gone.
fn closed_pipe(e: &anyhow::Error) -> bool {
    use posefix::io::mcap_writer::WriteError;
    let broken = |io: &std::io::Error| io.kind() == std::io::ErrorKind::BrokenPipe;
    e.chain().any(|cause| {
        // WriteError::Io is transparent: the chain holds it, not the io::Error inside
        cause.downcast_ref::<std::io::Error>().is_some_and(broken)
            || matches!(cause.downcast_ref::<WriteError>(), Some(WriteError::Io(io)) if broken(io))
    })
}
